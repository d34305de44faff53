//! Structure statistics: how much a texture is made of edges and blobs rather than Gaussian noise
//! (docs/QUALITY.md, "The statistics"). A complex steerable pyramid (Portilla & Simoncelli 2000)
//! built in the frequency domain; per subband the kurtosis of its real part, per scale the
//! correlation of the subband magnitudes between orientations.
//!
//! A Gaussian texture, whatever its spectrum, has kurtosis 3 in every subband: the kurtosis is what
//! the Gaussian model cannot reproduce, and what tells a photo of objects from static.

use rustfft::num_complex::Complex;

use super::fft::{Float, HalfSpectrum, forward, signed};
use super::pixels::{LUMA, check_size};
use crate::error::Result;

/// Orientations of the pyramid: `K = 4` angular filters `cos^(K−1)(θ − πk/K)`, `k = 0..K`.
pub const STRUCTURE_ORIENTATIONS: usize = 4;
/// The most scales [`structure_stats`] measures.
pub const STRUCTURE_MAX_SCALES: usize = 8;
/// The centre frequency of the finest scale, in cycles per pixel; scale `s` is centred at
/// `STRUCTURE_FINEST / 2^s`.
pub const STRUCTURE_FINEST: f64 = 0.25;
/// Scale `s` is measured while `2^s · STRUCTURE_MIN_SIZE` px fit in the image's shorter side: its
/// centre wavelength (`4 · 2^s` px) is at most a quarter of that side, and its decimated subband
/// holds at least `STRUCTURE_MIN_SIZE²` samples.
pub const STRUCTURE_MIN_SIZE: u32 = 16;

/// Kurtosis of a Gaussian variable: every subband of a Gaussian texture has it.
pub const GAUSSIAN_KURTOSIS: f64 = 3.0;

/// The structure statistics of an image ([`structure_stats`]). Subband `(s, k)` (scale `s`, 0 the
/// finest; orientation `k`) is at index `s · orientations + k`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StructureStats {
    /// Luminance, per (scale, orientation): the kurtosis `E[x⁴] / E[x²]²` of the subband's real
    /// part (3 for Gaussian noise; more for sparse edges and blobs). NaN where the subband is 0.
    pub kurtosis: Vec<f64>,
    /// The same per RGB channel.
    pub kurtosis_channels: [Vec<f64>; 3],
    /// Luminance, per scale: the mean over the orientation pairs of the correlation of the
    /// subbands' magnitudes `|z_k|` (cross-orientation magnitude correlation, Portilla &
    /// Simoncelli): high where edges and corners light several orientations at once.
    pub magnitude_correlation: Vec<f64>,
    /// Number of scales.
    pub scales: usize,
    /// Number of orientations ([`STRUCTURE_ORIENTATIONS`]).
    pub orientations: usize,
}

impl StructureStats {
    /// Luminance kurtosis per scale, the mean over orientations (finest first).
    #[must_use]
    pub fn kurtosis_by_scale(&self) -> Vec<f64> {
        by_scale(&self.kurtosis, self.orientations)
    }

    /// Per-channel kurtosis per scale, the mean over orientations.
    #[must_use]
    pub fn kurtosis_channels_by_scale(&self) -> [Vec<f64>; 3] {
        self.kurtosis_channels
            .each_ref()
            .map(|k| by_scale(k, self.orientations))
    }
}

fn by_scale(k: &[f64], orientations: usize) -> Vec<f64> {
    k.chunks(orientations.max(1))
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect()
}

/// Number of scales [`structure_stats`] measures on a `width × height` image: scale `s` while
/// `2^s · STRUCTURE_MIN_SIZE` fits in the shorter side (at most `STRUCTURE_MAX_SCALES`); 0 below
/// `STRUCTURE_MIN_SIZE` px.
#[must_use]
pub fn structure_scales(width: u32, height: u32) -> usize {
    let side = u64::from(width.min(height));
    (0..STRUCTURE_MAX_SCALES)
        .take_while(|&s| u64::from(STRUCTURE_MIN_SIZE) << s <= side)
        .count()
}

