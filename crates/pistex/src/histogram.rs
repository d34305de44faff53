//! Histogram matching (docs/METHOD.md §7): rank Gaussianization, quantile samples, and the monotone
//! transfer curve that maps Gaussian noise back to a channel's own distribution.
//!
//! # Where the quantile samples sit
//! The paper samples the quantile function at `u = 0, 1/9, …, 1`, minimum and maximum included; the
//! spline between the minimum and the 11th percentile then fattens the tails (a Gaussian channel's
//! variance doubles, docs/METHOD.md §7.2). We sample at `u_k = Φ(z_k)` for `z_k` evenly spaced over
//! `[-Z_MAX, Z_MAX]` and store the curve as a function of `z` itself, not of `u`: a channel that is
//! already Gaussian then gives collinear knots and an exactly linear curve, so it keeps its variance,
//! and evaluation needs no `Φ` at all. Beyond the end knots the curve continues linearly with the end
//! slopes.

use wide::f32x4;

/// Knots span `z ∈ [-Z_MAX, Z_MAX]` standard deviations.
pub const Z_MAX: f32 = 2.5;

/// The `k` knot positions `z_j = -Z_MAX + 2·Z_MAX·j/(k − 1)` in standard deviations (for `k = 1`
/// the median, `[0]`).
#[must_use]
pub fn quantile_levels(k: usize) -> Vec<f64> {
    let zmax = f64::from(Z_MAX);
    if k == 1 {
        return vec![0.0];
    }
    (0..k)
        .map(|j| -zmax + 2.0 * zmax * j as f64 / (k - 1) as f64)
        .collect()
}

/// Standard normal CDF Φ(z).
#[must_use]
pub(crate) fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

/// Standard normal quantile Φ⁻¹(u) for `u` in `(0, 1)`.
///
/// Acklam's rational approximation (relative error 1.2e-9) refined by one Halley step on
/// `Φ(z) − u`, which brings it to about machine precision.
#[must_use]
#[cfg(test)]
pub(crate) fn normal_quantile(u: f64) -> f64 {
    let z = normal_quantile_approx(u);
    if !z.is_finite() {
        return z;
    }
    // Halley refinement.
    let e = normal_cdf(z) - u;
    let pdf = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let step = e / pdf;
    z - step / (1.0 + 0.5 * z * step)
}

/// Acklam's rational approximation of `Φ⁻¹` (relative error below 1.2e-9), without the refinement
/// step: what ranks need.
pub(crate) fn normal_quantile_approx(u: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    if u <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if u >= 1.0 {
        return f64::INFINITY;
    }
    let low = 0.02425;
    if u < low {
        let q = (-2.0 * u.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if u <= 1.0 - low {
        let q = u - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - u).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    }
}

/// The values of one channel in increasing order with their positions: sorted once (a radix sort)
/// for both the Gaussianization and the quantiles.
///
/// Ranks are taken on the values rounded to `f32`: values closer than that (7 significant digits;
/// photo values are 1/255 or 1/65535 apart) count as ties and share their mid-rank. The quantiles
/// use the exact values.
#[derive(Clone, Debug)]
pub(crate) struct Ranked<'a> {
    /// `(value as f32, position)` in increasing order of value.
    order: Vec<(f32, u32)>,
    /// The values, in their original order.
    values: &'a [f64],
}

impl<'a> Ranked<'a> {
    /// Sorts `values` (at most 2^32 of them; NaN is not expected).
    #[must_use]
    pub(crate) fn new(values: &'a [f64]) -> Self {
        let mut order: Vec<(f32, u32)> = values
            .iter()
            .enumerate()
            .map(|(i, &v)| (v as f32, i as u32))
            .collect();
        radsort::sort_by_key(&mut order, |p| p.0);
        Self { order, values }
    }

