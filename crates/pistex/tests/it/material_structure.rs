//! Structured materials (docs/METHOD.md §21.6): one structure layer for every map of a set, cut
//! in the same places, through every evaluation path, with the photos' cross-map correlations.

use crate::common::map_set;
use pistex::measure::{compare, compare_maps, correlation_matrix};
use pistex::{AnalysisParams, Example, Frame, MapExample, Material, StructureMode};

/// The shipped map sets and the maps analysed (the `normal` maps are fitted, not analysed).
const SETS: [(&str, &[&str]); 3] = [
    ("bark_nexuiz", &["albedo", "height"]),
    ("concrete_nexuiz", &["albedo", "gloss", "height"]),
    ("plaster_cube2", &["albedo", "height", "specular"]),
];

/// Where the renders start: far from the frame the analysis renders (an unseen realisation).
const ORIGIN: [f64; 2] = [20_000.0, -30_000.0];

fn with(maps: &[MapExample], structure: StructureMode) -> Material {
    pistex::analyze_maps(maps, &AnalysisParams::default().with_structure(structure))
        .expect("analysis")
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len(), "the same pixels");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// `on` adds one layer for the whole set (one channel per decorrelated channel, one image per
/// group of three, one placement); `off` adds none; `auto` decides as the albedo alone decides.
#[test]
fn structure_modes_decide_for_the_whole_set() {
    for (set, names) in SETS {
        let maps = map_set(set, names);
        let on = with(&maps, StructureMode::On);
        let layer = on.model().structure.as_ref().expect("on adds the layer");
        let channels = on.model().channels.len();
        assert_eq!(layer.channels(), channels, "{set}: a scale per channel");
        assert!(layer.is_grouped(), "{set}: a material's layer");
        assert_eq!(on.model().format, pistex::STRUCTURE_FORMAT, "{set}");
        let json: serde_json::Value = serde_json::from_str(&on.model().to_json()).expect("json");
        let detail = json["structure"]["detail"].as_array().expect("a list");
        assert_eq!(detail.len(), channels.div_ceil(3), "{set}: an image per 3");
        let off = with(&maps, StructureMode::Off);
        assert!(!off.has_structure(), "{set}: off");
        assert_eq!(off.model().format, pistex::MATERIAL_FORMAT, "{set}");
        let albedo = pistex::analyze_with(&maps[0].example, &AnalysisParams::default())
            .expect("albedo alone");
        let auto = with(&maps, StructureMode::Auto);
        eprintln!(
            "{set}: {channels} channels, {} kB of detail, auto {}",
            layer.encoded_len() / 1000,
            auto.has_structure()
        );
        assert_eq!(
            auto.has_structure(),
            albedo.has_structure(),
            "{set}: auto decides as the albedo alone"
        );
    }
}

/// The layer is purely additive: without it a structured material is the material
/// `--structure off` analyses, and its solid texture is that material's (the layer is 2D).
#[test]
fn dropping_the_layer_gives_the_off_material() {
    let maps = map_set("bark_nexuiz", &["albedo", "height"]);
    let on = with(&maps, StructureMode::On);
    let off = with(&maps, StructureMode::Off);
    let bare = on.without_structure().expect("without");
    assert_eq!(
        bare.model(),
        off.model(),
        "the layer removed is --structure off"
    );
    for p in [[1.5f64, -2.25, 7.0], [1e6, 3.0, -40.5], [-77.7, 12.1, 0.3]] {
        assert_eq!(on.eval_3d(p), off.eval_3d(p), "eval_3d at {p:?}");
    }
    let f = Frame::new(32, 16)
        .with_origin([-40.0, 9.0])
        .with_z(Some(3.5));
    assert_eq!(
        on.render(&f).expect("slice"),
        off.render(&f).expect("slice"),
        "a solid slice"
    );
    assert_ne!(on.eval([3.5f64, 4.5]), off.eval([3.5f64, 4.5]));
}

