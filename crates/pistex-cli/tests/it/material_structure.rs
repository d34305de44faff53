//! `pistex analyze --map … --structure` and the tools on a structured material (docs/METHOD.md
//! §21.8): one layer for every map, rendered on the CPU by `render --maps` and `gltf`.

use std::path::Path;

use crate::common::{map, pistex};

/// `pistex analyze -q --map albedo=… --map height=… --structure MODE -o MODEL` of the bark set.
fn analyze_bark(model: &Path, mode: &str) -> serde_json::Value {
    let mut cmd = pistex();
    cmd.args(["analyze", "-q", "--structure", mode]);
    for name in ["albedo", "height"] {
        cmd.arg("--map")
            .arg(format!("{name}={}", map("bark_nexuiz", name).display()));
    }
    cmd.arg("-o").arg(model).assert().success();
    serde_json::from_str(&std::fs::read_to_string(model).expect("model")).expect("json")
}

/// `--structure on` writes a format-4 material whose detail is one image per three channels,
/// `off` the Gaussian material (format 3).
#[test]
fn maps_take_the_structure_option() {
    let dir = tempfile::tempdir().expect("tmp");
    let on = analyze_bark(&dir.path().join("on.pistex.json"), "on");
    assert_eq!(on["format"], 4, "a structured material");
    assert_eq!(on["maps"].as_array().map(Vec::len), Some(2), "two maps");
    let channels = on["channels"].as_array().expect("channels").len();
    let detail = on["structure"]["detail"]
        .as_array()
        .expect("a list of images");
    assert_eq!(detail.len(), channels.div_ceil(3), "{channels} channels");
    let off = analyze_bark(&dir.path().join("off.pistex.json"), "off");
    assert_eq!(off["format"], 3, "the Gaussian material");
    assert!(off.get("structure").is_none(), "no layer");
    assert_eq!(
        on["channels"].as_array().map(Vec::len),
        off["channels"].as_array().map(Vec::len)
    );
}

/// `render --maps` and `gltf` render a structured material on the CPU; the glTF asset passes the
/// Khronos validator with no error and no warning.
#[test]
fn structured_materials_render_and_export_to_gltf() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("bark.pistex.json");
    analyze_bark(&model, "on");
    let maps = dir.path().join("maps");
    pistex()
        .args(["render", "-q", "--maps", "all", "--size", "64x48"])
        .arg(&model)
        .arg("-o")
        .arg(&maps)
        .assert()
        .success();
    for name in ["albedo.png", "height.png", "normal.png"] {
        assert!(maps.join(name).is_file(), "render --maps writes {name}");
    }
    let validator = crate::maps::gltf_validator();
    let out = dir.path().join("bark.gltf");
    pistex()
        .args(["gltf", "-q", "--size", "64"])
        .arg(&model)
        .arg("-o")
        .arg(&out)
        .assert()
        .success();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("gltf")).expect("json");
    assert_eq!(
        json["materials"][0]["normalTexture"]["index"], 1,
        "a normal map"
    );
    let normal = image::open(dir.path().join("bark_normal.png")).expect("normal texture");
    let blue: Vec<u8> = normal.to_rgb8().pixels().map(|p| p.0[2]).collect();
    assert!(
        blue.iter().all(|&b| b >= 128),
        "normals point out of the surface"
    );
    if let Some(script) = &validator {
        crate::maps::assert_gltf_valid(script, &out, "structured bark");
    }
}
