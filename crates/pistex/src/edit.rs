//! Frequency-based editing (paper fig. 10c) and morphing (fig. 12) of models.
//!
//! Both work on the numbers of a [`Model`] (a photo's or a material's, docs/METHOD.md §18.4) and
//! return a new, validated model.

use nalgebra::{DMatrix, Matrix3, Rotation3, UnitQuaternion};

use crate::error::{Error, Result};
use crate::histogram::{TransferCurve, quantile_levels};
use crate::model::{Channel, MapInfo, Model, Transfer};
use crate::noise::{Dims, Tile};

/// An edit of a model's bands, contrast and orientation. Operations apply in the order: band
/// gains, low-pass, high-pass, contrast, anisotropy strength, rotation.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Edit {
    /// `(band, gain)`: multiply band `band`'s weight by `gain` (≥ 0) in every channel.
    pub band_gains: Vec<(usize, f32)>,
    /// Keep bands `B` and coarser: zero every band finer than `B` (bands `0..B`).
    pub lowpass: Option<usize>,
    /// Keep bands `B` and finer: zero every band coarser than `B`.
    pub highpass: Option<usize>,
    /// Scale every channel's deviation from its median by this factor (> 0).
    pub contrast: Option<f32>,
    /// Scale the angular profiles' coefficients by this factor (≥ 0, docs/METHOD.md §16.4): 0
    /// makes the texture isotropic, 1 leaves it, 2 doubles its direction contrast in dB. No effect
    /// on an isotropic model.
    pub anisotropy: Option<f32>,
    /// Turn the texture's orientation by this many degrees (from `+x` towards `+y`, y down, as
    /// `pistex compare` reports directions): the angular profiles rotate exactly. No effect on an
    /// isotropic model.
    pub rotate: Option<f64>,
}

fn invalid(name: &'static str, value: f64, range: &'static str) -> Error {
    Error::InvalidParam { name, value, range }
}

/// σ_N² of the model's 2D tile.
fn tile_variance(model: &Model) -> Result<f64> {
    Ok(Tile::shared(model.seed, model.tile_size, Dims::Two, model.noise)?.variance())
}

/// Fixes each quantile channel's σ at its current value, so that later weight changes scale the
/// bands themselves instead of being normalised away.
fn pin_sigma(model: &mut Model) -> Result<()> {
    let sigma2 = tile_variance(model)?;
    for ch in &mut model.channels {
        let natural = ch.natural_sigma(sigma2);
        // A channel without variance (all weights zero) has nothing to pin: σ must be > 0.
        if matches!(ch.transfer, Transfer::Quantiles(_)) && ch.sigma.is_none() && natural > 0.0 {
            ch.sigma = Some(natural);
        }
    }
    Ok(())
}

/// Applies `edit` to `model`, a photo's or a material's. A material's band gains, filters and
/// contrast act on each decorrelated channel as on a photo's; its band coherence, map names and
/// fitted normal map are kept.
///
/// A band gain of `g` multiplies that band's amplitude by `g` before the histogram map: its energy
/// changes by `20·log10(g)` dB and the other bands keep theirs (with histogram matching exactly so
/// only where the map is linear).
///
/// # Errors
/// [`Error::InvalidParam`] for a band beyond the model's, a negative or non-finite gain, or a
/// contrast that is not a finite number > 0; [`Error::InvalidModel`] if the result is not valid;
/// [`Error::StructuredModel`] for a model with a structure layer (its fine detail is the photo's,
/// not bands a gain could scale).
pub fn apply(model: &Model, edit: &Edit) -> Result<Model> {
    model.validate()?;
    refuse_structure(model, "editing")?;
    let bands = model.bands();
    let mut out = model.clone();
    pin_sigma(&mut out)?;
    let gains = band_gains(edit, bands)?;
    for ch in &mut out.channels {
        for (w, g) in ch.weights.iter_mut().zip(&gains) {
            *w *= g;
        }
        // The solid's weights come from a refit of the 2D ones: refitted again on first 3D use
        // (or by `Texture::with_weights_3d`).
        ch.weights_3d = None;
    }
    if let Some(c) = edit.contrast {
        apply_contrast(&mut out, c)?;
    }
    apply_direction(&mut out, edit)?;
    out.validate()?;
    Ok(out)
}