/// The structure statistics of an sRGB-encoded image (values in 0–1), at
/// [`structure_scales`]`(width, height)` scales.
///
/// Each channel (luminance `Y = 0.2126 R + 0.7152 G + 0.0722 B` of the stored values, and R, G, B)
/// is split into its periodic and smooth components (Moisan 2011, "Periodic plus smooth image
/// decomposition") and only the periodic one is measured: the FFT sees no jump at the border, and
/// unlike a window it leaves the texture's amplitude stationary (a window would make Gaussian
/// noise a scale mixture, with a kurtosis above 3). Its spectrum is filtered, per scale `s` and
/// orientation `k`, by the log-radial raised cosine `cos(π/2 · log2(r / f_s))` for `r` within an
/// octave of `f_s = 0.25 / 2^s` cycles/px (the squares of neighbouring scales add up to 1) times
/// `cos³(θ − πk/4)` on the half plane where that cosine is positive (so the subband is complex,
/// analytic; its real part is the real steerable filter's response), and brought back by an
/// inverse FFT on a grid decimated `2^s` times (the subband holds no frequency above that grid's
/// Nyquist limit).
///
/// # Errors
/// [`crate::Error::ExampleSize`] if `pixels` does not hold `width · height` pixels (at least one).
pub fn structure_stats(pixels: &[[f32; 3]], width: u32, height: u32) -> Result<StructureStats> {
    check_size(pixels, width, height)?;
    Ok(pooled_stats(
        &[pixels],
        [width, height],
        structure_scales(width, height),
    ))
}

/// [`structure_stats`] of `pixels` at `scales` scales (at most [`structure_scales`] of its size)
/// measured on `crop`-sized tiles (in raster order, at most `max_tiles`, moments pooled); the
/// whole image if it is smaller than `crop`.
pub(crate) fn crop_structure_stats(
    pixels: &[[f32; 3]],
    size: [u32; 2],
    crop: [u32; 2],
    max_tiles: usize,
    scales: usize,
) -> Result<StructureStats> {
    check_size(pixels, size[0], size[1])?;
    if size[0] < crop[0] || size[1] < crop[1] || crop[0] == 0 || crop[1] == 0 {
        let scales = scales.min(structure_scales(size[0], size[1]));
        return Ok(pooled_stats(&[pixels], size, scales));
    }
    let (w, cw, ch) = (size[0] as usize, crop[0] as usize, crop[1] as usize);
    let mut tiles = Vec::new();
    'tiles: for ty in 0..size[1] as usize / ch {
        for tx in 0..w / cw {
            if tiles.len() >= max_tiles.max(1) {
                break 'tiles;
            }
            let mut tile = Vec::with_capacity(cw * ch);
            for y in 0..ch {
                let row = (ty * ch + y) * w + tx * cw;
                tile.extend_from_slice(&pixels[row..row + cw]);
            }
            tiles.push(tile);
        }
    }
    let refs: Vec<&[[f32; 3]]> = tiles.iter().map(Vec::as_slice).collect();
    let scales = scales.min(structure_scales(crop[0], crop[1]));
    Ok(pooled_stats(&refs, crop, scales))
}

/// Mean over the subbands both hold (scales of the coarser one; luminance) of
/// `|ln(kurtosis_b / kurtosis_a)|`. 0 for equal statistics, symmetric; NaN if no subband is
/// measured in both.
#[must_use]
pub fn kurtosis_gap(a: &StructureStats, b: &StructureStats) -> f64 {
    log_gap(&a.kurtosis, &b.kurtosis, common(a, b))
}

/// [`kurtosis_gap`] per scale (mean over orientations), finest first, for the common scales.
#[must_use]
pub fn kurtosis_gap_by_scale(a: &StructureStats, b: &StructureStats) -> Vec<f64> {
    let k = a.orientations;
    (0..common(a, b) / k.max(1))
        .map(|s| {
            let r = s * k..(s + 1) * k;
            log_gap(&a.kurtosis[r.clone()], &b.kurtosis[r], k)
        })
        .collect()
}

/// [`kurtosis_gap`] of each RGB channel, averaged over the channels.
#[must_use]
pub fn kurtosis_gap_channels(a: &StructureStats, b: &StructureStats) -> f64 {
    let n = common(a, b);
    (0..3)
        .map(|c| log_gap(&a.kurtosis_channels[c], &b.kurtosis_channels[c], n))
        .sum::<f64>()
        / 3.0
}

/// Mean over the common scales of `|Δ|` of the magnitude correlations; NaN if none.
#[must_use]
pub fn magnitude_correlation_gap(a: &StructureStats, b: &StructureStats) -> f64 {
    let n = a.scales.min(b.scales);
    mean_finite(
        a.magnitude_correlation
            .iter()
            .zip(&b.magnitude_correlation)
            .take(n)
            .map(|(x, y)| (y - x).abs()),
    )
}

/// The [`kurtosis_gap`] that a Gaussian texture with `a`'s spectrum would have against `a`:
/// `|ln(3 / kurtosis)|` averaged over `a`'s luminance subbands (the gap of "noise, no shapes").
#[must_use]
pub fn gaussian_kurtosis_gap(a: &StructureStats) -> f64 {
    mean_finite(a.kurtosis.iter().map(|&k| log_ratio(k, GAUSSIAN_KURTOSIS)))
}

