//! Analysis: from an example photo to a [`Model`] (docs/METHOD.md §4–7).
//!
//! Pipeline: PCA colour basis → per decorrelated channel: quantile samples and rank Gaussianization
//! (with histogram matching) → octave band powers of the channel (paper eq. 13) → band weights
//! (paper eq. 12, or the leakage-corrected fit).

mod large;
pub(crate) mod maps;
mod normal;
mod structure;

pub use maps::{analyze_maps, analyze_maps_with_progress};
pub use normal::fit_normal_map;

use std::sync::Arc;

use crate::color::ColorBasis;
use crate::error::{Error, Result};
use crate::example::Example;
use crate::histogram::{Ranked, TransferCurve};
use crate::measure::{
    LargePlan, LargeSpectra, Leakage, PlaneNoise, band_powers, band_profiles, band_weights,
    fit_anisotropy, large_band_profiles, leakage_matrix, leakage_weights, luminance, natural_bands,
    wraps_around,
};
use crate::model::{Channel, FORMAT, Model, STRUCTURE_FORMAT, SolidOptions, Transfer};
use crate::noise::{Dims, NoiseKind, Tile};
use crate::params::{AnalysisParams, Estimator, Window};
use crate::progress::{Progress, Stage};
use crate::texture::{Frame, Texture};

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
    let (model, tile) = fit_model(example, params, progress)?;
    model.validate()?;
    Ok(Texture::with_tile(model, tile))
}

fn fit_model(
    example: &Example,
    params: &AnalysisParams,
    progress: &mut dyn Progress,
) -> Result<(Model, Arc<Tile>)> {
    params.validate()?;
    let bands = band_count(example, params)?;
    let window = effective_window(example, params.window);
    let plan = LargePlan::new(example.width(), example.height(), bands, window);
    fit_planned(example, params, bands, window, plan, progress)
}

/// [`fit_model`] after validation, large photos measured by `plan` (docs/METHOD.md §4.4).
fn fit_planned(
    example: &Example,
    params: &AnalysisParams,
    bands: usize,
    window: Window,
    plan: Option<LargePlan>,
    progress: &mut dyn Progress,
) -> Result<(Model, Arc<Tile>)> {
    let tile = Tile::shared(params.seed, params.tile_size, Dims::Two, params.noise)?;
    if let Some(plan) = plan {
        let basis = ColorBasis::fit_chunked(example.pixels());
        let fit = Fit::new(example, params, bands, tile.variance(), window, Some(&plan))?;
        let model = fit_large(example, &basis, &fit, &plan, progress)?;
        return Ok((with_structure(example, &basis, model, params)?, tile));
    }
    let basis = ColorBasis::fit(example.pixels());
    let values = decorrelated_channels(example, &basis);
    let fit = Fit::new(example, params, bands, tile.variance(), window, None)?;
    let mut channels = Vec::with_capacity(values.len());
    let mut spectral = Vec::with_capacity(values.len());
    for (c, d) in values.iter().enumerate() {
        let (weights, transfer, z) = fit.channel(c, d)?;
        // The profile is shared: each channel's spectrum counts by its variance in the photo,
        // so that the Gaussianised (unit-variance) chroma channels do not dilute the luminance's
        // directions (docs/METHOD.md §16.1).
        let scale = variance(d).sqrt() / variance(&z).sqrt().max(f64::MIN_POSITIVE);
        spectral.push(z.iter().map(|v| v * scale).collect());
        channels.push(Channel {
            axis: basis.axes()[c].to_vec(),
            weights,
            weights_3d: None,
            transfer,
            sigma: None,
            range: Some(observed_range(d.iter().copied())),
        });
        progress.report(Stage::Analyze, c as u64 + 1, values.len() as u64);
    }
    let anisotropy = shared_anisotropy(example, params, bands, fit.window, &spectral)?;
    let rgb = Some(rgb_range(example));
    let model = model(example, params, channels, anisotropy, rgb);
    Ok((with_structure(example, &basis, model, params)?, tile))
}

/// `model` with the structure layer `params` ask for (docs/METHOD.md §21), in format 4 when it
/// has one.
fn with_structure(
    example: &Example,
    basis: &ColorBasis,
    mut model: Model,
    params: &AnalysisParams,
) -> Result<Model> {
    if let Some(layer) = structure::layer(example, basis, &model, params)? {
        model.structure = Some(layer);
        model.format = STRUCTURE_FORMAT;
    }
    Ok(model)
}

