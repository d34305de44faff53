//! Wavelet-noise tiles (Cook & DeRose 2005), in 2D and 3D.
//!
//! METHOD §1: fill a periodic tile with Gaussian values, subtract the part that the next coarser
//! scale can represent (analysis filter down, quadratic B-spline refinement up, along each axis in
//! turn), then add a copy shifted by an odd offset on every axis. Evaluated with a periodic quadratic
//! B-spline, the tile is band-limited to about one octave: `1/4 < |f|∞ < 1/2` cycles per coefficient.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use super::rng::{STREAM_TILE_2D, STREAM_TILE_3D, SplitMix64};

/// The 32-tap analysis (downsampling) filter `a[-16..=15]` of Cook & DeRose 2005, appendix.
///
/// `ANALYSIS[j]` is `a[j - 16]`. The published C loop reads one tap past this array; we do not.
pub const ANALYSIS: [f64; 32] = [
    0.000334, -0.001528, 0.000410, 0.003545, -0.000938, -0.008233, 0.002172, 0.019120, -0.005040,
    -0.044412, 0.011655, 0.103311, -0.025936, -0.243780, 0.033979, 0.655340, 0.655340, 0.033979,
    -0.243780, -0.025936, 0.103311, 0.011655, -0.044412, -0.005040, 0.019120, 0.002172, -0.008233,
    -0.000938, 0.003546, 0.000410, -0.001528, 0.000334,
];

/// Quadratic B-spline refinement (upsampling) filter `p[-2..=1]`; `REFINE[j]` is `p[j - 2]`.
pub const REFINE: [f64; 4] = [0.25, 0.75, 0.75, 0.25];

/// Smallest accepted tile edge, in coefficients.
pub const MIN_TILE_SIZE: u32 = 8;
/// Largest accepted 2D tile edge, in coefficients.
pub const MAX_TILE_SIZE_2D: u32 = 2048;
/// Largest accepted 3D tile edge, in coefficients.
pub const MAX_TILE_SIZE_3D: u32 = 256;

/// Whether `size` is an accepted tile edge for a `dims`-dimensional tile: even, at least
/// [`MIN_TILE_SIZE`], at most [`MAX_TILE_SIZE_2D`] (2D) or [`MAX_TILE_SIZE_3D`] (3D).
#[must_use]
pub fn is_valid_tile_size(size: u32, dims: u32) -> bool {
    let max = if dims == 2 {
        MAX_TILE_SIZE_2D
    } else {
        MAX_TILE_SIZE_3D
    };
    size.is_multiple_of(2) && (MIN_TILE_SIZE..=max).contains(&size)
}

/// The accepted tile edges of [`is_valid_tile_size`], in words.
#[must_use]
pub fn tile_size_range(dims: u32) -> &'static str {
    if dims == 2 {
        "even numbers in 8..=2048"
    } else {
        "even numbers in 8..=256"
    }
}

/// A periodic wavelet-noise tile of `size^dims` coefficients.
#[derive(Clone, PartialEq)]
pub struct Tile {
    size: u32,
    dims: u32,
    data: Vec<f32>,
    variance: f64,
}

impl std::fmt::Debug for Tile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tile")
            .field("size", &self.size)
            .field("dims", &self.dims)
            .field("variance", &self.variance)
            .finish_non_exhaustive()
    }
}

impl Tile {
    /// Builds the 2D tile of edge `size` (even, `MIN_TILE_SIZE..=MAX_TILE_SIZE_2D`) for `seed`.
    ///
    /// # Panics
    /// If `size` is odd or out of range (a programmer error: models are validated before this).
    #[must_use]
    pub fn new_2d(seed: u64, size: u32) -> Self {
        assert!(
            is_valid_tile_size(size, 2),
            "2D tile size {size} must be even and within {MIN_TILE_SIZE}..={MAX_TILE_SIZE_2D}"
        );
        Self::generate(seed, size, 2)
    }

