//! Runs the real `pistex` binary: every command, and its bad inputs.

use std::path::Path;

use predicates::prelude::*;

#[cfg(target_os = "linux")]
use crate::common::peak_rss;
use crate::common::{
    analyze_photo as analyze, assert_fails, assert_usage, files_in, pistex, render_ok as render,
    testdata,
};

/// Reads a `.npy` file of little-endian `f32` (format 1.0): its shape and values. Checks the
/// parts of the header numpy needs: magic, version, a 64-byte aligned header ending in a newline.
pub(crate) fn read_npy(path: &Path) -> (Vec<usize>, Vec<f32>) {
    let bytes = std::fs::read(path).expect("read npy");
    assert_eq!(
        &bytes[..8],
        b"\x93NUMPY\x01\x00",
        "npy magic and version 1.0"
    );
    let len = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    assert_eq!((10 + len) % 64, 0, "npy data aligned to 64 bytes");
    let header = std::str::from_utf8(&bytes[10..10 + len]).expect("ascii header");
    assert!(header.ends_with('\n'), "npy header ends with a newline");
    assert!(
        header.contains("'descr': '<f4'") && header.contains("'fortran_order': False"),
        "npy header {header}"
    );
    let dims = &header[header.find("'shape': (").expect("shape") + 10..];
    let shape = dims[..dims.find(')').expect("shape end")]
        .split(',')
        .filter(|d| !d.trim().is_empty())
        .map(|d| d.trim().parse().expect("dimension"))
        .collect();
    let values = bytes[10 + len..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    (shape, values)
}

fn write_png(path: &Path, w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 3]) {
    let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb(f(x, y)));
    img.save(path).expect("save test png");
}

#[test]
fn analyze_render_info_round_trip() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("sand.pistex.json");
    pistex()
        .args(["analyze", testdata("sand_etr.png").to_str().unwrap(), "-o"])
        .arg(&model)
        .args(["--seed", "7", "--quantiles", "12"])
        .assert()
        .success();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    assert_eq!(json["seed"], 7, "seed flag");
    assert_eq!(json["format"], 2, "format");
    assert_eq!(json["noise"], "isotropic", "noise kind");
    let q = json["channels"][0]["transfer"]["quantiles"]
        .as_array()
        .unwrap();
    assert_eq!(q.len(), 12, "quantiles flag");
    for ch in json["channels"].as_array().unwrap() {
        assert_eq!(
            ch["weights_3d"].as_array().map(Vec::len),
            ch["weights"].as_array().map(Vec::len),
            "analyze writes the solid's weights, one per band"
        );
    }

    let out = dir.path().join("out.png");
    render(
        &model,
        &out,
        &["--size", "100x60", "--origin", "-20.5,3", "--scale", "0.5"],
    );
    let img = image::open(&out).expect("png");
    assert_eq!((img.width(), img.height()), (100, 60), "size");

    let out16 = dir.path().join("out16.png");
    render(
        &model,
        &out16,
        &["--size", "32", "--depth", "16", "--z", "4.5"],
    );
    let img = image::open(&out16).expect("png16");
    assert_eq!(img.color(), image::ColorType::Rgb16, "16-bit PNG");

    let exr = dir.path().join("out.exr");
    render(&model, &exr, &["--size", "40x20"]);
    let img = image::open(&exr).expect("exr").to_rgb32f();
    assert_eq!(img.dimensions(), (40, 20), "exr size");
    let npy = dir.path().join("out.npy");
    render(&model, &npy, &["--size", "40x20"]);
    let (shape, values) = read_npy(&npy);
    assert_eq!(shape, [20, 40, 3], "npy shape (height, width, RGB)");
    assert_eq!(values, img.into_raw(), "npy holds the EXR's f32 values");

    // 3 axes + 8 weights + 12 quantiles + 2 range bounds per channel, + 6 for the colour range =
    // 81, plus every coefficient of the angular profiles (none for sand, an isotropic photo:
    // docs/METHOD.md §16.2; `info` then says so instead of counting).
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).expect("model")).expect("json");
    let profile: usize = json["anisotropy"]["bands"].as_array().map_or(0, |b| {
        b.iter().map(|l| l.as_array().map_or(0, Vec::len)).sum()
    });
    pistex()
        .arg("info")
        .arg(&model)
        .assert()
        .success()
        .stdout(predicate::str::contains(format!(
            "parameters {} numbers",
            81 + profile
        )))
        .stdout(predicate::str::contains(if profile == 0 {
            "direction  isotropic (no angular profile)\n".to_owned()
        } else {
            format!("{profile} numbers\n")
        }));
    assert_eq!(
        files_in(dir.path()),
        [
            "out.exr",
            "out.npy",
            "out.png",
            "out16.png",
            "sand.pistex.json"
        ],
        "no stray files"
    );
}

