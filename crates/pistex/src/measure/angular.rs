//! The angular profile of each band of an example (docs/METHOD.md §16): how its power depends on
//! the frequency's direction, fitted as a few even harmonics of the log power.

use nalgebra::{DMatrix, DVector};

use super::fft::{forward, signed};
use super::large::{LargePlan, LargeSpectra};
use super::spectrum::hann;
use crate::error::{Error, Result};
use crate::model::Anisotropy;
use crate::noise::{ISOTROPIC_BAND_LOW, ISOTROPIC_SHOULDER, isotropic_band};
use crate::params::Window;

/// The test that makes a band directional (docs/METHOD.md §16.2): its harmonics' `Σ r²/v` (`r²`
/// the squared amplitude of harmonic `k`, `v` the estimated variance of its coefficients) must
/// exceed the upper quantile of χ² with `2K` degrees of freedom at this many standard normal
/// deviations (4: a 0.003 % chance that an isotropic band passes, were the variances exact; they are estimates, so the margin is wide).
pub(crate) const BAND_TEST_Z: f64 = 4.0;

/// Shrinkage of a directional band's harmonics (docs/METHOD.md §16.2): each is scaled by
/// `max(0, 1 − T·v/r²)`. `T = 2` removes the expected noise power (`E[r²] = r_true² + 2v`), so
/// that harmonics lost in the noise go and the others keep their size.
pub(crate) const SHRINK_THRESHOLD: f64 = 2.0;

/// The strength a photo's profile needs somewhere to count as directional (docs/METHOD.md §16.2):
/// at least one band whose fitted profile (after [`SHRINK_THRESHOLD`]'s shrinkage) changes its
/// power by this many dB between directions (13 dB, a factor 20). The grain of wood, ripples and
/// bark measures 15.9–19.5 dB in its strongest band; the isotropic photos of `testdata/` (their
/// oblique lighting and few large grains) at most 10.8 dB.
pub(crate) const MIN_CONTRAST_DB: f64 = 13.0;

/// Variance inflation of a windowed periodogram's log power: the 2D Hann window's equivalent noise
/// bandwidth (1.5 bins per axis) makes neighbouring bins correlated, so `n` bins carry about
/// `n / 2.25` independent values.
const HANN_INFLATION: f64 = 2.25;

/// What the fit measured of one band: its direction-sector log powers and their weights, before
/// and after the fit.
#[derive(Clone, Debug)]
pub struct BandProfile {
    /// Per direction sector of [`profile_sectors`] (`None`: no DFT bin of the band in it): the
    /// natural log of the band-weighted mean power and the effective number of bins.
    pub sectors: Vec<Option<(f64, f64)>>,
    /// The fitted coefficients `[a_1, b_1, …]` after shrinkage.
    pub coefficients: Vec<f64>,
    /// Per harmonic: the squared amplitude `r²` of the unshrunk fit and the estimated variance `v`
    /// of its coefficients (`r²/v` is about χ²₂ for an isotropic photo).
    pub harmonics: Vec<(f64, f64)>,
}

/// Number of direction sectors over `[0°, 180°)` the fit of `harmonics` harmonics uses: 5° each,
/// or finer for more than 6 harmonics (six sectors per period of the highest one).
#[must_use]
pub fn profile_sectors(harmonics: usize) -> usize {
    36.max(6 * harmonics)
}

/// The model's angular profiles from [`band_profiles`]: each band's kept coefficients as `f32`,
/// scaled down if need be to [`Anisotropy::MAX_LOG_RANGE`], without trailing removed harmonics or
/// isotropic bands. `None` when every band comes out isotropic, or when no band's profile reaches
/// `MIN_CONTRAST_DB` (13 dB) (docs/METHOD.md §16.2).
#[must_use]
pub fn fit_anisotropy(profiles: &[BandProfile]) -> Option<Anisotropy> {
    let strongest = profiles
        .iter()
        .map(|p| contrast_db(&p.coefficients))
        .fold(0.0, f64::max);
    if strongest < MIN_CONTRAST_DB {
        return None;
    }
    let mut out = limit_range(Anisotropy {
        bands: profiles
            .iter()
            .map(|p| p.coefficients.iter().map(|&v| v as f32).collect())
            .collect(),
    });
    // Only what the fit kept: trailing removed harmonics and isotropic bands are left out.
    for b in &mut out.bands {
        while b.len() >= 2 && b[b.len() - 2..].iter().all(|&v| v == 0.0) {
            b.truncate(b.len() - 2);
        }
    }
    while out.bands.last().is_some_and(Vec::is_empty) {
        out.bands.pop();
    }
    (!out.is_isotropic()).then_some(out)
}