/// The gain of each of the model's `bands` bands: the product of `edit`'s band gains, zero below
/// its low-pass band and above its high-pass band.
fn band_gains(edit: &Edit, bands: usize) -> Result<Vec<f32>> {
    let mut gains = vec![1.0f32; bands];
    for &(band, g) in &edit.band_gains {
        if band >= bands {
            return Err(invalid("band", band as f64, "a band of the model"));
        }
        if !(g.is_finite() && g >= 0.0) {
            return Err(invalid("gain", f64::from(g), "finite numbers >= 0"));
        }
        gains[band] *= g;
    }
    if let Some(b) = edit.lowpass {
        if b >= bands {
            return Err(invalid("lowpass", b as f64, "a band of the model"));
        }
        gains[..b].iter_mut().for_each(|g| *g = 0.0);
    }
    if let Some(b) = edit.highpass {
        if b >= bands {
            return Err(invalid("highpass", b as f64, "a band of the model"));
        }
        gains[b + 1..].iter_mut().for_each(|g| *g = 0.0);
    }
    Ok(gains)
}

/// Scales every channel's values by the contrast `c` around their median (quantiles and range, or
/// a Gaussian channel's weights), and the colour clamp (a material's map clamps) around the
/// medians' output.
fn apply_contrast(out: &mut Model, c: f32) -> Result<()> {
    if !(c.is_finite() && c > 0.0) {
        return Err(invalid("contrast", f64::from(c), "finite numbers > 0"));
    }
    let mut center = vec![0.0f32; out.outputs()];
    for ch in &mut out.channels {
        let median = match &mut ch.transfer {
            Transfer::Quantiles(q) => {
                let k = q.len();
                let median = 0.5 * (q[(k - 1) / 2] + q[k / 2]);
                q.iter_mut().for_each(|v| *v = median + c * (*v - median));
                median
            }
            Transfer::Gaussian { mean } => {
                ch.weights.iter_mut().for_each(|w| *w *= c);
                *mean
            }
        };
        if let Some(r) = &mut ch.range {
            *r = r.map(|v| median + c * (v - median));
        }
        for (k, v) in center.iter_mut().enumerate() {
            *v += ch.axis[k] * median;
        }
    }
    // The colour clamp widens (or narrows) with the channels, around their medians' colour.
    if let Some(range) = &mut out.rgb_range {
        for bound in range.iter_mut() {
            for (k, v) in bound.iter_mut().enumerate() {
                *v = center[k] + c * (*v - center[k]);
            }
        }
    }
    // So do a material's map clamps, output by output.
    if let Some(maps) = &mut out.maps {
        let mut start = 0;
        for m in maps.iter_mut() {
            for bound in &mut m.range {
                for (k, v) in bound.iter_mut().enumerate() {
                    *v = center[start + k] + c * (*v - center[start + k]);
                }
            }
            start += m.channels as usize;
        }
    }
    Ok(())
}

/// `edit`'s anisotropy factor and rotation applied to the model's angular profile.
fn apply_direction(out: &mut Model, edit: &Edit) -> Result<()> {
    if let Some(a) = edit.anisotropy {
        if !(a.is_finite() && a >= 0.0) {
            return Err(invalid("anisotropy", f64::from(a), "finite numbers >= 0"));
        }
        out.anisotropy = out
            .anisotropy
            .as_ref()
            .map(|p| p.scaled(f64::from(a)))
            .filter(|p| !p.is_isotropic());
    }
    if let Some(deg) = edit.rotate {
        if !deg.is_finite() {
            return Err(invalid("rotate", deg, "finite angles in degrees"));
        }
        out.anisotropy = out.anisotropy.as_ref().map(|p| p.rotated(deg));
    }
    Ok(())
}

