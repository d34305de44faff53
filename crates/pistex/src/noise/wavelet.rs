//! Noise tiles in 2D and 3D: wavelet noise (Cook & DeRose 2005) and isotropic bands
//! ([`super::isotropic`]).
//!
//! docs/METHOD.md §1.2: fill a periodic tile with Gaussian values, subtract the part that the next coarser
//! scale can represent (analysis filter down, quadratic B-spline refinement up, along each axis in
//! turn), then add a copy shifted by an odd offset on every axis. Evaluated with a periodic quadratic
//! B-spline, the tile is band-limited to about one octave: `1/4 < |f|∞ < 1/2` cycles per coefficient.

use std::sync::Arc;

use super::isotropic::{NoiseKind, Spectrum, filter, filter_f64, line_starts};
use super::rng::{STREAM_TILE_2D, STREAM_TILE_3D, SplitMix64};
use super::spline::cell;
use crate::cache::Cache;
use crate::error::{Error, Result};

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

/// The analysis's default seed ([`crate::AnalysisParams::DEFAULT_SEED`]).
pub(crate) const DEFAULT_SEED: u64 = 1;
/// The analysis's default 2D tile edge, Cook & DeRose's 128
/// ([`crate::AnalysisParams::DEFAULT_TILE_SIZE`]).
pub(crate) const DEFAULT_TILE_SIZE_2D: u32 = 128;
/// The analysis's default 3D tile edge: 64³ coefficients, 1 MiB of `f32`
/// ([`crate::AnalysisParams::DEFAULT_TILE_SIZE_3D`]).
pub(crate) const DEFAULT_TILE_SIZE_3D: u32 = 64;

/// Smallest accepted tile edge, in coefficients.
pub const MIN_TILE_SIZE: u32 = 8;
/// Largest accepted 2D tile edge, in coefficients.
pub const MAX_TILE_SIZE_2D: u32 = 2048;
/// Largest accepted 3D tile edge, in coefficients.
pub const MAX_TILE_SIZE_3D: u32 = 256;
/// Tiles kept by [`Tile::shared`]'s cache.
pub const TILE_CACHE_SIZE: usize = 32;

/// The number of axes of a tile: a 2D tile for planar textures, a 3D one for solid textures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Dims {
    /// `n × n` coefficients.
    Two,
    /// `n × n × n` coefficients.
    Three,
}

impl Dims {
    /// 2 or 3.
    #[must_use]
    pub const fn count(self) -> u32 {
        match self {
            Self::Two => 2,
            Self::Three => 3,
        }
    }

    /// Largest accepted tile edge: [`MAX_TILE_SIZE_2D`] or [`MAX_TILE_SIZE_3D`].
    #[must_use]
    pub const fn max_tile_size(self) -> u32 {
        match self {
            Self::Two => MAX_TILE_SIZE_2D,
            Self::Three => MAX_TILE_SIZE_3D,
        }
    }

    /// The accepted tile edges, in words.
    #[must_use]
    pub const fn tile_sizes(self) -> &'static str {
        match self {
            Self::Two => "even numbers in 8..=2048",
            Self::Three => "even numbers in 8..=256",
        }
    }

    /// Whether `size` is an accepted tile edge: even, at least [`MIN_TILE_SIZE`], at most
    /// [`Self::max_tile_size`].
    #[must_use]
    pub const fn is_valid_tile_size(self, size: u32) -> bool {
        size.is_multiple_of(2) && size >= MIN_TILE_SIZE && size <= self.max_tile_size()
    }
}

/// A periodic noise tile of `size^dims` coefficients.
#[derive(Clone, PartialEq)]
pub struct Tile {
    size: u32,
    dims: Dims,
    kind: NoiseKind,
    data: Vec<f32>,
    variance: f64,
    /// [`Self::phase_coefficients`].
    phase: Vec<f64>,
}

