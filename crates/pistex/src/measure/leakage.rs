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

use super::render::{PlaneNoise, SliceNoise, noise_image, slice_image};
use super::spectrum::{band_powers, natural_bands};
use crate::cache::Cache;
use crate::error::{Error, Result};
use crate::noise::{Dims, Tile};
use crate::params::Window;

/// Bands up to this one are measured directly; coarser ones from sub-images of this band's render
/// (docs/METHOD.md §5.2).
pub(crate) const REFERENCE_BAND: usize = 3;
/// The same for slices of 3D bands, whose leakage the solid refit must know more accurately (a
/// slice spreads a band over more octaves, and the coarse columns decide the refit).
pub(crate) const SLICE_REFERENCE_BAND: usize = 5;
/// Smallest sub-image edge for the self-similar measurement of coarse bands.
pub(crate) const MIN_SUB_IMAGE: usize = 8;
/// Seed of the leakage measurement's noise: fixed, so that analysis is deterministic, and unrelated
/// to any model's seed (docs/METHOD.md §5.2).
pub(crate) const LEAKAGE_SEED: u64 = 0x1EA4_A6E5;
/// Depths (exemplar pixels) of the planes in which the slice leakage is measured, averaged: far
/// apart, so that their blending corners and depth phases are independent. (The refit of models
/// written before `SolidOptions` measures at the first depth only.)
pub(crate) const SLICE_DEPTHS: [f32; 2] = [17.3, 3001.7];

/// How finely a leakage matrix is measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Precision {
    /// Bands up to `REFERENCE_BAND` rendered, slices at the first of `SLICE_DEPTHS`: the
    /// analysis, and the solid refit of models written before `SolidOptions`.
    Standard,
    /// Bands up to `SLICE_REFERENCE_BAND` rendered, slices at every depth: the solid refit.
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
pub(crate) const LEAKAGE_CACHE_SIZE: usize = 64;

/// A leakage matrix: row `j` = measured band, column `i` = noise band.
pub type Leakage = Arc<Vec<Vec<f64>>>;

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

/// The leakage matrix of planar slices of the solid (3D) noise `noise`: row `j` the 2D octave
/// measured on `size × size` slices at the depths `SLICE_DEPTHS` (averaged; bands up to
/// `SLICE_REFERENCE_BAND` rendered), column `i` the 3D band. A slice of a 3D band holds its variance lower than a 2D band does (3D frequencies with a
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
        if let Some(matrix) = table::lookup(&key) {
            return Ok(matrix);
        }
        measure_uncached(&key)
    })
}

/// The matrix of `key` measured now (neither the cache nor the table).
fn measure_uncached(key: &Key) -> Result<Leakage> {
    let columns = columns(key)?;
    let bands = key.bands;
    let matrix = (0..bands)
        .map(|j| (0..bands).map(|i| columns[i][j]).collect())
        .collect();
    Ok(Arc::new(matrix))
}

/// The leakage matrices of the default configuration, measured once and shipped with the crate
/// (docs/METHOD.md §5.2): the photo sizes most often analysed and every matrix the solid refit of
/// a default model needs, which a process would otherwise measure anew (seconds).
mod table {
    use std::collections::HashMap;
    use std::sync::{Arc, OnceLock};

    use super::{Key, Leakage};
    #[cfg(test)]
    use super::{Noise, PlaneNoise, Precision, SliceNoise};
    #[cfg(test)]
    use crate::measure::{LargePlan, natural_bands};
    #[cfg(test)]
    use crate::model::SolidOptions;
    #[cfg(test)]
    use crate::params::{AnalysisParams, Window};

    /// The table: for each entry a line with the key (`{key:?}`) and a line with the matrix's
    /// `bands²` values, row-major, as Rust prints `f64` (shortest exact round trip).
    pub(super) const TEXT: &str = include_str!("leakage_table.txt");

    /// The entry of `key`, if the table has it.
    pub(super) fn lookup(key: &Key) -> Option<Leakage> {
        static TABLE: OnceLock<HashMap<String, Leakage>> = OnceLock::new();
        TABLE
            .get_or_init(|| parse(TEXT))
            .get(&format!("{key:?}"))
            .cloned()
    }

