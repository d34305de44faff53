//! Materials (docs/METHOD.md §18, docs/QUALITY.md "Materials"): the shipped map sets analysed
//! together keep the correlations between their maps and each map's spectrum and histogram.

use crate::common::map_set;
use pistex::{AnalysisParams, Frame, Material, Model};

/// Each set analysed with the default parameters and rendered at twice its size far from the
/// frame the analysis renders (an unseen realisation): the largest error of a correlation
/// between channels of different maps, and per map the mean band error and W1.
#[test]
fn materials_keep_cross_map_correlations() {
    for (set, names, max_r, max_band, max_w1) in [
        // Measured (this render): Δr 0.019, band error 0.54 / 2.96 / 0.82 dB, W1 1.14 / 0.78 / 3.70.
        (
            "plaster_cube2",
            &["albedo", "height", "specular"][..],
            0.05,
            [1.5, 4.0, 2.0],
            5.0,
        ),
        // Measured: Δr 0.029, band error 0.75 / 0.64 dB, W1 1.68 / 4.31.
        (
            "bark_nexuiz",
            &["albedo", "height"][..],
            0.05,
            [1.5, 1.5, 0.0],
            6.0,
        ),
        // Measured: Δr 0.070, above the goal of 0.05: the pairs with the height map (albedo–height
        // 0.851 in the photos, 0.785 rendered; gloss–height 0.465 and 0.536), a bias seen at every
        // origin tried (0.059–0.091; docs/QUALITY.md). Band error 0.85 / 2.50 / 0.60 dB, W1
        // 0.47 / 0.55 / 0.74.
        (
            "concrete_nexuiz",
            &["albedo", "gloss", "height"][..],
            0.1,
            [1.5, 4.0, 1.5],
            2.0,
        ),
    ] {
        let maps = map_set(set, names);
        let material = pistex::analyze_maps(
            &maps,
            &AnalysisParams::default().with_structure(pistex::StructureMode::Off),
        )
        .expect("analysis");
        assert_eq!(
            material.maps().len(),
            names.len(),
            "{set}: every map analysed"
        );
        let (w, h) = (maps[0].example.width(), maps[0].example.height());
        let frame = Frame::new(2 * w, 2 * h).with_origin([20_000.0, -30_000.0]);
        let render = material.render(&frame).expect("render");
        let report = pistex::measure::compare_maps(&maps, material.maps(), &render, [2 * w, 2 * h])
            .expect("compare");
        let band: Vec<f64> = report
            .maps
            .iter()
            .map(|(_, c)| c.mean_band_error_db)
            .collect();
        let w1: Vec<f64> = report
            .maps
            .iter()
            .map(|(_, c)| c.mean_wasserstein)
            .collect();
        eprintln!(
            "{set}: max |Δr| {:.3}, band error dB {band:.2?}, W1 {w1:.2?}",
            report.correlation_error
        );
        assert!(
            report.correlation_error <= max_r,
            "{set}: |Δr| {}",
            report.correlation_error
        );
        for (m, (&b, &w)) in band.iter().zip(&w1).enumerate() {
            assert!(b <= max_band[m], "{set} map {m}: band error {b:.2} dB");
            assert!(w <= max_w1, "{set} map {m}: W1 {w:.2}");
        }
    }
}

/// Without the band coherence (independent decorrelated channels, the PCA alone) the height
/// maps lose their spectra: the coherence is what keeps them.
#[test]
fn band_coherence_keeps_the_height_spectrum() {
    let maps = map_set("bark_nexuiz", &["albedo", "height"]);
    let material = pistex::analyze_maps(
        &maps,
        &AnalysisParams::default().with_structure(pistex::StructureMode::Off),
    )
    .expect("analysis");
    let independent = Material::from_model(Model {
        band_coherence: None,
        ..material.model().clone()
    })
    .expect("model");
    let (w, h) = (256, 256);
    let frame = Frame::new(2 * w, 2 * h).with_origin([20_000.0, -30_000.0]);
    let band_error = |m: &Material| {
        let render = m.render(&frame).expect("render");
        pistex::measure::compare_maps(&maps, m.maps(), &render, [2 * w, 2 * h])
            .expect("compare")
            .maps[1]
            .1
            .mean_band_error_db
    };
    let (with, without) = (band_error(&material), band_error(&independent));
    eprintln!("bark height band error: {with:.2} dB with coherence, {without:.2} dB without");
    // Measured: 0.64 dB with, 4.27 dB without.
    assert!(with < 1.5 && without > 2.0 * with, "{with} vs {without}");
}