    /// Gives the values a standard Gaussian histogram by rank: the value of rank `r` (0-based) of
    /// `n` becomes `Φ⁻¹((r + 0.5)/n)`. Equal values share the mid-rank of their group, so ties
    /// (common in 8-bit photos) stay equal instead of being broken at random, which would add white
    /// noise.
    #[must_use]
    pub(crate) fn gaussianize(&self) -> Vec<f64> {
        let order = &self.order;
        let n = order.len();
        let mut out = vec![0.0; n];
        let mut start = 0;
        while start < n {
            let mut end = start + 1;
            while end < n && order[end].0 == order[start].0 {
                end += 1;
            }
            let mid_rank = (start + end - 1) as f64 / 2.0;
            let z = normal_quantile_approx((mid_rank + 0.5) / n as f64);
            for &(_, i) in &order[start..end] {
                out[i as usize] = z;
            }
            start = end;
        }
        out
    }

    /// Empirical quantiles at `u_j = Φ(z_j)` for the `k` levels of [`quantile_levels`], linear
    /// between order statistics at position `u·n − 0.5`.
    ///
    /// # Panics
    /// If there are no values or `k < 2`.
    #[must_use]
    pub(crate) fn quantiles(&self, k: usize) -> Vec<f32> {
        let order = &self.order;
        assert!(!order.is_empty() && k >= 2, "need values and k >= 2");
        let n = order.len();
        // Within a group of f32 ties the exact values may be out of order; sort the few needed.
        let exact = |r: usize| {
            let v = order[r].0;
            let (mut lo, mut hi) = (r, r + 1);
            while lo > 0 && order[lo - 1].0 == v {
                lo -= 1;
            }
            while hi < n && order[hi].0 == v {
                hi += 1;
            }
            let mut group: Vec<f64> = order[lo..hi]
                .iter()
                .map(|&(_, i)| self.values[i as usize])
                .collect();
            group.sort_by(f64::total_cmp);
            group[r - lo]
        };
        quantile_levels(k)
            .into_iter()
            .map(|z| {
                let pos = (normal_cdf(z) * n as f64 - 0.5).clamp(0.0, (n - 1) as f64);
                let i = pos.floor() as usize;
                let j = (i + 1).min(n - 1);
                let f = pos - i as f64;
                (exact(i) * (1.0 - f) + exact(j) * f) as f32
            })
            .collect()
    }
}

/// [`Ranked::gaussianize`] of `values`.
#[cfg(test)]
pub(crate) fn gaussianize(values: &[f64]) -> Vec<f64> {
    Ranked::new(values).gaussianize()
}

/// [`Ranked::quantiles`] of `values`.
///
/// # Panics
/// If `values` is empty or `k < 2`.
#[cfg(test)]
pub(crate) fn quantile_samples(values: &[f64], k: usize) -> Vec<f32> {
    Ranked::new(values).quantiles(k)
}

/// Monotone piecewise cubic Hermite curve (Fritsch & Carlson 1980) through knots
/// `(z_j, q_j)` at the positions of [`quantile_levels`], continued linearly beyond the ends and, with
/// a range, clamped to it (the photo's observed range of the channel, docs/METHOD.md §7.3).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct TransferCurve {
    values: Vec<f32>,
    /// `[min, max]` of the output, or `None` for no clamp.
    range: Option<[f32; 2]>,
    slopes: Vec<f32>,
    z0: f32,
    step: f32,
    /// `1/step`.
    inv_step: f32,
    /// Per interval `j`: the Hermite cubic in `t` as `c0 + t(c1 + t(c2 + t·c3))`.
    cubics: Vec<[f32; 4]>,
}

