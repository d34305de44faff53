//! Frequency editing and morphing (paper fig. 10c and 12).

use pistex::edit::morph;
use pistex::edit::{Edit, apply};
use pistex::measure::{PlaneNoise, band_energies_db, leakage_matrix};
use pistex::noise::{NoiseKind, Tiling};
use pistex::{Frame, Model, Texture, Window};

use crate::common::texture as photo;

fn energies(model: &Model, size: u32) -> Vec<f64> {
    let t = Texture::from_model(model.clone()).expect("model");
    let px = t.render(&Frame::new(size, size)).expect("render");
    band_energies_db(&px, size, size).expect("valid input")
}

/// A gain on one band changes the measured octave energies by what the leakage of our noise
/// predicts (the gain's 20·log10 on its own octave, spread a little to the neighbours), on bare
/// Gaussian noise where the map is linear.
#[test]
fn band_gain_changes_that_band_by_the_expected_db() {
    let size = 256;
    let weights = vec![1.0f32; 8];
    for kind in [NoiseKind::CookDeRose, NoiseKind::Isotropic] {
        let before = Model {
            noise: kind,
            ..Model::noise(3, 128, Tiling::Periodic, weights.clone())
        };
        let gain = 0.5f32;
        let after = apply(
            &before,
            &Edit {
                band_gains: vec![(2, gain)],
                ..Edit::default()
            },
        )
        .expect("edit");
        assert_eq!(after.channels[0].weights[2], 0.5, "weight scaled");
        let (e0, e1) = (energies(&before, size), energies(&after, size));
        let l = leakage_matrix(
            size,
            size,
            8,
            PlaneNoise {
                tile_size: 128,
                tiling: Tiling::Periodic,
                kind,
            },
            Window::Hann,
        )
        .expect("valid input");
        for j in 0..5 {
            let w2 = |i: usize| {
                f64::from(weights[i]).powi(2) * if i == 2 { f64::from(gain).powi(2) } else { 1.0 }
            };
            let num: f64 = (0..8).map(|i| l[j][i] * w2(i)).sum();
            let den: f64 = (0..8)
                .map(|i| l[j][i] * f64::from(weights[i]).powi(2))
                .sum();
            let expected = 10.0 * (num / den).log10();
            let measured = e1[j] - e0[j];
            eprintln!("{kind} band {j}: measured {measured:+.2} dB, expected {expected:+.2} dB");
            // Measured (bands 0–4, measured/expected): Cook–DeRose −0.00/−0.00, −0.22/−0.20,
            // −4.19/−4.31, −0.33/−0.60, +0.00/−0.00 dB; isotropic −0.00/−0.00, −0.07/−0.09,
            // −4.59/−4.48, −0.44/−0.44, −0.00/−0.00 dB.
            assert!(
                (measured - expected).abs() < 0.5,
                "{kind} band {j}: measured {measured:+.2} dB, expected {expected:+.2} dB"
            );
        }
    }
}

/// With histogram matching the σ is pinned, so a gain on band 1 lowers band 1 and leaves far bands.
#[test]
fn band_gain_with_histogram_matching() {
    let rock = photo("rock_nexuiz");
    let after = apply(
        rock.model(),
        &Edit {
            band_gains: vec![(1, 0.5)],
            ..Edit::default()
        },
    )
    .expect("edit");
    assert!(after.channels.iter().all(|c| c.sigma.is_some()), "σ pinned");
    let (e0, e1) = (energies(rock.model(), 512), energies(&after, 512));
    let d: Vec<f64> = e0.iter().zip(&e1).map(|(a, b)| b - a).collect();
    // Measured: −0.31, −4.35, −0.33, then +0.04 … +0.08 dB for bands 3–8.
    assert!(d[1] < -3.0, "band 1 lowered: {:+.2} dB", d[1]);
    for (j, v) in d.iter().enumerate().skip(4).take(4) {
        assert!(v.abs() < 0.5, "band {j} changed by {v:+.2} dB");
    }
}

#[test]
fn edits_give_valid_models_and_refuse_bad_values() {
    let rock = photo("rock_nexuiz");
    let m = rock.model();
    for e in [
        Edit {
            lowpass: Some(3),
            ..Edit::default()
        },
        Edit {
            highpass: Some(2),
            ..Edit::default()
        },
        Edit {
            contrast: Some(1.5),
            ..Edit::default()
        },
        Edit {
            band_gains: vec![(0, 0.0), (8, 2.0)],
            ..Edit::default()
        },
    ] {
        let out = apply(m, &e).expect("edit");
        out.validate().expect("valid");
        Texture::from_model(out).expect("texture");
    }
    let low = apply(
        m,
        &Edit {
            lowpass: Some(3),
            ..Edit::default()
        },
    )
    .expect("edit");
    assert!(
        low.channels
            .iter()
            .all(|c| c.weights[..3].iter().all(|&w| w == 0.0)),
        "fine bands off"
    );
    for bad in [
        Edit {
            band_gains: vec![(9, 1.0)],
            ..Edit::default()
        },
        Edit {
            band_gains: vec![(0, -1.0)],
            ..Edit::default()
        },
        Edit {
            contrast: Some(0.0),
            ..Edit::default()
        },
        Edit {
            lowpass: Some(20),
            ..Edit::default()
        },
    ] {
        assert!(apply(m, &bad).is_err(), "{bad:?} should be refused");
    }
    // Contrast 2 doubles the spread of the histogram around its median.
    let hi = apply(
        m,
        &Edit {
            contrast: Some(2.0),
            ..Edit::default()
        },
    )
    .expect("edit");
    let spread = |m: &Model| match &m.channels[0].transfer {
        pistex::Transfer::Quantiles(q) => q[q.len() - 1] - q[0],
        pistex::Transfer::Gaussian { .. } => 0.0,
    };
    assert!(
        (spread(&hi) / spread(m) - 2.0).abs() < 1e-5,
        "contrast doubles the quantile spread"
    );
}