#[test]
fn png_compression_levels_give_the_same_pixels() {
    // Every level must decode to the same picture, and the default (`fast`) must compress: smaller
    // than `none` (measured on rock at 2048²: 0.825 of the raw size, `none` 1.000). `balanced` is
    // not always smaller than `fast` (walnut at 300×200: 126 053 against 121 666 bytes).
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("m.pistex.json");
    analyze(&testdata("walnut_gimp.png"), &model);
    let mut sizes = Vec::new();
    let mut pixels = Vec::new();
    for level in [None, Some("none"), Some("balanced"), Some("high")] {
        let out = dir
            .path()
            .join(format!("{}.png", level.unwrap_or("default")));
        let mut args = vec!["--size", "300x200"];
        if let Some(level) = level {
            args.extend(["--compression", level]);
        }
        render(&model, &out, &args);
        sizes.push(std::fs::metadata(&out).expect("png").len());
        pixels.push(image::open(&out).expect("png").to_rgb8().into_raw());
    }
    assert!(
        pixels.windows(2).all(|w| w[0] == w[1]),
        "same pixels at every level"
    );
    assert!(
        sizes[0] < sizes[1],
        "fast ({}) smaller than none ({})",
        sizes[0],
        sizes[1]
    );
    assert_usage(
        pistex()
            .arg("render")
            .arg(&model)
            .args(["-o", "x.png", "--compression", "max"]),
        &["invalid value 'max'", "--compression"],
    );
}

#[test]
fn render_to_stdout_writes_png() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("m.pistex.json");
    analyze(&testdata("walnut_gimp.png"), &model);
    let out = pistex()
        .arg("render")
        .arg(&model)
        .args(["-o", "-", "--size", "24"])
        .assert()
        .success();
    let bytes = &out.get_output().stdout;
    let img = image::load_from_memory(bytes).expect("png on stdout");
    assert_eq!(img.width(), 24, "stdout png");
}

#[test]
fn synth_is_the_main_job() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("gravel.png");
    let model = dir.path().join("gravel.pistex.json");
    let run = pistex()
        .args([
            "synth",
            testdata("gravel_skimage.png").to_str().unwrap(),
            "-o",
        ])
        .arg(&out)
        .arg("--model")
        .arg(&model)
        .args(["--size", "300x200", "--bands", "7", "--no-histogram"])
        .assert()
        .success();
    // One line says what was written.
    let said = String::from_utf8_lossy(&run.get_output().stderr).into_owned();
    assert_eq!(said.lines().count(), 1, "{said:?}");
    for part in ["wrote", "gravel.png", "300x200", "gravel.pistex.json"] {
        assert!(said.contains(part), "{said:?} should mention {part:?}");
    }
    assert_eq!(image::open(&out).expect("png").width(), 300, "synth size");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    assert_eq!(
        json["channels"][0]["weights"].as_array().unwrap().len(),
        7,
        "bands"
    );
    assert!(
        json["channels"][0]["transfer"]["gaussian"].is_object(),
        "no histogram"
    );
}