impl TransferCurve {
    /// Curve through the quantile samples `values` (non-decreasing, at least 2).
    ///
    /// Slopes: the mean of the neighbouring secants inside, the one secant at the ends; then Fritsch
    /// and Carlson's limiter: a slope is zero next to a flat interval, and where
    /// `α² + β² > 9` (α, β the end slopes over the secant) both are scaled by `3/√(α² + β²)`.
    /// Secants are taken per unit of `z`.
    ///
    /// # Panics
    /// If fewer than two values are given.
    #[must_use]
    pub(crate) fn new(values: &[f32]) -> Self {
        let k = values.len();
        assert!(k >= 2, "a transfer curve needs at least two knots");
        let step = 2.0 * Z_MAX / (k - 1) as f32;
        let secant: Vec<f32> = values.windows(2).map(|w| (w[1] - w[0]) / step).collect();
        let mut slopes = vec![0.0f32; k];
        slopes[0] = secant[0];
        slopes[k - 1] = secant[k - 2];
        for j in 1..k - 1 {
            slopes[j] = if secant[j - 1] * secant[j] <= 0.0 {
                0.0
            } else {
                0.5 * (secant[j - 1] + secant[j])
            };
        }
        for (j, &d) in secant.iter().enumerate() {
            if d == 0.0 {
                slopes[j] = 0.0;
                slopes[j + 1] = 0.0;
                continue;
            }
            let a = slopes[j] / d;
            let b = slopes[j + 1] / d;
            let s = a * a + b * b;
            if s > 9.0 {
                let tau = 3.0 / s.sqrt();
                slopes[j] = tau * a * d;
                slopes[j + 1] = tau * b * d;
            }
        }
        let cubics = (0..k - 1)
            .map(|j| {
                let (p0, p1) = (values[j], values[j + 1]);
                let (m0, m1) = (step * slopes[j], step * slopes[j + 1]);
                // h00 = 2t³ − 3t² + 1, h10 = t³ − 2t² + t, h01 = −2t³ + 3t², h11 = t³ − t².
                [
                    p0,
                    m0,
                    -3.0 * p0 - 2.0 * m0 + 3.0 * p1 - m1,
                    2.0 * p0 + m0 - 2.0 * p1 + m1,
                ]
            })
            .collect();
        Self {
            values: values.to_vec(),
            range: None,
            slopes,
            z0: -Z_MAX,
            step,
            inv_step: 1.0 / step,
            cubics,
        }
    }

    /// This curve clamped to `range` (`[min, max]`; `None`: no clamp).
    #[must_use]
    pub(crate) fn with_range(mut self, range: Option<[f32; 2]>) -> Self {
        self.range = range;
        self
    }

    /// The output range the curve is clamped to, if any.
    #[must_use]
    pub(crate) fn range(&self) -> Option<[f32; 2]> {
        self.range
    }

    /// Per interval `j`, the cubic `c0 + t(c1 + t(c2 + t·c3))` in `t = s − j` that [`Self::eval`]
    /// uses (the shaders read the same numbers).
    #[must_use]
    pub(crate) fn cubics(&self) -> &[[f32; 4]] {
        &self.cubics
    }

    /// The curve averaged over Gaussian detail of variance `v` (in `z` units):
    /// `S_v(z) = E[S(z + √v·u)]`, `u ~ N(0, 1)`, sampled at the knots (a midpoint rule over
    /// `u ∈ [−4, 4]`, 160 steps) and joined again by a monotone spline. Monotone, since every
    /// average of a monotone function is.
    #[must_use]
    pub(crate) fn smoothed(&self, v: f64) -> Self {
        let sd = v.sqrt();
        const STEPS: usize = 160;
        let du = 8.0 / STEPS as f64;
        let nodes: Vec<(f64, f64)> = (0..STEPS)
            .map(|k| {
                let u = -4.0 + (k as f64 + 0.5) * du;
                (u, (-0.5 * u * u).exp())
            })
            .collect();
        let total: f64 = nodes.iter().map(|n| n.1).sum();
        let k = self.values.len();
        let values: Vec<f32> = (0..k)
            .map(|j| {
                let z = f64::from(self.z0) + j as f64 * f64::from(self.step);
                let s: f64 = nodes
                    .iter()
                    .map(|&(u, w)| w * f64::from(self.eval((z + sd * u) as f32)))
                    .sum();
                (s / total) as f32
            })
            .collect();
        // Rounding must not break monotonicity.
        let mut values = values;
        for j in 1..k {
            if values[j] < values[j - 1] {
                values[j] = values[j - 1];
            }
        }
        Self::new(&values).with_range(self.range)
    }

    /// Knot spacing in `z`.
    #[must_use]
    pub(crate) fn step(&self) -> f32 {
        self.step
    }