/// The contrast of a band's log-power profile `coefficients` (`[a_1, b_1, …]`): its highest over
/// its lowest power between directions, in dB, sampled every ¼°.
fn contrast_db(coefficients: &[f64]) -> f64 {
    if coefficients.iter().all(|&v| v == 0.0) {
        return 0.0;
    }
    let steps = 720;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for j in 0..steps {
        let theta = (j as f64 + 0.5) / steps as f64 * std::f64::consts::PI;
        let l: f64 = coefficients
            .chunks_exact(2)
            .enumerate()
            .map(|(k, ab)| {
                let t = 2.0 * (k + 1) as f64 * theta;
                ab[0] * t.cos() + ab[1] * t.sin()
            })
            .sum();
        lo = lo.min(l);
        hi = hi.max(l);
    }
    (hi - lo) * 10.0 / std::f64::consts::LN_10
}

/// Measures and fits the angular profile of `bands` bands to the channels `values` (each `width × height`,
/// row-major; the Gaussianised channels of the analysis): the channels' power spectra are summed
/// (one shape per band, shared by the channels), each DFT bin of radius at most ½ cycle per pixel
/// is given to band `i` with weight `H(r / s_i)²` (the band's radial amplitude, `s_i = density·2^−i`
/// coefficients per pixel), and per band the log of the weighted mean power per direction sector is
/// fitted by weighted least squares with `1, cos 2kθ, sin 2kθ` (`k ≤ harmonics`), each sector
/// weighted by its effective number of bins; every harmonic is then shrunk by its estimated noise
/// (`BAND_TEST_Z`, `SHRINK_THRESHOLD`). [`fit_anisotropy`] turns the result into a model's profiles
/// (or none, below `MIN_CONTRAST_DB`).
///
/// # Errors
/// [`Error::InvalidParam`] if a channel does not hold `width · height` values.
pub fn band_profiles(
    values: &[Vec<f64>],
    width: usize,
    height: usize,
    bands: usize,
    density: f64,
    window: Window,
    harmonics: usize,
) -> Result<Vec<BandProfile>> {
    if values.iter().any(|v| v.len() != width * height) || width * height == 0 {
        return Err(Error::InvalidParam {
            name: "values",
            value: (width * height) as f64,
            range: "width · height values per channel, at least one",
        });
    }
    let (wx, wy, inflation) = if window == Window::None {
        (vec![1.0; width], vec![1.0; height], 1.0)
    } else {
        (hann(width), hann(height), HANN_INFLATION)
    };
    let power = summed_power(values, width, height, &wx, &wy);
    let acc = sector_sums(
        &power,
        width,
        height,
        bands,
        density,
        profile_sectors(harmonics),
    );
    Ok(acc
        .iter()
        .map(|band| finish(band, inflation, harmonics))
        .collect())
}

/// The channels' periodograms (each channel mean-free and windowed by `wx · wy`), summed, on the
/// half plane `k_x ≥ 0`: `width / 2 + 1` bins per row, `height` rows.
fn summed_power(
    values: &[Vec<f64>],
    width: usize,
    height: usize,
    wx: &[f64],
    wy: &[f64],
) -> Vec<f64> {
    let half = width / 2 + 1;
    let mut power = vec![0.0f64; half * height];
    for v in values {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let spectrum = forward::<f64>(width, height, |y, row| {
            for (x, r) in row.iter_mut().enumerate() {
                *r = (v[y * width + x] - mean) * wx[x] * wy[y];
            }
        });
        for (p, b) in power.iter_mut().zip(&spectrum.bins) {
            *p += b.norm_sqr();
        }
    }
    power
}

