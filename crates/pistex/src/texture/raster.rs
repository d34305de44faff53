//! The raster fast path: whole rows of a [`Frame`], the common case of rendering.
//!
//! A point evaluation recomputes everything per pixel. On a grid most of it is shared:
//!
//! - the quadratic B-spline weights are separable: the `x` weights of a band depend only on the
//!   column, the `y` weights only on the row, and both are the same for every channel and every
//!   blending corner (their offsets are integers; FORMAT.md §4);
//! - for one row, band, channel and tile offset, the three (3D: nine) tile rows are combined into one
//!   filtered row once, so that each pixel costs 3 taps instead of 9 (3D: 27);
//! - with blending, the row crosses the triangle lattice in runs of pixels that share their three
//!   corners, so corner offsets are hashed once per run rather than once per pixel.
//!
//! The result equals [`Texture::eval`] up to the order of the floating-point additions (test
//! `raster_matches_point_evaluation`: within 1e-5).

#[cfg(target_arch = "x86_64")]
use super::points::Avx2;
use super::points::Portable;
use super::{Frame, Texture};
use crate::noise::{
    BLEND_CELL, Cell, SAMPLE_PHASE, Tiling, blend_corners_3d, blended_band_3d, cell, corner_offset,
    lattice_2d, lattice_3d, limit_coordinate, phase_gain_3d, skew_x, skew_y, split_axis_3d,
    split_x, split_y, wrap_i64, wrap_u32, wrap3,
};
use crate::simd::Level;
use wide::f32x4;

/// One column of one band: where its `x` falls on the tile grid.
#[derive(Clone, Copy, Debug)]
struct Column {
    /// The cell of the column's tile coordinate (weights, and `mid` unwrapped continuously along
    /// the row: the super-cells' whole multiples of the tile edge added, docs/METHOD.md §20).
    cell: Cell,
    /// `mid mod n`.
    idx: u32,
    /// The local part of the split band coordinate ([`split_x`]; 3D: [`split_axis_3d`]), before
    /// the sampling phase: what the blending lattice sees.
    u: f32,
    /// The split's step count.
    m: i64,
}

/// Per-band tables of one frame.
#[derive(Debug)]
struct Band {
    index: usize,
    scale: f64,
    cols: Vec<Column>,
    /// Per column, `u / BLEND_CELL`: the blending lattice coordinate before the skew (contiguous,
    /// so that [`lattice_row`] loads it in vectors).
    a: Vec<f32>,
    /// Per column, its lattice `x` shift relative to the first column's (2D).
    lat: Vec<i32>,
    /// The first column's step count (2D).
    m0: i64,
    /// The columns' B-spline weights, one plane per tap (the columns' `cell.w`), followed by
    /// `LANES − 1` zeros: loaded `LANES` columns at a time by [`Run::add_spans`].
    w: [Vec<f32>; 3],
    /// Cell of the frame's depth (3D only).
    z: Option<Cell>,
    /// The local part of the frame's depth in band coordinates, before the sampling phase (3D
    /// only).
    uz: f32,
    /// The depth's tile coordinate (3D only).
    tz: f32,
    /// The depth split's step count (3D only).
    mz: i64,
}

/// One channel of one band: `(gain, 2D offset, key, 3D offset)`; gain 0 where the channel has no
/// such band.
type Chan = (f32, [u32; 2], u32, [u32; 3]);

/// What every row of one [`Texture::raster`] call shares.
struct Rows<'a> {
    frame: &'a Frame,
    first_row: u32,
    plan: &'a [Band],
    chans: &'a [[Chan; 3]],
    /// The instruction-set level of the rows (an available one).
    level: Level,
}

/// Per-thread working memory.
#[derive(Default)]
struct Scratch {
    z: Vec<[f32; 4]>,
    /// Filtered tile rows, interleaved by channel.
    filtered: Vec<[f32; 4]>,
    /// The filtered rows of the last three blending corners, by corner index mod 3.
    corners: [CornerRow; 3],
    k: Vec<i32>,
    fx: Vec<f32>,
    norm: Vec<f32>,
    runs: Vec<(i32, usize, usize)>,
}

/// The filtered tile rows of one blending corner over the pixels it covers.
struct CornerRow {
    /// Corner index along the row (`i32::MIN`: empty).
    a: i32,
    layout: Layout,
    rows: Vec<[f32; 4]>,
}

impl Default for CornerRow {
    fn default() -> Self {
        Self {
            a: i32::MIN,
            layout: Layout::Full,
            rows: Vec::new(),
        }
    }
}

/// How a pixel finds its taps in a filtered row: `Window(m0)` holds the columns from `m0 − 1` on,
/// `Full` the whole tile row (rotated by the offset) plus two wrapped entries.
#[derive(Clone, Copy)]
enum Layout {
    Window(i64),
    Full,
}

impl Layout {
    /// The layout for columns `cols` on a tile of edge `n`, and the filtered row's length and its
    /// first tile column (before adding the offset).
    #[inline(always)]
    fn of(cols: &[Column], n: u32) -> (Self, usize, i64) {
        let first = cols[0].cell.mid;
        let span = cols[cols.len() - 1].cell.mid - first;
        if span + 3 <= i64::from(n) {
            (Self::Window(first), span as usize + 3, first - 1)
        } else {
            (Self::Full, n as usize + 2, -1)
        }
    }

    #[inline(always)]
    fn at(self, col: &Column) -> usize {
        match self {
            Self::Window(first) => (col.cell.mid - first) as usize,
            Self::Full => col.idx as usize,
        }
    }
}

/// Writes component `c` of `out[..len]`: the tile rows `rows` combined with weights `w`, from tile
/// column `start` on, wrapping around the tile. Not inlined: as a function of its own it compiles
/// to fewer instructions than inside a row (callgrind), and no level vectorises its strided stores.
#[inline(never)]
fn fill<const R: usize>(
    out: &mut [[f32; 4]],
    c: usize,
    rows: [&[f32]; R],
    w: [f32; R],
    start: i64,
) {
    let n = rows[0].len();
    let len = out.len();
    let count = len.min(n);
    let mut m = wrap_i64(start, n as i64) as usize;
    let mut at = 0;
    while at < count {
        let seg = (n - m).min(count - at);
        let segs: [&[f32]; R] = std::array::from_fn(|r| &rows[r][m..m + seg]);
        let dst = &mut out[at..at + seg];
        for (jj, o) in dst.iter_mut().enumerate() {
            let mut acc = 0.0;
            for r in 0..R {
                acc += w[r] * segs[r][jj];
            }
            o[c] = acc;
        }
        at += seg;
        m = 0;
    }
    for j in count..len {
        out[j][c] = out[j - n][c];
    }
}

