//! Round noise bands: the axis/diagonal ratio of single bands and of band sums, both noise kinds.

use pistex::measure::anisotropy_db;
use pistex::noise::{NoiseKind, Tiling};
use pistex::{Frame, Model, Texture};

/// `anisotropy_db` of a `size²` render of bare noise with `weights`, averaged (in power) over
/// `seeds` realisations.
fn mean_anisotropy(kind: NoiseKind, weights: &[f32], size: u32, seeds: u64) -> [f64; 4] {
    let mut acc = [0.0f64; 4];
    for seed in 0..seeds {
        let model = Model {
            noise: kind,
            ..Model::noise(seed, 128, Tiling::Blend, weights.to_vec())
        };
        let t = Texture::from_model(model).expect("valid model");
        let px = t.render(&Frame::new(size, size)).expect("render");
        let a = anisotropy_db(&px, size, size).expect("size");
        for (s, v) in acc.iter_mut().zip(a) {
            *s += 10f64.powf(v / 10.0) / seeds as f64;
        }
    }
    acc.map(|v| 10.0 * v.log10())
}

#[test]
fn single_bands_are_round_and_cook_derose_bands_are_square() {
    // Band i holds the octave 2^-(i+2)..2^-(i+1) cycles/px: ring 3 − i of the metric.
    for band in 0..4usize {
        let mut weights = vec![0.0f32; band + 1];
        weights[band] = 1.0;
        let ring = 3 - band;
        let iso = mean_anisotropy(NoiseKind::Isotropic, &weights, 512, 4)[ring];
        let cd = mean_anisotropy(NoiseKind::CookDeRose, &weights, 512, 4)[ring];
        eprintln!("band {band} (ring {ring}): isotropic {iso:+.2} dB, cook-derose {cd:+.2} dB");
        // Measured (4 seeds, 512², blended): isotropic +0.38 (band 0: its upper shoulder crosses
        // the pixel Nyquist and folds back along the axes), +0.00, +0.17, −0.13; Cook–DeRose
        // +1.99, +1.71, +1.93, +2.27. A white-noise image of this size reads within ±0.3 dB.
        let bar = if band == 0 { 0.6 } else { 0.35 };
        assert!(
            iso.abs() <= bar,
            "isotropic band {band}: {iso:+.2} dB in its ring"
        );
        assert!(
            cd >= 1.2,
            "the metric must see the square Cook–DeRose band {band}: {cd:+.2} dB"
        );
    }
}

#[test]
fn band_sums_are_isotropic_in_every_ring() {
    let weights = vec![1.0f32, 0.9, 0.8, 0.7, 0.6, 0.5];
    let iso = mean_anisotropy(NoiseKind::Isotropic, &weights, 512, 4);
    let cd = mean_anisotropy(NoiseKind::CookDeRose, &weights, 512, 4);
    eprintln!("sum: isotropic {iso:+.2?} dB, cook-derose {cd:+.2?} dB");
    // Measured: isotropic −0.23, −0.05, +0.04, +0.37; Cook–DeRose +2.09, +1.82, +1.63, +1.68.
    for ring in 0..4 {
        assert!(
            iso[ring].abs() <= 0.5,
            "isotropic sum, ring {ring}: {:+.2} dB",
            iso[ring]
        );
        assert!(
            cd[ring] >= 1.2,
            "Cook–DeRose sum, ring {ring}: {:+.2} dB",
            cd[ring]
        );
    }
}