/// The angular profiles the channels share (docs/METHOD.md §16.1), fitted to their `spectral`
/// values (each channel scaled by its variance in the photo); `None` for Cook–DeRose noise or no
/// harmonics.
fn shared_anisotropy(
    example: &Example,
    params: &AnalysisParams,
    bands: usize,
    window: Window,
    spectral: &[Vec<f64>],
) -> Result<Option<crate::model::Anisotropy>> {
    if params.noise != NoiseKind::Isotropic || params.harmonics == 0 {
        return Ok(None);
    }
    Ok(fit_anisotropy(&band_profiles(
        spectral,
        example.width() as usize,
        example.height() as usize,
        bands,
        f64::from(params.noise.density()),
        window,
        params.harmonics as usize,
    )?))
}

/// The model of `example` analysed with `params` into `channels` and `anisotropy`, with the colour
/// clamp `rgb_range` (a photo's [`rgb_range`]; none for a material).
fn model(
    example: &Example,
    params: &AnalysisParams,
    channels: Vec<Channel>,
    anisotropy: Option<crate::model::Anisotropy>,
    rgb_range: Option<[[f32; 3]; 2]>,
) -> Model {
    Model {
        format: FORMAT,
        seed: params.seed,
        tile_size: params.tile_size,
        tile_size_3d: params.tile_size_3d,
        tiling: params.tiling,
        noise: params.noise,
        example_size: [example.width(), example.height()],
        channels,
        rgb_range,
        solid: Some(SolidOptions::DEFAULT),
        anisotropy,
        maps: None,
        band_coherence: None,
        normal_map: None,
        structure: None,
    }
}

/// [`fit_model`]'s channels and profile for a photo measured by `plan` (docs/METHOD.md §4.4): the
/// same steps, on the averaged periodograms of each channel instead of its full spectrum, one
/// channel's `f32` values in memory at a time.
fn fit_large(
    example: &Example,
    basis: &ColorBasis,
    fit: &Fit<'_>,
    plan: &LargePlan,
    progress: &mut dyn Progress,
) -> Result<Model> {
    let params = fit.params;
    let n = basis.channels();
    let mut channels = Vec::with_capacity(n);
    let mut spectral: Vec<(LargeSpectra, f64)> = Vec::with_capacity(n);
    let ch = large::Channels::new(example, basis);
    // One buffer of one value per pixel for every channel's passes.
    let mut buffer = Vec::new();
    let histograms = if params.histogram {
        ch.histograms()
    } else {
        Vec::new()
    };
    for c in 0..n {
        let (weights, transfer, spectra, weight) = if params.histogram {
            let counts = histograms.get(c).expect("one histogram per channel");
            fit_large_quantiles(&ch, c, counts, fit, plan, &mut buffer)?
        } else {
            fit_large_gaussian(&ch, c, fit, plan, &mut buffer)?
        };
        channels.push(Channel {
            axis: basis.axes()[c].to_vec(),
            weights,
            weights_3d: None,
            transfer,
            sigma: None,
            range: Some([ch.range[c][0] as f32, ch.range[c][1] as f32]),
        });
        spectral.push((spectra, weight));
        progress.report(Stage::Analyze, c as u64 + 1, n as u64);
    }
    let anisotropy = if params.noise == NoiseKind::Isotropic && params.harmonics > 0 {
        let pairs: Vec<(&LargeSpectra, f64)> = spectral.iter().map(|(s, w)| (s, *w)).collect();
        fit_anisotropy(&large_band_profiles(
            plan,
            &pairs,
            fit.bands,
            f64::from(params.noise.density()),
            params.harmonics as usize,
        ))
    } else {
        None
    };
    let rgb = Some(rgb_range(example));
    Ok(model(example, params, channels, anisotropy, rgb))
}

