//! The 3D gains of a solid texture: refitted so that planar slices hold the 2D texture's octave
//! powers (docs/METHOD.md §10, docs/FORMAT.md §7).

use super::fit::leakage_weights;
use super::leakage::{leakage_matrix, slice_leakage_matrix};
use crate::error::Result;
use crate::noise::Tiling;
use crate::params::Window;

/// Bands beyond this count keep the plain 3D gains (their slices hold too few coefficients to
/// measure at a size the fit can afford).
pub const SOLID_FIT_BANDS: usize = 10;

/// The noise a texture's 2D and 3D gains apply to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidNoise {
    /// Edge of the 2D tile.
    pub tile_size: u32,
    /// Tiling of the 2D bands.
    pub tiling: Tiling,
    /// Edge of the 3D tile.
    pub tile_size_3d: u32,
    /// σ_N² of the 2D tile.
    pub sigma2_2d: f64,
    /// σ_N² of the 3D tile.
    pub sigma2_3d: f64,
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
/// give a `2^b`-pixel render (`b = min(bands, SOLID_FIT_BANDS)`, at least 16 px), refitted by NNLS
/// through the leakage `L3` of planar slices of 3D bands. Bands beyond [`SOLID_FIT_BANDS`], and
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
    let size = 1u32 << b.max(4);
    let l2 = leakage_matrix(size, size, b, noise.tile_size, noise.tiling, Window::Hann)?;
    let l3 = slice_leakage_matrix(size, b, noise.tile_size_3d, Window::Hann)?;
    let target: Vec<f64> = (0..b)
        .map(|j| {
            (0..b)
                .map(|i| l2[j][i] * f64::from(gains[i]).powi(2) * noise.sigma2_2d)
                .sum()
        })
        .collect();
    let mut out = leakage_weights(&target, &l3, noise.sigma2_3d)?;
    out.extend_from_slice(&plain[b..]);
    Ok(out)
}