    /// The entries of `text`; lines starting with `#` are comments, and an entry whose values do
    /// not parse or do not make a square matrix is left out (it is measured instead).
    pub(super) fn parse(text: &str) -> HashMap<String, Leakage> {
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let mut out = HashMap::new();
        while let (Some(key), Some(values)) = (lines.next(), lines.next()) {
            let values: Option<Vec<f64>> =
                values.split(' ').map(|v| v.parse::<f64>().ok()).collect();
            let Some(values) = values else { continue };
            let n = values.len().isqrt();
            if n == 0 || n * n != values.len() {
                continue;
            }
            let matrix = values.chunks(n).map(<[f64]>::to_vec).collect();
            out.insert(key.to_owned(), Arc::new(matrix));
        }
        out
    }

    /// The planar noise of [`AnalysisParams::default`].
    #[cfg(test)]
    pub(super) fn default_plane() -> PlaneNoise {
        let p = AnalysisParams::default();
        PlaneNoise {
            tile_size: p.tile_size,
            tiling: p.tiling,
            kind: p.noise,
        }
    }

    /// The keys the table holds: the analysis of square photos of 16 to 2048 px with all their
    /// bands, with and without a window; and the solid refits of models analysed with
    /// [`AnalysisParams::default`] and [`SolidOptions::DEFAULT`]: refit 1 for 1 to
    /// `SOLID_FIT_BANDS` bands, refit 2.
    #[cfg(test)]
    pub(super) fn keys() -> Vec<Key> {
        let p = AnalysisParams::default();
        let plane = default_plane();
        let mut keys = Vec::new();
        for window in [Window::Hann, Window::None] {
            for k in 4..=11 {
                keys.push(Key {
                    size: [1 << k, 1 << k],
                    bands: k,
                    noise: Noise::Plane(plane),
                    window,
                    precision: Precision::Standard,
                });
            }
        }
        let slices = SliceNoise {
            tile_size_3d: p.tile_size_3d,
            phase_gain: SolidOptions::DEFAULT.phase_gain,
            tiling: SolidOptions::DEFAULT.tiling,
            kind: p.noise,
        };
        for b in 1..=super::super::solid::SOLID_FIT_BANDS {
            let size = super::super::solid::refit_size(b);
            for (noise, precision) in [
                (Noise::Plane(plane), Precision::Standard),
                (Noise::Slice(slices), Precision::Fine),
            ] {
                let key = Key {
                    size: [size, size],
                    bands: b,
                    noise,
                    window: Window::Hann,
                    precision,
                };
                if !keys.contains(&key) {
                    keys.push(key);
                }
            }
        }
        // Refit 2 of every band count (docs/METHOD.md §10.1): one 2D and one slice matrix.
        let refit_2 = super::super::solid::REFIT_2_SIZE;
        for (noise, precision) in [
            (Noise::Plane(plane), Precision::Standard),
            (Noise::Slice(slices), Precision::Fine),
        ] {
            let key = Key {
                size: [refit_2, refit_2],
                bands: natural_bands(refit_2, refit_2) as usize,
                noise,
                window: Window::Hann,
                precision,
            };
            if !keys.contains(&key) {
                keys.push(key);
            }
        }
        // A large photo's plan (docs/METHOD.md §4.4) combines three matrices: its fine and coarse
        // windows' are few, but its whole copy's size follows the photo's, so the sizes that
        // cameras and screens write are measured here, either way up (others are measured when
        // analysed: about 50 ms).
        for [w, h] in LARGE_PHOTO_SIZES {
            for [w, h] in [[w, h], [h, w]] {
                let bands = natural_bands(w, h).min(AnalysisParams::MAX_BANDS) as usize;
                let plan = LargePlan::new(w, h, bands, Window::Hann)
                    .unwrap_or_else(|| panic!("{w}×{h} is analysed from windows"));
                let sizes = plan.leakage_sizes();
                for (size, bands) in [Some(sizes.fine), Some(sizes.coarse), sizes.whole]
                    .into_iter()
                    .flatten()
                {
                    let key = Key {
                        size,
                        bands,
                        noise: Noise::Plane(plane),
                        window: Window::Hann,
                        precision: Precision::Standard,
                    };
                    if !keys.contains(&key) {
                        keys.push(key);
                    }
                }
            }
        }
        keys
    }