/// The channel's knot values at the `k` knots of [`quantile_levels`]: its own quantiles
/// (resampled through its curve if it has another count), or `mean + σ z` for a Gaussian channel.
fn knots(ch: &Channel, sigma2: f64, k: usize) -> Vec<f32> {
    match &ch.transfer {
        Transfer::Quantiles(q) if q.len() == k => q.clone(),
        Transfer::Quantiles(q) => {
            let curve = TransferCurve::new(q);
            quantile_levels(k)
                .iter()
                .map(|&z| curve.eval(z as f32))
                .collect()
        }
        Transfer::Gaussian { mean } => {
            let s = ch.natural_sigma(sigma2) as f32;
            quantile_levels(k)
                .iter()
                .map(|&z| mean + s * z as f32)
                .collect()
        }
    }
}

/// The rotation whose columns are the model's three axes.
fn rotation(model: &Model) -> Matrix3<f32> {
    Matrix3::from_fn(|r, c| model.channels[c].axis[r])
}

/// `b`'s channels reordered and their signs flipped to be as close as possible to `a`'s axes (the
/// proper rotation with the smallest angle to `a`'s): `(permutation, signs)`.
fn align(a: &Matrix3<f32>, b: &Matrix3<f32>) -> ([usize; 3], [f32; 3]) {
    const PERMS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut best = ([0, 1, 2], [1.0; 3], f32::NEG_INFINITY);
    for p in PERMS {
        for bits in 0..8u32 {
            let s = [0, 1, 2].map(|i| if bits >> i & 1 == 1 { -1.0 } else { 1.0 });
            let m = Matrix3::from_fn(|r, c| s[c] * b[(r, p[c])]);
            if m.determinant() < 0.0 {
                continue;
            }
            let trace = (a.transpose() * m).trace();
            if trace > best.2 {
                best = (p, s, trace);
            }
        }
    }
    (best.0, best.1)
}

/// Channel `ch` with its value negated: mirrored quantiles, negated mean.
fn negated(ch: &Channel) -> Channel {
    let mut out = ch.clone();
    out.axis = ch.axis.iter().map(|v| -v).collect();
    out.transfer = match &ch.transfer {
        Transfer::Quantiles(q) => Transfer::Quantiles(q.iter().rev().map(|v| -v).collect()),
        Transfer::Gaussian { mean } => Transfer::Gaussian { mean: -mean },
    };
    out.range = ch.range.map(|[lo, hi]| [-hi, -lo]);
    out
}

/// The model between `a` (t = 0) and `b` (t = 1).
///
/// Weights and quantiles are interpolated linearly (bands of different counts padded with zero
/// weights, quantiles of different counts resampled, a Gaussian channel turned into its
/// quantiles); each channel's σ is that of the interpolated weights (times the lerp of the ends'
/// edit factors), so the noise keeps unit variance. The colour rotation is
/// interpolated by quaternion slerp after `b`'s axes are reordered and their signs flipped to be as
/// close to `a`'s as possible, so that colours do not swing through unrelated hues. Noise (seed,
/// tiles, tiling) is `a`'s for t < 1; t = 0 returns `a` and t = 1 returns `b` exactly.
///
/// Two materials (docs/METHOD.md §18.4) must have the same maps (in any order: `b`'s are put in
/// `a`'s order). Their channels are matched by their axes (a permutation and signs), the axes are
/// lerped and made orthonormal again (the nearest rotation), each band's coherence matrix is
/// lerped and factored again, and the maps' clamps and the normal strength are lerped.
///
/// # Errors
/// [`Error::InvalidParam`] for t outside `0..=1` or models with different channel counts (grey
/// against colour); [`Error::InvalidModel`] for a material against a photo's model, or materials
/// with different maps; [`Error::StructuredModel`] for models with a structure layer.
pub fn morph(a: &Model, b: &Model, t: f32) -> Result<Model> {
    refuse_structure(a, "morphing")?;
    refuse_structure(b, "morphing")?;
    check_morph(a, b, t)?;
    if t == 0.0 {
        return Ok(a.clone());
    }
    if t == 1.0 {
        return Ok(b.clone());
    }
    if a.maps.is_some() {
        return morph_material(a, &in_map_order(a, b), t);
    }
    let sigma2 = [tile_variance(a)?, tile_variance(b)?];
    let (b_channels, axes) = aligned(a, b, t);
    let channels = a
        .channels
        .iter()
        .zip(&b_channels)
        .zip(axes)
        .map(|((ca, cb), axis)| morph_channel([ca, cb], axis.to_vec(), t, sigma2))
        .collect();
    let rgb_range = match (a.rgb_range, b.rgb_range) {
        (Some(x), Some(y)) => Some(lerp_rgb_range(x, y, t)),
        _ => None,
    };
    // The angular profiles' coefficients lerp: the log power of every direction moves linearly
    // (an isotropic end counts as zeros, docs/METHOD.md §16.4).
    let anisotropy =
        crate::model::Anisotropy::lerp(a.anisotropy.as_ref(), b.anisotropy.as_ref(), f64::from(t))
            .filter(|p| !p.is_isotropic());
    let out = Model {
        channels,
        example_size: a.example_size,
        rgb_range,
        anisotropy,
        ..a.clone()
    };
    out.validate()?;
    Ok(out)
}