/// Adds `g_c · weight(k) · taps_c` to `z` for the columns `cols` (`z` and `cols` aligned), for the
/// first `NC` channels.
#[inline(always)]
fn accumulate<const NC: usize>(
    cols: &[Column],
    layout: Layout,
    filtered: &[[f32; 4]],
    g: [f32; 4],
    z: &mut [[f32; 4]],
    weight: impl Fn(usize) -> f32,
) {
    let g = f32x4::from(g);
    for (k, (col, zx)) in cols.iter().zip(z.iter_mut()).enumerate() {
        let v = taps(&filtered[layout.at(col)..], &col.cell.w);
        *zx = (f32x4::from(*zx) + v * (g * weight(k))).to_array();
    }
}

/// The three horizontal taps of every channel at once: `Σ_k w_k · s[k]`.
#[inline(always)]
fn taps(s: &[[f32; 4]], w: &[f32; 3]) -> f32x4 {
    let s = &s[..3];
    f32x4::from(s[0]) * w[0] + f32x4::from(s[1]) * w[1] + f32x4::from(s[2]) * w[2]
}

/// `1.5 · 2^23`: adding it to an `f32` of magnitude below `2^22` leaves that number rounded to the
/// nearest integer in the sum's low mantissa bits.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// `floor(x)`, as an `f32` and as an `i32`, for `|x| < 2^22`, without a library call or a
/// saturating conversion (both of which keep a loop from vectorising): round to the nearest integer
/// by [`ROUND_MAGIC`], read the integer from the sum's bits, and step down where it rounded up.
#[inline(always)]
fn floor_small(x: f32) -> (f32, i32) {
    let r = x + ROUND_MAGIC;
    let nearest = r - ROUND_MAGIC;
    let up = nearest > x;
    let int = (r.to_bits() as i32).wrapping_sub(ROUND_MAGIC.to_bits() as i32);
    (nearest - f32::from(u8::from(up)), int - i32::from(up))
}

/// Where each pixel of a row (lattice row coordinate `ay`, fractional part `fy` of its skewed `y`)
/// falls on the blending lattice: its triangle index `k = 2·cell + upper` (`scratch.k`), the
/// fractional skewed `x` (`scratch.fx`), the weight norm `1/sqrt(Σ w²)` (`scratch.norm`), and the
/// runs of pixels that share a triangle (`scratch.runs`: `(k, first, end)`). Branch-free per pixel,
/// so that it vectorises.
#[inline(always)]
fn lattice_row(band: &Band, ay: f32, fy: f32, scratch: &mut Scratch) {
    let w = band.cols.len();
    let Scratch {
        k, fx, norm, runs, ..
    } = scratch;
    k.resize(w, 0);
    // `LANES − 1` entries beyond the row, read (and not used) by `Run::add_spans`.
    fx.resize(w + LANES - 1, 0.0);
    norm.resize(w + LANES - 1, 0.0);
    for ((((&a, &lat), k), fx), norm) in band
        .a
        .iter()
        .zip(&band.lat)
        .zip(k.iter_mut())
        .zip(fx.iter_mut())
        .zip(norm.iter_mut())
    {
        let sx = skew_x(a, ay);
        let (bx, ix) = floor_small(sx);
        let ix = ix.wrapping_add(lat);
        let f = sx - bx;
        let t = 1.0 - f - fy;
        let upper = t <= 0.0;
        let (b, c) = if upper { (1.0 - fy, 1.0 - f) } else { (fy, f) };
        *k = 2 * ix + i32::from(upper);
        *fx = f;
        *norm = 1.0 / (t * t + b * b + c * c).sqrt();
    }
    runs.clear();
    let mut start = 0;
    // Runs are long on coarse bands: skip 8 pixels at a time while their triangle does not change
    // (a branch-free comparison of the block, which vectorises).
    const BLOCK: usize = 8;
    let mut x = 1;
    while x < w {
        if x + BLOCK <= w {
            let same = k[x..x + BLOCK]
                .iter()
                .zip(&k[x - 1..x - 1 + BLOCK])
                .fold(true, |acc, (a, b)| acc & (a == b));
            if same {
                x += BLOCK;
                continue;
            }
        }
        let end = (x + BLOCK).min(w);
        while x < end {
            if k[x] != k[start] {
                runs.push((k[start], start, x));
                start = x;
            }
            x += 1;
        }
    }
    runs.push((k[start], start, w));
}

/// Pixels per vector of [`Run::add_spans`].
const LANES: usize = 8;

/// Bands with at most this many tile coefficients per pixel take [`Run::add_spans`]: their pixels
/// share tile columns in spans of two or more.
const SPAN_SCALE: f64 = 0.5;

/// The pixels of one run of a blended row (see [`Texture::row_blend`]): they share their three
/// blending corners. `fx`, `norm` and `w` go on for `LANES − 1` entries beyond the run.
struct Run<'a> {
    cols: &'a [Column],
    fx: &'a [f32],
    norm: &'a [f32],
    w: [&'a [f32]; 3],
    fy: f32,
    g: f32x4,
}