#[test]
fn analysis_params_file_and_flags() {
    let dir = tempfile::tempdir().expect("tmp");
    let params = dir.path().join("p.toml");
    std::fs::write(&params, "quantiles = 5\nseed = 99\n").unwrap();
    let model = dir.path().join("m.pistex.json");
    let analyze_with_file = || {
        let mut cmd = pistex();
        cmd.arg("analyze")
            .arg(testdata("soil_ufoai.png"))
            .arg("-o")
            .arg(&model)
            .arg("--params")
            .arg(&params);
        cmd
    };
    analyze_with_file().args(["--seed", "3"]).assert().success();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    assert_eq!(json["seed"], 3, "flag overrides file");
    let q = json["channels"][0]["transfer"]["quantiles"]
        .as_array()
        .unwrap();
    assert_eq!(q.len(), 5, "file value kept");
    std::fs::write(&params, "quantile = 5\n").unwrap();
    assert_fails(&mut analyze_with_file(), &["p.toml", "quantile"]);
}

#[test]
fn validate_prints_table_and_json() {
    pistex()
        .args(["validate", "--size", "128", "--seeds", "3"])
        .assert()
        .success()
        .stdout(predicate::str::contains("leakage NNLS"));
    let out = pistex()
        .args(["validate", "--size", "64", "--seeds", "2", "--json"])
        .assert()
        .success();
    let v: serde_json::Value = serde_json::from_slice(&out.get_output().stdout).expect("json");
    assert_eq!(v["bands"].as_array().unwrap().len(), 6, "64 px → 6 bands");
    assert_usage(pistex().args(["validate", "--seeds", "0"]), &["--seeds"]);
}

#[test]
fn bad_photos() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let out = d.join("out.pistex.json");
    let missing = d.join("missing.png");
    assert_fails(
        pistex().arg("analyze").arg(&missing).arg("-o").arg(&out),
        &["missing.png"],
    );
    let empty = d.join("empty.png");
    std::fs::write(&empty, b"").unwrap();
    assert_fails(
        pistex().arg("analyze").arg(&empty).arg("-o").arg(&out),
        &["empty.png"],
    );
    let garbage = d.join("garbage.png");
    std::fs::write(&garbage, b"this is not an image at all, just text").unwrap();
    assert_fails(
        pistex().arg("analyze").arg(&garbage).arg("-o").arg(&out),
        &["garbage.png"],
    );
    let truncated = d.join("truncated.png");
    let bytes = std::fs::read(testdata("sand_etr.png")).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).unwrap();
    assert_fails(
        pistex().arg("analyze").arg(&truncated).arg("-o").arg(&out),
        &["truncated.png"],
    );
    let tiny = d.join("tiny.png");
    write_png(&tiny, 8, 8, |x, y| [(x * 30) as u8, (y * 30) as u8, 9]);
    let assert = pistex()
        .arg("analyze")
        .arg(&tiny)
        .arg("-o")
        .arg(&out)
        .assert()
        .failure();
    let stderr = String::from_utf8_lossy(&assert.get_output().stderr).into_owned();
    assert!(
        stderr.contains("tiny.png") && stderr.contains("16x16"),
        "{stderr}"
    );
    assert!(
        stderr.contains("help:"),
        "a hint for small photos: {stderr}"
    );
    assert!(!out.exists(), "no output after failures");
    let names = files_in(d);
    assert_eq!(
        names,
        ["empty.png", "garbage.png", "tiny.png", "truncated.png"],
        "nothing left behind"
    );
}

#[test]
fn constant_grey_alpha_and_16_bit_photos_work() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let flat = d.join("flat.png");
    write_png(&flat, 32, 32, |_, _| [90, 120, 200]);
    let out = d.join("flat.png.out.png");
    pistex()
        .arg("synth")
        .arg(&flat)
        .arg("-o")
        .arg(&out)
        .assert()
        .success();
    let img = image::open(&out).unwrap().to_rgb8();
    assert!(
        img.pixels().all(|p| p.0 == [90, 120, 200]),
        "a constant photo gives a flat texture"
    );
    let la = d.join("la.png");
    image::GrayAlphaImage::from_fn(40, 40, |x, y| image::LumaA([((x * y) % 251) as u8, 7]))
        .save(&la)
        .unwrap();
    let rgba16 = d.join("rgba16.png");
    image::ImageBuffer::<image::Rgba<u16>, _>::from_fn(40, 40, |x, y| {
        image::Rgba([(x * 1500) as u16, (y * 1500) as u16, 30000, 65535])
    })
    .save(&rgba16)
    .unwrap();
    let jpeg = d.join("sand.jpg");
    image::open(testdata("sand_etr.png"))
        .unwrap()
        .save(&jpeg)
        .unwrap();
    for p in [&la, &rgba16, &jpeg] {
        let m = d.join("m.pistex.json");
        pistex()
            .arg("analyze")
            .arg(p)
            .arg("-o")
            .arg(&m)
            .assert()
            .success();
    }
}