    /// Photo sizes whose large-photo matrices the table holds (landscape; the table has both ways
    /// up): phones' and cameras' 4:3 and 3:2 sensors from 5 to 48 MP, and video frames.
    #[cfg(test)]
    const LARGE_PHOTO_SIZES: [[u32; 2]; 30] = [
        // 4:3: phones (5, 8, 12, 12.5, 16, 48 MP) and Micro Four Thirds cameras.
        [2592, 1944],
        [3264, 2448],
        [4000, 3000],
        [4032, 3024],
        [4080, 3072],
        [4608, 3456],
        [4624, 3472],
        [5184, 3888],
        [8000, 6000],
        [8064, 6048],
        // 3:2: APS-C and full-frame cameras (6 to 46 MP).
        [3000, 2000],
        [4288, 2848],
        [4928, 3264],
        [5184, 3456],
        [5472, 3648],
        [5616, 3744],
        [6000, 4000],
        [6016, 4016],
        [6048, 4024],
        [6240, 4160],
        [6720, 4480],
        [6960, 4640],
        [7952, 5304],
        [8192, 5464],
        [8256, 5504],
        // 16:9 and wider video frames (4K UHD, DCI 4K, 5K, 8K).
        [3840, 2160],
        [4096, 2160],
        [5120, 2880],
        [7680, 4320],
        // Square: 4096² textures.
        [4096, 4096],
    ];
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Where the table lives in the source tree.
    fn table_path() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/measure/leakage_table.txt")
    }

    /// Regenerates the table: `PISTEX_BLESS=1 cargo test --release -p pistex --lib
    /// write_leakage_table -- --ignored` (about a minute on two cores). Run it whenever the noise,
    /// its rendering or the band powers change: `leakage_table_matches_measurement` then fails.
    #[test]
    #[ignore = "measures every entry of the table; run with PISTEX_BLESS=1 to rewrite it"]
    fn write_leakage_table() {
        if std::env::var_os("PISTEX_BLESS").is_none() {
            return;
        }
        let mut text = String::from(
            "# Leakage matrices of the default configuration (docs/METHOD.md §5.2, §10.1), measured by\n\
             # `PISTEX_BLESS=1 cargo test --release -p pistex --lib write_leakage_table -- --ignored`.\n\
             # Per entry: the key, then the matrix row-major (row = measured octave). Do not edit.\n",
        );
        for key in table::keys() {
            let m = measure_uncached(&key).expect("a valid key");
            let values: Vec<String> = m.iter().flatten().map(|v| format!("{v:?}")).collect();
            text.push_str(&format!("{key:?}\n{}\n", values.join(" ")));
        }
        std::fs::write(table_path(), text).expect("write the table");
    }

    /// The shipped table is what the measurement gives today, for every entry cheap enough to
    /// measure in a test (edges up to 128 px: all analysis entries up to 128², the solid refit's up
    /// to 5 bands), and it holds every key it is meant to.
    #[test]
    fn leakage_table_matches_measurement() {
        let entries = table::parse(table::TEXT);
        let keys = table::keys();
        assert_eq!(entries.len(), keys.len(), "one entry per key");
        let mut checked = 0;
        for key in keys {
            let shipped = entries
                .get(&format!("{key:?}"))
                .unwrap_or_else(|| panic!("{key:?} is missing from the table"));
            assert_eq!(shipped.len(), key.bands, "{key:?}: bands");
            if key.size[0] > 128 {
                continue;
            }
            let measured = measure_uncached(&key).expect("a valid key");
            let scale = measured
                .iter()
                .flatten()
                .fold(0.0f64, |m, v| m.max(v.abs()));
            for (a, b) in shipped.iter().flatten().zip(measured.iter().flatten()) {
                // Measured: identical (difference 0) on x86-64; the bar allows for another
                // platform's libm in the window and the FFT twiddles.
                assert!(
                    (a - b).abs() <= 1e-9 * scale,
                    "{key:?}: shipped {a} vs measured {b}"
                );
            }
            checked += 1;
        }
        assert!(checked >= 12, "only {checked} entries checked");
    }

    /// A key the table lacks is measured, and the table does not change a measurement it holds.
    #[test]
    fn lookup_falls_back_to_measuring() {
        let key = Key {
            size: [40, 24],
            bands: 4,
            noise: Noise::Plane(table::default_plane()),
            window: Window::Hann,
            precision: Precision::Standard,
        };
        assert!(table::lookup(&key).is_none(), "not a table size");
        let a = measure(key).expect("measured");
        let b = measure_uncached(&key).expect("measured");
        assert_eq!(*a, *b, "same matrix");
        let parsed = table::parse("# c\nk\n0.5 0.25 0.125 1\nbad\n1 x\nodd\n1 2 3\n");
        assert_eq!(parsed.len(), 1, "only the square, parseable entry");
        assert_eq!(
            *parsed["k"],
            vec![vec![0.5, 0.25], vec![0.125, 1.0]],
            "row-major"
        );
    }
}
