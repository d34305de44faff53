//! Power spectra and their octave bands (docs/METHOD.md §4, paper eq. 13).

use super::fft::{forward, signed};
use crate::error::{Error, Result};
use crate::params::Window;

/// Whether an image wraps around without a seam: the mean squared jump across its opposite edges is
/// at most `2×` the mean squared difference of neighbouring pixels inside. Tileable game textures
/// and GIMP patterns wrap; camera photos do not.
/// `values` must hold `width · height` values (`false` otherwise).
#[must_use]
pub fn wraps_around(values: &[f64], width: usize, height: usize) -> bool {
    if values.len() != width * height || values.is_empty() {
        return false;
    }
    let at = |x: usize, y: usize| values[y * width + x];
    let (mut inner, mut n_inner) = (0.0f64, 0.0f64);
    let (mut wrap, mut n_wrap) = (0.0f64, 0.0f64);
    for y in 0..height {
        for x in 0..width {
            let v = at(x, y);
            if x + 1 < width {
                inner += (at(x + 1, y) - v).powi(2);
                n_inner += 1.0;
            }
            if y + 1 < height {
                inner += (at(x, y + 1) - v).powi(2);
                n_inner += 1.0;
            }
        }
        wrap += (at(0, y) - at(width - 1, y)).powi(2);
        n_wrap += 1.0;
    }
    for x in 0..width {
        wrap += (at(x, 0) - at(x, height - 1)).powi(2);
        n_wrap += 1.0;
    }
    let inner = inner / n_inner.max(1.0);
    let wrap = wrap / n_wrap.max(1.0);
    wrap <= 2.0 * inner
}

/// Octave band of frequency `(f_x, f_y)` in cycles per pixel (paper eq. 13):
/// `i = floor(log2(1 / max(|f_x|, |f_y|))) − 1`, band 0 the finest (`1/4 < |f|∞ ≤ 1/2`).
/// `None` for DC and for non-finite frequencies.
#[must_use]
pub fn band_of(fx: f64, fy: f64) -> Option<usize> {
    let m = fx.abs().max(fy.abs());
    if !(m > 0.0 && m.is_finite()) {
        return None;
    }
    let i = (1.0 / m).log2().floor() - 1.0;
    Some(i.clamp(0.0, 1e9) as usize)
}

/// Number of octave bands a `width × height` image resolves: `floor(log2(max(width, height)))`
/// (9 for 512×512), so that the lowest non-DC frequency falls in the last band.
#[must_use]
pub fn natural_bands(width: u32, height: u32) -> u32 {
    let m = width.max(height).max(1);
    31 - m.leading_zeros()
}

/// Power of the mean-free `values` (row-major, `width × height`) in each of `bands` octave bands.
///
/// Frequencies in bands coarser than `bands − 1` are added to band `bands − 1`.
///
/// # Normalization
/// `realfft`/`rustfft` are unnormalized; `|F|²` is divided by `(width·height)²`, so that summed over
/// all bands the powers equal the variance of `values` (Parseval). With [`Window::Hann`] the power is
/// further divided by the mean of the squared window.
///
/// # Errors
/// [`Error::InvalidParam`] if `values` is empty or does not hold `width · height` values, or if
/// `bands` is 0.
pub fn band_powers(
    values: &[f64],
    width: usize,
    height: usize,
    bands: usize,
    window: Window,
) -> Result<Vec<f64>> {
    check_band_args(values, width, height, bands)?;
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let mut power_scale = 1.0 / ((width * height) as f64).powi(2);
    let (wx, wy) = if window == Window::None {
        (vec![1.0; width], vec![1.0; height])
    } else {
        let (wx, wy) = (hann(width), hann(height));
        let ms = wx.iter().map(|v| v * v).sum::<f64>() / width as f64
            * wy.iter().map(|v| v * v).sum::<f64>()
            / height as f64;
        power_scale /= ms;
        (wx, wy)
    };
    let spectrum = forward::<f64>(width, height, |y, row| {
        for (x, v) in row.iter_mut().enumerate() {
            *v = (values[y * width + x] - mean) * (wx[x] * wy[y]);
        }
    });
    Ok(band_sums(&spectrum, width, height, bands, power_scale))
}