#[test]
fn bad_models() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let good = d.join("good.pistex.json");
    analyze(&testdata("asphalt_nexuiz.png"), &good);
    let text = std::fs::read_to_string(&good).unwrap();
    let out = d.join("out.png");
    let variants: Vec<(&str, String, &[&str])> = vec![
        (
            "malformed.json",
            "{\"format\": 1, ".to_owned(),
            &["malformed.json", "not valid"],
        ),
        (
            "format.json",
            text.replacen("\"format\": 2", "\"format\": 7", 1),
            &["format 7"],
        ),
        (
            "nan.json",
            text.replacen("\"weights\": [", "\"weights\": [NaN, ", 1),
            &["nan.json"],
        ),
        (
            "inf.json",
            text.replacen("\"weights\": [", "\"weights\": [1e999, ", 1),
            &["inf.json"],
        ),
        (
            "negative.json",
            text.replacen("\"weights\": [", "\"weights\": [-0.5, ", 1),
            &["negative.json", "weights[0]"],
        ),
        (
            "tile.json",
            text.replacen("\"tile_size\": 128", "\"tile_size\": 0", 1),
            &["tile_size"],
        ),
    ];
    for (name, body, needles) in &variants {
        let path = d.join(name);
        std::fs::write(&path, body).unwrap();
        assert_fails(
            pistex().arg("render").arg(&path).arg("-o").arg(&out),
            needles,
        );
        assert_fails(pistex().arg("info").arg(&path), needles);
    }
    assert!(!out.exists(), "no render from a bad model");
}

#[test]
fn bad_outputs_and_options() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let model = d.join("m.pistex.json");
    analyze(&testdata("walnut_gimp.png"), &model);
    let nodir = d.join("no/such/dir/out.png");
    assert_fails(
        pistex().arg("render").arg(&model).arg("-o").arg(&nodir),
        &["out.png", "does not exist"],
    );
    assert_fails(
        pistex()
            .args([
                "analyze",
                testdata("walnut_gimp.png").to_str().unwrap(),
                "-o",
            ])
            .arg(d.join("nope/m.json")),
        &["m.json", "does not exist"],
    );
    let out = d.join("out.png");
    // Malformed or out-of-range flags are usage errors (exit 2, clap's message) ...
    for (args, needle) in [
        (&["--size", "0"][..], "--size"),
        (&["--size", "1000000x1000000"], "--size"),
        (&["--size", "12xq"], "--size"),
        (&["--size", "abc"], "--size"),
        (&["--scale", "-1"], "--scale"),
        (&["--scale", "-2"], "--scale"),
        (&["--scale", "0"], "--scale"),
        (&["--scale", "nan"], "--scale"),
        (&["--origin", "nan,0"], "--origin"),
        (&["--origin", "x,1"], "--origin"),
        (&["--depth", "12"], "--depth"),
        (&["--depth", "abc"], "--depth"),
        (&["--z", "inf"], "--z"),
    ] {
        assert_usage(
            pistex()
                .arg("render")
                .arg(&model)
                .arg("-o")
                .arg(&out)
                .args(args),
            &[needle],
        );
    }
    // ... and a well-formed but impossible request is a failure (exit 1).
    assert_fails(
        pistex()
            .arg("render")
            .arg(&model)
            .arg("-o")
            .arg(&out)
            .args(["--size", "60000x60000"]),
        &["megapixels"],
    );
    assert_fails(
        pistex()
            .arg("render")
            .arg(&model)
            .arg("-o")
            .arg(d.join("out.jpg")),
        &["out.jpg", ".png, .exr or .npy"],
    );
    for (args, needle) in [
        (&["--bands", "0"][..], "--bands"),
        (&["--quantiles", "1"], "--quantiles"),
        (&["--tile-size", "99"], "--tile-size"),
    ] {
        assert_usage(
            pistex()
                .args([
                    "analyze",
                    testdata("walnut_gimp.png").to_str().unwrap(),
                    "-o",
                    d.join("m.json").to_str().unwrap(),
                ])
                .args(args),
            &[needle],
        );
    }
    // 12 bands is well-formed but more than a 128² photo supports: a failure, not a usage error.
    assert_fails(
        pistex()
            .args([
                "analyze",
                testdata("walnut_gimp.png").to_str().unwrap(),
                "-o",
            ])
            .arg(d.join("x.json"))
            .args(["--bands", "12"]),
        &["bands"],
    );
    assert_eq!(
        files_in(d),
        ["m.pistex.json"],
        "nothing written by failures"
    );
    // clap usage errors exit 2.
    pistex().args(["render"]).assert().code(2);
}