impl Run<'_> {
    /// [`Self::add`] for the upper (`upper`) or lower half of the cell.
    #[inline(always)]
    fn add_half(
        &self,
        upper: bool,
        rows: [&[[f32; 4]]; 3],
        at: impl Fn(&Column) -> [usize; 3],
        z: &mut [[f32; 4]],
    ) {
        if upper {
            self.add::<true>(rows, at, z);
        } else {
            self.add::<false>(rows, at, z);
        }
    }

    /// Adds the run's three corners to `z`: per pixel, the three taps of each corner's filtered row
    /// (found by `at`), weighted by the barycentric weights of the lower (`UPPER = false`) or
    /// upper half of the cell and normalised.
    #[inline(always)]
    fn add<const UPPER: bool>(
        &self,
        rows: [&[[f32; 4]]; 3],
        at: impl Fn(&Column) -> [usize; 3],
        z: &mut [[f32; 4]],
    ) {
        let fy = self.fy;
        for (((col, zx), &f), &norm) in self
            .cols
            .iter()
            .zip(z.iter_mut())
            .zip(self.fx)
            .zip(self.norm)
        {
            let wv = Self::corner_weights::<UPPER>(f, fy);
            let cw = col.cell.w;
            let [a0, a1, a2] = at(col);
            let v0 = taps(&rows[0][a0..], &cw);
            let v1 = taps(&rows[1][a1..], &cw);
            let v2 = taps(&rows[2][a2..], &cw);
            let v = v0 * wv[0] + v1 * wv[1] + v2 * wv[2];
            *zx = (f32x4::from(*zx) + v * (self.g * norm)).to_array();
        }
    }

    /// [`Self::add`] where every corner's filtered row is a window starting at tile column
    /// `first[c] − 1`, for a coarse band ([`SPAN_SCALE`]): the run is cut into spans of pixels
    /// with the same tile column, whose nine entries (three taps of three corners) are read once.
    /// A span of at least [`LANES`] pixels is computed `LANES` pixels at a time, one channel per
    /// vector; a shorter one pixel by pixel, the channels in lanes. Both with the operations of
    /// [`Self::add`] in its order: the same bits.
    // Not split into steps (a hot raster kernel, the inner loop of every coarse band): the span
    // search, the held entries and the two pixel paths share the loop's state, and helpers would
    // pass it as arguments to functions that must all inline for the lane loops to vectorise as
    // they do now; kept in one piece, where its operations can be checked against `Self::add`.
    #[inline(always)]
    fn add_spans<const NC: usize, const UPPER: bool>(
        &self,
        rows: [&[[f32; 4]]; 3],
        first: [i64; 3],
        z: &mut [[f32; 4]],
    ) {
        let len = self.cols.len();
        let g = self.g.to_array();
        let mut x = 0;
        while x < len {
            let m = self.cols[x].cell.mid;
            // Columns' `mid` never decreases along a row (the frame's scale is positive), so a
            // span of `LANES` columns ending at `m` is all `m`.
            let mut end = x + 1;
            while end + LANES <= len && self.cols[end + LANES - 1].cell.mid == m {
                end += LANES;
            }
            while end < len && self.cols[end].cell.mid == m {
                end += 1;
            }
            let ent: [[[f32; 4]; 3]; 3] = std::array::from_fn(|c| {
                let at = (m - first[c]) as usize;
                let r = &rows[c][at..at + 3];
                [r[0], r[1], r[2]]
            });
            if end - x < LANES {
                // `Self::add` of the span, every pixel's taps at the held entries.
                let held = [&ent[0][..], &ent[1][..], &ent[2][..]];
                self.from(x).add::<UPPER>(held, |_| [0; 3], &mut z[x..end]);
            } else {
                for at in (x..end).step_by(LANES) {
                    let w = self.w.map(|p| &p[at..at + LANES]);
                    let (f, norm) = (&self.fx[at..at + LANES], &self.norm[at..at + LANES]);
                    let mut out = [[0.0f32; LANES]; 3];
                    for (ch, out) in out.iter_mut().enumerate().take(NC) {
                        let e = ent.map(|taps| taps.map(|entry| entry[ch]));
                        // Plain lane loops: the compiler vectorises them for the level the
                        // caller was compiled for.
                        for (l, o) in out.iter_mut().enumerate() {
                            let wv = Self::corner_weights::<UPPER>(f[l], self.fy);
                            let h = |c: usize| {
                                e[c][0] * w[0][l] + e[c][1] * w[1][l] + e[c][2] * w[2][l]
                            };
                            let v = h(0) * wv[0] + h(1) * wv[1] + h(2) * wv[2];
                            *o = v * (g[ch] * norm[l]);
                        }
                    }
                    let take = (end - at).min(LANES);
                    if take == LANES {
                        // Four pixels at a time: the channels' lanes transposed into pixels.
                        for (q, zq) in z[at..at + LANES].chunks_exact_mut(4).enumerate() {
                            let lanes = |ch: usize| {
                                let mut v = [0.0; 4];
                                v.copy_from_slice(&out[ch][4 * q..4 * q + 4]);
                                f32x4::from(v)
                            };
                            let px = f32x4::transpose([lanes(0), lanes(1), lanes(2), f32x4::ZERO]);
                            for (zx, p) in zq.iter_mut().zip(px) {
                                *zx = (f32x4::from(*zx) + p).to_array();
                            }
                        }
                    } else {
                        for (l, zx) in z[at..at + take].iter_mut().enumerate() {
                            for ch in 0..NC {
                                zx[ch] += out[ch][l];
                            }
                        }
                    }
                }
            }
            x = end;
        }
    }

    /// The run's pixels from `x` on.
    #[inline(always)]
    fn from(&self, x: usize) -> Run<'_> {
        Run {
            cols: &self.cols[x..],
            fx: &self.fx[x..],
            norm: &self.norm[x..],
            w: self.w.map(|w| &w[x..]),
            fy: self.fy,
            g: self.g,
        }
    }

    /// The corners' barycentric weights of a pixel at fractional skewed `x` `f` (see [`Self::add`]).
    #[inline(always)]
    fn corner_weights<const UPPER: bool>(f: f32, fy: f32) -> [f32; 3] {
        let t = 1.0 - f - fy;
        if UPPER {
            [-t, 1.0 - fy, 1.0 - f]
        } else {
            [f, fy, t]
        }
    }
}

/// Copies of [`Texture::raster_row`] and [`Texture::eval_batch`] compiled with the target features
/// `$features` (named `$what` in their documentation), for [`Texture::raster_row_at`] and
/// [`Texture::eval_batch_at`].
macro_rules! featured {
    ($row:ident, $batch:ident, $features:literal, $what:literal, $gather:expr) => {
        #[doc = concat!("[`Self::raster_row`] compiled for ", $what, ".")]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $row<const NC: usize>(
            &self,
            rows: &Rows<'_>,
            scratch: &mut Scratch,
            r: usize,
            line: &mut [[f32; 3]],
        ) {
            self.raster_row::<NC>(rows, scratch, r, line);
        }

        #[doc = concat!("[`Self::eval_batch`] compiled for ", $what, ".")]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $batch(&self, points: &[[f64; 2]], out: &mut [[f32; 3]]) {
            self.eval_batch(points, out, $gather);
        }
    };
}

impl Texture {
    /// Per-band column tables for `frame` (2D, or 3D at the frame's depth).
    fn plan(&self, frame: &Frame) -> Vec<Band> {
        let xs: Vec<f64> = (0..frame.width)
            .map(|i| limit_coordinate(frame.origin[0] + (f64::from(i) + 0.5) / frame.scale))
            .collect();
        let mut bands = Vec::new();
        let mut s = f64::from(self.model.noise.density());
        let active = match frame.z {
            Some(_) => &self.solid().active,
            None => &self.active,
        };
        let split = |u: f64| match frame.z {
            Some(_) => split_axis_3d(u),
            None => split_x(u),
        };
        for i in 0..self.bands {
            if active.get(i).copied().unwrap_or(false) {
                let n = match frame.z {
                    Some(_) => self.model.tile_size_3d,
                    None => self.band_tile(i).size(),
                };
                let first = split((xs[0] - 0.5) * s);
                let whole0 = first.0.whole(n);
                let cols: Vec<Column> = xs
                    .iter()
                    .map(|&p| {
                        let (axis, m) = split((p - 0.5) * s);
                        let c = cell(axis.tile(n) + SAMPLE_PHASE, n);
                        let idx = wrap_i64(c.mid, i64::from(n)) as u32;
                        let mid = c.mid + (axis.whole(n) - whole0);
                        Column {
                            cell: Cell { mid, w: c.w },
                            idx,
                            u: axis.local,
                            m,
                        }
                    })
                    .collect();
                let a = cols.iter().map(|c| c.u / BLEND_CELL).collect();
                let g = crate::noise::SUPER_CELL;
                let lat = cols
                    .iter()
                    .map(|c| g.wrapping_mul(c.m.wrapping_sub(first.1)) as i32)
                    .collect();
                let w = std::array::from_fn(|k| {
                    let pad = std::iter::repeat_n(0.0, LANES - 1);
                    cols.iter().map(|c| c.cell.w[k]).chain(pad).collect()
                });
                let depth = frame
                    .z
                    .map(|z| split_axis_3d((limit_coordinate(z) - 0.5) * s));
                let (uz, tz, mz) = depth.map_or((0.0, 0.0, 0), |(a, m)| (a.local, a.tile(n), m));
                let z = frame.z.map(|_| cell(tz + SAMPLE_PHASE, n));
                bands.push(Band {
                    index: i,
                    scale: s,
                    cols,
                    a,
                    lat,
                    m0: first.1,
                    w,
                    z,
                    uz,
                    tz,
                    mz,
                });
            }
            s *= 0.5;
        }
        bands
    }

