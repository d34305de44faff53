//! The model file and the texture built from it.

use pistex::{AnalysisParams, Example, Frame, Model, Texture, Transfer};
use proptest::prelude::*;

const TEST_SEED: u64 = 0x5EED;

use crate::common::photo;

fn rock() -> Texture {
    pistex::analyze_with(
        &photo("rock_nexuiz"),
        &AnalysisParams::default().with_seed(TEST_SEED),
    )
    .expect("analysis")
}

#[test]
fn colour_512_model_holds_78_numbers() {
    let t = rock();
    let m = t.model();
    assert_eq!(m.channels.len(), 3, "colour photo");
    assert!(
        m.channels.iter().all(|c| c.weights.len() == 9),
        "9 bands for 512²"
    );
    // Rock is an isotropic photo: no angular profile (docs/METHOD.md §16.2); a directional
    // model's coefficients would add to the count (`directional_models_count_their_profiles`).
    let profile = m.anisotropy.as_ref().map_or(0, |a| a.parameter_count());
    assert_eq!(profile, 0, "{profile} profile numbers");
    assert_eq!(
        m.parameter_count(),
        78 + profile,
        "9 + 3·10 + 3·9 + 3·2 + 6, and the profiles"
    );
    // Count every number in the JSON that is not seed, format or a size: the same 78.
    let v: serde_json::Value = serde_json::from_str(&t.to_json()).expect("json");
    fn count(v: &serde_json::Value) -> usize {
        match v {
            serde_json::Value::Number(_) => 1,
            serde_json::Value::Array(a) => a.iter().map(count).sum(),
            serde_json::Value::Object(o) => o.values().map(count).sum(),
            _ => 0,
        }
    }
    assert_eq!(
        count(&v["channels"]) + count(&v["rgb_range"]),
        78,
        "numbers in channels and the colour range"
    );
    assert_eq!(count(&v["anisotropy"]), profile, "numbers of the profiles");
}

#[test]
fn directional_models_count_their_profiles() {
    // Wood grain (256², 8 bands): the profiles' coefficients add to the channels' numbers.
    let t = crate::common::texture("wood_grain_straight_ufoai");
    let m = t.model();
    let profile = m.anisotropy.as_ref().map_or(0, |a| a.parameter_count());
    assert!(profile > 0 && profile <= 200, "{profile} profile numbers");
    let v: serde_json::Value = serde_json::from_str(&t.to_json()).expect("json");
    fn count(v: &serde_json::Value) -> usize {
        match v {
            serde_json::Value::Number(_) => 1,
            serde_json::Value::Array(a) => a.iter().map(count).sum(),
            serde_json::Value::Object(o) => o.values().map(count).sum(),
            _ => 0,
        }
    }
    assert_eq!(count(&v["anisotropy"]), profile, "numbers of the profiles");
    assert_eq!(
        m.parameter_count(),
        count(&v["channels"]) + count(&v["rgb_range"]) + profile,
        "the channels, the colour range and the profiles"
    );
}

#[test]
fn json_round_trip_gives_the_same_texture() {
    let t = rock();
    let back = Texture::from_json(&t.to_json()).expect("reload");
    assert_eq!(back.model(), t.model(), "model survives JSON");
    for i in 0..200 {
        let p = [i as f32 * 3.7 - 100.0, i as f32 * -1.3];
        assert_eq!(back.eval(p), t.eval(p), "eval at {p:?}");
    }
}