/// Per band and direction sector (of `sectors`): `Σ w·P, Σ w, Σ w²` over the bins of the half-plane
/// `power` ([`summed_power`]) inside the disc of radius ½, band `i` at scale `density·2^−i`.
fn sector_sums(
    power: &[f64],
    width: usize,
    height: usize,
    bands: usize,
    density: f64,
    sectors: usize,
) -> Vec<Vec<[f64; 3]>> {
    let half = width / 2 + 1;
    // Per band and sector: Σ w·P, Σ w, Σ w².
    let mut acc = vec![vec![[0.0f64; 3]; sectors]; bands];
    for ky in 0..height {
        let fy = signed(ky, height) / height as f64;
        for kx in 0..half {
            let fx = kx as f64 / width as f64;
            let r = fx.hypot(fy);
            // The disc inside the pixel grid's Nyquist square: every direction sees the same radii.
            if r == 0.0 || r > 0.5 {
                continue;
            }
            // k_x = 0 with f_y < 0 is the twin of f_y > 0: count each direction once.
            if kx == 0 && fy < 0.0 {
                continue;
            }
            let theta = fy.atan2(fx).rem_euclid(std::f64::consts::PI);
            let s = ((theta / std::f64::consts::PI * sectors as f64) as usize).min(sectors - 1);
            let p = power[ky * half + kx];
            let mut scale = density;
            for band in acc.iter_mut() {
                add_bin(&mut band[s], isotropic_band(r / scale), p);
                scale *= 0.5;
            }
        }
    }
    acc
}

/// Adds a bin of power `p` to a sector's sums `[Σ w·p, Σ w, Σ w²]`, weighted by the band's radial
/// response `h` as `w = h²` (nothing where the band has no response).
#[inline]
fn add_bin(a: &mut [f64; 3], h: f64, p: f64) {
    if h > 0.0 {
        let w = h * h;
        a[0] += w * p;
        a[1] += w;
        a[2] += w * w;
    }
}

/// The profile of one band from its sectors' `[Σ w·P, Σ w, Σ w²]`: the effective count of a sector
/// is `(Σ w)²/Σ w²` divided by `inflation` (times the number of independent periodograms averaged
/// into `P`, folded into `inflation` by the caller).
fn finish(band: &[[f64; 3]], inflation: f64, harmonics: usize) -> BandProfile {
    let sectors: Vec<Option<(f64, f64)>> = band
        .iter()
        .map(|&[wp, w, w2]| (w > 0.0 && wp > 0.0).then(|| ((wp / w).ln(), w * w / w2 / inflation)))
        .collect();
    let (coefficients, harmonics) = fit_harmonics(&sectors, harmonics);
    BandProfile {
        sectors,
        coefficients,
        harmonics,
    }
}

/// [`band_profiles`] of a large photo's channels (docs/METHOD.md §4.4, §16.1) from their averaged
/// periodograms `spectra`, each with its weight (the square of the channel's scale): each band
/// from the windows that measure its octave, bins at most at those windows' Nyquist radius, the
/// sector counts multiplied by the number of independent windows averaged.
pub(crate) fn large_band_profiles(
    plan: &LargePlan,
    spectra: &[(&LargeSpectra, f64)],
    bands: usize,
    density: f64,
    harmonics: usize,
) -> Vec<BandProfile> {
    let sectors = profile_sectors(harmonics);
    // Per spectrum (fine, coarse): each bin's radius, sector and summed power, once.
    let geometry = |coarse: bool| {
        let band = if coarse { plan.split() } else { 0 };
        let (bins, count) = plan.profile_bins(band, spectra);
        let nyquist = plan.nyquist(band);
        let kept: Vec<(f64, usize, f64)> = bins
            .into_iter()
            .filter_map(|(fx, fy, p)| {
                let r = fx.hypot(fy);
                if r == 0.0 || r > nyquist || (fx == 0.0 && fy < 0.0) {
                    return None;
                }
                let theta = fy.atan2(fx).rem_euclid(std::f64::consts::PI);
                let s = ((theta / std::f64::consts::PI * sectors as f64) as usize).min(sectors - 1);
                Some((r, s, p))
            })
            .collect();
        (kept, count)
    };
    let fine = geometry(false);
    let coarse = geometry(true);
    // Band i's amplitude is zero outside these radii (per unit of its scale).
    let (lo, hi) = (
        ISOTROPIC_BAND_LOW * 2f64.powf(-ISOTROPIC_SHOULDER),
        ISOTROPIC_BAND_LOW * 2f64.powf(1.0 + ISOTROPIC_SHOULDER),
    );
    (0..bands)
        .map(|band| {
            let (bins, count) = if band >= plan.split() { &coarse } else { &fine };
            let scale = density * 0.5f64.powi(band as i32);
            let mut acc = vec![[0.0f64; 3]; sectors];
            for &(r, s, p) in bins {
                let f = r / scale;
                if f <= lo || f >= hi {
                    continue;
                }
                add_bin(&mut acc[s], isotropic_band(f), p);
            }
            finish(&acc, HANN_INFLATION / count.max(1.0), harmonics)
        })
        .collect()
}

