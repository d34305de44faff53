//! The structure layer's analysis (docs/METHOD.md §21.1–21.2): the photo's detail band, split
//! from the procedural band by a power-complementary pair, and the band gains that refit the
//! procedural model to the low band.

use crate::color::ColorBasis;
use crate::error::Result;
use crate::example::Example;
use crate::histogram::Ranked;
use crate::measure::fft::{forward, signed};
use crate::measure::{band_of, gaussian_kurtosis_gap, kurtosis_gap, structure_stats};
use crate::model::{Channel, Model, Transfer};
use crate::params::{AnalysisParams, StructureMode};
use crate::structure::{Layer, MAX_LEVELS, MIN_DETAIL_SIZE, Placement};

/// The lattice edge as a share of the detail image's shorter side.
pub(crate) const EDGE_SHARE: f64 = 0.29;
/// The split frequency times the lattice edge: objects smaller than about a third of a patch
/// lie wholly in the detail band.
pub(crate) const SPLIT_TIMES_EDGE: f64 = 1.16;
/// The weight exponent γ.
pub(crate) const SHARPNESS: u32 = 4;
/// The [`kurtosis_ratio`] from which `auto` adds the layer (a Gaussian texture's is about 1).
/// Measured on the shipped photos: asphalt 1.03, wood grain 1.14, sand 1.23, rock 1.36 stay
/// Gaussian; bark 1.84 and 2.22, walnut 1.93, soil 2.24, pebbles 2.67, brick 2.83, gravel 3.06,
/// grass 3.08, flagstone 3.37 and sand ripples 6.90 take the layer.
pub(crate) const AUTO_KURTOSIS_RATIO: f64 = 1.5;

/// The detail band and the layer of `example` for the model `model` (fitted with `basis`), or
/// `None` when `params` leave the layer out (`off`, or `auto` on a photo without structure).
pub(crate) fn layer(
    example: &Example,
    basis: &ColorBasis,
    model: &Model,
    params: &AnalysisParams,
) -> Result<Option<Layer>> {
    let Some(crop) = Crop::decide(example, params)? else {
        return Ok(None);
    };
    let w = example.width();
    let px = example.pixels();
    let n = (crop.size[0] * crop.size[1]) as usize;
    let mut planes = vec![Vec::with_capacity(n); basis.channels()];
    for y in 0..crop.size[1] {
        let row = ((crop.at[1] + y) * w + crop.at[0]) as usize;
        for p in &px[row..row + crop.size[0] as usize] {
            for (c, v) in basis.decorrelate(*p).into_iter().enumerate() {
                planes[c].push(v);
            }
        }
    }
    let (detail, band_gain) = crop.detail(&planes, &model.channels);
    Ok(Some(Layer::new(
        &detail,
        crop.size,
        crop.placement(params),
        band_gain,
    )?))
}

/// The layer of a material (docs/METHOD.md §21.6): the detail band of each of its decorrelated
/// channels `decorrelated` (`w × h` values each, fitted as `channels`), one layer for all of
/// them, or `None` when `params` leave it out. `auto` decides on `albedo`, the map the photo rule
/// ([`kurtosis_ratio`]) is measured on, so that a material takes the layer when its albedo alone
/// would.
pub(crate) fn material_layer(
    albedo: &Example,
    decorrelated: &[Vec<f64>],
    channels: &[Channel],
    params: &AnalysisParams,
) -> Result<Option<Layer>> {
    let Some(crop) = Crop::decide(albedo, params)? else {
        return Ok(None);
    };
    let w = albedo.width();
    let planes: Vec<Vec<f64>> = decorrelated
        .iter()
        .map(|d| {
            (0..crop.size[1])
                .flat_map(|y| {
                    let row = ((crop.at[1] + y) * w + crop.at[0]) as usize;
                    d[row..row + crop.size[0] as usize].iter().copied()
                })
                .collect()
        })
        .collect();
    let (detail, band_gain) = crop.detail(&planes, channels);
    Ok(Some(Layer::grouped(
        &detail,
        crop.size,
        crop.placement(params),
        band_gain,
    )?))
}

