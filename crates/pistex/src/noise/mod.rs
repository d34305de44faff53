//! Wavelet noise (Cook & DeRose 2005): tiles, their generator, and single-band evaluation.
//!
//! These are the building blocks of [`crate::Texture`]; they are public so that other tools can
//! reproduce, inspect or upload the exact tile of a model.

pub mod band;
pub mod rng;
pub mod wavelet;

pub use band::{
    BLEND_CELL, BlendCorners, Cell, band_2d, band_2d_blended, band_3d, blend_corners, cell,
    corner_offset, hash32,
};
pub use rng::SplitMix64;
pub use wavelet::Tile;
