//! The channels of a large photo (docs/METHOD.md §4.4), without a full-size `f64` copy of each:
//! value ranges, moments, quantiles and rank Gaussianization from a fine histogram of the channel,
//! and the Gaussianised values as one `f32` image at a time.

use crate::color::ColorBasis;
use crate::example::Example;
use crate::histogram::{normal_cdf, normal_quantile_approx, quantile_levels};

/// Bins of the histogram that ranks a large photo's channel: values in one bin share the bin's
/// mid-rank (docs/METHOD.md §4.4).
pub(super) const RANK_BINS: usize = 1 << 16;

/// Pixels per block of [`Channels::histograms`]: their bins are kept (as `u16`) between the two
/// steps.
const BIN_BLOCK: usize = 4096;

const _: () = assert!(RANK_BINS <= 1 << 16, "a bin fits a u16");

/// Parts of the photo histogrammed separately (in parallel), then added.
const HISTOGRAM_PARTS: usize = 8;

/// Pixels per chunk of the parallel passes: partial sums are added in chunk order, so that the
/// results do not depend on the thread count.
pub(super) const CHUNK: usize = 1 << 16;

/// The decorrelated channels of a large photo, with each one's range and moments.
pub(super) struct Channels<'a> {
    pixels: &'a [[f32; 3]],
    /// Per channel: its axis, or `None` for a grey photo's one channel (the R value).
    axes: Vec<Option<[f64; 3]>>,
    /// Per channel: smallest and largest value.
    pub(super) range: Vec<[f64; 2]>,
    /// Per channel: mean and variance of the values.
    pub(super) moments: Vec<(f64, f64)>,
}

/// Sums of one chunk for one channel: min, max, Σ(v − shift), Σ(v − shift)².
type Sums = [f64; 4];

impl<'a> Channels<'a> {
    /// The channels of `example` in `basis`, with their ranges and moments (one pass).
    pub(super) fn new(example: &'a Example, basis: &ColorBasis) -> Self {
        let axes: Vec<Option<[f64; 3]>> = if basis.channels() > 1 {
            basis
                .axes()
                .iter()
                .map(|a| Some(a.map(f64::from)))
                .collect()
        } else {
            vec![None]
        };
        let mut ch = Self {
            pixels: example.pixels(),
            axes,
            range: Vec::new(),
            moments: Vec::new(),
        };
        let n = ch.axes.len();
        // Sums relative to the first value keep the variance accurate for values far from 0.
        let shift: Vec<f64> = (0..n).map(|c| ch.value(c, ch.pixels[0])).collect();
        let empty: Sums = [f64::INFINITY, f64::NEG_INFINITY, 0.0, 0.0];
        let parts = map_chunks(ch.pixels, CHUNK, |chunk| {
            let mut acc = [empty; 3];
            for &p in chunk {
                for (c, a) in acc.iter_mut().enumerate().take(n) {
                    let v = ch.value(c, p);
                    let d = v - shift[c];
                    *a = [a[0].min(v), a[1].max(v), a[2] + d, a[3] + d * d];
                }
            }
            acc
        });
        let count = ch.pixels.len() as f64;
        for c in 0..n {
            let [lo, hi, s, s2] = parts.iter().fold(empty, |a, part| {
                let b = part[c];
                [a[0].min(b[0]), a[1].max(b[1]), a[2] + b[2], a[3] + b[3]]
            });
            ch.range.push([lo, hi]);
            ch.moments.push((
                shift[c] + s / count,
                (s2 / count - (s / count).powi(2)).max(0.0),
            ));
        }
        ch
    }

    /// Channel `c`'s value of one pixel (as [`ColorBasis::decorrelate`] computes it).
    #[inline]
    fn value(&self, c: usize, p: [f32; 3]) -> f64 {
        match self.axes[c] {
            Some(a) => a[0] * f64::from(p[0]) + a[1] * f64::from(p[1]) + a[2] * f64::from(p[2]),
            None => f64::from(p[0]),
        }
    }

    /// The histogram bins of channel `c`: `bin(v)` is monotone in `v`.
    fn binner(&self, c: usize) -> impl Fn(f64) -> usize + Sync + use<> {
        let [lo, hi] = self.range[c];
        let scale = if hi > lo {
            RANK_BINS as f64 / (hi - lo)
        } else {
            0.0
        };
        move |v| (((v - lo) * scale) as usize).min(RANK_BINS - 1)
    }

