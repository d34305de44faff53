//! Hostile values at every public entry point: zero, negative, NaN, infinite and huge sizes,
//! coordinates, footprints and shapes. Each call returns an `Err` or its documented value; none
//! panics (proptest reports a panic as a failure).

use pistex::measure::{
    PlaneNoise, band_energies_db, band_of, band_powers, band_weights, compare, covariance_error,
    fig4, leakage_matrix, leakage_weights, natural_bands, nnls, periodicity, slice_leakage_matrix,
    solid_gains, wasserstein_1, wraps_around,
};
use pistex::noise::{
    Dims, NoiseKind, SplitMix64, Tile, Tiling, band_2d, band_3d, cell, corner_offset,
};
use pistex::{Example, Frame, Model, Texture, Window, band_fade, quantile_levels};
use proptest::prelude::*;

/// Numbers an attacker would try first.
fn nasty_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(-1.0),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(1e-300),
        Just(1e300),
        Just(-2.0),
        -1e6..1e6f64,
    ]
}

fn nasty_u32() -> impl Strategy<Value = u32> {
    prop_oneof![
        Just(0u32),
        Just(1),
        Just(7),
        Just(8),
        Just(u32::MAX),
        Just(1 << 31),
        Just(65536),
        0..300u32,
    ]
}

