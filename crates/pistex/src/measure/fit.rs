//! Band weights from band powers (docs/METHOD.md §5, paper eq. 12).

use crate::error::{Error, Result};

/// Weights `w_i = sqrt(P_i / σ_N²)` (paper eq. 12): band `i` of unit-weight noise has variance σ_N²,
/// so weight `w_i` gives it the measured power `P_i`.
///
/// `sigma2` is the noise variance σ_N²; a zero or negative power gives weight 0, and weights are
/// at most [`Model::MAX_VALUE`] (what a model file accepts).
///
/// [`Model::MAX_VALUE`]: crate::Model::MAX_VALUE
#[must_use]
pub fn band_weights(powers: &[f64], sigma2: f64) -> Vec<f32> {
    powers
        .iter()
        .map(|&p| {
            if p > 0.0 && sigma2 > 0.0 {
                weight(p / sigma2)
            } else {
                0.0
            }
        })
        .collect()
}

/// `sqrt(v)` as a weight: 0 for NaN or negative `v`, at most [`crate::Model::MAX_VALUE`].
fn weight(v: f64) -> f32 {
    let w = v.max(0.0).sqrt();
    if w.is_nan() {
        0.0
    } else {
        w.min(f64::from(crate::Model::MAX_VALUE)) as f32
    }
}

/// Non-negative least squares: `argmin_{x ≥ 0} ‖A x − b‖²` for a small dense `A` (rows × cols,
/// row-major), by Lawson & Hanson's active-set method (1974, ch. 23).
///
/// # Errors
/// [`Error::InvalidParam`] if `a` does not hold `rows · cols` values or `b` not `rows`.
pub fn nnls(a: &[f64], rows: usize, cols: usize, b: &[f64]) -> Result<Vec<f64>> {
    use nalgebra::{DMatrix, DVector};
    if a.len() != rows.saturating_mul(cols) {
        return Err(shape("a", a.len(), "rows · cols values"));
    }
    if b.len() != rows {
        return Err(shape("b", b.len(), "one value per row of a"));
    }
    let am = DMatrix::from_row_slice(rows, cols, a);
    let bv = DVector::from_column_slice(b);
    let mut x = DVector::zeros(cols);
    let mut passive = vec![false; cols];
    let tol = 1e-12 * am.norm() * bv.norm().max(1e-300);
    for _ in 0..3 * cols {
        let grad = am.transpose() * (&bv - &am * &x);
        let candidate = (0..cols)
            .filter(|&j| !passive[j] && grad[j] > tol)
            .max_by(|&i, &j| grad[i].total_cmp(&grad[j]));
        let Some(j) = candidate else { break };
        passive[j] = true;
        loop {
            let idx: Vec<usize> = (0..cols).filter(|&k| passive[k]).collect();
            let sub = DMatrix::from_fn(rows, idx.len(), |r, c| am[(r, idx[c])]);
            let z_sub = sub
                .clone()
                .svd(true, true)
                .solve(&bv, 1e-14)
                .unwrap_or_else(|_| DVector::zeros(idx.len()));
            if z_sub.iter().all(|&v| v > 0.0) {
                for (c, &k) in idx.iter().enumerate() {
                    x[k] = z_sub[c];
                }
                break;
            }
            // Step towards z until a passive variable hits zero, then drop it.
            let mut alpha = 1.0f64;
            for (c, &k) in idx.iter().enumerate() {
                if z_sub[c] <= 0.0 {
                    let denom = x[k] - z_sub[c];
                    if denom > 0.0 {
                        alpha = alpha.min(x[k] / denom);
                    }
                }
            }
            for (c, &k) in idx.iter().enumerate() {
                x[k] += alpha * (z_sub[c] - x[k]);
                if x[k] <= 1e-15 {
                    x[k] = 0.0;
                    passive[k] = false;
                }
            }
            if !passive.iter().any(|&p| p) {
                break;
            }
        }
    }
    Ok(x.iter().copied().collect())
}

fn shape(name: &'static str, len: usize, range: &'static str) -> Error {
    Error::InvalidParam {
        name,
        value: len as f64,
        range,
    }
}

/// Share of its own variance that a band must keep in its own octave for the leakage fit to solve
/// for it; coarser bands, whose variance mostly falls outside the example (below its lowest
/// frequency or into the next band), keep eq. 12.
pub(crate) const MIN_OWN_SHARE: f64 = 0.5;

/// Weight of the ridge term that keeps weak (coarse) bands near their eq. 12 value (docs/METHOD.md
/// §5.3: 0.1 measured better on the photos than 1.0 for both noise kinds).
pub(crate) const COARSE_RIDGE: f64 = 0.1;

