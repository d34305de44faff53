//! Tiling and blending of a band's tile (Heitz & Neyret 2018; docs/METHOD.md §9): the triangle
//! lattice, its corners' hashed tile offsets, and the variance-preserving blend.

use super::band::{phase_gain_3d, taps_2d, taps_2d_gradient, taps_3d, wrap_u32};
use super::spline::{Cell, cell};
use super::wavelet::Tile;

/// How each 2D band's periodic tile covers the plane.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Tiling {
    /// The tile repeats exactly (Cook & DeRose; the paper): band `i` repeats every
    /// `tile_size · 2^i` pixels. One lookup per band.
    Periodic,
    /// Tiling and blending (Heitz & Neyret 2018): triangles of [`BLEND_CELL`] coefficients, each
    /// corner reading the tile at its own random offset, blended with variance kept. No repetition;
    /// three lookups per band. The solid (3D) texture stays periodic.
    #[default]
    Blend,
}

/// Edge of the blending triangles, in tile coefficients of the band.
pub const BLEND_CELL: f32 = 16.0;

/// `1/√3` in `f32`, as the shaders get it (`shader::prelude`).
pub(crate) const INV_SQRT3: f32 = 0.577_350_26;

/// The skew that maps the triangle lattice onto halves of unit squares, `x` part: lattice
/// coordinates `a = u / BLEND_CELL` go to `s_x = a_x − a_y/√3`.
#[inline]
pub(crate) fn skew_x(ax: f32, ay: f32) -> f32 {
    ax - ay * INV_SQRT3
}

/// The skew's `y` part: `s_y = 2 a_y/√3`.
#[inline]
pub(crate) fn skew_y(ay: f32) -> f32 {
    ay * (2.0 * INV_SQRT3)
}

/// The 32-bit integer hash used for blending corners ("lowbias32", C. Wellons 2018): part of the
/// model format, and cheap in a shader.
#[must_use]
#[inline(always)]
pub fn hash32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7FEB_352D);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846C_A68B);
    x ^= x >> 16;
    x
}

/// The three corners of the blending triangle around a point, with barycentric weights.
///
/// The plane (in band coordinates divided by [`BLEND_CELL`]) is cut into equilateral triangles by
/// the skew `s = (u_x − u_y/√3, 2u_y/√3)`, which maps them onto the halves of unit squares
/// (Heitz & Neyret 2018). Each corner gets its own random tile offset; the blend
/// `Σ w_k N(q + h_k) / sqrt(Σ w_k²)` keeps the band's variance and breaks its periodicity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlendCorners {
    /// Integer lattice ids of the corners.
    pub ids: [[i32; 2]; 3],
    /// Barycentric weights, summing to 1.
    pub weights: [f32; 3],
    /// `1 / sqrt(Σ w_k²)`.
    pub norm: f32,
}

/// Blending corners at band coordinates `u` (tile coefficients, before any tile offset).
#[inline]
#[must_use]
pub fn blend_corners(u: [f32; 2]) -> BlendCorners {
    blend_corners_with_slopes(u).0
}

/// [`blend_corners`] with the derivatives of the weights with respect to `u`
/// (`[corner][axis]`, docs/METHOD.md §17.1). Inside a triangle the weights are affine in `u`; on
/// an edge these are the slopes of the triangle the point is assigned to.
#[inline]
#[must_use]
pub fn blend_corners_with_slopes(u: [f32; 2]) -> (BlendCorners, [[f32; 2]; 3]) {
    let (ax, ay) = (u[0] / BLEND_CELL, u[1] / BLEND_CELL);
    let (sx, sy) = (skew_x(ax, ay), skew_y(ay));
    let (bx, by) = (sx.floor(), sy.floor());
    let (fx, fy) = (sx - bx, sy - by);
    let (bx, by) = (bx as i64 as i32, by as i64 as i32);
    // d(fx)/du and d(fy)/du of the skew.
    let dfx = [1.0 / BLEND_CELL, -INV_SQRT3 / BLEND_CELL];
    let dfy = [0.0, 2.0 * INV_SQRT3 / BLEND_CELL];
    let dz = [-(dfx[0] + dfy[0]), -(dfx[1] + dfy[1])];
    let z = 1.0 - fx - fy;
    let neg = |d: [f32; 2]| [-d[0], -d[1]];
    let (ids, weights, slopes) = if z > 0.0 {
        (
            [[bx, by], [bx, by.wrapping_add(1)], [bx.wrapping_add(1), by]],
            [z, fy, fx],
            [dz, dfy, dfx],
        )
    } else {
        (
            [
                [bx.wrapping_add(1), by.wrapping_add(1)],
                [bx.wrapping_add(1), by],
                [bx, by.wrapping_add(1)],
            ],
            [-z, 1.0 - fy, 1.0 - fx],
            [neg(dz), neg(dfy), neg(dfx)],
        )
    };
    let ss = weights[0] * weights[0] + weights[1] * weights[1] + weights[2] * weights[2];
    let corners = BlendCorners {
        ids,
        weights,
        norm: 1.0 / ss.sqrt(),
    };
    (corners, slopes)
}