/// [`morph`]'s checks of its arguments: two photos' models or two materials with the same maps,
/// of the same channel count and noise, `t` in `0..=1`.
fn check_morph(a: &Model, b: &Model, t: f32) -> Result<()> {
    a.validate()?;
    b.validate()?;
    check_same_maps(a, b)?;
    if !(0.0..=1.0).contains(&t) {
        return Err(invalid("t", f64::from(t), "0..=1"));
    }
    if a.channels.len() != b.channels.len() {
        return Err(invalid(
            "channels",
            b.channels.len() as f64,
            "the same channel count in both models (grey with grey, colour with colour)",
        ));
    }
    if a.noise != b.noise {
        // The bands of the two kinds are different functions: no interpolation between them keeps
        // the band powers (docs/METHOD.md §13.2).
        return Err(Error::InvalidModel {
            field: "noise".into(),
            problem: format!(
                "= {:?} in the second model, {:?} in the first: morphing needs the same noise",
                b.noise.name(),
                a.noise.name()
            ),
        });
    }
    Ok(())
}

/// The colour clamp between `x` (t = 0) and `y` (t = 1), bound by bound.
fn lerp_rgb_range(x: [[f32; 3]; 2], y: [[f32; 3]; 2], t: f32) -> [[f32; 3]; 2] {
    [0, 1].map(|e| [0, 1, 2].map(|k| lerp_f32(x[e][k], y[e][k], t)))
}

/// `b`'s channels in `a`'s order and orientation, and the colour axes at `t`: the quaternion slerp
/// of the two rotations (colour), or the lerp of the two grey axes.
fn aligned(a: &Model, b: &Model, t: f32) -> (Vec<Channel>, Vec<[f32; 3]>) {
    if a.channels.len() != 3 {
        let (x, y) = (&a.channels[0].axis, &b.channels[0].axis);
        let v = [0, 1, 2].map(|k| (1.0 - t) * x[k] + t * y[k]);
        return (b.channels.clone(), vec![v]);
    }
    let (ra, rb) = (rotation(a), rotation(b));
    let (perm, signs) = align(&ra, &rb);
    let chans = matched_channels(b, &perm, &signs);
    let rb_aligned = Matrix3::from_fn(|r, c| chans[c].axis[r]);
    let qa = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(ra));
    let qb = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rb_aligned));
    let r = qa.slerp(&qb, t).to_rotation_matrix();
    let m = r.matrix();
    let axes = (0..3).map(|c| [m[(0, c)], m[(1, c)], m[(2, c)]]).collect();
    (chans, axes)
}

