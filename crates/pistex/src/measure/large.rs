//! Spectra of large photos without a full-size FFT (docs/METHOD.md §4.4): the fine octaves from
//! averaged periodograms of windows of the photo, the coarse ones from windows of a box-averaged
//! copy, corrected for the box's response. Every window has a size the shipped leakage table holds,
//! so the leakage of such an analysis is read, not measured.

use super::fft::{forward, signed};
use super::leakage::{Leakage, leakage_matrix};
use super::render::PlaneNoise;
use super::spectrum::{band_of, hann, natural_bands};
use crate::error::Result;
use crate::params::Window;

/// Photos with more pixels than this (2048²) are analysed from windows (docs/METHOD.md §4.4).
pub(crate) const LARGE_PHOTO_PIXELS: u64 = 1 << 22;
/// Edge of the windows of the photo itself, which give the fine octaves.
pub(crate) const FINE_WINDOW: usize = 256;
/// Edge of the windows of the box-averaged copy, which give the coarse octaves.
pub(crate) const COARSE_WINDOW: usize = 512;
/// Longest side of the whole, further averaged copy that gives the coarsest octaves.
pub(crate) const WHOLE_EDGE: usize = 512;

/// How a large photo's octaves are measured: octaves `0 … split − 1` from `FINE_WINDOW`² windows
/// of the photo, octaves `split … whole_first − 1` from `COARSE_WINDOW`² windows of the photo
/// averaged over `2^level × 2^level` blocks, `split = level + 2`, and the coarsest octaves from the
/// whole photo averaged down to at most `WHOLE_EDGE` px a side (`whole_first = whole_level + 2`):
/// each octave at most at 1/8 cycle per averaged pixel, where the box passes at least 88% of the
/// power per axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct LargePlan {
    width: usize,
    height: usize,
    bands: usize,
    level: usize,
    /// Edges of the fine and coarse windows: `FINE_WINDOW` and `COARSE_WINDOW` (other sizes
    /// in tests only).
    fine_n: usize,
    coarse_n: usize,
    /// Averaging level of the whole copy, `WHOLE_EDGE` px or less on its longer side.
    whole_level: usize,
}

/// The renders (size, bands) of a plan's leakage matrices ([`LargePlan::leakage_sizes`]).
pub(crate) struct LeakageSizes {
    /// The fine windows'.
    pub(crate) fine: ([u32; 2], usize),
    /// The averaged copy's windows'.
    pub(crate) coarse: ([u32; 2], usize),
    /// The whole copy's, where any octave is measured on it: its size depends on the photo's.
    pub(crate) whole: Option<([u32; 2], usize)>,
}

impl LargePlan {
    /// The plan for `bands` octaves of a `width × height` photo measured through `window`, or
    /// `None` where the photo is analysed whole: at most `LARGE_PHOTO_PIXELS`, a window other
    /// than Hann (the windows of a photo never wrap around), a short side below
    /// `2·COARSE_WINDOW`, more octaves between the fine windows' and the whole copy's than the coarse
    /// windows resolve, or no coarse octave.
    #[must_use]
    pub(crate) fn new(width: u32, height: u32, bands: usize, window: Window) -> Option<Self> {
        if u64::from(width) * u64::from(height) <= LARGE_PHOTO_PIXELS {
            return None;
        }
        Self::with_windows(width, height, bands, window, FINE_WINDOW, COARSE_WINDOW)
    }