/// Tile offset of blending corner `id` for a band whose salt hashes to `key = hash32(salt)`, on a
/// tile of edge `n`: `h = hash32(id_x ^ hash32(id_y ^ key))`, offset `(h mod n, (h >> 16) mod n)`.
///
/// `n = 0` is treated as 1.
#[must_use]
#[inline(always)]
pub fn corner_offset(id: [i32; 2], key: u32, n: u32) -> [u32; 2] {
    let n = n.max(1);
    let h = hash32(id[0] as u32 ^ hash32(id[1] as u32 ^ key));
    [wrap_u32(h, n), wrap_u32(h >> 16, n)]
}

/// One band of 2D wavelet noise with tiling and blending: three tile lookups at the corners'
/// offsets, blended so that the variance is kept; 27 taps.
///
/// `v = u + φ` are the band coordinates plus the sampling phase (the corners were found for `u`),
/// `offset` the band's own integer tile offset, `key = hash32(salt)` of the band.
///
/// A 3D tile is read as its first plane.
#[must_use]
pub fn band_2d_blended(
    tile: &Tile,
    corners: &BlendCorners,
    v: [f32; 2],
    offset: [u32; 2],
    key: u32,
) -> f32 {
    let n = tile.size();
    let (cx, cy) = (cell(v[0], n), cell(v[1], n));
    blended_taps(tile.data(), n, corners, &cx, &cy, offset, key)
}

/// [`band_2d_blended`] at precomputed cells. Always inlined, so that the point path's copies for
/// each instruction-set level (`Texture::eval_many`) compile it too.
#[inline(always)]
pub(crate) fn blended_taps(
    data: &[f32],
    n: u32,
    corners: &BlendCorners,
    cx: &Cell,
    cy: &Cell,
    offset: [u32; 2],
    key: u32,
) -> f32 {
    let mut sum = 0.0;
    for (id, w) in corners.ids.iter().zip(corners.weights) {
        if w == 0.0 {
            continue;
        }
        let h = corner_offset(*id, key, n);
        let o = [wrap_u32(offset[0] + h[0], n), wrap_u32(offset[1] + h[1], n)];
        sum += w * taps_2d(data, n, cx, cy, o);
    }
    sum * corners.norm
}

/// [`blended_taps`] with its gradient with respect to the band coordinates: `[N, ∂N/∂u_x,
/// ∂N/∂u_y]` (docs/METHOD.md §17.1), for the cells' weight slopes `dx`, `dy` and the corners' weight
/// slopes `dw` ([`blend_corners_with_slopes`]). `N` is [`blended_taps`]'s value, bit for bit.
///
/// With `S = Σ w_k T_k` and `norm = (Σ w_k²)^(−1/2)`: `∂N = norm·Σ (∂w_k T_k + w_k ∂T_k) −
/// norm³ (Σ w_k ∂w_k) S`.
#[allow(
    clippy::too_many_arguments,
    reason = "the arguments of `blended_taps` and their slopes"
)]
#[inline]
pub(crate) fn blended_taps_gradient(
    data: &[f32],
    n: u32,
    corners: &BlendCorners,
    dw: &[[f32; 2]; 3],
    x: (&Cell, &[f32; 3]),
    y: (&Cell, &[f32; 3]),
    offset: [u32; 2],
    key: u32,
) -> [f32; 3] {
    let mut sum = 0.0;
    let mut dsum = [0.0f32; 2];
    let mut dss = [0.0f32; 2];
    for ((id, w), dw) in corners.ids.iter().zip(corners.weights).zip(dw) {
        let h = corner_offset(*id, key, n);
        let o = [wrap_u32(offset[0] + h[0], n), wrap_u32(offset[1] + h[1], n)];
        let [t, tx, ty] = taps_2d_gradient(data, n, x, y, o);
        if w != 0.0 {
            sum += w * t;
        }
        dsum[0] += dw[0] * t + w * tx;
        dsum[1] += dw[1] * t + w * ty;
        dss[0] += w * dw[0];
        dss[1] += w * dw[1];
    }
    let norm = corners.norm;
    let norm3 = norm * norm * norm;
    [
        sum * norm,
        norm * dsum[0] - norm3 * dss[0] * sum,
        norm * dsum[1] - norm3 * dss[1] * sum,
    ]
}