#[test]
fn stored_solid_weights_give_the_refitted_solid() {
    // A model without `weights_3d` refits its solid gains on first 3D use; with the weights that
    // refit wrote, the file alone gives the same slices (docs/FORMAT.md §7), zoomed in or out.
    let t = rock();
    assert!(
        t.model().channels.iter().all(|c| c.weights_3d.is_none()),
        "the library's analysis leaves the refit to first use"
    );
    let stored = t.with_weights_3d();
    let back = Texture::from_json(&stored.to_json()).expect("reload");
    assert_eq!(back.model(), &stored, "weights_3d survive JSON");
    for (a, b) in back.solid_gains().iter().zip(t.solid_gains()) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 1e-6 * y.abs(), "gain {x} against {y}");
        }
    }
    for i in 0..100 {
        let p = [i as f32 * 3.7 - 100.0, i as f32 * -1.3, 0.37 * i as f32];
        let (a, b) = (back.eval_3d(p), t.eval_3d(p));
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() <= 1e-5, "eval_3d at {p:?}: {a:?} {b:?}");
        }
    }
    // An edit changes the 2D weights: it drops the stored ones rather than keep a stale solid.
    let edited = pistex::edit::apply(
        &stored,
        &pistex::edit::Edit {
            band_gains: vec![(2, 0.5)],
            ..Default::default()
        },
    )
    .expect("edit");
    assert!(
        edited.channels.iter().all(|c| c.weights_3d.is_none()),
        "edits refit the solid"
    );
}

#[test]
fn render_is_identical_for_any_thread_count() {
    let t = rock();
    let frame = Frame::new(96, 80)
        .with_origin([-13.25, 7.5])
        .with_scale(0.7);
    let with = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| t.render(&frame).expect("render"))
    };
    let one = with(1);
    assert_eq!(one, with(4), "1 vs 4 threads");
    let slice = frame.with_z(Some(3.0));
    let solid = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| t.render(&slice).expect("render"))
    };
    assert_eq!(solid(1), solid(3), "solid slice, 1 vs 3 threads");
}

#[test]
fn render_lines_up_with_eval() {
    let t = rock();
    let frame = Frame::new(16, 8).with_origin([5.0, -2.0]).with_scale(2.0);
    let r = t.render(&frame).expect("render");
    let p = [5.0 + 3.5 / 2.0, -2.0 + 4.5 / 2.0];
    let e = t.eval([p[0] as f32, p[1] as f32]);
    let diff = (0..3)
        .map(|c| (r[4 * 16 + 3][c] - e[c]).abs())
        .fold(0.0, f32::max);
    assert!(diff < 1e-5, "pixel (3, 4): {:?} vs {e:?}", r[4 * 16 + 3]);
}

/// The raster path (shared weights, filtered rows, runs of blending corners) against one `eval` per
/// pixel, for both tilings, 2D and solid slices, zoomed in, out and far out, and far from the
/// origin.

#[test]
fn constant_photo_gives_flat_texture() {
    let ex = Example::from_rgb(32, 32, vec![[0.3, 0.5, 0.7]; 32 * 32]).expect("example");
    let t = pistex::analyze(&ex).expect("analysis of a constant image");
    for i in 0..50 {
        let c = t.eval([i as f32 * 1.7, i as f32 * 0.3]);
        for (a, b) in c.iter().zip([0.3, 0.5, 0.7]) {
            assert!((a - b).abs() < 1e-5, "flat colour expected, got {c:?}");
        }
    }
}

#[test]
fn grey_photo_gives_one_channel() {
    let t = pistex::analyze(&photo("gravel_skimage")).expect("analysis");
    assert_eq!(t.model().channels.len(), 1, "gravel is grey stored as RGB");
    let c = t.eval([1.0, 2.0]);
    assert!(c[0] == c[1] && c[1] == c[2], "grey output {c:?}");
}

#[test]
fn small_and_odd_sizes() {
    let mut ex = Example::from_rgb(15, 15, vec![[0.5; 3]; 225]).expect("example");
    assert!(
        matches!(
            pistex::analyze(&ex),
            Err(pistex::Error::ExampleTooSmall { min: 16, .. })
        ),
        "15×15 is too small"
    );
    let pixels: Vec<[f32; 3]> = (0..100 * 37)
        .map(|i| {
            [
                ((i * 31) % 17) as f32 / 17.0,
                0.5,
                ((i * 7) % 5) as f32 / 5.0,
            ]
        })
        .collect();
    ex = Example::from_rgb(100, 37, pixels).expect("example");
    let t = pistex::analyze(&ex).expect("non-square, non-power-of-two");
    assert_eq!(
        t.model().channels[0].weights.len(),
        6,
        "floor(log2(100)) bands"
    );
    let too_many = AnalysisParams::default().with_bands(7);
    assert!(
        matches!(
            pistex::analyze_with(&ex, &too_many),
            Err(pistex::Error::TooManyBands { max: 6, .. })
        ),
        "7 bands of a 100 px example"
    );
}

