//! Parameters of the analysis.

use crate::error::{Error, Result};
use crate::model::Tiling;
use crate::noise::wavelet::{is_valid_tile_size, tile_size_range};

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
    /// Match each channel's histogram (METHOD §5). Off, each channel is Gaussian around its mean.
    pub histogram: bool,
    /// Seed of the noise tile and the band offsets. Same seed and example give the same texture on
    /// every platform.
    pub seed: u64,
    /// Edge of the 2D noise tile in coefficients. Even, range `8..=2048`, default
    /// [`Self::DEFAULT_TILE_SIZE`].
    pub tile_size: u32,
    /// How each band's tile covers the plane; default [`Tiling::Blend`] (no repetition).
    pub tiling: Tiling,
    /// Edge of the 3D noise tile (solid textures) in coefficients. Even, range `8..=256`, default
    /// [`Self::DEFAULT_TILE_SIZE_3D`].
    pub tile_size_3d: u32,
}

impl AnalysisParams {
    /// Default number of quantile samples per channel (the paper's "typically 10").
    pub const DEFAULT_QUANTILES: u32 = 10;
    /// Default seed.
    pub const DEFAULT_SEED: u64 = 1;
    /// Default 2D tile edge (Cook & DeRose's 128).
    pub const DEFAULT_TILE_SIZE: u32 = 128;
    /// Default 3D tile edge: 64³ coefficients, 1 MiB of `f32`.
    pub const DEFAULT_TILE_SIZE_3D: u32 = 64;
    /// Largest number of bands.
    pub const MAX_BANDS: u32 = 16;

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
        if !(2..=64).contains(&self.quantiles) {
            return Err(invalid("quantiles", self.quantiles, "2..=64"));
        }
        for (name, size, dims) in [
            ("tile_size", self.tile_size, 2),
            ("tile_size_3d", self.tile_size_3d, 3),
        ] {
            if !is_valid_tile_size(size, dims) {
                return Err(invalid(name, size, tile_size_range(dims)));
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