/// Every 2D path adds the layer: the coherent raster, zoomed in and out (anti-aliased, the
/// filtered material's points), tileable and far away equal point evaluation, and the gradient's
/// values are eval's; values and normals in one pass equal the two passes.
#[test]
fn structured_material_renders_equal_point_evaluation() {
    let maps = map_set("bark_nexuiz", &["albedo", "height"]);
    let m = with(&maps, StructureMode::On);
    let tileable = m.tileable(128).expect("tileable");
    let independent = {
        let mut model = m.model().clone();
        model.band_coherence = None;
        Material::from_model(model).expect("material")
    };
    let n = m.outputs();
    let cases: [(&str, &Material, Frame); 6] = [
        (
            "scale 1",
            &m,
            Frame::new(48, 24).with_origin([500.0, -700.0]),
        ),
        (
            "zoomed in",
            &m,
            Frame::new(40, 24)
                .with_origin([-31.3, 17.9])
                .with_scale(2.7),
        ),
        (
            "zoomed out",
            &m,
            Frame::new(40, 24)
                .with_origin([123.0, 456.0])
                .with_scale(0.2),
        ),
        (
            "tileable",
            &tileable,
            Frame::new(40, 24).with_origin([250.0, -3.0]),
        ),
        ("far", &m, Frame::new(40, 24).with_origin([1e9, -3e10])),
        (
            "independent",
            &independent,
            Frame::new(40, 24).with_origin([-17.25, 300.5]),
        ),
    ];
    for (what, mat, f) in cases {
        let render = mat.render(&f).expect("render");
        assert_eq!(render.len(), (f.width * f.height) as usize * n);
        if f.scale < 1.0 {
            // Zoomed out, the material the frame renders (each group filtered at the footprint)
            // is the per-pixel pass's: the raster against it.
            let weights = mat.height_weights();
            let mut values = vec![0.0f32; render.len()];
            let mut normals = vec![[0.0f32; 3]; (f.width * f.height) as usize];
            mat.render_rows_with_normals(
                &f,
                0,
                &mut values,
                (&weights, 8.0, pistex::NormalConvention::OpenGl),
                &mut normals,
            )
            .expect("one pass");
            let d = max_diff(&render, &values);
            eprintln!("{what}: raster − per-pixel pass {d:e}");
            assert!(d < 2e-5, "{what}: raster against the per-pixel pass: {d}");
            continue;
        }
        let mut eval = Vec::with_capacity(render.len());
        let mut grad = Vec::with_capacity(render.len());
        for j in 0..f.height {
            for i in 0..f.width {
                let p = [
                    f.origin[0] + (f64::from(i) + 0.5) / f.scale,
                    f.origin[1] + (f64::from(j) + 0.5) / f.scale,
                ];
                eval.extend(mat.eval(p));
                grad.extend(mat.eval_with_gradient(p).value);
            }
        }
        let (d_eval, d_grad) = (max_diff(&render, &eval), max_diff(&grad, &eval));
        eprintln!("{what}: render − eval {d_eval:e}, gradient value − eval {d_grad:e}");
        assert!(d_eval < 2e-5, "{what}: render against eval: {d_eval}");
        assert!(
            d_grad < 2e-6,
            "{what}: the gradient's value is eval's: {d_grad}"
        );
    }
    // The tileable material repeats.
    let a = tileable
        .render(&Frame::new(64, 32).with_origin([0.0, 0.0]))
        .expect("render");
    let b = tileable
        .render(&Frame::new(64, 32).with_origin([128.0, -256.0]))
        .expect("render");
    let d = max_diff(&a, &b);
    assert!(d < 1e-5, "a period away: {d}");
}

