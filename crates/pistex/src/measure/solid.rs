//! The 3D gains of a solid texture: refitted so that planar slices hold the 2D texture's octave
//! powers (docs/METHOD.md §10, docs/FORMAT.md §7).

use super::fit::{LEGACY_COARSE_RIDGE, leakage_weights_with, nnls};
use super::leakage::{Leakage, Precision, leakage_matrix_at, slice_leakage_matrix_at};
use super::render::{PlaneNoise, SliceNoise};
use super::spectrum::natural_bands;
use crate::error::Result;
use crate::noise::{NoiseKind, Tiling};
use crate::params::Window;

/// Bands beyond this count keep the plain 3D gains (their slices hold too few coefficients to
/// measure at a size the fit can afford).
pub(crate) const SOLID_FIT_BANDS: usize = 10;

/// The noise a texture's 2D and 3D gains apply to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidNoise {
    /// Edge of the 2D tile.
    pub tile_size: u32,
    /// Tiling of the 2D bands.
    pub tiling: Tiling,
    /// How the 2D and 3D tiles are made.
    pub kind: NoiseKind,
    /// Edge of the 3D tile.
    pub tile_size_3d: u32,
    /// σ_N² of the 2D tile.
    pub sigma2_2d: f64,
    /// σ_N² of the 3D tile.
    pub sigma2_3d: f64,
    /// Whether 3D bands are divided by their variance at the sampling phase
    /// ([`crate::SolidOptions::phase_gain`]).
    pub phase_gain: bool,
    /// Tiling of the 3D bands.
    pub tiling_3d: Tiling,
    /// The refit of models written before `SolidOptions` (`2^b`-pixel renders, coarser bands from
    /// sub-images of band 3, slices at one depth), kept so that they render as before.
    pub legacy: bool,
    /// Which refit of a model with [`crate::SolidOptions`] ([`crate::SolidOptions::refit`]): 1 or
    /// 2 (ignored when `legacy`).
    pub refit: u32,
}

impl SolidNoise {
    /// The plain 3D gain of a band of 2D gain `g`: `g · σ_N(2D)/σ_N(3D)`, which gives the 3D band
    /// the 2D band's variance.
    #[must_use]
    pub fn plain_gain(&self, g: f32) -> f32 {
        g * (self.sigma2_2d / self.sigma2_3d).sqrt() as f32
    }
}

/// 3D gains for the 2D band gains `gains`, by the refit `noise` names (docs/METHOD.md §10.1).
/// Refit 2: the octaves 0–6 of a `REFIT_2_SIZE` render, see `refit_2`. Refit 1 (and the legacy
/// refit): the powers `T_j = Σ_i L2[j][i] g_i² σ_N²(2D)` the 2D bands give a `2^(b+1)`-pixel render
/// (`b = min(bands, SOLID_FIT_BANDS)`, 32 to 2048 px), refitted by NNLS through the leakage `L3`
/// of planar slices of 3D bands (bands up to `SLICE_REFERENCE_BAND` rendered, slices at two
/// depths); bands beyond `SOLID_FIT_BANDS` keep [`SolidNoise::plain_gain`]. A channel without
/// gain keeps the plain gains.
///
/// # Errors
/// [`crate::Error::InvalidParam`] for a tile size that is not valid.
pub fn solid_gains(gains: &[f32], noise: &SolidNoise) -> Result<Vec<f32>> {
    let plain: Vec<f32> = gains.iter().map(|&g| noise.plain_gain(g)).collect();
    let b = gains.len().min(SOLID_FIT_BANDS);
    if b == 0 || gains.iter().all(|&g| g == 0.0) {
        return Ok(plain);
    }
    if !noise.legacy && noise.refit >= 2 {
        return refit_2(gains, noise, plain);
    }
    // One octave larger than the bands need, so that the window's main lobe biases the coarse
    // bands' leakage less.
    let (size, precision) = if noise.legacy {
        (1u32 << b.max(4), Precision::Standard)
    } else {
        (refit_size(b), Precision::Fine)
    };
    let (l2, l3) = leakage_pair(noise, size, b, precision)?;
    let target: Vec<f64> = (0..b)
        .map(|j| {
            (0..b)
                .map(|i| l2[j][i] * f64::from(gains[i]).powi(2) * noise.sigma2_2d)
                .sum()
        })
        .collect();
    let mut out = if noise.legacy {
        leakage_weights_with(&target, &l3, noise.sigma2_3d, LEGACY_COARSE_RIDGE)?
    } else {
        let v0: Vec<f64> = plain[..b]
            .iter()
            .map(|&g| f64::from(g).powi(2) * noise.sigma2_3d)
            .collect();
        refit(&target, &l3, &v0)?
            .into_iter()
            .map(|v| (v.max(0.0) / noise.sigma2_3d).sqrt() as f32)
            .collect()
    };
    out.extend_from_slice(&plain[b..]);
    Ok(out)
}

