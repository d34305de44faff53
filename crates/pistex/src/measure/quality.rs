//! Statistics that compare a candidate image with an example (docs/QUALITY.md).

use rustfft::num_complex::Complex;

use super::fft::{forward, signed};
use super::pixels::{check_size, luminance};
use super::spectrum::{band_powers, hann, natural_bands};
use super::structure::{
    StructureStats, crop_structure_stats, gaussian_kurtosis_gap, kurtosis_gap,
    kurtosis_gap_channels, kurtosis_log_ratio, magnitude_correlation_gap, structure_scales,
};
use crate::error::Result;
use crate::params::Window;

/// Power of the luminance in each octave band (Hann-windowed), in dB (`10·log10`), bands 0 to
/// `floor(log2(max(w, h))) − 1`. A band with no power reads −300 dB; a 1×1 image has no bands.
///
/// # Errors
/// [`Error::ExampleSize`](crate::Error::ExampleSize) if `pixels` does not hold `width · height` pixels (at least one).
pub fn band_energies_db(pixels: &[[f32; 3]], width: u32, height: u32) -> Result<Vec<f64>> {
    check_size(pixels, width, height)?;
    let bands = natural_bands(width, height) as usize;
    if bands == 0 {
        return Ok(Vec::new());
    }
    let lum = luminance(pixels);
    let powers = band_powers(&lum, width as usize, height as usize, bands, Window::Hann)?;
    Ok(powers.into_iter().map(to_db).collect())
}

/// Shortest lag, in pixels, that [`periodicity`] considers.
pub(crate) const PERIODICITY_MIN_LAG: f64 = 8.0;
/// Radius in pixels of the box blur whose residual is the high-passed luminance of [`periodicity`].
pub(crate) const PERIODICITY_BLUR_RADIUS: usize = 4;

/// Periodicity: the largest normalized autocorrelation of the high-passed luminance at lags of at
/// least `PERIODICITY_MIN_LAG` px and at most half the image on each axis. 1 means exact
/// repetition; a random texture gives a few hundredths.
///
/// High pass: luminance minus its box blur of radius `PERIODICITY_BLUR_RADIUS` (edges clamped).
/// Autocorrelation: linear (zero-padded FFT), each lag divided by its overlap area, then by the
/// lag-0 value.
///
/// # Errors
/// [`Error::ExampleSize`](crate::Error::ExampleSize) if `pixels` does not hold `width · height` pixels (at least one).
pub fn periodicity(pixels: &[[f32; 3]], width: u32, height: u32) -> Result<f64> {
    check_size(pixels, width, height)?;
    let (w, h) = (width as usize, height as usize);
    let lum = luminance(pixels);
    let r = PERIODICITY_BLUR_RADIUS;
    let blur = blur_rows_transposed(&blur_rows_transposed(&lum, w, h, r), h, w, r);
    let hp: Vec<f32> = lum.iter().zip(&blur).map(|(a, b)| (a - b) as f32).collect();
    let acf = autocorrelation(&hp, w, h);
    let (pw, ph) = (2 * w, 2 * h);
    let zero = f64::from(acf[0]) / (w * h) as f64;
    if zero <= 0.0 {
        return Ok(0.0);
    }
    let mut best = 0.0f64;
    let (mx, my) = (w as i64 / 2, h as i64 / 2);
    for dy in -my..=my {
        for dx in -mx..=mx {
            if ((dx * dx + dy * dy) as f64).sqrt() < PERIODICITY_MIN_LAG {
                continue;
            }
            let ix = dx.rem_euclid(pw as i64) as usize;
            let iy = dy.rem_euclid(ph as i64) as usize;
            let overlap = ((w as i64 - dx.abs()) * (h as i64 - dy.abs())) as f64;
            let r = f64::from(acf[iy * pw + ix]) / overlap / zero;
            best = best.max(r);
        }
    }
    Ok(best)
}

/// The radial rings of [`anisotropy_db`], `[low, high)` in cycles per pixel.
pub(crate) const ANISOTROPY_RINGS: [[f64; 2]; 4] =
    [[0.03, 0.06], [0.06, 0.12], [0.12, 0.25], [0.25, 0.5]];
/// Half-width in degrees of the sectors around the axes and the diagonals of [`anisotropy_db`].
pub(crate) const ANISOTROPY_SECTOR_DEGREES: f64 = 11.25;

