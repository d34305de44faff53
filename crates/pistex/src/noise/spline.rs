//! The periodic quadratic B-spline that evaluates a tile (docs/METHOD.md §1.3): where a coordinate
//! falls on the coefficient grid, and the weights of its three taps.

/// Where a coordinate falls on the tile grid of one axis: the cell `mid = ceil(v − 0.5)` (not yet
/// wrapped) and the three quadratic B-spline weights of the taps `mid − 1, mid, mid + 1`.
///
/// Integer tile offsets are added to `mid`, not to `v`, so that every caller (point evaluation, the
/// raster path, shaders) rounds the same `f32` and gets the same weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// Cell index before wrapping into the tile.
    pub mid: i64,
    /// Weights of the taps `mid − 1`, `mid`, `mid + 1`.
    pub w: [f32; 3],
}

/// Coordinates beyond this magnitude are reduced modulo the tile edge first.
pub(crate) const EXACT_LIMIT: f32 = 16_777_216.0;

/// The [`Cell`] of coordinate `v` (tile coefficients) on a tile of edge `n`.
///
/// Below 2^24 every `f32` is exact relative to the integer grid and the cell index is wrapped as an
/// integer; beyond, `v` is first reduced modulo `n` (a float remainder), which keeps any finite
/// coordinate, however large or negative, on the same periodic noise. A non-finite `v` gives a cell
/// of weights NaN; `n = 0` is treated as 1.
#[inline]
#[must_use]
pub fn cell(v: f32, n: u32) -> Cell {
    let (mid, t) = cell_position(v, n);
    Cell {
        mid: mid as i64,
        w: spline_weights(t),
    }
}

/// The unwrapped cell index `mid` of [`cell`] (as `f32`) and the spline parameter
/// `t = mid − (v − 0.5)`.
#[inline]
fn cell_position(v: f32, n: u32) -> (f32, f32) {
    let q = if v.abs() < EXACT_LIMIT {
        v
    } else {
        v.rem_euclid(n.max(1) as f32)
    };
    cell_position_exact(q)
}

/// [`cell_position`] of a coordinate below [`EXACT_LIMIT`] in magnitude (no reduction): branch-free,
/// so that a loop over many coordinates vectorises.
#[inline(always)]
pub(crate) fn cell_position_exact(q: f32) -> (f32, f32) {
    let mid = (q - 0.5).ceil();
    (mid, mid - (q - 0.5))
}

/// [`cell`] with the derivatives of its weights with respect to `v` (docs/METHOD.md §17.1):
/// `t = mid − (v − 0.5)` falls as `v` grows, so `d/dv [t²/2, 1 − t²/2 − (1 − t)²/2, (1 − t)²/2] =
/// [−t, 2t − 1, 1 − t]`.
#[inline]
#[must_use]
pub fn cell_with_slopes(v: f32, n: u32) -> (Cell, [f32; 3]) {
    let (mid, t) = cell_position(v, n);
    let c = Cell {
        mid: mid as i64,
        w: spline_weights(t),
    };
    (c, [-t, 2.0 * t - 1.0, 1.0 - t])
}

/// The quadratic B-spline weights of the taps `mid − 1, mid, mid + 1` at `t = mid − (v − 0.5)`,
/// `t ∈ (0, 1]`: `w0 = t²/2`, `w2 = (1 − t)²/2`, `w1 = 1 − w0 − w2` (so they sum to one in `f32`
/// exactly as the shaders compute them).
#[inline]
#[must_use]
pub fn spline_weights(t: f32) -> [f32; 3] {
    let w0 = 0.5 * t * t;
    let w2 = 0.5 * (1.0 - t) * (1.0 - t);
    [w0, 1.0 - w0 - w2, w2]
}

#[cfg(test)]
/// The quadratic B-spline `B(s)` (support `|s| < 1.5`), written from its textbook pieces: the
/// reference of the evaluation tests.
pub(crate) fn b_spline(s: f64) -> f64 {
    let a = s.abs();
    if a < 0.5 {
        0.75 - a * a
    } else if a < 1.5 {
        0.5 * (1.5 - a) * (1.5 - a)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_weights_are_the_b_spline_at_the_tap_distances() {
        // Tap k of a cell sits at coefficient k; its weight must be B(v − k) for every k, so the taps
        // outside mid − 1..=mid + 1 carry nothing.
        for i in 0..2000 {
            let v = -7.3 + f64::from(i) * 0.00731;
            let c = cell(v as f32, 64);
            for (j, &w) in c.w.iter().enumerate() {
                let k = c.mid as f64 + j as f64 - 1.0;
                let want = b_spline(v - k);
                assert!(
                    (f64::from(w) - want).abs() < 2e-6,
                    "v = {v}, tap {k}: {w} vs {want}"
                );
            }
            for k in [c.mid - 2, c.mid + 2] {
                assert!(
                    b_spline(v - k as f64) < 1e-6,
                    "tap {k} of v = {v} has weight"
                );
            }
        }
    }

    #[test]
    fn weight_slopes_are_the_weights_difference_quotients() {
        // Central differences in f64 of the textbook B-spline, away from the cell boundaries
        // (where `mid` jumps and the weights swap).
        let h = 1e-4;
        for i in 0..2000 {
            let v = -7.3 + f64::from(i) * 0.00731;
            let (c, d) = cell_with_slopes(v as f32, 64);
            assert_eq!(c, cell(v as f32, 64), "the cell of v = {v}");
            if cell((v - h) as f32, 64).mid != c.mid || cell((v + h) as f32, 64).mid != c.mid {
                continue;
            }
            for (j, &dw) in d.iter().enumerate() {
                let k = c.mid as f64 + j as f64 - 1.0;
                let want = (b_spline(v + h - k) - b_spline(v - h - k)) / (2.0 * h);
                // Measured: ≤ 4e-7 (the f32 rounding of v and t).
                assert!(
                    (f64::from(dw) - want).abs() < 1e-5,
                    "v = {v}, tap {k}: {dw} vs {want}"
                );
            }
        }
    }

    #[test]
    fn coordinates_from_the_exact_limit_on_are_reduced() {
        // 2^24 itself is reduced (modulo 8 to 0): its weights are those of v = 0, t = 1/2.
        let at = cell(EXACT_LIMIT, 8);
        let zero = cell(0.0, 8);
        assert_eq!(at.w, zero.w, "weights at 2^24");
        assert_eq!(at.mid.rem_euclid(8), zero.mid.rem_euclid(8), "cell at 2^24");
        assert_eq!(cell(-EXACT_LIMIT, 8).w, zero.w, "weights at -2^24");
    }

    #[test]
    fn huge_coordinates_stay_on_the_periodic_grid() {
        // 2^25 + 4 (exact in f32, whose spacing there is 4) reduces modulo 8 to 4.
        let far = cell(33_554_436.0, 8);
        let near = cell(4.0, 8);
        assert_eq!(far.w, near.w, "weights");
        assert_eq!(far.mid.rem_euclid(8), near.mid.rem_euclid(8), "cell");
    }
}
