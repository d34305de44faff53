//! The batches of [`Texture::eval_many`]: eight points at a time in lanes (docs/PERFORMANCE.md,
//! "The point path in lanes").
//!
//! [`Texture::eval`] of one point is a chain of small steps per band: two cells, the blending
//! triangle, three corner hashes per channel and 27 tile reads. Here eight points take each step
//! together, one lane per point, so that the arithmetic runs in vectors and the tile reads are
//! gathers. Every lane performs [`Texture::eval`]'s operations in its order (with the same helper
//! functions where there are any), so each value is `eval`'s, bit for bit (test
//! `eval_many_is_eval_at_each_point_in_order`). Batches that the lanes do not cover (tiles whose
//! edge is not a power of two, NaN coordinates) are evaluated point by point.

use super::{Texture, limit_coordinate};
use crate::noise::{
    SAMPLE_PHASE, Split2, Tiling, cell_position_exact, corner_offset, spline_weights, split_2d,
};

/// Points per batch of lanes.
const POINTS: usize = 8;

/// One `f32` per point of a batch.
type Lanes = [f32; POINTS];

/// One `i32` per point of a batch.
type Ints = [i32; POINTS];

/// Reads `data[idx[l]]` for each lane: the one memory access of the lanes that is not contiguous.
/// Every level reads the same values, by its own instructions.
pub(super) trait TileGather: Copy {
    fn gather(self, data: &[f32], idx: Ints) -> Lanes;
}

/// [`TileGather`] by indexing, for every target (the baseline build).
#[derive(Clone, Copy)]
pub(super) struct Portable;

impl TileGather for Portable {
    #[inline(always)]
    fn gather(self, data: &[f32], idx: Ints) -> Lanes {
        std::array::from_fn(|l| data[idx[l] as usize])
    }
}

/// [`TileGather`] by AVX2's gather; a value exists only where the processor has AVX2.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(super) struct Avx2(());

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    /// Only code compiled for AVX2 can call this without `unsafe`: an `Avx2` is a proof that the
    /// processor runs AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) fn here() -> Self {
        Self(())
    }
}

#[cfg(target_arch = "x86_64")]
impl TileGather for Avx2 {
    #[inline(always)]
    #[allow(
        unsafe_code,
        reason = "a call of AVX2 code, proved safe by the `Avx2` value"
    )]
    fn gather(self, data: &[f32], idx: Ints) -> Lanes {
        // SAFETY: `self` exists, so the processor has AVX2 (`Avx2::here`), all `gather_avx2`
        // needs.
        unsafe { gather_avx2(data, idx) }
    }
}

/// [`Avx2::gather`]: one gather instruction, once every index is known to lie inside `data`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
#[allow(unsafe_code, reason = "the gather reads through a pointer")]
fn gather_avx2(data: &[f32], idx: Ints) -> Lanes {
    use std::arch::x86_64::{__m256i, _mm256_i32gather_ps};
    // Below 2^31, so that `(i as u32) < len` holds for no negative `i` (a 2D tile has at most
    // `MAX_TILE_SIZE_2D`² = 2^22 entries).
    let len = data.len().min(i32::MAX as usize) as u32;
    let inside = idx.iter().fold(true, |ok, &i| ok & ((i as u32) < len));
    if !inside {
        // Indexing's panic, as the baseline gives.
        return Portable.gather(data, idx);
    }
    let offsets: __m256i = bytemuck::cast(idx);
    // SAFETY: every lane's index is non-negative and below `data.len()` (checked just now), so
    // each of the eight reads of 4 bytes at `data + 4·index` lies inside `data`.
    bytemuck::cast(unsafe { _mm256_i32gather_ps::<4>(data.as_ptr(), offsets) })
}

/// Eight [`crate::noise::Cell`]s: `mid` and the B-spline weights.
type Cells = (Ints, [Lanes; 3]);

