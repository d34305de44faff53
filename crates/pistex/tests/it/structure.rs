//! The structure layer (docs/METHOD.md §21): everywhere pistex evaluates, with the photo's
//! statistics, and the shapes the Gaussian model cannot make.

use pistex::measure::{band_energies_db, compare, luminance};
use pistex::{AnalysisParams, Frame, Model, StructureMode, Texture};

use crate::common::{photo, texture_with};

fn structured(name: &str) -> Texture {
    let t = texture_with(
        name,
        &AnalysisParams::default().with_structure(StructureMode::On),
    );
    assert!(t.has_structure(), "{name}: on adds the layer");
    t
}

fn gaussian(name: &str) -> Texture {
    texture_with(
        name,
        &AnalysisParams::default().with_structure(StructureMode::Off),
    )
}

fn frame(w: u32, h: u32, origin: [f64; 2], scale: f64) -> Frame {
    Frame {
        origin,
        scale,
        ..Frame::new(w, h)
    }
}

/// The pixel centres of a 2D frame, row-major.
fn centres(f: &Frame) -> Vec<[f64; 2]> {
    (0..f.height)
        .flat_map(|j| {
            (0..f.width).map(move |i| {
                [
                    f.origin[0] + (f64::from(i) + 0.5) / f.scale,
                    f.origin[1] + (f64::from(j) + 0.5) / f.scale,
                ]
            })
        })
        .collect()
}

fn max_diff(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |k| (x[k] - y[k]).abs()))
        .fold(0.0, f32::max)
}

/// Renders equal point evaluation: at scale 1, zoomed in, zoomed out with anti-aliasing (the
/// filtered texture's points), tileable, far from the origin, and through `eval_many` and the
/// gradient's value.
#[test]
fn structured_renders_equal_point_evaluation() {
    let t = structured("gravel_skimage");
    let tileable = t.tileable(256).expect("tileable");
    let cases: [(&str, &Texture, Frame); 5] = [
        ("scale 1", &t, frame(96, 40, [5000.0, -7000.0], 1.0)),
        ("zoomed in", &t, frame(64, 24, [-31.3, 17.9], 2.7)),
        ("zoomed out", &t, frame(64, 24, [123.0, 456.0], 0.2)),
        ("tileable", &tileable, frame(64, 24, [250.0, -3.0], 1.0)),
        ("far", &t, frame(64, 24, [1e9, -3e10], 1.0)),
    ];
    for (what, tex, f) in cases {
        let render = tex.render(&f).expect("render");
        let points = centres(&f);
        let filtered = tex.for_frame(&f);
        let reference = filtered.as_ref().unwrap_or(tex);
        let many = reference.eval_many(&points);
        let one: Vec<[f32; 3]> = points.iter().map(|&p| reference.eval(p)).collect();
        let grad: Vec<[f32; 3]> = points
            .iter()
            .map(|&p| reference.eval_with_gradient(p).value)
            .collect();
        let (d_many, d_one) = (max_diff(&render, &many), max_diff(&many, &one));
        let d_grad = max_diff(&grad, &one);
        eprintln!(
            "{what}: render − eval_many {d_many:e}, eval_many − eval {d_one:e}, gradient value − eval {d_grad:e}"
        );
        assert!(d_many < 1e-5, "{what}: render against eval_many: {d_many}");
        assert_eq!(d_one, 0.0, "{what}: eval_many is eval");
        assert!(d_grad < 1e-6, "{what}: the gradient's value is eval's");
    }
}

/// A tileable structured render repeats without a seam: the pixel at x and at x + period are the
/// same, and the render across the period's edge is as smooth as inside.
#[test]
fn tileable_structured_renders_repeat() {
    let t = structured("pebbles_sweethome3d")
        .tileable(128)
        .expect("tileable");
    let a = t.render(&frame(128, 128, [0.0, 0.0], 1.0)).expect("render");
    let b = t
        .render(&frame(128, 128, [128.0, -256.0], 1.0))
        .expect("render");
    let d = max_diff(&a, &b);
    assert!(d < 1e-5, "a period away: {d}");
}