/// One map is exactly the single-photo analysis with the same parameters (here the Gaussian
/// model; structured materials: `material_structure.rs`), and a material model refuses to be a
/// `Texture`.
#[test]
fn one_map_is_a_photo_and_materials_are_not_textures() {
    let maps = map_set("bark_nexuiz", &["albedo", "height"]);
    let one = pistex::analyze_maps(
        &maps[..1],
        &AnalysisParams::default().with_structure(pistex::StructureMode::Off),
    )
    .expect("one map");
    let off = AnalysisParams::default().with_structure(pistex::StructureMode::Off);
    let photo = pistex::analyze_with(&maps[0].example, &off).expect("photo");
    assert_eq!(
        one.model(),
        photo.model(),
        "one map = the photo's model without a structure layer"
    );
    assert_eq!(
        one.model().format,
        pistex::FORMAT,
        "single-map files stay format 2"
    );
    let both = pistex::analyze_maps(
        &maps,
        &AnalysisParams::default().with_structure(pistex::StructureMode::Off),
    )
    .expect("two maps");
    assert_eq!(both.model().format, pistex::MATERIAL_FORMAT, "format 3");
    let json = both.model().to_json();
    let back = Material::from_json(&json).expect("round trip");
    assert_eq!(
        back.eval([3.5, -7.25]),
        both.eval([3.5, -7.25]),
        "same values from the file"
    );
    let err = pistex::Texture::from_json(&json).expect_err("a material is not a texture");
    assert!(err.to_string().contains("material of 2 maps"), "{err}");
}

/// Bad map sets: sizes that differ, names repeated or unusable as file names, a normal map
/// without a height map.
#[test]
fn bad_map_sets_are_refused() {
    let bark = map_set("bark_nexuiz", &["albedo", "height", "normal"]);
    let plaster = map_set("plaster_cube2", &["height"]);
    let params = AnalysisParams::default().with_structure(pistex::StructureMode::Off);
    let size = pistex::analyze_maps(&[bark[0].clone(), plaster[0].clone()], &params)
        .expect_err("sizes differ");
    assert!(
        size.to_string()
            .contains("is 512x512 px but map `albedo` is 256x256"),
        "{size}"
    );
    let twice = pistex::analyze_maps(&[bark[0].clone(), bark[0].clone()], &params)
        .expect_err("a name twice");
    assert!(twice.to_string().contains("given twice"), "{twice}");
    let mut bad = bark[1].clone();
    bad.name = "../height".into();
    let name = pistex::analyze_maps(&[bark[0].clone(), bad], &params).expect_err("bad name");
    assert!(name.to_string().contains("not 1 to 32 ASCII"), "{name}");
    let normal = pistex::analyze_maps(&[bark[0].clone(), bark[2].clone()], &params)
        .expect_err("normal without height");
    assert!(normal.to_string().contains("`height` map"), "{normal}");
    let fitted = pistex::analyze_maps(&bark, &params).expect("normal with height");
    let fit = fitted.model().normal_map.expect("a fitted normal map");
    assert_eq!(
        fit.convention,
        pistex::NormalConvention::OpenGl,
        "bark is OpenGL"
    );
    assert_eq!(
        fitted.maps().len(),
        2,
        "the normal map is fitted, not analysed"
    );
}

/// A material's file with a bad field is refused, naming the field.
#[test]
fn bad_material_files_are_rejected_with_the_field() {
    let maps = map_set("bark_nexuiz", &["albedo", "height"]);
    let json = pistex::analyze_maps(
        &maps,
        &AnalysisParams::default().with_structure(pistex::StructureMode::Off),
    )
    .expect("analysis")
    .model()
    .to_json();
    assert!(Material::from_json(&json).is_ok(), "the file as written");
    let model = Material::from_json(&json)
        .expect("material")
        .model()
        .clone();
    let first_row = model.band_coherence.as_ref().expect("coherence")[0][0];
    for (from, to, want) in [
        ("\"format\": 3", "\"format\": 2", "needs format 3"),
        (
            "\"name\": \"height\"",
            "\"name\": \"../height\"",
            "maps[1].name",
        ),
        (
            "\"name\": \"height\"",
            "\"name\": \"albedo\"",
            "names an earlier map",
        ),
        ("\"channels\": 1", "\"channels\": 2", "maps[1].channels"),
    ] {
        let bad = json.replacen(from, to, 1);
        assert_ne!(bad, json, "{from} is in the file");
        let err = Material::from_json(&bad).expect_err(want).to_string();
        assert!(err.contains(want), "{err} should mention {want}");
    }
    let mut m = model.clone();
    m.channels[0].axis.pop();
    let err = Material::from_model(m).expect_err("short axis").to_string();
    assert!(err.contains("channels[0].axis"), "{err}");
    let mut m = model.clone();
    m.band_coherence.as_mut().expect("coherence")[0][0] = 0.5 * first_row;
    let err = Material::from_model(m)
        .expect_err("row not unit")
        .to_string();
    assert!(err.contains("band_coherence[0]"), "{err}");
    let mut m = model;
    m.rgb_range = Some([[0.0; 3], [1.0; 3]]);
    let err = Material::from_model(m).expect_err("rgb_range").to_string();
    assert!(err.contains("rgb_range"), "{err}");
}
