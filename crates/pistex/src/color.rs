//! Colour decorrelation by principal component analysis (docs/METHOD.md §6, paper §5.1).

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// The colour axes of a texture: `rgb = Σ_c d_c · axis_c` for decorrelated channel values `d_c`.
///
/// A colour example has three orthonormal axes forming a proper rotation (determinant +1); a grey
/// example has one axis, `(1, 1, 1)`, and its channel value is the grey level itself.
///
/// # Convention (deterministic, part of the model format)
/// Axes are the eigenvectors of the 3×3 RGB covariance (computed in `f64`), in order of decreasing
/// eigenvalue (ties keep R, G, B order). The first two are signed so that the sum of their
/// components is positive (if that sum is below 1e-6 in magnitude, their largest-magnitude component
/// is positive, the first such on ties); the third is the cross product of the first two.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ColorBasis {
    axes: Vec<[f32; 3]>,
}

impl ColorBasis {
    /// The one-axis basis of grey textures.
    #[must_use]
    pub(crate) fn grey() -> Self {
        Self {
            axes: vec![[1.0, 1.0, 1.0]],
        }
    }

    /// A basis from explicit axes (1 or 3; not checked here, see the model's validation).
    #[must_use]
    pub(crate) fn from_axes(axes: Vec<[f32; 3]>) -> Self {
        Self { axes }
    }

    /// The PCA basis of `pixels` (RGB values), by the convention above; [`Self::grey`] when every
    /// pixel has R = G = B.
    #[must_use]
    pub(crate) fn fit(pixels: &[[f32; 3]]) -> Self {
        Self::fit_in_chunks(pixels, pixels.len().max(1))
    }

    /// [`Self::fit`] for a large photo: the statistics summed per chunk of 2^16 pixels in parallel
    /// (rayon) and added in chunk order, so that the result does not depend on the thread count.
    /// The sums are ordered differently from `fit`'s, so the axes may differ from its in the last
    /// bits.
    #[must_use]
    pub(crate) fn fit_chunked(pixels: &[[f32; 3]]) -> Self {
        Self::fit_in_chunks(pixels, 1 << 16)
    }

    /// The basis from the mean and covariance summed over chunks of `chunk` pixels (one chunk:
    /// in pixel order, as a single pass would), the chunks' sums added in chunk order.
    fn fit_in_chunks(pixels: &[[f32; 3]], chunk: usize) -> Self {
        let v = |p: &[f32; 3]| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        let (sum, grey) = sum_chunks(
            pixels,
            chunk,
            |chunk| {
                let grey = chunk.iter().all(|p| p[0] == p[1] && p[1] == p[2]);
                (chunk.iter().fold(Vector3::zeros(), |s, p| s + v(p)), grey)
            },
            |(s, g), (t, h)| (s + t, g && h),
        );
        if grey {
            return Self::grey();
        }
        let n = pixels.len() as f64;
        let mean = sum / n;
        let cov = sum_chunks(
            pixels,
            chunk,
            |chunk| {
                chunk.iter().fold(Matrix3::zeros(), |cov, p| {
                    let d = v(p) - mean;
                    cov + d * d.transpose()
                })
            },
            |a, b| a + b,
        );
        Self::from_covariance(cov / n)
    }