    /// The channels of band `i` (gain 0 where a channel has no such band).
    fn chans(&self, i: usize, solid: bool) -> [Chan; 3] {
        let sol = if solid { Some(self.solid()) } else { None };
        let mut out = [(0.0, [0; 2], 0, [0; 3]); 3];
        for (c, ch) in self.channels.iter().enumerate() {
            let g = match sol {
                Some(sol) => sol.gains[c].get(i),
                None => ch.gains.get(i),
            };
            if let Some(&g) = g {
                let o3 = sol.map_or([0; 3], |sol| sol.off[c][i]);
                out[c] = (g, ch.off[i], ch.key[i], o3);
            }
        }
        out
    }

    /// The raster path of [`Texture::render_rows`] (frames that pass [`Self::raster_fits`]).
    pub(super) fn render_rows_raster(&self, frame: &Frame, first_row: u32, out: &mut [[f32; 3]]) {
        self.render_rows_raster_at(crate::simd::level(), frame, first_row, out);
    }

    /// [`Self::render_rows_raster`] at instruction-set level `level` (or the best available below
    /// it).
    pub(super) fn render_rows_raster_at(
        &self,
        level: Level,
        frame: &Frame,
        first_row: u32,
        out: &mut [[f32; 3]],
    ) {
        let level = level.available_at_most();
        match self.channels.len() {
            1 => self.raster::<1>(level, frame, first_row, out),
            2 => self.raster::<2>(level, frame, first_row, out),
            _ => self.raster::<3>(level, frame, first_row, out),
        }
    }