/// [`gaussian_kurtosis_gap`] of each RGB channel, averaged over the channels.
#[must_use]
pub fn gaussian_kurtosis_gap_channels(a: &StructureStats) -> f64 {
    (0..3)
        .map(|c| {
            mean_finite(
                a.kurtosis_channels[c]
                    .iter()
                    .map(|&k| log_ratio(k, GAUSSIAN_KURTOSIS)),
            )
        })
        .sum::<f64>()
        / 3.0
}

/// Mean of `ln(kurtosis_b / kurtosis_a)` over the common luminance subbands (signed: negative where
/// `b` is nearer Gaussian noise than `a`); NaN if none.
#[must_use]
pub fn kurtosis_log_ratio(a: &StructureStats, b: &StructureStats) -> f64 {
    let n = common(a, b);
    mean_finite(a.kurtosis.iter().zip(&b.kurtosis).take(n).map(|(&x, &y)| {
        if x > 0.0 && y > 0.0 {
            (y / x).ln()
        } else {
            f64::NAN
        }
    }))
}

/// Number of luminance subbands both statistics hold.
fn common(a: &StructureStats, b: &StructureStats) -> usize {
    if a.orientations != b.orientations {
        return 0;
    }
    a.scales.min(b.scales) * a.orientations
}

fn log_ratio(a: f64, b: f64) -> f64 {
    if a > 0.0 && b > 0.0 {
        (b / a).ln().abs()
    } else {
        f64::NAN
    }
}

fn log_gap(a: &[f64], b: &[f64], n: usize) -> f64 {
    mean_finite(a.iter().zip(b).take(n).map(|(&x, &y)| log_ratio(x, y)))
}

