//! Analysis of a material's maps (docs/METHOD.md §18.1): one PCA over every channel of every
//! map, then each decorrelated channel as a photo's channel.

use nalgebra::{Cholesky, DMatrix, DVector, SymmetricEigen};

use super::normal::fit_normal_map;
use super::{Fit, band_count, effective_window, observed_range, shared_anisotropy, variance};
use crate::error::{Error, Result};
use crate::example::{MapExample, MapName};
use crate::material::Material;

/// The name of the map that is fitted, not analysed.
const NORMAL: &str = "normal";
use crate::measure::{LARGE_PHOTO_PIXELS, band_powers};
use crate::model::{Channel, MATERIAL_FORMAT, MapInfo, Model, NormalFit, STRUCTURE_FORMAT};
use crate::noise::{Dims, Tile};
use crate::params::AnalysisParams;
use crate::params::Window;
use crate::progress::{Progress, Stage};

/// Analyses the co-registered maps of one surface with `params`; see
/// [`analyze_maps_with_progress`].
///
/// # Errors
/// As [`analyze_maps_with_progress`].
pub fn analyze_maps(maps: &[MapExample], params: &AnalysisParams) -> Result<Material> {
    analyze_maps_with_progress(maps, params, &mut ())
}

/// Analyses the co-registered maps of one surface into one material (docs/METHOD.md §18.1). One
/// map gives exactly the model [`crate::analyze_with`] gives its photo (named `albedo` by
/// [`Material`] whatever its name); several give a material model (format 3) whose channels are
/// the principal components of all the maps' channels together, so that the render keeps their
/// correlations.
///
/// # Errors
/// [`Error::InvalidMap`] for no maps, more than [`MapInfo::MAX_MAPS`] or channels beyond
/// [`MapInfo::MAX_CHANNELS`], a bad or repeated name, maps of different sizes, or maps above
/// `LARGE_PHOTO_PIXELS` (4 MP; the windowed analysis of large photos does not take maps);
/// otherwise as [`crate::analyze_with`].
pub fn analyze_maps_with_progress(
    maps: &[MapExample],
    params: &AnalysisParams,
    progress: &mut dyn Progress,
) -> Result<Material> {
    // Known names are stored canonically (`rough` as `roughness`, docs/METHOD.md §18.5), so that
    // every tool finds the map by one name.
    let maps = canonical_names(maps)?;
    // A map named `normal` is not analysed: pistex makes normals from the height's gradient. It is
    // fitted against the height map, so that rendered normal maps match its strength and
    // convention.
    let normal = maps.iter().find(|m| m.name == NORMAL);
    let maps: Vec<MapExample> = maps.iter().filter(|m| m.name != NORMAL).cloned().collect();
    let maps = maps.as_slice();
    let first = maps.first().ok_or_else(|| Error::InvalidMap {
        name: String::new(),
        problem: "list is empty: a material needs at least one map (besides `normal`)".into(),
    })?;
    check_maps(maps)?;
    let normal_map = normal.map(|n| fit_to_height(maps, n)).transpose()?;
    if maps.len() == 1 && normal_map.is_none() {
        let texture = super::analyze_with_progress(&first.example, params, progress)?;
        return Material::from_model(texture.model().clone());
    }
    params.validate()?;
    let example = &first.example;
    let bands = band_count(example, params)?;
    let window = effective_window(example, params.window);
    let tile = Tile::shared(params.seed, params.tile_size, Dims::Two, params.noise)?;
    let counts: Vec<usize> = maps.iter().map(MapExample::channels).collect();
    let values = map_values(maps, &counts);
    let axes = principal_axes(&values);
    let fit = Fit::new(example, params, bands, tile.variance(), window, None)?;
    let n = axes.len();
    let (channels, spectral, decorrelated) = fit_channels(&fit, &values, &axes, progress)?;
    let anisotropy = shared_anisotropy(example, params, bands, fit.window, &spectral)?;
    let (w, h) = (example.width() as usize, example.height() as usize);
    let target = coherence(&decorrelated, w, h, bands, fit.window)?;
    // One layer for every map, from all the decorrelated channels (docs/METHOD.md §21.6); the
    // Gaussian material below is fitted without it, so that dropping it gives `off`'s.
    let layer = super::structure::material_layer(
        &maps[albedo_index(maps)].example,
        &decorrelated,
        &channels,
        params,
    )?;
    drop(decorrelated);
    let model = Model {
        format: MATERIAL_FORMAT,
        maps: Some(map_infos(maps, &counts, &values)),
        band_coherence: Some(target.iter().map(|m| factor(m.clone(), n)).collect()),
        normal_map,
        ..super::model(example, params, channels, anisotropy, None)
    };
    let material = Material::from_model(model)?;
    let material = correct_coherence(material, &target, &axes, [w, h], bands, fit.window)?;
    match layer {
        None => Ok(material),
        Some(layer) => Material::from_model(Model {
            format: STRUCTURE_FORMAT,
            structure: Some(layer),
            ..material.model().clone()
        }),
    }
}

