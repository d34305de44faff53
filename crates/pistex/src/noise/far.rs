//! Band coordinates far from the origin (docs/METHOD.md §20, FORMAT.md §5).
//!
//! A band is read at `u = (x − 0.5)·s` tile coefficients. In `f32` a coordinate of 10⁹ has a
//! spacing of 64, so the caller's `f64` coordinate is first split into a shift `R` and a small
//! remainder `u − R` (`f32`). `R` is chosen on a grid of super-cells, [`SUPER_CELL`] blending
//! cells on a side, whose points are translations of the band onto itself up to integers: a
//! multiple of the blending lattice (its corner ids move by whole numbers, added as integers) and a
//! known phase on the tile (its coefficient grid moves by `R mod n`). The band at `u` is then the
//! band at the remainder with the lattice ids moved and the tile read at `(R mod n) + (u − R)`, and
//! every `f32` step sees numbers below a few thousand, wherever `x` is.
//!
//! Within the first super-cell (`|u|` up to about 8000 coefficients on the first axis) the shift
//! is 0 and the arithmetic is that of an unshifted `f32` coordinate, bit for bit.

use super::blend::{
    BLEND_CELL, BlendCorners, BlendCorners3, INV_SQRT3, blend_corners_3d, blend_corners_with_slopes,
};

/// Blending-lattice cells per edge of the super-cell grid of [`split_2d`] and [`split_3d`].
pub(crate) const SUPER_CELL: i64 = 1024;

/// The largest coordinate magnitude (exemplar pixels) evaluated as given; beyond, a coordinate is
/// evaluated at this limit. `2^52`: there an `f64` still resolves one pixel, and every shift of
/// [`split_2d`] is an exact integer.
pub(crate) const MAX_EVAL_COORDINATE: f64 = 4_503_599_627_370_496.0;

/// `x` within ±[`MAX_EVAL_COORDINATE`] (NaN stays NaN).
#[inline]
#[must_use]
pub(crate) fn limit_coordinate(x: f64) -> f64 {
    x.clamp(-MAX_EVAL_COORDINATE, MAX_EVAL_COORDINATE)
}

/// One axis of a split band coordinate `u = shift + local`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Axis {
    /// `u − shift`, rounded to `f32`: what the blending lattice sees.
    pub(crate) local: f32,
    /// The shift `R` (0 in the first super-cell).
    pub(crate) shift: f64,
}

impl Axis {
    /// The tile coordinate on a tile of edge `n`: `f32(R mod n) + local` (just `local` when the
    /// shift is 0).
    #[inline]
    #[must_use]
    pub(crate) fn tile(&self, n: u32) -> f32 {
        if self.shift == 0.0 {
            return self.local;
        }
        self.shift.rem_euclid(f64::from(n.max(1))) as f32 + self.local
    }

    /// `R − (R mod n)`: an integer multiple of `n` (as `i64`), what the unwrapped cell index of
    /// [`Self::tile`] lacks. Cells of different shifts compared along a raster row add it.
    #[inline]
    #[must_use]
    pub(crate) fn whole(&self, n: u32) -> i64 {
        if self.shift == 0.0 {
            return 0;
        }
        (self.shift - self.shift.rem_euclid(f64::from(n.max(1)))) as i64
    }
}

/// A 2D band coordinate split for `f32` evaluation: both axes and the blending-lattice shift to
/// add to every corner id.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Split2 {
    /// The `x` and `y` axes.
    pub(crate) axes: [Axis; 2],
    /// Added to the corner ids of [`super::blend_corners`] at `[axes[0].local, axes[1].local]`
    /// (wrapping, as the ids themselves do).
    pub(crate) lattice: [i32; 2],
}

/// The `x` step of the super-cell grid: `SUPER_CELL` blending cells (lattice `(G, 0)`).
const STEP_X: f64 = (SUPER_CELL as f64) * BLEND_CELL as f64;

/// `1/√3` as the skew uses it (the `f32` constant, widened).
const C: f64 = INV_SQRT3 as f64;

/// `u` split by multiples of `step`: the axis and the multiple's count (`u/step` rounded to
/// nearest, half away from zero).
#[inline]
fn split_by(u: f64, step: f64) -> (Axis, i64) {
    let m = (u / step).round();
    let r = m * step;
    let axis = Axis {
        local: (u - r) as f32,
        shift: r,
    };
    (axis, m as i64)
}

/// The `x` axis of [`split_2d`]: the axis and its step count `m`.
#[inline]
#[must_use]
pub(crate) fn split_x(u: f64) -> (Axis, i64) {
    split_by(u, STEP_X)
}