/// Axis/diagonal ratio of the luminance power spectrum per ring of `ANISOTROPY_RINGS`, in dB
/// (docs/QUALITY.md): `10·log10(mean power within 11.25° of the axes / mean power within 11.25°
/// of the diagonals)` over the DFT bins of each ring, after removing the mean and applying a 2D
/// Hann window. 0 for an isotropic texture; positive where detail lines up with x and y. A ring
/// with no bins in a sector or no power (tiny images) reads NaN.
///
/// # Errors
/// [`Error::ExampleSize`](crate::Error::ExampleSize) if `pixels` does not hold `width · height` pixels (at least one).
pub fn anisotropy_db(pixels: &[[f32; 3]], width: u32, height: u32) -> Result<[f64; 4]> {
    // Per ring: [axis power, axis bins, diagonal power, diagonal bins].
    let mut acc = [[0.0f64; 4]; 4];
    let sector = ANISOTROPY_SECTOR_DEGREES;
    ring_bins(pixels, width, height, |ring, angle, p| {
        // The angle folded into [0°, 90°]: 0 and 90 are the axes, 45 the diagonals.
        let a = if angle > 90.0 { 180.0 - angle } else { angle };
        if a <= sector || a >= 90.0 - sector {
            acc[ring][0] += p;
            acc[ring][1] += 1.0;
        } else if (a - 45.0).abs() <= sector {
            acc[ring][2] += p;
            acc[ring][3] += 1.0;
        }
    })?;
    Ok(acc.map(|[ap, an, dp, dn]| {
        if an == 0.0 || dn == 0.0 || ap <= 0.0 || dp <= 0.0 {
            f64::NAN
        } else {
            10.0 * ((ap / an) / (dp / dn)).log10()
        }
    }))
}

/// Calls `f(ring, angle, power)` for every DFT bin of the luminance power spectrum (mean removed,
/// 2D Hann window) that falls in a ring of `ANISOTROPY_RINGS`: `angle` in `[0°, 180°)` is the
/// frequency's direction, `atan2(f_y, f_x)` with `y` down as in the image (the half-plane
/// `f_x ≥ 0` of the real spectrum, which holds every direction once).
fn ring_bins(
    pixels: &[[f32; 3]],
    width: u32,
    height: u32,
    mut f: impl FnMut(usize, f64, f64),
) -> Result<()> {
    check_size(pixels, width, height)?;
    let (w, h) = (width as usize, height as usize);
    let lum = luminance(pixels);
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    let (hx, hy) = (hann(w), hann(h));
    let spectrum = forward::<f64>(w, h, |y, row| {
        for (x, v) in row.iter_mut().enumerate() {
            *v = (lum[y * w + x] - mean) * hx[x] * hy[y];
        }
    });
    for ky in 0..h {
        let fy = signed(ky, h) / h as f64;
        for kx in 0..spectrum.half {
            let fx = kx as f64 / w as f64;
            let r = fx.hypot(fy);
            let Some(ring) = ANISOTROPY_RINGS.iter().position(|b| r >= b[0] && r < b[1]) else {
                continue;
            };
            let angle = fy.atan2(fx).to_degrees().rem_euclid(180.0);
            f(
                ring,
                angle,
                spectrum.bins[ky * spectrum.half + kx].norm_sqr(),
            );
        }
    }
    Ok(())
}

/// Direction sectors of [`angular_spectrum`] over `[0°, 180°)`, 22.5° each.
pub(crate) const ANGULAR_SECTORS: usize = 8;

/// The luminance power spectrum by ring and direction (docs/QUALITY.md, "Direction"): per ring of
/// `ANISOTROPY_RINGS`, the mean power of the bins in each of `ANGULAR_SECTORS` sectors of the
/// frequency direction, divided by the sum over the sectors (so a ring's total is 1 and only its
/// angular shape is left), and the texture's dominant direction.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct AngularSpectrum {
    /// `[ring][sector]`: normalised mean power; sector `s` holds frequency directions
    /// `[22.5°·s, 22.5°·(s + 1))`. NaN for a ring without bins in every sector.
    pub rings: [[f64; ANGULAR_SECTORS]; 4],
    /// Direction of the texture's streaks in degrees in `[0, 180)`, from `+x` towards `+y` (down
    /// in the image): perpendicular to the mean direction of its spectral power.
    pub direction_deg: f64,
    /// How directional: `|mean over rings of Σ P e^{2iθ} / Σ P|`, 0 (no preferred direction) to 1
    /// (all power along one direction).
    pub directionality: f64,
}

