//! Parameters of the analysis.

use crate::error::{Error, Result};
use crate::model::Model;
use crate::noise::{Dims, NoiseKind, Tiling};

/// Spectral window applied before the FFT of the photo (docs/METHOD.md §4.3).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Window {
    /// No window: the image is treated as one period of a periodic signal (the paper).
    #[default]
    None,
    /// Separable Hann window, with the power divided by the window's mean square so that white noise
    /// keeps its power. Suppresses the "+" of border energy of a non-periodic photo.
    Hann,
    /// Analysis only: [`Window::None`] for an example that wraps around (see
    /// [`crate::measure::wraps_around`]), else [`Window::Hann`]. Treated as `Hann` by
    /// [`crate::measure::band_powers`].
    Auto,
}

/// How band weights are computed from band powers.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Estimator {
    /// Paper eq. 12: `w_i = sqrt(P_i / σ_N²)`, ignoring that bands leak into their neighbours.
    Paper,
    /// Non-negative least squares against the measured band-to-band leakage of our own noise.
    #[default]
    Leakage,
}
/// Whether the analysis adds a structure layer (docs/METHOD.md §21).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum StructureMode {
    /// Add it when the photo's detail band is not Gaussian (edges and blobs: objects).
    #[default]
    Auto,
    /// Always add it.
    On,
    /// Never: the Gaussian model alone, as before the layer existed.
    Off,
}

/// Parameters of [`crate::analyze_with`]. Every field has a default; ranges are checked by
/// [`AnalysisParams::validate`], which rejects (never clamps) out-of-range values.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnalysisParams {
    /// Number of octave bands fitted to the spectrum, band 0 the finest. `None` (the default) takes
    /// every band the example supports: `floor(log2(max(width, height)))`, 9 for 512×512.
    /// Range `1..=16`, and at most what the example supports.
    pub bands: Option<u32>,
    /// Number of quantile samples kept per channel for histogram matching. Range `2..=64`,
    /// default [`Self::DEFAULT_QUANTILES`].
    pub quantiles: u32,
    /// Match each channel's histogram (docs/METHOD.md §7). Off, each channel is Gaussian around its mean.
    pub histogram: bool,
    /// Seed of the noise tile and the band offsets. Same seed and example give the same texture on
    /// every platform.
    pub seed: u64,
    /// Edge of the 2D noise tile in coefficients. Even, range `8..=2048`, default
    /// [`Self::DEFAULT_TILE_SIZE`].
    pub tile_size: u32,
    /// How each band's tile covers the plane; default [`Tiling::Blend`] (no repetition).
    pub tiling: Tiling,
    /// How the noise tiles are made (default: isotropic bands; the paper: Cook–DeRose).
    pub noise: NoiseKind,
    /// How band weights are computed; default [`Estimator::Leakage`].
    pub estimator: Estimator,
    /// Spectral window for the example's band powers; default [`Window::Hann`]. It keeps a
    /// non-periodic photo's border jump out of the spectrum, and it measures the photo the way the
    /// leakage matrix measures our (non-periodic, blended) noise. [`Window::Auto`] skips it for
    /// photos that wrap around; on the shared photos that was worse (0.82 vs 0.53 dB mean band
    /// error at 2048²).
    pub window: Window,
    /// Fixed-point iterations that correct the weights for the spectral change of the histogram map
    /// (0 = off, the paper). Range `0..=8`, default [`Self::DEFAULT_HISTOGRAM_ITERATIONS`]: off,
    /// because on the shared photos it did not lower the mean band error (0.70 dB either way at
    /// 2048²; better on soil and brick, worse on gravel and grass). Experimental.
    pub histogram_iterations: u32,
    /// Edge of the 3D noise tile (solid textures) in coefficients. Even, range `8..=256`, default
    /// [`Self::DEFAULT_TILE_SIZE_3D`].
    pub tile_size_3d: u32,
    /// Highest even harmonic of each band's angular power profile (docs/METHOD.md §16), `0..=16`,
    /// default [`Self::DEFAULT_HARMONICS`]; 0 fits none (isotropic models, the paper's class).
    /// The fit decides per band: harmonics within the estimate's noise are removed, so an
    /// isotropic photo still gives an isotropic model. Only for isotropic noise.
    pub harmonics: u32,
    /// Whether to add a structure layer (docs/METHOD.md §21); default [`StructureMode::Auto`].
    pub structure: StructureMode,
    /// Largest edge of the structure layer's detail image in pixels (a central crop of the photo
    /// at full resolution), `16..=4096`, default [`Self::DEFAULT_STRUCTURE_SIZE`]. Smaller
    /// models, fewer photo patches to draw from.
    pub structure_size: u32,
}

impl AnalysisParams {
    /// Default number of quantile samples per channel (the paper's "typically 10").
    pub const DEFAULT_QUANTILES: u32 = 10;
    /// Default seed.
    pub const DEFAULT_SEED: u64 = crate::noise::DEFAULT_SEED;
    /// Default 2D tile edge (Cook & DeRose's 128).
    pub const DEFAULT_TILE_SIZE: u32 = crate::noise::DEFAULT_TILE_SIZE_2D;
    /// Default 3D tile edge: 64³ coefficients, 1 MiB of `f32`.
    pub const DEFAULT_TILE_SIZE_3D: u32 = crate::noise::DEFAULT_TILE_SIZE_3D;
    /// Default [`Self::histogram_iterations`].
    pub const DEFAULT_HISTOGRAM_ITERATIONS: u32 = 0;
    /// Default [`Self::harmonics`]: 6 (12 numbers per band).
    pub const DEFAULT_HARMONICS: u32 = 6;
    /// Default [`Self::structure_size`]: 1024 (at most 6 MiB of 16-bit RGB in the model file).
    pub const DEFAULT_STRUCTURE_SIZE: u32 = 1024;
    /// Largest number of bands: [`Model::MAX_BANDS`].
    pub const MAX_BANDS: u32 = Model::MAX_BANDS as u32;