/// [`fit_large`]'s channel `c` with the histogram (`counts`): its weights (with the histogram
/// correction), quantiles, the spectra of its Gaussianised values and its weight in the profile.
fn fit_large_quantiles(
    ch: &large::Channels<'_>,
    c: usize,
    counts: &[u32],
    fit: &Fit<'_>,
    plan: &LargePlan,
    buffer: &mut Vec<f32>,
) -> Result<(Vec<f32>, Transfer, LargeSpectra, f64)> {
    let params = fit.params;
    let (_, variance) = ch.moments[c];
    let k = params.quantiles as usize;
    let q = ch.gaussianize_into(c, k, counts, buffer);
    let spectra = plan.spectra(buffer);
    let (_, var_z) = large::moments(buffer);
    let mut weights = fit.weights(&plan.band_powers(&spectra))?;
    if params.histogram_iterations > 0 {
        ch.values_into(c, buffer);
        let py = plan.band_powers(&plan.spectra(buffer));
        weights = fit.histogram_correction(weights, &q, &py, c)?;
    }
    // As in `fit_model`: the profile counts each channel by its variance in the photo.
    let weight = variance / var_z.sqrt().max(f64::MIN_POSITIVE).powi(2);
    Ok((weights, Transfer::Quantiles(q), spectra, weight))
}

/// [`fit_large`]'s channel `c` without the histogram: its weights scaled to its variance, its mean,
/// the spectra of its values and its weight in the profile (1).
fn fit_large_gaussian(
    ch: &large::Channels<'_>,
    c: usize,
    fit: &Fit<'_>,
    plan: &LargePlan,
    buffer: &mut Vec<f32>,
) -> Result<(Vec<f32>, Transfer, LargeSpectra, f64)> {
    let (mean, variance) = ch.moments[c];
    ch.values_into(c, buffer);
    let spectra = plan.spectra(buffer);
    let weights = fit.weights(&plan.band_powers(&spectra))?;
    let weights = scale_to_variance(&weights, variance, fit.sigma2);
    let transfer = Transfer::Gaussian { mean: mean as f32 };
    Ok((weights, transfer, spectra, 1.0))
}

/// `weights` all scaled by one factor so that the model's variance `σ_N² Σ w²` is `var`
/// (docs/METHOD.md §5.5).
fn scale_to_variance(weights: &[f32], var: f64, sigma2: f64) -> Vec<f32> {
    let model_var = sigma2 * weights.iter().map(|&w| f64::from(w).powi(2)).sum::<f64>();
    let scale = if model_var > 0.0 {
        (var / model_var).sqrt()
    } else {
        0.0
    };
    weights
        .iter()
        .map(|&w| (f64::from(w) * scale) as f32)
        .collect()
}

/// The variance of `values`.
fn variance(values: &[f64]) -> f64 {
    let mean = values.iter().sum::<f64>() / values.len().max(1) as f64;
    values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len().max(1) as f64
}

/// `[min, max]` of `values` (docs/METHOD.md §7.3: the transfer's clamp).
fn observed_range(values: impl Iterator<Item = f64>) -> [f32; 2] {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    [lo as f32, hi as f32]
}

/// The photo's RGB range `[[min r, g, b], [max r, g, b]]` (docs/METHOD.md §8: the output's clamp),
/// in one pass of parallel chunks (it was three passes on one thread).
fn rgb_range(example: &Example) -> [[f32; 3]; 2] {
    let merge = |[a, b]: [[f32; 3]; 2], [c, d]: [[f32; 3]; 2]| {
        [
            std::array::from_fn(|k| a[k].min(c[k])),
            std::array::from_fn(|k| b[k].max(d[k])),
        ]
    };
    let empty = [[f32::INFINITY; 3], [f32::NEG_INFINITY; 3]];
    let part = |px: &[[f32; 3]]| px.iter().fold(empty, |r, &p| merge(r, [p, p]));
    // The chunks' ranges merged in chunk order: the same range for any thread count (even where
    // `min` of −0 and +0 could give either).
    large::map_chunks(example.pixels(), large::CHUNK, part)
        .into_iter()
        .fold(empty, merge)
}

/// The number of bands to fit: the parameter's, or every band the example supports.
fn band_count(example: &Example, params: &AnalysisParams) -> Result<usize> {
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
    Ok(bands as usize)
}

/// The example's pixels in the decorrelated channels of `basis`, one vector per channel.
fn decorrelated_channels(example: &Example, basis: &ColorBasis) -> Vec<Vec<f64>> {
    let mut values = vec![Vec::with_capacity(example.pixels().len()); basis.channels()];
    for p in example.pixels() {
        for (c, v) in basis.decorrelate(*p).into_iter().enumerate() {
            values[c].push(v);
        }
    }
    values
}