/// The [`AngularSpectrum`] of an image.
///
/// # Errors
/// [`Error::ExampleSize`](crate::Error::ExampleSize) if `pixels` does not hold `width · height` pixels (at least one).
pub fn angular_spectrum(pixels: &[[f32; 3]], width: u32, height: u32) -> Result<AngularSpectrum> {
    let sector = 180.0 / ANGULAR_SECTORS as f64;
    // Per ring and sector: power, bins; per ring: Σ P cos 2θ, Σ P sin 2θ, Σ P.
    let mut acc = [[[0.0f64; 2]; ANGULAR_SECTORS]; 4];
    let mut moment = [[0.0f64; 3]; 4];
    ring_bins(pixels, width, height, |ring, angle, p| {
        let s = ((angle / sector) as usize).min(ANGULAR_SECTORS - 1);
        acc[ring][s][0] += p;
        acc[ring][s][1] += 1.0;
        let t = (2.0 * angle).to_radians();
        moment[ring][0] += p * t.cos();
        moment[ring][1] += p * t.sin();
        moment[ring][2] += p;
    })?;
    let rings = acc.map(|r| {
        let means = r.map(|[p, n]| if n > 0.0 { p / n } else { f64::NAN });
        let total: f64 = means.iter().sum();
        means.map(|m| if total > 0.0 { m / total } else { f64::NAN })
    });
    let (mut c, mut s, mut n) = (0.0, 0.0, 0.0);
    for [mc, ms, mp] in moment {
        if mp > 0.0 {
            c += mc / mp;
            s += ms / mp;
            n += 1.0;
        }
    }
    let (c, s) = if n > 0.0 { (c / n, s / n) } else { (0.0, 0.0) };
    let spectral = 0.5 * s.atan2(c).to_degrees();
    Ok(AngularSpectrum {
        rings,
        direction_deg: (spectral + 90.0).rem_euclid(180.0),
        directionality: c.hypot(s),
    })
}

/// The angular spectrum error of `b` against `a` (docs/QUALITY.md): the mean over rings and
/// sectors of `|10·log10(b / a)|` of the normalised powers, in dB; sectors without power in
/// either are left out (NaN if none is left).
#[must_use]
pub fn angular_error_db(a: &AngularSpectrum, b: &AngularSpectrum) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for (ra, rb) in a.rings.iter().zip(&b.rings) {
        for (&pa, &pb) in ra.iter().zip(rb) {
            if pa > 0.0 && pb > 0.0 {
                sum += (10.0 * (pb / pa).log10()).abs();
                n += 1;
            }
        }
    }
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// The smallest angle in degrees between two directions of period 180°.
#[must_use]
pub fn direction_difference_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(180.0);
    d.min(180.0 - d)
}

/// Blurs each row of the `w × h` image with a box of radius `r` (clamped) and returns the result
/// transposed (`h × w`), so that two calls blur both axes and restore the layout.
fn blur_rows_transposed(v: &[f64], w: usize, h: usize, r: usize) -> Vec<f64> {
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        let row = &v[y * w..(y + 1) * w];
        let mut prefix = vec![0.0; w + 1];
        for x in 0..w {
            prefix[x + 1] = prefix[x] + row[x];
        }
        for x in 0..w {
            let a = x.saturating_sub(r);
            let b = (x + r + 1).min(w);
            out[x * h + y] = (prefix[b] - prefix[a]) / (b - a) as f64;
        }
    }
    out
}

/// Linear autocorrelation of a `w × h` image: the `2w × 2h` circular autocorrelation of the
/// zero-padded image (unnormalized; lag `(dx, dy)` at index `(dy mod 2h)·2w + (dx mod 2w)`).
fn autocorrelation(v: &[f32], w: usize, h: usize) -> Vec<f32> {
    let (pw, ph) = (2 * w, 2 * h);
    let mut spectrum = forward::<f32>(pw, ph, |y, row| {
        row.fill(0.0);
        if y < h {
            row[..w].copy_from_slice(&v[y * w..(y + 1) * w]);
        }
    });
    for c in &mut spectrum.bins {
        *c = Complex::new(c.norm_sqr(), 0.0);
    }
    let scale = 1.0 / (pw * ph) as f32;
    let mut out = spectrum.inverse();
    for v in &mut out {
        *v *= scale;
    }
    out
}

/// Luminance band energies (dB) of `pixels` measured on `crop`-sized tiles (at most 16, in raster
/// order, powers averaged); the whole image if it is smaller than `crop`.
fn crop_band_energies_db(pixels: &[[f32; 3]], size: [u32; 2], crop: [u32; 2]) -> Result<Vec<f64>> {
    if size[0] < crop[0] || size[1] < crop[1] {
        return band_energies_db(pixels, size[0], size[1]);
    }
    let (w, cw, ch) = (size[0] as usize, crop[0] as usize, crop[1] as usize);
    let bands = natural_bands(crop[0], crop[1]) as usize;
    let mut acc = vec![0.0; bands];
    let mut count = 0.0;
    let mut tile = vec![[0.0f32; 3]; cw * ch];
    'tiles: for ty in 0..size[1] as usize / ch {
        for tx in 0..w / cw {
            if count >= 16.0 {
                break 'tiles;
            }
            for y in 0..ch {
                let row = (ty * ch + y) * w + tx * cw;
                tile[y * cw..(y + 1) * cw].copy_from_slice(&pixels[row..row + cw]);
            }
            let p = band_powers(&luminance(&tile), cw, ch, bands, Window::Hann)?;
            for (a, v) in acc.iter_mut().zip(p) {
                *a += v;
            }
            count += 1.0;
        }
    }
    Ok(acc.into_iter().map(|p| to_db(p / count)).collect())
}