impl std::fmt::Debug for Tile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tile")
            .field("size", &self.size)
            .field("dims", &self.dims)
            .field("kind", &self.kind)
            .field("variance", &self.variance)
            .finish_non_exhaustive()
    }
}

impl Tile {
    /// Builds the tile of edge `size` and `dims` axes of `kind` for `seed` (docs/FORMAT.md §2).
    ///
    /// # Errors
    /// [`Error::InvalidParam`] if `size` is not [`Dims::is_valid_tile_size`].
    pub fn new(seed: u64, size: u32, dims: Dims, kind: NoiseKind) -> Result<Self> {
        if !dims.is_valid_tile_size(size) {
            return Err(Error::InvalidParam {
                name: "tile_size",
                value: f64::from(size),
                range: dims.tile_sizes(),
            });
        }
        Ok(Self::generate(seed, size, dims, kind))
    }

    /// [`Self::new`] from a process-wide cache: textures with the same seed (an analysis and its
    /// texture, the two ends of a morph, the objects of a scene) share one tile. The cache keeps the
    /// [`TILE_CACHE_SIZE`] most recently used tiles.
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn shared(seed: u64, size: u32, dims: Dims, kind: NoiseKind) -> Result<Arc<Self>> {
        static CACHE: Cache<(u64, u32, Dims, NoiseKind), Arc<Tile>> = Cache::new(TILE_CACHE_SIZE);
        CACHE.get_or_try_insert((seed, size, dims, kind), || {
            Self::new(seed, size, dims, kind).map(Arc::new)
        })
    }

    fn generate(seed: u64, size: u32, dims: Dims, kind: NoiseKind) -> Self {
        let n = size as usize;
        let dims_n = dims.count();
        let data = match (kind, dims) {
            (NoiseKind::CookDeRose, _) => cook_derose(&white(seed, size, dims), n, dims_n),
            (NoiseKind::Isotropic, Dims::Two) => filter(&shared_spectrum(seed, size)),
            // One solid tile per texture: not worth keeping its spectrum (10 MB for 64³).
            (NoiseKind::Isotropic, Dims::Three) => {
                filter(&Spectrum::of(&white(seed, size, dims), n, dims_n))
            }
        };
        Self::from_data(size, dims, kind, data)
    }

    /// The tile of band `i` of an anisotropic model (docs/FORMAT.md §2c): the isotropic 2D tile of
    /// `seed` with its band's amplitude times `sqrt(angular_power(profile, θ))`, scaled so that its
    /// σ_N² is the isotropic tile's `sigma2` (up to `f32` rounding): the scale
    /// `sqrt(sigma2 / σ²)` is applied to the filtered values before rounding, `σ²` being the
    /// [`Self::variance`] of the unscaled values rounded to `f32`. An empty profile gives the
    /// isotropic tile itself.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] if `size` is not a valid 2D tile edge.
    pub fn anisotropic(seed: u64, size: u32, profile: &[f32], sigma2: f64) -> Result<Self> {
        if !Dims::Two.is_valid_tile_size(size) {
            return Err(Error::InvalidParam {
                name: "tile_size",
                value: f64::from(size),
                range: Dims::Two.tile_sizes(),
            });
        }
        let values = filter_f64(&shared_spectrum(seed, size), Some(profile));
        let rounded: Vec<f32> = values.iter().map(|&v| v as f32).collect();
        let unscaled = Self::from_data(size, Dims::Two, NoiseKind::Isotropic, rounded);
        let scale = if unscaled.variance > 0.0 {
            (sigma2 / unscaled.variance).sqrt()
        } else {
            0.0
        };
        let data = values.iter().map(|&v| (v * scale) as f32).collect();
        Ok(Self::from_data(size, Dims::Two, NoiseKind::Isotropic, data))
    }