    /// Sets [`Self::bands`].
    #[must_use]
    pub fn with_bands(mut self, bands: u32) -> Self {
        self.bands = Some(bands);
        self
    }

    /// Sets [`Self::quantiles`].
    #[must_use]
    pub fn with_quantiles(mut self, quantiles: u32) -> Self {
        self.quantiles = quantiles;
        self
    }

    /// Sets [`Self::histogram`].
    #[must_use]
    pub fn with_histogram(mut self, histogram: bool) -> Self {
        self.histogram = histogram;
        self
    }

    /// Sets [`Self::seed`].
    #[must_use]
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Sets [`Self::tile_size`].
    #[must_use]
    pub fn with_tile_size(mut self, tile_size: u32) -> Self {
        self.tile_size = tile_size;
        self
    }

    /// Sets [`Self::tiling`].
    #[must_use]
    pub fn with_tiling(mut self, tiling: Tiling) -> Self {
        self.tiling = tiling;
        self
    }

    /// Sets [`Self::noise`].
    #[must_use]
    pub fn with_noise(mut self, noise: NoiseKind) -> Self {
        self.noise = noise;
        self
    }

    /// The paper exactly as written: periodic 128² Cook–DeRose tile, eq. 12, no window, no
    /// histogram correction.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            tiling: Tiling::Periodic,
            noise: NoiseKind::CookDeRose,
            estimator: Estimator::Paper,
            window: Window::None,
            histogram_iterations: 0,
            harmonics: 0,
            structure: StructureMode::Off,
            ..Self::default()
        }
    }

    /// Sets [`Self::harmonics`] (0: an isotropic model).
    #[must_use]
    pub fn with_harmonics(mut self, harmonics: u32) -> Self {
        self.harmonics = harmonics;
        self
    }

    /// Sets [`Self::structure`].
    #[must_use]
    pub fn with_structure(mut self, structure: StructureMode) -> Self {
        self.structure = structure;
        self
    }

    /// Sets [`Self::estimator`].
    #[must_use]
    pub fn with_estimator(mut self, estimator: Estimator) -> Self {
        self.estimator = estimator;
        self
    }

    /// Checks every range.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] naming the first field out of range.
    pub fn validate(&self) -> Result<()> {
        if let Some(b) = self.bands
            && !(1..=Self::MAX_BANDS).contains(&b)
        {
            return Err(invalid("bands", b, "1..=16"));
        }
        let quantiles = Model::MIN_QUANTILES as u32..=Model::MAX_QUANTILES as u32;
        if !quantiles.contains(&self.quantiles) {
            return Err(invalid("quantiles", self.quantiles, "2..=64"));
        }
        if self.harmonics > crate::model::Anisotropy::MAX_HARMONICS as u32 {
            return Err(invalid("harmonics", self.harmonics, "0..=16"));
        }
        if !(crate::structure::MIN_DETAIL_SIZE..=crate::structure::MAX_DETAIL_SIZE)
            .contains(&self.structure_size)
        {
            return Err(invalid("structure_size", self.structure_size, "16..=4096"));
        }
        if self.histogram_iterations > 8 {
            return Err(invalid(
                "histogram_iterations",
                self.histogram_iterations,
                "0..=8",
            ));
        }
        for (name, size, dims) in [
            ("tile_size", self.tile_size, Dims::Two),
            ("tile_size_3d", self.tile_size_3d, Dims::Three),
        ] {
            if !dims.is_valid_tile_size(size) {
                return Err(invalid(name, size, dims.tile_sizes()));
            }
        }
        Ok(())
    }
}

fn invalid(name: &'static str, value: u32, range: &'static str) -> Error {
    Error::InvalidParam {
        name,
        value: f64::from(value),
        range,
    }
}

impl Default for AnalysisParams {
    fn default() -> Self {
        Self {
            bands: None,
            quantiles: Self::DEFAULT_QUANTILES,
            histogram: true,
            seed: Self::DEFAULT_SEED,
            tile_size: Self::DEFAULT_TILE_SIZE,
            tile_size_3d: Self::DEFAULT_TILE_SIZE_3D,
            tiling: Tiling::Blend,
            noise: NoiseKind::Isotropic,
            estimator: Estimator::Leakage,
            window: Window::Hann,
            histogram_iterations: Self::DEFAULT_HISTOGRAM_ITERATIONS,
            harmonics: Self::DEFAULT_HARMONICS,
            structure: StructureMode::Auto,
            structure_size: Self::DEFAULT_STRUCTURE_SIZE,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_ranges_rejected() {
        assert!(
            AnalysisParams::default().validate().is_ok(),
            "defaults must validate"
        );
        for bad in [
            AnalysisParams::default().with_bands(0),
            AnalysisParams::default().with_bands(17),
            AnalysisParams::default().with_quantiles(1),
            AnalysisParams::default().with_tile_size(127),
            AnalysisParams::default().with_tile_size(4096),
        ] {
            assert!(bad.validate().is_err(), "{bad:?} must be rejected");
        }
    }
}