/// Power in dB; a band with no power reads −300 dB.
pub(crate) fn to_db(p: f64) -> f64 {
    if p > 0.0 { 10.0 * p.log10() } else { -300.0 }
}

/// 1-Wasserstein distance between the value distributions of `a` and `b`:
/// `∫₀¹ |F_a⁻¹(u) − F_b⁻¹(u)| du`, exact for the empirical distributions (sizes may differ).
#[must_use]
pub fn wasserstein_1(a: &[f64], b: &[f64]) -> f64 {
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (mut i, mut j) = (0usize, 0usize);
    let mut u = 0.0;
    let mut total = 0.0;
    while i < a.len() && j < b.len() {
        let next_a = (i + 1) as f64 / na;
        let next_b = (j + 1) as f64 / nb;
        let next = next_a.min(next_b);
        total += (next - u) * (a[i] - b[j]).abs();
        u = next;
        if next_a <= next {
            i += 1;
        }
        if next_b <= next {
            j += 1;
        }
    }
    total
}

/// 3×3 covariance of RGB pixels (`f64`).
#[must_use]
pub fn covariance(pixels: &[[f32; 3]]) -> [[f64; 3]; 3] {
    let n = pixels.len() as f64;
    let mut mean = [0.0; 3];
    for p in pixels {
        for k in 0..3 {
            mean[k] += f64::from(p[k]) / n;
        }
    }
    let mut c = [[0.0; 3]; 3];
    for p in pixels {
        for r in 0..3 {
            for s in 0..3 {
                c[r][s] += (f64::from(p[r]) - mean[r]) * (f64::from(p[s]) - mean[s]) / n;
            }
        }
    }
    c
}

/// Relative Frobenius error `‖C_b − C_a‖ / ‖C_a‖` of the RGB covariances (0 if both are zero).
#[must_use]
pub fn covariance_error(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let (ca, cb) = (covariance(a), covariance(b));
    let mut num = 0.0;
    let mut den = 0.0;
    for r in 0..3 {
        for s in 0..3 {
            num += (cb[r][s] - ca[r][s]).powi(2);
            den += ca[r][s].powi(2);
        }
    }
    if den == 0.0 {
        if num == 0.0 { 0.0 } else { f64::INFINITY }
    } else {
        (num / den).sqrt()
    }
}

/// The quality report of [`compare`]: every statistic is 0 for a perfect match (docs/QUALITY.md).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// Per octave band of the photo, candidate minus photo luminance energy in dB.
    pub band_error_db: Vec<f64>,
    /// Mean of `|band_error_db|`.
    pub mean_band_error_db: f64,
    /// Per RGB channel, 1-Wasserstein distance of the value histograms in 0–255 units.
    pub wasserstein: [f64; 3],
    /// Mean of `wasserstein`.
    pub mean_wasserstein: f64,
    /// Relative Frobenius error of the RGB covariance.
    pub covariance_error: f64,
    /// [`periodicity`] of the photo.
    pub periodicity_photo: f64,
    /// [`periodicity`] of the candidate.
    pub periodicity_candidate: f64,
    /// [`anisotropy_db`] of the photo, per ring.
    pub anisotropy_photo_db: [f64; 4],
    /// [`anisotropy_db`] of the candidate, per ring.
    pub anisotropy_candidate_db: [f64; 4],
    /// [`angular_error_db`] of the candidate against the photo.
    pub angular_error_db: f64,
    /// [`AngularSpectrum::direction_deg`] of the photo.
    pub direction_photo_deg: f64,
    /// [`AngularSpectrum::direction_deg`] of the candidate.
    pub direction_candidate_deg: f64,
    /// [`AngularSpectrum::directionality`] of the photo.
    pub directionality_photo: f64,
    /// [`AngularSpectrum::directionality`] of the candidate.
    pub directionality_candidate: f64,
    /// [`super::structure_stats`] of the photo, at the scales of its halves
    /// ([`super::structure_scales`] of `width × height/2`).
    pub structure_photo: StructureStats,
    /// [`super::structure_stats`] of the candidate at the same scales: on photo-sized crops
    /// (raster order, as many as hold about `STRUCTURE_CANDIDATE_PIXELS`, 2 to 16; moments
    /// pooled) if it is at least as large as the photo, else whole.
    pub structure_candidate: StructureStats,
    /// [`super::kurtosis_gap`] (luminance) of the candidate against the photo.
    pub kurtosis_gap: f64,
    /// [`super::kurtosis_gap_channels`] (per RGB channel) of the candidate against the photo.
    pub kurtosis_gap_channels: f64,
    /// [`super::magnitude_correlation_gap`] of the candidate against the photo.
    pub magnitude_correlation_gap: f64,
    /// The floor: [`super::kurtosis_gap`] between the photo's top and bottom halves, each
    /// measured on its own (the natural variation a candidate cannot beat).
    pub kurtosis_gap_floor: f64,
    /// The floor of `kurtosis_gap_channels`.
    pub kurtosis_gap_channels_floor: f64,
    /// The floor of `magnitude_correlation_gap`.
    pub magnitude_correlation_gap_floor: f64,
    /// [`super::gaussian_kurtosis_gap`] of the photo: the kurtosis gap of a Gaussian texture with
    /// the photo's spectrum (kurtosis 3 in every subband), the reference for "noise".
    pub kurtosis_gap_gaussian: f64,
    /// What the kurtosis gap says, against the floor and the Gaussian reference.
    pub structure_verdict: StructureVerdict,
}