/// The central crop the detail is taken from and the lattice it is placed on (docs/METHOD.md
/// §21.1, §21.3).
struct Crop {
    /// The crop's top-left corner in the photo.
    at: [u32; 2],
    /// The detail image's size (a multiple of `2^(levels − 1)`).
    size: [u32; 2],
    edge: f64,
    levels: u32,
    fade: [f32; 2],
}

impl Crop {
    /// The crop of `example` when `params` add a layer to it: `None` for `off`, a photo too small
    /// for a layer, or `auto` on a photo whose crop has no structure ([`kurtosis_ratio`]).
    fn decide(example: &Example, params: &AnalysisParams) -> Result<Option<Self>> {
        if params.structure == StructureMode::Off {
            return Ok(None);
        }
        let Some(crop) = Self::new(example.width(), example.height(), params) else {
            return Ok(None);
        };
        if params.structure == StructureMode::Auto
            && kurtosis_ratio(example, crop.at, crop.size)? < AUTO_KURTOSIS_RATIO
        {
            return Ok(None);
        }
        Ok(Some(crop))
    }

    /// The crop of a `w × h` photo for `params`, `None` when the photo is too small for a layer.
    fn new(w: u32, h: u32, params: &AnalysisParams) -> Option<Self> {
        let cap = params.structure_size;
        let (w0, h0) = (w.min(cap), h.min(cap));
        // In 1/64 px, so that its decimal form in the model file reads back as the same f64.
        let edge = (EDGE_SHARE * f64::from(w0.min(h0)) * 64.0).round() / 64.0;
        // The layer fades over the octave below the level where a mip texel is half a patch edge.
        let end = (edge / 2.0).log2() as f32;
        let levels = ((end.floor() as u32) + 2).min(MAX_LEVELS);
        let end = end.min((levels - 1) as f32);
        let fade = [(end - 1.0).max(0.0), end];
        let step = 1u32 << (levels - 1);
        let (dw, dh) = (w0 / step * step, h0 / step * step);
        if dw < MIN_DETAIL_SIZE || dh < MIN_DETAIL_SIZE || f64::from(dw.min(dh)) < edge {
            return None;
        }
        Some(Self {
            at: [(w - dw) / 2, (h - dh) / 2],
            size: [dw, dh],
            edge,
            levels,
            fade,
        })
    }

    fn placement(&self, params: &AnalysisParams) -> Placement {
        Placement {
            edge: self.edge,
            sharpness: SHARPNESS,
            seed: (params.seed as u32) ^ 0x5354_5255,
            flip: false,
            levels: self.levels,
            fade: self.fade,
        }
    }

    /// The detail band of each channel's crop `planes` in the channel's z (docs/FORMAT.md §5:
    /// Gaussianised by rank, or centred values), and its band gains.
    fn detail(&self, planes: &[Vec<f64>], channels: &[Channel]) -> (Vec<Vec<f32>>, Vec<Vec<f32>>) {
        let [dw, dh] = self.size;
        let split = SPLIT_TIMES_EDGE / self.edge;
        let mut detail = Vec::with_capacity(planes.len());
        let mut band_gain = Vec::with_capacity(planes.len());
        for (d, ch) in planes.iter().zip(channels) {
            let z = match ch.transfer {
                Transfer::Quantiles(_) => Ranked::new(d).gaussianize(),
                Transfer::Gaussian { mean } => d.iter().map(|v| v - f64::from(mean)).collect(),
            };
            let (hi, ratios) = split_bands(&z, dw as usize, dh as usize, split, ch.weights.len());
            detail.push(hi);
            band_gain.push(ratios.iter().map(|r| r.sqrt() as f32).collect());
        }
        (detail, band_gain)
    }
}

