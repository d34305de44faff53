//! Isotropic noise tiles: white noise filtered in frequency by a radial band-pass (docs/METHOD.md
//! §1.5, docs/FORMAT.md §2b).
//!
//! A Cook–DeRose band is square: its refinement removes the square `|f_x|, |f_y| < 1/4` of low
//! frequencies, not a disc, so a sum of bands has more power along the axes than along the
//! diagonals. This tile is made in the frequency domain instead: the tile's Gaussian values (the
//! same as the first step of a Cook–DeRose tile), their DFT reduced to unit magnitude (the noise's
//! phases) and multiplied by `G(f) = H(|f|) / B(f)`, the inverse DFT. `H` is a raised-cosine band-pass in `log2 |f|` (one octave, half-octave
//! shoulders) and `B` the quadratic B-spline's frequency response, so that the *evaluated* noise has
//! the round spectrum `H²`. The band sits at `[1/8, 1/4]` cycles per coefficient (one octave below
//! the coefficient grid's Nyquist, whose square would clip a round band), so textures read these
//! tiles with two coefficients per pixel in band 0 ([`NoiseKind::density`]): the same taps per
//! pixel as a Cook–DeRose band, a tile that spans half as many pixels.

use std::sync::{Arc, Mutex, PoisonError};

use rustfft::FftPlanner;

use rustfft::num_complex::Complex;

/// Lower edge of the band's nominal octave, in cycles per coefficient (the upper edge is twice it).
pub const ISOTROPIC_BAND_LOW: f64 = 0.125;
/// Half-width of the band's two raised-cosine shoulders, in octaves: the band's amplitude rises
/// from 0 at `log2(f/low) = −S` to 1 at `+S`, and falls from 1 at `1 − S` to 0 at `1 + S`.
pub const ISOTROPIC_SHOULDER: f64 = 0.25;

/// [`isotropic_band`]'s support `[low·2^−S, low·2^(1+S)]` (`S` = [`ISOTROPIC_SHOULDER`], `2^−1/4`
/// and `2^5/4` to 16 digits), widened by a relative 1e−9 on each side.
const SUPPORT: [f64; 2] = [
    ISOTROPIC_BAND_LOW * 0.840_896_415_253_714_5 * (1.0 - 1e-9),
    ISOTROPIC_BAND_LOW * 2.378_414_230_005_442 * (1.0 + 1e-9),
];

/// How a model's noise tiles are made (the model's `noise` field, docs/FORMAT.md §2).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseKind {
    /// The paper's wavelet noise (Cook & DeRose 2005): a square band at `1/4 < |f|∞ < 1/2` cycles
    /// per coefficient, read with one coefficient per pixel in band 0. What files without the
    /// field (format 1) use.
    #[default]
    #[serde(rename = "cook-derose")]
    CookDeRose,
    /// A round band ([`isotropic_band`]) at `[1/8, 1/4]` cycles per coefficient, read with two
    /// coefficients per pixel in band 0. What new analyses use.
    Isotropic,
}

impl NoiseKind {
    /// Every kind's name as the model file and the command line spell it.
    pub const NAMES: [&'static str; 2] = ["cook-derose", "isotropic"];

    /// The name as the model file spells it.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::CookDeRose => "cook-derose",
            Self::Isotropic => "isotropic",
        }
    }

    /// Tile coefficients per exemplar pixel in band 0: band `i` reads its tile at
    /// `(x − ½)·density·2^−i + o_i + φ` (docs/FORMAT.md §3). 1 for Cook–DeRose, 2 for isotropic.
    #[must_use]
    pub const fn density(self) -> f32 {
        match self {
            Self::CookDeRose => 1.0,
            Self::Isotropic => 2.0,
        }
    }
}

impl std::fmt::Display for NoiseKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for NoiseKind {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "cook-derose" => Ok(Self::CookDeRose),
            "isotropic" => Ok(Self::Isotropic),
            _ => Err(format!(
                "unknown noise {s:?}; expected one of {}",
                Self::NAMES.join(", ")
            )),
        }
    }
}

/// The band's amplitude `H(f)` at radius `f` cycles per coefficient (docs/METHOD.md §1.5): a
/// raised cosine in `t = log2(f / ISOTROPIC_BAND_LOW)`, so that bands an octave apart overlap in
/// their shoulders with `H_i² + H_{i+1}² = 1` there.
#[must_use]
pub fn isotropic_band(f: f64) -> f64 {
    // Outside the support `low·2^−S < f < low·2^(1+S)` by a relative margin of 1e−9, far beyond
    // the logarithm's rounding (and for `f ≤ 0`): 0, as the logarithm would give, without
    // computing it (most of a spectrum's bins lie outside any one band).
    if !(SUPPORT[0]..=SUPPORT[1]).contains(&f) && f.is_finite() {
        return 0.0;
    }
    band_by_logarithm(f)
}