/// The ridge weight before it was lowered to `COARSE_RIDGE`: the solid refit of models written
/// before `SolidOptions` keeps it, so that they render as they did.
pub(crate) const LEGACY_COARSE_RIDGE: f64 = 1.0;

/// Leakage-corrected band weights: find band variances `v_i = w_i² σ_N² ≥ 0` with
/// `Σ_i L[j][i] v_i ≈ P_j` in relative terms (each row divided by `P_j`), by [`nnls`].
///
/// `leakage[j][i]` is the share of band `i`'s variance that measurement band `j` receives (see
/// [`super::leakage_matrix`]). From the first band whose own share `L[i][i]` is
/// below `MIN_OWN_SHARE` on, the coarse bands are too entangled to be solved for alone (their
/// columns are nearly parallel, and the inversion amplifies realisation noise): a ridge term of
/// weight `COARSE_RIDGE` pulls each towards its eq. 12 value `v_i = P_i`, in the same relative
/// units as the fit. Bands without power are left out of the fit; weights are at most
/// [`crate::Model::MAX_VALUE`].
///
/// # Errors
/// [`Error::InvalidParam`] if `leakage` is not `n × n` for `n = powers.len()`.
pub fn leakage_weights(powers: &[f64], leakage: &[Vec<f64>], sigma2: f64) -> Result<Vec<f32>> {
    leakage_weights_with(powers, leakage, sigma2, COARSE_RIDGE)
}

/// [`leakage_weights`] with the ridge weight `ridge` instead of `COARSE_RIDGE`.
pub(crate) fn leakage_weights_with(
    powers: &[f64],
    leakage: &[Vec<f64>],
    sigma2: f64,
    ridge: f64,
) -> Result<Vec<f32>> {
    let n = powers.len();
    if leakage.len() != n {
        return Err(shape(
            "leakage",
            leakage.len(),
            "one row per band of powers",
        ));
    }
    if let Some(row) = leakage.iter().find(|r| r.len() != n) {
        return Err(shape("leakage", row.len(), "one column per band of powers"));
    }
    if sigma2.is_nan() || sigma2 <= 0.0 {
        return Ok(vec![0.0; n]);
    }
    let floor = powers.iter().copied().fold(0.0, f64::max) * 1e-12;
    let rows: Vec<usize> = (0..n).filter(|&j| powers[j] > floor).collect();
    if rows.is_empty() {
        return Ok(vec![0.0; n]);
    }
    let first_weak = (0..n).find(|&i| leakage[i][i] < MIN_OWN_SHARE).unwrap_or(n);
    let mut a = Vec::new();
    let mut b = Vec::new();
    for &j in &rows {
        a.extend((0..n).map(|i| leakage[j][i] / powers[j]));
        b.push(1.0);
    }
    // Ridge rows: pull each weak band towards its eq. 12 value, `v_i ≈ P_i`.
    let ridge = ridge.sqrt();
    let mut extra = 0;
    for (i, &p) in powers.iter().enumerate().skip(first_weak) {
        if p > floor {
            a.extend((0..n).map(|k| if k == i { ridge / p } else { 0.0 }));
            b.push(ridge);
            extra += 1;
        }
    }
    Ok(nnls(&a, rows.len() + extra, n, &b)?
        .into_iter()
        .map(|x| weight(x / sigma2))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nnls_solves_and_respects_bounds() {
        // Unconstrained solution (1, 2): NNLS must find it.
        let a = [1.0, 0.0, 0.0, 1.0, 1.0, 1.0];
        let x = nnls(&a, 3, 2, &[1.0, 2.0, 3.0]).expect("shapes");
        assert!(
            (x[0] - 1.0).abs() < 1e-9 && (x[1] - 2.0).abs() < 1e-9,
            "{x:?}"
        );
        // The unconstrained optimum has x1 < 0; NNLS clamps it and refits x0.
        let x = nnls(&[1.0, 1.0, 1.0, -1.0], 2, 2, &[1.0, 3.0]).expect("shapes");
        assert!(x[1] == 0.0 && (x[0] - 2.0).abs() < 1e-9, "{x:?}");
    }

    #[test]
    fn leakage_weights_invert_a_known_mixture() {
        let l = vec![
            vec![0.8, 0.1, 0.0],
            vec![0.15, 0.8, 0.1],
            vec![0.05, 0.1, 0.85],
        ];
        let v = [2.0, 1.0, 0.5];
        let p: Vec<f64> = (0..3)
            .map(|j| (0..3).map(|i| l[j][i] * v[i]).sum())
            .collect();
        let w = leakage_weights(&p, &l, 0.25).expect("shapes");
        for i in 0..3 {
            let back = f64::from(w[i]).powi(2) * 0.25;
            assert!((back - v[i]).abs() < 1e-4, "band {i}: {back} vs {}", v[i]);
        }
    }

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