/// What [`Comparison::structure_verdict`] says of the candidate's shapes (docs/QUALITY.md, "The
/// statistics"). Serialized in snake case (`"like_the_photo"`, ...).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StructureVerdict {
    /// The kurtosis gap is within the photo's own half-to-half variation: at most
    /// `STRUCTURE_LIKE_FACTOR` times the floor, or the floor plus `STRUCTURE_LIKE_SLACK`.
    LikeThePhoto,
    /// Between that and noise.
    SomeShapes,
    /// As far from the photo as a Gaussian texture with its spectrum (at least
    /// `STRUCTURE_NOISE_FRACTION` of [`Comparison::kurtosis_gap_gaussian`]), and less kurtotic
    /// than the photo: static, no shapes.
    NoiseLike,
    /// Beyond the photo's variation, and more kurtotic than the photo: sharper or sparser shapes
    /// than it has.
    OtherShapes,
    /// The images are too small for the pyramid ([`super::STRUCTURE_MIN_SIZE`]).
    NotMeasured,
}

impl StructureVerdict {
    /// The verdict in words, as `pistex compare` prints it.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::LikeThePhoto => "shapes like the photo",
            Self::SomeShapes => "some shapes",
            Self::NoiseLike => "noise-like, no shapes",
            Self::OtherShapes => "shapes unlike the photo's (sharper or sparser)",
            Self::NotMeasured => "not measured (image too small)",
        }
    }
}

impl std::fmt::Display for StructureVerdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

// The thresholds of the verdict, from `pistex synth PHOTO --size 1024` against each shipped photo
// (docs/QUALITY.md, "Structure"): the Gaussian model's renders score 0.72–1.04 of the Gaussian
// reference (brick 0.61, where the histogram map makes the render's fine scales kurtotic); the
// photos nearest Gaussian (asphalt, rock, sand, wood grain) score within 1.3× their floor or 0.03
// above it, and the photos with objects 1.8–6.9× theirs.

/// [`StructureVerdict::LikeThePhoto`] up to this many times the floor ...
pub(crate) const STRUCTURE_LIKE_FACTOR: f64 = 1.3;
/// ... or up to the floor plus this (photos whose halves agree closely).
pub(crate) const STRUCTURE_LIKE_SLACK: f64 = 0.03;
/// [`StructureVerdict::NoiseLike`] from this fraction of the Gaussian reference's gap.
pub(crate) const STRUCTURE_NOISE_FRACTION: f64 = 0.75;
/// The candidate's structure statistics are measured on about this many pixels of photo-sized
/// crops.
pub(crate) const STRUCTURE_CANDIDATE_PIXELS: u64 = 1 << 20;