    /// [`Self::anisotropic`] from a process-wide cache keyed by seed, size, profile and σ².
    ///
    /// # Errors
    /// As [`Self::anisotropic`].
    pub fn shared_anisotropic(
        seed: u64,
        size: u32,
        profile: &[f32],
        sigma2: f64,
    ) -> Result<Arc<Self>> {
        type Key = (u64, u32, Vec<u32>, u64);
        static CACHE: Cache<Key, Arc<Tile>> = Cache::new(TILE_CACHE_SIZE);
        let bits = profile.iter().map(|v| v.to_bits()).collect();
        CACHE.get_or_try_insert((seed, size, bits, sigma2.to_bits()), || {
            Self::anisotropic(seed, size, profile, sigma2).map(Arc::new)
        })
    }

    /// A tile of `data` with its variance and phase coefficients computed.
    fn from_data(size: u32, dims: Dims, kind: NoiseKind, data: Vec<f32>) -> Self {
        let mut tile = Self {
            size,
            dims,
            kind,
            data,
            variance: 0.0,
            phase: Vec::new(),
        };
        let r = tile.autocorrelation();
        tile.variance = tile.weighted_sum(&r, &RANDOM_POSITION_KERNEL);
        tile.phase = tile.phase_sums(&r);
        tile
    }

    /// Edge length in coefficients.
    #[must_use]
    pub fn size(&self) -> u32 {
        self.size
    }

    /// How the tile was made.
    #[must_use]
    pub fn kind(&self) -> NoiseKind {
        self.kind
    }

    /// The scale at which band `i` reads this tile: `density · 2^−i` coefficients per exemplar
    /// pixel ([`NoiseKind::density`]).
    #[must_use]
    pub fn band_scale(&self, i: usize) -> f32 {
        self.kind.density() * 0.5f32.powi(i.min(64) as i32)
    }