/// The window the example's spectrum is measured through: [`Window::Auto`] resolves to none for a
/// photo that wraps around (no border jump to keep out) and Hann for one that does not.
fn effective_window(example: &Example, window: Window) -> Window {
    if window != Window::Auto {
        return window;
    }
    let (w, h) = (example.width() as usize, example.height() as usize);
    if wraps_around(&luminance(example.pixels()), w, h) {
        Window::None
    } else {
        Window::Hann
    }
}

/// What the weight fit of one example needs.
struct Fit<'a> {
    params: &'a AnalysisParams,
    window: Window,
    sigma2: f64,
    leakage: Option<Leakage>,
    size: [u32; 2],
    bands: usize,
}

/// Largest edge of the renders used by the histogram correction.
const CORRECTION_MAX_EDGE: u32 = 256;

impl<'a> Fit<'a> {
    fn new(
        example: &Example,
        params: &'a AnalysisParams,
        bands: usize,
        sigma2: f64,
        window: Window,
        plan: Option<&LargePlan>,
    ) -> Result<Self> {
        let (w, h) = (example.width(), example.height());
        let noise = PlaneNoise {
            tile_size: params.tile_size,
            tiling: params.tiling,
            kind: params.noise,
        };
        let leakage = match (params.estimator, plan) {
            (Estimator::Paper, _) => None,
            (Estimator::Leakage, Some(plan)) => Some(plan.leakage(noise)?),
            (Estimator::Leakage, None) => Some(leakage_matrix(w, h, bands, noise, window)?),
        };
        Ok(Self {
            params,
            window,
            sigma2,
            leakage,
            size: [w, h],
            bands,
        })
    }

    /// Weights and transfer of decorrelated channel `c` with values `d`, and the values whose
    /// spectrum the weights were fitted to (Gaussianised with histogram matching, `d` without).
    fn channel(&self, c: usize, d: &[f64]) -> Result<(Vec<f32>, Transfer, Vec<f64>)> {
        if self.params.histogram {
            let ranked = Ranked::new(d);
            let q = ranked.quantiles(self.params.quantiles as usize);
            let z = ranked.gaussianize();
            let mut weights = self.weights(&self.powers(&z)?)?;
            if self.params.histogram_iterations > 0 {
                let py = self.powers(d)?;
                weights = self.histogram_correction(weights, &q, &py, c)?;
            }
            return Ok((weights, Transfer::Quantiles(q), z));
        }
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let var = variance(d);
        let weights = self.weights(&self.powers(d)?)?;
        // The fit sets the spectrum's shape; its total comes from the pixels themselves, since a
        // window shifts a few per cent of a steep spectrum's power. (Without a window and with
        // eq. 12 this scale is exactly 1, by Parseval.)
        let weights = scale_to_variance(&weights, var, self.sigma2);
        Ok((
            weights,
            Transfer::Gaussian { mean: mean as f32 },
            d.to_vec(),
        ))
    }

    fn powers(&self, values: &[f64]) -> Result<Vec<f64>> {
        band_powers(
            values,
            self.size[0] as usize,
            self.size[1] as usize,
            self.bands,
            self.window,
        )
    }

    fn weights(&self, powers: &[f64]) -> Result<Vec<f32>> {
        Ok(match &self.leakage {
            Some(l) => leakage_weights(powers, l, self.sigma2)?,
            None => band_weights(powers, self.sigma2),
        })
    }