fn texture() -> &'static Texture {
    static T: std::sync::OnceLock<Texture> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let px: Vec<[f32; 3]> = (0..32 * 32)
            .map(|i| {
                let v = ((i * 7919) % 97) as f32 / 97.0;
                [v, 0.5 * v, 0.25]
            })
            .collect();
        let example = Example::from_rgb(32, 32, px).expect("example");
        // The Gaussian model: edits and morphs refuse a structure layer.
        let params = pistex::AnalysisParams::default().with_structure(pistex::StructureMode::Off);
        pistex::analyze_with(&example, &params).expect("analysis")
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn frames_render_or_are_refused(
        w in nasty_u32(), h in nasty_u32(), scale in nasty_f64(),
        ox in nasty_f64(), oy in nasty_f64(), z in proptest::option::of(nasty_f64()),
        aa in any::<bool>(),
    ) {
        let frame = Frame::new(w, h)
            .with_scale(scale)
            .with_origin([ox, oy])
            .with_z(z)
            .with_antialias(aa);
        let t = texture();
        let valid = frame.validate().is_ok();
        let pixels = u64::from(w) * u64::from(h);
        if valid && pixels <= 4096 {
            let image = t.render(&frame).expect("a valid small frame renders");
            prop_assert_eq!(image.len() as u64, pixels);
            prop_assert!(image.iter().flatten().all(|v| v.is_finite()), "finite colours");
        } else if !valid || pixels > Frame::MAX_BUFFER_PIXELS {
            prop_assert!(t.render(&frame).is_err(), "refused");
        }
        // render_rows with a buffer of the wrong length, or of zero rows.
        let mut odd = vec![[0.0f32; 3]; 3];
        let r = t.render_rows(&frame, 0, &mut odd);
        if !valid || w == 0 || 3 % w as usize != 0 {
            prop_assert!(r.is_err(), "odd buffer refused");
        }
        let mut empty: Vec<[f32; 3]> = Vec::new();
        let _ = t.render_rows(&frame, u32::MAX, &mut empty);
    }

    #[test]
    fn point_evaluation_never_panics(x in nasty_f64(), y in nasty_f64(), f in nasty_f64()) {
        let t = texture();
        let p = [x as f32, y as f32];
        let _ = t.eval(p);
        let _ = t.eval_filtered(p, f as f32);
        let _ = t.eval_3d([p[0], p[1], f as f32]);
        let _ = t.filtered(f as f32).eval(p);
        let _ = t.filtered_curves(f as f32).eval(p);
        let fade = band_fade(x.abs().min(1e9) as u32, f as f32);
        prop_assert!((0.0..=1.0).contains(&fade), "fade {}", fade);
    }

    #[test]
    fn noise_building_blocks_refuse_bad_tiles(seed in any::<u64>(), size in nasty_u32(), v in nasty_f64()) {
        for dims in [Dims::Two, Dims::Three] {
            let small = size <= 64;
            match Tile::new(seed, size, dims, if seed % 2 == 0 { NoiseKind::CookDeRose } else { NoiseKind::Isotropic }) {
                Ok(tile) => {
                    prop_assert!(dims.is_valid_tile_size(size), "accepted only valid sizes");
                    let _ = band_2d(&tile, [v as f32, 1.0]);
                    let _ = band_3d(&tile, [v as f32, 1.0, -v as f32]);
                }
                Err(_) => prop_assert!(!dims.is_valid_tile_size(size), "valid size refused"),
            }
            if !small {
                break;
            }
        }
        let _ = cell(v as f32, size);
        let _ = corner_offset([v as i32, -1], size, size);
        let _ = SplitMix64::new(seed, 0).next_below(size);
        let _ = natural_bands(size, size);
        let _ = band_of(v, -v);
    }

    #[test]
    fn measurements_refuse_bad_shapes(w in nasty_u32(), h in nasty_u32(), bands in 0usize..40, tile in nasty_u32()) {
        let values = vec![0.5f64; 64];
        let (wu, hu) = (w as usize, h as usize);
        let r = band_powers(&values, wu, hu, bands, Window::Hann);
        if wu.saturating_mul(hu) != 64 || bands == 0 {
            prop_assert!(r.is_err(), "shape refused");
        }
        let _ = wraps_around(&values, wu, hu);
        // Leakage with an invalid tile, band count or size is refused before anything is rendered.
        let cheap = u64::from(w) * u64::from(h) <= 64 * 64 && bands <= 4;
        if !(cheap && Dims::Two.is_valid_tile_size(tile) && bands > 0 && w > 0 && h > 0) {
            let big = u64::from(w) * u64::from(h) > pistex::measure::MAX_LEAKAGE_PIXELS;
            if !Dims::Two.is_valid_tile_size(tile) || bands == 0 || bands > 16 || w == 0 || h == 0 || big {
                prop_assert!(leakage_matrix(w, h, bands, PlaneNoise { tile_size: tile, tiling: Tiling::Blend, kind: NoiseKind::Isotropic }, Window::Hann).is_err(), "2D");
                let slices = pistex::measure::SliceNoise {
                    tile_size_3d: tile.min(300),
                    phase_gain: true,
                    tiling: Tiling::Blend,
                    kind: NoiseKind::Isotropic,
                };
                prop_assert!(slice_leakage_matrix(w, bands, slices, Window::Hann).is_err()
                    || Dims::Three.is_valid_tile_size(tile.min(300)), "slice");
            }
        }
        let pixels = vec![[0.5f32; 3]; 16];
        if u64::from(w) * u64::from(h) != 16 {
            prop_assert!(band_energies_db(&pixels, w, h).is_err(), "energies");
            prop_assert!(periodicity(&pixels, w, h).is_err(), "periodicity");
            prop_assert!(compare(&pixels, [w, h], &pixels, [4, 4]).is_err(), "compare");
        }
        prop_assert!(fig4(w.max(4097), 1, Tiling::Periodic, NoiseKind::Isotropic).is_err(), "fig4 size");
    }

    #[test]
    fn fits_refuse_mismatched_shapes(rows in 0usize..6, cols in 0usize..6, n in 0usize..6, s2 in nasty_f64()) {
        let a = vec![1.0; rows * cols + usize::from(rows == 1)];
        let b = vec![1.0; rows];
        let r = nnls(&a, rows, cols, &b);
        prop_assert_eq!(r.is_err(), a.len() != rows * cols, "nnls shape");
        let powers = vec![1.0; n];
        let square: Vec<Vec<f64>> = (0..n).map(|j| (0..n).map(|i| f64::from(u8::from(i == j))).collect()).collect();
        let w = leakage_weights(&powers, &square, s2).expect("square leakage");
        prop_assert!(w.iter().all(|v| v.is_finite() && *v >= 0.0), "finite weights");
        let ragged = vec![vec![1.0; n + 1]; n];
        prop_assert!(leakage_weights(&powers, &ragged, 0.3).is_err() || n == 0, "ragged refused");
        prop_assert!(leakage_weights(&powers, &square[..n.saturating_sub(1)], 0.3).is_err() || n == 0, "short refused");
        let _ = band_weights(&powers, s2);
        let noise = pistex::measure::SolidNoise {
            tile_size: cols as u32,
            tiling: Tiling::Periodic,
            kind: NoiseKind::Isotropic,
            tile_size_3d: rows as u32,
            sigma2_2d: s2,
            sigma2_3d: s2,
            phase_gain: true,
            tiling_3d: Tiling::Blend,
            legacy: false,
            refit: 2,
        };
        prop_assert!(solid_gains(&[0.5, 0.2], &noise).is_err(), "tiny tiles refused");
    }

    #[test]
    fn statistics_of_odd_inputs_do_not_panic(a in proptest::collection::vec(nasty_f64(), 0..8), k in 0usize..70) {
        let b: Vec<f64> = a.iter().map(|v| -v).collect();
        let _ = wasserstein_1(&a, &b);
        let _ = wasserstein_1(&a, &[]);
        let px: Vec<[f32; 3]> = a.iter().map(|&v| [v as f32; 3]).collect();
        let _ = covariance_error(&px, &px);
        let levels = quantile_levels(k);
        prop_assert_eq!(levels.len(), k);
        prop_assert!(levels.iter().all(|v| v.is_finite()), "finite levels");
    }

    #[test]
    fn examples_and_models_refuse_bad_input(w in nasty_u32(), h in nasty_u32(), bytes in proptest::collection::vec(any::<u8>(), 0..64), period in nasty_u32()) {
        let n = (w as usize).min(8) * (h as usize).min(8);
        let _ = Example::from_rgb(w, h, vec![[0.5; 3]; n]);
        let _ = Example::from_luma(w, h, &vec![0.5; n]);
        let _ = Example::decode(&bytes);
        let _ = Model::from_json(&String::from_utf8_lossy(&bytes));
        let _ = Texture::from_json(&String::from_utf8_lossy(&bytes));
        let t = texture().tileable(period);
        prop_assert_eq!(t.is_ok(), period != 0 && period % 64 == 0, "tileable period");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn edits_and_morphs_refuse_bad_values(g in nasty_f64(), band in 0usize..40, t in nasty_f64()) {
        use pistex::edit::{Edit, apply, morph};
        let m = texture().model();
        let edit = Edit {
            band_gains: vec![(band, g as f32)],
            lowpass: Some(band),
            highpass: None,
            contrast: Some(g as f32),
            anisotropy: None,
            rotate: None,
        };
        let ok = apply(m, &edit).is_ok();
        // Orientation edits: a non-finite angle or a negative or non-finite strength is refused;
        // any finite angle with a strength in 0..=1 is taken (a larger one may exceed the
        // profile's range, docs/FORMAT.md §2c, and is refused then).
        let turn = Edit { rotate: Some(g), anisotropy: Some(t as f32), ..Edit::default() };
        let turned = apply(m, &turn);
        let turn_ok = turned.is_ok();
        let strength = t as f32;
        if !(g.is_finite() && strength.is_finite() && strength >= 0.0) {
            prop_assert!(!turn_ok, "rotate {} strength {} refused", g, t);
        } else if strength <= 1.0 {
            prop_assert!(turn_ok, "rotate {} strength {} taken: {:?}", g, t, turned.err());
        }
        let valid_gain = g.is_finite() && g >= 0.0 && g as f32 >= 0.0 && (g as f32).is_finite();
        if !valid_gain || g <= 0.0 || band >= m.bands() {
            prop_assert!(!ok, "bad edit refused");
        }
        let r = morph(m, m, t as f32);
        prop_assert_eq!(r.is_ok(), (0.0..=1.0).contains(&(t as f32)), "morph t");
    }
}