/// One channel at `t` between the aligned channels `[ca, cb]` (tile variances `sigma2`): weights
/// lerped, and the means (both Gaussian) or the knots of the transfer curves lerped.
fn morph_channel(c: [&Channel; 2], axis: Vec<f32>, t: f32, sigma2: [f64; 2]) -> Channel {
    let [ca, cb] = c;
    let lerp = |x: f32, y: f32| lerp_f32(x, y, t);
    let range = match (ca.range, cb.range) {
        (Some(x), Some(y)) => Some([lerp(x[0], y[0]), lerp(x[1], y[1])]),
        _ => None,
    };
    let bands = ca.weights.len().max(cb.weights.len());
    let w = |ch: &Channel, i: usize| ch.weights.get(i).copied().unwrap_or(0.0);
    let weights: Vec<f32> = (0..bands).map(|i| lerp(w(ca, i), w(cb, i))).collect();
    let quantiles = match (&ca.transfer, &cb.transfer) {
        (Transfer::Gaussian { mean: ma }, Transfer::Gaussian { mean: mb }) => {
            return Channel {
                axis,
                weights,
                weights_3d: None,
                transfer: Transfer::Gaussian {
                    mean: lerp(*ma, *mb),
                },
                sigma: None,
                range,
            };
        }
        (Transfer::Quantiles(q), _) | (_, Transfer::Quantiles(q)) => q.len(),
    };
    let (qa, qb) = (
        knots(ca, sigma2[0], quantiles),
        knots(cb, sigma2[1], quantiles),
    );
    let q = qa.iter().zip(&qb).map(|(&x, &y)| lerp(x, y)).collect();
    // σ follows the interpolated weights: σ(t) = sqrt(σ_N² Σ w_i(t)²) times the lerp of each end's
    // σ over its natural σ (1 unless an edit pinned it), so z = M/σ keeps unit variance mid-way
    // (docs/METHOD.md §13.2). Lerping σ itself lost up to 1 − 1/√2 of it for disjoint spectra.
    let ratio = |ch: &Channel, s2: f64| {
        let natural = ch.natural_sigma(s2);
        match ch.sigma {
            Some(s) if natural > 0.0 => s / natural,
            _ => 1.0,
        }
    };
    let (ra, rb) = (ratio(ca, sigma2[0]), ratio(cb, sigma2[1]));
    let natural: f64 = {
        let sum_w2: f64 = weights.iter().map(|&w| f64::from(w).powi(2)).sum();
        (sigma2[0] * sum_w2).sqrt()
    };
    let t = f64::from(t);
    let pinned = ca.sigma.is_some() || cb.sigma.is_some();
    let sigma = pinned.then_some(natural * ((1.0 - t) * ra + t * rb));
    Channel {
        axis,
        weights,
        weights_3d: None,
        transfer: Transfer::Quantiles(q),
        sigma: sigma.filter(|s| *s > 0.0),
        range,
    }
}

/// `(1 − t)·x + t·y`.
fn lerp_f32(x: f32, y: f32, t: f32) -> f32 {
    (1.0 - t) * x + t * y
}