/// The weighted least-squares fit of `1, cos 2kθ, sin 2kθ` (`k ≤ harmonics`) to the sectors'
/// log powers (each weighted by its effective count, the inverse of its log power's variance),
/// then each harmonic's pair shrunk by `max(0, 1 − T·v/r²)` (`r²` its squared amplitude, `v` the
/// mean variance of its two coefficients, `T` = `SHRINK_THRESHOLD`), all of them zero unless
/// the band passes the χ² test of `BAND_TEST_Z`. Zeros where there are
/// fewer sectors with bins than unknowns (the coarsest bands of a small photo).
fn fit_harmonics(sectors: &[Option<(f64, f64)>], harmonics: usize) -> (Vec<f64>, Vec<(f64, f64)>) {
    let unknowns = 1 + 2 * harmonics;
    let rows: Vec<(f64, f64, f64)> = sectors
        .iter()
        .enumerate()
        .filter_map(|(j, s)| {
            s.map(|(l, n)| {
                let theta = (j as f64 + 0.5) / sectors.len() as f64 * std::f64::consts::PI;
                (theta, l, n)
            })
        })
        .collect();
    let zeros = (
        vec![0.0; 2 * harmonics],
        vec![(0.0, f64::INFINITY); harmonics],
    );
    if rows.len() < 2 * unknowns {
        return zeros;
    }
    let (normal, rhs) = normal_equations(&rows, unknowns);
    let Some(chol) = normal.cholesky() else {
        return zeros;
    };
    let beta = chol.solve(&rhs);
    let cov = chol.inverse();
    let stats: Vec<(f64, f64)> = (0..harmonics)
        .map(|k| {
            let (ia, ib) = (1 + 2 * k, 2 + 2 * k);
            let r2 = beta[ia].powi(2) + beta[ib].powi(2);
            (r2, 0.5 * (cov[(ia, ia)] + cov[(ib, ib)]))
        })
        .collect();
    // The band is directional only if its harmonics together stand out of the estimation noise:
    // Σ r²/v is χ² with 2K degrees of freedom for an isotropic band.
    let chi2: f64 = stats
        .iter()
        .map(|&(r2, v)| if v > 0.0 { r2 / v } else { 0.0 })
        .sum();
    if chi2 < chi2_quantile(2 * harmonics, BAND_TEST_Z) {
        return (zeros.0, stats);
    }
    let coefficients = shrunk(&stats, &beta);
    (coefficients, stats)
}

/// The normal equations `(Σ n·x·xᵀ, Σ n·x·l)` of the weighted least-squares fit of the `unknowns`
/// functions `1, cos 2kθ, sin 2kθ` to the `rows` `(θ, log power l, weight n)`.
fn normal_equations(rows: &[(f64, f64, f64)], unknowns: usize) -> (DMatrix<f64>, DVector<f64>) {
    let basis = |theta: f64, c: usize| {
        if c == 0 {
            1.0
        } else {
            let k = c.div_ceil(2);
            let t = 2.0 * k as f64 * theta;
            if c % 2 == 1 { t.cos() } else { t.sin() }
        }
    };
    let mut normal = DMatrix::<f64>::zeros(unknowns, unknowns);
    let mut rhs = DVector::<f64>::zeros(unknowns);
    for &(theta, l, n) in rows {
        let x: Vec<f64> = (0..unknowns).map(|c| basis(theta, c)).collect();
        for a in 0..unknowns {
            rhs[a] += n * x[a] * l;
            for b in 0..unknowns {
                normal[(a, b)] += n * x[a] * x[b];
            }
        }
    }
    (normal, rhs)
}