fn mean_colour(model: &Model) -> [f64; 3] {
    let t = Texture::from_model(model.clone()).expect("model");
    let px = t.render(&Frame::new(128, 128)).expect("render");
    let mut m = [0.0; 3];
    for p in &px {
        for c in 0..3 {
            m[c] += f64::from(p[c]) / px.len() as f64;
        }
    }
    m
}

#[test]
fn morph_ends_validity_and_monotone_mean() {
    let (a, b) = (photo("rock_nexuiz"), photo("sand_etr"));
    let (a, b) = (a.model(), b.model());
    assert_eq!(&morph(a, b, 0.0).expect("t=0"), a, "t = 0 is A");
    assert_eq!(&morph(a, b, 1.0).expect("t=1"), b, "t = 1 is B");
    let ts = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0];
    let means: Vec<[f64; 3]> = ts
        .iter()
        .map(|&t| {
            let m = morph(a, b, t).expect("morph");
            m.validate().expect("valid");
            mean_colour(&m)
        })
        .collect();
    // Measured: red 0.392 → 0.443 → 0.493 → 0.542 → 0.588 → 0.632 (green, blue alike).
    for c in 0..3 {
        let dir = (means[5][c] - means[0][c]).signum();
        for (k, pair) in means.windows(2).enumerate() {
            let step = (pair[1][c] - pair[0][c]) * dir;
            assert!(
                step > -0.5 / 255.0,
                "channel {c} goes back between t = {} and {}",
                ts[k],
                ts[k + 1]
            );
        }
    }
    assert!(morph(a, b, 1.5).is_err(), "t outside 0..=1");
    let grey = photo("gravel_skimage");
    assert!(
        morph(a, grey.model(), 0.5).is_err(),
        "grey with colour is refused"
    );
}

/// The same texture written with its channels in another order and with flipped signs: morphing
/// between the two must stay that texture (the alignment puts the channels back before the slerp).
#[test]
fn morph_aligns_permuted_and_negated_channels() {
    let a = photo("rock_nexuiz").model().clone();
    let mut b = a.clone();
    b.channels.rotate_left(1);
    for ch in &mut b.channels[1..] {
        ch.axis = ch.axis.iter().map(|v| -v).collect();
        if let pistex::Transfer::Quantiles(q) = &mut ch.transfer {
            *q = q.iter().rev().map(|v| -v).collect();
        }
        ch.range = ch.range.map(|[lo, hi]| [-hi, -lo]);
    }
    // A proper rotation: two sign flips keep the determinant.
    Texture::from_model(b.clone()).expect("b is valid");
    let ta = Texture::from_model(a.clone()).expect("a");
    let m = Texture::from_model(morph(&a, &b, 0.5).expect("morph")).expect("valid");
    let mut worst = 0.0f32;
    for k in 0..400 {
        let p = [k as f32 * 3.7 - 200.0, k as f32 * 1.3];
        let (x, y) = (ta.eval(p), m.eval(p));
        for c in 0..3 {
            worst = worst.max((x[c] - y[c]).abs());
        }
    }
    eprintln!("morph of a texture with itself: max difference {worst}");
    // Measured 1.2e-7; without the alignment the axes slerp through unrelated hues.
    assert!(
        worst < 1e-5,
        "morph of a texture with itself differs by {worst}"
    );
}

/// z = M/σ keeps unit variance all the way between two textures of disjoint spectra (one with
/// bands 0–1 only, one with bands 2–3 only): σ follows the interpolated weights. Lerping σ itself
/// would leave 1/√2 at t = 1/2.
#[test]
fn morph_keeps_unit_variance_between_disjoint_spectra() {
    let base = photo("rock_nexuiz").model().clone();
    let identity: Vec<f32> = pistex::quantile_levels(10)
        .iter()
        .map(|&z| z as f32)
        .collect();
    let with = |fine: bool| {
        let mut m = base.clone();
        m.channels.truncate(1);
        m.channels[0].axis = vec![1.0, 1.0, 1.0];
        m.channels[0].weights = (0..4)
            .map(|i| if (i < 2) == fine { 0.5 } else { 0.0 })
            .collect();
        // A directional model's profiles would be cut to the 4 bands too (rock has none).
        if let Some(a) = &mut m.anisotropy {
            a.bands.truncate(4);
        }
        m.channels[0].transfer = pistex::Transfer::Quantiles(identity.clone());
        m.channels[0].range = None;
        m.rgb_range = None;
        m
    };
    let (fine, coarse) = (with(true), with(false));
    for t in [0.0f32, 0.25, 0.5, 0.75, 1.0] {
        let m = Texture::from_model(morph(&fine, &coarse, t).expect("morph")).expect("valid");
        // The identity curve passes z through: the render's values are z = M/σ.
        let px = m.render(&Frame::new(1024, 1024)).expect("render");
        let (_, sd) = crate::common::mean_std_0(&px);
        eprintln!("t = {t}: std of z {sd:.4}");
        // Measured 1.0022–1.0039 at t = 0, ¼, ½, ¾, 1 (lerping σ instead: 1/√2 at t = ½).
        assert!((sd - 1.0).abs() < 0.02, "t = {t}: std of z {sd:.3}");
    }
}
