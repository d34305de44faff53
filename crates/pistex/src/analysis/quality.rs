//! Statistics that compare a candidate image with an example (docs/QUALITY.md).

use super::spectrum::{Window, band_powers, natural_bands};

/// Rec. 709 luma weights applied to the stored (encoded) values.
pub const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// Luminance of every pixel.
#[must_use]
pub fn luminance(pixels: &[[f32; 3]]) -> Vec<f64> {
    pixels
        .iter()
        .map(|p| LUMA[0] * f64::from(p[0]) + LUMA[1] * f64::from(p[1]) + LUMA[2] * f64::from(p[2]))
        .collect()
}

/// Power of the luminance in each octave band (Hann-windowed), in dB (`10·log10`), bands 0 to
/// `floor(log2(max(w, h))) − 1`. A band with no power reads −300 dB.
#[must_use]
pub fn band_energies_db(pixels: &[[f32; 3]], width: u32, height: u32) -> Vec<f64> {
    let bands = natural_bands(width, height) as usize;
    band_powers(
        &luminance(pixels),
        width as usize,
        height as usize,
        bands,
        Window::Hann,
    )
    .into_iter()
    .map(|p| if p > 0.0 { 10.0 * p.log10() } else { -300.0 })
    .collect()
}

/// 1-Wasserstein distance between the value distributions of `a` and `b`:
/// `∫₀¹ |F_a⁻¹(u) − F_b⁻¹(u)| du`, exact for the empirical distributions (sizes may differ).
#[must_use]
pub fn wasserstein_1(a: &[f64], b: &[f64]) -> f64 {
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (mut i, mut j) = (0usize, 0usize);
    let mut u = 0.0;
    let mut total = 0.0;
    while i < a.len() && j < b.len() {
        let next_a = (i + 1) as f64 / na;
        let next_b = (j + 1) as f64 / nb;
        let next = next_a.min(next_b);
        total += (next - u) * (a[i] - b[j]).abs();
        u = next;
        if next_a <= next {
            i += 1;
        }
        if next_b <= next {
            j += 1;
        }
    }
    total
}

/// 3×3 covariance of RGB pixels (`f64`).
#[must_use]
pub fn covariance(pixels: &[[f32; 3]]) -> [[f64; 3]; 3] {
    let n = pixels.len() as f64;
    let mut mean = [0.0; 3];
    for p in pixels {
        for k in 0..3 {
            mean[k] += f64::from(p[k]) / n;
        }
    }
    let mut c = [[0.0; 3]; 3];
    for p in pixels {
        for r in 0..3 {
            for s in 0..3 {
                c[r][s] += (f64::from(p[r]) - mean[r]) * (f64::from(p[s]) - mean[s]) / n;
            }
        }
    }
    c
}

/// Relative Frobenius error `‖C_b − C_a‖ / ‖C_a‖` of the RGB covariances (0 if both are zero).
#[must_use]
pub fn covariance_error(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let (ca, cb) = (covariance(a), covariance(b));
    let mut num = 0.0;
    let mut den = 0.0;
    for r in 0..3 {
        for s in 0..3 {
            num += (cb[r][s] - ca[r][s]).powi(2);
            den += ca[r][s].powi(2);
        }
    }
    if den == 0.0 {
        if num == 0.0 { 0.0 } else { f64::INFINITY }
    } else {
        (num / den).sqrt()
    }
}

/// Channel `k` of RGB pixels in 0–255 units.
#[must_use]
pub fn channel_255(pixels: &[[f32; 3]], k: usize) -> Vec<f64> {
    pixels.iter().map(|p| f64::from(p[k]) * 255.0).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wasserstein_of_constant_offset_is_the_offset() {
        let a: Vec<f64> = (0..1000).map(|i| f64::from(i % 97)).collect();
        let b: Vec<f64> = a.iter().map(|v| v + 3.5).collect();
        assert!((wasserstein_1(&a, &b) - 3.5).abs() < 1e-9, "offset W1");
        let c: Vec<f64> = a.iter().step_by(3).map(|v| v + 1.0).collect();
        let w = wasserstein_1(&a, &c);
        assert!((w - 1.0).abs() < 0.2, "subsample W1 {w}");
        assert!(wasserstein_1(&a, &a).abs() < 1e-12, "self W1");
    }

    #[test]
    fn covariance_error_of_scaled_copy() {
        let a: Vec<[f32; 3]> = (0..500)
            .map(|i| {
                let v = (i as f32 * 0.37).sin();
                [v, 0.5 * v, 0.2 * (i as f32).cos()]
            })
            .collect();
        let b: Vec<[f32; 3]> = a.iter().map(|p| p.map(|v| v * 1.1)).collect();
        // Covariance scales by 1.21: relative error 0.21.
        assert!(
            (covariance_error(&a, &b) - 0.21).abs() < 1e-5,
            "scaled copy"
        );
    }
}
