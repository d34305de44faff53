//! Analysis: from an example photo to a [`Model`] (METHOD §3–6).
//!
//! Pipeline: PCA colour basis → per decorrelated channel: quantile samples and rank Gaussianization
//! (with histogram matching) → octave band powers of the channel (paper eq. 13) → band weights
//! (paper eq. 12).

pub mod fit;
pub mod quality;
pub mod spectrum;
pub mod validate;

use crate::color::ColorBasis;
use crate::error::{Error, Result};
use crate::example::Example;
use crate::histogram::{gaussianize, quantile_samples};
use crate::model::{Channel, FORMAT, Model, Transfer};
use crate::noise::Tile;
use crate::params::AnalysisParams;
use crate::progress::{Progress, Stage};
use crate::texture::Texture;

pub use fit::band_weights;
pub use spectrum::{Window, band_of, band_powers, natural_bands};

/// Smallest accepted example edge in pixels: below it the coarsest bands hold a handful of DFT bins.
pub const MIN_EXAMPLE_SIZE: u32 = 16;

/// Analyses `example` with default parameters; see [`analyze_with`].
///
/// # Errors
/// As [`analyze_with`].
pub fn analyze(example: &Example) -> Result<Texture> {
    analyze_with(example, &AnalysisParams::default())
}

/// Analyses `example` into a procedural texture.
///
/// # Errors
/// [`Error::InvalidParam`] for out-of-range parameters, [`Error::ExampleTooSmall`] below
/// [`MIN_EXAMPLE_SIZE`], [`Error::TooManyBands`] if more bands are asked for than the size supports.
pub fn analyze_with(example: &Example, params: &AnalysisParams) -> Result<Texture> {
    analyze_with_progress(example, params, &mut ())
}

/// As [`analyze_with`], reporting channels done to `progress` ([`Stage::Analyze`]).
///
/// # Errors
/// As [`analyze_with`].
pub fn analyze_with_progress(
    example: &Example,
    params: &AnalysisParams,
    progress: &mut dyn Progress,
) -> Result<Texture> {
    let model = fit_model(example, params, progress)?;
    Texture::from_model(model)
}

fn fit_model(
    example: &Example,
    params: &AnalysisParams,
    progress: &mut dyn Progress,
) -> Result<Model> {
    params.validate()?;
    let (w, h) = (example.width(), example.height());
    if w < MIN_EXAMPLE_SIZE || h < MIN_EXAMPLE_SIZE {
        return Err(Error::ExampleTooSmall {
            width: w,
            height: h,
            min: MIN_EXAMPLE_SIZE,
        });
    }
    let max_bands = natural_bands(w, h).min(AnalysisParams::MAX_BANDS);
    let bands = params.bands.unwrap_or(max_bands);
    if bands > max_bands {
        return Err(Error::TooManyBands {
            bands,
            max: max_bands,
            width: w,
            height: h,
        });
    }
    let sigma2 = Tile::new_2d(params.seed, params.tile_size).variance();
    let basis = ColorBasis::fit(example.pixels());
    let nc = basis.channels();
    let mut values: Vec<Vec<f64>> = vec![Vec::with_capacity(example.pixels().len()); nc];
    for p in example.pixels() {
        for (c, v) in basis.decorrelate(*p).into_iter().enumerate() {
            values[c].push(v);
        }
    }
    let mut channels = Vec::with_capacity(nc);
    for (c, d) in values.iter().enumerate() {
        let (signal, transfer) = if params.histogram {
            let q = quantile_samples(d, params.quantiles as usize);
            (gaussianize(d), Transfer::Quantiles(q))
        } else {
            let mean = d.iter().sum::<f64>() / d.len() as f64;
            (d.clone(), Transfer::Gaussian { mean: mean as f32 })
        };
        let powers = band_powers(
            &signal,
            w as usize,
            h as usize,
            bands as usize,
            Window::None,
        );
        channels.push(Channel {
            axis: basis.axes()[c],
            weights: band_weights(&powers, sigma2),
            transfer,
        });
        progress.report(Stage::Analyze, c as u64 + 1, nc as u64);
    }
    Ok(Model {
        format: FORMAT,
        seed: params.seed,
        tile_size: params.tile_size,
        tile_size_3d: params.tile_size_3d,
        tiling: params.tiling,
        example_size: [w, h],
        channels,
    })
}

/// Reads an image file and analyses it.
///
/// # Errors
/// [`Error::Io`] or [`Error::Image`] if the file cannot be read or decoded, then as [`analyze_with`].
#[cfg(feature = "image")]
pub fn analyze_path(path: impl AsRef<std::path::Path>, params: &AnalysisParams) -> Result<Texture> {
    let image = image::ImageReader::open(path)?
        .with_guessed_format()?
        .decode()?;
    analyze_with(&Example::from_image(&image)?, params)
}