    /// [`Self::new`] with other window edges and no least size.
    pub(crate) fn with_windows(
        width: u32,
        height: u32,
        bands: usize,
        window: Window,
        fine_n: usize,
        coarse_n: usize,
    ) -> Option<Self> {
        let (w, h) = (width as usize, height as usize);
        let short = w.min(h);
        if window != Window::Hann || short < 2 * coarse_n || w < fine_n || h < fine_n {
            return None;
        }
        let level = (short / coarse_n).ilog2() as usize;
        let coarse_bands = natural_bands(coarse_n as u32, coarse_n as u32) as usize;
        let mut whole_level = level + 1;
        while w.max(h) >> whole_level > WHOLE_EDGE {
            whole_level += 1;
        }
        // The coarse windows measure octaves `split` up to the whole copy's first (or the last),
        // so they must resolve those; the whole copy must resolve every octave from its first on
        // (it does whenever `bands` is at most the photo's natural bands, as in an analysis: its
        // octaves are the photo's less `whole_level`).
        let coarse_top = (whole_level + 2).min(bands);
        if coarse_top > level + coarse_bands
            || bands < level + 3
            || bands
                > whole_level
                    + natural_bands((w >> whole_level) as u32, (h >> whole_level) as u32) as usize
        {
            return None;
        }
        Some(Self {
            width: w,
            height: h,
            bands,
            level,
            fine_n,
            coarse_n,
            whole_level,
        })
    }

    /// The first octave measured on the averaged copy.
    #[must_use]
    pub(crate) fn split(&self) -> usize {
        self.level + 2
    }

    /// The first octave measured on the whole copy (`bands` when none is).
    #[must_use]
    pub(crate) fn whole_first(&self) -> usize {
        (self.whole_level + 2).min(self.bands)
    }

    /// The whole copy's size.
    fn whole_size(&self) -> (usize, usize) {
        (
            self.width >> self.whole_level,
            self.height >> self.whole_level,
        )
    }

    /// The averaging factor `2^level`.
    #[must_use]
    pub(crate) fn factor(&self) -> usize {
        1 << self.level
    }

    /// The averaged copy's size: whole blocks only.
    fn coarse_size(&self) -> (usize, usize) {
        (self.width >> self.level, self.height >> self.level)
    }