#[cfg(test)]
/// The excess kurtosis `E[x⁴]/E[x²]² − 3` of zero-mean values (0 for a Gaussian).
pub(crate) fn excess_kurtosis(v: &[f32]) -> f64 {
    let (m2, m4) = v.iter().fold((0.0f64, 0.0f64), |(a, b), &x| {
        let x2 = f64::from(x) * f64::from(x);
        (a + x2, b + x2 * x2)
    });
    let n = v.len().max(1) as f64;
    let (m2, m4) = (m2 / n, m4 / n);
    if m2 > 0.0 { m4 / (m2 * m2) - 3.0 } else { 0.0 }
}

/// How far the photo's subband kurtosis lies from a Gaussian texture's, in units of its own
/// variation: on the crop at `at` of size `size`, the mean over its top and bottom halves of the
/// gap to a Gaussian (mean `|ln(κ/3)|` over the oriented subbands, luminance,
/// [`crate::measure::gaussian_kurtosis_gap`]) divided by the gap between the halves (the
/// photo's floor). A Gaussian texture gives about 1; edges and blobs give more.
pub(crate) fn kurtosis_ratio(example: &Example, at: [u32; 2], size: [u32; 2]) -> Result<f64> {
    let w = example.width() as usize;
    let (cw, half) = (size[0] as usize, size[1] as usize / 2);
    let rows = |first: usize| -> Vec<[f32; 3]> {
        (0..half)
            .flat_map(|y| {
                let row = (at[1] as usize + first + y) * w + at[0] as usize;
                example.pixels()[row..row + cw].iter().copied()
            })
            .collect()
    };
    let (top, bottom) = (rows(0), rows(half));
    let a = structure_stats(&top, cw as u32, half as u32)?;
    let b = structure_stats(&bottom, cw as u32, half as u32)?;
    let floor = kurtosis_gap(&a, &b);
    let gauss = 0.5 * (gaussian_kurtosis_gap(&a) + gaussian_kurtosis_gap(&b));
    // Halves too small to measure (NaN) count as Gaussian.
    Ok(if floor > 0.0 && gauss.is_finite() {
        gauss / floor
    } else {
        0.0
    })
}

#[cfg(test)]
/// The excess kurtosis of the detail's differences at lags 1, 2, 4 and 8 pixels (x and y
/// averaged): edges and blobs make them heavy-tailed, Gaussian detail keeps them at 0.
pub(crate) fn edge_kurtosis(v: &[f32], w: usize, h: usize) -> [f64; 4] {
    [1usize, 2, 4, 8].map(|s| {
        let mut dx = Vec::with_capacity(w * h);
        let mut dy = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let at = |x: usize, y: usize| v[(y % h) * w + (x % w)];
                dx.push(at(x + s, y) - at(x, y));
                dy.push(at(x, y + s) - at(x, y));
            }
        }
        0.5 * (excess_kurtosis(&dx) + excess_kurtosis(&dy))
    })
}

/// The power-complementary pair at `f_c` cycles per pixel (docs/METHOD.md §21.1): the high-pass
/// share of the power at radial frequency `f`, `sin²(π/2·t)` with `t` rising from 0 to 1 over the
/// octave centred on `f_c` (`|H_lo|² = 1 − |H_hi|²`).
pub(crate) fn high_share(f: f64, fc: f64) -> f64 {
    if f <= 0.0 {
        return 0.0;
    }
    let t = ((f / fc).log2() + 0.5).clamp(0.0, 1.0);
    (std::f64::consts::FRAC_PI_2 * t).sin().powi(2)
}