    /// Channel `c`'s values as `f32`, row-major, into `out` (resized to one per pixel; every
    /// entry overwritten).
    pub(super) fn values_into(&self, c: usize, out: &mut Vec<f32>) {
        out.resize(self.pixels.len(), 0.0);
        self.fill(out, |p| self.value(c, p) as f32);
    }

    /// `out[i] = f(pixel i)`, in parallel chunks.
    fn fill(&self, out: &mut [f32], f: impl Fn([f32; 3]) -> f32 + Sync) {
        let one = |(src, dst): (&[[f32; 3]], &mut [f32])| {
            for (p, o) in src.iter().zip(dst) {
                *o = f(*p);
            }
        };
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            self.pixels
                .par_chunks(CHUNK)
                .zip(out.par_chunks_mut(CHUNK))
                .for_each(one);
        }
        #[cfg(not(feature = "rayon"))]
        self.pixels
            .chunks(CHUNK)
            .zip(out.chunks_mut(CHUNK))
            .for_each(one);
    }

    /// The histograms of every channel's values over [`RANK_BINS`] bins of its range, in one pass
    /// over the pixels (integer counts: the same whatever the order of the additions).
    pub(super) fn histograms(&self) -> Vec<Vec<u32>> {
        let n = self.axes.len();
        let bins: Vec<_> = (0..n).map(|c| self.binner(c)).collect();
        // Per block of pixels, every channel's bins first, then each channel's counts from them:
        // one 256 KB histogram at a time in the cache (the three together missed the L2 cache,
        // and the increments took 60% of the pass).
        let add = |mut counts: Vec<Vec<u32>>, chunk: &[[f32; 3]]| {
            let mut at = vec![0u16; BIN_BLOCK * n];
            for block in chunk.chunks(BIN_BLOCK) {
                for (c, (at, bin)) in at.chunks_exact_mut(BIN_BLOCK).zip(&bins).enumerate() {
                    for (a, &p) in at.iter_mut().zip(block) {
                        // A bin is below `RANK_BINS` = 2^16.
                        *a = bin(self.value(c, p)) as u16;
                    }
                }
                for (h, at) in counts.iter_mut().zip(at.chunks_exact(BIN_BLOCK)) {
                    for &b in &at[..block.len()] {
                        h[usize::from(b)] += 1;
                    }
                }
            }
            counts
        };
        // A few large parts, each with its own histograms.
        let part = self.pixels.len().div_ceil(HISTOGRAM_PARTS).max(1);
        let empty = || vec![vec![0u32; RANK_BINS]; n];
        let parts = map_chunks(self.pixels, part, |chunk| add(empty(), chunk));
        let mut parts = parts.into_iter();
        let mut counts = parts.next().unwrap_or_else(empty);
        for p in parts {
            for (x, y) in counts.iter_mut().flatten().zip(p.into_iter().flatten()) {
                *x += y;
            }
        }
        counts
    }

    /// [`Self::gaussianize_into`] with its own histogram and buffer: the Gaussianised values and
    /// the quantile knots.
    #[cfg(test)]
    pub(super) fn gaussianize(&self, c: usize, k: usize) -> (Vec<f32>, Vec<f32>) {
        let mut gaussian = Vec::new();
        let counts = self.histograms().swap_remove(c);
        let quantiles = self.gaussianize_into(c, k, &counts, &mut gaussian);
        (gaussian, quantiles)
    }

    /// The rank Gaussianization (docs/METHOD.md §7.1) and quantile knots (§7.2) of channel `c`
    /// from its histogram `counts` ([`Self::histograms`]), with the histogram's bins as ties: into
    /// `gaussian` (resized to one per pixel; every entry overwritten, so that one buffer serves
    /// every channel: a fresh 12 MP buffer costs its page faults again) the values
    /// `Φ⁻¹((r + 0.5)/n)` for mid-rank `r` of their bin, row-major; returned, the exact empirical
    /// quantiles at the `k` levels (as `Ranked::quantiles` gives them: linear between order
    /// statistics).
    pub(super) fn gaussianize_into(
        &self,
        c: usize,
        k: usize,
        counts: &[u32],
        gaussian: &mut Vec<f32>,
    ) -> Vec<f32> {
        let n = self.pixels.len();
        let (below, z) = rank_scores(counts, n);
        // Order statistics the quantiles interpolate between, and the bins that hold them.
        let positions = order_statistics(k, n);
        let bin_of_rank = |r: usize| below.partition_point(|&b| b <= r) - 1;
        let mut wanted: Vec<usize> = positions
            .iter()
            .flat_map(|&(i, j, _)| [bin_of_rank(i), bin_of_rank(j)])
            .collect();
        wanted.sort_unstable();
        wanted.dedup();
        // Per bin: its place in `wanted`, or `u16::MAX`.
        let mut slot = vec![u16::MAX; RANK_BINS];
        for (w, &b) in wanted.iter().enumerate() {
            slot[b] = w as u16;
        }
        let members = self.gaussianize_pass(c, &z, &slot, wanted.len(), gaussian);
        let exact = |r: usize| {
            let b = bin_of_rank(r);
            members[usize::from(slot[b])][r - below[b]]
        };
        positions
            .into_iter()
            .map(|(i, j, f)| (exact(i) * (1.0 - f) + exact(j) * f) as f32)
            .collect()
    }

    /// [`Self::gaussianize_into`]'s one pass over the pixels: into `gaussian` (resized to one per
    /// pixel) each pixel's score `z` of its bin; returned, per wanted bin (`slot` of a bin: its
    /// place among the `wanted` ones, or `u16::MAX`), its exact values in ascending order.
    fn gaussianize_pass(
        &self,
        c: usize,
        z: &[f32],
        slot: &[u16],
        wanted: usize,
        gaussian: &mut Vec<f32>,
    ) -> Vec<Vec<f64>> {
        let n = self.pixels.len();
        let bin = self.binner(c);
        gaussian.resize(n, 0.0);
        // One pass: the Gaussianised values, and the exact values in the wanted bins.
        let one = |(src, dst): (&[[f32; 3]], &mut [f32])| {
            let mut found = vec![Vec::new(); wanted];
            for (&p, o) in src.iter().zip(dst) {
                let v = self.value(c, p);
                let b = bin(v);
                *o = z[b];
                let s = slot[b];
                if s != u16::MAX {
                    found[usize::from(s)].push(v);
                }
            }
            found
        };
        #[cfg(feature = "rayon")]
        let parts: Vec<Vec<Vec<f64>>> = {
            use rayon::prelude::*;
            self.pixels
                .par_chunks(CHUNK)
                .zip(gaussian.par_chunks_mut(CHUNK))
                .map(one)
                .collect()
        };
        #[cfg(not(feature = "rayon"))]
        let parts: Vec<Vec<Vec<f64>>> = self
            .pixels
            .chunks(CHUNK)
            .zip(gaussian.chunks_mut(CHUNK))
            .map(one)
            .collect();
        let mut members = vec![Vec::new(); wanted];
        for part in parts {
            for (m, f) in members.iter_mut().zip(part) {
                m.extend(f);
            }
        }
        for m in &mut members {
            m.sort_by(f64::total_cmp);
        }
        members
    }
}