/// [`isotropic_band`] from its definition, the logarithm at every frequency.
fn band_by_logarithm(f: f64) -> f64 {
    if f <= 0.0 {
        return 0.0;
    }
    let s = ISOTROPIC_SHOULDER;
    let t = (f / ISOTROPIC_BAND_LOW).log2();
    let quarter = std::f64::consts::FRAC_PI_2;
    if t <= -s || t >= 1.0 + s {
        0.0
    } else if t < s {
        (quarter * (t + s) / (2.0 * s)).sin()
    } else if t <= 1.0 - s {
        1.0
    } else {
        (quarter * (t - (1.0 - s)) / (2.0 * s)).cos()
    }
}

/// The quadratic B-spline's frequency response `sinc³(f) = (sin(πf)/(πf))³` on one axis, `f` in
/// cycles per coefficient.
#[must_use]
pub fn spline_response(f: f64) -> f64 {
    if f == 0.0 {
        return 1.0;
    }
    let x = std::f64::consts::PI * f;
    (x.sin() / x).powi(3)
}

/// What every filtered tile of one white noise shares (docs/FORMAT.md §2b): the noise's DFT reduced
/// to unit magnitude (its phases), and per bin the radial band amplitude `H(|f|)`, the spline
/// response `B(f)` and the direction `θ` of the first two axes' frequency. A directional model
/// builds one tile per band from the same seed; with this computed once, each of them pays only its
/// angular profile and the inverse transform.
pub(super) struct Spectrum {
    n: usize,
    dims: u32,
    unit: Vec<Complex<f64>>,
    band: Vec<f64>,
    response: Vec<f64>,
    theta: Vec<f64>,
    /// The angular profiles' harmonics at the bins inside the band, computed on first use by a
    /// directional tile (see [`Harmonics`]).
    harmonics: Mutex<Option<Arc<Harmonics>>>,
}

/// `cos 2kθ` and `sin 2kθ`, `k = 1..=count`, at every bin with a non-zero band amplitude, in bin
/// order (`values[2·(count·j + k − 1)]` and the next entry for the `j`-th such bin): what
/// [`angular_power`] computes per bin, shared by every directional tile of one spectrum.
struct Harmonics {
    count: usize,
    values: Vec<f64>,
}

impl Spectrum {
    /// The spectrum of `white` (`n^dims` values, x fastest).
    pub(super) fn of(white: &[f64], n: usize, dims: u32) -> Self {
        let mut unit: Vec<Complex<f64>> = white.iter().map(|&v| Complex::new(v, 0.0)).collect();
        let forward = FftPlanner::<f64>::new().plan_fft_forward(n);
        along_axes(&mut unit, n, dims, |line| forward.process(line));
        // Frequency of index k on one axis, in cycles per coefficient, in [−1/2, 1/2).
        let freq = |k: usize| {
            if 2 * k >= n {
                k as f64 / n as f64 - 1.0
            } else {
                k as f64 / n as f64
            }
        };
        let len = unit.len();
        let (mut band, mut response, mut theta) = (
            Vec::with_capacity(len),
            Vec::with_capacity(len),
            Vec::with_capacity(len),
        );
        // The response on one axis depends only on that axis's index: one table of `n` values.
        let axis_response: Vec<f64> = (0..n).map(|k| spline_response(freq(k))).collect();
        for (i, v) in unit.iter_mut().enumerate() {
            let mut rest = i;
            let mut r2 = 0.0;
            let mut r = 1.0;
            // The first two axes' frequencies: the direction of a 2D profile.
            let mut f2 = [0.0f64; 2];
            for a in 0..dims as usize {
                let f = freq(rest % n);
                r2 += f * f;
                r *= axis_response[rest % n];
                rest /= n;
                if let Some(slot) = f2.get_mut(a) {
                    *slot = f;
                }
            }
            band.push(isotropic_band(r2.sqrt()));
            response.push(r);
            theta.push(f2[1].atan2(f2[0]));
            // Unit magnitude, the white noise's phase: every tile then has exactly the spectrum
            // `G²`, with no realisation noise in its amplitudes (a random-phase tile). One tile
            // serves every band, so its amplitudes' fluctuations would not average out over a
            // render: with them, seed 1's tile read up to +0.9 dB axis/diagonal (docs/METHOD.md
            // §1.5).
            let magnitude = v.norm();
            if magnitude > 0.0 {
                *v /= magnitude;
            }
        }
        Self {
            n,
            dims,
            unit,
            band,
            response,
            theta,
            harmonics: Mutex::new(None),
        }
    }