/// The four corners of the blending simplex around a point of a 3D band, with barycentric weights
/// (docs/METHOD.md §10.3): the lattice of [`BLEND_CELL`]-coefficient cells skewed by `1/3` along the
/// diagonal (as simplex noise does) and cut into the six tetrahedra of each cube (Kuhn). Each
/// corner reads the 3D tile at its own hashed offset; the blend `Σ w_k N(q + h_k) / sqrt(Σ w_k²)`
/// keeps the band's variance and removes the tile's repetition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlendCorners3 {
    /// Integer lattice ids of the corners.
    pub ids: [[i32; 3]; 4],
    /// Barycentric weights, summing to 1.
    pub weights: [f32; 4],
    /// `1 / sqrt(Σ w_k²)`.
    pub norm: f32,
}

/// Blending corners at 3D band coordinates `u` (tile coefficients, before any tile offset).
#[must_use]
pub fn blend_corners_3d(u: [f32; 3]) -> BlendCorners3 {
    let a = u.map(|v| v / BLEND_CELL);
    let skew = (a[0] + a[1] + a[2]) * (1.0 / 3.0);
    let s = a.map(|v| v + skew);
    let b = s.map(f32::floor);
    let f = [s[0] - b[0], s[1] - b[1], s[2] - b[2]];
    let base = b.map(|v| v as i64 as i32);
    // The axes in order of decreasing fractional part.
    let order: [usize; 3] = if f[0] >= f[1] {
        if f[1] >= f[2] {
            [0, 1, 2]
        } else if f[0] >= f[2] {
            [0, 2, 1]
        } else {
            [2, 0, 1]
        }
    } else if f[1] < f[2] {
        [2, 1, 0]
    } else if f[0] < f[2] {
        [1, 2, 0]
    } else {
        [1, 0, 2]
    };
    let mut ids = [base; 4];
    for (k, &axis) in order.iter().enumerate() {
        for id in &mut ids[k + 1..] {
            id[axis] = id[axis].wrapping_add(1);
        }
    }
    let fo = order.map(|axis| f[axis]);
    let weights = [1.0 - fo[0], fo[0] - fo[1], fo[1] - fo[2], fo[2]];
    let ss: f32 = weights.iter().map(|w| w * w).sum();
    BlendCorners3 {
        ids,
        weights,
        norm: 1.0 / ss.sqrt(),
    }
}

/// Tile offset and depth phase of 3D blending corner `id` for a band with key `key` on a tile of
/// edge `n`: `h = hash32(id_x ^ hash32(id_y ^ hash32(id_z ^ key)))`, offset
/// `(h mod n, (h >> 10) mod n, (h >> 20) mod n)`, and the fraction `(hash32(h) >> 8) / 2^24` by which
/// the corner shifts its `z` coordinate (docs/METHOD.md §10.3). `n = 0` is treated as 1.
#[must_use]
pub fn corner_offset_3d(id: [i32; 3], key: u32, n: u32) -> ([u32; 3], f32) {
    let n = n.max(1);
    let h = hash32(id[0] as u32 ^ hash32(id[1] as u32 ^ hash32(id[2] as u32 ^ key)));
    let phase = (hash32(h) >> 8) as f32 * (1.0 / 16_777_216.0);
    (
        [wrap_u32(h, n), wrap_u32(h >> 10, n), wrap_u32(h >> 20, n)],
        phase,
    )
}