/// Per bin of the histogram `counts` (of `n` values): the count of values in the bins below it, and
/// its score `Φ⁻¹((r + 0.5)/n)` at its mid-rank `r`.
fn rank_scores(counts: &[u32], n: usize) -> (Vec<usize>, Vec<f32>) {
    let mut below = Vec::with_capacity(RANK_BINS);
    let mut z = Vec::with_capacity(RANK_BINS);
    let mut acc = 0usize;
    for &count in counts {
        below.push(acc);
        let mid_rank = acc as f64 + (f64::from(count.max(1)) - 1.0) / 2.0;
        z.push(normal_quantile_approx((mid_rank + 0.5) / n as f64) as f32);
        acc += count as usize;
    }
    (below, z)
}

/// Per level of the `k` quantile levels, among `n` values: the ranks `(i, j)` of the two order
/// statistics the quantile interpolates between, and the weight of `j`.
fn order_statistics(k: usize, n: usize) -> Vec<(usize, usize, f64)> {
    quantile_levels(k)
        .into_iter()
        .map(|level| {
            let pos = (normal_cdf(level) * n as f64 - 0.5).clamp(0.0, (n - 1) as f64);
            let i = pos.floor() as usize;
            (i, (i + 1).min(n - 1), pos - i as f64)
        })
        .collect()
}

/// `f` of each chunk of `size` items of `items`, in chunk order (chunks in parallel with the
/// `rayon` feature), so that what is made of them in order does not depend on the thread count.
pub(super) fn map_chunks<T: Sync, R: Send>(
    items: &[T],
    size: usize,
    f: impl Fn(&[T]) -> R + Sync,
) -> Vec<R> {
    #[cfg(feature = "rayon")]
    {
        use rayon::prelude::*;
        items.par_chunks(size).map(&f).collect()
    }
    #[cfg(not(feature = "rayon"))]
    items.chunks(size).map(f).collect()
}