    /// Number of axes.
    #[must_use]
    pub fn dims(&self) -> Dims {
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

    /// Variance of the noise sampled on the integer grid shifted by `phase` (the same on every axis):
    /// the mean of `N(k + phase)²` over all grid points `k` of one period.
    #[must_use]
    pub fn variance_at_phase(&self, phase: f64) -> f64 {
        let w = cell(phase as f32, self.size).w.map(f64::from);
        // k(d) = Σ_{a − a' = d} w_a w_a'
        let mut k = [0.0; 5];
        for a in 0..3 {
            for b in 0..3 {
                k[a + 2 - b] += w[a] * w[b];
            }
        }
        self.weighted_autocorrelation(&k)
    }

    /// The coefficients of the variance at a sampling phase, per unit of σ_N² (docs/METHOD.md §10.2):
    /// the mean of `N²` over all positions whose fractional cell positions have
    /// `u_a = (t_a(1 − t_a))²` on each axis `a` (`t` as in [`super::Cell`]; `u = 4·w_0·w_2` of its
    /// weights) is `σ_N² · Σ_m c_m Π_a u_a^{m_a}`, the sum over the `2^dims` corners `m` of
    /// `{0, 1}^dims` (index `m_x + 2 m_y + 4 m_z`). Multilinear because each axis's sampled
    /// B-spline kernel is linear in `u`: `k(0) = 1/2 + 3u/2`, `k(±1) = 1/4 − u`, `k(±2) = u/4`.
    /// At `u = 1/30` on every axis (the mean over phases) it is 1.
    #[must_use]
    pub fn phase_coefficients(&self) -> &[f64] {
        &self.phase
    }

    /// [`Self::phase_coefficients`] from the autocorrelation `r`.
    fn phase_sums(&self, r: &[([i64; 3], f64)]) -> Vec<f64> {
        // Per axis: k(d) = A(d) + u·B(d), d = −2..2.
        const A: [f64; 5] = [0.0, 0.25, 0.5, 0.25, 0.0];
        const B: [f64; 5] = [0.25, -1.0, 1.5, -1.0, 0.25];
        let dims = self.dims.count() as usize;
        (0..1usize << dims)
            .map(|m| {
                let total: f64 = r
                    .iter()
                    .map(|(lag, rv)| {
                        let w: f64 = (0..dims)
                            .map(|a| {
                                let k = if m >> a & 1 == 1 { &B } else { &A };
                                k[(lag[a] + 2) as usize]
                            })
                            .product();
                        w * rv
                    })
                    .sum();
                total / self.data.len() as f64 / self.variance
            })
            .collect()
    }

    fn weighted_autocorrelation(&self, k: &[f64; 5]) -> f64 {
        self.weighted_sum(&self.autocorrelation(), k)
    }

    /// `Σ_d k(d_x) k(d_y) [k(d_z)] r(d) / n^dims`.
    fn weighted_sum(&self, r: &[([i64; 3], f64)], k: &[f64; 5]) -> f64 {
        let dims = self.dims.count() as usize;
        let mut total = 0.0;
        for &(lag, r) in r {
            let mut weight = 1.0;
            for l in lag.iter().take(dims) {
                weight *= k[(l + 2) as usize];
            }
            total += weight * r;
        }
        total / self.data.len() as f64
    }

    /// The tile's periodic autocorrelation `R(d) = Σ_c c[x] c[x + d]` at every lag `d ∈ [−2, 2]^dims`
    /// (x fastest, then y, then z), unnormalized.
    ///
    /// Each lag's sum runs over the rows in order, each row's products `c[x]·c[x + d]` added in
    /// order of `x` from zero; the five x-lags of one row pair are summed side by side (five
    /// independent chains of additions, each in that order, so the same bits as one lag at a
    /// time, test `autocorrelation_is_the_lag_by_lag_sum`), from a copy of the tile in `f64` with
    /// every row padded by two wrapped entries on each side.
    fn autocorrelation(&self) -> Vec<([i64; 3], f64)> {
        let nu = self.size as usize;
        let n = self.size as i64;
        let wrap = |v: i64| v.rem_euclid(n) as usize;
        let (planes, z_lags): (usize, &[i64]) = match self.dims {
            Dims::Two => (1, &[0]),
            Dims::Three => (nu, &[-2, -1, 0, 1, 2]),
        };
        // Row `j` of the tile at `padded[j·w..][..w]`, `w = n + 4`: entry `i` is `c[(i − 2) mod n]`,
        // so that `c[(x + d) mod n] = padded[j·w + x + d + 2]`.
        let w = nu + 4;
        let mut padded = Vec::with_capacity(self.data.len() / nu * w);
        for line in self.data.chunks_exact(nu) {
            let at = |d: i64| f64::from(line[wrap(d)]);
            padded.extend([at(-2), at(-1)]);
            padded.extend(line.iter().map(|&v| f64::from(v)));
            padded.extend([at(n), at(n + 1)]);
        }
        let row = |z: usize, y: usize| &padded[(z * nu + y) * w..][..w];
        let mut out = Vec::with_capacity(z_lags.len() * 25);
        for &lz in z_lags {
            for ly in -2..=2i64 {
                let mut r = [0.0f64; 5];
                for z in 0..planes {
                    let zj = match self.dims {
                        Dims::Two => 0,
                        Dims::Three => wrap(z as i64 + lz),
                    };
                    for y in 0..nu {
                        let a = &row(z, y)[2..nu + 2];
                        let b = row(zj, wrap(y as i64 + ly));
                        let mut sums = [0.0f64; 5];
                        for (&p, e) in a.iter().zip(b.windows(5)) {
                            for (acc, &q) in sums.iter_mut().zip(e) {
                                *acc += p * q;
                            }
                        }
                        for (acc, v) in r.iter_mut().zip(sums) {
                            *acc += v;
                        }
                    }
                }
                out.extend((-2..=2i64).zip(r).map(|(lx, v)| ([lx, ly, lz], v)));
            }
        }
        out
    }
}

/// The [`Spectrum`] of the 2D white noise of `seed` at edge `size`, from a process-wide cache: the
/// isotropic tile and every directional band's tile of a model share it (docs/PERFORMANCE.md).
fn shared_spectrum(seed: u64, size: u32) -> Arc<Spectrum> {
    static CACHE: Cache<(u64, u32), Arc<Spectrum>> = Cache::new(4);
    let made: Result<_, std::convert::Infallible> = CACHE.get_or_try_insert((seed, size), || {
        Ok(Arc::new(Spectrum::of(
            &white(seed, size, Dims::Two),
            size as usize,
            2,
        )))
    });
    match made {
        Ok(spectrum) => spectrum,
        Err(never) => match never {},
    }
}

/// Step 1 of every tile (docs/FORMAT.md §2): `size^dims` Gaussian values of `seed`'s tile stream, in
/// storage order (x fastest, then y, then z).
fn white(seed: u64, size: u32, dims: Dims) -> Vec<f64> {
    let stream = match dims {
        Dims::Two => STREAM_TILE_2D,
        Dims::Three => STREAM_TILE_3D,
    };
    let len = (size as usize).pow(dims.count());
    let mut rng = SplitMix64::new(seed, stream);
    (0..len).map(|_| rng.next_gaussian()).collect()
}

/// The B-spline's autocorrelation `K(d) = Σ_{a − a' = d} ∫₀¹ w_a w_a' dt` at lags −2..2.
const RANDOM_POSITION_KERNEL: [f64; 5] = [
    1.0 / 120.0,
    26.0 / 120.0,
    66.0 / 120.0,
    26.0 / 120.0,
    1.0 / 120.0,
];

/// Steps 2–4 of a Cook–DeRose tile (docs/FORMAT.md §2) from its Gaussian values `noise`.
fn cook_derose(noise: &[f64], n: usize, dims_n: u32) -> Vec<f32> {
    let len = noise.len();
    // Steps 2–3: coarse = up(down(·)) along x, then y (then z); subtract it.
    let mut coarse = noise.to_vec();
    let mut line = vec![0.0; n];
    let mut down = vec![0.0; n / 2];
    for axis in 0..dims_n as usize {
        let stride = n.pow(axis as u32);
        for start in line_starts(n, dims_n as usize, axis) {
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
        for _ in 0..dims_n {
            let c = rest % n;
            rest /= n;
            j += ((c + offset) % n) * stride;
            stride *= n;
        }
        *out = (band[i] + band[j]) as f32;
    }
    data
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
            let tile = Tile::new(seed, 128, Dims::Two, NoiseKind::CookDeRose).expect("tile");
            let mean: f64 =
                tile.data().iter().map(|&v| f64::from(v)).sum::<f64>() / tile.data().len() as f64;
            assert!(mean.abs() < 1e-3, "tile mean {mean}");
            let v = tile.variance();
            // docs/METHOD.md §3.1: about 0.265–0.27 for n = 128.
            assert!((0.25..=0.29).contains(&v), "σ_N² = {v} for seed {seed}");
        }
    }