/// The cells of eight coordinates below [`crate::noise::EXACT_LIMIT`], as [`crate::noise::cell`].
#[inline(always)]
fn cells(v: Lanes) -> Cells {
    let mut mid = [0; POINTS];
    let mut w = [[0.0; POINTS]; 3];
    for l in 0..POINTS {
        let (m, t) = cell_position_exact(v[l]);
        mid[l] = m as i32;
        let s = spline_weights(t);
        for k in 0..3 {
            w[k][l] = s[k];
        }
    }
    (mid, w)
}

/// `crate::noise::taps_2d` in lanes, for a tile of edge `n` (a power of two) and per-lane offsets.
#[inline(always)]
fn taps<G: TileGather>(
    gather: G,
    (data, n): (&[f32], i32),
    (x, y): (&Cells, &Cells),
    offset: [Ints; 2],
) -> Lanes {
    let mask = n - 1;
    let wrap = |c: &Cells, o: &Ints, k: i32| -> Ints {
        std::array::from_fn(|l| (c.0[l] + o[l] + k) & mask)
    };
    let ix = [
        wrap(x, &offset[0], -1),
        wrap(x, &offset[0], 0),
        wrap(x, &offset[0], 1),
    ];
    let mut sum = [0.0; POINTS];
    for (r, wy) in y.1.iter().enumerate() {
        let row = wrap(y, &offset[1], r as i32 - 1);
        let at = |k: usize| -> Lanes {
            gather.gather(data, std::array::from_fn(|l| row[l] * n + ix[k][l]))
        };
        let (a, b, c) = (at(0), at(1), at(2));
        let wx = &x.1;
        for l in 0..POINTS {
            sum[l] += wy[l] * (wx[0][l] * a[l] + wx[1][l] * b[l] + wx[2][l] * c[l]);
        }
    }
    sum
}

impl Texture {
    /// [`Self::eval`] of each point of `points` into `out`: eight points at a time in lanes
    /// where they apply, the others point by point. Inlined into each level's copy (raster.rs,
    /// `eval_batch_at`).
    #[inline(always)]
    pub(super) fn eval_batch<G: TileGather>(
        &self,
        points: &[[f64; 2]],
        out: &mut [[f32; 3]],
        gather: G,
    ) {
        // Only for whole groups: `eval` of one point skips it.
        let tiles_fit = points.len() >= POINTS
            && (0..self.bands)
                .all(|i| !self.active[i] || self.band_tile(i).size().is_power_of_two());
        let mut ps = points.chunks_exact(POINTS);
        let mut os = out.chunks_exact_mut(POINTS);
        for (p, o) in (&mut ps).zip(&mut os) {
            let p: [[f64; 2]; POINTS] = std::array::from_fn(|l| p[l].map(limit_coordinate));
            if tiles_fit && p.iter().flatten().all(|v| !v.is_nan()) {
                let mut z = self.eval_lanes(&p, gather);
                for (z, p) in z.iter_mut().zip(&p) {
                    self.add_structure(*p, 0.0, &mut z[..3]);
                }
                self.finish_row(&z, o);
            } else {
                for (p, o) in p.iter().zip(o) {
                    *o = self.eval_filtered(*p, 0.0);
                }
            }
        }
        for (p, o) in ps.remainder().iter().zip(os.into_remainder()) {
            *o = self.eval_filtered(*p, 0.0);
        }
    }

    /// The channel sums of [`Self::eval_filtered`] (footprint 0) at eight points (none NaN),
    /// on tiles whose edges are powers of two.
    #[inline(always)]
    fn eval_lanes<G: TileGather>(&self, p: &[[f64; 2]; POINTS], gather: G) -> [[f32; 4]; POINTS] {
        let mut z = [[0.0f32; POINTS]; 3];
        let mut s = f64::from(self.model.noise.density());
        for i in 0..self.bands {
            // Footprint 0 fades no band: `eval_filtered`'s `fade · g` is `1 · g = g`, exactly.
            if self.active[i] {
                let noise = self.band_noise_lanes(i, p, s, gather);
                for (c, ch) in self.channels.iter().enumerate() {
                    if let Some(&g) = ch.gains.get(i) {
                        for l in 0..POINTS {
                            z[c][l] += g * noise[c][l];
                        }
                    }
                }
            }
            s *= 0.5;
        }
        std::array::from_fn(|l| [z[0][l], z[1][l], z[2][l], 0.0])
    }