/// The `y` axis of [`split_2d`]: the axis and its step count `j`.
#[inline]
#[must_use]
pub(crate) fn split_y(u: f64) -> (Axis, i64) {
    let j = (u * C / (0.5 * STEP_X)).round();
    let r = j * (0.5 * STEP_X) / C;
    let axis = Axis {
        local: (u - r) as f32,
        shift: r,
    };
    (axis, j as i64)
}

/// The lattice shift of [`split_2d`]'s step counts: `(G·m − G·j/2, G·j)`, wrapping to `i32`.
#[inline]
#[must_use]
pub(crate) fn lattice_2d(m: i64, j: i64) -> [i32; 2] {
    let g = SUPER_CELL;
    [
        g.wrapping_mul(m).wrapping_sub((g / 2).wrapping_mul(j)) as i32,
        g.wrapping_mul(j) as i32,
    ]
}

/// Splits a 2D band coordinate `u` (tile coefficients, `|u| ≤ 2^53`): `x` by multiples `m` of
/// `16·G` (lattice shift `(G·m, 0)`), `y` by multiples `j` of `8·G/c` with `c` the skew's
/// `1/√3` (lattice shift `(−G·j/2, G·j)`), `G` = [`SUPER_CELL`], `m` and `j` rounded to nearest
/// (half away from zero).
#[inline]
#[must_use]
pub(crate) fn split_2d(u: [f64; 2]) -> Split2 {
    let (x, m) = split_x(u[0]);
    let (y, j) = split_y(u[1]);
    Split2 {
        axes: [x, y],
        lattice: lattice_2d(m, j),
    }
}

impl Split2 {
    /// The tile coordinates of both axes on a tile of edge `n` ([`Axis::tile`]).
    #[inline]
    #[must_use]
    pub(crate) fn tile(&self, n: u32) -> [f32; 2] {
        [self.axes[0].tile(n), self.axes[1].tile(n)]
    }

    /// The locals of both axes.
    #[inline]
    #[must_use]
    pub(crate) fn local(&self) -> [f32; 2] {
        [self.axes[0].local, self.axes[1].local]
    }

    /// The blending corners of the split coordinate: [`super::blend_corners`] of the locals with
    /// the lattice shift added to their ids.
    #[inline]
    #[must_use]
    pub(crate) fn corners(&self) -> BlendCorners {
        self.corners_with_slopes().0
    }

    /// [`Self::corners`] with the weights' slopes ([`blend_corners_with_slopes`]).
    #[inline]
    #[must_use]
    pub(crate) fn corners_with_slopes(&self) -> (BlendCorners, [[f32; 2]; 3]) {
        let (mut k, d) = blend_corners_with_slopes(self.local());
        for id in &mut k.ids {
            id[0] = id[0].wrapping_add(self.lattice[0]);
            id[1] = id[1].wrapping_add(self.lattice[1]);
        }
        (k, d)
    }
}

/// A 3D band coordinate split for `f32` evaluation (see [`split_3d`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Split3 {
    /// The `x`, `y` and `z` axes.
    pub(crate) axes: [Axis; 3],
    /// Added to the corner ids of [`super::blend_corners_3d`] at the locals (wrapping).
    pub(crate) lattice: [i32; 3],
}

impl Split3 {
    /// The tile coordinates of the three axes on a tile of edge `n` ([`Axis::tile`]).
    #[inline]
    #[must_use]
    pub(crate) fn tile(&self, n: u32) -> [f32; 3] {
        self.axes.map(|a| a.tile(n))
    }

    /// The blending corners of the split coordinate: [`blend_corners_3d`] of the locals with the
    /// lattice shift added to their ids.
    #[inline]
    #[must_use]
    pub(crate) fn corners(&self) -> BlendCorners3 {
        let mut k = blend_corners_3d(self.axes.map(|a| a.local));
        for id in &mut k.ids {
            for (v, s) in id.iter_mut().zip(self.lattice) {
                *v = v.wrapping_add(s);
            }
        }
        k
    }
}

/// One axis of [`split_3d`]: the axis and its step count `m`.
#[inline]
#[must_use]
pub(crate) fn split_axis_3d(u: f64) -> (Axis, i64) {
    split_by(u, 3.0 * STEP_X)
}

/// The lattice shift of [`split_3d`]'s step counts: `3·G·m_a + G·Σm` on axis `a`, wrapping.
#[inline]
#[must_use]
pub(crate) fn lattice_3d(m: [i64; 3]) -> [i32; 3] {
    let g = SUPER_CELL;
    let sum = m[0].wrapping_add(m[1]).wrapping_add(m[2]);
    m.map(|v| (3 * g).wrapping_mul(v).wrapping_add(g.wrapping_mul(sum)) as i32)
}

