//! The band-to-band leakage of our own noise (docs/METHOD.md §5.2).
//!
//! One wavelet-noise band puts only ~83% of its variance in its nominal octave. The leakage matrix
//! `L[j][i]` is the expected share of band `i`'s variance that the measurement of band `j` receives,
//! for a render of the example's size sampled at pixel centres, with the model's tile and tiling. It is
//! measured by Monte Carlo on the noise itself, from a seed unrelated to the model's, analysed with
//! the same spectral window as the example: bands `0..=REFERENCE_BAND` from one unit-weight render
//! each; a coarser band `i`, of which a single render holds too few coefficients to be
//! representative, from the `4^(i−REFERENCE_BAND)` sub-images of the reference band's render (the
//! noise is self-similar: band `i` of a `w × h` image is band 3 of a `(w, h)/2^(i−3)` image),
//! averaged.

use std::sync::Arc;

use super::render::{noise_image, slice_image};
use super::spectrum::{band_powers, natural_bands};
use crate::cache::Cache;
use crate::error::{Error, Result};
use crate::noise::{Dims, NoiseKind, Tile, Tiling};
use crate::params::Window;

/// Bands up to this one are measured directly; coarser ones from sub-images of this band's render
/// (docs/METHOD.md §5.2).
pub const REFERENCE_BAND: usize = 3;
/// The same for slices of 3D bands, whose leakage the solid refit must know more accurately (a
/// slice spreads a band over more octaves, and the coarse columns decide the refit).
pub const SLICE_REFERENCE_BAND: usize = 5;
/// Smallest sub-image edge for the self-similar measurement of coarse bands.
pub const MIN_SUB_IMAGE: usize = 8;
/// Seed of the leakage measurement's noise: fixed, so that analysis is deterministic, and unrelated
/// to any model's seed (docs/METHOD.md §5.2).
pub const LEAKAGE_SEED: u64 = 0x1EA4_A6E5;
/// Depths (exemplar pixels) of the planes in which the slice leakage is measured, averaged: far
/// apart, so that their blending corners and depth phases are independent. (The refit of models
/// written before `SolidOptions` measures at the first depth only.)
pub const SLICE_DEPTHS: [f32; 2] = [17.3, 3001.7];

/// How finely a leakage matrix is measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Precision {
    /// Bands up to [`REFERENCE_BAND`] rendered, slices at the first of [`SLICE_DEPTHS`]: the
    /// analysis, and the solid refit of models written before `SolidOptions`.
    Standard,
    /// Bands up to [`SLICE_REFERENCE_BAND`] rendered, slices at every depth: the solid refit.
    Fine,
}

impl Precision {
    fn reference(self) -> usize {
        match self {
            Self::Standard => REFERENCE_BAND,
            Self::Fine => SLICE_REFERENCE_BAND,
        }
    }

    fn depths(self) -> &'static [f32] {
        match self {
            Self::Standard => &SLICE_DEPTHS[..1],
            Self::Fine => &SLICE_DEPTHS,
        }
    }
}
/// Largest render (pixels) a leakage matrix is measured on.
pub const MAX_LEAKAGE_PIXELS: u64 = 1 << 28;
/// Leakage matrices kept by the process-wide cache.
pub const LEAKAGE_CACHE_SIZE: usize = 64;

/// A leakage matrix: row `j` = measured band, column `i` = noise band.
pub type Leakage = Arc<Vec<Vec<f64>>>;

/// The planar (2D) noise whose bands [`leakage_matrix`] measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PlaneNoise {
    /// Edge of the 2D tile.
    pub tile_size: u32,
    /// Tiling of the bands.
    pub tiling: Tiling,
    /// How the tile is made.
    pub kind: NoiseKind,
}

/// What is measured: 2D bands of a tile and tiling, or slices of 3D bands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Noise {
    Plane(PlaneNoise),
    Slice(SliceNoise),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Key {
    size: [u32; 2],
    bands: usize,
    noise: Noise,
    window: Window,
    precision: Precision,
}

/// The leakage matrix for `bands` bands of a `width × height` render (row `j` = measured band,
/// column `i` = noise band) of `noise`, normalised by σ_N². Cached per process.
///
/// # Errors
/// [`Error::InvalidParam`] for a zero size or one beyond [`MAX_LEAKAGE_PIXELS`], no bands, more bands than [`Model::MAX_BANDS`], or a
/// tile size that is not valid.
///
/// [`Model::MAX_BANDS`]: crate::Model::MAX_BANDS
pub fn leakage_matrix(
    width: u32,
    height: u32,
    bands: usize,
    noise: PlaneNoise,
    window: Window,
) -> Result<Leakage> {
    leakage_matrix_at([width, height], bands, noise, window, Precision::Standard)
}

/// [`leakage_matrix`] at a given precision.
pub(crate) fn leakage_matrix_at(
    size: [u32; 2],
    bands: usize,
    noise: PlaneNoise,
    window: Window,
    precision: Precision,
) -> Result<Leakage> {
    measure(Key {
        size,
        bands,
        noise: Noise::Plane(noise),
        window,
        precision,
    })
}

/// The solid (3D) noise whose slices [`slice_leakage_matrix`] measures.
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

/// The leakage matrix of planar slices of the solid (3D) noise `noise`: row `j` the 2D octave
/// measured on `size × size` slices at the depths [`SLICE_DEPTHS`] (averaged; bands up to
/// [`SLICE_REFERENCE_BAND`] rendered), column `i` the 3D band. A slice of a 3D band holds its variance lower than a 2D band does (3D frequencies with a
/// large `z` component project onto low 2D frequencies). Normalised per unit of the 3D band's
/// variance `σ_N²(3D)`. Cached per process.
///
/// # Errors
/// As [`leakage_matrix`].
pub fn slice_leakage_matrix(
    size: u32,
    bands: usize,
    noise: SliceNoise,
    window: Window,
) -> Result<Leakage> {
    slice_leakage_matrix_at(size, bands, noise, window, Precision::Fine)
}