/// One blended 3D band: each of the four corners reads the tile at its offset added to the band's
/// own, at `z` shifted by its depth phase (so that a planar slice mixes many depth phases and its
/// spectrum does not depend on its depth), scaled by its phase gain when `phase` holds the tile's
/// phase coefficients; blended with the variance kept. `cx`, `cy` are the band's cells in x and y,
/// `qz` its `z` coordinate on the tile grid (after the sampling phase, before any offset).
#[inline]
#[allow(
    clippy::too_many_arguments,
    reason = "the band's cells and keys, as the other taps functions take them"
)]
pub(crate) fn blended_band_3d(
    data: &[f32],
    n: u32,
    corners: &BlendCorners3,
    cx: &Cell,
    cy: &Cell,
    qz: f32,
    offset: [u32; 3],
    key: u32,
    phase: Option<&[f32; 8]>,
) -> f32 {
    let mut sum = 0.0;
    for (id, w) in corners.ids.iter().zip(corners.weights) {
        if w == 0.0 {
            continue;
        }
        let (h, dz) = corner_offset_3d(*id, key, n);
        let o = [
            wrap_u32(offset[0] + h[0], n),
            wrap_u32(offset[1] + h[1], n),
            wrap_u32(offset[2] + h[2], n),
        ];
        let cells = [*cx, *cy, cell(qz + dz, n)];
        let pg = phase.map_or(1.0, |k| phase_gain_3d(k, &cells));
        sum += w * pg * taps_3d(data, n, &cells, o);
    }
    sum * corners.norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::{Dims, NoiseKind};

    const TEST_SEED: u64 = 0x5EED;

    #[test]
    fn blended_band_is_continuous_and_keeps_variance() {
        let tile = Tile::new(TEST_SEED, 64, Dims::Two, NoiseKind::CookDeRose).expect("tile");
        let at = |x: f32, y: f32| {
            let c = blend_corners([x, y]);
            band_2d_blended(&tile, &c, [x + 0.2597, y + 0.2597], [0, 0], 77)
        };
        let mut prev = at(-50.0, 3.3);
        for i in 1..20_000 {
            let x = -50.0 + i as f32 * 0.005;
            let v = at(x, 3.3);
            assert!((v - prev).abs() < 0.05, "jump at x = {x}: {prev} → {v}");
            prev = v;
        }
        let n = 256 * 256;
        let var: f64 = (0..n)
            .map(|i| f64::from(at((i % 256) as f32 + 0.5, (i / 256) as f32 + 0.5)).powi(2))
            .sum::<f64>()
            / f64::from(n);
        let ratio = var / tile.variance();
        // Measured 0.99 (one 256² realisation over 16²-coefficient triangles).
        assert!(
            (ratio - 1.0).abs() < 0.08,
            "blended variance / σ_N² = {ratio}"
        );
    }

    #[test]
    fn simplex_weights_are_barycentric_and_continuous() {
        // The weights interpolate the corners: Σ w = 1, w ≥ 0, and Σ w·corner (skewed back) is the
        // point itself; a point moved a little changes the weights a little (no jumps across the
        // faces between tetrahedra).
        let mut rng = crate::noise::SplitMix64::new(TEST_SEED, 7);
        for _ in 0..2000 {
            let u = [0; 3].map(|_| (rng.next_f64() * 400.0 - 200.0) as f32);
            let c = blend_corners_3d(u);
            let sum: f32 = c.weights.iter().sum();
            assert!((sum - 1.0).abs() < 1e-5, "Σ w = {sum}");
            assert!(c.weights.iter().all(|&w| w >= -1e-6), "{:?}", c.weights);
            // Unskew Σ w·id (lattice units) and compare with u / BLEND_CELL.
            let mut p = [0.0f64; 3];
            for (id, &w) in c.ids.iter().zip(&c.weights) {
                for k in 0..3 {
                    p[k] += f64::from(w) * f64::from(id[k]);
                }
            }
            let unskew = (p[0] + p[1] + p[2]) / 6.0;
            for k in 0..3 {
                let want = f64::from(u[k]) / f64::from(BLEND_CELL);
                assert!(
                    (p[k] - unskew - want).abs() < 1e-4,
                    "axis {k}: {} vs {want}",
                    p[k] - unskew
                );
            }
        }
        let field = |x: f32| {
            let c = blend_corners_3d([x, 5.3, -7.9]);
            // The weight of each lattice corner that appears (a continuous function of x).
            let mut pairs: Vec<([i32; 3], f32)> = c.ids.iter().copied().zip(c.weights).collect();
            pairs.sort_by_key(|(id, _)| *id);
            pairs
        };
        let weight_of = |pairs: &[([i32; 3], f32)], id: [i32; 3]| {
            pairs
                .iter()
                .find(|(i, _)| *i == id)
                .map_or(0.0, |(_, w)| *w)
        };
        let mut prev = field(-40.0);
        for i in 1..20_000 {
            let x = -40.0 + i as f32 * 0.004;
            let cur = field(x);
            for (id, _) in prev.iter().chain(&cur) {
                let d = (weight_of(&prev, *id) - weight_of(&cur, *id)).abs();
                assert!(d < 2e-3, "weight of {id:?} jumps by {d} at x = {x}");
            }
            prev = cur;
        }
    }
}