/// Streaming: a render 32 times taller needs no more memory (a 2048×16384 RGB8 image is
/// 100 MB in memory).
#[cfg(target_os = "linux")]
#[test]
fn render_memory_does_not_grow_with_height() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = dir.path().join("gravel.pistex.json");
    analyze(&testdata("gravel_skimage.png"), &model);
    let out = dir.path().join("out.png");
    let run = |size: &str| {
        let args = [
            "render".as_ref(),
            model.as_os_str(),
            "-o".as_ref(),
            out.as_os_str(),
            "--size".as_ref(),
            size.as_ref(),
            "-q".as_ref(),
        ];
        peak_rss(&args)
    };
    let short = run("2048x512");
    let tall = run("2048x16384");
    let mb = |b: u64| b as f64 / 1e6;
    // Measured: 10.5 MB and 10.0 MB.
    assert!(
        tall < short + 16_000_000 && tall < 100_000_000,
        "peak RSS {:.1} MB for 2048×16384 against {:.1} MB for 2048×512",
        mb(tall),
        mb(short)
    );
}

#[test]
fn shader_exports_and_tiles() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = dir.path().join("ripples.pistex.json");
    // The shader evaluates models without a structure layer.
    pistex()
        .arg("analyze")
        .arg(testdata("sand_ripples_wide_ufoai.png"))
        .args(["--structure", "off", "-q", "-o"])
        .arg(&model)
        .assert()
        .success();
    for (lang, name) in [
        ("wgsl", "t.wgsl"),
        ("glsl-es", "t.frag"),
        ("hlsl", "t.hlsl"),
        ("spv", "t.spv"),
    ] {
        let out = dir.path().join(name);
        pistex()
            .args(["shader", "--lang", lang, "-o"])
            .arg(&out)
            .arg(&model)
            .assert()
            .success();
        assert!(
            std::fs::metadata(&out).expect("shader").len() > 1000,
            "{lang}"
        );
    }
    // The tiles beside it: 128² and 64³ little-endian f32; the sand ripples' default model is
    // directional, so its 2D file holds one 128² tile per band, 9 bands (docs/FORMAT.md §8).
    let t2 = std::fs::metadata(dir.path().join("t.wgsl.tile2d.f32")).expect("tile");
    assert_eq!(t2.len(), 9 * 128 * 128 * 4, "2D tile file");
    let t3 = std::fs::metadata(dir.path().join("t.wgsl.tile3d.f32")).expect("tile");
    assert_eq!(t3.len(), 64 * 64 * 64 * 4, "3D tile file");
    // GLSL ES has no compute shaders: a one-line error, nothing written.
    let bad = dir.path().join("bad.comp");
    assert_fails(
        pistex()
            .args(["shader", "--lang", "glsl-es", "--entry", "compute", "-o"])
            .arg(&bad)
            .arg(&model),
        &["compute", "GLSL ES"],
    );
    assert!(!bad.exists(), "no output after an error");
}