/// [`slice_leakage_matrix`] at a given precision.
pub(crate) fn slice_leakage_matrix_at(
    size: u32,
    bands: usize,
    noise: SliceNoise,
    window: Window,
    precision: Precision,
) -> Result<Leakage> {
    measure(Key {
        size: [size, size],
        bands,
        noise: Noise::Slice(noise),
        window,
        precision,
    })
}

fn measure(key: Key) -> Result<Leakage> {
    static CACHE: Cache<Key, Leakage> = Cache::new(LEAKAGE_CACHE_SIZE);
    check(&key)?;
    CACHE.get_or_try_insert(key, || {
        let columns = columns(&key)?;
        let bands = key.bands;
        let matrix = (0..bands)
            .map(|j| (0..bands).map(|i| columns[i][j]).collect())
            .collect();
        Ok(Arc::new(matrix))
    })
}

fn check(key: &Key) -> Result<()> {
    let invalid = |name, value: f64, range| Err(Error::InvalidParam { name, value, range });
    let pixels = u64::from(key.size[0]) * u64::from(key.size[1]);
    if pixels == 0 || pixels > MAX_LEAKAGE_PIXELS {
        return invalid("size", pixels as f64, "1..=2^28 pixels");
    }
    if key.bands == 0 || key.bands > crate::Model::MAX_BANDS {
        return invalid("bands", key.bands as f64, "1..=16");
    }
    let (size, dims) = match key.noise {
        Noise::Plane(p) => (p.tile_size, Dims::Two),
        Noise::Slice(s) => (s.tile_size_3d, Dims::Three),
    };
    if !dims.is_valid_tile_size(size) {
        return invalid("tile_size", f64::from(size), dims.tile_sizes());
    }
    Ok(())
}

/// Column `i` of the matrix: the band powers of unit-weight band `i`, per unit of its variance.
fn columns(key: &Key) -> Result<Vec<Vec<f64>>> {
    let [width, height] = key.size;
    let (w, h) = (width as usize, height as usize);
    let bands = key.bands;
    let reference = key.precision.reference().min(bands - 1);
    let mut columns: Vec<Vec<f64>> = Vec::with_capacity(bands);
    let mut reference_render = None;
    for i in 0..bands {
        let k = i.saturating_sub(reference);
        let (sw, sh) = (w >> k, h >> k);
        if i <= reference || sw < MIN_SUB_IMAGE || sh < MIN_SUB_IMAGE {
            let (images, sigma2) = render_band(key, i)?;
            let mut column = vec![0.0; bands];
            for values in &images {
                let p = band_powers(values, w, h, bands, key.window)?;
                for (c, v) in column.iter_mut().zip(p) {
                    *c += v / sigma2 / images.len() as f64;
                }
            }
            columns.push(column);
            if i == reference {
                reference_render = Some((images, sigma2));
            }
        } else if let Some((images, sigma2)) = &reference_render {
            let mut column = vec![0.0; bands];
            for values in images {
                let p = self_similar_column(key, values, *sigma2, k)?;
                for (c, v) in column.iter_mut().zip(p) {
                    *c += v / images.len() as f64;
                }
            }
            columns.push(column);
        }
    }
    Ok(columns)
}

/// Band `i` of a `w × h` image is band `reference` of a `(w, h)/2^k` image: the powers of the
/// reference render's sub-images, averaged, their bands mapped up by `k`.
fn self_similar_column(key: &Key, values: &[f64], sigma2: f64, k: usize) -> Result<Vec<f64>> {
    let (w, h) = (key.size[0] as usize, key.size[1] as usize);
    let (sw, sh) = (w >> k, h >> k);
    let bands = key.bands;
    let sub_bands = (bands - k).min(natural_bands(sw as u32, sh as u32) as usize);
    let mut acc = vec![0.0; bands];
    let mut count = 0.0;
    let mut sub = vec![0.0; sw * sh];
    for by in 0..h / sh {
        for bx in 0..w / sw {
            for y in 0..sh {
                let row = (by * sh + y) * w + bx * sw;
                sub[y * sw..(y + 1) * sw].copy_from_slice(&values[row..row + sw]);
            }
            let p = band_powers(&sub, sw, sh, sub_bands, key.window)?;
            for (j, v) in p.into_iter().enumerate() {
                acc[j + k] += v / sigma2;
            }
            count += 1.0;
        }
    }
    Ok(acc.into_iter().map(|v| v / count).collect())
}

/// The renders of unit-weight band `i` (one for 2D bands, one per depth for slices) and the variance
/// that normalises them (σ_N² of the tile).
fn render_band(key: &Key, i: usize) -> Result<(Vec<Vec<f64>>, f64)> {
    let [w, h] = key.size;
    Ok(match key.noise {
        Noise::Plane(p) => {
            let tile = Tile::shared(LEAKAGE_SEED, p.tile_size, Dims::Two, p.kind)?;
            let mut weights = vec![0.0f32; i + 1];
            weights[i] = 1.0;
            let values = noise_image(LEAKAGE_SEED, &tile, p.tiling, &weights, w, h);
            (vec![values], tile.variance())
        }
        Noise::Slice(s) => {
            let tile = Tile::shared(LEAKAGE_SEED, s.tile_size_3d, Dims::Three, s.kind)?;
            let images = key
                .precision
                .depths()
                .iter()
                .map(|&z| slice_image(LEAKAGE_SEED, &tile, i, z, s, w, h))
                .collect();
            (images, tile.variance())
        }
    })
}