#[test]
fn bad_models_are_rejected_with_the_field() {
    let json = rock().to_json();
    let cases = [
        ("\"format\": 2", "\"format\": 5", "format 5"),
        ("\"format\": 2", "\"format\": 1", "needs format 2"),
        (
            "\"noise\": \"isotropic\"",
            "\"noise\": \"round\"",
            "not valid",
        ),
        ("\"tile_size\": 128", "\"tile_size\": 0", "tile_size"),
        ("\"tile_size\": 128", "\"tile_size\": 127", "tile_size"),
    ];
    for (from, to, want) in cases {
        let bad = json.replacen(from, to, 1);
        let err = Texture::from_json(&bad).expect_err(want).to_string();
        assert!(err.contains(want), "{err} should mention {want}");
    }
    let mut m: Model = rock().model().clone();
    m.channels[1].weights[2] = -1.0;
    assert!(Texture::from_model(m.clone()).is_err(), "negative weight");
    m.channels[1].weights[2] = f32::NAN;
    assert!(Texture::from_model(m.clone()).is_err(), "NaN weight");
    m.channels[1].weights[2] = 0.5;
    m.channels[2].weights_3d = Some(vec![0.1; 8]);
    let err = Texture::from_model(m.clone())
        .expect_err("short")
        .to_string();
    assert!(err.contains("channels[2].weights_3d"), "{err}");
    m.channels[2].weights_3d = Some(vec![0.1, 0.2, -0.3, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]);
    let err = Texture::from_model(m.clone())
        .expect_err("negative")
        .to_string();
    assert!(err.contains("channels[2].weights_3d[2]"), "{err}");
    m.channels[2].weights_3d = None;
    m.channels[0].transfer = Transfer::Quantiles(vec![0.5, 0.4, 0.6]);
    let err = Texture::from_model(m).expect_err("decreasing").to_string();
    assert!(err.contains("quantiles[1]"), "{err}");
    assert!(Texture::from_json("{not json").is_err(), "malformed JSON");
    assert!(
        Texture::from_json(&json.replacen("\"seed\"", "\"sed\"", 1)).is_err(),
        "unknown field"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn eval_is_finite_repeatable_and_continuous(
        x in -1.0e7f32..1.0e7, y in -1.0e7f32..1.0e7, z in -1.0e4f32..1.0e4,
    ) {
        let t = texture_for_props();
        let a = t.eval([x, y]);
        prop_assert!(a.iter().all(|v| v.is_finite()), "{:?} at {}, {}", a, x, y);
        prop_assert_eq!(a, t.eval([x, y]));
        let s = t.eval_3d([x, y, z]);
        prop_assert!(s.iter().all(|v| v.is_finite()), "{:?}", s);
        // Continuity near moderate coordinates: a step of 1e-3 px changes little.
        let (cx, cy) = (x / 1e4, y / 1e4);
        let b = t.eval([cx, cy]);
        let c = t.eval([cx + 1e-3, cy]);
        for (u, v) in b.iter().zip(&c) {
            prop_assert!((u - v).abs() < 0.02, "jump {:?} → {:?} at {}, {}", b, c, cx, cy);
        }
    }

    #[test]
    fn eval_handles_extreme_coordinates(x in proptest::num::f32::ANY, y in proptest::num::f32::NORMAL) {
        let t = texture_for_props();
        if x.is_finite() {
            let v = t.eval([x, y]);
            prop_assert!(v.iter().all(|c| c.is_finite()), "{:?} at {}, {}", v, x, y);
            let s = t.eval_3d([y, x, 1e30]);
            prop_assert!(s.iter().all(|c| c.is_finite()), "{:?}", s);
        }
    }
}

fn texture_for_props() -> &'static Texture {
    static T: std::sync::OnceLock<Texture> = std::sync::OnceLock::new();
    T.get_or_init(rock)
}