    /// [`Self::band_noise`] of an active band `i` in lanes.
    #[inline(always)]
    fn band_noise_lanes<G: TileGather>(
        &self,
        i: usize,
        p: &[[f64; 2]; POINTS],
        s: f64,
        gather: G,
    ) -> [Lanes; 3] {
        let mut out = [[0.0f32; POINTS]; 3];
        let tile = self.band_tile(i);
        let (n, data) = (tile.size() as i32, tile.data());
        let mask = n - 1;
        // The split of `Self::band_noise`, lane by lane (it is `f64` work, once per band).
        let split: [Split2; POINTS] =
            std::array::from_fn(|l| split_2d([(p[l][0] - 0.5) * s, (p[l][1] - 0.5) * s]));
        let v: [[f32; 2]; POINTS] = std::array::from_fn(|l| split[l].tile(n as u32));
        let cx = cells(std::array::from_fn(|l| v[l][0] + SAMPLE_PHASE));
        let cy = cells(std::array::from_fn(|l| v[l][1] + SAMPLE_PHASE));
        let tile = (data, n);
        match self.model.tiling {
            Tiling::Periodic => {
                for (c, ch) in self.channels.iter().enumerate() {
                    if let Some(&o) = ch.off.get(i) {
                        let o = o.map(|o| [o as i32; POINTS]);
                        out[c] = taps(gather, tile, (&cx, &cy), o);
                    }
                }
            }
            Tiling::Blend => {
                let (ids, weights, norm) = corners(&split);
                for (c, ch) in self.channels.iter().enumerate() {
                    let Some(&o) = ch.off.get(i) else {
                        continue;
                    };
                    let key = ch.key[i];
                    let mut sum = [0.0f32; POINTS];
                    for (id, w) in ids.iter().zip(&weights) {
                        // The wrap of `blended_taps`.
                        let off: [Ints; 2] = {
                            let mut off = [[0; POINTS]; 2];
                            for l in 0..POINTS {
                                let h = corner_offset([id[0][l], id[1][l]], key, n as u32);
                                off[0][l] = (o[0] as i32 + h[0] as i32) & mask;
                                off[1][l] = (o[1] as i32 + h[1] as i32) & mask;
                            }
                            off
                        };
                        let t = taps(gather, tile, (&cx, &cy), off);
                        // A corner of weight 0, which `blended_taps` skips, adds 0 (the taps are
                        // finite): the same sum.
                        for l in 0..POINTS {
                            sum[l] += w[l] * t[l];
                        }
                    }
                    for l in 0..POINTS {
                        out[c][l] = sum[l] * norm[l];
                    }
                }
            }
        }
        out
    }
}

/// [`Split2::corners`] of each lane: the corners' ids (`[corner][axis]`), weights and norm.
#[inline(always)]
fn corners(split: &[Split2; POINTS]) -> ([[Ints; 2]; 3], [Lanes; 3], Lanes) {
    let mut ids = [[[0; POINTS]; 2]; 3];
    let mut weights = [[0.0; POINTS]; 3];
    let mut norm = [0.0; POINTS];
    for l in 0..POINTS {
        let k = split[l].corners();
        for j in 0..3 {
            ids[j][0][l] = k.ids[j][0];
            ids[j][1][l] = k.ids[j][1];
            weights[j][l] = k.weights[j];
        }
        norm[l] = k.norm;
    }
    (ids, weights, norm)
}
