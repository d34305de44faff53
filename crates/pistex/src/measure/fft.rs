//! The 2D FFT of a real image, shared by the band powers and the autocorrelation: rows by realfft
//! (real to half-complex), columns by rustfft, with one planner per thread and float type reused
//! for every image, as RustFFT recommends (plans and twiddles are computed once per size).

use std::cell::RefCell;

use realfft::RealFftPlanner;
use rustfft::num_complex::Complex;
use rustfft::{FftNum, FftPlanner};

/// The float types the FFT runs in, each with its thread's planners.
pub(crate) trait Float: FftNum {
    /// Runs `f` with this thread's real and complex planners.
    fn with_planners<R>(f: impl FnOnce(&mut RealFftPlanner<Self>, &mut FftPlanner<Self>) -> R)
    -> R;
}

macro_rules! planners {
    ($t:ty) => {
        impl Float for $t {
            fn with_planners<R>(
                f: impl FnOnce(&mut RealFftPlanner<Self>, &mut FftPlanner<Self>) -> R,
            ) -> R {
                thread_local! {
                    static PLANNERS: RefCell<(RealFftPlanner<$t>, FftPlanner<$t>)> =
                        RefCell::new((RealFftPlanner::new(), FftPlanner::new()));
                }
                PLANNERS.with(|p| {
                    let (real, complex) = &mut *p.borrow_mut();
                    f(real, complex)
                })
            }
        }
    };
}
planners!(f32);
planners!(f64);

/// The non-redundant half of the 2D DFT of a real `width × height` image: `width/2 + 1` columns
/// (`k_x = 0..=width/2`) by `height` rows (`k_y = 0..height`), row-major. Unnormalized, as realfft and
/// rustfft are: `F(k) = Σ_x v(x) e^{−2πi k·x/N}`.
pub(crate) struct HalfSpectrum<T> {
    pub(crate) width: usize,
    pub(crate) height: usize,
    /// `width/2 + 1`.
    pub(crate) half: usize,
    /// Bin `(k_x, k_y)` at `k_y · half + k_x`.
    pub(crate) bins: Vec<Complex<T>>,
}

/// The half spectrum of the image whose row `y` `fill_row(y, row)` writes into `row` (`width`
/// values; the caller may pad with zeros).
pub(crate) fn forward<T: Float>(
    width: usize,
    height: usize,
    mut fill_row: impl FnMut(usize, &mut [T]),
) -> HalfSpectrum<T> {
    let half = width / 2 + 1;
    let mut bins = vec![Complex::new(T::zero(), T::zero()); half * height];
    T::with_planners(|real, complex| {
        let r2c = real.plan_fft_forward(width);
        let mut row = r2c.make_input_vec();
        let mut scratch = r2c.make_scratch_vec();
        for (y, out) in bins.chunks_mut(half).enumerate() {
            fill_row(y, &mut row);
            // The buffers come from the plan itself, so their lengths always match.
            let _ = r2c.process_with_scratch(&mut row, out, &mut scratch);
        }
        let columns = complex.plan_fft_forward(height);
        map_columns(&mut bins, half, height, |c| columns.process(c));
    });
    HalfSpectrum {
        width,
        height,
        half,
        bins,
    }
}

impl<T: Float> HalfSpectrum<T> {
    /// The real image of this spectrum (the inverse DFT, unnormalized: `width · height` times the
    /// image whose spectrum this is).
    pub(crate) fn inverse(mut self) -> Vec<T> {
        let (w, h, half) = (self.width, self.height, self.half);
        let mut out = vec![T::zero(); w * h];
        T::with_planners(|real, complex| {
            let columns = complex.plan_fft_inverse(h);
            map_columns(&mut self.bins, half, h, |c| columns.process(c));
            let c2r = real.plan_fft_inverse(w);
            let mut scratch = c2r.make_scratch_vec();
            for (line, row) in self.bins.chunks_mut(half).zip(out.chunks_mut(w)) {
                // The inverse real FFT needs exactly real DC (and, for even widths, Nyquist) bins.
                line[0].im = T::zero();
                if w % 2 == 0 {
                    line[half - 1].im = T::zero();
                }
                let _ = c2r.process_with_scratch(line, row, &mut scratch);
            }
        });
        out
    }
}

/// Applies `f` to every column of a `half × height` row-major array, through one column buffer.
fn map_columns<T: Float>(
    bins: &mut [Complex<T>],
    half: usize,
    height: usize,
    mut f: impl FnMut(&mut [Complex<T>]),
) {
    let mut column = vec![Complex::new(T::zero(), T::zero()); height];
    for kx in 0..half {
        for (ky, c) in column.iter_mut().enumerate() {
            *c = bins[ky * half + kx];
        }
        f(&mut column);
        for (ky, c) in column.iter().enumerate() {
            bins[ky * half + kx] = *c;
        }
    }
}

/// The signed frequency index of DFT bin `k` of `n`: `k` up to `n/2`, `k − n` above.
pub(crate) fn signed(k: usize, n: usize) -> f64 {
    if k <= n / 2 {
        k as f64
    } else {
        k as f64 - n as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_matches_a_naive_dft_and_inverse_undoes_it() {
        let (w, h) = (6usize, 5usize);
        let v: Vec<f64> = (0..w * h).map(|i| ((i * 37) % 11) as f64 - 4.0).collect();
        let spec = forward::<f64>(w, h, |y, row| row.copy_from_slice(&v[y * w..(y + 1) * w]));
        for ky in 0..h {
            for kx in 0..w / 2 + 1 {
                let mut want = Complex::new(0.0, 0.0);
                for y in 0..h {
                    for x in 0..w {
                        let a = -2.0
                            * std::f64::consts::PI
                            * (kx as f64 * x as f64 / w as f64 + ky as f64 * y as f64 / h as f64);
                        want += Complex::new(a.cos(), a.sin()) * v[y * w + x];
                    }
                }
                let got = spec.bins[ky * spec.half + kx];
                assert!(
                    (got - want).norm() < 1e-9,
                    "bin ({kx}, {ky}): {got} vs {want}"
                );
            }
        }
        let back = spec.inverse();
        for (a, b) in back.iter().zip(&v) {
            assert!(
                (a / (w * h) as f64 - b).abs() < 1e-9,
                "round trip: {a} vs {b}"
            );
        }
    }
}