/// Splits a 3D band coordinate: each axis by multiples `m_a` of `48·G` coefficients (three
/// times [`split_2d`]'s `x` step, so that the skew `Σa/3` moves by whole cells): lattice shift
/// [`lattice_3d`].
#[inline]
#[must_use]
pub(crate) fn split_3d(u: [f64; 3]) -> Split3 {
    let s = u.map(split_axis_3d);
    Split3 {
        axes: s.map(|a| a.0),
        lattice: lattice_3d(s.map(|a| a.1)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::{blend_corners, blend_corners_3d};

    #[test]
    fn the_first_super_cell_is_not_shifted() {
        for u in [[0.0, 0.0], [8000.0, -7000.0], [-8191.0, 7093.0]] {
            let s = split_2d(u);
            assert_eq!(s.lattice, [0, 0], "{u:?}");
            assert_eq!(s.axes.map(|a| a.local), u.map(|v| v as f32), "{u:?}");
            assert_eq!(s.axes.map(|a| a.tile(128)), u.map(|v| v as f32), "{u:?}");
        }
        let s = split_3d([24000.0, -24000.0, 1.5]);
        assert_eq!(s.lattice, [0, 0, 0]);
    }

    /// The shift is a translation of the lattice onto itself: the corner ids at `u` computed from
    /// the split equal those computed directly in f32, where f32 still resolves the coordinate.
    #[test]
    fn shifted_corners_are_the_direct_corners() {
        let mut checked = 0;
        for k in 0..400 {
            let u = [
                (k as f64 * 7919.37) % 3.0e6 - 1.5e6,
                (k as f64 * 6151.91) % 2.0e6 - 1.0e6,
            ];
            let s = split_2d(u);
            let direct = blend_corners([u[0] as f32, u[1] as f32]);
            let local = blend_corners([s.axes[0].local, s.axes[1].local]);
            let moved = local.ids.map(|id| {
                [
                    id[0].wrapping_add(s.lattice[0]),
                    id[1].wrapping_add(s.lattice[1]),
                ]
            });
            // Where f32 rounding puts the direct point in another triangle, skip it.
            if direct.weights.iter().all(|&w| w > 0.02) {
                assert_eq!(moved, direct.ids, "u = {u:?}");
                for (a, b) in local.weights.iter().zip(&direct.weights) {
                    assert!((a - b).abs() < 0.02, "weights at {u:?}");
                }
                checked += 1;
            }
        }
        assert!(checked > 300, "{checked} points checked");
        for k in 0..200 {
            let u = [
                (k as f64 * 7919.37) % 1.0e6 - 5.0e5,
                (k as f64 * 6151.91) % 1.0e6 - 5.0e5,
                (k as f64 * 104.729) % 4.0e5 - 2.0e5,
            ];
            let s = split_3d(u);
            let direct = blend_corners_3d(u.map(|v| v as f32));
            let local = blend_corners_3d(s.axes.map(|a| a.local));
            if direct.weights.iter().all(|&w| w > 0.02) {
                let moved = local
                    .ids
                    .map(|id| std::array::from_fn(|a| id[a].wrapping_add(s.lattice[a])));
                assert_eq!(moved, direct.ids, "u = {u:?}");
            }
        }
    }

    #[test]
    fn tile_coordinates_are_the_coordinate_modulo_the_tile() {
        for u in [[1.0e9 + 0.375, -3.0e11 - 0.125], [123_456.75, 98_765.5]] {
            let s = split_2d(u);
            for n in [64u32, 128, 96] {
                for a in 0..2 {
                    let t = f64::from(s.axes[a].tile(n));
                    let want = u[a].rem_euclid(f64::from(n));
                    let d = (t - want).rem_euclid(f64::from(n));
                    let d = d.min(f64::from(n) - d);
                    assert!(d < 2e-3, "axis {a} of {u:?} on n = {n}: {t} against {want}");
                    let whole = s.axes[a].whole(n);
                    assert_eq!(whole.rem_euclid(i64::from(n)), 0);
                }
            }
        }
    }

    #[test]
    fn limits_keep_every_step_finite() {
        for x in [f64::MAX, -f64::MAX, 1e300, MAX_EVAL_COORDINATE] {
            let u = limit_coordinate(x) * 2.0;
            let s = split_2d([u, -u]);
            assert!(
                s.axes
                    .iter()
                    .all(|a| a.local.is_finite() && a.local.abs() < 1e5)
            );
            let s = split_3d([u, -u, u]);
            assert!(
                s.axes
                    .iter()
                    .all(|a| a.local.is_finite() && a.local.abs() < 1e5)
            );
        }
    }
}
