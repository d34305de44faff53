//! Evaluation of one noise band: the periodic quadratic B-spline over a tile (docs/METHOD.md §1.3).

use super::spline::{Cell, cell};
use super::wavelet::{Dims, Tile};

/// Fractional phase at which band 0 samples its tile at pixel centres (docs/METHOD.md §3.3).
///
/// The variance of band-limited wavelet noise sampled on a grid depends on the grid's phase (≈ 0.363
/// at integer positions, ≈ 0.171 at half-integers, 0.269 on average for n = 128). Band `i` at
/// exemplar position `x` reads its tile at `q = (x − 0.5)·2^-i + o_i + SAMPLE_PHASE` with an integer
/// offset `o_i`, so pixel centres of a scale-1 render put band 0 exactly at this phase, where the
/// sampled B-spline kernel equals the continuous one and the grid variance equals the mean variance
/// σ_N² the weights are computed with, for any tile: `t(1 − t) = 1/√30` at `t = 1/2 − φ`, so
/// `φ = √(1/4 − 1/√30) = 0.259665…` (rounded to 0.2597 in the model format). Coarser bands sample
/// `2^i` phases per coefficient and average out.
pub const SAMPLE_PHASE: f32 = 0.2597;

/// `x mod n` (Euclidean, `n ≥ 1`), with a mask instead of a division when `n` is a power of two, as
/// the default tile edges are: a division costs tens of cycles and the point evaluation does
/// hundreds of them per sample.
#[inline]
pub(crate) fn wrap_i64(x: i64, n: i64) -> i64 {
    if n & (n - 1) == 0 {
        x & (n - 1)
    } else {
        x.rem_euclid(n)
    }
}

/// `x mod n` (`n ≥ 1`), as [`wrap_i64`].
#[inline]
pub(crate) fn wrap_u32(x: u32, n: u32) -> u32 {
    if n & (n - 1) == 0 { x & (n - 1) } else { x % n }
}

/// Tile indices `(mid + offset + f) mod n` for `f = −1, 0, 1`.
#[inline]
pub(crate) fn wrap3(c: &Cell, offset: u32, n: u32) -> [usize; 3] {
    let n = i64::from(n);
    if n & (n - 1) == 0 {
        // A power of two (the default tile edges): three masks, no branch.
        let m = c.mid + i64::from(offset);
        return [m - 1, m, m + 1].map(|v| (v & (n - 1)) as usize);
    }
    let m = wrap_i64(c.mid + i64::from(offset), n);
    let below = if m == 0 { n - 1 } else { m - 1 };
    let above = if m + 1 == n { 0 } else { m + 1 };
    [below as usize, m as usize, above as usize]
}

/// One band of 2D wavelet noise at cells `x`, `y` with integer tile offsets `offset`: 9 taps.
#[inline(always)]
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

