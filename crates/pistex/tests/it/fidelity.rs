//! No visible repetition, border-robust weights.

use pistex::measure::periodicity;
use pistex::measure::{PlaneNoise, band_powers, leakage_matrix, leakage_weights};
use pistex::noise::{NoiseKind, Tiling};
use pistex::{AnalysisParams, Frame, Model, Texture, Window};

use crate::common::photo as load;

#[test]
fn renders_do_not_repeat() {
    // Measured at 1024²: rock photo 0.026, blended render 0.024, periodic render 0.966.
    let example = load("rock_nexuiz");
    let own =
        periodicity(example.pixels(), example.width(), example.height()).expect("valid input");
    let size = 1024;
    for (params, repeats) in [
        (AnalysisParams::default(), false),
        (
            AnalysisParams::default().with_tiling(Tiling::Periodic),
            true,
        ),
    ] {
        let texture = pistex::analyze_with(&example, &params).expect("analysis");
        let render = texture.render(&Frame::new(size, size)).expect("render");
        let p = periodicity(&render, size, size).expect("valid input");
        if repeats {
            assert!(
                p > 0.5,
                "a periodic 128² tile must show its repetition: {p}"
            );
        } else {
            assert!(
                p <= own + 0.05,
                "blended render periodicity {p} vs photo {own}"
            );
        }
    }
}

/// A photo-like test image whose true band variances are known: our own noise with a steep,
/// photo-like spectrum (coarse bands strong), cut out of a larger plane so that its borders do not
/// match (not periodic).
#[test]
fn hann_window_keeps_border_energy_out_of_fine_bands() {
    let bands = 8;
    let weights: Vec<f32> = (0..bands).map(|i| 0.05 * 2f32.powi(i as i32)).collect();
    let model = Model::noise(0x5EED, 128, Tiling::Blend, weights.clone());
    let texture = Texture::from_model(model).expect("model");
    let sigma2 = texture.noise_variance();
    let mut errors = [0.0f64; 2];
    for origin in [[1000.0, -3000.0], [-777.0, 4242.0], [31.0, 99.0]] {
        let image = texture
            .render(&Frame::new(256, 256).with_origin(origin))
            .expect("render");
        let values: Vec<f64> = image.iter().map(|p| f64::from(p[0])).collect();
        for (e, window) in errors.iter_mut().zip([Window::None, Window::Hann]) {
            let powers = band_powers(&values, 256, 256, bands, window).expect("valid input");
            let leak = leakage_matrix(
                256,
                256,
                bands,
                PlaneNoise {
                    tile_size: 128,
                    tiling: Tiling::Blend,
                    kind: NoiseKind::Isotropic,
                },
                window,
            )
            .expect("valid input");
            let est = leakage_weights(&powers, &leak, sigma2).expect("valid input");
            // Fine bands 0–2, where the border cross matters: error in dB of the band variance.
            for i in 0..3 {
                let db = 20.0 * (f64::from(est[i]) / f64::from(weights[i])).log10();
                *e += db.abs() / 9.0;
            }
        }
    }
    // Measured: no window 12.8 dB (the border's "+" dominates the weak fine bands), Hann 0.20 dB.
    assert!(
        errors[0] > 2.0,
        "the unwindowed estimate should read high: {errors:?}"
    );
    assert!(
        errors[1] < 0.6,
        "Hann estimate of the fine bands: {errors:?}"
    );
}