    #[test]
    fn tile_variance_3d_is_about_0_2() {
        let v = Tile::new(TEST_SEED, 32, Dims::Three, NoiseKind::CookDeRose)
            .expect("tile")
            .variance();
        assert!((0.17..=0.23).contains(&v), "3D σ_N² = {v}");
    }

    #[test]
    fn grid_variance_depends_on_phase() {
        // docs/METHOD.md §3.2: at integer positions ≈ 0.363, at half-integers ≈ 0.171 (n = 128).
        let tile = Tile::new(TEST_SEED, 128, Dims::Two, NoiseKind::CookDeRose).expect("tile");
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

    /// `R(d)` one lag at a time, each row's products summed in order of `x` and the rows added
    /// in order: the definition that `Tile::autocorrelation` computes five lags at a time.
    fn lag_by_lag(tile: &Tile) -> Vec<([i64; 3], f64)> {
        let n = i64::from(tile.size);
        let nu = tile.size as usize;
        let three = tile.dims == Dims::Three;
        let zs: &[i64] = if three { &[-2, -1, 0, 1, 2] } else { &[0] };
        let wrap = |v: i64| v.rem_euclid(n) as usize;
        let mut out = Vec::new();
        for &lz in zs {
            for ly in -2..=2i64 {
                for lx in -2..=2i64 {
                    let mut r = 0.0;
                    for z in 0..if three { nu } else { 1 } {
                        let zj = if three { wrap(z as i64 + lz) } else { 0 };
                        for y in 0..nu {
                            let yj = wrap(y as i64 + ly);
                            let row: f64 = (0..nu)
                                .map(|x| {
                                    let p = tile.data[(z * nu + y) * nu + x];
                                    let q = tile.data[(zj * nu + yj) * nu + wrap(x as i64 + lx)];
                                    f64::from(p) * f64::from(q)
                                })
                                .sum();
                            r += row;
                        }
                    }
                    out.push(([lx, ly, lz], r));
                }
            }
        }
        out
    }

    #[test]
    fn autocorrelation_is_the_lag_by_lag_sum() {
        let tiles = [
            Tile::new(TEST_SEED, 128, Dims::Two, NoiseKind::CookDeRose),
            Tile::new(1, 128, Dims::Two, NoiseKind::Isotropic),
            Tile::anisotropic(1, 64, &[0.8, -0.3, 0.1, 0.2], 0.2),
            Tile::new(TEST_SEED, 16, Dims::Three, NoiseKind::CookDeRose),
            Tile::new(2, 16, Dims::Three, NoiseKind::Isotropic),
        ];
        for tile in tiles {
            let tile = tile.expect("tile");
            let got = tile.autocorrelation();
            let want = lag_by_lag(&tile);
            assert_eq!(got.len(), want.len(), "lag count, {}³", tile.size);
            for ((lag, g), (wlag, w)) in got.iter().zip(&want) {
                assert_eq!(lag, wlag, "lag order");
                assert_eq!(
                    g.to_bits(),
                    w.to_bits(),
                    "R{lag:?} = {g} vs {w}, edge {}",
                    tile.size
                );
            }
        }
    }
}

#[cfg(test)]
mod phase_tests {
    use super::*;
    use crate::noise::band::band_3d;

