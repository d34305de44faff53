//! The random number generator that is part of the model format.
//!
//! A model file stores only a seed; every implementation (this crate, a shader generator, a port to
//! another language) must rebuild the same noise tile and band offsets from it. So the generator is
//! written down here rather than taken from a crate whose stream may change between versions:
//!
//! * **SplitMix64** (Steele, Lea & Flood 2014, as in `java.util.SplittableRandom`): a 64-bit state
//!   advanced by `0x9E3779B97F4A7C15`, output mixed by two multiply-xorshift rounds.
//! * A **stream** separates independent uses of one seed: the initial state is
//!   `seed XOR (stream · 0xD6E8FEB86659FD93)` (wrapping multiplication).
//! * **Gaussian values** by the Irwin–Hall sum of 12 uniform 32-bit integers (the high and low halves
//!   of six outputs): `(Σ u_k) / 2^32 − 6`. Its mean is 0 and its variance exactly 1; it uses only
//!   integer arithmetic and one exact conversion, so every platform and language gets the same bits.
//!   Its tails stop at ±6 and its kurtosis is 2.9 instead of 3; the wavelet filtering that follows sums
//!   hundreds of these values, so the noise itself is Gaussian to well within measurement error.

/// Stream of the 2D noise tile.
pub(crate) const STREAM_TILE_2D: u64 = 1;
/// Stream of the 3D noise tile.
pub(crate) const STREAM_TILE_3D: u64 = 2;
/// Stream of the random weights in the fig. 4 validation experiment.
pub(crate) const STREAM_VALIDATE: u64 = 4;
/// First stream of the band offsets: channel `c`, band `i` uses `STREAM_OFFSETS + 64·c + i`.
pub(crate) const STREAM_OFFSETS: u64 = 0x1000;

/// SplitMix64 generator; see the module documentation for the exact definition.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// Generator for one `stream` of a `seed`.
    #[must_use]
    pub fn new(seed: u64, stream: u64) -> Self {
        Self {
            state: seed ^ stream.wrapping_mul(0xD6E8_FEB8_6659_FD93),
        }
    }

    /// Next 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform value in `[0, 1)`: the top 53 bits of one output times `2^-53`.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform integer in `0..n`: `floor(next_f64() · n)` (0 for `n = 0`).
    pub fn next_below(&mut self, n: u32) -> u32 {
        ((self.next_f64() * f64::from(n)) as u32).min(n.saturating_sub(1))
    }

    /// Approximately standard normal value (Irwin–Hall, 12 terms); see the module documentation.
    pub fn next_gaussian(&mut self) -> f64 {
        let mut sum: u64 = 0;
        for _ in 0..6 {
            let v = self.next_u64();
            sum += v >> 32;
            sum += v & 0xFFFF_FFFF;
        }
        sum as f64 / 4_294_967_296.0 - 6.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEST_SEED: u64 = 0x5EED;

    #[test]
    fn splitmix_matches_published_reference_values() {
        // SplitMix64 with state 0 starts 0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4 (Vigna's reference
        // implementation, splitmix64.c); stream 0 leaves the seed as the state.
        let mut rng = SplitMix64::new(0, 0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF, "first output");
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4, "second output");
    }

    #[test]
    fn gaussian_has_unit_variance() {
        let mut rng = SplitMix64::new(TEST_SEED, STREAM_TILE_2D);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let v = rng.next_gaussian();
            s += v;
            s2 += v * v;
        }
        let mean = s / f64::from(n);
        let var = s2 / f64::from(n) - mean * mean;
        // Standard errors: mean 0.0022, variance 0.0032.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
    }

    #[test]
    fn stream_sets_the_initial_state_as_documented() {
        // Module documentation: the initial state is `seed XOR (stream · 0xD6E8FEB86659FD93)`, and
        // stream 0 leaves the seed as it is.
        for (seed, stream) in [(TEST_SEED, 3u64), (u64::MAX, 0x1041), (0, 7)] {
            let state = seed ^ stream.wrapping_mul(0xD6E8_FEB8_6659_FD93);
            let mut a = SplitMix64::new(seed, stream);
            let mut b = SplitMix64::new(state, 0);
            for _ in 0..4 {
                assert_eq!(
                    a.next_u64(),
                    b.next_u64(),
                    "seed {seed:#x}, stream {stream}"
                );
            }
        }
    }

    #[test]
    fn uniform_values_fill_the_unit_interval() {
        let mut rng = SplitMix64::new(TEST_SEED, 5);
        let n = 100_000;
        let (mut s, mut s2) = (0.0, 0.0);
        let (mut lo, mut hi) = (1.0f64, 0.0f64);
        for _ in 0..n {
            let v = rng.next_f64();
            assert!((0.0..1.0).contains(&v), "next_f64 gave {v}");
            s += v;
            s2 += v * v;
            lo = lo.min(v);
            hi = hi.max(v);
        }
        let mean = s / f64::from(n);
        let var = s2 / f64::from(n) - mean * mean;
        // Uniform on [0, 1): mean 1/2 (standard error 0.0009), variance 1/12 = 0.0833.
        assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "variance {var}");
        assert!(lo < 1e-3 && hi > 1.0 - 1e-3, "range [{lo}, {hi}]");
        // The top 53 bits of one output, exactly.
        let mut a = SplitMix64::new(TEST_SEED, 6);
        let mut b = SplitMix64::new(TEST_SEED, 6);
        let bits = a.next_u64() >> 11;
        assert_eq!(
            b.next_f64(),
            bits as f64 / 9_007_199_254_740_992.0,
            "53-bit value"
        );
    }

    #[test]
    fn integers_below_n_are_uniform() {
        let mut rng = SplitMix64::new(TEST_SEED, 8);
        let mut counts = [0u32; 10];
        let n = 50_000;
        for _ in 0..n {
            let k = rng.next_below(10);
            assert!(k < 10, "next_below(10) gave {k}");
            counts[k as usize] += 1;
        }
        // 5000 expected per value, standard deviation 67.
        for (k, &c) in counts.iter().enumerate() {
            assert!(
                (4700..=5300).contains(&c),
                "value {k} drawn {c} times of {n}"
            );
        }
        assert_eq!(SplitMix64::new(TEST_SEED, 8).next_below(0), 0, "n = 0");
        assert_eq!(SplitMix64::new(TEST_SEED, 8).next_below(1), 0, "n = 1");
    }

    #[test]
    fn streams_differ() {
        let a = SplitMix64::new(TEST_SEED, 1).next_u64();
        let b = SplitMix64::new(TEST_SEED, 2).next_u64();
        assert_ne!(a, b, "streams of one seed must not coincide");
    }
}