/// A structured model (format 4) renders on the CPU; the shader and `render --gpu`, which do not
/// evaluate the layer, refuse it in one line that says what to do, and write nothing.
#[test]
fn structured_models_render_on_the_cpu_and_the_gpu() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = dir.path().join("pebbles.pistex.json");
    let out = pistex()
        .arg("analyze")
        .arg(testdata("pebbles_sweethome3d.png"))
        .args(["--structure", "on", "--structure-size", "128", "-o"])
        .arg(&model)
        .assert()
        .success();
    let said = String::from_utf8_lossy(&out.get_output().stderr).into_owned();
    assert!(
        said.contains("structure"),
        "analyze names the layer: {said}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    assert_eq!(json["format"], 4, "format 4");
    assert_eq!(json["structure"]["size"], serde_json::json!([128, 128]));
    let png = dir.path().join("p.png");
    pistex()
        .args(["render", "--size", "64", "-q", "-o"])
        .arg(&png)
        .arg(&model)
        .assert()
        .success();
    assert!(png.exists());
    let info = pistex().arg("info").arg(&model).assert().success();
    let info = String::from_utf8_lossy(&info.get_output().stdout).into_owned();
    assert!(info.contains("structure layer"), "info: {info}");
    // The shader evaluates the layer: `shader` writes the detail texture beside the tiles (every
    // mip level, RGBA f32) and names every resource to bind; `--bind` writes the model's words.
    let shader = dir.path().join("t.wgsl");
    let out = pistex()
        .args(["shader", "--lang", "wgsl", "--bind", "-o"])
        .arg(&shader)
        .arg(&model)
        .assert()
        .success();
    let said = String::from_utf8_lossy(&out.get_output().stderr).into_owned();
    for name in ["model", "tile_2d", "tile_3d", "detail", "detail_sampler"] {
        assert!(said.contains(&format!(" {name}: ")), "{name} in {said}");
    }
    let levels = json["structure"]["levels"].as_u64().expect("levels") as usize;
    let texels: usize = (0..levels).map(|l| (128usize >> l).pow(2)).sum();
    let detail = std::fs::metadata(dir.path().join("t.wgsl.detail.f32")).expect("detail file");
    assert_eq!(
        detail.len() as usize,
        texels * 16,
        "RGBA f32 texels of every level"
    );
    let words = std::fs::metadata(dir.path().join("t.wgsl.model.u32")).expect("model words");
    assert_eq!(words.len() as usize, pistex::MODEL_WORDS * 4);
    // `render --gpu` gives the CPU's image (16-bit, within 2e-3 of full scale).
    let gpu = dir.path().join("gpu.png");
    let out = pistex()
        .args(["render", "--gpu", "--size", "96x64", "--depth", "16", "-o"])
        .arg(&gpu)
        .arg(&model)
        .output()
        .expect("run");
    if !crate::common::gpu_ran(&out) {
        return;
    }
    let cpu = dir.path().join("cpu.png");
    render(&model, &cpu, &["--size", "96x64", "--depth", "16"]);
    let worst = crate::common::largest_difference_16(&gpu, &cpu);
    assert!(
        f64::from(worst) <= 2e-3 * 65535.0,
        "GPU and CPU 16-bit PNGs differ by {worst} levels"
    );
}

/// `render --gpu` gives the CPU's image (8-bit, within one level), and without an adapter a
/// one-line error that points to the CPU path.
#[test]
fn gpu_render_or_clear_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = dir.path().join("rock.pistex.json");
    analyze(&testdata("rock_nexuiz.png"), &model);
    let gpu_out = dir.path().join("gpu.png");
    // No such backend on this platform: no adapter.
    let missing = if cfg!(windows) { "metal" } else { "dx12" };
    assert_fails(
        pistex()
            .env("WGPU_BACKEND", missing)
            .args(["render", "--gpu", "--size", "64", "-o"])
            .arg(&gpu_out)
            .arg(&model),
        &["GPU", "without --gpu"],
    );
    assert!(!gpu_out.exists(), "no output without an adapter");
    let out = pistex()
        .env_remove("XDG_RUNTIME_DIR")
        .args(["render", "--gpu", "-v", "--size", "96x64", "-o"])
        .arg(&gpu_out)
        .arg(&model)
        .output()
        .expect("run");
    if !crate::common::gpu_ran(&out) {
        return;
    }
    // Every line on stderr is pistex's, and a driver that renders on the CPU is named as such.
    let said = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        said.lines().all(|l| l.starts_with("pistex: ")),
        "stderr of --gpu -v: {said:?}"
    );
    if said.contains("llvmpipe") {
        assert!(said.contains("renders on the CPU"), "{said:?}");
    }
    let cpu_out = dir.path().join("cpu.png");
    render(&model, &cpu_out, &["--size", "96x64"]);
    let worst = crate::common::largest_difference(&gpu_out, &cpu_out);
    assert!(worst <= 1, "GPU and CPU PNGs differ by {worst} levels");
}