    /// The composite leakage matrix of this plan's estimate: rows of the fine octaves from the
    /// `FINE_WINDOW`² matrix, rows of the coarse ones from the `COARSE_WINDOW`² matrix with
    /// bands moved up by `level` (the noise is self-similar, docs/METHOD.md §5.2). The shares of
    /// bands a window does not resolve, and of bands finer than the average into coarse octaves,
    /// are taken as 0.
    ///
    /// # Errors
    /// As [`leakage_matrix`].
    pub(crate) fn leakage(&self, noise: PlaneNoise) -> Result<Leakage> {
        let n = self.bands;
        let measure =
            |([w, h], bands): ([u32; 2], usize)| leakage_matrix(w, h, bands, noise, Window::Hann);
        let sizes = self.leakage_sizes();
        let fine = measure(sizes.fine)?;
        let coarse = measure(sizes.coarse)?;
        let whole = sizes.whole.map(measure).transpose()?;
        let mw = self.whole_level;
        let m = self.level;
        let matrix = (0..n)
            .map(|j| {
                (0..n)
                    .map(|i| {
                        if j < self.split() {
                            fine[j].get(i).copied().unwrap_or(0.0)
                        } else if let Some(l) = whole.as_ref().filter(|_| j >= self.whole_first()) {
                            if i >= mw { l[j - mw][i - mw] } else { 0.0 }
                        } else if i >= m {
                            coarse[j - m].get(i - m).copied().unwrap_or(0.0)
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        Ok(std::sync::Arc::new(matrix))
    }

    /// The renders (size, bands) whose leakage matrices [`Self::leakage`] combines.
    pub(crate) fn leakage_sizes(&self) -> LeakageSizes {
        let n = self.bands;
        let fine_bands = natural_bands(self.fine_n as u32, self.fine_n as u32) as usize;
        let (ww, wh) = self.whole_size();
        let coarse_bands = natural_bands(self.coarse_n as u32, self.coarse_n as u32) as usize;
        LeakageSizes {
            fine: ([self.fine_n as u32; 2], fine_bands.min(n)),
            coarse: (
                [self.coarse_n as u32; 2],
                (n - self.level).min(coarse_bands),
            ),
            whole: (self.whole_first() < n).then(|| ([ww as u32, wh as u32], n - self.whole_level)),
        }
    }

    /// The averaged periodograms of one channel, `values` its `width × height` values row-major.
    #[must_use]
    pub(crate) fn spectra(&self, values: &[f32]) -> LargeSpectra {
        debug_assert_eq!(
            values.len(),
            self.width * self.height,
            "one value per pixel"
        );
        let (w, h) = (self.width, self.height);
        let (fine_n, coarse_n) = (self.fine_n, self.coarse_n);
        let fine_origins = origins(w, h, fine_n, false);
        let fine = periodogram(&fine_origins, fine_n, |x, y| f64::from(values[y * w + x]));
        let (cw, ch) = self.coarse_size();
        let averaged = box_average(values, w, self.factor(), cw, ch);
        let coarse_origins = origins(cw, ch, coarse_n, true);
        let mut coarse = periodogram(&coarse_origins, coarse_n, |x, y| averaged[y * cw + x]);
        correct_box(&mut coarse, coarse_n, self.factor());
        let (ww, wh) = self.whole_size();
        let whole = if self.whole_first() < self.bands {
            let copy = box_average(values, w, 1 << self.whole_level, ww, wh);
            whole_powers(&copy, ww, wh, self.bands, self.whole_level)
        } else {
            vec![0.0; self.bands]
        };
        LargeSpectra {
            whole,
            fine,
            fine_windows: fine_origins.len() as f64,
            coarse,
            // Overlapping windows are not independent: count the area they cover.
            coarse_windows: ((cw * ch) as f64 / (coarse_n * coarse_n) as f64)
                .min(coarse_origins.len() as f64),
        }
    }

    /// Octave powers of `spectra` (as [`super::band_powers`] gives them: per pixel, Hann's mean
    /// square divided out).
    #[must_use]
    pub(crate) fn band_powers(&self, spectra: &LargeSpectra) -> Vec<f64> {
        let mut out = vec![0.0; self.bands];
        let split = self.split();
        for_bins(self.fine_n, 0, |i, b| {
            if let Some(b) = b
                && b < split
            {
                out[b] += spectra.fine[i];
            }
        });
        let whole_first = self.whole_first();
        for_bins(self.coarse_n, self.level, |i, b| {
            if let Some(b) = b
                && b >= split
                && b < whole_first
            {
                out[b.min(self.bands - 1)] += spectra.coarse[i];
            }
        });
        for (o, &p) in out.iter_mut().zip(&spectra.whole).skip(whole_first) {
            *o = p;
        }
        out
    }

    /// The bins that give band `band`'s angular profile (docs/METHOD.md §16.1) in full-photo
    /// cycles per pixel: `(f_x, f_y, power)` over the half plane `f_x ≥ 0`, from the spectrum that
    /// measures its octave, the power summed over `spectra` with the weights `scales`; and how
    /// many independent periodograms that sum averages.
    pub(crate) fn profile_bins(
        &self,
        band: usize,
        spectra: &[(&LargeSpectra, f64)],
    ) -> (Vec<(f64, f64, f64)>, f64) {
        let coarse = band >= self.split();
        let (n, level) = if coarse {
            (self.coarse_n, self.level)
        } else {
            (self.fine_n, 0)
        };
        let half = n / 2 + 1;
        let scale = 1.0 / (n << level) as f64;
        let mut bins = Vec::with_capacity(half * n);
        for ky in 0..n {
            for kx in 0..half {
                let i = ky * half + kx;
                let p: f64 = spectra
                    .iter()
                    .map(|(s, w)| w * if coarse { s.coarse[i] } else { s.fine[i] })
                    .sum();
                bins.push((kx as f64 * scale, signed(ky, n) * scale, p));
            }
        }
        let count = spectra.first().map_or(1.0, |(s, _)| {
            if coarse {
                s.coarse_windows
            } else {
                s.fine_windows
            }
        });
        (bins, count)
    }

    /// The Nyquist radius of the spectrum that measures `band`, in full-photo cycles per pixel.
    pub(crate) fn nyquist(&self, band: usize) -> f64 {
        if band >= self.split() {
            0.5 / self.factor() as f64
        } else {
            0.5
        }
    }
}

/// Averaged periodograms of one channel of a large photo ([`LargePlan::spectra`]): the half planes
/// (`n/2 + 1` columns by `n` rows, `k_y · (n/2 + 1) + k_x`) of the fine and coarse windows, each
/// bin's `|F|²` per pixel as [`super::band_powers`] normalises it (twins counted twice), averaged
/// over the windows.
#[derive(Clone, Debug)]
pub(crate) struct LargeSpectra {
    /// Octave powers from the whole copy (those from [`LargePlan::whole_first`] on are used).
    whole: Vec<f64>,
    fine: Vec<f64>,
    fine_windows: f64,
    coarse: Vec<f64>,
    coarse_windows: f64,
}

/// Top-left corners of `n × n` windows over a `w × h` image: side by side and centred when
/// `overlap` is false (the leftover margin unused), else the fewest windows that cover the image,
/// spread evenly.
fn origins(w: usize, h: usize, n: usize, overlap: bool) -> Vec<(usize, usize)> {
    let axis = |len: usize| -> Vec<usize> {
        if overlap {
            let k = len.div_ceil(n);
            (0..k)
                .map(|i| if k == 1 { 0 } else { i * (len - n) / (k - 1) })
                .collect()
        } else {
            let k = len / n;
            let margin = (len - k * n) / 2;
            (0..k).map(|i| margin + i * n).collect()
        }
    };
    let (xs, ys) = (axis(w), axis(h));
    ys.iter()
        .flat_map(|&y| xs.iter().map(move |&x| (x, y)))
        .collect()
}

/// Windows taken together: this many periodograms at once (in parallel), then added in order, so
/// that the sum does not depend on the thread count.
const WINDOW_BATCH: usize = 8;

/// The mean over the windows at `origins` of each one's half-plane periodogram: its values
/// `value(x, y)`, mean removed, times the `n × n` Hann window, `|F|²` divided by `n⁴` and the
/// window's mean square, bins with a twin the half plane does not store counted twice.
fn periodogram(
    origins: &[(usize, usize)],
    n: usize,
    value: impl Fn(usize, usize) -> f64 + Sync,
) -> Vec<f64> {
    let half = n / 2 + 1;
    let wn = hann(n);
    let ms = (wn.iter().map(|v| v * v).sum::<f64>() / n as f64).powi(2);
    let scale = 1.0 / ((n * n) as f64).powi(2) / ms / origins.len().max(1) as f64;
    let one = |&(x0, y0): &(usize, usize)| -> Vec<f64> {
        // The window's values are read where they are, twice (for the mean, in row-major order,
        // then for the transform), rather than copied into an `n × n` block of their own.
        let mean = (0..n)
            .flat_map(|y| (0..n).map(move |x| (x, y)))
            .map(|(x, y)| value(x0 + x, y0 + y))
            .sum::<f64>()
            / (n * n) as f64;
        // The FFT in f32 (half the memory traffic of f64): its rounding, about 1e-7 of the
        // window's variance per bin, is far below the finest octave of a photo.
        let spectrum = forward::<f32>(n, n, |y, row| {
            for (x, v) in row.iter_mut().enumerate() {
                *v = ((value(x0 + x, y0 + y) - mean) * (wn[x] * wn[y])) as f32;
            }
        });
        spectrum
            .bins
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let kx = i % half;
                let twice = kx != 0 && kx != n / 2;
                let p = f64::from(c.re).powi(2) + f64::from(c.im).powi(2);
                p * scale * if twice { 2.0 } else { 1.0 }
            })
            .collect()
    };
    let mut out = vec![0.0; half * n];
    for batch in origins.chunks(WINDOW_BATCH) {
        #[cfg(feature = "rayon")]
        let grids: Vec<Vec<f64>> = {
            use rayon::prelude::*;
            batch.par_iter().map(one).collect()
        };
        #[cfg(not(feature = "rayon"))]
        let grids: Vec<Vec<f64>> = batch.iter().map(one).collect();
        for g in grids {
            for (o, v) in out.iter_mut().zip(g) {
                *o += v;
            }
        }
    }
    out
}

/// The `w × h` image averaged over `f × f` blocks into `cw × ch` pixels (whole blocks only).
fn box_average(values: &[f32], w: usize, f: usize, cw: usize, ch: usize) -> Vec<f64> {
    let mut out = vec![0.0; cw * ch];
    let norm = 1.0 / (f * f) as f64;
    let row = |(y, line): (usize, &mut [f64])| {
        for dy in 0..f {
            let src = &values[(y * f + dy) * w..];
            for (x, o) in line.iter_mut().enumerate() {
                *o += src[x * f..x * f + f]
                    .iter()
                    .map(|&v| f64::from(v))
                    .sum::<f64>();
            }
        }
        for o in line.iter_mut() {
            *o *= norm;
        }
    };
    #[cfg(feature = "rayon")]
    {
        use rayon::prelude::*;
        out.par_chunks_mut(cw.max(1)).enumerate().for_each(row);
    }
    #[cfg(not(feature = "rayon"))]
    out.chunks_mut(cw.max(1)).enumerate().for_each(row);
    out
}

/// Octave powers of the whole `w × h` copy `values`, averaged `2^level` times, as
/// [`super::band_powers`] gives them with a Hann window, each bin divided by the box's response
/// and counted in the photo's octave (`level` more than the copy's).
fn whole_powers(values: &[f64], w: usize, h: usize, bands: usize, level: usize) -> Vec<f64> {
    let mean = values.iter().sum::<f64>() / values.len().max(1) as f64;
    let (wx, wy) = (hann(w), hann(h));
    let ms = wx.iter().map(|v| v * v).sum::<f64>() / w as f64
        * wy.iter().map(|v| v * v).sum::<f64>()
        / h as f64;
    let scale = 1.0 / ((w * h) as f64).powi(2) / ms;
    let spectrum = forward::<f64>(w, h, |y, row| {
        for (x, v) in row.iter_mut().enumerate() {
            *v = (values[y * w + x] - mean) * (wx[x] * wy[y]);
        }
    });
    let f = 1 << level;
    let half = spectrum.half;
    let mut out = vec![0.0; bands];
    for ky in 0..h {
        let fy = signed(ky, h) / h as f64;
        let ry = box_response(fy, f);
        for kx in 0..half {
            let twice = kx != 0 && !(w.is_multiple_of(2) && kx == w / 2);
            let fx = kx as f64 / w as f64;
            if let Some(b) = band_of(fx, fy) {
                let p = spectrum.bins[ky * half + kx].norm_sqr() * scale;
                let p = p * if twice { 2.0 } else { 1.0 } / (box_response(fx, f) * ry);
                out[(b + level).min(bands - 1)] += p;
            }
        }
    }
    out
}

/// The power response of an `f`-pixel box average at `k` cycles per averaged pixel, on one axis:
/// `(sin(πk) / (f sin(πk/f)))²`, 1 at `k = 0`.
fn box_response(k: f64, f: usize) -> f64 {
    if k == 0.0 {
        return 1.0;
    }
    let x = std::f64::consts::PI * k;
    (x.sin() / (f as f64 * (x / f as f64).sin())).powi(2)
}

/// Divides every bin of an `n × n` half-plane periodogram of an `f`-averaged image by the box's
/// response on both axes.
fn correct_box(grid: &mut [f64], n: usize, f: usize) {
    let half = n / 2 + 1;
    let rx: Vec<f64> = (0..half)
        .map(|k| box_response(k as f64 / n as f64, f))
        .collect();
    for (ky, row) in grid.chunks_mut(half).enumerate() {
        let ry = box_response(signed(ky, n) / n as f64, f);
        for (v, r) in row.iter_mut().zip(&rx) {
            *v /= r * ry;
        }
    }
}

/// Calls `f(i, band)` for every bin `i` of an `n × n` half plane, `band` the full photo's octave
/// of the bin's frequency for an image averaged `2^level` times (`None` for DC).
fn for_bins(n: usize, level: usize, mut f: impl FnMut(usize, Option<usize>)) {
    let half = n / 2 + 1;
    for ky in 0..n {
        let by = band_of(0.0, signed(ky, n) / n as f64);
        for kx in 0..half {
            let bx = band_of(kx as f64 / n as f64, 0.0);
            let b = match (bx, by) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            f(ky * half + kx, b.map(|b| b + level));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::band_powers;

    #[test]
    fn plan_only_for_large_hann_photos() {
        assert!(
            LargePlan::new(2048, 2048, 11, Window::Hann).is_none(),
            "2048²"
        );
        let p = LargePlan::new(4032, 3024, 11, Window::Hann).expect("12 MP");
        assert_eq!((p.level, p.split()), (2, 4), "3024 px: 4× averaging");
        assert_eq!(p.coarse_size(), (1008, 756), "whole blocks");
        assert!(
            LargePlan::new(4032, 3024, 11, Window::None).is_none(),
            "no window"
        );
        assert!(
            LargePlan::new(16384, 600, 14, Window::Hann).is_none(),
            "short side"
        );
        assert!(
            LargePlan::new(4032, 3024, 12, Window::Hann).is_none(),
            "more bands than the whole copy resolves"
        );
        // Photos whose coarsest octaves the 512² windows of the averaged copy do not resolve: the
        // whole copy takes them (24 and 48 MP, and 8:1).
        for ([w, h], bands, split, whole_first) in [
            ([6000, 4000], 12, 4, 6),
            ([4000, 6000], 12, 4, 6),
            ([8000, 6000], 12, 5, 6),
            ([8192, 1024], 13, 3, 6),
            ([32768, 1024], 15, 3, 8),
        ] {
            let p = LargePlan::new(w, h, bands, Window::Hann).expect("a plan");
            assert_eq!(
                (p.split(), p.whole_first()),
                (split, whole_first),
                "{w}×{h}: octaves split"
            );
            let sizes = p.leakage_sizes();
            assert_eq!(
                sizes.coarse,
                ([512, 512], 9),
                "{w}×{h}: the shipped 512² matrix"
            );
        }
        assert!(
            LargePlan::new(4032, 3024, 4, Window::Hann).is_none(),
            "no coarse band"
        );
    }

    #[test]
    fn windows_tile_or_cover() {
        assert_eq!(
            origins(1100, 512, 512, false),
            vec![(38, 0), (550, 0)],
            "side by side, centred"
        );
        assert_eq!(
            origins(1008, 756, 512, true),
            vec![(0, 0), (496, 0), (0, 244), (496, 244)],
            "covering, spread"
        );
    }

    /// The box's response, against the mean of `e^{2πikx}` over the box by direct summation.
    #[test]
    fn box_response_is_the_mean_of_a_box() {
        for f in [2usize, 4, 8] {
            for k in [0.0, 0.05, 0.125, 0.3, 0.5] {
                let (mut re, mut im) = (0.0, 0.0);
                for x in 0..f {
                    let a = 2.0 * std::f64::consts::PI * k * x as f64 / f as f64;
                    re += a.cos() / f as f64;
                    im += a.sin() / f as f64;
                }
                let want = re * re + im * im;
                let got = box_response(k, f);
                assert!((got - want).abs() < 1e-12, "f {f} k {k}: {got} vs {want}");
            }
        }
    }

    /// The windowed octave powers of a real photo's luminance against its whole-photo powers:
    /// `rock_nexuiz` (512²) with 64² fine and 128² coarse windows.
    #[cfg(feature = "image")]
    #[test]
    fn windows_agree_with_the_whole_spectrum_on_a_photo() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../testdata/rock_nexuiz.png"
        );
        let example = crate::Example::open(path).expect("photo");
        let v = crate::measure::luminance(example.pixels());
        let plan = LargePlan::with_windows(512, 512, 9, Window::Hann, 64, 128).expect("plan");
        let f: Vec<f32> = v.iter().map(|&x| x as f32).collect();
        let got = plan.band_powers(&plan.spectra(&f));
        let want = band_powers(&v, 512, 512, 9, Window::Hann).expect("valid");
        let db: Vec<f64> = got
            .iter()
            .zip(&want)
            .map(|(a, b)| 10.0 * (a / b).log10())
            .collect();
        eprintln!("windowed vs whole, dB per band: {db:.3?}");
        // Measured: −0.50, −0.17, −0.30, −0.08 dB in the fine octaves (64² windows: Hann's
        // main lobe is 4× wider in frequency than the whole photo's), 0.002 dB in octave 4 (one
        // 128² window of the 4× average: the whole photo), −0.14, 0.03, 0.04, 0.03 dB in octaves
        // 5–8 (the 8× average, 64², its box response divided out).
        for (b, d) in db.iter().enumerate() {
            let bar = if b < plan.split() { 0.6 } else { 0.2 };
            assert!(d.abs() < bar, "band {b}: {d:.3} dB");
        }
    }

    /// The bins of an angular profile: the half plane of the spectrum that measures the band, at
    /// frequencies within that spectrum's Nyquist radius, with the powers of its bins weighted
    /// and summed over the spectra, and the number of windows they average.
    #[test]
    fn profile_bins_are_the_weighted_half_plane_of_the_bands_spectrum() {
        let plan = LargePlan::with_windows(512, 512, 9, Window::Hann, 64, 128).expect("plan");
        let v: Vec<f32> = (0..512 * 512)
            .map(|i| (((i * 7919) % 1013) as f32).sin())
            .collect();
        let s = plan.spectra(&v);
        for band in [0, plan.split() - 1, plan.split(), plan.whole_first() - 1] {
            let coarse = band >= plan.split();
            let (grid, windows) = if coarse {
                (&s.coarse, s.coarse_windows)
            } else {
                (&s.fine, s.fine_windows)
            };
            let n = if coarse { plan.coarse_n } else { plan.fine_n };
            let (bins, count) = plan.profile_bins(band, &[(&s, 1.0), (&s, 2.0)]);
            assert_eq!(bins.len(), n * (n / 2 + 1), "band {band}: the half plane");
            assert_eq!(count, windows, "band {band}: windows");
            assert!(count >= 1.0, "band {band}: {count} windows");
            let nyquist = plan.nyquist(band);
            let mut fy_max = 0.0f64;
            for (&(fx, fy, p), &g) in bins.iter().zip(grid) {
                assert!((0.0..=nyquist).contains(&fx), "band {band}: f_x = {fx}");
                assert!(fy.abs() <= nyquist, "band {band}: f_y = {fy}");
                assert!(
                    (p - 3.0 * g).abs() <= 1e-12 * g.abs(),
                    "band {band}: {p} vs 3 × {g}"
                );
                fy_max = fy_max.max(fy.abs());
            }
            assert!(
                (fy_max - nyquist).abs() < 1e-12,
                "band {band}: reaches Nyquist"
            );
            let (fx, fy, _) = bins[n / 2 + 2];
            assert!(
                (fx - 2.0 * nyquist / n as f64).abs() < 1e-12 && (fy - fx).abs() < 1e-12,
                "band {band}: bin (1, 1) at ({fx}, {fy})"
            );
        }
    }

    /// One window covering the whole image gives what `band_powers` gives, bin for bin.
    #[test]
    fn one_window_is_band_powers() {
        let n = 64;
        let v: Vec<f64> = (0..n * n)
            .map(|i| (((i * 7919) % 1013) as f64).sin())
            .collect();
        let grid = periodogram(&[(0, 0)], n, |x, y| v[y * n + x]);
        let mut got = vec![0.0; 6];
        for_bins(n, 0, |i, b| {
            if let Some(b) = b {
                got[b.min(5)] += grid[i];
            }
        });
        let want = band_powers(&v, n, n, 6, Window::Hann).expect("valid");
        for (a, b) in got.iter().zip(&want) {
            // The windows' FFT runs in f32: measured within 1e-7 of the total.
            assert!((a - b).abs() < 1e-6 * want[0], "{got:?} vs {want:?}");
        }
    }
}
