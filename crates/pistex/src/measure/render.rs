//! Bare noise rendered for the measurements (leakage, fig. 4), without a `Texture`, so that the
//! texture can be built on these measurements (docs/METHOD.md §5.2).
//!
//! Each render samples pixel centres of a `width × height` frame at origin 0 and scale 1 and
//! evaluates the noise exactly as `Texture::eval` evaluates channel 0 of a grey Gaussian model of
//! mean 0 (`Model::noise`): the same cells, offsets, blending and order of additions.

use crate::noise::{
    BandOffsets, Dims, NoiseKind, SAMPLE_PHASE, Tile, Tiling, band_offsets, blend_corners,
    blend_corners_3d, blended_band_3d, blended_taps, cell, phase_gain_3d, taps_2d, taps_3d,
};

/// The planar (2D) noise whose bands [`super::leakage_matrix`] measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PlaneNoise {
    /// Edge of the 2D tile.
    pub tile_size: u32,
    /// Tiling of the bands.
    pub tiling: Tiling,
    /// How the tile is made.
    pub kind: NoiseKind,
}

/// The solid (3D) noise whose slices [`super::slice_leakage_matrix`] measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SliceNoise {
    /// Edge of the 3D tile.
    pub tile_size_3d: u32,
    /// Whether bands carry phase gains ([`crate::SolidOptions::phase_gain`]).
    pub phase_gain: bool,
    /// Tiling of the 3D bands.
    pub tiling: Tiling,
    /// How the 3D tile is made.
    pub kind: NoiseKind,
}

/// `M(x) = Σ_i w_i N_i(x)` of channel 0 of `seed` on the 2D `tile` with `tiling`, one value per
/// pixel, row-major.
pub(crate) fn noise_image(
    seed: u64,
    tile: &Tile,
    tiling: Tiling,
    weights: &[f32],
    width: u32,
    height: u32,
) -> Vec<f64> {
    let n = tile.size();
    let offsets: Vec<BandOffsets> = (0..weights.len())
        .map(|i| band_offsets(seed, 0, i, n, n))
        .collect();
    let data = tile.data();
    rows(width, height, |x, y| {
        let mut z = 0.0f32;
        let mut s = tile.band_scale(0);
        for (&w, o) in weights.iter().zip(&offsets) {
            if w != 0.0 {
                let u = [(x - 0.5) * s, (y - 0.5) * s];
                let (cx, cy) = (cell(u[0] + SAMPLE_PHASE, n), cell(u[1] + SAMPLE_PHASE, n));
                z += w * match tiling {
                    Tiling::Blend => {
                        blended_taps(data, n, &blend_corners(u), &cx, &cy, o.tile_2d, o.key)
                    }
                    Tiling::Periodic => taps_2d(data, n, &cx, &cy, o.tile_2d),
                };
            }
            s *= 0.5;
        }
        f64::from(z)
    })
}

/// Band `band` (unit weight) of channel 0 of `seed` on the 3D `tile` of `noise`, in the plane at
/// depth `z`: what a planar slice of the solid texture holds of that band.
pub(crate) fn slice_image(
    seed: u64,
    tile: &Tile,
    band: usize,
    z: f32,
    noise: SliceNoise,
    width: u32,
    height: u32,
) -> Vec<f64> {
    debug_assert_eq!(tile.dims(), Dims::Three, "a slice needs a 3D tile");
    let n = tile.size();
    // The 2D tile edge only sizes the 2D offsets, drawn before the 3D ones from the same stream.
    let offsets = band_offsets(seed, 0, band, n, n);
    let (o, key) = (offsets.tile_3d, offsets.key);
    let s = tile.band_scale(band);
    let uz = (z - 0.5) * s;
    let cz = cell(uz + SAMPLE_PHASE, n);
    let data = tile.data();
    let phase: Option<[f32; 8]> = noise.phase_gain.then(|| {
        let k = tile.phase_coefficients();
        std::array::from_fn(|i| k.get(i).copied().unwrap_or(0.0) as f32)
    });
    rows(width, height, |x, y| {
        let u = [(x - 0.5) * s, (y - 0.5) * s, uz];
        let cells = [
            cell(u[0] + SAMPLE_PHASE, n),
            cell(u[1] + SAMPLE_PHASE, n),
            cz,
        ];
        let v = match noise.tiling {
            Tiling::Blend => {
                let k = blend_corners_3d(u);
                let qz = uz + SAMPLE_PHASE;
                blended_band_3d(
                    data,
                    n,
                    &k,
                    &cells[0],
                    &cells[1],
                    qz,
                    o,
                    key,
                    phase.as_ref(),
                )
            }
            Tiling::Periodic => {
                phase.map_or(1.0, |k| phase_gain_3d(&k, &cells)) * taps_3d(data, n, &cells, o)
            }
        };
        f64::from(v)
    })
}

/// `f(x, y)` at every pixel centre of a `width × height` frame, rows in parallel with `rayon`.
fn rows(width: u32, height: u32, f: impl Fn(f32, f32) -> f64 + Sync) -> Vec<f64> {
    let w = width as usize;
    let mut out = vec![0.0; w * height as usize];
    let row = |(r, line): (usize, &mut [f64])| {
        let y = (r as f64 + 0.5) as f32;
        for (i, v) in line.iter_mut().enumerate() {
            *v = f((i as f64 + 0.5) as f32, y);
        }
    };
    #[cfg(feature = "rayon")]
    {
        use rayon::prelude::*;
        out.par_chunks_mut(w.max(1)).enumerate().for_each(row);
    }
    #[cfg(not(feature = "rayon"))]
    out.chunks_mut(w.max(1)).enumerate().for_each(row);
    out
}