/// The verdict on a kurtosis `gap` (and its sign: `log_ratio` < 0 where the candidate is nearer
/// Gaussian than the photo), given the photo's `floor` and the Gaussian reference `gaussian`.
fn structure_verdict(gap: f64, log_ratio: f64, floor: f64, gaussian: f64) -> StructureVerdict {
    if !gap.is_finite() || !floor.is_finite() {
        return StructureVerdict::NotMeasured;
    }
    let like = (STRUCTURE_LIKE_FACTOR * floor).max(floor + STRUCTURE_LIKE_SLACK);
    if gap <= like {
        StructureVerdict::LikeThePhoto
    } else if log_ratio > 0.0 {
        StructureVerdict::OtherShapes
    } else if gap >= STRUCTURE_NOISE_FRACTION * gaussian {
        StructureVerdict::NoiseLike
    } else {
        StructureVerdict::SomeShapes
    }
}

/// The structure fields of [`Comparison`], in its order.
struct Structure {
    photo: StructureStats,
    candidate: StructureStats,
    gap: f64,
    gap_channels: f64,
    magnitude: f64,
    floor: f64,
    floor_channels: f64,
    floor_magnitude: f64,
    gaussian: f64,
    verdict: StructureVerdict,
}

/// The structure statistics of [`compare`].
fn structure(
    photo: &[[f32; 3]],
    photo_size: [u32; 2],
    candidate: &[[f32; 3]],
    candidate_size: [u32; 2],
) -> Result<Structure> {
    let [w, h] = photo_size;
    let half = [w, h / 2];
    let scales = structure_scales(half[0], half[1]);
    let sp = crop_structure_stats(photo, photo_size, photo_size, 1, scales)?;
    let pixels = u64::from(w) * u64::from(h);
    let tiles = STRUCTURE_CANDIDATE_PIXELS
        .div_ceil(pixels.max(1))
        .clamp(2, 16) as usize;
    let sc = crop_structure_stats(candidate, candidate_size, photo_size, tiles, scales)?;
    let n = (w as usize) * (h as usize / 2);
    let (top, bottom) = (&photo[..n], &photo[n..2 * n]);
    let (st, sb) = if n == 0 {
        (sp.clone(), sp.clone())
    } else {
        (
            crop_structure_stats(top, half, half, 1, scales)?,
            crop_structure_stats(bottom, half, half, 1, scales)?,
        )
    };
    let gap = kurtosis_gap(&sp, &sc);
    let floor = if n == 0 {
        f64::NAN
    } else {
        kurtosis_gap(&st, &sb)
    };
    let gaussian = gaussian_kurtosis_gap(&sp);
    Ok(Structure {
        gap,
        gap_channels: kurtosis_gap_channels(&sp, &sc),
        magnitude: magnitude_correlation_gap(&sp, &sc),
        floor,
        floor_channels: kurtosis_gap_channels(&st, &sb),
        floor_magnitude: magnitude_correlation_gap(&st, &sb),
        gaussian,
        verdict: structure_verdict(gap, kurtosis_log_ratio(&sp, &sc), floor, gaussian),
        photo: sp,
        candidate: sc,
    })
}

/// Compares a candidate image (any size) with a photo. Band energies are per-pixel powers in
/// frequency bands defined in cycles per pixel; a candidate at least as large as the photo is
/// measured on photo-sized crops (at most 16, non-overlapping, averaged), so that both are measured
/// through the same window and the same finite extent; a smaller one is measured whole. The
/// structure statistics are measured likewise (see [`Comparison::structure_candidate`]), with the
/// photo's halves as the floor.
///
/// # Errors
/// [`Error::ExampleSize`](crate::Error::ExampleSize) if an image does not hold its size's pixels (at least one).
pub fn compare(
    photo: &[[f32; 3]],
    photo_size: [u32; 2],
    candidate: &[[f32; 3]],
    candidate_size: [u32; 2],
) -> Result<Comparison> {
    check_size(photo, photo_size[0], photo_size[1])?;
    check_size(candidate, candidate_size[0], candidate_size[1])?;
    let a = band_energies_db(photo, photo_size[0], photo_size[1])?;
    let b = crop_band_energies_db(candidate, candidate_size, photo_size)?;
    let n = a.len().min(b.len());
    let band_error_db: Vec<f64> = (0..n).map(|i| b[i] - a[i]).collect();
    let wasserstein =
        [0, 1, 2].map(|k| wasserstein_1(&channel_255(photo, k), &channel_255(candidate, k)));
    let angular_photo = angular_spectrum(photo, photo_size[0], photo_size[1])?;
    let angular_candidate = angular_spectrum(candidate, candidate_size[0], candidate_size[1])?;
    let st = structure(photo, photo_size, candidate, candidate_size)?;
    Ok(Comparison {
        angular_error_db: angular_error_db(&angular_photo, &angular_candidate),
        direction_photo_deg: angular_photo.direction_deg,
        direction_candidate_deg: angular_candidate.direction_deg,
        directionality_photo: angular_photo.directionality,
        directionality_candidate: angular_candidate.directionality,
        mean_band_error_db: band_error_db.iter().map(|e| e.abs()).sum::<f64>() / n.max(1) as f64,
        band_error_db,
        mean_wasserstein: wasserstein.iter().sum::<f64>() / 3.0,
        wasserstein,
        covariance_error: covariance_error(photo, candidate),
        periodicity_photo: periodicity(photo, photo_size[0], photo_size[1])?,
        periodicity_candidate: periodicity(candidate, candidate_size[0], candidate_size[1])?,
        anisotropy_photo_db: anisotropy_db(photo, photo_size[0], photo_size[1])?,
        anisotropy_candidate_db: anisotropy_db(candidate, candidate_size[0], candidate_size[1])?,
        structure_photo: st.photo,
        structure_candidate: st.candidate,
        kurtosis_gap: st.gap,
        kurtosis_gap_channels: st.gap_channels,
        magnitude_correlation_gap: st.magnitude,
        kurtosis_gap_floor: st.floor,
        kurtosis_gap_channels_floor: st.floor_channels,
        magnitude_correlation_gap_floor: st.floor_magnitude,
        kurtosis_gap_gaussian: st.gaussian,
        structure_verdict: st.verdict,
    })
}