/// The map whose statistics decide `--structure auto` for a material (docs/METHOD.md §21.6): the
/// one named `albedo`, else the first colour map, else the first map.
fn albedo_index(maps: &[MapExample]) -> usize {
    maps.iter()
        .position(|m| m.name == "albedo")
        .or_else(|| maps.iter().position(|m| m.channels() == 3))
        .unwrap_or(0)
}

/// Each decorrelated channel's fit, as a photo's channel: the channels, their values scaled for
/// the shared angular profile, and the decorrelated values.
#[allow(
    clippy::type_complexity,
    reason = "three parallel lists, one entry per channel"
)]
fn fit_channels(
    fit: &Fit<'_>,
    values: &[Vec<f64>],
    axes: &[Vec<f64>],
    progress: &mut dyn Progress,
) -> Result<(Vec<Channel>, Vec<Vec<f64>>, Vec<Vec<f64>>)> {
    let n = axes.len();
    let mut channels = Vec::with_capacity(n);
    let mut spectral = Vec::with_capacity(n);
    let mut decorrelated = Vec::with_capacity(n);
    for (c, axis) in axes.iter().enumerate() {
        let d = project(values, axis);
        let (weights, transfer, z) = fit.channel(c, &d)?;
        decorrelated.push(d.clone());
        // As for a photo: the shared angular profile counts each channel by its variance.
        let scale = variance(&d).sqrt() / variance(&z).sqrt().max(f64::MIN_POSITIVE);
        spectral.push(z.iter().map(|v| v * scale).collect::<Vec<f64>>());
        channels.push(Channel {
            axis: axis.iter().map(|&a| a as f32).collect(),
            weights,
            weights_3d: None,
            transfer,
            sigma: None,
            range: Some(observed_range(d.iter().copied())),
        });
        progress.report(Stage::Analyze, c as u64 + 1, n as u64);
    }
    Ok((channels, spectral, decorrelated))
}

/// The transfer curves bend the noise's correlations (most for a skewed, coarsely quantised
/// map): render, measure, and move each band's coherence by what the render missed
/// (docs/METHOD.md §18.2), [`COHERENCE_ITERATIONS`] times.
fn correct_coherence(
    mut material: Material,
    target: &[DMatrix<f64>],
    axes: &[Vec<f64>],
    [w, h]: [usize; 2],
    bands: usize,
    window: Window,
) -> Result<Material> {
    let n = axes.len();
    let mut asked = target.to_vec();
    for _ in 0..COHERENCE_ITERATIONS {
        let measured = rendered_coherence(&material, axes, w, h, bands, window)?;
        let mut model = material.model().clone();
        let factors = asked
            .iter_mut()
            .zip(target)
            .zip(&measured)
            .map(|((a, t), m)| {
                *a += t - m;
                factor(a.clone(), n)
            })
            .collect();
        model.band_coherence = Some(factors);
        material = Material::from_model(model)?;
    }
    Ok(material)
}

/// The fit of the photographed normal map `normal` to the set's `height` map.
fn fit_to_height(maps: &[MapExample], normal: &MapExample) -> Result<NormalFit> {
    let height = maps
        .iter()
        .find(|m| m.name == "height")
        .ok_or_else(|| Error::InvalidMap {
            name: NORMAL.into(),
            problem: "is fitted to the `height` map, and there is none: give one (pistex makes normals from the height)".into(),
        })?;
    fit_normal_map(&height.example, &normal.example)
}

/// The model's entry of each map: its name, channel count and the observed range of each of its
/// channels (`values`: every map's channels in order, `counts` per map).
fn map_infos(maps: &[MapExample], counts: &[usize], values: &[Vec<f64>]) -> Vec<MapInfo> {
    let mut start = 0;
    maps.iter()
        .zip(counts)
        .map(|(m, &k)| {
            let [lo, hi]: [Vec<f32>; 2] = [0, 1].map(|b| {
                (start..start + k)
                    .map(|j| observed_range(values[j].iter().copied())[b])
                    .collect()
            });
            start += k;
            MapInfo {
                name: m.name.clone(),
                channels: k as u32,
                range: [lo, hi],
            }
        })
        .collect()
}

