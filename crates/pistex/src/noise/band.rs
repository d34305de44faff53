//! Evaluation of one noise band: the periodic quadratic B-spline over a tile (METHOD §1).

use super::wavelet::Tile;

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
const EXACT_LIMIT: f32 = 16_777_216.0;

/// The [`Cell`] of coordinate `v` (tile coefficients) on a tile of edge `n`.
///
/// Below 2^24 every `f32` is exact relative to the integer grid and the cell index is wrapped as an
/// integer; beyond, `v` is first reduced modulo `n` (a float remainder), which keeps any finite
/// coordinate, however large or negative, on the same periodic noise.
#[inline]
#[must_use]
pub fn cell(v: f32, n: u32) -> Cell {
    let q = if v.abs() < EXACT_LIMIT {
        v
    } else {
        v.rem_euclid(n as f32)
    };
    let mid = (q - 0.5).ceil();
    let t = mid - (q - 0.5);
    let w0 = 0.5 * t * t;
    let w2 = 0.5 * (1.0 - t) * (1.0 - t);
    Cell {
        mid: mid as i64,
        w: [w0, 1.0 - w0 - w2, w2],
    }
}

/// Tile indices `(mid + offset + f) mod n` for `f = −1, 0, 1`.
#[inline]
pub(crate) fn wrap3(c: &Cell, offset: u32, n: u32) -> [usize; 3] {
    let n = i64::from(n);
    let m = (c.mid + i64::from(offset)).rem_euclid(n);
    let below = if m == 0 { n - 1 } else { m - 1 };
    let above = if m + 1 == n { 0 } else { m + 1 };
    [below as usize, m as usize, above as usize]
}

/// One band of 2D wavelet noise at cells `x`, `y` with integer tile offsets `offset`: 9 taps.
#[inline]
pub(crate) fn taps_2d(data: &[f32], n: u32, x: &Cell, y: &Cell, offset: [u32; 2]) -> f32 {
    let ix = wrap3(x, offset[0], n);
    let iy = wrap3(y, offset[1], n);
    let n = n as usize;
    let mut sum = 0.0;
    for (&r, &wy) in iy.iter().zip(&y.w) {
        let row = &data[r * n..r * n + n];
        sum += wy * (x.w[0] * row[ix[0]] + x.w[1] * row[ix[1]] + x.w[2] * row[ix[2]]);
    }
    sum
}

/// One band of 3D wavelet noise at cells `x`, `y`, `z` with integer tile offsets: 27 taps.
#[inline]
pub(crate) fn taps_3d(data: &[f32], n: u32, c: &[Cell; 3], offset: [u32; 3]) -> f32 {
    let ix = wrap3(&c[0], offset[0], n);
    let iy = wrap3(&c[1], offset[1], n);
    let iz = wrap3(&c[2], offset[2], n);
    let n = n as usize;
    let mut sum = 0.0;
    for (&z, &wz) in iz.iter().zip(&c[2].w) {
        let mut plane = 0.0;
        for (&y, &wy) in iy.iter().zip(&c[1].w) {
            let row = &data[(z * n + y) * n..(z * n + y) * n + n];
            plane +=
                wy * (c[0].w[0] * row[ix[0]] + c[0].w[1] * row[ix[1]] + c[0].w[2] * row[ix[2]]);
        }
        sum += wz * plane;
    }
    sum
}

/// One band of 2D wavelet noise at `p` (tile coefficient units): 9 taps.
///
/// `N(p) = Σ_{i,j ∈ -1..=1} w_i(p_x) w_j(p_y) c[mid_x + i, mid_y + j]`, periodic in the tile.
///
/// # Panics
/// If `tile` is not a 2D tile.
#[must_use]
pub fn band_2d(tile: &Tile, p: [f32; 2]) -> f32 {
    assert_eq!(tile.dims(), 2, "band_2d needs a 2D tile");
    let n = tile.size();
    taps_2d(tile.data(), n, &cell(p[0], n), &cell(p[1], n), [0, 0])
}

/// One band of 3D wavelet noise at `p` (tile coefficient units): 27 taps.
///
/// # Panics
/// If `tile` is not a 3D tile.
#[must_use]
pub fn band_3d(tile: &Tile, p: [f32; 3]) -> f32 {
    assert_eq!(tile.dims(), 3, "band_3d needs a 3D tile");
    let n = tile.size();
    taps_3d(tile.data(), n, &p.map(|v| cell(v, n)), [0, 0, 0])
}

/// Edge of the blending triangles, in tile coefficients of the band.
pub const BLEND_CELL: f32 = 16.0;