#[test]
fn edit_and_morph() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rock = dir.path().join("rock.pistex.json");
    let sand = dir.path().join("sand.pistex.json");
    analyze(&testdata("rock_nexuiz.png"), &rock);
    analyze(&testdata("sand_etr.png"), &sand);
    let edited = dir.path().join("edited.pistex.json");
    pistex()
        .args([
            "edit",
            "--band-gain",
            "0=0.5,1=0.7",
            "--contrast",
            "1.2",
            "-o",
        ])
        .arg(&edited)
        .arg(&rock)
        .assert()
        .success();
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&edited).expect("read")).expect("json");
    assert!(m["channels"][0]["sigma"].is_number(), "σ pinned: {m}");
    let bad = dir.path().join("bad.pistex.json");
    assert_usage(
        pistex()
            .args(["edit", "--band-gain", "0:5", "-o"])
            .arg(&bad)
            .arg(&rock),
        &["--band-gain", "BAND=GAIN"],
    );
    assert_fails(
        pistex()
            .args(["edit", "--band-gain", "12=1", "-o"])
            .arg(&bad)
            .arg(&rock),
        &["band", "12"],
    );
    assert!(!bad.exists(), "no output after errors");
    let half = dir.path().join("half.pistex.json");
    pistex()
        .args(["morph", "-t", "0.5", "-o"])
        .arg(&half)
        .arg(&rock)
        .arg(&sand)
        .assert()
        .success();
    let strip = dir.path().join("strip.png");
    pistex()
        .args(["morph", "--frames", "4", "--frame-size", "32", "-o"])
        .arg(&strip)
        .arg(&rock)
        .arg(&sand)
        .assert()
        .success();
    let img = image::open(&strip).expect("strip");
    assert_eq!((img.width(), img.height()), (128, 32), "4 frames of 32 px");
    assert_usage(
        pistex()
            .args(["morph", "-o"])
            .arg(&bad)
            .arg(&rock)
            .arg(&sand),
        &["-t", "--frames"],
    );
    assert_usage(
        pistex()
            .args(["morph", "-t", "2", "-o"])
            .arg(&bad)
            .arg(&rock)
            .arg(&sand),
        &["-t", "0..=1"],
    );
}

#[test]
fn tileable_render() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = dir.path().join("rock.pistex.json");
    analyze(&testdata("rock_nexuiz.png"), &model);
    let out = dir.path().join("tile.png");
    render(&model, &out, &["--tileable", "--size", "128x192"]);
    let img = image::open(&out).expect("png");
    assert_eq!((img.width(), img.height()), (128, 192), "size kept");
    let bad = dir.path().join("bad.png");
    assert_fails(
        pistex()
            .args(["render", "--tileable", "--size", "100", "-o"])
            .arg(&bad)
            .arg(&model),
        &["--tileable", "64"],
    );
    assert_fails(
        pistex()
            .args(["render", "--tileable", "--size", "128", "--z", "3", "-o"])
            .arg(&bad)
            .arg(&model),
        &["--tileable", "--z"],
    );
    assert!(!bad.exists(), "no output after errors");
}

