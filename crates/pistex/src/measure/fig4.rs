//! The paper's fig. 4 experiment: noise made with known random weights, analysed again.

use super::fit::{band_weights, leakage_weights};
use super::leakage::leakage_matrix;
use super::render::PlaneNoise;
use super::render::noise_image;
use super::spectrum::{band_powers, natural_bands};
use crate::error::{Error, Result};
use crate::noise::{Dims, NoiseKind, STREAM_VALIDATE, SplitMix64, Tile, Tiling};
use crate::params::{AnalysisParams, Window};

/// Smallest image edge of [`fig4`].
pub const FIG4_MIN_SIZE: u32 = 16;
/// Largest image edge of [`fig4`].
pub const FIG4_MAX_SIZE: u32 = 4096;
/// Most seeds (realisations) of [`fig4`].
pub const FIG4_MAX_SEEDS: u32 = 1000;

/// One band of a [`Fig4Report`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Fig4Band {
    /// Band index, 0 the finest.
    pub band: usize,
    /// Mean over seeds of the true weight.
    pub true_mean: f64,
    /// Eq. 12 as written ([`crate::Estimator::Paper`]): mean over seeds of the estimated weight.
    pub paper_mean: f64,
    /// Eq. 12: mean over seeds of `|estimated − true| / true`.
    pub paper_error: f64,
    /// Leakage-corrected NNLS ([`crate::Estimator::Leakage`]): mean estimated weight.
    pub leakage_mean: f64,
    /// Leakage-corrected NNLS: mean absolute relative error.
    pub leakage_error: f64,
}

/// Result of [`fig4`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Fig4Report {
    /// Edge of the square noise images in pixels.
    pub size: u32,
    /// Number of seeds (realisations).
    pub seeds: u32,
    /// Tiling of the noise images.
    pub tiling: Tiling,
    /// How the noise tiles are made.
    pub noise: NoiseKind,
    /// Per band.
    pub bands: Vec<Fig4Band>,
}

/// Runs the fig. 4 experiment: for seeds `0..seeds`, draw band weights uniformly in `[0.2, 1]`
/// (stream 4 of the seed, docs/FORMAT.md §1), render a `size × size` grey noise image at scale 1
/// with the default tile of `noise` and the given tiling, estimate the weights again by eq. 12 and by the
/// leakage-corrected NNLS (leakage measured on noise of another seed), and compare.
///
/// # Errors
/// [`Error::InvalidParam`] if `size` is outside [`FIG4_MIN_SIZE`]`..=`[`FIG4_MAX_SIZE`] or `seeds`
/// is outside `1..=`[`FIG4_MAX_SEEDS`].
pub fn fig4(size: u32, seeds: u32, tiling: Tiling, noise: NoiseKind) -> Result<Fig4Report> {
    check_fig4(size, seeds)?;
    let bands = natural_bands(size, size) as usize;
    let tile_size = AnalysisParams::DEFAULT_TILE_SIZE;
    let plane = PlaneNoise {
        tile_size,
        tiling,
        kind: noise,
    };
    let leakage = leakage_matrix(size, size, bands, plane, Window::None)?;
    let mut sums = vec![[0.0; 5]; bands];
    for seed in 0..u64::from(seeds) {
        fig4_seed(seed, (size, bands), plane, &leakage, &mut sums)?;
    }
    let n = f64::from(seeds);
    Ok(Fig4Report {
        size,
        seeds,
        tiling,
        noise,
        bands: sums
            .into_iter()
            .enumerate()
            .map(|(band, s)| Fig4Band {
                band,
                true_mean: s[0] / n,
                paper_mean: s[1] / n,
                paper_error: s[2] / n,
                leakage_mean: s[3] / n,
                leakage_error: s[4] / n,
            })
            .collect(),
    })
}

/// [`fig4`]'s checks of `size` and `seeds`.
fn check_fig4(size: u32, seeds: u32) -> Result<()> {
    if !(FIG4_MIN_SIZE..=FIG4_MAX_SIZE).contains(&size) {
        return Err(Error::InvalidParam {
            name: "size",
            value: f64::from(size),
            range: "16..=4096",
        });
    }
    if !(1..=FIG4_MAX_SEEDS).contains(&seeds) {
        return Err(Error::InvalidParam {
            name: "seeds",
            value: f64::from(seeds),
            range: "1..=1000",
        });
    }
    Ok(())
}

/// [`fig4`]'s realisation `seed` of `bands` bands at `size × size` with `plane`'s noise, added to
/// `sums` per band: the true weight, eq. 12's and its relative error, the leakage-corrected
/// NNLS's (with `leakage`) and its relative error.
fn fig4_seed(
    seed: u64,
    (size, bands): (u32, usize),
    plane: PlaneNoise,
    leakage: &[Vec<f64>],
    sums: &mut [[f64; 5]],
) -> Result<()> {
    let PlaneNoise {
        tile_size,
        tiling,
        kind: noise,
    } = plane;
    let mut rng = SplitMix64::new(seed, STREAM_VALIDATE);
    let weights: Vec<f32> = (0..bands)
        .map(|_| (0.2 + 0.8 * rng.next_f64()) as f32)
        .collect();
    let tile = Tile::shared(seed, tile_size, Dims::Two, noise)?;
    let values = noise_image(seed, &tile, tiling, &weights, size, size);
    let powers = band_powers(&values, size as usize, size as usize, bands, Window::None)?;
    let paper = band_weights(&powers, tile.variance());
    let corrected = leakage_weights(&powers, leakage, tile.variance())?;
    for (b, s) in sums.iter_mut().enumerate() {
        let t = f64::from(weights[b]);
        let (e, l) = (f64::from(paper[b]), f64::from(corrected[b]));
        s[0] += t;
        s[1] += e;
        s[2] += (e - t).abs() / t;
        s[3] += l;
        s[4] += (l - t).abs() / t;
    }
    Ok(())
}