/// The detail band of `z` (`w × h`, row-major) above `fc`, after removing the smooth component
/// of its border jump (Moisan's periodic-plus-smooth decomposition, so the band is periodic), and
/// per octave band `i < bands` the share of the power the low band keeps (1 beyond the bands the
/// image resolves).
fn split_bands(z: &[f64], w: usize, h: usize, fc: f64, bands: usize) -> (Vec<f32>, Vec<f64>) {
    let mut spec = forward::<f64>(w, h, |y, row| row.copy_from_slice(&z[y * w..(y + 1) * w]));
    // Moisan 2011: the smooth component's spectrum is V(q, r) / (2cos(2πq/w) + 2cos(2πr/h) − 4),
    // V the spectrum of the border jumps.
    let boundary = forward::<f64>(w, h, |y, row| {
        row.fill(0.0);
        let at = |x: usize, y: usize| z[y * w + x];
        for (x, v) in row.iter_mut().enumerate() {
            if y == 0 {
                *v += at(x, h - 1) - at(x, 0);
            }
            if y == h - 1 {
                *v += at(x, 0) - at(x, h - 1);
            }
        }
        row[0] += at(w - 1, y) - at(0, y);
        row[w - 1] += at(0, y) - at(w - 1, y);
    });
    let tau = std::f64::consts::TAU;
    let mut low = vec![0.0f64; bands];
    let mut all = vec![0.0f64; bands];
    let half = spec.half;
    for ky in 0..h {
        for kx in 0..half {
            let k = ky * half + kx;
            let denom = 2.0 * (tau * kx as f64 / w as f64).cos()
                + 2.0 * (tau * ky as f64 / h as f64).cos()
                - 4.0;
            if denom != 0.0 {
                spec.bins[k] -= boundary.bins[k] / denom;
            } else {
                spec.bins[k] = rustfft::num_complex::Complex::new(0.0, 0.0);
            }
            let (fx, fy) = (kx as f64 / w as f64, signed(ky, h) / h as f64);
            let share = high_share((fx * fx + fy * fy).sqrt(), fc);
            let power = spec.bins[k].norm_sqr();
            // Columns 1..w/2 stand for their mirror images too.
            let twice = if kx == 0 || (w.is_multiple_of(2) && kx == half - 1) {
                1.0
            } else {
                2.0
            };
            if let Some(i) = band_of(fx, fy).filter(|&i| i < bands) {
                low[i] += twice * power * (1.0 - share);
                all[i] += twice * power;
            }
            spec.bins[k] *= share.sqrt() / (w * h) as f64;
        }
    }
    let ratios = low
        .iter()
        .zip(&all)
        .map(|(&l, &a)| {
            if a > 0.0 {
                (l / a).clamp(0.0, 1.0)
            } else {
                1.0
            }
        })
        .collect();
    let hi = spec.inverse().into_iter().map(|v| v as f32).collect();
    (hi, ratios)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pair is power-complementary, all low at DC and far below the split, all high far
    /// above it.
    #[test]
    fn the_split_is_power_complementary() {
        let fc = 1.0 / 64.0;
        assert_eq!(high_share(0.0, fc), 0.0);
        assert!(high_share(fc / 2.0, fc) < 1e-12);
        assert!((high_share(fc * 2.0, fc) - 1.0).abs() < 1e-12);
        assert!((high_share(fc, fc) - 0.5).abs() < 1e-12);
        let mut last = 0.0;
        for k in 1..200 {
            let s = high_share(fc * f64::from(k) / 50.0, fc);
            assert!(s >= last, "monotone");
            last = s;
        }
    }

    /// The detail band of a fine and a coarse sinusoid is the fine one (away from the border,
    /// where the periodic-plus-smooth split alters it), and the band gains keep the coarse one.
    #[test]
    fn the_detail_band_is_the_fine_part() {
        let (w, h) = (64usize, 32usize);
        let tau = std::f64::consts::TAU;
        let fine =
            |x: usize, y: usize| (tau * (8.0 * x as f64 / 64.0 + 4.0 * y as f64 / 32.0)).sin();
        let coarse = |x: usize, _y: usize| (tau * x as f64 / 64.0).cos();
        let z: Vec<f64> = (0..w * h)
            .map(|k| fine(k % w, k / w) + 2.0 * coarse(k % w, k / w))
            .collect();
        let (hi, ratios) = split_bands(&z, w, h, 1.0 / 16.0, 6);
        let (mut num, mut den_a, mut den_b) = (0.0, 0.0, 0.0);
        for y in 8..h - 8 {
            for x in 8..w - 8 {
                let (a, b) = (f64::from(hi[y * w + x]), fine(x, y));
                num += a * b;
                den_a += a * a;
                den_b += b * b;
            }
        }
        let r = num / (den_a * den_b).sqrt();
        // Measured: 0.999.
        assert!(r > 0.99, "detail against the fine sinusoid: r = {r}");
        // The coarse sinusoid (|f|∞ = 1/64 cycles/px: band 5) stays in the low band.
        assert!(ratios[5] > 0.999, "{ratios:?}");
        // The fine one (|f|∞ = 1/8: band 2) goes to the detail.
        assert!(ratios[2] < 1e-6, "{ratios:?}");
    }

    /// A ramp's border jump does not leak into the detail band (the periodic-plus-smooth split).
    #[test]
    fn a_border_jump_stays_out_of_the_detail() {
        let (w, h) = (64usize, 64usize);
        let z: Vec<f64> = (0..w * h)
            .map(|k| (k % w) as f64 / 16.0 + (k / w) as f64 / 32.0)
            .collect();
        let (hi, _) = split_bands(&z, w, h, 1.0 / 16.0, 6);
        let var_z = variance_of(&z);
        let var_hi = hi.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / hi.len() as f64;
        // Without the split the jump's 1/f spectrum puts ~3 % of the ramp's variance above 1/16.
        assert!(var_hi < 1e-4 * var_z, "detail variance {var_hi} of {var_z}");
    }

    fn variance_of(v: &[f64]) -> f64 {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64
    }
}