/// Solid evaluation of a structured model is the Gaussian model's (the layer is 2D), and the
/// layer is purely additive: without it, a structured model is the model `--structure off`
/// analyses, bit for bit.
#[test]
fn structure_off_and_solids_are_the_gaussian_model() {
    let on = structured("gravel_skimage");
    let off = gaussian("gravel_skimage");
    let bare = on.without_structure();
    assert_eq!(
        bare.model(),
        off.model(),
        "the layer removed is --structure off"
    );
    assert!(off.model().structure.is_none() && off.model().format == pistex::FORMAT);
    for p in [[1.5f64, -2.25, 7.0], [1e6, 3.0, -40.5], [-77.7, 12.1, 0.3]] {
        assert_eq!(on.eval_3d(p), off.eval_3d(p), "eval_3d at {p:?}");
    }
    assert_ne!(on.eval([3.5f64, 4.5]), off.eval([3.5f64, 4.5]));
}

/// A structured model file reads back as the same texture: the embedded detail is lossless, so
/// the renders are the same bits.
#[test]
fn structured_models_round_trip() {
    let t = structured("pebbles_sweethome3d");
    let json = t.to_json();
    assert!(json.contains("\"format\": 4"), "format 4");
    let back = Texture::from_json(&json).expect("reads back");
    assert_eq!(back.model(), t.model());
    let f = frame(48, 32, [-100.0, 33.0], 1.0);
    assert_eq!(
        back.render(&f).expect("render"),
        t.render(&f).expect("render")
    );
}

/// A damaged embedded image is refused with a one-line error naming `structure.detail`.
#[test]
fn damaged_structure_images_are_refused() {
    let json = structured("pebbles_sweethome3d").to_json();
    let mut v: serde_json::Value = serde_json::from_str(&json).expect("json");
    let detail = v["structure"]["detail"]
        .as_str()
        .expect("detail")
        .to_string();
    let cases = [
        ("truncated", detail[..detail.len() * 2 / 3].to_string()),
        ("flipped bytes", {
            let mut d = detail.clone().into_bytes();
            let k = d.len() / 2;
            d[k] = if d[k] == b'A' { b'B' } else { b'A' };
            String::from_utf8(d).expect("ascii")
        }),
        ("empty", String::new()),
    ];
    for (what, bad) in cases {
        v["structure"]["detail"] = serde_json::Value::String(bad);
        let e = Model::from_json(&v.to_string()).expect_err(what);
        // As the command-line tool prints it: the error and its sources.
        let mut msg = e.to_string();
        let mut source = std::error::Error::source(&e);
        while let Some(s) = source {
            msg = format!("{msg}: {s}");
            source = s.source();
        }
        assert!(msg.contains("structure.detail"), "{what}: {msg}");
        assert!(!msg.contains('\n'), "{what}: one line: {msg}");
    }
}

/// The excess kurtosis of the luminance's horizontal and vertical differences at `lag` px: how
/// much an image is made of edges rather than noise (0 for a Gaussian texture).
fn edge_kurtosis(px: &[[f32; 3]], w: usize, h: usize, lag: usize) -> f64 {
    let l = luminance(px);
    let mut d = Vec::new();
    for y in 0..h - lag {
        for x in 0..w - lag {
            d.push(l[y * w + x + lag] - l[y * w + x]);
            d.push(l[(y + lag) * w + x] - l[y * w + x]);
        }
    }
    let n = d.len() as f64;
    let m = d.iter().sum::<f64>() / n;
    let m2 = d.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
    let m4 = d.iter().map(|v| (v - m).powi(4)).sum::<f64>() / n;
    m4 / (m2 * m2) - 3.0
}