/// An error unless `a` and `b` are both photos' models or both materials with the same maps (the
/// same names and channel counts, in any order).
fn check_same_maps(a: &Model, b: &Model) -> Result<()> {
    let names = |m: &[MapInfo]| {
        let mut v: Vec<String> = m
            .iter()
            .map(|m| format!("{} ({})", m.name, m.channels))
            .collect();
        v.sort();
        v
    };
    let list = |m: &[MapInfo]| {
        m.iter()
            .map(|m| m.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match (&a.maps, &b.maps) {
        (None, None) => Ok(()),
        (Some(x), Some(y)) if names(x) == names(y) => Ok(()),
        (Some(x), Some(y)) => Err(Error::InvalidModel {
            field: "maps".into(),
            problem: format!(
                "differ: {} in the first material, {} in the second; morphing needs the same maps",
                list(x),
                list(y)
            ),
        }),
        (Some(x), None) | (None, Some(x)) => Err(Error::InvalidModel {
            field: "maps".into(),
            problem: format!(
                "are in one model only: the {} is a material ({}), the {} a photo's model; morphing needs two materials with the same maps or two photos' models",
                if a.maps.is_some() { "first" } else { "second" },
                list(x),
                if a.maps.is_some() { "second" } else { "first" },
            ),
        }),
    }
}

/// The material `b` with its maps (its outputs: axis entries, map clamps) in `a`'s order.
fn in_map_order(a: &Model, b: &Model) -> Model {
    let (Some(ma), Some(mb)) = (&a.maps, &b.maps) else {
        return b.clone();
    };
    let start = |maps: &[MapInfo], i: usize| -> usize {
        maps[..i].iter().map(|m| m.channels as usize).sum()
    };
    // For each output of `a`, the output of `b` with the same map and channel.
    let mut from = Vec::new();
    let mut maps = Vec::new();
    for m in ma {
        let j = mb.iter().position(|o| o.name == m.name).unwrap_or(0);
        let s = start(mb, j);
        from.extend(s..s + m.channels as usize);
        maps.push(mb[j].clone());
    }
    let mut out = b.clone();
    for ch in &mut out.channels {
        ch.axis = from.iter().map(|&k| ch.axis[k]).collect();
    }
    out.maps = Some(maps);
    out
}

/// For each channel of `a`, the channel of `b` whose axis is closest (largest `|a·b|`, matched
/// greedily, best pair first) and its sign; the signs make the two bases equally handed.
fn match_channels(a: &Model, b: &Model) -> (Vec<usize>, Vec<f32>) {
    let n = a.channels.len();
    let dot = |i: usize, j: usize| -> f32 {
        a.channels[i]
            .axis
            .iter()
            .zip(&b.channels[j].axis)
            .map(|(x, y)| x * y)
            .sum()
    };
    let mut pairs: Vec<(usize, usize, f32)> = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| (i, j, dot(i, j)))
        .collect();
    pairs.sort_by(|x, y| {
        y.2.abs()
            .total_cmp(&x.2.abs())
            .then((x.0, x.1).cmp(&(y.0, y.1)))
    });
    let (mut perm, mut signs) = (vec![usize::MAX; n], vec![1.0f32; n]);
    let mut used = vec![false; n];
    for (i, j, d) in pairs {
        if perm[i] == usize::MAX && !used[j] {
            perm[i] = j;
            used[j] = true;
            signs[i] = if d < 0.0 { -1.0 } else { 1.0 };
        }
    }
    // The lerp of two bases of opposite handedness passes through a singular one: flip the
    // least aligned channel.
    let da = DMatrix::from_fn(n, n, |r, c| f64::from(a.channels[c].axis[r])).determinant();
    let db = DMatrix::from_fn(n, n, |r, c| {
        f64::from(signs[c] * b.channels[perm[c]].axis[r])
    })
    .determinant();
    if da * db < 0.0 {
        let worst = (0..n)
            .min_by(|&x, &y| dot(x, perm[x]).abs().total_cmp(&dot(y, perm[y]).abs()))
            .unwrap_or(0);
        signs[worst] = -signs[worst];
    }
    (perm, signs)
}

/// The channels of `b` in the order `perm` (channel `c` is `b`'s `perm[c]`), each negated where
/// its sign in `signs` is negative.
fn matched_channels(b: &Model, perm: &[usize], signs: &[f32]) -> Vec<Channel> {
    perm.iter()
        .zip(signs)
        .map(|(&p, &s)| {
            let ch = &b.channels[p];
            if s < 0.0 { negated(ch) } else { ch.clone() }
        })
        .collect()
}

/// [`morph`] of two materials with the same maps in the same order, `0 < t < 1`.
fn morph_material(a: &Model, b: &Model, t: f32) -> Result<Model> {
    let sigma2 = [tile_variance(a)?, tile_variance(b)?];
    let n = a.channels.len();
    let (perm, signs) = match_channels(a, b);
    let b_channels = matched_channels(b, &perm, &signs);
    // The nearest rotation (the polar factor U Vᵀ) to the lerp of the two bases.
    let outputs = a.outputs();
    let lerped = DMatrix::from_fn(outputs, n, |r, c| {
        f64::from(lerp_f32(a.channels[c].axis[r], b_channels[c].axis[r], t))
    });
    let svd = lerped.svd(true, true);
    let axes = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => u * v_t,
        _ => {
            return Err(invalid(
                "t",
                f64::from(t),
                "a t where the bases can be blended",
            ));
        }
    };
    let channels = a
        .channels
        .iter()
        .zip(&b_channels)
        .enumerate()
        .map(|(c, (ca, cb))| {
            let axis = (0..outputs).map(|r| axes[(r, c)] as f32).collect();
            morph_channel([ca, cb], axis, t, sigma2)
        })
        .collect();
    let band_coherence = morph_coherence(a, b, (&perm, &signs), t);
    let maps = match (&a.maps, &b.maps) {
        (Some(x), Some(y)) => Some(
            x.iter()
                .zip(y)
                .map(|(mx, my)| MapInfo {
                    range: [0, 1].map(|e| {
                        mx.range[e]
                            .iter()
                            .zip(&my.range[e])
                            .map(|(&p, &q)| lerp_f32(p, q, t))
                            .collect()
                    }),
                    ..mx.clone()
                })
                .collect(),
        ),
        _ => a.maps.clone(),
    };
    let strength = |m: &Model| {
        m.normal_map
            .map_or(crate::Material::DEFAULT_NORMAL_STRENGTH, |f| f.strength)
    };
    let normal_map = a.normal_map.or(b.normal_map).map(|f| crate::NormalFit {
        strength: lerp_f32(strength(a), strength(b), t),
        ..f
    });
    let anisotropy =
        crate::model::Anisotropy::lerp(a.anisotropy.as_ref(), b.anisotropy.as_ref(), f64::from(t))
            .filter(|p| !p.is_isotropic());
    let out = Model {
        channels,
        maps,
        band_coherence,
        normal_map,
        anisotropy,
        ..a.clone()
    };
    out.validate()?;
    Ok(out)
}