    /// The harmonics up to `count` at least (computed once per spectrum for the largest count
    /// asked for so far).
    fn harmonics(&self, count: usize) -> Arc<Harmonics> {
        let mut cached = self
            .harmonics
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        if let Some(h) = cached.as_ref().filter(|h| h.count >= count) {
            return Arc::clone(h);
        }
        let mut values = Vec::new();
        for (&band, &theta) in self.band.iter().zip(&self.theta) {
            if band > 0.0 {
                values.extend((0..count).flat_map(|k| {
                    let (c, s) = harmonic(theta, k);
                    [c, s]
                }));
            }
        }
        let h = Arc::new(Harmonics { count, values });
        *cached = Some(Arc::clone(&h));
        h
    }
}

/// `(cos 2(k + 1)θ, sin 2(k + 1)θ)`: harmonic `k + 1` of an angular profile.
#[inline]
fn harmonic(theta: f64, k: usize) -> (f64, f64) {
    let t = 2.0 * (k + 1) as f64 * theta;
    (t.cos(), t.sin())
}

/// The filtered tile of `spectrum`'s edge `n` on its `dims` axes: the real part of
/// `IDFT(phase(DFT(white)) · G) / sqrt(n^dims)` (unnormalised transforms), rounded to `f32`, where
/// `phase(F) = F/|F|` and `G = H/B`. The `sqrt(n^dims)` is the typical magnitude of a unit white
/// noise's DFT bin, so the tile's variance is the mean of `G²` over the bins (about 0.2 in 2D),
/// of the order of a Cook–DeRose tile's, and band weights of the two kinds are alike.
pub(super) fn filter(spectrum: &Spectrum) -> Vec<f32> {
    filter_f64(spectrum, None)
        .into_iter()
        .map(|v| v as f32)
        .collect()
}

/// [`filter`] before the rounding to `f32`, with `G` times `sqrt(angular_power(profile, θ))` when
/// a profile is given (2D only; docs/FORMAT.md §2c).
pub(super) fn filter_f64(spectrum: &Spectrum, profile: Option<&[f32]>) -> Vec<f64> {
    let Spectrum { n, dims, .. } = *spectrum;
    let harmonics = profile.map(|p| (p, spectrum.harmonics(p.len() / 2)));
    // The next in-band bin's harmonics.
    let mut at = 0;
    let mut data: Vec<Complex<f64>> = spectrum
        .unit
        .iter()
        .zip(&spectrum.band)
        .zip(&spectrum.response)
        .map(|((&unit, &band), &response)| {
            let shape = match &harmonics {
                Some((p, h)) if band > 0.0 => {
                    let row = &h.values[2 * h.count * at..];
                    at += 1;
                    power_of(p, |k| (row[2 * k], row[2 * k + 1])).sqrt()
                }
                _ => 1.0,
            };
            unit * (band * shape / response)
        })
        .collect();
    let inverse = FftPlanner::<f64>::new().plan_fft_inverse(n);
    along_axes(&mut data, n, dims, |line| inverse.process(line));
    let norm = 1.0 / (data.len() as f64).sqrt();
    data.iter().map(|v| v.re * norm).collect()
}

/// The angular power profile of a band (docs/FORMAT.md §2c): `exp(Σ_k a_k cos 2kθ + b_k sin 2kθ)`
/// for `profile = [a_1, b_1, a_2, b_2, …]` at frequency direction `θ` (radians, from `+x` towards
/// `+y`). 1 for an empty profile. Even harmonics only, so `θ` and `θ + π` (a real noise's `f` and
/// `−f`) get the same power.
#[must_use]
pub fn angular_power(profile: &[f32], theta: f64) -> f64 {
    power_of(profile, |k| harmonic(theta, k))
}

/// [`angular_power`] with harmonic `k + 1`'s `(cos, sin)` from `harmonic(k)`.
#[inline]
fn power_of(profile: &[f32], harmonic: impl Fn(usize) -> (f64, f64)) -> f64 {
    let mut l = 0.0;
    for (k, ab) in profile.chunks_exact(2).enumerate() {
        let (c, s) = harmonic(k);
        l += f64::from(ab[0]) * c + f64::from(ab[1]) * s;
    }
    l.exp()
}