/// Channel `k` of RGB pixels in 0–255 units.
#[must_use]
pub fn channel_255(pixels: &[[f32; 3]], k: usize) -> Vec<f64> {
    pixels.iter().map(|p| f64::from(p[k]) * 255.0).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodicity_counts_the_shortest_lag() {
        // White noise plus itself shifted by exactly PERIODICITY_MIN_LAG px: correlated at that lag
        // (≈ 0.5) and at no longer one.
        let (w, h) = (128usize, 128usize);
        let mut rng = crate::noise::SplitMix64::new(0x5EED, 21);
        let noise: Vec<f32> = (0..w * h).map(|_| rng.next_gaussian() as f32).collect();
        let lag = PERIODICITY_MIN_LAG as usize;
        let pixels: Vec<[f32; 3]> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let v = 0.5 + 0.05 * (noise[i] + noise[y * w + (x + lag) % w]);
                [v; 3]
            })
            .collect();
        let p = periodicity(&pixels, w as u32, h as u32).expect("valid");
        // Measured 0.497.
        assert!((0.35..0.65).contains(&p), "periodicity {p}");
    }

    /// A `size²` grey image of gratings whose streaks run along `deg` (from `+x` towards `+y`),
    /// one per ring of `ANISOTROPY_RINGS`, at unrelated phases.
    fn streaks(size: u32, deg: f64) -> Vec<[f32; 3]> {
        let (s, c) = deg.to_radians().sin_cos();
        (0..size * size)
            .map(|i| {
                let (x, y) = (f64::from(i % size), f64::from(i / size));
                // Along the streaks' normal (−sin, cos) the intensity varies.
                let t = -s * x + c * y;
                let v: f64 = [(0.045, 0.3), (0.09, 1.7), (0.18, 2.9), (0.35, 4.1)]
                    .iter()
                    .map(|&(f, phase)| (std::f64::consts::TAU * f * t + phase).sin())
                    .sum();
                [(0.5 + 0.1 * v) as f32; 3]
            })
            .collect()
    }

    #[test]
    fn angular_spectrum_finds_the_direction_of_streaks() {
        for deg in [0.0, 30.0, 75.0, 120.0, 167.0] {
            let a = angular_spectrum(&streaks(256, deg), 256, 256).expect("size");
            let d = direction_difference_deg(a.direction_deg, deg);
            eprintln!(
                "streaks at {deg}°: {:.3}°, directionality {:.3}",
                a.direction_deg, a.directionality
            );
            assert!(d <= 1.0, "streaks at {deg}°: found {:.2}°", a.direction_deg);
            assert!(
                a.directionality > 0.8,
                "directionality {}",
                a.directionality
            );
            // Each ring's power sits in the sector of the streaks' normal.
            let normal = ((deg + 90.0).rem_euclid(180.0) / 22.5) as usize;
            for ring in &a.rings {
                let top = (0..ANGULAR_SECTORS)
                    .max_by(|&i, &j| ring[i].total_cmp(&ring[j]))
                    .expect("sectors");
                let near = [normal, (normal + 1) % 8, (normal + 7) % 8];
                assert!(
                    near.contains(&top),
                    "{deg}°: peak in sector {top}, normal in {normal}"
                );
            }
        }
        // Rotating the streaks by 45° moves every ring's power by two sectors: the error is large.
        let a = angular_spectrum(&streaks(256, 30.0), 256, 256).expect("size");
        let b = angular_spectrum(&streaks(256, 75.0), 256, 256).expect("size");
        assert!(
            angular_error_db(&a, &b) > 5.0,
            "{}",
            angular_error_db(&a, &b)
        );
        assert_eq!(angular_error_db(&a, &a), 0.0, "an image against itself");
    }

    #[test]
    fn white_noise_has_a_flat_angular_spectrum() {
        let noise = |seed: u64| {
            let mut rng = crate::noise::SplitMix64::new(seed, 7);
            (0..512 * 512)
                .map(|_| [rng.next_gaussian() as f32; 3])
                .collect::<Vec<_>>()
        };
        // Realisations of white noise differ only by their realisation noise (measured over
        // seeds 1–6 at 512²: error 0.23–0.37 dB between consecutive seeds, directionality
        // 0.002–0.037; the coarsest ring holds the fewest bins).
        let spectra: Vec<AngularSpectrum> = (1..=6)
            .map(|seed| angular_spectrum(&noise(seed), 512, 512).expect("size"))
            .collect();
        for (k, pair) in spectra.windows(2).enumerate() {
            let e = angular_error_db(&pair[0], &pair[1]);
            eprintln!(
                "white noise {} vs {}: {e:.3} dB, directionality {:.4}",
                k + 1,
                k + 2,
                pair[0].directionality
            );
            assert!(e < 0.55, "white noise against white noise: {e} dB");
            assert!(
                pair[0].directionality < 0.06,
                "directionality {}",
                pair[0].directionality
            );
        }
    }

    #[test]
    fn wasserstein_of_constant_offset_is_the_offset() {
        let a: Vec<f64> = (0..1000).map(|i| f64::from(i % 97)).collect();
        let b: Vec<f64> = a.iter().map(|v| v + 3.5).collect();
        assert!((wasserstein_1(&a, &b) - 3.5).abs() < 1e-9, "offset W1");
        let c: Vec<f64> = a.iter().step_by(3).map(|v| v + 1.0).collect();
        let w = wasserstein_1(&a, &c);
        assert!((w - 1.0).abs() < 0.2, "subsample W1 {w}");
        assert!(wasserstein_1(&a, &a).abs() < 1e-12, "self W1");
    }

    fn noise_image(w: usize, h: usize, period: Option<usize>) -> Vec<[f32; 3]> {
        let mut rng = crate::noise::SplitMix64::new(0x5EED, 21);
        let base: Vec<f32> = (0..w * h).map(|_| rng.next_gaussian() as f32).collect();
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let j = match period {
                    Some(p) => (y % p) * w + (x % p),
                    None => i,
                };
                [0.5 + 0.1 * base[j]; 3]
            })
            .collect()
    }

    #[test]
    fn periodicity_of_repeated_and_random_images() {
        let repeated = noise_image(128, 128, Some(40));
        let p = periodicity(&repeated, 128, 128).expect("size");
        assert!(p > 0.97, "a 40 px repeat must score about 1, got {p}");
        let random = noise_image(128, 128, None);
        let q = periodicity(&random, 128, 128).expect("size");
        // Measured 0.09 on this 128² white noise: the maximum over ~4000 noisy lags.
        assert!(q < 0.15, "white noise periodicity {q}");
    }

    #[test]
    fn white_noise_band_energies_follow_the_band_areas() {
        // White noise of variance σ² spreads its power evenly over the frequency square, and band i
        // covers 3/4 · 4^-i of it: 10·log10(σ² · 3/4 · 4^-i) dB (Hann-windowed, normalised so that
        // white noise keeps its power).
        let a = noise_image(128, 128, None);
        let e = band_energies_db(&a, 128, 128).expect("size");
        for (i, &db) in e.iter().take(3).enumerate() {
            let want = 10.0 * (0.01 * 0.75 * 0.25f64.powi(i as i32)).log10();
            // Bands 0–2 hold 12 288, 3 072 and 768 bins: measured within 0.1 dB.
            assert!((db - want).abs() < 0.3, "band {i}: {db:.2} dB vs {want:.2}");
        }
    }

    #[test]
    fn covariance_error_of_scaled_copy() {
        let a: Vec<[f32; 3]> = (0..500)
            .map(|i| {
                let v = (i as f32 * 0.37).sin();
                [v, 0.5 * v, 0.2 * (i as f32).cos()]
            })
            .collect();
        let b: Vec<[f32; 3]> = a.iter().map(|p| p.map(|v| v * 1.1)).collect();
        // Covariance scales by 1.21: relative error 0.21.
        assert!(
            (covariance_error(&a, &b) - 0.21).abs() < 1e-5,
            "scaled copy"
        );
    }
}