/// Each band's coherence between `a` (t = 0) and `b` (t = 1, its channels matched to `a`'s by
/// `(perm, signs)`): the lerp of the two matrices `R = L Lᵀ` (identity where a model has no
/// factor for the band), factored again as the analysis factors it (docs/METHOD.md §18.2).
fn morph_coherence(
    a: &Model,
    b: &Model,
    (perm, signs): (&[usize], &[f32]),
    t: f32,
) -> Option<Vec<Vec<f32>>> {
    use crate::analysis::maps::{coherence_of_factor, factor};
    let n = a.channels.len();
    let (la, lb) = (a.band_coherence.as_ref(), b.band_coherence.as_ref());
    let bands = la.map_or(0, Vec::len).max(lb.map_or(0, Vec::len));
    if bands == 0 {
        return None;
    }
    let matrix = |l: Option<&Vec<Vec<f32>>>, i: usize| {
        l.and_then(|l| l.get(i))
            .map_or_else(|| DMatrix::identity(n, n), |f| coherence_of_factor(f, n))
    };
    let t = f64::from(t);
    Some(
        (0..bands)
            .map(|i| {
                let ra = matrix(la, i);
                let rb = matrix(lb, i);
                let m = DMatrix::from_fn(n, n, |r, c| {
                    let s = f64::from(signs[r] * signs[c]);
                    (1.0 - t) * ra[(r, c)] + t * s * rb[(perm[r], perm[c])]
                });
                factor(m, n)
            })
            .collect(),
    )
}

/// [`Error::StructuredModel`] for a model with a structure layer.
fn refuse_structure(model: &Model, what: &'static str) -> Result<()> {
    if model.structure.is_some() {
        return Err(Error::StructuredModel { what });
    }
    Ok(())
}