/// Rounds of the coherence correction.
const COHERENCE_ITERATIONS: usize = 1;

/// [`coherence`] of the decorrelated channels of a `w × h` render of `material` (the analysed
/// photo's size and frame).
fn rendered_coherence(
    material: &Material,
    axes: &[Vec<f64>],
    w: usize,
    h: usize,
    bands: usize,
    window: Window,
) -> Result<Vec<DMatrix<f64>>> {
    let frame = crate::texture::Frame::new(w as u32, h as u32);
    let out = material.render(&frame)?;
    let k = material.outputs();
    let d: Vec<Vec<f64>> = axes
        .iter()
        .map(|axis| {
            out.chunks_exact(k)
                .map(|px| px.iter().zip(axis).map(|(&v, &a)| a * f64::from(v)).sum())
                .collect()
        })
        .collect();
    coherence(&d, w, h, bands, window)
}

/// The maps with each known name in its canonical form ([`MapName::canonical`]); two maps that
/// name the same map (`rough` and `roughness`) are an error.
fn canonical_names(maps: &[MapExample]) -> Result<Vec<MapExample>> {
    let mut out: Vec<MapExample> = Vec::with_capacity(maps.len());
    for m in maps {
        let name = MapName::canonical(&m.name).to_owned();
        if let Some(j) = out.iter().position(|o| o.name == name)
            && maps[j].name != m.name
        {
            return Err(Error::InvalidMap {
                name: m.name.clone(),
                problem: format!(
                    "and `{}` both name the map `{name}`: give it once",
                    maps[j].name
                ),
            });
        }
        out.push(MapExample::new(name, m.example.clone()));
    }
    Ok(out)
}

/// Names valid and distinct, sizes equal, counts and pixels within the limits.
fn check_maps(maps: &[MapExample]) -> Result<()> {
    let bad = |m: &MapExample, problem: String| Error::InvalidMap {
        name: m.name.clone(),
        problem,
    };
    if maps.len() > MapInfo::MAX_MAPS {
        return Err(bad(
            &maps[MapInfo::MAX_MAPS],
            format!(
                "is one too many: a material has at most {} maps",
                MapInfo::MAX_MAPS
            ),
        ));
    }
    let first = &maps[0];
    let (w, h) = (first.example.width(), first.example.height());
    for (i, m) in maps.iter().enumerate() {
        if !MapInfo::is_valid_name(&m.name) {
            return Err(bad(
                m,
                "has a name that is not 1 to 32 ASCII letters, digits, '_' or '-'".into(),
            ));
        }
        if maps[..i].iter().any(|o| o.name == m.name) {
            return Err(bad(m, "is given twice".into()));
        }
        let (mw, mh) = (m.example.width(), m.example.height());
        if (mw, mh) != (w, h) {
            return Err(bad(
                m,
                format!(
                    "is {mw}x{mh} px but map `{}` is {w}x{h}: the maps of a material must be the same size",
                    first.name
                ),
            ));
        }
    }
    if maps.len() > 1 && u64::from(w) * u64::from(h) > LARGE_PHOTO_PIXELS {
        return Err(bad(
            first,
            format!(
                "is {w}x{h} px: maps of a material may have at most {} megapixels for now (downscale them)",
                LARGE_PHOTO_PIXELS >> 20
            ),
        ));
    }
    let channels: usize = maps.iter().map(MapExample::channels).sum();
    if channels > MapInfo::MAX_CHANNELS {
        return Err(bad(
            first,
            format!(
                "and the other maps have {channels} channels together; at most {}",
                MapInfo::MAX_CHANNELS
            ),
        ));
    }
    Ok(())
}

/// Every channel of every map as one vector of the pixels' values: RGB maps give three, grey
/// maps one (their R).
fn map_values(maps: &[MapExample], counts: &[usize]) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for (m, &k) in maps.iter().zip(counts) {
        for j in 0..k {
            out.push(m.example.pixels().iter().map(|p| f64::from(p[j])).collect());
        }
    }
    out
}

