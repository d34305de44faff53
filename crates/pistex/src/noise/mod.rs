//! Noise: wavelet noise (Cook & DeRose 2005) and isotropic tiles, their generator, single-band
//! evaluation, and the tiling and blending of bands (docs/METHOD.md §1, §2, §9).
//!
//! These are the building blocks of [`crate::Texture`]; they are public so that other tools can
//! reproduce, inspect or upload the exact tile of a model.

mod band;
mod blend;
mod far;
mod isotropic;
mod offsets;
mod rng;
mod spline;
mod wavelet;

pub use band::{SAMPLE_PHASE, band_2d, band_3d};
pub(crate) use band::{
    phase_gain_3d, taps_2d, taps_2d_gradient, taps_3d, wrap_i64, wrap_u32, wrap3,
};
#[cfg(feature = "shader")]
pub(crate) use blend::INV_SQRT3;
pub use blend::{
    BLEND_CELL, BlendCorners, BlendCorners3, Tiling, band_2d_blended, blend_corners,
    blend_corners_3d, blend_corners_with_slopes, corner_offset, corner_offset_3d, hash32,
};
pub(crate) use blend::{blended_band_3d, blended_taps, blended_taps_gradient, skew_x, skew_y};
pub(crate) use far::{
    MAX_EVAL_COORDINATE, SUPER_CELL, Split2, lattice_2d, lattice_3d, limit_coordinate, split_2d,
    split_3d, split_axis_3d, split_x, split_y,
};
pub use isotropic::{
    ISOTROPIC_BAND_LOW, ISOTROPIC_SHOULDER, NoiseKind, angular_power, isotropic_band,
    spline_response,
};
pub use offsets::{BandOffsets, band_offsets};
pub(crate) use rng::STREAM_VALIDATE;
pub use rng::SplitMix64;
#[cfg(feature = "shader")]
pub(crate) use spline::EXACT_LIMIT;
pub(crate) use spline::cell_position_exact;
pub use spline::{Cell, cell, cell_with_slopes, spline_weights};
pub use wavelet::{
    ANALYSIS, Dims, MAX_TILE_SIZE_2D, MAX_TILE_SIZE_3D, MIN_TILE_SIZE, REFINE, TILE_CACHE_SIZE,
    Tile,
};
pub(crate) use wavelet::{DEFAULT_SEED, DEFAULT_TILE_SIZE_2D, DEFAULT_TILE_SIZE_3D};