/// Applies `fft` to every line of `data` (`n^dims`, x fastest) along every axis in turn.
fn along_axes(
    data: &mut [Complex<f64>],
    n: usize,
    dims: u32,
    mut fft: impl FnMut(&mut [Complex<f64>]),
) {
    let mut line = vec![Complex::new(0.0, 0.0); n];
    for axis in 0..dims {
        let stride = n.pow(axis);
        for start in line_starts(n, dims as usize, axis as usize) {
            for (k, v) in line.iter_mut().enumerate() {
                *v = data[start + k * stride];
            }
            fft(&mut line);
            for (k, v) in line.iter().enumerate() {
                data[start + k * stride] = *v;
            }
        }
    }
}

/// Starting indices of every line along `axis` in a `n^dims` array (x fastest).
pub(super) fn line_starts(n: usize, dims: usize, axis: usize) -> Vec<usize> {
    let len = n.pow(dims as u32);
    let stride = n.pow(axis as u32);
    (0..len)
        .filter(|i| (i / stride).is_multiple_of(n))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_model_files() {
        for kind in [NoiseKind::CookDeRose, NoiseKind::Isotropic] {
            let json = serde_json::to_string(&kind).expect("serializes");
            assert_eq!(
                json,
                format!("\"{}\"", kind.name()),
                "serde name of {kind:?}"
            );
            assert_eq!(
                kind.name().parse::<NoiseKind>(),
                Ok(kind),
                "FromStr of {kind:?}"
            );
        }
    }

    /// The early exit outside the support changes no value: a dense sweep, the support's ends and
    /// their neighbouring floats, and non-finite input.
    #[test]
    fn isotropic_band_is_the_logarithmic_definition() {
        let ends = [
            ISOTROPIC_BAND_LOW * 2f64.powf(-ISOTROPIC_SHOULDER),
            ISOTROPIC_BAND_LOW * 2f64.powf(1.0 + ISOTROPIC_SHOULDER),
        ];
        for (end, bound) in ends.iter().zip(SUPPORT) {
            assert!(
                (end / bound - 1.0).abs() < 2e-9,
                "support end {end} vs {bound}"
            );
        }
        let mut fs: Vec<f64> = (0..200_000).map(|i| f64::from(i) * 2e-6).collect();
        for &e in ends.iter().chain(&SUPPORT) {
            let mut v = e;
            for _ in 0..64 {
                v = f64::from_bits(v.to_bits() - 1);
            }
            for _ in 0..128 {
                fs.push(v);
                v = f64::from_bits(v.to_bits() + 1);
            }
        }
        fs.extend([
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -0.0,
            1e300,
            5e-324,
        ]);
        for f in fs {
            let (got, want) = (isotropic_band(f), band_by_logarithm(f));
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "f = {f:e}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn shoulders_of_neighbouring_bands_sum_to_one_in_power() {
        // H_i(f) = H(f·2^i): band i+1 is band i an octave lower. In the overlap their squares sum
        // to 1; elsewhere at most one of them is non-zero inside the band's support.
        for k in 0..200 {
            let f = 0.09 + 0.002 * f64::from(k);
            let (a, b) = (isotropic_band(f), isotropic_band(2.0 * f));
            if a > 0.0 && b > 0.0 {
                assert!((a * a + b * b - 1.0).abs() < 1e-12, "f = {f}: {a}² + {b}²");
            }
        }
        // The flat top and the support, from the definition in closed form.
        assert_eq!(
            isotropic_band(0.125 * 2f64.powf(0.5)),
            1.0,
            "middle of the octave"
        );
        assert_eq!(
            isotropic_band(0.125 * 2f64.powf(-0.26)),
            0.0,
            "below the lower shoulder"
        );
        assert_eq!(
            isotropic_band(0.25 * 2f64.powf(0.26)),
            0.0,
            "above the upper shoulder"
        );
        let edge = isotropic_band(0.125);
        assert!(
            (edge * edge - 0.5).abs() < 1e-12,
            "half power at the octave's edge: {edge}"
        );
    }

    #[test]
    fn spline_response_is_the_transform_of_the_quadratic_b_spline() {
        // Reference: numerical Fourier integral of the quadratic B-spline (support [−1.5, 1.5]).
        let b = |x: f64| {
            let a = x.abs();
            if a < 0.5 {
                0.75 - a * a
            } else if a < 1.5 {
                0.5 * (1.5 - a).powi(2)
            } else {
                0.0
            }
        };
        for f in [0.0, 0.1, 0.25, 0.4, 0.5] {
            let steps = 30_000;
            let h = 3.0 / f64::from(steps);
            let integral: f64 = (0..steps)
                .map(|k| {
                    let x = -1.5 + (f64::from(k) + 0.5) * h;
                    b(x) * (2.0 * std::f64::consts::PI * f * x).cos() * h
                })
                .sum();
            assert!(
                (integral - spline_response(f)).abs() < 1e-6,
                "f = {f}: integral {integral}, sinc³ {}",
                spline_response(f)
            );
        }
    }

    /// A directional tile's filter from the spectrum's cached harmonics has the bits of one that
    /// evaluates `angular_power` at each bin, whether the cache was made for fewer harmonics
    /// (and grows), for as many, or for more.
    #[test]
    fn cached_harmonics_give_the_angular_power_bits() {
        let n = 32usize;
        let mut rng = crate::noise::SplitMix64::new(0x5EED, 1);
        let white: Vec<f64> = (0..n * n).map(|_| rng.next_gaussian()).collect();
        let spectrum = Spectrum::of(&white, n, 2);
        let direct = |p: &[f32]| {
            let mut data: Vec<Complex<f64>> = (0..spectrum.unit.len())
                .map(|i| {
                    let band = spectrum.band[i];
                    let shape = if band > 0.0 {
                        angular_power(p, spectrum.theta[i]).sqrt()
                    } else {
                        1.0
                    };
                    spectrum.unit[i] * (band * shape / spectrum.response[i])
                })
                .collect();
            let inverse = FftPlanner::<f64>::new().plan_fft_inverse(n);
            along_axes(&mut data, n, 2, |line| inverse.process(line));
            let norm = 1.0 / (data.len() as f64).sqrt();
            data.iter().map(|v| v.re * norm).collect::<Vec<f64>>()
        };
        let short = [0.7f32, -0.2];
        let long = [-0.6f32, 0.1, -0.35, 0.02, 0.05, -0.03, 0.0, 0.01];
        for profile in [&short[..], &long[..], &short[..], &long[..]] {
            let got = filter_f64(&spectrum, Some(profile));
            let want = direct(profile);
            let same = got
                .iter()
                .zip(&want)
                .all(|(g, w)| g.to_bits() == w.to_bits());
            assert!(same, "{} harmonics: the tiles differ", profile.len() / 2);
        }
    }

    #[test]
    fn filter_matches_a_naive_dft_on_a_small_tile() {
        // A separate, naive O(N²) DFT of an 8² tile against the axis-by-axis FFT.
        let n = 8usize;
        let mut rng = crate::noise::SplitMix64::new(0x5EED, 1);
        let white: Vec<f64> = (0..n * n).map(|_| rng.next_gaussian()).collect();
        let got = filter(&Spectrum::of(&white, n, 2));
        let freq = |k: usize| {
            if 2 * k >= n {
                k as f64 / n as f64 - 1.0
            } else {
                k as f64 / n as f64
            }
        };
        let tau = 2.0 * std::f64::consts::PI;
        for y in 0..n {
            for x in 0..n {
                let mut acc = 0.0;
                for ky in 0..n {
                    for kx in 0..n {
                        let (fx, fy) = (freq(kx), freq(ky));
                        let g = isotropic_band((fx * fx + fy * fy).sqrt())
                            / (spline_response(fx) * spline_response(fy));
                        // Σ_p w(p) e^{−iτk·p/n}, then e^{+iτk·x/n}: real part of the product.
                        let (mut re, mut im) = (0.0, 0.0);
                        for py in 0..n {
                            for px in 0..n {
                                let a = -tau * (kx * px + ky * py) as f64 / n as f64;
                                re += white[py * n + px] * a.cos();
                                im += white[py * n + px] * a.sin();
                            }
                        }
                        let m = re.hypot(im);
                        let (re, im) = if m > 0.0 { (re / m, im / m) } else { (re, im) };
                        let b = tau * (kx * x + ky * y) as f64 / n as f64;
                        acc += g * (re * b.cos() - im * b.sin());
                    }
                }
                let want = acc / n as f64;
                let have = f64::from(got[y * n + x]);
                assert!((want - have).abs() < 1e-6, "({x}, {y}): {have} vs {want}");
            }
        }
    }
}