    /// Over one period of a grid at fixed phases, the mean of N² is exactly σ_N² times the
    /// multilinear form of the phase coefficients.
    #[test]
    fn phase_coefficients_predict_the_grid_variance() {
        let tile = Tile::new(0x5EED, 16, Dims::Three, NoiseKind::CookDeRose).expect("tile");
        let k = tile.phase_coefficients();
        for (px, py, pz) in [(0.2597, 0.2597, 0.0), (0.0, 0.5, 0.25), (0.7, 0.1, 0.9)] {
            let n = 16;
            let mut sum = 0.0f64;
            for z in 0..n {
                for y in 0..n {
                    for x in 0..n {
                        let v = band_3d(
                            &tile,
                            [
                                x as f32 + px as f32,
                                y as f32 + py as f32,
                                z as f32 + pz as f32,
                            ],
                        );
                        sum += f64::from(v).powi(2);
                    }
                }
            }
            let measured = sum / f64::from(n * n * n) / tile.variance();
            let u = [px, py, pz].map(|p: f64| {
                let w = cell(p as f32, 16).w;
                4.0 * f64::from(w[0]) * f64::from(w[2])
            });
            let predicted = ((k[0] + k[1] * u[0]) + (k[2] + k[3] * u[0]) * u[1])
                + ((k[4] + k[5] * u[0]) + (k[6] + k[7] * u[0]) * u[1]) * u[2];
            assert!(
                (measured - predicted).abs() < 1e-4,
                "phases ({px}, {py}, {pz}): measured {measured}, predicted {predicted}"
            );
        }
        let mean = (k[0] + k[1] / 30.0)
            + (k[2] + k[3] / 30.0) / 30.0
            + ((k[4] + k[5] / 30.0) + (k[6] + k[7] / 30.0) / 30.0) / 30.0;
        assert!((mean - 1.0).abs() < 1e-9, "mean over phases {mean}");
    }
}