    fn raster<const NC: usize>(
        &self,
        level: Level,
        frame: &Frame,
        first_row: u32,
        out: &mut [[f32; 3]],
    ) {
        let w = frame.width as usize;
        let plan = self.plan(frame);
        let solid = frame.z.is_some();
        let chans: Vec<[Chan; 3]> = plan.iter().map(|b| self.chans(b.index, solid)).collect();
        let rows = Rows {
            frame,
            first_row,
            plan: &plan,
            chans: &chans,
            level,
        };
        let row = |scratch: &mut Scratch, (r, line): (usize, &mut [[f32; 3]])| {
            self.raster_row_at::<NC>(&rows, scratch, r, line);
        };
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            out.par_chunks_mut(w)
                .enumerate()
                .for_each_init(Scratch::default, row);
        }
        #[cfg(not(feature = "rayon"))]
        {
            let mut scratch = Scratch::default();
            for item in out.chunks_mut(w).enumerate() {
                row(&mut scratch, item);
            }
        }
    }

    /// Row `r` of [`Rows`] at the level `rows.level`.
    #[allow(
        unsafe_code,
        reason = "calls of the rows compiled for AVX2 and AVX-512, once the processor has them"
    )]
    fn raster_row_at<const NC: usize>(
        &self,
        rows: &Rows<'_>,
        scratch: &mut Scratch,
        r: usize,
        line: &mut [[f32; 3]],
    ) {
        match rows.level {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 if Level::Avx512.is_available() => {
                // SAFETY: the processor has every feature `raster_row_avx512` is compiled for
                // (checked just now by `is_available`, which tests each of them).
                unsafe { self.raster_row_avx512::<NC>(rows, scratch, r, line) }
            }
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 | Level::Avx512 if Level::Avx2.is_available() => {
                // SAFETY: the processor has AVX2 and FMA, what `raster_row_avx2` is compiled for
                // (checked just now by `is_available`).
                unsafe { self.raster_row_avx2::<NC>(rows, scratch, r, line) }
            }
            _ => self.raster_row::<NC>(rows, scratch, r, line),
        }
    }

    featured!(
        raster_row_avx2,
        eval_batch_avx2,
        "avx2,fma",
        "AVX2 and FMA",
        Avx2::here()
    );
    featured!(
        raster_row_avx512,
        eval_batch_avx512,
        "avx512f,avx512vl,avx512bw,avx512dq,avx2,fma",
        "AVX-512",
        Avx2::here()
    );

    /// [`Self::eval_batch`] at `level` (an available one).
    #[allow(
        unsafe_code,
        reason = "calls of the batches compiled for AVX2 and AVX-512, once the processor has them"
    )]
    pub(super) fn eval_batch_at(&self, level: Level, points: &[[f64; 2]], out: &mut [[f32; 3]]) {
        match level {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 if Level::Avx512.is_available() => {
                // SAFETY: the processor has every feature `eval_batch_avx512` is compiled for
                // (checked just now by `is_available`, which tests each of them).
                unsafe { self.eval_batch_avx512(points, out) }
            }
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 | Level::Avx512 if Level::Avx2.is_available() => {
                // SAFETY: the processor has AVX2 and FMA, what `eval_batch_avx2` is compiled for
                // (checked just now by `is_available`).
                unsafe { self.eval_batch_avx2(points, out) }
            }
            _ => self.eval_batch(points, out, Portable),
        }
    }

    /// Row `r` of `rows` into `line`: every band's sums, then the finish. Inlined, with everything
    /// it calls on the 2D path, into each level's copy ([`Self::raster_row_at`]).
    #[inline(always)]
    fn raster_row<const NC: usize>(
        &self,
        rows: &Rows<'_>,
        scratch: &mut Scratch,
        r: usize,
        line: &mut [[f32; 3]],
    ) {
        let frame = rows.frame;
        let y = limit_coordinate(
            frame.origin[1] + (f64::from(rows.first_row) + r as f64 + 0.5) / frame.scale,
        );
        scratch.z.clear();
        scratch.z.resize(frame.width as usize, [0.0; 4]);
        for (band, chans) in rows.plan.iter().zip(rows.chans) {
            match (band.z, self.model.tiling) {
                (Some(_), _) if self.solid().tiling == Tiling::Blend => {
                    self.row_3d_blend::<NC>(band, y, chans, scratch);
                }
                (Some(cz), _) => self.row_3d::<NC>(band, cz, y, chans, scratch),
                (None, Tiling::Periodic) => self.row_periodic::<NC>(band, y, chans, scratch),
                (None, Tiling::Blend) => self.row_blend::<NC>(band, y, chans, scratch),
            }
        }
        if frame.z.is_none() && self.structure.is_some() {
            // The layer at each pixel centre, at `eval`'s coordinates (docs/METHOD.md §21.4).
            self.add_structure_row(frame, y, &mut scratch.z);
        }
        self.finish_row(&scratch.z, line);
    }

    /// One periodic 2D band over a whole row.
    #[inline(always)]
    fn row_periodic<const NC: usize>(
        &self,
        band: &Band,
        y: f64,
        chans: &[Chan; 3],
        scratch: &mut Scratch,
    ) {
        let tile = self.band_tile(band.index);
        let n = tile.size();
        let data = tile.data();
        let nu = n as usize;
        let cy = cell(split_y((y - 0.5) * band.scale).0.tile(n) + SAMPLE_PHASE, n);
        self.row_filtered::<NC, 3>(
            band,
            n,
            chans,
            scratch,
            |&(_, o, ..)| {
                let iy = wrap3(&cy, o[1], n);
                (iy.map(|r| &data[r * nu..r * nu + nu]), cy.w, o[0])
            },
            |_| 1.0,
        );
    }

    /// The part `row_periodic` and `row_3d` share: per channel, `rows_of` gives the `R` tile rows,
    /// their weights and the x offset; they are filtered into one row and tapped by every pixel,
    /// scaled by `gain` of the pixel's column.
    #[allow(
        clippy::too_many_arguments,
        reason = "one row's shared state, passed down once"
    )]
    #[inline(always)]
    fn row_filtered<'t, const NC: usize, const R: usize>(
        &self,
        band: &Band,
        n: u32,
        chans: &[Chan; 3],
        scratch: &mut Scratch,
        rows_of: impl Fn(&Chan) -> ([&'t [f32]; R], [f32; R], u32),
        gain: impl Fn(usize) -> f32,
    ) {
        let (layout, len, start) = Layout::of(&band.cols, n);
        scratch.filtered.clear();
        scratch.filtered.resize(len, [0.0; 4]);
        for (c, chan) in chans.iter().enumerate().take(NC) {
            if chan.0 != 0.0 {
                let (rows, w, ox) = rows_of(chan);
                fill(&mut scratch.filtered, c, rows, w, start + i64::from(ox));
            }
        }
        let g = [chans[0].0, chans[1].0, chans[2].0, 0.0];
        accumulate::<NC>(
            &band.cols,
            layout,
            &scratch.filtered,
            g,
            &mut scratch.z,
            gain,
        );
    }

    /// One band of the solid texture over a whole row of the slice at depth `cz`.
    fn row_3d<const NC: usize>(
        &self,
        band: &Band,
        cz: Cell,
        y: f64,
        chans: &[Chan; 3],
        scratch: &mut Scratch,
    ) {
        let solid = self.solid();
        let n = solid.tile.size();
        let data = solid.tile.data();
        let nu = n as usize;
        let cy = cell(
            split_axis_3d((y - 0.5) * band.scale).0.tile(n) + SAMPLE_PHASE,
            n,
        );
        let phase = solid.phase;
        self.row_filtered::<NC, 9>(
            band,
            n,
            chans,
            scratch,
            |&(.., o)| {
                let iy = wrap3(&cy, o[1], n);
                let iz = wrap3(&cz, o[2], n);
                let mut rows: [&[f32]; 9] = [&[]; 9];
                let mut w = [0.0f32; 9];
                for (a, (&zr, &wz)) in iz.iter().zip(&cz.w).enumerate() {
                    for (b, (&yr, &wy)) in iy.iter().zip(&cy.w).enumerate() {
                        let at = (zr * nu + yr) * nu;
                        rows[3 * a + b] = &data[at..at + nu];
                        w[3 * a + b] = wz * wy;
                    }
                }
                (rows, w, o[0])
            },
            |k| phase.map_or(1.0, |p| phase_gain_3d(&p, &[band.cols[k].cell, cy, cz])),
        );
    }

    /// One band of the blended solid texture over a whole row of its slice: per pixel, the four
    /// corners of its simplex, 27 taps each (as [`Texture::eval_3d`]).
    fn row_3d_blend<const NC: usize>(
        &self,
        band: &Band,
        y: f64,
        chans: &[Chan; 3],
        scratch: &mut Scratch,
    ) {
        let solid = self.solid();
        let n = solid.tile.size();
        let data = solid.tile.data();
        let (ay, my) = split_axis_3d((y - 0.5) * band.scale);
        let cy = cell(ay.tile(n) + SAMPLE_PHASE, n);
        // Each corner finds its own depth cell from `qz` (the band's `cz` is for unblended bands).
        let qz = band.tz + SAMPLE_PHASE;
        let phase = solid.phase.as_ref();
        for (col, zx) in band.cols.iter().zip(scratch.z.iter_mut()) {
            let mut corners = blend_corners_3d([col.u, ay.local, band.uz]);
            let shift = lattice_3d([col.m, my, band.mz]);
            for id in &mut corners.ids {
                for (v, d) in id.iter_mut().zip(shift) {
                    *v = v.wrapping_add(d);
                }
            }
            for (c, &(g, _, key, o)) in chans.iter().enumerate().take(NC) {
                if g != 0.0 {
                    let v = blended_band_3d(data, n, &corners, &col.cell, &cy, qz, o, key, phase);
                    zx[c] += g * v;
                }
            }
        }
    }

    /// One blended 2D band over a whole row. The row crosses the triangle lattice in runs of pixels
    /// with the same three corners; each corner's filtered tile row is built once for all the runs
    /// it covers, and each run adds its three corners in one pass.
    // Not split into steps (a hot raster kernel, once per band and row of the blended 2D render):
    // the corner slots, the scratch buffers borrowed apart and the dispatch to the specialised
    // `Run` kernels share the row's state; helpers would pass it through their arguments in the
    // render's innermost driver, at a cost to measure for no change in what it computes.
    #[inline(always)]
    fn row_blend<const NC: usize>(
        &self,
        band: &Band,
        y: f64,
        chans: &[Chan; 3],
        scratch: &mut Scratch,
    ) {
        let n = self.model.tile_size;
        let (ay, j) = split_y((y - 0.5) * band.scale);
        let cy = cell(ay.tile(n) + SAMPLE_PHASE, n);
        // The same arithmetic as `blend_corners`, split into its row and column parts, at the
        // split's local coordinates; the lattice shift of the first column and the row is added
        // to the corner ids, each column's own relative to it to its triangle index.
        let uy = ay.local;
        let base = lattice_2d(band.m0, j);
        let sy = skew_y(uy / BLEND_CELL);
        let by_f = sy.floor();
        let fy = sy - by_f;
        let by = (by_f as i64 as i32).wrapping_add(base[1]);
        lattice_row(band, uy / BLEND_CELL, fy, scratch);
        let Scratch {
            z,
            corners,
            fx,
            norm,
            runs,
            ..
        } = scratch;
        // Corner `a` covers the runs with k in a..=a+2: even a is the lower corner (a/2 + 1, by),
        // odd a the upper corner ((a + 1)/2, by + 1). Run k uses corners k, k − 1, k − 2.
        for slot in corners.iter_mut() {
            slot.a = i32::MIN;
        }
        let g = f32x4::from([chans[0].0, chans[1].0, chans[2].0, 0.0]);
        for (r, &(kr, ra, rb)) in runs.iter().enumerate() {
            for a in kr - 2..=kr {
                let slot = &mut corners[a.rem_euclid(3) as usize];
                if slot.a != a {
                    // Its pixels: from this run to the last run with k ≤ a + 2.
                    let mut last = r;
                    while last + 1 < runs.len() && runs[last + 1].0 <= a + 2 {
                        last += 1;
                    }
                    let id = [base[0], by];
                    self.corner_row::<NC>(band, &cy, id, a, ra, runs[last].2, chans, slot);
                }
            }
            let [c0, c1, c2] = [kr, kr - 1, kr - 2].map(|a| &corners[a.rem_euclid(3) as usize]);
            let upper = kr.rem_euclid(2) == 1;
            let rows = [&c0.rows[..], &c1.rows[..], &c2.rows[..]];
            let pad = rb + LANES - 1;
            let run = Run {
                cols: &band.cols[ra..rb],
                fx: &fx[ra..pad],
                norm: &norm[ra..pad],
                w: [0, 1, 2].map(|k| &band.w[k][ra..pad]),
                fy,
                g,
            };
            let z = &mut z[ra..rb];
            // Specialised for the common case (every corner a window) and for each half of the
            // cell, so that the pixel loop has no branch.
            match (c0.layout, c1.layout, c2.layout) {
                (Layout::Window(f0), Layout::Window(f1), Layout::Window(f2))
                    if band.scale <= SPAN_SCALE =>
                {
                    if upper {
                        run.add_spans::<NC, true>(rows, [f0, f1, f2], z);
                    } else {
                        run.add_spans::<NC, false>(rows, [f0, f1, f2], z);
                    }
                }
                (Layout::Window(f0), Layout::Window(f1), Layout::Window(f2)) => {
                    let at = |c: &Column| [f0, f1, f2].map(|f| (c.cell.mid - f) as usize);
                    run.add_half(upper, rows, at, z);
                }
                (l0, l1, l2) => {
                    let at = |c: &Column| [l0.at(c), l1.at(c), l2.at(c)];
                    run.add_half(upper, rows, at, z);
                }
            }
        }
    }

    /// Builds the filtered tile rows of blending corner `a` (see [`Self::row_blend`]) for the
    /// pixels `xa..xb`, every channel at its own offset.
    #[allow(
        clippy::too_many_arguments,
        reason = "one row's shared state, passed down once"
    )]
    #[inline(always)]
    fn corner_row<const NC: usize>(
        &self,
        band: &Band,
        cy: &Cell,
        [bx, by]: [i32; 2],
        a: i32,
        xa: usize,
        xb: usize,
        chans: &[Chan; 3],
        slot: &mut CornerRow,
    ) {
        let tile = self.band_tile(band.index);
        let n = tile.size();
        let data = tile.data();
        let nu = n as usize;
        let id = if a.rem_euclid(2) == 0 {
            [(a.div_euclid(2) + 1).wrapping_add(bx), by]
        } else {
            [(a + 1).div_euclid(2).wrapping_add(bx), by.wrapping_add(1)]
        };
        let (layout, len, first) = Layout::of(&band.cols[xa..xb], n);
        slot.a = a;
        slot.layout = layout;
        slot.rows.clear();
        slot.rows.resize(len, [0.0; 4]);
        for (c, &(g, o, key, _)) in chans.iter().enumerate().take(NC) {
            if g == 0.0 {
                continue;
            }
            let h = corner_offset(id, key, n);
            let off = [wrap_u32(o[0] + h[0], n), wrap_u32(o[1] + h[1], n)];
            let iy = wrap3(cy, off[1], n);
            let rows = iy.map(|r| &data[r * nu..r * nu + nu]);
            fill(&mut slot.rows, c, rows, cy.w, first + i64::from(off[0]));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Channel, FORMAT, Model, SolidOptions, Transfer};

    /// Far from the origin the raster keeps the precision it has near it (docs/METHOD.md §20): a
    /// zoomed-in row (eight pixels per exemplar pixel) changes as smoothly at 10⁹ and 10¹² as at
    /// 0 and has as many distinct values (`f32` coordinates would repeat values there), and the
    /// raster equals the point evaluation, in 2D and 3D, blended and periodic.
    #[test]
    fn far_origins_render_as_finely_as_the_origin() {
        let roughness = |t: &Texture, origin: [f64; 2], z: Option<f64>| {
            let frame = Frame::new(256, 4)
                .with_origin(origin)
                .with_scale(8.0)
                .with_z(z);
            let img = t.render(&frame).expect("render");
            let row = &img[..256];
            let mut distinct: Vec<u32> = row.iter().map(|p| p[0].to_bits()).collect();
            distinct.sort_unstable();
            distinct.dedup();
            let step = row
                .windows(2)
                .map(|w| (w[1][0] - w[0][0]).abs())
                .fold(0.0f32, f32::max);
            let points = t.clone();
            let mut want = vec![[0.0f32; 3]; img.len()];
            points.render_rows_pointwise(&frame, 0, &mut want);
            let diff = img
                .iter()
                .flatten()
                .zip(want.iter().flatten())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            (distinct.len(), step, diff)
        };
        // Without the clamps to the RGB and histogram ranges, which make pixels equal.
        let unclamped = |t: Texture| {
            let mut m = t.model().clone();
            m.rgb_range = None;
            for c in &mut m.channels {
                c.range = None;
            }
            Texture::from_model(m).expect("valid model")
        };
        for (what, t, z) in [
            ("blend", model(Tiling::Blend, None), None),
            ("periodic", model(Tiling::Periodic, None), None),
            (
                "3D",
                model(Tiling::Blend, Some(SolidOptions::DEFAULT)),
                Some(7.3),
            ),
        ] {
            let t = unclamped(t);
            let (_, near, _) = roughness(&t, [10.0, 20.0], z.map(|_| 7.3));
            for origin in [[1.0e9, -3.0e9], [1.0e12, 1.0e12], [-4.0e12, 2.5e11]] {
                let z = z.map(|v: f64| v + origin[0]);
                let (distinct, step, diff) = roughness(&t, origin, z);
                // In `f32` coordinates a row at 10⁹ has a value per 64 exemplar pixels, one at
                // 10¹² a single value.
                assert!(
                    distinct > 250,
                    "{what} at {origin:?}: {distinct} distinct values"
                );
                assert!(
                    step < 3.0 * near,
                    "{what} at {origin:?}: step {step} against {near}"
                );
                assert!(
                    diff < 1e-5,
                    "{what} at {origin:?}: raster against eval {diff}"
                );
            }
        }
    }

    fn model(tiling: Tiling, solid: Option<SolidOptions>) -> Texture {
        model_with(tiling, solid, None)
    }

    /// `t` with its first channel alone, on the grey axis.
    fn grey(t: Texture) -> Texture {
        let mut m = t.model().clone();
        m.channels.truncate(1);
        m.channels[0].axis = vec![1.0, 1.0, 1.0];
        Texture::from_model(m).expect("valid model")
    }

    /// [`model`] with isotropic noise and an angular profile per band (each band's own tile).
    fn anisotropic(tiling: Tiling) -> Texture {
        let bands = (0..9)
            .map(|i| {
                (0..4)
                    .map(|k| 0.6 / (1 + k) as f32 * if (i + k) % 2 == 0 { 1.0 } else { -0.7 })
                    .collect()
            })
            .collect();
        model_with(
            tiling,
            Some(SolidOptions::DEFAULT),
            Some(crate::model::Anisotropy { bands }),
        )
    }

    fn model_with(
        tiling: Tiling,
        solid: Option<SolidOptions>,
        anisotropy: Option<crate::model::Anisotropy>,
    ) -> Texture {
        let s = std::f32::consts::FRAC_1_SQRT_2;
        let axes = [[s, s, 0.0], [-0.5, 0.5, s], [0.5, -0.5, s]];
        let channels = axes
            .iter()
            .enumerate()
            .map(|(c, &axis)| Channel {
                axis: axis.to_vec(),
                weights: (0..9).map(|i| 0.1 + 0.05 * ((i + c) % 4) as f32).collect(),
                weights_3d: None,
                transfer: Transfer::Quantiles(
                    (0..10).map(|j| 0.1 * (j * j) as f32 - c as f32).collect(),
                ),
                sigma: None,
                range: Some([-0.5 - c as f32, 8.0 - c as f32]),
            })
            .collect();
        Texture::from_model(Model {
            format: FORMAT,
            seed: 0x5EED,
            tile_size: 64,
            tile_size_3d: 16,
            tiling,
            noise: if anisotropy.is_some() {
                crate::noise::NoiseKind::Isotropic
            } else {
                crate::noise::NoiseKind::CookDeRose
            },
            example_size: [512, 512],
            channels,
            rgb_range: Some([[-0.2; 3], [1.7; 3]]),
            solid,
            anisotropy,
            maps: None,
            band_coherence: None,
            normal_map: None,
            structure: None,
        })
        .expect("valid model")
    }

    #[test]
    fn raster_matches_point_evaluation() {
        let frames = [
            Frame::new(200, 37),
            // Scale 1 and 2, taller.
            Frame::new(96, 70).with_origin([17.0, -33.5]),
            Frame::new(64, 40).with_origin([-3.25, 8.0]).with_scale(2.0),
            Frame::new(150, 20)
                .with_origin([-313.7, 41.2])
                .with_scale(0.37),
            Frame::new(64, 16).with_origin([1e5, -2e5]).with_scale(3.1),
            Frame::new(120, 12)
                .with_origin([-5e3, 7.0])
                .with_scale(0.004),
            Frame::new(90, 10).with_origin([2e6, 3e6]).with_scale(0.9),
            Frame::new(80, 16)
                .with_origin([-40.0, 9.0])
                .with_z(Some(17.3)),
            Frame::new(70, 9)
                .with_origin([3e3, -1e3])
                .with_scale(0.05)
                .with_z(Some(-5e3)),
        ];
        let textures = [
            model(Tiling::Blend, Some(SolidOptions::DEFAULT)),
            model(Tiling::Periodic, None),
            model(
                Tiling::Blend,
                Some(SolidOptions {
                    phase_gain: true,
                    tiling: Tiling::Periodic,
                    refit: SolidOptions::LATEST_REFIT,
                }),
            ),
            anisotropic(Tiling::Blend),
            anisotropic(Tiling::Periodic),
        ];
        for t in textures {
            for frame in &frames {
                let fast = t.render(frame).expect("render");
                let mut slow = vec![[0.0f32; 3]; fast.len()];
                t.render_rows_pointwise(frame, 0, &mut slow);
                let worst = fast
                    .iter()
                    .zip(&slow)
                    .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs()))
                    .fold(0.0f32, f32::max);
                // Measured ≤ 2.1e-6 on these models' values of up to 8 (about 2 ulp; the additions
                // are ordered differently); a 0.1% error in one blending weight gives 3e-4.
                assert!(
                    worst <= 1e-5,
                    "{:?} {frame:?}: raster differs from eval by {worst}",
                    t.model().tiling
                );
            }
        }
    }

    #[test]
    fn every_simd_level_renders_the_same_bits() {
        // Each level this processor has, forced, against the baseline (the same operations in the
        // same order: the same bits) and against the point evaluation; blended and periodic,
        // isotropic and directional, grey and colour, zoomed in and out, and a solid slice.
        let levels: Vec<Level> = Level::ALL
            .into_iter()
            .filter(|l| l.is_available())
            .collect();
        let frames = [
            Frame::new(203, 9).with_origin([-17.3, 40.0]),
            Frame::new(77, 6).with_origin([3.0, -9.5]).with_scale(2.7),
            Frame::new(140, 5)
                .with_origin([-900.0, 5.0])
                .with_scale(0.03),
            Frame::new(60, 4).with_origin([5.0, 1.0]).with_z(Some(3.3)),
        ];
        let textures = [
            model(Tiling::Blend, Some(SolidOptions::DEFAULT)),
            model(Tiling::Periodic, None),
            anisotropic(Tiling::Blend),
            grey(model(Tiling::Blend, None)),
            grey(anisotropic(Tiling::Blend)),
        ];
        for t in &textures {
            for frame in &frames {
                let len = (frame.width * frame.height) as usize;
                let mut slow = vec![[0.0f32; 3]; len];
                t.render_rows_pointwise(frame, 0, &mut slow);
                let mut baseline = vec![[0.0f32; 3]; len];
                t.render_rows_at(Level::Baseline, frame, &mut baseline);
                for &level in &levels {
                    let mut fast = vec![[0.0f32; 3]; len];
                    t.render_rows_at(level, frame, &mut fast);
                    let same = fast
                        .iter()
                        .flatten()
                        .zip(baseline.iter().flatten())
                        .all(|(a, b)| a.to_bits() == b.to_bits());
                    assert!(same, "{level} differs from the baseline on {frame:?}");
                    let worst = fast
                        .iter()
                        .flatten()
                        .zip(slow.iter().flatten())
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0f32, f32::max);
                    // As in `raster_matches_point_evaluation`.
                    assert!(
                        worst <= 1e-5,
                        "{level} {frame:?}: raster differs from eval by {worst}"
                    );
                }
            }
        }
    }

    #[test]
    fn finish_row_is_finish_bit_for_bit() {
        // Curves with ranges and an RGB clamp; Gaussian outputs with and without a range and no
        // clamp; one grey channel.
        let curves = model(Tiling::Blend, None);
        let mut m = curves.model().clone();
        m.channels[1].transfer = Transfer::Gaussian { mean: 0.3 };
        m.channels[2].transfer = Transfer::Gaussian { mean: -0.2 };
        m.channels[2].range = None;
        m.rgb_range = None;
        let gaussian = Texture::from_model(m).expect("valid model");
        let mut m = curves.model().clone();
        m.channels.truncate(1);
        m.channels[0].axis = vec![1.0, 1.0, 1.0];
        let grey = Texture::from_model(m).expect("valid model");
        // Beyond both end knots, on them, between them, and signed zeros.
        let special = [-100.0f32, -2.5, -2.499, -0.0, 0.0, 1e-7, 2.5, 2.501, 100.0];
        for t in [curves, gaussian, grey] {
            for width in [1usize, 3, 4, 5, 8, 67] {
                let z: Vec<[f32; 4]> = (0..width)
                    .map(|i| {
                        let v = |c: usize| {
                            let k = i * 3 + c;
                            if k.is_multiple_of(4) {
                                special[(k / 4) % special.len()]
                            } else {
                                (k as f32 * 0.618).sin() * 4.0
                            }
                        };
                        [v(0), v(1), v(2), 0.0]
                    })
                    .collect();
                let mut row = vec![[f32::NAN; 3]; width];
                t.finish_row(&z, &mut row);
                for (got, z) in row.iter().zip(&z) {
                    let want = t.finish([z[0], z[1], z[2]]);
                    assert_eq!(
                        got.map(f32::to_bits),
                        want.map(f32::to_bits),
                        "width {width}, sums {z:?}: {got:?} vs {want:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn eval_many_is_eval_at_each_point_in_order() {
        // More points than one batch, scattered, so that a mix-up of batches or order shows; a
        // few far from the origin (split into super-cells, docs/METHOD.md §20), a NaN (its batch
        // of eight goes point by point) and an infinity (evaluated at the coordinate limit).
        let mut points: Vec<[f64; 2]> = (0..3 * crate::texture::EVAL_BATCH + 17)
            .map(|i| [i as f32 * 1.618 - 300.0, (i * i % 977) as f32 * -0.577].map(f64::from))
            .collect();
        points[40] = [5.0e6, 3.0];
        points[41] = [-2.0, -1.0e9];
        points[42] = [1.0e12 + 0.3, -7.0e11];
        points[300] = [f64::NAN, 1.0];
        points[301] = [f64::INFINITY, 1.0];
        // At every level the processor has, bit for bit, against `eval_filtered` called here (the
        // baseline build); `eval` itself dispatches.
        for t in [
            model(Tiling::Blend, None),
            model(Tiling::Periodic, None),
            anisotropic(Tiling::Periodic),
            anisotropic(Tiling::Blend),
            grey(model(Tiling::Blend, None)),
        ] {
            for level in Level::ALL.into_iter().filter(|l| l.is_available()) {
                let many = t.eval_many_at(level, &points);
                assert_eq!(many.len(), points.len(), "one value per point");
                for (p, v) in points.iter().zip(&many) {
                    let want = t.eval_filtered(*p, 0.0);
                    assert!(
                        v.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits())
                            || v.iter().chain(&want).all(|x| x.is_nan()),
                        "eval_many at {level} at {p:?}: {v:?} vs {want:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn floor_small_is_floor() {
        let check = |x: f32| {
            let (f, i) = floor_small(x);
            assert_eq!(f, x.floor(), "floor({x})");
            assert_eq!(i, x.floor() as i32, "floor({x}) as an integer");
        };
        for i in -4000..4000 {
            check(i as f32 * 0.37 + 0.001);
        }
        // Integers, halves (where rounding to nearest ties), and the ends of the range.
        for x in [
            -3.0f32, -1.0, -0.0, 0.0, 2.0, 0.5, -0.5, 2.5, -2.5, 1e-30, -1e-30,
        ] {
            check(x);
        }
        // The ends of the range: 2^22 and the largest `f32`s below it (spacing 1/4 there).
        let end = 4_194_304.0f32;
        for x in [
            end - 0.5,
            0.5 - end,
            end - 1.0,
            -end,
            end - 0.25,
            0.25 - end,
        ] {
            check(x);
        }
    }

    #[test]
    fn fill_combines_rows_with_wraparound() {
        // Three rows of an 8-wide tile, written as their index so that every value is distinct.
        let n = 8usize;
        let rows: Vec<Vec<f32>> = (0..3)
            .map(|r| (0..n).map(|x| (10 * r + x) as f32).collect())
            .collect();
        let w = [0.2f32, 0.5, 0.3];
        for (start, len) in [(-3i64, 5usize), (5, 8), (13, 10), (-17, 12)] {
            let mut out = vec![[f32::NAN; 4]; len];
            fill(&mut out, 2, [&rows[0], &rows[1], &rows[2]], w, start);
            for (j, o) in out.iter().enumerate() {
                let x = (start + j as i64).rem_euclid(n as i64) as usize;
                let want: f32 = (0..3).map(|r| w[r] * rows[r][x]).sum();
                assert!(
                    (o[2] - want).abs() < 1e-5,
                    "start {start}, entry {j}: {} vs {want}",
                    o[2]
                );
                assert!(o[0].is_nan(), "other channels untouched");
            }
        }
    }

    #[test]
    fn layout_points_each_column_at_its_three_taps() {
        // For a window and for the full (wrapped) layout, entry `at(col)..at(col)+3` of a filtered row
        // starting at tile column `first` must be the tile columns mid − 1, mid, mid + 1 (mod n).
        let n = 16u32;
        for (x0, step, count) in [(3.3f32, 0.7f32, 12usize), (-40.2, 1.9, 30)] {
            let cols: Vec<Column> = (0..count)
                .map(|k| {
                    let c = cell(x0 + step * k as f32, n);
                    Column {
                        cell: c,
                        idx: c.mid.rem_euclid(i64::from(n)) as u32,
                        u: 0.0,
                        m: 0,
                    }
                })
                .collect();
            let (layout, len, first) = Layout::of(&cols, n);
            for col in &cols {
                let at = layout.at(col);
                assert!(at + 3 <= len, "taps inside the filtered row");
                for f in 0..3 {
                    let tile_col = (first + (at + f) as i64).rem_euclid(i64::from(n));
                    let want = (col.cell.mid - 1 + f as i64).rem_euclid(i64::from(n));
                    assert_eq!(tile_col, want, "tap {f} of column at mid {}", col.cell.mid);
                }
            }
        }
    }
}