/// The harmonics' coefficients of `beta` (the fit's; the constant first), each pair shrunk by
/// `max(0, 1 − T·v/r²)` with its `(r², v)` of `stats`.
fn shrunk(stats: &[(f64, f64)], beta: &DVector<f64>) -> Vec<f64> {
    stats
        .iter()
        .enumerate()
        .flat_map(|(k, &(r2, v))| {
            let (a, b) = (beta[1 + 2 * k], beta[2 + 2 * k]);
            let keep = if r2 > 0.0 {
                (1.0 - SHRINK_THRESHOLD * v / r2).max(0.0)
            } else {
                0.0
            };
            // `+ 0.0` turns a removed negative coefficient's −0 into 0.
            [a * keep + 0.0, b * keep + 0.0]
        })
        .collect()
}

/// The upper `z`-sigma quantile of χ² with `dof` degrees of freedom (Wilson & Hilferty 1931):
/// `ν (1 − 2/(9ν) + z·sqrt(2/(9ν)))³`, within 1 % of the exact value for `ν ≥ 2` at `z = 3.09`.
fn chi2_quantile(dof: usize, z: f64) -> f64 {
    let nu = dof as f64;
    let c = 2.0 / (9.0 * nu);
    nu * (1.0 - c + z * c.sqrt()).powi(3)
}

/// The profile with its coefficients scaled down, if need be, to [`Anisotropy::MAX_LOG_RANGE`].
fn limit_range(mut a: Anisotropy) -> Anisotropy {
    for b in &mut a.bands {
        let range: f64 = b.iter().map(|v| f64::from(v.abs())).sum();
        if range > Anisotropy::MAX_LOG_RANGE {
            let s = Anisotropy::MAX_LOG_RANGE / range * 0.999;
            for v in b.iter_mut() {
                *v = (f64::from(*v) * s) as f32;
            }
        }
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A band profile of these fitted coefficients (sectors and statistics are not read).
    fn profile(coefficients: Vec<f64>) -> BandProfile {
        BandProfile {
            sectors: Vec::new(),
            harmonics: vec![(0.0, 1.0); coefficients.len() / 2],
            coefficients,
        }
    }

    #[test]
    fn contrast_is_the_profiles_range_in_db() {
        // ln A = a cos 2θ spans 2a nepers: 20a / ln 10 dB.
        let a = 0.75;
        let want = 20.0 * a / std::f64::consts::LN_10;
        for c in [vec![a, 0.0], vec![0.0, a], vec![0.0, 0.0, a, 0.0]] {
            let got = contrast_db(&c);
            assert!((got - want).abs() < 1e-3, "{c:?}: {got} dB against {want}");
        }
        assert_eq!(contrast_db(&[0.0; 6]), 0.0, "an isotropic band has none");
    }

    #[test]
    fn a_photo_is_directional_only_where_one_band_is_strong_enough() {
        // Coefficient a of cos 2θ: 8.686·a dB. Just under and just over MIN_CONTRAST_DB.
        let per_db = 20.0 / std::f64::consts::LN_10;
        let weak = MIN_CONTRAST_DB / per_db * 0.98;
        let strong = MIN_CONTRAST_DB / per_db * 1.02;
        let under = [profile(vec![weak, 0.0]), profile(vec![0.0, weak])];
        assert!(fit_anisotropy(&under).is_none(), "every band under the bar");
        // One strong band keeps the weaker bands that the significance test kept.
        let over = [profile(vec![weak, 0.0]), profile(vec![strong, 0.0])];
        let a = fit_anisotropy(&over).expect("one band over the bar");
        assert_eq!(a.bands.len(), 2, "both bands kept");
        assert!(
            (f64::from(a.bands[0][0]) - weak).abs() < 1e-6,
            "{:?}",
            a.bands
        );
    }
}