/// A structured material's file reads back as the same material (the same render bits), and a
/// damaged group image is refused naming it.
#[test]
fn structured_materials_round_trip() {
    let maps = map_set("concrete_nexuiz", &["albedo", "gloss", "height"]);
    let m = with(&maps, StructureMode::On);
    let json = m.model().to_json();
    assert!(json.contains("\"format\": 4"), "format 4");
    let back = Material::from_json(&json).expect("reads back");
    assert_eq!(back.model(), m.model());
    let f = Frame::new(40, 24).with_origin([-100.0, 33.0]);
    assert_eq!(
        back.render(&f).expect("render"),
        m.render(&f).expect("render")
    );
    let mut v: serde_json::Value = serde_json::from_str(&json).expect("json");
    let second = v["structure"]["detail"][1]
        .as_str()
        .expect("image 1")
        .to_string();
    v["structure"]["detail"][1] = serde_json::Value::String(second[..second.len() / 2].into());
    let e = Material::from_json(&v.to_string()).expect_err("truncated image");
    assert!(chain(&e).contains("structure.detail[1]"), "{}", chain(&e));
    // A single image where the material needs a list.
    let first = v["structure"]["detail"][0].clone();
    v["structure"]["detail"] = first;
    let e = Material::from_json(&v.to_string()).expect_err("one image");
    assert!(chain(&e).contains("list of images"), "{}", chain(&e));
}

/// An error with its sources, as the command-line tool prints it.
fn chain(e: &pistex::Error) -> String {
    let mut msg = e.to_string();
    let mut source = std::error::Error::source(e);
    while let Some(s) = source {
        msg = format!("{msg}: {s}");
        source = s.source();
    }
    msg
}

/// Cross-map correlations of a structured material's render, at twice the set's size far from
/// the analysis' frame, against the photos' own (the Gaussian material's beside it).
#[test]
fn structured_materials_keep_cross_map_correlations() {
    // Measured: bark 0.011 (Gaussian 0.029), plaster 0.004 (Gaussian 0.020), concrete 0.151
    // (Gaussian 0.070), above the goal of 0.05: the albedo–height pairs (0.851 in the photos,
    // 0.704 rendered) and albedo–gloss (0.354, 0.255). The transfer curves of concrete's skewed
    // channels map the blend's heavier-tailed `z` to a larger spread (the render's first two
    // decorrelated channels: 1.19× and 1.89× the photos' variance, correlated by −0.36;
    // docs/QUALITY.md "Structured materials").
    for (set, names, max_r) in [
        ("bark_nexuiz", SETS[0].1, 0.05),
        ("plaster_cube2", SETS[2].1, 0.05),
        ("concrete_nexuiz", SETS[1].1, 0.17),
    ] {
        let maps = map_set(set, names);
        let (w, h) = (maps[0].example.width(), maps[0].example.height());
        let frame = Frame::new(2 * w, 2 * h).with_origin(ORIGIN);
        let error = |m: &Material| {
            let render = m.render(&frame).expect("render");
            compare_maps(&maps, m.maps(), &render, [2 * w, 2 * h])
                .expect("compare")
                .correlation_error
        };
        let on = error(&with(&maps, StructureMode::On));
        let off = error(&with(&maps, StructureMode::Off));
        eprintln!("{set}: max |Δr| structured {on:.3}, Gaussian {off:.3}");
        assert!(on <= max_r, "{set}: structured |Δr| {on}");
    }
}

/// Normals from the blended height gradient follow the rendered height: at a 4x zoom, the
/// normal's x and y against the finite differences of the rendered height correlate by at least
/// 0.9 (with the signs of the OpenGL convention).
#[test]
fn structured_normals_follow_the_rendered_height() {
    for (set, names) in SETS {
        let maps = map_set(set, names);
        let m = with(&maps, StructureMode::On);
        let (w, h) = (160u32, 160u32);
        let frame = Frame::new(w, h).with_origin([37.0, -91.0]).with_scale(4.0);
        let values = m.render(&frame).expect("render");
        let n = m.outputs();
        let weights = m.height_weights();
        let height = |x: u32, y: u32| -> f64 {
            let px = &values[(y * w + x) as usize * n..][..n];
            px.iter()
                .zip(&weights)
                .map(|(&v, &k)| f64::from(v * k))
                .sum()
        };
        let mut normals = vec![[0.0f32; 3]; (w * h) as usize];
        m.render_normal_rows(
            &frame,
            0,
            (&weights, 8.0, pistex::NormalConvention::OpenGl),
            &mut normals,
        )
        .expect("normals");
        let (mut gx, mut gy, mut nx, mut ny) = (vec![], vec![], vec![], vec![]);
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                gx.push(height(x + 1, y) - height(x - 1, y));
                gy.push(height(x, y + 1) - height(x, y - 1));
                let v = normals[(y * w + x) as usize];
                nx.push(f64::from(v[0]));
                ny.push(f64::from(v[1]));
            }
        }
        let r = |a: Vec<f64>, b: Vec<f64>| correlation_matrix(&[a, b])[0][1];
        let (rx, ry) = (-r(nx, gx), r(ny, gy));
        eprintln!("{set}: r(−n_x, Δh/Δx) = {rx:.3}, r(n_y, Δh/Δy) = {ry:.3}");
        assert!(rx >= 0.9 && ry >= 0.9, "{set}: {rx}, {ry}");
    }
}