/// [`band_powers`]'s checks of its arguments.
fn check_band_args(values: &[f64], width: usize, height: usize, bands: usize) -> Result<()> {
    if values.is_empty() || values.len() != width.saturating_mul(height) {
        return Err(Error::InvalidParam {
            name: "values",
            value: values.len() as f64,
            range: "width · height values, at least one",
        });
    }
    if bands == 0 {
        return Err(Error::InvalidParam {
            name: "bands",
            value: 0.0,
            range: "1..",
        });
    }
    Ok(())
}

/// The power of `spectrum` (of a `width × height` image) in each of `bands` octave bands, the
/// coarser frequencies in the last, every `|F|²` times `power_scale`.
fn band_sums(
    spectrum: &super::fft::HalfSpectrum<f64>,
    width: usize,
    height: usize,
    bands: usize,
    power_scale: f64,
) -> Vec<f64> {
    // band_of(f_x, f_y) = min(band_of(f_x, 0), band_of(0, f_y)): log2 is monotone, so the band of
    // the larger frequency is the smaller of the two bands.
    let band_y: Vec<Option<usize>> = (0..height)
        .map(|ky| band_of(0.0, signed(ky, height) / height as f64))
        .collect();
    let half = spectrum.half;
    let mut out = vec![0.0; bands];
    for kx in 0..half {
        // Bins with a conjugate twin that the half spectrum does not store count twice.
        let twice = kx != 0 && !(width.is_multiple_of(2) && kx == width / 2);
        let multiplicity = if twice { 2.0 } else { 1.0 };
        let band_x = band_of(kx as f64 / width as f64, 0.0);
        for (ky, &by) in band_y.iter().enumerate() {
            let band = match (band_x, by) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            if let Some(b) = band {
                let c = spectrum.bins[ky * half + kx];
                out[b.min(bands - 1)] += multiplicity * c.norm_sqr() * power_scale;
            }
        }
    }
    out
}