    /// The axes of a covariance matrix: its eigenvectors by decreasing eigenvalue, the first two
    /// signed so that their sum is positive, the third their cross product.
    fn from_covariance(cov: Matrix3<f64>) -> Self {
        let eig = SymmetricEigen::new(cov);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| {
            eig.eigenvalues[b]
                .total_cmp(&eig.eigenvalues[a])
                .then(a.cmp(&b))
        });
        let mut e: Vec<Vector3<f64>> = order
            .iter()
            .map(|&i| eig.eigenvectors.column(i).into_owned())
            .collect();
        for v in e.iter_mut().take(2) {
            let sum = v.sum();
            let flip = if sum.abs() >= 1e-6 {
                sum < 0.0
            } else {
                let k = v.iamax();
                v[k] < 0.0
            };
            if flip {
                *v = -*v;
            }
        }
        e[2] = e[0].cross(&e[1]);
        Self {
            axes: e
                .iter()
                .map(|v| [v[0] as f32, v[1] as f32, v[2] as f32])
                .collect(),
        }
    }

    /// The axes, one per decorrelated channel.
    #[must_use]
    pub(crate) fn axes(&self) -> &[[f32; 3]] {
        &self.axes
    }

    /// Number of decorrelated channels: 1 or 3.
    #[must_use]
    pub(crate) fn channels(&self) -> usize {
        self.axes.len()
    }

    /// Decorrelated channel values of one RGB colour: projections on the axes (grey: the R value).
    #[must_use]
    pub(crate) fn decorrelate(&self, rgb: [f32; 3]) -> Vec<f64> {
        if self.axes.len() == 1 {
            return vec![f64::from(rgb[0])];
        }
        self.axes
            .iter()
            .map(|a| {
                f64::from(a[0]) * f64::from(rgb[0])
                    + f64::from(a[1]) * f64::from(rgb[1])
                    + f64::from(a[2]) * f64::from(rgb[2])
            })
            .collect()
    }

    /// RGB colour of decorrelated channel values `d` (the inverse of [`Self::decorrelate`]).
    #[must_use]
    pub(crate) fn correlate(&self, d: &[f32]) -> [f32; 3] {
        let mut rgb = [0.0f32; 3];
        for (a, &v) in self.axes.iter().zip(d) {
            for k in 0..3 {
                rgb[k] += a[k] * v;
            }
        }
        rgb
    }
}