    /// The knot values `q_j`.
    #[must_use]
    pub(crate) fn values(&self) -> &[f32] {
        &self.values
    }

    /// The knot slopes `m_j` (per standard deviation).
    #[must_use]
    pub(crate) fn slopes(&self) -> &[f32] {
        &self.slopes
    }

    /// The curve at `z` standard deviations, clamped to its range.
    #[must_use]
    #[inline]
    pub(crate) fn eval(&self, z: f32) -> f32 {
        let v = self.eval_unclamped(z);
        match self.range {
            Some([lo, hi]) => v.max(lo).min(hi),
            None => v,
        }
    }

    /// [`Self::eval`] and its derivative in `z` (docs/METHOD.md §17.1): the cubic's derivative
    /// inside, the end slopes outside, 0 where the range clamps.
    #[must_use]
    pub(crate) fn eval_with_slope(&self, z: f32) -> (f32, f32) {
        let u = self.eval_unclamped(z);
        let k = self.values.len();
        let s = (z - self.z0) * self.inv_step;
        let last = (k - 1) as f32;
        let slope = if s <= 0.0 {
            self.slopes[0]
        } else if s >= last {
            self.slopes[k - 1]
        } else {
            let j = (s as usize).min(k - 2);
            let t = s - j as f32;
            let c = &self.cubics[j];
            (c[1] + t * (2.0 * c[2] + t * 3.0 * c[3])) * self.inv_step
        };
        // As `eval`: the unclamped value, clamped to the range; the slope is 0 where that clamps.
        match self.range {
            Some([lo, hi]) if u < lo || u > hi => (u.max(lo).min(hi), 0.0),
            Some([lo, hi]) => (u.max(lo).min(hi), slope),
            None => (u, slope),
        }
    }

    /// The index of the knot interval that `z` falls in (below the first knot: negative).
    #[cfg(test)]
    pub(crate) fn interval(&self, z: f32) -> i64 {
        ((z - self.z0) * self.inv_step).floor() as i64
    }

    /// [`Self::eval`] of four values at once, with the same arithmetic in every lane (so the same
    /// bits): the three pieces (below the first knot, inside, above the last) are computed and
    /// one is selected per lane; only the interval's cubic is fetched lane by lane. For the raster
    /// path's rows.
    #[inline(always)]
    pub(crate) fn eval4(&self, z: f32x4) -> f32x4 {
        let k = self.values.len();
        let last = (k - 1) as f32;
        let d = z - f32x4::splat(self.z0);
        let s = d * f32x4::splat(self.inv_step);
        let below = f32x4::splat(self.values[0]) + f32x4::splat(self.slopes[0]) * d;
        let above = f32x4::splat(self.values[k - 1])
            + f32x4::splat(self.slopes[k - 1]) * (s - f32x4::splat(last)) * f32x4::splat(self.step);
        // Inside, `0 < s < k − 1`, `eval_unclamped`'s interval `min(trunc(s), k − 2)`, here
        // `trunc(min(s, k − 2))` (the same, `k − 2` being an integer) in vectors; elsewhere any
        // valid interval (unused): `s` is clamped to `[0, k − 2]` first (`max` gives 0 for NaN),
        // so that every lane's truncation is an index.
        let j = s
            .max(f32x4::ZERO)
            .min(f32x4::splat((k - 2) as f32))
            .trunc_int();
        let t = s - j.round_float();
        let [c0, c1, c2, c3] =
            f32x4::transpose(j.to_array().map(|j| f32x4::from(self.cubics[j as usize])));
        let inside = c0 + t * (c1 + t * (c2 + t * c3));
        let v = s
            .simd_le(f32x4::ZERO)
            .select(below, s.simd_ge(f32x4::splat(last)).select(above, inside));
        match self.range {
            Some([lo, hi]) => v.max(f32x4::splat(lo)).min(f32x4::splat(hi)),
            None => v,
        }
    }

