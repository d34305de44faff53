//! Band weights from band powers (METHOD §3, paper eq. 12).

/// Weights `w_i = sqrt(P_i / σ_N²)` (paper eq. 12): band `i` of unit-weight noise has variance σ_N²,
/// so weight `w_i` gives it the measured power `P_i`.
///
/// `sigma2` is the noise variance σ_N²; a zero or negative power gives weight 0.
#[must_use]
pub fn band_weights(powers: &[f64], sigma2: f64) -> Vec<f32> {
    powers
        .iter()
        .map(|&p| {
            if p > 0.0 && sigma2 > 0.0 {
                (p / sigma2).sqrt() as f32
            } else {
                0.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weight_squared_times_sigma_is_power() {
        let w = band_weights(&[0.5, 0.0, 2.0], 0.25);
        assert!(
            (f64::from(w[0]).powi(2) * 0.25 - 0.5).abs() < 1e-6,
            "band 0: {w:?}"
        );
        assert_eq!(w[1], 0.0, "no power, no weight");
        assert!(
            (f64::from(w[2]).powi(2) * 0.25 - 2.0).abs() < 1e-5,
            "band 2: {w:?}"
        );
    }
}