/// `part` of each chunk of `chunk` pixels (in parallel with rayon), combined by `add` in chunk
/// order, so that the result does not depend on the thread count.
fn sum_chunks<T: Send>(
    pixels: &[[f32; 3]],
    chunk: usize,
    part: impl Fn(&[[f32; 3]]) -> T + Sync,
    add: impl Fn(T, T) -> T,
) -> T {
    #[cfg(feature = "rayon")]
    let parts: Vec<T> = {
        use rayon::prelude::*;
        pixels.par_chunks(chunk).map(&part).collect()
    };
    #[cfg(not(feature = "rayon"))]
    let parts: Vec<T> = pixels.chunks(chunk).map(&part).collect();
    let mut parts = parts.into_iter();
    let first = parts.next().unwrap_or_else(|| part(&[]));
    parts.fold(first, add)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::SplitMix64;
    use proptest::prelude::*;

    const TEST_SEED: u64 = 0x5EED;

    fn correlated_pixels(n: usize) -> Vec<[f32; 3]> {
        let mut rng = SplitMix64::new(TEST_SEED, 7);
        (0..n)
            .map(|_| {
                let a = rng.next_gaussian() as f32;
                let b = rng.next_gaussian() as f32;
                [
                    0.5 + 0.2 * a,
                    0.4 + 0.15 * a + 0.05 * b,
                    0.3 + 0.1 * a - 0.05 * b,
                ]
            })
            .collect()
    }

    #[test]
    fn basis_is_a_proper_rotation_that_decorrelates() {
        let pixels = correlated_pixels(20_000);
        let basis = ColorBasis::fit(&pixels);
        let m = Matrix3::from_fn(|r, c| f64::from(basis.axes()[c][r]));
        let det = m.determinant();
        assert!((det - 1.0).abs() < 1e-5, "determinant {det}");
        assert!(
            (m.transpose() * m - Matrix3::identity()).norm() < 1e-5,
            "not orthonormal"
        );
        let d: Vec<Vec<f64>> = pixels.iter().map(|p| basis.decorrelate(*p)).collect();
        let mean = |k: usize| d.iter().map(|v| v[k]).sum::<f64>() / d.len() as f64;
        let (m0, m1) = (mean(0), mean(1));
        let cov01 = d.iter().map(|v| (v[0] - m0) * (v[1] - m1)).sum::<f64>() / d.len() as f64;
        assert!(
            cov01.abs() < 1e-6,
            "channels 0 and 1 still correlated: {cov01}"
        );
        assert!(basis.axes()[0].iter().sum::<f32>() > 0.0, "sign convention");
    }

    #[test]
    fn grey_pixels_give_one_channel() {
        let pixels: Vec<[f32; 3]> = (0..100).map(|i| [i as f32 / 100.0; 3]).collect();
        assert_eq!(ColorBasis::fit(&pixels).channels(), 1, "grey example");
    }

    #[test]
    fn chunked_fit_is_the_fit() {
        // More pixels than one chunk, so that several partial sums are added; and a grey photo.
        let pixels = correlated_pixels(200_000);
        let (a, b) = (ColorBasis::fit(&pixels), ColorBasis::fit_chunked(&pixels));
        for (x, y) in a.axes().iter().zip(b.axes()) {
            for k in 0..3 {
                assert!(
                    (x[k] - y[k]).abs() < 1e-6,
                    "{:?} vs {:?}",
                    a.axes(),
                    b.axes()
                );
            }
        }
        let grey: Vec<[f32; 3]> = pixels.iter().map(|p| [p[0]; 3]).collect();
        assert_eq!(
            ColorBasis::fit_chunked(&grey).channels(),
            1,
            "a grey photo has one channel"
        );
    }

    #[test]
    fn pixels_with_two_equal_components_are_not_grey() {
        // R = G everywhere but B varies: a colour photo (three channels), not a grey one.
        let pixels: Vec<[f32; 3]> = correlated_pixels(4000)
            .iter()
            .map(|p| [p[0], p[0], p[2]])
            .collect();
        assert_eq!(ColorBasis::fit(&pixels).channels(), 3, "R = G, B free");
        let pixels: Vec<[f32; 3]> = pixels.iter().map(|p| [p[2], p[0], p[0]]).collect();
        assert_eq!(ColorBasis::fit(&pixels).channels(), 3, "G = B, R free");
        assert_eq!(
            ColorBasis::fit(&correlated_pixels(100)).channels(),
            3,
            "a colour example has three channels"
        );
    }

    #[test]
    fn a_grey_chunk_does_not_make_a_colour_photo_grey() {
        // The first chunk of 2^16 pixels grey, the rest in colour: three channels, as `fit` says.
        let mut pixels: Vec<[f32; 3]> = (0..1 << 16).map(|i| [(i % 97) as f32 / 97.0; 3]).collect();
        pixels.extend(correlated_pixels(1 << 16));
        assert_eq!(ColorBasis::fit(&pixels).channels(), 3, "fit");
        assert_eq!(
            ColorBasis::fit_chunked(&pixels).channels(),
            3,
            "fit_chunked"
        );
    }

    /// A rotation from a seeded random unit quaternion.
    fn random_rotation(rng: &mut SplitMix64) -> Matrix3<f64> {
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            rng.next_gaussian(),
            rng.next_gaussian(),
            rng.next_gaussian(),
            rng.next_gaussian(),
        ));
        *q.to_rotation_matrix().matrix()
    }

    /// The sign convention of the type's documentation, on the exact covariance `E diag(λ) Eᵀ`
    /// of many orientations `E` (the eigensolver's own signs are arbitrary, so some of the axes
    /// need flipping), and of axes whose components sum to zero.
    #[test]
    fn axes_follow_the_sign_convention() {
        let mut rng = SplitMix64::new(TEST_SEED, 11);
        let mut rotations: Vec<Matrix3<f64>> = (0..24).map(|_| random_rotation(&mut rng)).collect();
        // Axes summing to zero: (2, −1, −1)/√6 (largest component first) and (−1, −1, 2)/√6
        // (largest component last).
        let a = Vector3::new(1.0, 1.0, 1.0).normalize();
        for b in [Vector3::new(2.0, -1.0, -1.0), Vector3::new(-1.0, -1.0, 2.0)] {
            let b = b.normalize();
            rotations.push(Matrix3::from_columns(&[a, b, a.cross(&b)]));
            rotations.push(Matrix3::from_columns(&[a, -b, -a.cross(&b)]));
            rotations.push(Matrix3::from_columns(&[b, a, b.cross(&a)]));
            rotations.push(Matrix3::from_columns(&[-b, a, -b.cross(&a)]));
        }
        let lambda = Matrix3::from_diagonal(&Vector3::new(0.09, 0.01, 0.0009));
        let mut zero_sums = 0;
        for (r, e) in rotations.iter().enumerate() {
            let basis = ColorBasis::from_covariance(e * lambda * e.transpose());
            let axes: Vec<Vector3<f64>> = basis
                .axes()
                .iter()
                .map(|v| Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])))
                .collect();
            for (k, axis) in axes.iter().enumerate() {
                let dot = axis.dot(&e.column(k));
                assert!(
                    (dot.abs() - 1.0).abs() < 1e-5,
                    "rotation {r}, axis {k}: {axis:?} vs {:?}",
                    e.column(k)
                );
            }
            let third = axes[0].cross(&axes[1]);
            assert!(
                (axes[2] - third).norm() < 1e-5,
                "rotation {r}: third axis {:?}",
                axes[2]
            );
            for (k, axis) in axes.iter().take(2).enumerate() {
                let sum = axis.sum();
                if sum.abs() > 1e-4 {
                    assert!(sum > 0.0, "rotation {r}, axis {k} sums to {sum}: {axis:?}");
                } else {
                    zero_sums += 1;
                    let big = axis[axis.iamax()];
                    assert!(big > 0.0, "rotation {r}, axis {k}: {axis:?}");
                }
            }
        }
        assert_eq!(zero_sums, 8, "axes summing to zero");
    }

    /// Pixels of covariance `E diag(0.3², 0.1², 0.03²) Eᵀ` around grey 0.5.
    fn pixels_along(e: &Matrix3<f64>, n: usize) -> Vec<[f32; 3]> {
        let mut rng = SplitMix64::new(TEST_SEED, 12);
        (0..n)
            .map(|_| {
                let g = Vector3::new(
                    0.3 * rng.next_gaussian(),
                    0.1 * rng.next_gaussian(),
                    0.03 * rng.next_gaussian(),
                );
                let p = e * g;
                [0.5 + p[0] as f32, 0.5 + p[1] as f32, 0.5 + p[2] as f32]
            })
            .collect()
    }

    #[test]
    fn axes_come_in_order_of_decreasing_variance() {
        let mut rng = SplitMix64::new(TEST_SEED, 13);
        let e = random_rotation(&mut rng);
        let pixels = pixels_along(&e, 50_000);
        for basis in [ColorBasis::fit(&pixels), ColorBasis::fit_chunked(&pixels)] {
            for (k, axis) in basis.axes().iter().enumerate() {
                let dot: f64 = (0..3).map(|i| f64::from(axis[i]) * e[(i, k)]).sum();
                // Measured |dot| ≥ 0.999997 (sampling error of 50000 pixels).
                assert!(dot.abs() > 0.999, "axis {k}: {axis:?} vs {:?}", e.column(k));
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn correlate_inverts_decorrelate(r in 0.0f32..1.0, g in 0.0f32..1.0, b in 0.0f32..1.0) {
            let basis = ColorBasis::fit(&correlated_pixels(500));
            let d: Vec<f32> = basis.decorrelate([r, g, b]).iter().map(|&v| v as f32).collect();
            let back = basis.correlate(&d);
            for (x, y) in back.iter().zip([r, g, b]) {
                prop_assert!((x - y).abs() < 1e-5, "{:?} vs {:?}", back, [r, g, b]);
            }
        }
    }
}