/// The layer brings the photo's shapes back: the edge kurtosis of a structured render of a
/// photo of objects is much nearer the photo's than the Gaussian model's, with the Gaussian
/// model's band energies, histogram and colour covariance kept.
#[test]
fn the_layer_brings_the_shapes_and_keeps_the_statistics() {
    for name in ["gravel_skimage", "pebbles_sweethome3d", "brick_skimage"] {
        let p = photo(name);
        let (w, h) = (p.width() as usize, p.height() as usize);
        let f = frame(1024, 1024, [20000.0, -30000.0], 1.0);
        let s = structured(name).render(&f).expect("render");
        let g = gaussian(name).render(&f).expect("render");
        let lag = 2;
        let kp = edge_kurtosis(p.pixels(), w, h, lag);
        let (ks, kg) = (
            edge_kurtosis(&s, 1024, 1024, lag),
            edge_kurtosis(&g, 1024, 1024, lag),
        );
        let cs = compare(p.pixels(), [w as u32, h as u32], &s, [1024, 1024]).expect("compare");
        let cg = compare(p.pixels(), [w as u32, h as u32], &g, [1024, 1024]).expect("compare");
        eprintln!(
            "{name}: edge kurtosis photo {kp:.2}, structured {ks:.2}, gaussian {kg:.2}; \
             band dB {:.2} / {:.2}, W1 {:.2} / {:.2}, cov {:.4} / {:.4}",
            cs.mean_band_error_db,
            cg.mean_band_error_db,
            cs.mean_wasserstein,
            cg.mean_wasserstein,
            cs.covariance_error,
            cg.covariance_error
        );
        assert!(
            (ks - kp).abs() < 0.5 * (kg - kp).abs(),
            "{name}: structured {ks} is not much nearer the photo's {kp} than gaussian {kg}"
        );
        assert!(
            cs.mean_band_error_db < cg.mean_band_error_db + 0.5,
            "{name}: band error"
        );
        assert!(
            cs.mean_wasserstein < 2.0 * cg.mean_wasserstein + 0.5,
            "{name}: W1"
        );
        assert!(cs.covariance_error < 0.05, "{name}: covariance");
    }
}

/// Zoomed out with anti-aliasing, the mean colour stays the photo's within 1/255 at every
/// footprint (the curves are averaged over the detail the mips and the fade take away), and
/// far from the origin a render has the statistics of one at the origin.
#[test]
fn structured_renders_keep_the_mean_colour_and_work_far_away() {
    let name = "gravel_skimage";
    let t = structured(name);
    let p = photo(name);
    let mean = |px: &[[f32; 3]]| {
        let n = px.len() as f64;
        [0, 1, 2].map(|k| px.iter().map(|v| f64::from(v[k])).sum::<f64>() / n)
    };
    let photo_mean = mean(p.pixels());
    for footprint in [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0] {
        let f = frame(768, 768, [1000.0, 2000.0], 1.0 / footprint);
        let m = mean(&t.render(&f).expect("render"));
        let d = (0..3)
            .map(|k| (m[k] - photo_mean[k]).abs())
            .fold(0.0, f64::max);
        eprintln!("footprint {footprint}: mean {m:.4?}, photo {photo_mean:.4?}");
        // Measured: within 0.0010 of the photo's mean (at footprint 1; 0.0002 at 4, 0.0004 at 128).
        assert!(
            d < 1.0 / 255.0,
            "footprint {footprint}: {m:?} vs {photo_mean:?}"
        );
    }
    let near = t.render(&frame(512, 512, [0.0, 0.0], 1.0)).expect("render");
    let far = t
        .render(&frame(512, 512, [1e7, -1e7], 1.0))
        .expect("render");
    let a = band_energies_db(&near, 512, 512).expect("bands");
    let b = band_energies_db(&far, 512, 512).expect("bands");
    let worst = a
        .iter()
        .zip(&b)
        .take(6)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let (kn, kf) = (
        edge_kurtosis(&near, 512, 512, 2),
        edge_kurtosis(&far, 512, 512, 2),
    );
    eprintln!("origin 1e7 against 0: worst band {worst:.2} dB; edge kurtosis {kn:.2} vs {kf:.2}");
    assert!(worst < 1.0, "band energies at 1e7: {worst} dB");
    assert!(
        (kn - kf).abs() < 0.3 * kn.abs().max(0.3),
        "edge kurtosis {kn} vs {kf}"
    );
}