    #[inline]
    fn eval_unclamped(&self, z: f32) -> f32 {
        let k = self.values.len();
        let s = (z - self.z0) * self.inv_step;
        if s <= 0.0 {
            return self.values[0] + self.slopes[0] * (z - self.z0);
        }
        let last = (k - 1) as f32;
        if s >= last {
            return self.values[k - 1] + self.slopes[k - 1] * (s - last) * self.step;
        }
        // 0 < s < k − 1: truncation is the floor.
        let j = (s as usize).min(k - 2);
        let t = s - j as f32;
        let c = &self.cubics[j];
        c[0] + t * (c[1] + t * (c[2] + t * c[3]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::SplitMix64;
    use proptest::prelude::*;

    const TEST_SEED: u64 = 0x5EED;

    #[test]
    fn quantile_is_inverse_of_cdf() {
        for i in 1..1000 {
            let u = i as f64 / 1000.0;
            let z = normal_quantile(u);
            assert!(
                (normal_cdf(z) - u).abs() < 1e-13,
                "Φ(Φ⁻¹({u})) = {}",
                normal_cdf(z)
            );
        }
        assert!(
            (normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-12,
            "97.5% point"
        );
    }

    #[test]
    fn gaussian_channel_keeps_its_variance() {
        // docs/METHOD.md §7.2: the paper's u = 0, 1/9, …, 1 sampling doubles this variance; ours must not.
        let mut rng = SplitMix64::new(TEST_SEED, 9);
        let values: Vec<f64> = (0..100_000)
            .map(|_| 0.4 + 0.1 * rng.next_gaussian())
            .collect();
        let curve = TransferCurve::new(&quantile_samples(&values, 10));
        let mut rng = SplitMix64::new(TEST_SEED, 10);
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        let n = 100_000;
        for _ in 0..n {
            let v = f64::from(curve.eval(rng.next_gaussian() as f32));
            s += v;
            s2 += v * v;
        }
        let mean = s / f64::from(n);
        let var = s2 / f64::from(n) - mean * mean;
        assert!((mean - 0.4).abs() < 0.002, "mean {mean}");
        assert!(
            (var / 0.01 - 1.0).abs() < 0.03,
            "variance ratio {}",
            var / 0.01
        );
    }

    #[test]
    fn gaussianize_gives_standard_normal_and_keeps_ties() {
        let values: Vec<f64> = (0..10_000)
            .map(|i| f64::from((i * 7919 % 10_000) / 100))
            .collect();
        let z = gaussianize(&values);
        for (a, b) in values.iter().zip(&z).take(500) {
            for (c, d) in values.iter().zip(&z).take(500) {
                if a == c {
                    assert_eq!(b, d, "ties must map to one value");
                }
                if a < c {
                    assert!(b < d, "order must be kept");
                }
            }
        }
        let mean: f64 = z.iter().sum::<f64>() / z.len() as f64;
        let var: f64 = z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64;
        assert!(mean.abs() < 1e-9, "mean {mean}");
        // 100 tied groups lose the within-group spread: measured 0.9873.
        assert!((0.98..=0.995).contains(&var), "variance {var}");
    }

    /// Fritsch & Carlson (1980) slopes as FORMAT.md §5 writes them, computed here in f64 from the
    /// knots alone: three-point mean secants inside, one-sided at the ends, zero at a local extremum
    /// or beside a flat interval, and scaled by `3/√(α² + β²)` where `α² + β² > 9`.
    fn fritsch_carlson(q: &[f64], h: f64) -> Vec<f64> {
        let k = q.len();
        let d: Vec<f64> = (0..k - 1).map(|j| (q[j + 1] - q[j]) / h).collect();
        let mut m: Vec<f64> = (0..k)
            .map(|j| match j {
                0 => d[0],
                _ if j == k - 1 => d[k - 2],
                _ if d[j - 1] * d[j] <= 0.0 => 0.0,
                _ => (d[j - 1] + d[j]) / 2.0,
            })
            .collect();
        for j in 0..k - 1 {
            if d[j] == 0.0 {
                m[j] = 0.0;
                m[j + 1] = 0.0;
                continue;
            }
            let (a, b) = (m[j] / d[j], m[j + 1] / d[j]);
            if a * a + b * b > 9.0 {
                let tau = 3.0 / (a * a + b * b).sqrt();
                m[j] = tau * a * d[j];
                m[j + 1] = tau * b * d[j];
            }
        }
        m
    }

    /// The curve against the Hermite basis as FORMAT.md §5 writes it, in f64, with slopes computed
    /// independently of the implementation.
    #[test]
    fn curve_follows_the_documented_hermite_formula() {
        let values = [0.05f32, 0.1, 0.12, 0.3, 0.31, 0.31, 0.5, 0.7, 0.71, 0.95];
        let curve = TransferCurve::new(&values);
        let h = 5.0 / (values.len() - 1) as f64;
        let q: Vec<f64> = values.iter().map(|&v| f64::from(v)).collect();
        let m = fritsch_carlson(&q, h);
        for (j, (&mine, &theirs)) in curve.slopes().iter().zip(&m).enumerate() {
            assert!(
                (f64::from(mine) - theirs).abs() < 1e-5,
                "slope {j}: {mine} vs {theirs}"
            );
        }
        for i in 0..=1000 {
            let z = -2.5 + 5.0 * f64::from(i) / 1000.0;
            let s = (z + 2.5) / h;
            let j = (s.floor() as usize).min(values.len() - 2);
            let t = s - j as f64;
            let (t2, t3) = (t * t, t * t * t);
            let want = (2.0 * t3 - 3.0 * t2 + 1.0) * q[j]
                + (t3 - 2.0 * t2 + t) * h * m[j]
                + (-2.0 * t3 + 3.0 * t2) * q[j + 1]
                + (t3 - t2) * h * m[j + 1];
            let got = f64::from(curve.eval(z as f32));
            // Measured ≤ 1e-7 (f32 rounding).
            assert!((got - want).abs() < 1e-6, "at z = {z}: {got} vs {want}");
        }
    }

    #[test]
    fn quantile_approximation_has_acklams_accuracy() {
        // Acklam: relative error below 1.15e-9 over (0, 1); the refined quantile is exact to about
        // 1e-15, so the difference is the approximation's own error. Both tails and the centre.
        let mut us: Vec<f64> = (1..1000).map(|i| f64::from(i) / 1000.0).collect();
        for e in 2..=12 {
            let t = 10f64.powi(-e);
            us.extend([t, 3.0 * t, 1.0 - t, 1.0 - 3.0 * t]);
        }
        us.extend([0.02425, 0.0242, 0.0243, 1.0 - 0.02425, 0.9758, 0.9757]);
        for u in us {
            let (approx, exact) = (normal_quantile_approx(u), normal_quantile(u));
            assert!(
                (approx - exact).abs() <= 1.2e-9 * exact.abs().max(1e-3),
                "u = {u}: {approx} vs {exact}"
            );
        }
        assert_eq!(normal_quantile_approx(0.0), f64::NEG_INFINITY, "u = 0");
        assert_eq!(normal_quantile_approx(1.0), f64::INFINITY, "u = 1");
        assert_eq!(normal_quantile_approx(-0.5), f64::NEG_INFINITY, "u < 0");
        assert_eq!(normal_quantile_approx(1.5), f64::INFINITY, "u > 1");
    }

    /// The documented quantile, `u·n − 0.5` between order statistics, from a full sort of the
    /// exact values.
    fn reference_quantiles(values: &[f64], k: usize) -> Vec<f32> {
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        quantile_levels(k)
            .iter()
            .map(|&z| {
                let pos = (normal_cdf(z) * n as f64 - 0.5).clamp(0.0, (n - 1) as f64);
                let i = pos.floor() as usize;
                let f = pos - i as f64;
                (sorted[i] + f * (sorted[(i + 1).min(n - 1)] - sorted[i])) as f32
            })
            .collect()
    }

    #[test]
    fn quantiles_use_the_exact_values_within_f32_ties() {
        // Groups of values that round to one f32 but differ in f64, in scrambled order: the
        // quantiles interpolate the exact order statistics, as a full f64 sort gives them.
        let mut rng = SplitMix64::new(TEST_SEED, 12);
        let values: Vec<f64> = (0..20_000)
            .map(|_| {
                let level = f64::from(rng.next_below(40)) / 40.0;
                level + 1e-9 * rng.next_f64()
            })
            .collect();
        for k in [2, 7, 10, 33] {
            let got = quantile_samples(&values, k);
            let want = reference_quantiles(&values, k);
            assert_eq!(got, want, "k = {k}");
        }
        // Distinct values, a value at the clamped ends (n = 3), and a single value.
        let values: Vec<f64> = (0..1001)
            .map(|i| f64::from(i * 37 % 1001) * 0.001)
            .collect();
        assert_eq!(
            quantile_samples(&values, 10),
            reference_quantiles(&values, 10),
            "1001 values"
        );
        assert_eq!(
            quantile_samples(&[3.0, 1.0, 2.0], 5),
            reference_quantiles(&[3.0, 1.0, 2.0], 5),
            "3 values"
        );
        assert_eq!(quantile_samples(&[0.25], 4), vec![0.25; 4], "one value");
    }

    #[test]
    fn gaussianize_gives_tied_values_their_mid_rank() {
        // Ranks 0..3 tied, 4 alone, 5..6 tied (n = 7): mid-ranks 1.5, 4, 5.5.
        let values = [0.2, 0.2, 0.9, 0.2, 0.2, 0.5, 0.9];
        let z = gaussianize(&values);
        let at = |r: f64| normal_quantile((r + 0.5) / 7.0);
        let want = [
            at(1.5),
            at(1.5),
            at(5.5),
            at(1.5),
            at(1.5),
            at(4.0),
            at(5.5),
        ];
        for (i, (g, w)) in z.iter().zip(want).enumerate() {
            assert!((g - w).abs() < 1e-8, "value {i}: {g} vs {w}");
        }
    }

    fn test_curve() -> TransferCurve {
        TransferCurve::new(&[0.05f32, 0.1, 0.12, 0.3, 0.31, 0.31, 0.5, 0.7, 0.71, 0.95])
    }

    #[test]
    fn accessors_describe_the_curve() {
        let curve = test_curve().with_range(Some([0.07, 0.9]));
        assert_eq!(curve.range(), Some([0.07, 0.9]), "range");
        assert_eq!(test_curve().range(), None, "no range");
        assert!(
            (curve.step() - 5.0 / 9.0).abs() < 1e-7,
            "step {}",
            curve.step()
        );
        assert_eq!(curve.values()[3], 0.3, "knot values");
        assert_eq!(curve.cubics().len(), 9, "one cubic per interval");
        // The cubics are what `eval` uses: c0 + t(c1 + t(c2 + t·c3)) at z = −2.5 + (j + t)·step.
        for (j, c) in curve.cubics().iter().enumerate() {
            for t in [0.0f32, 0.25, 0.5, 0.9] {
                let z = -Z_MAX + (j as f32 + t) * curve.step();
                let v = c[0] + t * (c[1] + t * (c[2] + t * c[3]));
                let want = test_curve().eval(z);
                assert!(
                    (v - want).abs() < 1e-6,
                    "interval {j}, t = {t}: {v} vs {want}"
                );
            }
        }
    }

    #[test]
    fn slope_is_the_difference_quotient_and_zero_where_clamped() {
        // docs/METHOD.md §17.1. Central differences in f64 of `eval`, away from the knots (where
        // the second derivative jumps) and from the clamp's edges.
        let curve = test_curve().with_range(Some([0.07, 0.9]));
        let h = 1e-3f32;
        let mut clamped = 0;
        for i in 0..=700 {
            let z = -3.5 + 0.01 * i as f32 + 0.003;
            let (v, slope) = curve.eval_with_slope(z);
            assert_eq!(v, curve.eval(z), "value at z = {z}");
            let (lo, hi) = (curve.eval(z - h), curve.eval(z + h));
            if lo <= 0.07 || hi >= 0.9 {
                if v == 0.07 || v == 0.9 {
                    assert_eq!(slope, 0.0, "slope where clamped, z = {z}");
                    clamped += 1;
                }
                continue;
            }
            let want = (f64::from(hi) - f64::from(lo)) / (2.0 * f64::from(h));
            // Measured: ≤ 2e-3 (f32 differences and the cubic's curvature over ±h).
            assert!(
                (f64::from(slope) - want).abs() < 5e-3,
                "z = {z}: slope {slope} vs {want}"
            );
        }
        assert!(clamped > 20, "{clamped} clamped points");
        // Without a range: the end slopes beyond the knots.
        let free = test_curve();
        assert_eq!(
            free.eval_with_slope(-4.0).1,
            free.slopes()[0],
            "below the knots"
        );
        assert_eq!(
            free.eval_with_slope(4.0).1,
            free.slopes()[9],
            "above the knots"
        );
    }

    #[test]
    fn smoothed_curve_is_the_gaussian_average() {
        // S_v(z) = E[S(z + √v·u)] at the knots, against a fine midpoint rule over ±8 σ.
        let curve = test_curve().with_range(Some([0.07, 0.9]));
        for v in [0.05, 0.4] {
            let smooth = curve.smoothed(v);
            assert_eq!(smooth.range(), curve.range(), "range kept");
            for (j, (&got, z)) in smooth.values().iter().zip(quantile_levels(10)).enumerate() {
                let steps = 4000;
                let (mut s, mut total) = (0.0f64, 0.0f64);
                for i in 0..steps {
                    let u = -8.0 + 16.0 * (f64::from(i) + 0.5) / f64::from(steps);
                    let w = (-0.5 * u * u).exp();
                    s += w * f64::from(curve.eval((z + v.sqrt() * u) as f32));
                    total += w;
                }
                let want = s / total;
                // Measured ≤ 1.4e-5: the implementation's rule stops at ±4 σ.
                assert!(
                    (f64::from(got) - want).abs() < 5e-5,
                    "v = {v}, knot {j}: {got} vs {want}"
                );
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn curve_is_monotone_and_hits_every_knot(
            steps in proptest::collection::vec(0.0f32..0.3, 1..20),
            start in -1.0f32..1.0,
        ) {
            let mut values = vec![start];
            for s in &steps {
                values.push(values.last().unwrap() + s);
            }
            let curve = TransferCurve::new(&values);
            for (z, q) in quantile_levels(values.len()).iter().zip(&values) {
                prop_assert!((curve.eval(*z as f32) - q).abs() < 1e-4, "misses knot at {}", z);
            }
            let mut prev = curve.eval(-4.0);
            for i in 1..=800 {
                let v = curve.eval(-4.0 + i as f32 * 0.01);
                prop_assert!(v >= prev - 1e-5, "decreases at {}", i);
                prev = v;
            }
        }

        /// The four-lane curve of the raster path is the scalar curve bit for bit in every lane:
        /// inside, on and beyond the knots, with and without a range, and for non-finite input.
        #[test]
        fn eval4_is_eval_in_every_lane(
            steps in proptest::collection::vec(0.0f32..0.3, 1..20),
            zs in proptest::collection::vec(-4.0f32..4.0, 4..64),
            ranged in any::<bool>(),
        ) {
            let mut values = vec![0.1f32];
            for s in &steps {
                values.push(values.last().unwrap() + s);
            }
            let range = ranged.then(|| [values[0] + 0.01, values[values.len() - 1] - 0.01]);
            let curve = TransferCurve::new(&values).with_range(range);
            let knots: Vec<f32> = quantile_levels(values.len()).iter().map(|&z| z as f32).collect();
            let special = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0, -0.0, 1e30, -1e30];
            let all: Vec<f32> = zs.iter().chain(&knots).chain(&special).copied().collect();
            for quad in all.chunks(4) {
                let mut z = [0.0f32; 4];
                z[..quad.len()].copy_from_slice(quad);
                let got = curve.eval4(f32x4::from(z)).to_array();
                for (g, &zi) in got.iter().zip(&z) {
                    let want = curve.eval(zi);
                    prop_assert!(
                        g.to_bits() == want.to_bits() || (g.is_nan() && want.is_nan()),
                        "at z = {}: {} vs {}", zi, g, want
                    );
                }
            }
        }
    }
}