#[test]
fn scene_renders_solid_textures() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = dir.path().join("rock.pistex.json");
    analyze(&testdata("rock_nexuiz.png"), &model);
    let out = dir.path().join("scene.png");
    pistex()
        .args(["scene", "--size", "80x60", "-o"])
        .arg(&out)
        .arg(&model)
        .assert()
        .success();
    let img = image::open(&out).expect("png").to_rgb8();
    assert_eq!(img.dimensions(), (80, 60), "size");
    // The sky (top row) is the flat gradient; the textured objects below vary.
    let row = |y: u32| (0..80).map(|x| img.get_pixel(x, y)[0]).collect::<Vec<u8>>();
    let spread = |v: &[u8]| v.iter().max().unwrap() - v.iter().min().unwrap();
    assert!(spread(&row(0)) <= 2, "sky is smooth");
    assert!(spread(&row(50)) > 20, "ground is textured");
    let bad = dir.path().join("bad.png");
    assert_usage(
        pistex()
            .args(["scene", "--size", "0", "-o"])
            .arg(&bad)
            .arg(&model),
        &["--size"],
    );
    assert!(!bad.exists(), "no output after errors");
}

/// The far ground of the scene is seen at grazing incidence: point samples alias into sparkle,
/// while filtering each sample by its footprint converges to what a supersampled render shows. The
/// patch: the ground just below the horizon (which lies at 17.7% of the height for this camera),
/// right of the sphere.
#[test]
fn scene_far_ground_is_anti_aliased() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = dir.path().join("rock.pistex.json");
    analyze(&testdata("rock_nexuiz.png"), &model);
    let (w, h) = (160u32, 120u32);
    let render = |extra: &[&str]| {
        let out = dir.path().join(format!("scene{}.png", extra.len()));
        pistex()
            .args(["scene", "--size", "160x120", "-o"])
            .arg(&out)
            .arg(&model)
            .args(extra)
            .assert()
            .success();
        image::open(&out).expect("png").to_rgb8()
    };
    let patch_variance = |img: &image::RgbImage| {
        let lum: Vec<f64> = (h * 185 / 1000..h * 240 / 1000)
            .flat_map(|y| (w * 55 / 100..w * 95 / 100).map(move |x| (x, y)))
            .map(|(x, y)| {
                let p = img.get_pixel(x, y);
                0.2126 * f64::from(p[0]) + 0.7152 * f64::from(p[1]) + 0.0722 * f64::from(p[2])
            })
            .collect();
        let n = lum.len() as f64;
        let mean = lum.iter().sum::<f64>() / n;
        lum.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n
    };
    let filtered = patch_variance(&render(&[]));
    let reference = patch_variance(&render(&["--supersample", "8"]));
    let points = patch_variance(&render(&["--supersample", "1"]));
    eprintln!(
        "far ground variance: filtered {filtered:.1}, 8×8 reference {reference:.1}, points {points:.1}"
    );
    // Measured (luminance variance, 8-bit levels²): filtered 5.3, 8×8 reference 19.0, point
    // samples 801.8; filtering by the longer axis of the footprint alone gave 0.0 (flat).
    assert!(
        (filtered - reference).abs() < (points - reference).abs() / 10.0,
        "filtered {filtered:.1} is not near the supersampled {reference:.1} (points {points:.1})"
    );
    assert!(
        filtered > reference / 8.0,
        "filtered {filtered:.1} flattens the far ground (reference {reference:.1})"
    );
}

/// Like ripgrep: when the reader of stdout goes away (`pistex info M | head -1`), the command stops
/// quietly with success, without a panic or a message.
#[test]
fn closed_pipe_exits_quietly() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("m.pistex.json");
    analyze(&testdata("walnut_gimp.png"), &model);
    let photo = testdata("walnut_gimp.png");
    let runs: [Vec<std::ffi::OsString>; 3] = [
        vec!["info".into(), model.clone().into()],
        vec!["compare".into(), photo.clone().into(), photo.into()],
        vec![
            "validate".into(),
            "--size".into(),
            "32".into(),
            "--seeds".into(),
            "1".into(),
        ],
    ];
    for args in runs {
        let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("pistex"))
            .args(&args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn");
        // Close the read end before the command writes anything.
        drop(child.stdout.take());
        let out = child.wait_with_output().expect("wait");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.success(),
            "{args:?}: {:?}, stderr {stderr}",
            out.status
        );
        assert!(stderr.is_empty(), "{args:?} printed {stderr:?}");
    }
}