    /// Builds the 3D tile of edge `size` (even, `MIN_TILE_SIZE..=MAX_TILE_SIZE_3D`) for `seed`.
    ///
    /// # Panics
    /// If `size` is odd or out of range.
    #[must_use]
    pub fn new_3d(seed: u64, size: u32) -> Self {
        assert!(
            is_valid_tile_size(size, 3),
            "3D tile size {size} must be even and within {MIN_TILE_SIZE}..={MAX_TILE_SIZE_3D}"
        );
        Self::generate(seed, size, 3)
    }

    /// The tile of `seed`, `size` and `dims` (2 or 3) from a process-wide cache, generated on first
    /// use: textures with the same seed (an analysis and its texture, the two ends of a morph, the
    /// objects of a scene) share one tile. The cache keeps the last 32 tiles.
    ///
    /// # Panics
    /// As [`Self::new_2d`] and [`Self::new_3d`].
    #[must_use]
    pub fn shared(seed: u64, size: u32, dims: u32) -> Arc<Self> {
        type Cache = Mutex<HashMap<(u64, u32, u32), Arc<Tile>>>;
        static CACHE: OnceLock<Cache> = OnceLock::new();
        let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
        let key = (seed, size, dims);
        if let Some(t) = cache
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .get(&key)
        {
            return Arc::clone(t);
        }
        let tile = Arc::new(if dims == 2 {
            Self::new_2d(seed, size)
        } else {
            Self::new_3d(seed, size)
        });
        let mut map = cache
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if map.len() >= 32 {
            map.clear();
        }
        Arc::clone(map.entry(key).or_insert(tile))
    }

    fn generate(seed: u64, size: u32, dims: u32) -> Self {
        let n = size as usize;
        let len = n.pow(dims);
        let stream = if dims == 2 {
            STREAM_TILE_2D
        } else {
            STREAM_TILE_3D
        };
        let mut rng = SplitMix64::new(seed, stream);
        // Step 1: Gaussian values in storage order (x fastest, then y, then z).
        let noise: Vec<f64> = (0..len).map(|_| rng.next_gaussian()).collect();
        // Steps 2–3: coarse = up(down(·)) along x, then y (then z); subtract it.
        let mut coarse = noise.clone();
        let mut line = vec![0.0; n];
        let mut down = vec![0.0; n / 2];
        for axis in 0..dims as usize {
            let stride = n.pow(axis as u32);
            for start in line_starts(n, dims as usize, axis) {
                for (k, v) in line.iter_mut().enumerate() {
                    *v = coarse[start + k * stride];
                }
                downsample(&line, &mut down);
                for (k, v) in line.iter_mut().enumerate() {
                    *v = upsample_at(&down, k);
                }
                for (k, v) in line.iter().enumerate() {
                    coarse[start + k * stride] = *v;
                }
            }
        }
        let band: Vec<f64> = noise.iter().zip(&coarse).map(|(a, b)| a - b).collect();
        // Step 4: add a copy shifted by an odd offset on every axis.
        let offset = if (n / 2).is_multiple_of(2) {
            n / 2 + 1
        } else {
            n / 2
        };
        let mut data = vec![0.0f32; len];
        for (i, out) in data.iter_mut().enumerate() {
            let mut j = 0;
            let mut rest = i;
            let mut stride = 1;
            for _ in 0..dims {
                let c = rest % n;
                rest /= n;
                j += ((c + offset) % n) * stride;
                stride *= n;
            }
            *out = (band[i] + band[j]) as f32;
        }
        let mut tile = Self {
            size,
            dims,
            data,
            variance: 0.0,
        };
        tile.variance = tile.variance_at_random_positions();
        tile
    }

    /// Edge length in coefficients.
    #[must_use]
    pub fn size(&self) -> u32 {
        self.size
    }

    /// Number of axes: 2 or 3.
    #[must_use]
    pub fn dims(&self) -> u32 {
        self.dims
    }