/// The leakage matrices of a refit: `L2` of the 2D bands and `L3` of slices of the 3D bands, for
/// `bands` octaves of `size²` renders (Hann window). The 2D side as the analysis measures it; the
/// slices at `precision` (their leakage spreads over more octaves): measured on rock at 2048²,
/// finer 2D leakage put band 5 0.8 dB off.
fn leakage_pair(
    noise: &SolidNoise,
    size: u32,
    bands: usize,
    precision: Precision,
) -> Result<(Leakage, Leakage)> {
    let plane = PlaneNoise {
        tile_size: noise.tile_size,
        tiling: noise.tiling,
        kind: noise.kind,
    };
    let l2 = leakage_matrix_at(
        [size, size],
        bands,
        plane,
        Window::Hann,
        Precision::Standard,
    )?;
    let slices = SliceNoise {
        tile_size_3d: noise.tile_size_3d,
        phase_gain: noise.phase_gain,
        tiling: noise.tiling_3d,
        kind: noise.kind,
    };
    let l3 = slice_leakage_matrix_at(size, bands, slices, Window::Hann, precision)?;
    Ok((l2, l3))
}

/// Edge of the renders the leakage of refit 2 is measured on (docs/METHOD.md §10.1).
pub(crate) const REFIT_2_SIZE: u32 = 1024;
/// Octaves of a `REFIT_2_SIZE` render whose powers refit 2 matches (bands 0–6): octave 7 of such a
/// render holds a few DFT bins, and its small target vetoed the bands above it (grass, §10.1).
pub(crate) const REFIT_2_ROWS: usize = 7;
/// Weight of the rows that keep each fitted band near its plain variance in refit 2: small, so
/// that it only decides what the octaves leave free (a band can be zero where that fits best).
pub(crate) const REFIT_2_RIDGE: f64 = 1e-4;
/// Reweighting rounds of refit 2 after its first, relative, fit.
pub(crate) const REFIT_2_REWEIGHTS: usize = 6;

/// Refit 2 (docs/METHOD.md §10.1): the 3D variances of bands `0..REFIT_2_ROWS` that bring the
/// octaves of a slice of a `REFIT_2_SIZE` render as close as non-negative gains can to the 2D
/// texture's, in relative terms; coarser bands keep the plain gain.
fn refit_2(gains: &[f32], noise: &SolidNoise, plain: Vec<f32>) -> Result<Vec<f32>> {
    let size = REFIT_2_SIZE;
    let measured = natural_bands(size, size) as usize;
    let cols = gains.len().min(measured);
    let b = gains.len().min(REFIT_2_ROWS);
    let (l2, l3) = leakage_pair(noise, size, measured, Precision::Fine)?;
    let v_plain = |i: usize| f64::from(plain[i]).powi(2) * noise.sigma2_3d;
    let target: Vec<f64> = (0..b)
        .map(|j| {
            (0..cols)
                .map(|i| l2[j][i] * f64::from(gains[i]).powi(2) * noise.sigma2_2d)
                .sum()
        })
        .collect();
    // What the bands that keep their plain gain put in the fitted octaves.
    let fixed: Vec<f64> = (0..b)
        .map(|j| (b..cols).map(|i| l3[j][i] * v_plain(i)).sum())
        .collect();
    let floor = target.iter().copied().fold(0.0, f64::max) * 1e-12;
    // Each octave's row is divided by `sqrt(S_j T_j)` (S_j: the slice's power at the previous
    // solution; T_j at the first), so that a slice twice too strong costs what one half as strong
    // does: `Σ_j (S_j − T_j)² / (S_j T_j)`, by iteratively reweighted NNLS.
    let mut scale = target.clone();
    let mut v = Vec::new();
    for _ in 0..=REFIT_2_REWEIGHTS {
        let mut a = Vec::new();
        let mut rhs = Vec::new();
        for j in 0..b {
            let (t, s) = (target[j], scale[j]);
            if t > floor && s > 0.0 {
                let d = (s * t).sqrt();
                a.extend((0..b).map(|i| l3[j][i] / d));
                rhs.push((t - fixed[j]) / d);
            }
        }
        let ridge = REFIT_2_RIDGE.sqrt();
        for i in 0..b {
            let vp = v_plain(i);
            if vp > 0.0 {
                a.extend((0..b).map(|k| if k == i { ridge / vp } else { 0.0 }));
                rhs.push(ridge);
            }
        }
        v = nnls(&a, rhs.len(), b, &rhs)?;
        for j in 0..b {
            let s: f64 = fixed[j] + (0..b).map(|i| l3[j][i] * v[i]).sum::<f64>();
            scale[j] = s.max(target[j] * 1e-3);
        }
    }
    let mut out: Vec<f32> = v
        .into_iter()
        .map(|v| (v.max(0.0) / noise.sigma2_3d).sqrt() as f32)
        .collect();
    out.extend_from_slice(&plain[b..]);
    Ok(out)
}