#[cfg(all(test, feature = "image"))]
mod photo_tests {
    use super::*;
    use crate::analysis::analyze_with;

    /// `auto` adds the layer to photos of objects and leaves it out for photos whose detail is
    /// Gaussian (the subband kurtosis against the photo's floor, [`AUTO_KURTOSIS_RATIO`]), on the shipped
    /// photos; `on` always adds it.
    #[test]
    fn auto_adds_the_layer_to_photos_of_objects() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../testdata");
        let objects = [
            "bark_fissured_ufoai",
            "bark_nexuiz",
            "brick_skimage",
            "flagstone_gimp",
            "grass_skimage",
            "gravel_skimage",
            "pebbles_sweethome3d",
            "sand_ripples_wide_ufoai",
            "soil_ufoai",
            "walnut_gimp",
        ];
        let gaussian = [
            "asphalt_nexuiz",
            "rock_nexuiz",
            "sand_etr",
            "wood_grain_straight_ufoai",
        ];
        let on = AnalysisParams::default().with_structure(StructureMode::On);
        for (names, want) in [(&objects[..], true), (&gaussian[..], false)] {
            for name in names {
                let example = Example::open(format!("{dir}/{name}.png")).expect("photo");
                let t = analyze_with(&example, &on).expect("analysis");
                let layer = t.model().structure.as_ref().expect("on adds the layer");
                let lum: Vec<f32> = layer
                    .level(0)
                    .iter()
                    .step_by(layer.channels())
                    .copied()
                    .collect();
                let [w, h] = layer.size();
                let k = edge_kurtosis(&lum, w as usize, h as usize);
                let (pw, ph) = (example.width(), example.height());
                let (cw, ch) = (w.min(pw), h.min(ph));
                let r = kurtosis_ratio(&example, [(pw - cw) / 2, (ph - ch) / 2], [cw, ch])
                    .expect("ratio");
                eprintln!(
                    "{name}: edge kurtosis {:.2}, kurtosis ratio {r:.2}",
                    0.5 * (k[0] + k[1])
                );
                let auto = analyze_with(&example, &AnalysisParams::default()).expect("analysis");
                assert_eq!(auto.model().structure.is_some(), want, "{name}: ratio {r}");
            }
        }
    }
}