    /// The coefficients, x fastest, then y, then z.
    #[must_use]
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// σ_N²: the variance of the evaluated noise at a uniformly random continuous position.
    ///
    /// # How it is computed
    /// Exactly, from the tile, not by sampling. With per-axis B-spline weights `w_a(t)`, `a ∈ {0,1,2}`,
    /// and `t` uniform in `[0, 1)`, the expectation of `N²` over positions is
    /// `Σ_d K(d_x) K(d_y) [K(d_z)] R(d) / n^dims`, where `R(d) = Σ_c c[x] c[x + d]` is the tile's periodic
    /// autocorrelation at lag `d ∈ [-2, 2]^dims` and `K(d) = Σ_{a − a' = d} ∫₀¹ w_a w_a' dt` is the
    /// B-spline's autocorrelation: `K(0) = 66/120`, `K(±1) = 26/120`, `K(±2) = 1/120`.
    /// The tile's mean is zero by construction, so this is the variance.
    #[must_use]
    pub fn variance(&self) -> f64 {
        self.variance
    }

    fn variance_at_random_positions(&self) -> f64 {
        const K: [f64; 5] = [
            1.0 / 120.0,
            26.0 / 120.0,
            66.0 / 120.0,
            26.0 / 120.0,
            1.0 / 120.0,
        ];
        self.weighted_autocorrelation(&K)
    }

    /// Variance of the noise sampled on the integer grid shifted by `phase` (the same on every axis):
    /// the mean of `N(k + phase)²` over all grid points `k` of one period.
    #[must_use]
    pub fn variance_at_phase(&self, phase: f64) -> f64 {
        let w = spline_weights(phase as f32).map(f64::from);
        // k(d) = Σ_{a − a' = d} w_a w_a'
        let mut k = [0.0; 5];
        for a in 0..3 {
            for b in 0..3 {
                k[a + 2 - b] += w[a] * w[b];
            }
        }
        self.weighted_autocorrelation(&k)
    }

    fn weighted_autocorrelation(&self, k: &[f64; 5]) -> f64 {
        let n = self.size as i64;
        let len = self.data.len();
        let dims = self.dims as usize;
        let mut total = 0.0;
        let lags: Vec<[i64; 3]> = match dims {
            2 => (-2..=2)
                .flat_map(|y| (-2..=2).map(move |x| [x, y, 0]))
                .collect(),
            _ => (-2..=2)
                .flat_map(|z| (-2..=2).flat_map(move |y| (-2..=2).map(move |x| [x, y, z])))
                .collect(),
        };
        for lag in lags {
            let mut weight = 1.0;
            for l in lag.iter().take(dims) {
                weight *= k[(l + 2) as usize];
            }
            let nu = n as usize;
            let wrap = |v: i64| v.rem_euclid(n) as usize;
            let planes = if dims == 2 { 1 } else { nu };
            let shift = wrap(lag[0]);
            let mut r = 0.0;
            for z in 0..planes {
                let zj = if dims == 2 {
                    0
                } else {
                    wrap(z as i64 + lag[2])
                };
                for y in 0..nu {
                    let yj = wrap(y as i64 + lag[1]);
                    let a = &self.data[(z * nu + y) * nu..][..nu];
                    let b = &self.data[(zj * nu + yj) * nu..][..nu];
                    // Σ_x a[x] · b[(x + shift) mod n], in two contiguous pieces.
                    let (b_hi, b_lo) = (&b[shift..], &b[..shift]);
                    let (a_lo, a_hi) = a.split_at(nu - shift);
                    r += a_lo
                        .iter()
                        .zip(b_hi)
                        .chain(a_hi.iter().zip(b_lo))
                        .map(|(&p, &q)| f64::from(p) * f64::from(q))
                        .sum::<f64>();
                }
            }
            total += weight * r;
        }
        total / len as f64
    }
}

/// Starting indices of every line along `axis` in a `n^dims` array (x fastest).
fn line_starts(n: usize, dims: usize, axis: usize) -> Vec<usize> {
    let len = n.pow(dims as u32);
    let stride = n.pow(axis as u32);
    (0..len)
        .filter(|i| (i / stride).is_multiple_of(n))
        .collect()
}

