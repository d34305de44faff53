//! The band-to-band leakage of our own noise (METHOD §8).
//!
//! One wavelet-noise band puts only ~83% of its variance in its nominal octave. The leakage matrix
//! `L[j][i]` is the expected share of band `i`'s variance that the measurement of band `j` receives,
//! for a render of the example's size sampled at pixel centres, with the model's tile and tiling. It is
//! measured by Monte Carlo on the noise itself, from a seed unrelated to the model's, analysed with
//! the same spectral window as the example: bands 0–3 from one unit-weight render each; a coarser
//! band `i`, of which a single render holds too few coefficients to be representative, from the
//! `4^(i−3)` sub-images of band 3's render (the noise is self-similar: band `i` of a `w × h` image is
//! band 3 of a `(w, h)/2^(i−3)` image), averaged.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use super::spectrum::{Window, band_powers, natural_bands};
use crate::model::{Model, Tiling};
use crate::texture::{Frame, Texture};

/// Bands up to this one are measured directly; coarser ones from sub-images of this band's render.
const REFERENCE_BAND: usize = 3;
/// Smallest sub-image edge for the self-similar measurement of coarse bands.
const MIN_SUB_IMAGE: usize = 8;

/// Seed of the leakage measurement's noise (fixed, so analysis is deterministic).
pub const LEAKAGE_SEED: u64 = 0x1EA4_A6E5;

type Key = (u32, u32, usize, u32, Tiling, Window, u32);

/// The leakage matrix for `bands` bands of a `width × height` render (row `j` = measured band,
/// column `i` = noise band), normalised by σ_N². Cached per process.
#[must_use]
pub fn leakage_matrix(
    width: u32,
    height: u32,
    bands: usize,
    tile_size: u32,
    tiling: Tiling,
    window: Window,
) -> Vec<Vec<f64>> {
    measure(width, height, bands, tile_size, tiling, window, 0)
}

/// The leakage matrix of planar slices of the solid (3D) noise with a `tile_size_3d`³ tile: row `j`
/// the 2D octave measured on a `size × size` slice, column `i` the 3D band. A slice of a 3D band holds its variance lower than a 2D band does (3D frequencies
/// with a large `z` component project onto low 2D frequencies). Normalised per unit of variance of
/// the band (`w² σ_N²(3D)`). Cached per process.
#[must_use]
pub fn slice_leakage_matrix(
    size: u32,
    bands: usize,
    tile_size_3d: u32,
    window: Window,
) -> Vec<Vec<f64>> {
    measure(
        size,
        size,
        bands,
        128,
        Tiling::Periodic,
        window,
        tile_size_3d,
    )
}

/// `leakage_matrix` of 2D bands (`solid = 0`) or of slices of 3D bands of tile edge `solid`.
fn measure(
    width: u32,
    height: u32,
    bands: usize,
    tile_size: u32,
    tiling: Tiling,
    window: Window,
    solid: u32,
) -> Vec<Vec<f64>> {
    static CACHE: OnceLock<Mutex<HashMap<Key, Vec<Vec<f64>>>>> = OnceLock::new();
    let key = (width, height, bands, tile_size, tiling, window, solid);
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(m) = cache.lock().expect("cache lock").get(&key) {
        return m.clone();
    }
    let render_band = |i: usize| -> (Vec<f64>, f64) {
        let mut weights = vec![0.0f32; i + 1];
        weights[i] = 1.0;
        let mut model = Model::noise(LEAKAGE_SEED, tile_size, tiling, weights);
        let mut frame = Frame::new(width, height);
        if solid > 0 {
            model.tile_size_3d = solid;
            frame = frame.with_z(Some(17.3));
        }
        let texture = Texture::from_model(model)
            .expect("leakage model is valid")
            .without_solid_fit();
        let image = texture.render(&frame).expect("leakage frame is valid");
        let values = image.iter().map(|p| f64::from(p[0])).collect();
        // The plain 3D gain gives a unit-weight 3D band the 2D band's variance σ_N²(2D), so both
        // matrices are per unit of that variance.
        (values, texture.noise_variance())
    };
    let (w, h) = (width as usize, height as usize);
    let mut columns: Vec<Vec<f64>> = Vec::with_capacity(bands);
    let reference = REFERENCE_BAND.min(bands - 1);
    let mut reference_render = None;
    for i in 0..bands {
        let k = i.saturating_sub(reference);
        let (sw, sh) = (w >> k, h >> k);
        if i <= reference || sw < MIN_SUB_IMAGE || sh < MIN_SUB_IMAGE {
            let (values, sigma2) = render_band(i);
            let p = band_powers(&values, w, h, bands, window);
            columns.push(p.into_iter().map(|v| v / sigma2).collect());
            if i == reference {
                reference_render = Some((values, sigma2));
            }
            continue;
        }
        // Self-similarity: band i of a w × h image is band `reference` of a (w, h)/2^k image.
        // Average the sub-images of one reference render, mapping their bands up by k.
        let (values, sigma2) = reference_render
            .as_ref()
            .expect("reference band is rendered first");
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
                let p = band_powers(&sub, sw, sh, sub_bands, window);
                for (j, v) in p.into_iter().enumerate() {
                    acc[j + k] += v / sigma2;
                }
                count += 1.0;
            }
        }
        columns.push(acc.into_iter().map(|v| v / count).collect());
    }
    let matrix: Vec<Vec<f64>> = (0..bands)
        .map(|j| (0..bands).map(|i| columns[i][j]).collect())
        .collect();
    cache
        .lock()
        .expect("cache lock")
        .insert(key, matrix.clone());
    matrix
}