/// The 32-bit integer hash used for blending corners ("lowbias32", C. Wellons 2018): part of the
/// model format, and cheap in a shader.
#[must_use]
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
#[must_use]
pub fn blend_corners(u: [f32; 2]) -> BlendCorners {
    const INV_SQRT3: f32 = 0.577_350_26;
    let ux = u[0] / BLEND_CELL;
    let uy = u[1] / BLEND_CELL;
    let sx = ux - uy * INV_SQRT3;
    let sy = uy * (2.0 * INV_SQRT3);
    let (bx, by) = (sx.floor(), sy.floor());
    let (fx, fy) = (sx - bx, sy - by);
    let (bx, by) = (bx as i64 as i32, by as i64 as i32);
    let z = 1.0 - fx - fy;
    let (ids, weights) = if z > 0.0 {
        (
            [[bx, by], [bx, by.wrapping_add(1)], [bx.wrapping_add(1), by]],
            [z, fy, fx],
        )
    } else {
        (
            [
                [bx.wrapping_add(1), by.wrapping_add(1)],
                [bx.wrapping_add(1), by],
                [bx, by.wrapping_add(1)],
            ],
            [-z, 1.0 - fy, 1.0 - fx],
        )
    };
    let ss = weights[0] * weights[0] + weights[1] * weights[1] + weights[2] * weights[2];
    BlendCorners {
        ids,
        weights,
        norm: 1.0 / ss.sqrt(),
    }
}

/// Tile offset of blending corner `id` for a band whose salt hashes to `key = hash32(salt)`, on a
/// tile of edge `n`: `h = hash32(id_x ^ hash32(id_y ^ key))`, offset `(h mod n, (h >> 16) mod n)`.
#[must_use]
pub fn corner_offset(id: [i32; 2], key: u32, n: u32) -> [u32; 2] {
    let h = hash32(id[0] as u32 ^ hash32(id[1] as u32 ^ key));
    [h % n, (h >> 16) % n]
}

/// One band of 2D wavelet noise with tiling and blending: three tile lookups at the corners'
/// offsets, blended so that the variance is kept; 27 taps.
///
/// `v = u + φ` are the band coordinates plus the sampling phase (the corners were found for `u`),
/// `offset` the band's own integer tile offset, `key = hash32(salt)` of the band.
///
/// # Panics
/// If `tile` is not a 2D tile.
#[must_use]
pub fn band_2d_blended(
    tile: &Tile,
    corners: &BlendCorners,
    v: [f32; 2],
    offset: [u32; 2],
    key: u32,
) -> f32 {
    assert_eq!(tile.dims(), 2, "band_2d_blended needs a 2D tile");
    let n = tile.size();
    let (cx, cy) = (cell(v[0], n), cell(v[1], n));
    blended_taps(tile.data(), n, corners, &cx, &cy, offset, key)
}

/// [`band_2d_blended`] at precomputed cells.
#[inline]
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
        let o = [(offset[0] + h[0]) % n, (offset[1] + h[1]) % n];
        sum += w * taps_2d(data, n, cx, cy, o);
    }
    sum * corners.norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::wavelet::spline_weights;

    const TEST_SEED: u64 = 0x5EED;

    /// Direct summation exactly as in Cook & DeRose's `WNoise`, for comparison.
    fn reference_2d(tile: &Tile, p: [f32; 2]) -> f32 {
        let n = tile.size() as i64;
        let mut result = 0.0f64;
        let mid = [(p[0] - 0.5).ceil() as i64, (p[1] - 0.5).ceil() as i64];
        let w = [spline_weights(p[0]), spline_weights(p[1])];
        for fy in -1..=1i64 {
            for fx in -1..=1i64 {
                let cx = (mid[0] + fx).rem_euclid(n);
                let cy = (mid[1] + fy).rem_euclid(n);
                let weight = w[0][(fx + 1) as usize] * w[1][(fy + 1) as usize];
                result += f64::from(weight) * f64::from(tile.data()[(cy * n + cx) as usize]);
            }
        }
        result as f32
    }

    #[test]
    fn band_matches_direct_summation() {
        let tile = Tile::new_2d(TEST_SEED, 32);
        for i in 0..500 {
            let p = [i as f32 * 0.377 - 40.0, i as f32 * -0.191 + 7.5];
            let a = band_2d(&tile, p);
            let b = reference_2d(&tile, p);
            assert!((a - b).abs() < 1e-5, "at {p:?}: {a} vs {b}");
        }
    }

    #[test]
    fn band_is_periodic_in_the_tile() {
        let tile = Tile::new_2d(TEST_SEED, 32);
        for i in 0..100 {
            let p = [i as f32 * 0.61, i as f32 * 0.23];
            let a = band_2d(&tile, p);
            let b = band_2d(&tile, [p[0] + 32.0, p[1] - 64.0]);
            assert!((a - b).abs() < 1e-5, "period broken at {p:?}");
        }
    }

    #[test]
    fn blended_band_is_continuous_and_keeps_variance() {
        let tile = Tile::new_2d(TEST_SEED, 64);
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
    fn band_3d_is_continuous() {
        let tile = Tile::new_3d(TEST_SEED, 16);
        let mut prev = band_3d(&tile, [0.0, 0.3, 0.7]);
        for i in 1..2000 {
            let x = i as f32 * 0.001;
            let v = band_3d(&tile, [x, 0.3, 0.7]);
            assert!((v - prev).abs() < 0.02, "jump at x = {x}: {prev} → {v}");
            prev = v;
        }
    }
}