/// `down[i] = Σ_k a[k − 2i] · x[k mod n]` for `k − 2i` in `-16..=15`.
fn downsample(x: &[f64], down: &mut [f64]) {
    let n = x.len() as i64;
    for (i, d) in down.iter_mut().enumerate() {
        let mut sum = 0.0;
        for (j, a) in ANALYSIS.iter().enumerate() {
            let k = 2 * i as i64 + j as i64 - 16;
            sum += a * x[k.rem_euclid(n) as usize];
        }
        *d = sum;
    }
}

/// `up[i] = Σ_{k = i/2}^{i/2 + 1} p[i − 2k] · down[k mod (n/2)]`.
fn upsample_at(down: &[f64], i: usize) -> f64 {
    let half = down.len();
    let mut sum = 0.0;
    for k in i / 2..=i / 2 + 1 {
        let tap = i as i64 - 2 * k as i64 + 2;
        sum += REFINE[tap as usize] * down[k % half];
    }
    sum
}

/// Periodic quadratic B-spline weights for a position whose fractional part is `phase`.
///
/// Returns the weights of the coefficients `mid − 1`, `mid`, `mid + 1` where
/// `mid = ceil(p − 0.5)`: with `t = mid − (p − 0.5)`, `w0 = t²/2`, `w2 = (1 − t)²/2`, `w1 = 1 − w0 − w2`.
#[must_use]
pub fn spline_weights(p: f32) -> [f32; 3] {
    let mid = (p - 0.5).ceil();
    let t = mid - (p - 0.5);
    let w0 = 0.5 * t * t;
    let w2 = 0.5 * (1.0 - t) * (1.0 - t);
    [w0, 1.0 - w0 - w2, w2]
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEST_SEED: u64 = 0x5EED;

    #[test]
    fn analysis_filter_is_normalised() {
        // In Cook & DeRose's scaling the analysis taps sum to 1 (to the published rounding) and the
        // refinement taps to 2, so a constant survives down-then-up unchanged.
        let a: f64 = ANALYSIS.iter().sum();
        let p: f64 = REFINE.iter().sum();
        assert!((a - 1.0).abs() < 1e-5, "analysis taps sum to {a}");
        assert!((p - 2.0).abs() < 1e-12, "refinement taps sum to {p}");
    }

    #[test]
    fn tile_has_zero_mean_and_expected_variance_2d() {
        for seed in [TEST_SEED, 1, 2] {
            let tile = Tile::new_2d(seed, 128);
            let mean: f64 =
                tile.data().iter().map(|&v| f64::from(v)).sum::<f64>() / tile.data().len() as f64;
            assert!(mean.abs() < 1e-3, "tile mean {mean}");
            let v = tile.variance();
            // METHOD §1: about 0.265–0.27 for n = 128; the issue asks for 0.25–0.29.
            assert!((0.25..=0.29).contains(&v), "σ_N² = {v} for seed {seed}");
        }
    }

    #[test]
    fn tile_variance_3d_is_about_0_2() {
        let v = Tile::new_3d(TEST_SEED, 32).variance();
        assert!((0.17..=0.23).contains(&v), "3D σ_N² = {v}");
    }

    #[test]
    fn grid_variance_depends_on_phase() {
        // METHOD §8: at integer positions ≈ 0.363, at half-integers ≈ 0.171 (n = 128).
        let tile = Tile::new_2d(TEST_SEED, 128);
        let at_int = tile.variance_at_phase(0.0);
        let at_half = tile.variance_at_phase(0.5);
        assert!(
            (0.33..0.40).contains(&at_int),
            "integer-phase variance {at_int}"
        );
        assert!(
            (0.15..0.19).contains(&at_half),
            "half-phase variance {at_half}"
        );
    }

    #[test]
    fn spline_weights_sum_to_one() {
        for i in 0..100 {
            let p = -3.0 + i as f32 * 0.0731;
            let w = spline_weights(p);
            let s: f32 = w.iter().sum();
            assert!((s - 1.0).abs() < 1e-6, "weights {w:?} at {p}");
            assert!(w.iter().all(|&x| x >= 0.0), "negative weight {w:?} at {p}");
        }
    }
}
