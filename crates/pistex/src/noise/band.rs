//! Evaluation of one noise band: the periodic quadratic B-spline over a tile (METHOD §1).

use super::wavelet::Tile;

/// Per-axis cell index and weights at coordinate `p` (in tile coefficients) of a tile of edge `n`.
///
/// `p` is first reduced modulo `n` (exact in floating point), so any finite coordinate, however
/// large or negative, addresses the same periodic noise.
#[inline]
fn axis(p: f32, n: u32) -> ([usize; 3], [f32; 3]) {
    let nf = n as f32;
    let q = p.rem_euclid(nf);
    let mid = (q - 0.5).ceil();
    let t = mid - (q - 0.5);
    let w0 = 0.5 * t * t;
    let w2 = 0.5 * (1.0 - t) * (1.0 - t);
    let m = mid as i64;
    let n = i64::from(n);
    let idx = [
        (m - 1).rem_euclid(n) as usize,
        m.rem_euclid(n) as usize,
        (m + 1).rem_euclid(n) as usize,
    ];
    (idx, [w0, 1.0 - w0 - w2, w2])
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
    let data = tile.data();
    let (ix, wx) = axis(p[0], n);
    let (iy, wy) = axis(p[1], n);
    let n = n as usize;
    let mut sum = 0.0;
    for (&y, &wyv) in iy.iter().zip(&wy) {
        let row = &data[y * n..y * n + n];
        let s = wx[0] * row[ix[0]] + wx[1] * row[ix[1]] + wx[2] * row[ix[2]];
        sum += wyv * s;
    }
    sum
}

/// One band of 3D wavelet noise at `p` (tile coefficient units): 27 taps.
///
/// # Panics
/// If `tile` is not a 3D tile.
#[must_use]
pub fn band_3d(tile: &Tile, p: [f32; 3]) -> f32 {
    assert_eq!(tile.dims(), 3, "band_3d needs a 3D tile");
    let n = tile.size();
    let data = tile.data();
    let (ix, wx) = axis(p[0], n);
    let (iy, wy) = axis(p[1], n);
    let (iz, wz) = axis(p[2], n);
    let n = n as usize;
    let mut sum = 0.0;
    for (&z, &wzv) in iz.iter().zip(&wz) {
        let mut plane = 0.0;
        for (&y, &wyv) in iy.iter().zip(&wy) {
            let row = &data[(z * n + y) * n..(z * n + y) * n + n];
            let s = wx[0] * row[ix[0]] + wx[1] * row[ix[1]] + wx[2] * row[ix[2]];
            plane += wyv * s;
        }
        sum += wzv * plane;
    }
    sum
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