/// Mean of the finite values; NaN if there are none.
fn mean_finite(v: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for x in v.filter(|x| x.is_finite()) {
        sum += x;
        n += 1;
    }
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// Orientation pairs `(k, l)`, `k < l`.
const PAIRS: usize = STRUCTURE_ORIENTATIONS * (STRUCTURE_ORIENTATIONS - 1) / 2;

/// Moment sums of one channel's subbands, added over tiles.
#[derive(Clone)]
struct Moments {
    /// Per scale: samples per subband.
    n: Vec<f64>,
    /// Per (scale, orientation): `Σ x²`, `Σ x⁴` of the real part, `Σ |z|`, `Σ |z|²`.
    x2: Vec<f64>,
    x4: Vec<f64>,
    m1: Vec<f64>,
    m2: Vec<f64>,
    /// Per (scale, pair): `Σ |z_k| |z_l|`.
    cross: Vec<f64>,
}

impl Moments {
    fn new(scales: usize) -> Self {
        let sk = scales * STRUCTURE_ORIENTATIONS;
        Self {
            n: vec![0.0; scales],
            x2: vec![0.0; sk],
            x4: vec![0.0; sk],
            m1: vec![0.0; sk],
            m2: vec![0.0; sk],
            cross: vec![0.0; scales * PAIRS],
        }
    }

    fn add(&mut self, o: &Self) {
        let pairs = [
            (&mut self.n, &o.n),
            (&mut self.x2, &o.x2),
            (&mut self.x4, &o.x4),
            (&mut self.m1, &o.m1),
            (&mut self.m2, &o.m2),
            (&mut self.cross, &o.cross),
        ];
        for (a, b) in pairs {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
    }

    fn kurtosis(&self) -> Vec<f64> {
        (0..self.x2.len())
            .map(|i| {
                let n = self.n[i / STRUCTURE_ORIENTATIONS];
                let m2 = self.x2[i] / n;
                if m2 > 0.0 {
                    self.x4[i] / n / (m2 * m2)
                } else {
                    f64::NAN
                }
            })
            .collect()
    }

    fn magnitude_correlation(&self) -> Vec<f64> {
        let k = STRUCTURE_ORIENTATIONS;
        (0..self.n.len())
            .map(|s| {
                let n = self.n[s];
                let mean = |i: usize| self.m1[s * k + i] / n;
                let var = |i: usize| self.m2[s * k + i] / n - mean(i).powi(2);
                let mut p = 0;
                let mut sum = 0.0;
                for i in 0..k {
                    for j in i + 1..k {
                        let cov = self.cross[s * PAIRS + p] / n - mean(i) * mean(j);
                        sum += cov / (var(i) * var(j)).sqrt();
                        p += 1;
                    }
                }
                sum / PAIRS as f64
            })
            .collect()
    }
}

/// The statistics of `tiles` (each `size`), every channel's moments pooled over the tiles.
fn pooled_stats(tiles: &[&[[f32; 3]]], size: [u32; 2], scales: usize) -> StructureStats {
    let (w, h) = (size[0] as usize, size[1] as usize);
    let filters = scale_filters(w, h, scales);
    // Channel 0 is the luminance, 1–3 are R, G, B.
    let job = |t: usize, c: usize| {
        let values: Vec<f64> = tiles[t]
            .iter()
            .map(|p| {
                if c == 0 {
                    LUMA[0] * f64::from(p[0])
                        + LUMA[1] * f64::from(p[1])
                        + LUMA[2] * f64::from(p[2])
                } else {
                    f64::from(p[c - 1])
                }
            })
            .collect();
        channel_moments(&values, w, h, &filters)
    };
    let jobs: Vec<(usize, usize)> = (0..tiles.len())
        .flat_map(|t| (0..4).map(move |c| (t, c)))
        .collect();
    #[cfg(feature = "rayon")]
    let parts: Vec<Moments> = {
        use rayon::prelude::*;
        jobs.par_iter().map(|&(t, c)| job(t, c)).collect()
    };
    #[cfg(not(feature = "rayon"))]
    let parts: Vec<Moments> = jobs.iter().map(|&(t, c)| job(t, c)).collect();
    // Added in tile order: the sums do not depend on the thread count.
    let mut channels = vec![Moments::new(scales); 4];
    for (&(_, c), m) in jobs.iter().zip(&parts) {
        channels[c].add(m);
    }
    StructureStats {
        kurtosis: channels[0].kurtosis(),
        kurtosis_channels: [1, 2, 3].map(|c| channels[c].kurtosis()),
        magnitude_correlation: channels[0].magnitude_correlation(),
        scales,
        orientations: STRUCTURE_ORIENTATIONS,
    }
}

/// The half spectrum of the periodic component of `values` (Moisan 2011), mean removed: the
/// spectrum of `values` minus that of the smooth component `s`, whose periodic Laplacian is the
/// boundary image `v` of the jumps across the borders: `ŝ = v̂ / (2 cos(2πq/w) + 2 cos(2πr/h) − 4)`.
fn periodic_spectrum(values: &[f64], w: usize, h: usize) -> HalfSpectrum<f64> {
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let mut u = forward::<f64>(w, h, |y, row| {
        for (v, x) in row.iter_mut().zip(&values[y * w..(y + 1) * w]) {
            *v = x - mean;
        }
    });
    let v = forward::<f64>(w, h, |y, row| {
        row.fill(0.0);
        let line = &values[y * w..(y + 1) * w];
        let jump = line[w - 1] - line[0];
        row[0] += jump;
        row[w - 1] -= jump;
        if y == 0 || y == h - 1 {
            let other = if y == 0 { h - 1 } else { 0 };
            for (x, r) in row.iter_mut().enumerate() {
                *r += values[other * w + x] - line[x];
            }
        }
    });
    let tau = std::f64::consts::TAU;
    let cx: Vec<f64> = (0..u.half)
        .map(|k| 2.0 * (tau * k as f64 / w as f64).cos())
        .collect();
    for ky in 0..h {
        let cy = 2.0 * (tau * ky as f64 / h as f64).cos();
        for (kx, c) in cx.iter().enumerate() {
            let i = ky * u.half + kx;
            let d = c + cy - 4.0;
            if d.abs() < 1e-12 {
                u.bins[i] = Complex::new(0.0, 0.0);
            } else {
                u.bins[i] -= v.bins[i] / d;
            }
        }
    }
    u
}

/// The filters of one scale on a `w × h` image: the bins of its decimated `ws × hs` grid that the
/// band reaches, each with its bin in the image's half spectrum and its gain per orientation.
struct ScaleFilter {
    ws: usize,
    hs: usize,
    taps: Vec<Tap>,
}

struct Tap {
    /// Index in the decimated grid (row-major).
    dst: usize,
    /// Index in the half spectrum; the conjugate is taken where `conj`.
    src: usize,
    conj: bool,
    gain: [f32; STRUCTURE_ORIENTATIONS],
}

/// The filters of `scales` scales on a `w × h` image (see [`structure_stats`]).
fn scale_filters(w: usize, h: usize, scales: usize) -> Vec<ScaleFilter> {
    let half = w / 2 + 1;
    let k_n = STRUCTURE_ORIENTATIONS;
    let dirs: Vec<[f64; 2]> = (0..k_n)
        .map(|k| {
            let (sin, cos) = (std::f64::consts::PI * k as f64 / k_n as f64).sin_cos();
            [cos, sin]
        })
        .collect();
    (0..scales)
        .map(|s| {
            let fc = STRUCTURE_FINEST / f64::from(1u32 << s);
            let (ws, hs) = (w.div_ceil(1 << s), h.div_ceil(1 << s));
            let mut taps = Vec::new();
            for jy in 0..hs {
                let sy = signed(jy, hs);
                let fy = sy / h as f64;
                for jx in 0..ws {
                    let sx = signed(jx, ws);
                    let fx = sx / w as f64;
                    let r = (fx * fx + fy * fy).sqrt();
                    if r <= fc / 2.0 || r >= 2.0 * fc {
                        continue;
                    }
                    let radial = (std::f64::consts::FRAC_PI_2 * (r / fc).log2()).cos();
                    let mut gain = [0.0f32; STRUCTURE_ORIENTATIONS];
                    for (g, d) in gain.iter_mut().zip(&dirs) {
                        // cos(θ − θ_k) of the frequency's direction θ.
                        let c = (fx * d[0] + fy * d[1]) / r;
                        if c > 0.0 {
                            *g = (radial * c.powi(k_n as i32 - 1)) as f32;
                        }
                    }
                    // The full spectrum's bin (sx, sy) from the half spectrum: the conjugate of
                    // (−sx, −sy) where sx < 0.
                    let (sx, sy) = (sx as i64, sy as i64);
                    let (kx, ky, conj) = if sx >= 0 {
                        (sx, sy, false)
                    } else {
                        (-sx, -sy, true)
                    };
                    taps.push(Tap {
                        dst: jy * ws + jx,
                        src: ky.rem_euclid(h as i64) as usize * half + kx as usize,
                        conj,
                        gain,
                    });
                }
            }
            ScaleFilter { ws, hs, taps }
        })
        .collect()
}

/// The moments of the subbands of one `w × h` channel through `filters`.
fn channel_moments(values: &[f64], w: usize, h: usize, filters: &[ScaleFilter]) -> Moments {
    let mut m = Moments::new(filters.len());
    if filters.is_empty() {
        return m;
    }
    let p = periodic_spectrum(values, w, h);
    let k_n = STRUCTURE_ORIENTATIONS;
    let mut scratch = Vec::new();
    for (s, f) in filters.iter().enumerate() {
        let (ws, hs) = (f.ws, f.hs);
        let mut bands = vec![vec![Complex::new(0.0f32, 0.0); ws * hs]; k_n];
        for t in &f.taps {
            let z = p.bins[t.src];
            let z = Complex::new(z.re as f32, if t.conj { -z.im } else { z.im } as f32);
            for (band, g) in bands.iter_mut().zip(t.gain) {
                band[t.dst] = z * g;
            }
        }
        for band in &mut bands {
            inverse_2d(band, &mut scratch, ws, hs);
        }
        m.n[s] += (ws * hs) as f64;
        let samples = (0..ws * hs).map(|i| -> [Complex<f32>; STRUCTURE_ORIENTATIONS] {
            std::array::from_fn(|k| bands[k][i])
        });
        for zs in samples {
            let mut mag = [0.0f64; STRUCTURE_ORIENTATIONS];
            for (k, z) in zs.into_iter().enumerate() {
                let (re, im) = (f64::from(z.re), f64::from(z.im));
                let x2 = re * re;
                m.x2[s * k_n + k] += x2;
                m.x4[s * k_n + k] += x2 * x2;
                let m2 = x2 + im * im;
                mag[k] = m2.sqrt();
                m.m1[s * k_n + k] += mag[k];
                m.m2[s * k_n + k] += m2;
            }
            let mut pair = 0;
            for k in 0..k_n {
                for l in k + 1..k_n {
                    m.cross[s * PAIRS + pair] += mag[k] * mag[l];
                    pair += 1;
                }
            }
        }
    }
    m
}

/// The inverse 2D DFT of the row-major `ws × hs` array `a`, left in `a` transposed (column-major):
/// the statistics do not depend on the order of the samples.
fn inverse_2d(a: &mut Vec<Complex<f32>>, scratch: &mut Vec<Complex<f32>>, ws: usize, hs: usize) {
    <f32 as Float>::with_planners(|_, planner| {
        planner.plan_fft_inverse(ws).process(a);
        scratch.clear();
        scratch.extend((0..ws * hs).map(|i| a[(i % hs) * ws + i / hs]));
        planner.plan_fft_inverse(hs).process(scratch);
    });
    std::mem::swap(a, scratch);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::SplitMix64;

    /// A grey image from values around 0 (mapped to 0.5 + 0.1 v).
    fn grey(v: &[f64]) -> Vec<[f32; 3]> {
        v.iter().map(|x| [(0.5 + 0.1 * x) as f32; 3]).collect()
    }

    fn white(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = SplitMix64::new(seed, 3);
        (0..n * n).map(|_| rng.next_gaussian()).collect()
    }

    /// `values` (an `n × n` image) with its spectrum's amplitudes multiplied by `gain(r)`
    /// (`r` in cycles per pixel).
    fn filtered(values: &[f64], n: usize, gain: impl Fn(f64) -> f64) -> Vec<f64> {
        let mut spec = forward::<f64>(n, n, |y, row| {
            row.copy_from_slice(&values[y * n..(y + 1) * n])
        });
        for ky in 0..n {
            for kx in 0..spec.half {
                let r = (kx as f64 / n as f64).hypot(signed(ky, n) / n as f64);
                spec.bins[ky * spec.half + kx] *= gain(r);
            }
        }
        let out = spec.inverse();
        let scale = (n * n) as f64;
        out.iter().map(|v| v / scale).collect()
    }

    /// A random-phase copy of `values`: its spectrum's amplitudes with the phases of white noise.
    fn random_phase(values: &[f64], n: usize, seed: u64) -> Vec<f64> {
        let a = forward::<f64>(n, n, |y, row| {
            row.copy_from_slice(&values[y * n..(y + 1) * n])
        });
        let noise = white(n, seed);
        let mut b = forward::<f64>(n, n, |y, row| {
            row.copy_from_slice(&noise[y * n..(y + 1) * n])
        });
        for (x, y) in b.bins.iter_mut().zip(&a.bins) {
            let norm = x.norm();
            *x = if norm > 0.0 { *x / norm * y.norm() } else { *x };
        }
        let out = b.inverse();
        out.iter().map(|v| v / (n * n) as f64).collect()
    }

    /// Random discs of radius 1.5–4 px, 1 on a flat 0 background, covering a few percent.
    fn discs(n: usize, count: usize, seed: u64) -> Vec<f64> {
        let mut rng = SplitMix64::new(seed, 9);
        let mut v = vec![0.0; n * n];
        for _ in 0..count {
            let (cx, cy) = (rng.next_f64() * n as f64, rng.next_f64() * n as f64);
            let r = 1.5 + 2.5 * rng.next_f64();
            for y in 0..n {
                for x in 0..n {
                    // Periodic distance, so the image tiles.
                    let dx = (x as f64 - cx).abs().min(n as f64 - (x as f64 - cx).abs());
                    let dy = (y as f64 - cy).abs().min(n as f64 - (y as f64 - cy).abs());
                    if dx.hypot(dy) <= r {
                        v[y * n + x] = 1.0;
                    }
                }
            }
        }
        v
    }

    #[test]
    fn scales_follow_the_image_size() {
        assert_eq!(structure_scales(256, 256), 5);
        assert_eq!(structure_scales(512, 256), 5);
        assert_eq!(structure_scales(512, 512), 6);
        assert_eq!(structure_scales(63, 1000), 2);
        assert_eq!(structure_scales(16, 16), 1);
        assert_eq!(structure_scales(15, 1000), 0);
        assert_eq!(structure_scales(u32::MAX, u32::MAX), STRUCTURE_MAX_SCALES);
    }

    /// The kurtosis tolerance of Gaussian noise at scale `s` of a 256² image, whose subbands hold
    /// `(256 / 2^s)²` samples. Measured over seeds 1–6, pink noise (power `1/r²`) strays from 3 by
    /// at most 0.03, 0.08, 0.36, 0.63 and 1.51 at scales 0–4.
    fn tolerance(s: usize) -> f64 {
        0.12 * f64::from(1u32 << s)
    }

    #[test]
    fn gaussian_noise_has_kurtosis_3_in_every_subband() {
        let n = 256;
        for seed in [1, 4] {
            let w = white(n, seed);
            // Pink: amplitude 1/r (power 1/r²), the spectrum of many photos.
            let pink = filtered(&w, n, |r| if r > 0.0 { 1.0 / r } else { 0.0 });
            for (name, v) in [("white", w), ("pink", pink)] {
                let st = structure_stats(&grey(&v), n as u32, n as u32).expect("size");
                eprintln!("{name} {seed}: kurtosis {:.3?}", st.kurtosis);
                eprintln!(
                    "{name} {seed}: magnitude correlation {:.3?}",
                    st.magnitude_correlation
                );
                assert_eq!(st.kurtosis.len(), st.scales * STRUCTURE_ORIENTATIONS);
                assert_eq!(st.scales, 5);
                // White noise has so little power at the coarse scales that the smooth
                // component's correction there is of its size: its scales 3 and 4 stray further
                // (measured up to 8.1 on one of six seeds). Photos have far more power there.
                let checked = if name == "white" { 3 } else { st.scales };
                for (i, k) in st.kurtosis.iter().enumerate() {
                    let s = i / STRUCTURE_ORIENTATIONS;
                    if s < checked {
                        assert!(
                            (k - 3.0).abs() < tolerance(s),
                            "{name} subband {i}: kurtosis {k}"
                        );
                    }
                }
                // Measured 0.043–0.098 (white), 0.045–0.068 (pink) over seeds 1–6.
                let g = gaussian_kurtosis_gap(&st);
                assert!(g < 0.12, "{name}: gap to Gaussian {g}");
                // The cosine filters overlap: measured 0.11–0.35 over the scales and seeds.
                for c in &st.magnitude_correlation {
                    assert!((0.0..0.45).contains(c), "{name}: magnitude correlation {c}");
                }
            }
        }
    }

    #[test]
    fn the_border_jump_is_kept_out() {
        // White noise on a ramp of 4 and 1.5 standard deviations: without the periodic component
        // the FFT sees a cliff at the border (measured gap to Gaussian 0.58–0.60 then, 0.05–0.10
        // with it, over seeds 1–6).
        let n = 256;
        let v: Vec<f64> = white(n, 1)
            .iter()
            .enumerate()
            .map(|(i, x)| x + 4.0 * (i % n) as f64 / n as f64 + 1.5 * (i / n) as f64 / n as f64)
            .collect();
        let st = structure_stats(&grey(&v), n as u32, n as u32).expect("size");
        eprintln!("ramp: kurtosis by scale {:.3?}", st.kurtosis_by_scale());
        let g = gaussian_kurtosis_gap(&st);
        assert!(g < 0.2, "ramp plus noise: gap to Gaussian {g}");
    }

    #[test]
    fn sparse_discs_are_far_from_gaussian() {
        let n = 256;
        let d = discs(n, 60, 5);
        let st = structure_stats(&grey(&d), n as u32, n as u32).expect("size");
        let by_scale = st.kurtosis_by_scale();
        eprintln!("discs: kurtosis by scale {by_scale:.2?}");
        // Measured over seeds 1–6: 32–38, 19–23, 11–13, 4.9–6.4, 3.0–4.1 (at the coarse scales
        // the discs, 60 of them, overlap in the filters' footprints and add up towards Gaussian).
        for (s, k) in by_scale.iter().take(3).enumerate() {
            assert!(*k > 8.0, "scale {s}: kurtosis {k}");
        }
        // The same spectrum with random phases: Gaussian, kurtosis 3.
        let rp = random_phase(&d, n, 77);
        let g = structure_stats(&grey(&rp), n as u32, n as u32).expect("size");
        eprintln!(
            "random phase: kurtosis by scale {:.2?}",
            g.kurtosis_by_scale()
        );
        let gap = kurtosis_gap(&st, &g);
        let gap_channels = kurtosis_gap_channels(&st, &g);
        eprintln!(
            "gap {gap:.3} (channels {gap_channels:.3}), to 3: {:.3}; magnitude correlation {:.3?} vs {:.3?}",
            gaussian_kurtosis_gap(&st),
            st.magnitude_correlation,
            g.magnitude_correlation
        );
        // Measured 1.27–1.42 over seeds 1–6.
        assert!(gap > 0.9, "discs vs their random-phase copy: gap {gap}");
        assert!(
            (gap - gap_channels).abs() < 1e-6,
            "grey: channels {gap_channels}"
        );
        assert!(
            (gap - gaussian_kurtosis_gap(&st)).abs() < 0.15,
            "the random-phase copy is Gaussian: {gap} vs {}",
            gaussian_kurtosis_gap(&st)
        );
        assert!(kurtosis_log_ratio(&st, &g) < -0.9, "towards noise");
        // Measured 0.70–0.89 for the discs at scales 0–3, 0.02–0.26 for the copies.
        let mc = magnitude_correlation_gap(&st, &g);
        assert!(mc > 0.3, "magnitude correlation gap {mc}");
        // Gaps: 0 against itself, symmetric.
        assert_eq!(kurtosis_gap(&st, &st), 0.0);
        assert_eq!(kurtosis_gap_channels(&st, &st), 0.0);
        assert_eq!(magnitude_correlation_gap(&st, &st), 0.0);
        assert!((kurtosis_gap(&g, &st) - gap).abs() < 1e-12);
        // Another realisation of the discs is much nearer than the noise.
        let d2 = structure_stats(&grey(&discs(n, 60, 6)), n as u32, n as u32).expect("size");
        let same = kurtosis_gap(&st, &d2);
        eprintln!("discs vs other discs: {same:.3}");
        assert!(same < gap / 3.0, "two disc images: {same} vs noise {gap}");
        let by_scale = kurtosis_gap_by_scale(&st, &g);
        assert_eq!(by_scale.len(), st.scales);
        let mean = by_scale.iter().sum::<f64>() / by_scale.len() as f64;
        assert!(
            (mean - gap).abs() < 1e-9,
            "per-scale gaps average to the gap"
        );
    }

    #[test]
    fn compare_gives_the_verdict_on_shapes() {
        use crate::measure::{StructureVerdict, compare};
        let n = 256;
        let d = discs(n, 60, 5);
        let photo = grey(&d);
        let size = [n as u32; 2];
        let run = |name: &str, c: &[[f32; 3]], c_size: [u32; 2]| {
            let r = compare(&photo, size, c, c_size).expect("size");
            eprintln!(
                "{name}: gap {:.3} (floor {:.3}, Gaussian {:.3}), channels {:.3} ({:.3}), \
                 magnitude {:.3} ({:.3}): {}",
                r.kurtosis_gap,
                r.kurtosis_gap_floor,
                r.kurtosis_gap_gaussian,
                r.kurtosis_gap_channels,
                r.kurtosis_gap_channels_floor,
                r.magnitude_correlation_gap,
                r.magnitude_correlation_gap_floor,
                r.structure_verdict
            );
            r
        };
        // Measured: floor 0.42 (the halves hold some 30 discs each), Gaussian reference 1.56;
        // another realisation 0.06, the random-phase copy 1.56, the discs plus that copy 0.83,
        // a quarter as many discs 1.26 (more kurtotic than the photo).
        let same = run("itself", &photo, size);
        assert_eq!(same.kurtosis_gap, 0.0);
        assert_eq!(same.structure_verdict, StructureVerdict::LikeThePhoto);
        assert!(
            same.kurtosis_gap_floor > 0.0
                && same.kurtosis_gap_floor < same.kurtosis_gap_gaussian / 2.0
        );
        // Another realisation, twice as large (measured on crops).
        let other = grey(&discs(2 * n, 240, 6));
        let r = run("other discs", &other, [2 * n as u32; 2]);
        assert_eq!(r.structure_verdict, StructureVerdict::LikeThePhoto);
        // The photo's spectrum with random phases: Gaussian.
        let rp = random_phase(&d, n, 77);
        let r = run("random phase", &grey(&rp), size);
        assert_eq!(r.structure_verdict, StructureVerdict::NoiseLike);
        // The discs plus their Gaussian copy, of equal power.
        let mix: Vec<f64> = d.iter().zip(&rp).map(|(a, b)| a + b).collect();
        let r = run("mix", &grey(&mix), size);
        assert_eq!(r.structure_verdict, StructureVerdict::SomeShapes);
        // Fewer, so sparser, discs.
        let sparse = grey(&discs(n, 15, 7));
        let r = run("sparser", &sparse, size);
        assert_eq!(r.structure_verdict, StructureVerdict::OtherShapes);
        let r = run("tiny", &photo[..8 * 8], [8, 8]);
        assert_eq!(r.structure_verdict, StructureVerdict::NotMeasured);
    }

    #[test]
    fn colour_channels_are_measured_apart() {
        // Discs in red only, Gaussian noise in green and blue.
        let n = 128;
        let d = discs(n, 20, 8);
        let g = white(n, 9);
        let b = white(n, 10);
        let pixels: Vec<[f32; 3]> = (0..n * n)
            .map(|i| {
                [
                    d[i] as f32,
                    (0.5 + 0.1 * g[i]) as f32,
                    (0.5 + 0.1 * b[i]) as f32,
                ]
            })
            .collect();
        let st = structure_stats(&pixels, n as u32, n as u32).expect("size");
        let k = st.kurtosis_channels_by_scale();
        eprintln!("R {:.2?} G {:.2?} B {:.2?}", k[0], k[1], k[2]);
        // Measured: red 26, 17, 10, 5.2; green and blue within 0.1 of 3 at scales 0–1 (their
        // scale 3 holds 256 samples: up to 4.0).
        assert!(k[0].iter().take(3).all(|&v| v > 8.0), "red {:?}", k[0]);
        for c in [1, 2] {
            assert!(
                k[c].iter().take(2).all(|&v| (v - 3.0).abs() < 0.25),
                "{k:?}"
            );
        }
    }

    #[test]
    fn tiles_pool_their_moments_and_tiny_images_have_none() {
        let n = 256;
        let v = grey(&white(n, 11));
        let st = crop_structure_stats(&v, [256, 256], [128, 128], 4, 2).expect("size");
        assert_eq!(st.scales, 2);
        assert!(
            st.kurtosis.iter().all(|k| (k - 3.0).abs() < 0.2),
            "{:?}",
            st.kurtosis
        );
        let tiny = structure_stats(&v[..8 * 8], 8, 8).expect("size");
        assert_eq!(tiny.scales, 0);
        assert!(tiny.kurtosis.is_empty());
        assert!(kurtosis_gap(&tiny, &st).is_nan());
        let flat = structure_stats(&vec![[0.5; 3]; 64 * 64], 64, 64).expect("size");
        assert!(
            flat.kurtosis.iter().all(|k| k.is_nan()),
            "{:?}",
            flat.kurtosis
        );
        assert!(structure_stats(&v, 255, 256).is_err(), "wrong size");
    }
}