/// Mean and variance of `values` (chunk sums added in order).
pub(super) fn moments(values: &[f32]) -> (f64, f64) {
    let n = values.len().max(1) as f64;
    let sum = |c: &[f32]| {
        c.iter().fold([0.0f64; 2], |[s, s2], &v| {
            let v = f64::from(v);
            [s + v, s2 + v * v]
        })
    };
    // Each chunk's sums in parallel, added in chunk order: the same sums for any thread count.
    let [s, s2] = map_chunks(values, CHUNK, sum)
        .into_iter()
        .fold([0.0; 2], |[a, b], [c, d]| [a + c, b + d]);
    (s / n, (s2 / n - (s / n).powi(2)).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::histogram::Ranked;
    use crate::noise::SplitMix64;

    const TEST_SEED: u64 = 0x5EED;

    /// On 8-bit values (ties in every bin, one value per bin) the histogram's ranks and quantiles
    /// are those of the exact sort.
    #[test]
    fn histogram_ranks_match_the_sort_on_8_bit_values() {
        let mut rng = SplitMix64::new(TEST_SEED, 3);
        let pixels: Vec<[f32; 3]> = (0..20_000)
            .map(|_| {
                let g = (rng.next_gaussian() * 30.0 + 120.0)
                    .clamp(0.0, 255.0)
                    .round() as f32;
                [g / 255.0; 3]
            })
            .collect();
        let example = Example::from_rgb(200, 100, pixels).expect("valid");
        let basis = ColorBasis::grey();
        let ch = Channels::new(&example, &basis);
        let (z, q) = ch.gaussianize(0, 10);
        let d: Vec<f64> = example.pixels().iter().map(|p| f64::from(p[0])).collect();
        let ranked = Ranked::new(&d);
        let want_z = ranked.gaussianize();
        let want_q = ranked.quantiles(10);
        for (a, b) in z.iter().zip(&want_z) {
            assert!((f64::from(*a) - b).abs() < 1e-6, "z {a} vs {b}");
        }
        assert_eq!(q, want_q, "quantiles");
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let var = d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / d.len() as f64;
        assert!((ch.moments[0].0 - mean).abs() < 1e-12, "mean");
        assert!((ch.moments[0].1 - var).abs() < 1e-9 * var, "variance");
        assert_eq!(
            ch.range[0],
            [
                d.iter().copied().fold(f64::INFINITY, f64::min),
                d.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            ],
            "range"
        );
    }

    /// On continuous values the quantiles are still exact and the Gaussianised values within a
    /// bin's share of the ranks of the exact ones.
    #[test]
    fn histogram_quantiles_are_exact_on_continuous_values() {
        let mut rng = SplitMix64::new(TEST_SEED, 4);
        let pixels: Vec<[f32; 3]> = (0..40_000)
            .map(|_| {
                [
                    rng.next_f64() as f32,
                    rng.next_f64() as f32,
                    rng.next_gaussian() as f32,
                ]
            })
            .collect();
        let example = Example::from_rgb(400, 100, pixels).expect("valid");
        let basis = ColorBasis::fit(example.pixels());
        let ch = Channels::new(&example, &basis);
        for c in 0..3 {
            let (z, q) = ch.gaussianize(c, 10);
            let d: Vec<f64> = example
                .pixels()
                .iter()
                .map(|p| basis.decorrelate(*p)[c])
                .collect();
            let ranked = Ranked::new(&d);
            assert_eq!(q, ranked.quantiles(10), "channel {c}: quantiles");
            let want = ranked.gaussianize();
            let worst = z
                .iter()
                .zip(&want)
                .map(|(a, b)| (f64::from(*a) - b).abs())
                .fold(0.0, f64::max);
            let rms = (z
                .iter()
                .zip(&want)
                .map(|(a, b)| (f64::from(*a) - b).powi(2))
                .sum::<f64>()
                / want.len() as f64)
                .sqrt();
            eprintln!("channel {c}: z off by {worst} at most, {rms} rms");
            // Measured: at most 0.019 (channel 1; values that share a bin in the sparse tails,
            // where a rank moves z most), 1.6e-4 rms (channel 1).
            assert!(
                worst < 0.03 && rms < 1e-3,
                "channel {c}: z off by {worst}, {rms} rms"
            );
        }
    }
}