/// The principal axes of the channels' covariance, by decreasing eigenvalue (ties keep the
/// channel order), each signed so that its components sum to a positive number (or, if the sum
/// is below 1e-6 in magnitude, its largest-magnitude component is positive). Deterministic: part
/// of the model (docs/METHOD.md §18.1).
fn principal_axes(values: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = values.len();
    let len = values[0].len().max(1) as f64;
    let means: Vec<f64> = values.iter().map(|v| v.iter().sum::<f64>() / len).collect();
    let mut cov = DMatrix::<f64>::zeros(n, n);
    for a in 0..n {
        for b in a..n {
            let s: f64 = values[a]
                .iter()
                .zip(&values[b])
                .map(|(x, y)| (x - means[a]) * (y - means[b]))
                .sum::<f64>()
                / len;
            cov[(a, b)] = s;
            cov[(b, a)] = s;
        }
    }
    let eig = SymmetricEigen::new(cov);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        eig.eigenvalues[b]
            .total_cmp(&eig.eigenvalues[a])
            .then(a.cmp(&b))
    });
    order
        .iter()
        .map(|&i| {
            let mut v: DVector<f64> = eig.eigenvectors.column(i).into_owned();
            let sum = v.sum();
            let flip = if sum.abs() >= 1e-6 {
                sum < 0.0
            } else {
                v[v.iamax()] < 0.0
            };
            if flip {
                v = -v;
            }
            v.iter().copied().collect()
        })
        .collect()
}

/// The decorrelated channel of `axis`: `Σ_j axis_j · values_j` per pixel.
fn project(values: &[Vec<f64>], axis: &[f64]) -> Vec<f64> {
    let mut d = vec![0.0f64; values[0].len()];
    for (v, &a) in values.iter().zip(axis) {
        for (d, &x) in d.iter_mut().zip(v) {
            *d += a * x;
        }
    }
    d
}

/// Smallest eigenvalue a band's coherence matrix keeps: an estimate that is not positive definite
/// (a nearly deterministic pair of channels) is lifted to it before its factor is taken.
const MIN_COHERENCE_EIGENVALUE: f64 = 1e-3;

/// Per band, the coherence matrix of the channels `z` (docs/METHOD.md §18.2): the band's cross
/// power of channels `a` and `b`, `(P(a + b) − P(a) − P(b))/2`, over `√(P(a) P(b))`.
fn coherence(
    z: &[Vec<f64>],
    width: usize,
    height: usize,
    bands: usize,
    window: Window,
) -> Result<Vec<DMatrix<f64>>> {
    let n = z.len();
    let powers: Vec<Vec<f64>> = z
        .iter()
        .map(|v| band_powers(v, width, height, bands, window))
        .collect::<Result<_>>()?;
    let mut r = vec![DMatrix::<f64>::identity(n, n); bands];
    for a in 0..n {
        for b in 0..a {
            let sum: Vec<f64> = z[a].iter().zip(&z[b]).map(|(x, y)| x + y).collect();
            let p = band_powers(&sum, width, height, bands, window)?;
            for (i, m) in r.iter_mut().enumerate() {
                let den = (powers[a][i] * powers[b][i]).sqrt();
                let v = if den > 0.0 {
                    (0.5 * (p[i] - powers[a][i] - powers[b][i]) / den).clamp(-1.0, 1.0)
                } else {
                    0.0
                };
                m[(a, b)] = v;
                m[(b, a)] = v;
            }
        }
    }
    Ok(r)
}

/// The lower-triangular factor `L` (`R = L Lᵀ`) of a coherence estimate `m` (unit diagonal),
/// lifted to be positive definite; row-major lower triangle, rows renormalised to unit length so
/// that each channel keeps its power.
pub(crate) fn factor(m: DMatrix<f64>, n: usize) -> Vec<f32> {
    let eig = SymmetricEigen::new(m);
    let lifted = eig.eigenvalues.map(|v| v.max(MIN_COHERENCE_EIGENVALUE));
    let mut p = &eig.eigenvectors * DMatrix::from_diagonal(&lifted) * eig.eigenvectors.transpose();
    let d: Vec<f64> = (0..n).map(|k| p[(k, k)].sqrt()).collect();
    for a in 0..n {
        for b in 0..n {
            p[(a, b)] /= d[a] * d[b];
        }
    }
    let l = Cholesky::new(p).map_or_else(|| DMatrix::identity(n, n), |c| c.l());
    let mut out = Vec::with_capacity(n * (n + 1) / 2);
    for a in 0..n {
        let norm = (0..=a).map(|e| l[(a, e)].powi(2)).sum::<f64>().sqrt();
        out.extend((0..=a).map(|e| (l[(a, e)] / norm) as f32));
    }
    out
}

/// The coherence matrix `R = L Lᵀ` of a band's packed lower-triangular factor `l` (`n` channels,
/// as [`factor`] writes it).
pub(crate) fn coherence_of_factor(l: &[f32], n: usize) -> DMatrix<f64> {
    let at = |r: usize, e: usize| {
        if e <= r {
            f64::from(l[r * (r + 1) / 2 + e])
        } else {
            0.0
        }
    };
    let lm = DMatrix::from_fn(n, n, at);
    &lm * lm.transpose()
}