/// The top `rows` rows (`from` the first) of a map.
fn rows(map: &MapExample, from: u32, count: u32) -> MapExample {
    let e = &map.example;
    let w = e.width() as usize;
    let px = e.pixels()[from as usize * w..(from + count) as usize * w].to_vec();
    MapExample::new(
        map.name.clone(),
        Example::from_rgb(e.width(), count, px).expect("rows"),
    )
}

/// The held-out-half subband kurtosis gap of the albedo (docs/QUALITY.md "Held-out halves"):
/// analysed from the top halves of all the maps, rendered at twice the half far away, as 8-bit
/// values, against the bottom half of the albedo; as good as the single-photo analysis of the
/// albedo's top half, both with the layer.
#[test]
fn structured_albedo_is_as_good_as_the_albedo_alone() {
    let quantised = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() / 255.0;
    for (set, names) in SETS {
        let maps = map_set(set, names);
        let (w, h) = (maps[0].example.width(), maps[0].example.height());
        let half = h / 2;
        let top: Vec<MapExample> = maps.iter().map(|m| rows(m, 0, half)).collect();
        let bottom = rows(&maps[0], half, half);
        let frame = Frame::new(2 * w, 2 * half).with_origin(ORIGIN);
        let on = AnalysisParams::default().with_structure(StructureMode::On);
        let material = pistex::analyze_maps(&top, &on).expect("material");
        let values = material.render(&frame).expect("render");
        let n = material.outputs();
        let albedo = material.map_outputs(0);
        let from_material: Vec<[f32; 3]> = values
            .chunks_exact(n)
            .map(|px| std::array::from_fn(|k| quantised(px[albedo.start + k])))
            .collect();
        let photo = pistex::analyze_with(&top[0].example, &on).expect("photo");
        let from_photo: Vec<[f32; 3]> = photo
            .render(&frame)
            .expect("render")
            .iter()
            .map(|p| p.map(quantised))
            .collect();
        let gap = |c: &[[f32; 3]], size: [u32; 2]| {
            compare(bottom.example.pixels(), [w, half], c, size)
                .expect("compare")
                .kurtosis_gap
        };
        let floor = gap(top[0].example.pixels(), [w, half]);
        let (k_material, k_photo) = (
            gap(&from_material, [2 * w, 2 * half]),
            gap(&from_photo, [2 * w, 2 * half]),
        );
        eprintln!(
            "{set}: held-out kurtosis gap of the albedo: material {k_material:.3}, albedo alone \
             {k_photo:.3}, floor {floor:.3}"
        );
        assert!(
            k_material <= k_photo,
            "{set}: material {k_material} against the albedo alone {k_photo}"
        );
    }
}

/// A set of one map is the photo's analysis with the same parameters: with the layer, the photo's
/// format-4 model (its detail one image).
#[test]
fn one_structured_map_is_the_photos_model() {
    let maps = map_set("bark_nexuiz", &["albedo"]);
    let on = AnalysisParams::default().with_structure(StructureMode::On);
    let one = pistex::analyze_maps(&maps, &on).expect("one map");
    let photo = pistex::analyze_with(&maps[0].example, &on).expect("photo");
    assert_eq!(one.model(), photo.model());
    let layer = one.model().structure.as_ref().expect("a layer");
    assert!(!layer.is_grouped(), "a photo's layer");
    let json: serde_json::Value = serde_json::from_str(&one.model().to_json()).expect("json");
    assert!(json["structure"]["detail"].is_string(), "one image");
}