/// The Hann window `sin²(π(i + ½)/n)`.
pub(crate) fn hann(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let s = (std::f64::consts::PI * (i as f64 + 0.5) / n as f64).sin();
            s * s
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::SplitMix64;
    use crate::params::Window;

    #[test]
    fn a_periodic_image_wraps_and_a_ramp_does_not() {
        let (w, h) = (64usize, 48usize);
        // A ramp in x: a jump of almost 1 across the left and right edges, steps of 1/64 inside.
        let ramp: Vec<f64> = (0..w * h).map(|i| (i % w) as f64 / w as f64).collect();
        assert!(!wraps_around(&ramp, w, h), "ramp in x");
        let ramp_y: Vec<f64> = (0..w * h).map(|i| (i / w) as f64 / h as f64).collect();
        assert!(!wraps_around(&ramp_y, w, h), "ramp in y");
        // Whole periods of a sine on both axes: the jumps across the edges are like those inside.
        let tau = std::f64::consts::TAU;
        let periodic: Vec<f64> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64, (i / w) as f64);
                (tau * 3.0 * x / w as f64).sin() + (tau * 2.0 * y / h as f64).cos()
            })
            .collect();
        assert!(wraps_around(&periodic, w, h), "periodic");
        // White noise along x, constant along y: its jumps across the edges are like those
        // between neighbours in x.
        let mut rng = SplitMix64::new(0x5EED, 3);
        let row: Vec<f64> = (0..w).map(|_| rng.next_gaussian()).collect();
        let stripes: Vec<f64> = (0..w * h).map(|i| row[i % w]).collect();
        assert!(wraps_around(&stripes, w, h), "noise along x");
        assert!(!wraps_around(&periodic[1..], w, h), "one value short");
    }

    const TEST_SEED: u64 = 0x5EED;

    /// Octave of eq. 13 by its definition, independently of `band_of`: band `i` holds
    /// `2^-(i+2) < max(|f_x|, |f_y|) ≤ 2^-(i+1)`.
    fn octave_of(fx: f64, fy: f64) -> Option<usize> {
        let m = fx.abs().max(fy.abs());
        if m == 0.0 {
            return None;
        }
        let mut i = 0;
        while m <= 0.5f64.powi(i as i32 + 2) {
            i += 1;
        }
        Some(i)
    }

    /// O(n²) DFT band powers, the reference for the fast path.
    fn naive_band_powers(values: &[f64], w: usize, h: usize, bands: usize) -> Vec<f64> {
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let mut out = vec![0.0; bands];
        for ky in 0..h {
            for kx in 0..w {
                let (mut re, mut im) = (0.0, 0.0);
                for y in 0..h {
                    for x in 0..w {
                        let a = -2.0
                            * std::f64::consts::PI
                            * (kx as f64 * x as f64 / w as f64 + ky as f64 * y as f64 / h as f64);
                        let v = values[y * w + x] - mean;
                        re += v * a.cos();
                        im += v * a.sin();
                    }
                }
                let fx = if kx <= w / 2 {
                    kx as f64
                } else {
                    kx as f64 - w as f64
                } / w as f64;
                let fy = if ky <= h / 2 {
                    ky as f64
                } else {
                    ky as f64 - h as f64
                } / h as f64;
                if let Some(b) = octave_of(fx, fy) {
                    out[b.min(bands - 1)] += (re * re + im * im) / ((w * h) as f64).powi(2);
                }
            }
        }
        out
    }

    #[test]
    fn band_powers_match_naive_dft() {
        let mut rng = SplitMix64::new(TEST_SEED, 11);
        for (w, h) in [(8, 8), (16, 16), (12, 9), (16, 8)] {
            let values: Vec<f64> = (0..w * h).map(|_| rng.next_gaussian()).collect();
            let bands = natural_bands(w as u32, h as u32) as usize;
            let fast = band_powers(&values, w, h, bands, Window::None).expect("valid input");
            let slow = naive_band_powers(&values, w, h, bands);
            for (a, b) in fast.iter().zip(&slow) {
                assert!((a - b).abs() < 1e-12, "{w}x{h}: {fast:?} vs {slow:?}");
            }
        }
    }

    #[test]
    fn parseval_and_white_noise_share() {
        let mut rng = SplitMix64::new(TEST_SEED, 12);
        let (w, h) = (64, 64);
        let values: Vec<f64> = (0..w * h).map(|_| rng.next_gaussian()).collect();
        let mean = values.iter().sum::<f64>() / (w * h) as f64;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (w * h) as f64;
        let p = band_powers(&values, w, h, 6, Window::None).expect("valid input");
        let total: f64 = p.iter().sum();
        assert!(
            (total - var).abs() < 1e-9 * var,
            "Parseval: {total} vs {var}"
        );
        // Band 0 of white noise holds 3/4 of the frequency square.
        assert!(
            (p[0] / total - 0.75).abs() < 0.03,
            "band 0 share {}",
            p[0] / total
        );
        let ph = band_powers(&values, w, h, 6, Window::Hann).expect("valid input");
        let total_h: f64 = ph.iter().sum();
        assert!(
            (total_h / var - 1.0).abs() < 0.1,
            "Hann keeps white power: {total_h} vs {var}"
        );
    }

    #[test]
    fn band_numbering() {
        assert_eq!(band_of(0.5, 0.0), Some(0), "Nyquist");
        assert_eq!(band_of(0.26, 0.1), Some(0), "just above 1/4");
        assert_eq!(band_of(0.25, 0.0), Some(1), "1/4 is band 1");
        assert_eq!(band_of(0.0, 1.0 / 512.0), Some(8), "lowest of 512");
        assert_eq!(band_of(0.0, 0.0), None, "DC");
        assert_eq!(natural_bands(512, 512), 9, "512²");
        assert_eq!(natural_bands(156, 100), 7, "156 px");
    }
}