    /// Corrects the weights for the histogram map (docs/METHOD.md §5.4): render the channel's Gaussian noise
    /// (at most 256² px), map it through the transfer curve, and compare band powers before and
    /// after on that same realisation. The ratio `r_j` says how the map reshapes band `j`; the noise
    /// is refitted to `P_y / r` so that after the map the bands hold the photo's value-domain powers
    /// `P_y`.
    fn histogram_correction(
        &self,
        mut weights: Vec<f32>,
        quantiles: &[f32],
        py: &[f64],
        channel: usize,
    ) -> Result<Vec<f32>> {
        let rw = self.size[0].min(CORRECTION_MAX_EDGE);
        let rh = self.size[1].min(CORRECTION_MAX_EDGE);
        let resolvable = (natural_bands(rw, rh) as usize).min(self.bands);
        let curve = TransferCurve::new(quantiles);
        for _ in 0..self.params.histogram_iterations {
            let model = Model {
                noise: self.params.noise,
                ..Model::noise(
                    self.params.seed ^ (0xC0_55EC7 + channel as u64),
                    self.params.tile_size,
                    self.params.tiling,
                    weights.clone(),
                )
            };
            let image = Texture::from_model(model)?.render(&Frame::new(rw, rh))?;
            let sigma_m =
                (self.sigma2 * weights.iter().map(|&w| f64::from(w).powi(2)).sum::<f64>()).sqrt();
            if sigma_m <= 0.0 {
                return Ok(weights);
            }
            let z: Vec<f64> = image.iter().map(|p| f64::from(p[0])).collect();
            let y: Vec<f64> = z
                .iter()
                .map(|&v| f64::from(curve.eval((v / sigma_m) as f32)))
                .collect();
            let (rw_, rh_) = (rw as usize, rh as usize);
            let p_z = band_powers(&z, rw_, rh_, resolvable, self.window)?;
            let p_y = band_powers(&y, rw_, rh_, resolvable, self.window)?;
            // Ratios of the three coarsest resolvable bands (a handful of bins) are noise: those
            // bands, and any the render cannot resolve, take the ratio of the next finer one.
            let last = resolvable.saturating_sub(3).max(1) - 1;
            let target: Vec<f64> = py
                .iter()
                .enumerate()
                .map(|(j, &p)| {
                    let k = j.min(last);
                    let r = if p_z[k] > 0.0 { p_y[k] / p_z[k] } else { 0.0 };
                    if r > 0.0 { p / r } else { 0.0 }
                })
                .collect();
            weights = self.weights(&target)?;
        }
        Ok(weights)
    }
}

/// Reads an image file and analyses it.
///
/// # Errors
/// As [`Example::open`] (decoding with bounded memory), then as [`analyze_with`].
#[cfg(feature = "image")]
pub fn analyze_path(path: impl AsRef<std::path::Path>, params: &AnalysisParams) -> Result<Texture> {
    analyze_with(&Example::open(path)?, params)
}

#[cfg(all(test, feature = "image"))]
mod tests {
    use super::*;

    /// The windowed analysis of a large photo (docs/METHOD.md §4.4) fits nearly the weights of the
    /// whole-photo analysis: on `rock_nexuiz` (512²) with 64² fine and 128² coarse windows (the
    /// 12 MP photo's plan scaled down 4×; both sizes in the leakage table).
    #[test]
    fn windowed_analysis_fits_the_weights_of_the_whole_photo() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../testdata/rock_nexuiz.png"
        );
        let example = Example::open(path).expect("photo");
        let params = AnalysisParams::default();
        let bands = band_count(&example, &params).expect("bands");
        let plan = LargePlan::with_windows(512, 512, bands, Window::Hann, 64, 128);
        assert!(plan.is_some(), "a plan for 512² with these windows");
        let (whole, _) =
            fit_planned(&example, &params, bands, Window::Hann, None, &mut ()).expect("whole");
        let (windowed, _) =
            fit_planned(&example, &params, bands, Window::Hann, plan, &mut ()).expect("windowed");
        for (c, (a, b)) in whole.channels.iter().zip(&windowed.channels).enumerate() {
            let db: Vec<f64> = a
                .weights
                .iter()
                .zip(&b.weights)
                .map(|(x, y)| 20.0 * (f64::from(*y) / f64::from(*x)).log10())
                .collect();
            eprintln!("channel {c}: windowed − whole, dB per band: {db:.2?}");
            let mean = db.iter().map(|v| v.abs()).sum::<f64>() / db.len() as f64;
            let worst = db.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            // Measured: mean |Δ| 0.25 / 0.27 / 0.55 dB for the three channels, worst 1.61 dB
            // (channel 2, band 6: coarse bands of a 64² copy, fitted through a ridge).
            // Windows 4× smaller than a camera photo's relative to the bands make this the
            // harder case.
            assert!(mean < 0.6 && worst < 2.5, "channel {c}: {db:.2?}");
            assert_eq!(a.transfer, b.transfer, "channel {c}: same quantiles");
            assert_eq!(a.range, b.range, "channel {c}: same range");
        }
    }
}