#[test]
fn continuous_across_cell_borders() {
    // Band i reads its tile at q = (x − 0.5)·D·2^-i + o + φ (D coefficients per pixel in band 0);
    // its B-spline cell changes where q − 0.5 is an integer: at x_k = 0.5 + (k + 0.5 − φ)·2^i/D.
    // Probe both sides of such borders of bands 0–3; a kernel that is not continuous there jumps
    // by a sizeable part of the band's amplitude.
    let t = texture_for_props();
    let phi = f64::from(pistex::noise::SAMPLE_PHASE);
    let d = f64::from(t.model().noise.density());
    for band in 0..4 {
        let spacing = f64::from(1u32 << band) / d;
        for k in -20..20 {
            let x = (0.5 + spacing * (f64::from(k) + 0.5 - phi)) as f32;
            let a = t.eval([x - 1e-3, 3.3]);
            let b = t.eval([x + 1e-3, 3.3]);
            for (u, v) in a.iter().zip(&b) {
                // Measured below 2e-4 (the gradient times the 2e-3 step).
                assert!(
                    (u - v).abs() < 2e-3,
                    "band {band} border x = {x}: {a:?} vs {b:?}"
                );
            }
        }
    }
}

/// `tileable(P)`: the render repeats every P px, and the wrap-around edge looks like any other pair
/// of neighbouring columns (and rows); a plain render's wrap is far rougher.
#[test]
fn tileable_renders_have_no_seam() {
    let t = rock();
    let p = 192u32;
    let tile = t.tileable(p).expect("tileable");
    assert!(t.tileable(100).is_err(), "period must be a multiple of 64");
    for (x, y) in [(3.5f32, 7.25f32), (150.0, 20.5), (-33.3, 411.0)] {
        let a = tile.eval([x, y]);
        let b = tile.eval([x + p as f32, y - 2.0 * p as f32]);
        for c in 0..3 {
            assert!(
                (a[c] - b[c]).abs() < 1e-4,
                "not periodic at ({x}, {y}): {a:?} vs {b:?}"
            );
        }
    }
    let frame = Frame::new(p, p);
    let seam = |px: &[[f32; 3]]| {
        let w = p as usize;
        let d = |i: usize, j: usize| (0..3).map(|c| (px[i][c] - px[j][c]).abs()).sum::<f32>();
        let wrap: f32 = (0..w)
            .map(|r| d(r * w + w - 1, r * w) + d((w - 1) * w + r, r))
            .sum();
        let inner: f32 = (0..w)
            .map(|r| {
                (0..w - 1)
                    .map(|k| d(r * w + k, r * w + k + 1) + d(k * w + r, (k + 1) * w + r))
                    .sum::<f32>()
            })
            .sum::<f32>()
            / (w - 1) as f32;
        wrap / inner
    };
    let tileable = seam(&tile.render(&frame).expect("render"));
    let plain = seam(&t.render(&frame).expect("render"));
    // Measured: 0.89 tileable (0.92 at P = 256), 1.93 plain; single interior lines of the tileable
    // render range 0.81–1.31 (one line's pairs are correlated).
    assert!(
        (0.8..1.2).contains(&tileable),
        "tileable wrap/inner = {tileable}"
    );
    assert!(plain > 1.4, "plain wrap/inner = {plain}");
}