/// [`taps_2d`] with its gradient: `[N, ∂N/∂v_x, ∂N/∂v_y]` for the weights' slopes `dx`, `dy`
/// ([`super::cell_with_slopes`]). `N` is [`taps_2d`]'s value, bit for bit.
#[inline]
pub(crate) fn taps_2d_gradient(
    data: &[f32],
    n: u32,
    x: (&Cell, &[f32; 3]),
    y: (&Cell, &[f32; 3]),
    offset: [u32; 2],
) -> [f32; 3] {
    let ((x, dx), (y, dy)) = (x, y);
    let ix = wrap3(x, offset[0], n);
    let iy = wrap3(y, offset[1], n);
    let n = n as usize;
    let [mut sum, mut gx, mut gy] = [0.0f32; 3];
    for ((&r, &wy), &dwy) in iy.iter().zip(&y.w).zip(dy) {
        let row = &data[r * n..r * n + n];
        let h = x.w[0] * row[ix[0]] + x.w[1] * row[ix[1]] + x.w[2] * row[ix[2]];
        let dh = dx[0] * row[ix[0]] + dx[1] * row[ix[1]] + dx[2] * row[ix[2]];
        sum += wy * h;
        gx += wy * dh;
        gy += dwy * h;
    }
    [sum, gx, gy]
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

/// The phase gain of a 3D band at cells `c` (docs/METHOD.md §10.2): `1/sqrt(v)`, `v` the variance at
/// these sampling phases over σ_N², from the tile's [`Tile::phase_coefficients`] `k` (as `f32`):
/// `v = ((k0 + k1 u_x) + (k2 + k3 u_x) u_y) + ((k4 + k5 u_x) + (k6 + k7 u_x) u_y) u_z` with
/// `u_a = 4 w_0 w_2` of axis `a`'s weights.
#[inline]
pub(crate) fn phase_gain_3d(k: &[f32; 8], c: &[Cell; 3]) -> f32 {
    let u = c.map(|c| 4.0 * c.w[0] * c.w[2]);
    let v = ((k[0] + k[1] * u[0]) + (k[2] + k[3] * u[0]) * u[1])
        + ((k[4] + k[5] * u[0]) + (k[6] + k[7] * u[0]) * u[1]) * u[2];
    1.0 / v.sqrt()
}

/// One band of 2D wavelet noise at `p` (tile coefficient units): 9 taps.
///
/// `N(p) = Σ_{i,j ∈ -1..=1} w_i(p_x) w_j(p_y) c[mid_x + i, mid_y + j]`, periodic in the tile.
///
/// A 3D tile is read as its first plane (`z = 0`).
#[must_use]
pub fn band_2d(tile: &Tile, p: [f32; 2]) -> f32 {
    let n = tile.size();
    taps_2d(tile.data(), n, &cell(p[0], n), &cell(p[1], n), [0, 0])
}

/// One band of 3D wavelet noise at `p` (tile coefficient units): 27 taps.
///
/// A 2D tile is read as a solid tile constant along `z`.
#[must_use]
pub fn band_3d(tile: &Tile, p: [f32; 3]) -> f32 {
    let n = tile.size();
    match tile.dims() {
        Dims::Three => taps_3d(tile.data(), n, &p.map(|v| cell(v, n)), [0, 0, 0]),
        Dims::Two => taps_2d(tile.data(), n, &cell(p[0], n), &cell(p[1], n), [0, 0]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::NoiseKind;

    const TEST_SEED: u64 = 0x5EED;

    /// Direct summation exactly as in Cook & DeRose's `WNoise`, for comparison.
    fn reference_2d(tile: &Tile, p: [f32; 2]) -> f32 {
        let n = tile.size() as i64;
        let mut result = 0.0f64;
        // B(s) of the quadratic B-spline, summed over every coefficient within its support.
        let b = crate::noise::spline::b_spline;
        let (x, y) = (f64::from(p[0]), f64::from(p[1]));
        for cy in (y.floor() as i64 - 2)..=(y.floor() as i64 + 2) {
            for cx in (x.floor() as i64 - 2)..=(x.floor() as i64 + 2) {
                let c = tile.data()[(cy.rem_euclid(n) * n + cx.rem_euclid(n)) as usize];
                result += b(x - cx as f64) * b(y - cy as f64) * f64::from(c);
            }
        }
        result as f32
    }

    #[test]
    fn band_matches_direct_summation() {
        let tile = Tile::new(TEST_SEED, 32, Dims::Two, NoiseKind::CookDeRose).expect("tile");
        for i in 0..500 {
            let p = [i as f32 * 0.377 - 40.0, i as f32 * -0.191 + 7.5];
            let a = band_2d(&tile, p);
            let b = reference_2d(&tile, p);
            assert!((a - b).abs() < 1e-5, "at {p:?}: {a} vs {b}");
        }
    }

    #[test]
    fn band_is_periodic_in_the_tile() {
        let tile = Tile::new(TEST_SEED, 32, Dims::Two, NoiseKind::CookDeRose).expect("tile");
        for i in 0..100 {
            let p = [i as f32 * 0.61, i as f32 * 0.23];
            let a = band_2d(&tile, p);
            let b = band_2d(&tile, [p[0] + 32.0, p[1] - 64.0]);
            assert!((a - b).abs() < 1e-5, "period broken at {p:?}");
        }
    }

    #[test]
    fn band_3d_is_continuous() {
        let tile = Tile::new(TEST_SEED, 16, Dims::Three, NoiseKind::CookDeRose).expect("tile");
        let mut prev = band_3d(&tile, [0.0, 0.3, 0.7]);
        for i in 1..2000 {
            let x = i as f32 * 0.001;
            let v = band_3d(&tile, [x, 0.3, 0.7]);
            assert!((v - prev).abs() < 0.02, "jump at x = {x}: {prev} → {v}");
            prev = v;
        }
    }
}