/// Edge of the renders the leakage of a `b`-band refit is measured on: `2^(b+1)`, clamped to 32 …
/// 2048 px (docs/METHOD.md §10.1).
pub(super) fn refit_size(b: usize) -> u32 {
    1u32 << (b + 1).clamp(5, 11)
}

/// Weight of the rows that pull each 3D band's variance towards its plain value in the refit, in
/// the same relative units as the fit: a band twice its plain variance costs as much as missing an
/// octave by `sqrt(SOLID_RIDGE)` = 10%.
pub(crate) const SOLID_RIDGE: f64 = 0.01;

/// Band variances `v ≥ 0` with `Σ_i L3[j][i] v_i ≈ T_j` in relative terms (rows divided by `T_j`),
/// each pulled towards `v0_i` by a ridge row of weight `SOLID_RIDGE` (relative to `v0_i`): where the
/// slices cannot hold the 2D spectrum exactly (a band's slices leak into coarser octaves that the
/// target leaves no room for), the fit compromises across bands instead of zeroing one.
fn refit(target: &[f64], l3: &[Vec<f64>], v0: &[f64]) -> Result<Vec<f64>> {
    let n = target.len();
    let floor = target.iter().copied().fold(0.0, f64::max) * 1e-12;
    let mut a = Vec::new();
    let mut b = Vec::new();
    for (j, &t) in target.iter().enumerate() {
        if t > floor {
            a.extend((0..n).map(|i| l3[j][i] / t));
            b.push(1.0);
        }
    }
    let ridge = SOLID_RIDGE.sqrt();
    for (i, &v) in v0.iter().enumerate() {
        if v > 0.0 {
            a.extend((0..n).map(|k| if k == i { ridge / v } else { 0.0 }));
            b.push(ridge);
        }
    }
    nnls(&a, b.len(), n, &b)
}

/// The octave powers of the best planar slice any isotropic 3D field can give for the 2D octave
/// powers `target` (band `j` = radii `[2^-(j+2), 2^-(j+1)]` cycles per pixel, as
/// [`crate::measure::band_powers`] splits them): the bound a solid texture's slices are measured
/// against (docs/METHOD.md §10.4).
///
/// A thin 3D shell of radius `K` and power `E` slices (Abel projection) into the 2D radial density
/// `E / (2πK √(K² − k²))` for `k < K`, so the share it puts in the annulus `[a, b]` is
/// `(√(K² − a²) − √(K² − b²)) / K`. One shell at each octave's upper edge (the radius that puts
/// the most of its power in its own octave: 86.6%) per band, combined by non-negative least
/// squares on relative errors (each row divided by `target_j`); bands of zero target are left out
/// of the fit. Bands coarser than the last do not reach finer ones, so what the shells put below
/// the last band is not counted: pass the bands to be matched (not `band_powers`' last band, which
/// also collects everything coarser).
///
/// # Errors
/// [`crate::Error::InvalidParam`] if `target` is empty.
pub fn best_slice_powers(target: &[f64]) -> Result<Vec<f64>> {
    let n = target.len();
    if n == 0 {
        return Err(crate::Error::InvalidParam {
            name: "target",
            value: 0.0,
            range: "at least one band",
        });
    }
    // share[j][i]: the part of shell i (radius 2^-(i+1)) that lands in band j.
    let edge = |j: usize| 0.5f64.powi(j as i32 + 1);
    let share = |j: usize, i: usize| -> f64 {
        if j < i {
            return 0.0;
        }
        let k = edge(i);
        let hi = edge(j).min(k);
        let lo = edge(j + 1);
        ((k * k - lo * lo).max(0.0).sqrt() - (k * k - hi * hi).max(0.0).sqrt()) / k
    };
    let floor = target.iter().copied().fold(0.0, f64::max) * 1e-12;
    let rows: Vec<usize> = (0..n).filter(|&j| target[j] > floor).collect();
    let mut a = Vec::with_capacity(rows.len() * n);
    for &j in &rows {
        a.extend((0..n).map(|i| share(j, i) / target[j]));
    }
    let v = nnls(&a, rows.len(), n, &vec![1.0; rows.len()])?;
    Ok((0..n)
        .map(|j| (0..n).map(|i| share(j, i) * v[i]).sum())
        .collect())
}