/// With histogram matching the band sum is divided by `σ_M = sqrt(σ_N² Σ w_i²)` before the curve: for
/// the identity curve (knots at their own z) the output is z itself, of unit variance whatever the
/// weights. Weights whose σ_M is far from 1 make dropping the division, or σ_N² in σ_M, visible.
#[test]
fn the_band_sum_is_normalised_by_sigma_m() {
    let mut m = rock().model().clone();
    m.channels.truncate(1);
    m.channels[0].axis = vec![1.0, 1.0, 1.0];
    // Fine bands only (many coefficients in the render), Σ w² = 9.25: σ_M ≈ 1.6.
    m.channels[0].weights = vec![2.0, 2.0, 1.0, 0.5];
    // The default model is directional: its first 4 bands keep their profiles (own tiles, whose
    // variance is the isotropic tile's σ_N², docs/FORMAT.md §2c).
    if let Some(a) = &mut m.anisotropy {
        a.bands.truncate(4);
    }
    m.channels[0].transfer = Transfer::Quantiles(
        pistex::quantile_levels(10)
            .iter()
            .map(|&z| z as f32)
            .collect(),
    );
    m.channels[0].range = None;
    m.rgb_range = None;
    let t = Texture::from_model(m).expect("model");
    let px = t.render(&Frame::new(1024, 1024)).expect("render");
    let (mean, sd) = crate::common::mean_std_0(&px);
    eprintln!("z: std {sd:.4}, mean {mean:.4}");
    // Measured std 1.0038, mean 0.0003; without 1/σ_M the std is σ_M ≈ 1.6, with σ_M missing σ_N²
    // about 0.5.
    assert!((sd - 1.0).abs() < 0.02, "std of z = {sd:.4}");
    assert!(mean.abs() < 0.02, "mean of z = {mean:.4}");
}

/// A tileable texture's bands read tiles of other sizes (variances 0.23–0.50 against 0.27), with
/// rescaled gains: anti-aliasing must take each band's own variance, so a zoomed-out tileable render
/// has the statistics of a zoomed-out plain one; and its solid texture is the source's.
#[test]
fn tileable_textures_filter_like_plain_ones_and_keep_the_solid() {
    let t = rock();
    let tile = t.tileable(1024).expect("tileable");
    for p in [[3.5f32, 7.25, 1.0], [-100.0, 40.0, 33.3]] {
        assert_eq!(
            tile.eval_3d(p),
            t.eval_3d(p),
            "solid texture unchanged at {p:?}"
        );
    }
    let frame = Frame::new(256, 256).with_scale(1.0 / 8.0);
    let stats = crate::common::mean_std_0;
    let (m0, s0) = stats(&t.render(&frame).expect("plain"));
    let (m1, s1) = stats(&tile.render(&frame).expect("tileable"));
    eprintln!("tileable zoomed out: mean {m1:.4}/{m0:.4}, std {s1:.4}/{s0:.4}");
    // Measured mean 0.3983 against 0.3979, std 0.0764 against 0.0769.
    assert!((m1 - m0).abs() < 0.01, "mean {m1:.4} against {m0:.4}");
    assert!((s1 / s0 - 1.0).abs() < 0.05, "std {s1:.4} against {s0:.4}");
}

/// Float renders of every shipped photo's texture stay inside the photo's own range (the transfer
/// tails and the colour are clamped to what the photo holds).
#[test]
fn float_renders_stay_inside_the_photos_range() {
    for name in crate::common::PHOTOS {
        let ex = photo(name);
        let t = pistex::analyze_with(&ex, &AnalysisParams::default()).expect("analysis");
        let [lo, hi] = t.model().rgb_range.expect("analysis writes the range");
        let lo_photo = [0, 1, 2].map(|k| ex.pixels().iter().map(|p| p[k]).fold(f32::MAX, f32::min));
        assert_eq!(lo, lo_photo, "{name}: range is the photo's");
        for frame in [Frame::new(512, 512), Frame::new(256, 256).with_z(Some(9.7))] {
            let px = t.render(&frame).expect("render");
            let outside = px
                .iter()
                .flatten()
                .zip((0..3).cycle())
                .filter(|&(&v, k)| !(lo[k]..=hi[k]).contains(&v) || !(0.0..=1.0).contains(&v))
                .count();
            assert_eq!(
                outside, 0,
                "{name} {frame:?}: {outside} values outside the range"
            );
        }
    }
}

