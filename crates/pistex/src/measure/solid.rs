//! The 3D gains of a solid texture: refitted so that planar slices hold the 2D texture's octave
//! powers (docs/METHOD.md §10, docs/FORMAT.md §7).

use super::fit::{LEGACY_COARSE_RIDGE, leakage_weights_with, nnls};
use super::leakage::{Precision, leakage_matrix_at, slice_leakage_matrix_at};
use super::render::{PlaneNoise, SliceNoise};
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
}

impl SolidNoise {
    /// The plain 3D gain of a band of 2D gain `g`: `g · σ_N(2D)/σ_N(3D)`, which gives the 3D band
    /// the 2D band's variance.
    #[must_use]
    pub fn plain_gain(&self, g: f32) -> f32 {
        g * (self.sigma2_2d / self.sigma2_3d).sqrt() as f32
    }
}

/// 3D gains for the 2D band gains `gains`: the powers `T_j = Σ_i L2[j][i] g_i² σ_N²(2D)` the 2D bands
/// give a `2^(b+1)`-pixel render (`b = min(bands, SOLID_FIT_BANDS)`, 32 to 2048 px), refitted by NNLS
/// through the leakage `L3` of planar slices of 3D bands (bands up to
/// `SLICE_REFERENCE_BAND` rendered, slices at two depths). Bands beyond
/// `SOLID_FIT_BANDS`, and
/// all bands of a channel without gain, keep [`SolidNoise::plain_gain`].
///
/// # Errors
/// [`crate::Error::InvalidParam`] for a tile size that is not valid.
pub fn solid_gains(gains: &[f32], noise: &SolidNoise) -> Result<Vec<f32>> {
    let plain: Vec<f32> = gains.iter().map(|&g| noise.plain_gain(g)).collect();
    let b = gains.len().min(SOLID_FIT_BANDS);
    if b == 0 || gains.iter().all(|&g| g == 0.0) {
        return Ok(plain);
    }
    // One octave larger than the bands need, so that the window's main lobe biases the coarse
    // bands' leakage less.
    let (size, precision) = if noise.legacy {
        (1u32 << b.max(4), Precision::Standard)
    } else {
        (refit_size(b), Precision::Fine)
    };
    // The 2D side as the analysis measures it; the slices more finely (their leakage spreads
    // over more octaves): measured on rock at 2048², finer 2D leakage put band 5 0.8 dB off.
    let l2 = leakage_matrix_at(
        [size, size],
        b,
        PlaneNoise {
            tile_size: noise.tile_size,
            tiling: noise.tiling,
            kind: noise.kind,
        },
        Window::Hann,
        Precision::Standard,
    )?;
    let slices = SliceNoise {
        tile_size_3d: noise.tile_size_3d,
        phase_gain: noise.phase_gain,
        tiling: noise.tiling_3d,
        kind: noise.kind,
    };
    let l3 = slice_leakage_matrix_at(size, b, slices, Window::Hann, precision)?;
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