/// A format-1 model file and three 16-bit renders of it, all written by the last build before
/// format 2 (`testdata/format1/`): this build must read the file and render the same images.
#[test]
fn format_1_files_render_as_before() {
    let dir = format!("{}/../../testdata/format1", env!("CARGO_MANIFEST_DIR"));
    let json = std::fs::read_to_string(format!("{dir}/rock_nexuiz.pistex.json")).expect("model");
    let t = Texture::from_json(&json).expect("a format-1 file loads");
    assert_eq!(t.model().format, 1, "the file is format 1");
    assert_eq!(
        t.model().noise,
        pistex::noise::NoiseKind::CookDeRose,
        "format 1 means Cook–DeRose noise"
    );
    let frames = [
        ("flat.png", Frame::new(96, 96).with_origin([-37.5, 91.0])),
        ("slice.png", Frame::new(96, 96).with_z(Some(7.5))),
        (
            "zoomed.png",
            Frame::new(64, 64)
                .with_scale(0.125)
                .with_origin([1000.0, -300.0]),
        ),
    ];
    for (file, frame) in frames {
        let want = image::open(format!("{dir}/{file}"))
            .expect("reference")
            .to_rgb16();
        let have = t.render(&frame).expect("render");
        let mut worst = 0i32;
        for (p, q) in have.iter().zip(want.pixels()) {
            for (&v, &r) in p.iter().zip(&q.0) {
                let v = (v.clamp(0.0, 1.0) * 65535.0).round() as i32;
                worst = worst.max((v - i32::from(r)).abs());
            }
        }
        // Equal up to the last bit of a 16-bit level where a value lies on a rounding boundary.
        assert!(
            worst <= 1,
            "{file}: differs by up to {worst}/65535 from the format-1 build"
        );
    }
}

/// A render far from the origin has the statistics of one near it (docs/METHOD.md §20): at 10⁹ and
/// 10¹² exemplar pixels, the band energies, the value distributions and the angular spectrum differ
/// from those at the origin by no more than those of a second frame near the origin do. (With
/// `f32` coordinates a row at 10⁹ has one value per 64 pixels: its fine bands are tens of dB low.)
#[test]
fn far_renders_have_the_statistics_of_the_origin() {
    let t = crate::common::texture("gravel_skimage");
    let size = 512u32;
    let at = |o: [f64; 2]| {
        t.render(&Frame::new(size, size).with_origin(o))
            .expect("render")
    };
    let base = at([0.0, 0.0]);
    let stats = |o: [f64; 2]| {
        let c = pistex::measure::compare(&base, [size, size], &at(o), [size, size])
            .expect("comparison");
        // The five finest octaves: where lost precision shows (the coarse ones vary with the
        // frame, a 512² frame holding few of their features).
        let worst = c.band_error_db[..5]
            .iter()
            .fold(0.0f64, |m, e| m.max(e.abs()));
        (worst, c.mean_wasserstein, c.angular_error_db)
    };
    // Measured: a second frame near the origin (5000, −7000) differs by 0.29 dB at worst in
    // the five finest octaves, W1 0.41 levels, angular 0.32 dB; the frames at 10⁹ and 10¹² by
    // 0.40–0.62 dB, 0.40–1.39 levels and 0.30–0.41 dB (independent frames of gravel vary this
    // much; lost precision costs the finest octaves tens of dB).
    for o in [
        [5_000.0, -7_000.0],
        [1.0e9, -3.0e9],
        [1.0e12, 1.0e12],
        [-4.0e12, 2.5e11],
    ] {
        let (band, w1, angular) = stats(o);
        eprintln!("{o:?}: worst band {band:.3} dB, W1 {w1:.3}, angular {angular:.3} dB");
        assert!(band < 1.0, "{o:?}: a fine octave {band:.2} dB off");
        assert!(w1 < 3.0, "{o:?}: W1 {w1:.2} levels");
        assert!(angular < 1.0, "{o:?}: angular spectrum {angular:.2} dB off");
    }
}
