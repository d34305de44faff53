//! docs/FORMAT.md is complete: `docs/format_check.py`, an evaluator written from FORMAT.md alone
//! (Python and numpy, no pistex code), renders what `pistex render` renders: `.npy`, 8- and
//! 16-bit PNGs and EXR maps, of photos, materials and normal maps, 2D, slices and zoomed out.

use std::path::{Path, PathBuf};
use std::process::Command as Process;

use crate::common::{pistex, testdata};

/// Largest difference allowed between the two evaluators' values (in 0..1): FFTs of different
/// libraries for the isotropic tiles (docs/FORMAT.md §2b: within 1e-6). Measured: 0 on every path
/// (photos' renders and slices, materials with and without band coherence, normal maps, near the
/// origin and at 10⁹–10¹²: the script follows pistex's `f32` orders, docs/FORMAT.md §5, §2d and
/// §7d "Precision", and its coordinate splits, §4 "Splitting").
const TOLERANCE: &str = "1e-6";

/// Share of a PNG's pixels allowed 1 LSB off (where a tile's FFT rounding lands a sample on a
/// quantisation boundary): measured 0 on every path, in 8 and 16 bits.
const SHARE: &str = "0.001";

/// A Python interpreter with numpy: `PISTEX_PYTHON`, else the first of `python3` and
/// `/usr/bin/python3` (Debian's, where `apt-get install python3-numpy` puts numpy even when another
/// `python3` comes first on the PATH) that imports it; `None` where there is none (then the test is
/// skipped, except in CI, which sets `PISTEX_REQUIRE_TOOLS`).
fn python() -> Option<PathBuf> {
    let candidates: Vec<PathBuf> = match std::env::var_os("PISTEX_PYTHON") {
        Some(p) => vec![PathBuf::from(p)],
        None => vec!["python3".into(), "/usr/bin/python3".into()],
    };
    let found = candidates.into_iter().find(|python| {
        Process::new(python)
            .args(["-c", "import numpy"])
            .output()
            .is_ok_and(|o| o.status.success())
    });
    if found.is_none() {
        assert!(
            std::env::var_os("PISTEX_REQUIRE_TOOLS").is_none(),
            "python3 with numpy is required here but not installed (apt-get install python3-numpy)"
        );
        crate::common::skipped("python3 with numpy not installed (apt-get install python3-numpy)");
    }
    found
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/format_check.py")
}

/// Runs `format_check.py MODEL ARGS --compare REFERENCE` (the script renders the same and compares:
/// values within [`TOLERANCE`], PNGs exactly except 1 LSB on at most [`SHARE`] of the pixels).
fn compare(python: &Path, model: &Path, args: &[&str], reference: &Path) {
    let out = Process::new(python)
        .arg(script())
        .arg(model)
        .args(args)
        .arg("--compare")
        .arg(reference)
        .args(["--tol", TOLERANCE, "--share", SHARE])
        .output()
        .expect("run format_check.py");
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    eprintln!(
        "{} {args:?} {}: {}",
        model.display(),
        reference.display(),
        text.trim()
    );
    assert!(
        out.status.success(),
        "format_check.py disagrees with pistex on {} {args:?} ({}): {text}",
        model.display(),
        reference.display()
    );
}

/// Renders `model` with `pistex render … ARGS` to `.npy` (and, with `png`, to 8- and 16-bit PNGs)
/// and has the script render the same and compare.
fn check(python: &Path, model: &Path, args: &[&str], dir: &Path, png: bool) {
    let mut outputs = vec![(dir.join("pistex.npy"), "8")];
    if png {
        outputs.push((dir.join("pistex8.png"), "8"));
        outputs.push((dir.join("pistex16.png"), "16"));
    }
    for (reference, depth) in &outputs {
        pistex()
            .arg("render")
            .arg(model)
            .arg("-o")
            .arg(reference)
            .args(["--depth", *depth])
            .args(args)
            .assert()
            .success();
        compare(python, model, args, reference);
    }
}

/// Renders the maps `maps` (and `normal`) of `model` with `pistex render --maps … ARGS` as EXR and
/// as 8- and 16-bit PNGs, and has the script render and compare each.
fn check_maps(python: &Path, model: &Path, maps: &[&str], args: &[&str], dir: &Path) {
    let folder = dir.join("maps");
    std::fs::create_dir_all(&folder).expect("maps folder");
    for (format, depth) in [("exr", "8"), ("png", "8"), ("png", "16")] {
        pistex()
            .arg("render")
            .arg(model)
            .arg("--maps")
            .arg(maps.join(","))
            .arg("-o")
            .arg(&folder)
            .args(["--map-format", format, "--depth", depth])
            .args(args)
            .assert()
            .success();
        for name in maps {
            let mut script_args = vec!["--map", *name];
            script_args.extend_from_slice(args);
            // Rendered with the normal map, a material with band coherence takes its maps' values
            // from the normal map's point evaluation (docs/FORMAT.md §7d "Precision").
            if maps.contains(&"normal") {
                script_args.push("--with-normal");
            }
            compare(
                python,
                model,
                &script_args,
                &folder.join(format!("{name}.{format}")),
            );
        }
    }
}

/// Whether the model file at `path` contains `text`.
fn model_has(path: &Path, text: &str) -> bool {
    std::fs::read_to_string(path).expect("model").contains(text)
}

/// A copy of the model file `from` without the channels' `weights_3d`, at `to`: the solid
/// texture then comes from the refit of docs/FORMAT.md §7c.
fn without_weights_3d(from: &Path, to: &Path) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(from).expect("model")).expect("json");
    for ch in v["channels"].as_array_mut().expect("channels") {
        ch.as_object_mut().expect("channel").remove("weights_3d");
    }
    std::fs::write(to, v.to_string()).expect("write model");
}

fn analyze(dir: &Path, name: &str, inputs: &[String], flags: &[&str]) -> PathBuf {
    let model = dir.join(format!("{name}.pistex.json"));
    pistex()
        .arg("analyze")
        .args(inputs)
        .arg("-o")
        .arg(&model)
        .args(flags)
        .assert()
        .success();
    model
}

#[test]
fn an_independent_evaluator_renders_what_pistex_renders() {
    let Some(python) = python() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    // Colour and grey; directional (a tile per band, docs/FORMAT.md §2c), isotropic and
    // Cook–DeRose tiles; blended and periodic bands; a format-1 file. Each with `weights_3d`
    // (written by `analyze`), so that the slices are defined too.
    let mut models = Vec::new();
    for (photo, flags) in [
        ("sand_ripples_wide_ufoai.png", &[][..]),
        ("wood_grain_straight_ufoai.png", &[][..]),
        ("walnut_gimp.png", &["--isotropic"][..]),
        ("gravel_skimage.png", &["--tiling", "periodic"][..]),
        ("sand_etr.png", &["--paper"][..]),
        (
            "pebbles_sweethome3d.png",
            &["--noise", "cook-derose", "--no-histogram"][..],
        ),
    ] {
        let input = testdata(photo).display().to_string();
        // The Gaussian models (formats 1–3); the structure layer has its own test below.
        let flags = [flags, &["--structure", "off"][..]].concat();
        models.push(analyze(
            dir.path(),
            &photo.replace(".png", ""),
            &[input],
            &flags,
        ));
    }
    assert!(
        model_has(&models[0], "\"anisotropy\"")
            && model_has(&models[1], "\"anisotropy\"")
            && !model_has(&models[2], "\"anisotropy\""),
        "the default analyses of sand ripples and wood are directional, walnut --isotropic is not"
    );
    let renders: [&[&str]; 7] = [
        &["--size", "64"],
        &["--size", "48x32", "--origin", "100000,-30000"],
        &["--size", "40", "--scale", "0.25"],
        &["--size", "40", "--scale", "0.25", "--no-aa"],
        &["--size", "40", "--scale", "3", "--origin", "-7.3,2.1"],
        &["--size", "48", "--z", "7.5"],
        &["--size", "40", "--z", "-3.25", "--scale", "0.5"],
    ];
    for model in &models {
        for (k, args) in renders.iter().enumerate() {
            // PNGs of a plain render, a zoomed-out one and a slice.
            check(&python, model, args, dir.path(), matches!(k, 0 | 2 | 5));
        }
    }
    // Far origins, where every band coordinate is split into a super-cell shift and an `f32`
    // local part (docs/FORMAT.md §4 "Splitting", §7 "Splitting in 3D"): plain, zoomed out and on a
    // slice, for every model (blended and periodic, both noise kinds, directional).
    let far: [&[&str]; 3] = [
        &["--size", "48x32", "--origin", "1e9,-3e9"],
        &["--size", "40", "--origin", "1e12,1e12", "--scale", "0.5"],
        &["--size", "40", "--origin", "-4e12,2.5e11", "--z", "1e9"],
    ];
    for (k, model) in models.iter().enumerate() {
        for args in far {
            check(&python, model, args, dir.path(), k == 0);
        }
    }
    // Without `weights_3d` the slices come from the refit of the shipped leakage table
    // (docs/FORMAT.md §7c; default tiles), also of the faded gains of a zoomed-out slice.
    let refit = dir.path().join("rock_without_weights_3d.pistex.json");
    without_weights_3d(&models[0], &refit);
    check(&python, &refit, renders[5], dir.path(), true);
    check(&python, &refit, renders[6], dir.path(), false);
    // A format-1 file: 2D only (its solid is not specified, docs/FORMAT.md §7c).
    let old = testdata("format1/rock_nexuiz.pistex.json");
    for args in &renders[..5] {
        check(&python, &old, args, dir.path(), false);
    }
    // A photo's normal map (from the albedo's luminance, docs/FORMAT.md §2d), both conventions.
    check_maps(
        &python,
        &models[0],
        &["albedo", "normal"],
        &["--size", "48"],
        dir.path(),
    );
    check_maps(
        &python,
        &models[3],
        &["normal"],
        &[
            "--size",
            "40",
            "--scale",
            "0.5",
            "--normal-convention",
            "directx",
            "--normal-strength",
            "3",
        ],
        dir.path(),
    );
}

/// Materials (format 3, docs/FORMAT.md §2d): maps with band coherence and a fitted normal map,
/// both noise kinds and tilings, slices from the stored `weights_3d` and from the refit, and a
/// structured material (format 4 with maps).
#[test]
fn an_independent_evaluator_renders_what_pistex_renders_of_materials() {
    let Some(python) = python() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    let set = |name: &str, maps: &[&str]| -> Vec<String> {
        maps.iter()
            .flat_map(|m| {
                [
                    "--map".to_string(),
                    format!(
                        "{m}={}",
                        testdata(&format!("maps/{name}/{m}.png")).display()
                    ),
                ]
            })
            .collect()
    };
    let bark = analyze(
        dir.path(),
        "bark",
        &set("bark_nexuiz", &["albedo", "height", "normal"]),
        // The Gaussian material (a structured one is below).
        &["--structure", "off"],
    );
    let plaster = analyze(
        dir.path(),
        "plaster",
        &set("plaster_cube2", &["albedo", "height", "specular"]),
        &[
            "--noise",
            "cook-derose",
            "--tiling",
            "periodic",
            "--structure",
            "off",
        ],
    );
    for model in [&bark, &plaster] {
        assert!(
            model_has(model, "\"weights_3d\"") && model_has(model, "\"maps\""),
            "analyze writes a material with weights_3d: {}",
            model.display()
        );
    }
    assert!(
        model_has(&bark, "\"normal_map\""),
        "bark's normal map is fitted"
    );
    check_maps(
        &python,
        &bark,
        &["albedo", "height", "normal"],
        &["--size", "48"],
        dir.path(),
    );
    check_maps(
        &python,
        &bark,
        &["albedo", "normal"],
        &["--size", "40", "--scale", "0.5", "--origin", "3000,-200"],
        dir.path(),
    );
    check_maps(
        &python,
        &plaster,
        &["albedo", "specular", "normal"],
        &["--size", "48", "--scale", "1.5"],
        dir.path(),
    );
    // Far origins (docs/FORMAT.md §4 "Splitting"): blended with band coherence and its normal map
    // (the point evaluation), periodic Cook–DeRose zoomed out, and a slice.
    check_maps(
        &python,
        &bark,
        &["albedo", "height", "normal"],
        &["--size", "40", "--origin", "1e9,-3e9"],
        dir.path(),
    );
    check_maps(
        &python,
        &bark,
        &["albedo"],
        &["--size", "40", "--origin", "1e12,1e12"],
        dir.path(),
    );
    check_maps(
        &python,
        &plaster,
        &["albedo", "specular"],
        &["--size", "40", "--scale", "0.5", "--origin", "-4e12,2.5e11"],
        dir.path(),
    );
    check_maps(
        &python,
        &bark,
        &["height"],
        &["--size", "32", "--origin", "1e9,-3e9", "--z", "1e12"],
        dir.path(),
    );
    let slice = ["--size", "40", "--z", "7.5"];
    check_maps(&python, &bark, &["albedo", "height"], &slice, dir.path());
    check_maps(&python, &plaster, &["height"], &slice, dir.path());
    let refit = dir.path().join("bark_without_weights_3d.pistex.json");
    without_weights_3d(&bark, &refit);
    check_maps(&python, &refit, &["albedo", "height"], &slice, dir.path());
    // A structured material (docs/FORMAT.md §9 "Materials"): one layer for every map, its detail
    // one image per three decorrelated channels (bark: an RGB and a grey one), with band
    // coherence; at scale 1 with the normal map, zoomed out (the layer's mips) and far away.
    let structured = analyze(
        dir.path(),
        "bark_structured",
        &set("bark_nexuiz", &["albedo", "height", "normal"]),
        &["--structure", "on", "--structure-size", "128"],
    );
    assert!(
        model_has(&structured, "\"structure\"") && model_has(&structured, "\"maps\""),
        "a structured material: {}",
        structured.display()
    );
    check_maps(
        &python,
        &structured,
        &["albedo", "height", "normal"],
        &["--size", "48", "--origin", "-37.5,12.25"],
        dir.path(),
    );
    check_maps(
        &python,
        &structured,
        &["albedo", "height"],
        &["--size", "40", "--scale", "0.3", "--origin", "1e9,-3e9"],
        dir.path(),
    );
}

/// Format 4 (docs/FORMAT.md §9): photos with the structure layer, grey and colour (a grey and an
/// RGB embedded PNG), as `analyze --structure on` writes them and with flips, another exponent,
/// edge and fade; rendered at scale 1, far from the origin (10⁹ and 10¹², where the lattice runs
/// in `f64` with integer vertex ids), zoomed in, zoomed out between mip levels (with and without
/// anti-aliasing) and beyond the fade, on a slice (which ignores the layer), and normal maps. A
/// truncated embedded image is refused by both.
#[test]
fn an_independent_evaluator_renders_what_pistex_renders_of_structured_models() {
    let Some(python) = python() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    let mut models = Vec::new();
    for photo in ["gravel_skimage.png", "pebbles_sweethome3d.png"] {
        let input = testdata(photo).display().to_string();
        let model = analyze(
            dir.path(),
            &photo.replace(".png", ""),
            &[input],
            &["--structure", "on", "--structure-size", "128"],
        );
        assert!(
            model_has(&model, "\"structure\"") && model_has(&model, "\"format\": 4"),
            "analyze --structure on writes format 4: {}",
            model.display()
        );
        models.push(model);
    }
    // Flips and swaps, γ = 7, a fractional edge and an earlier fade (docs/FORMAT.md §9 step 3–5).
    let flipped = dir.path().join("pebbles_flipped.pistex.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&models[1]).expect("model")).expect("json");
    for (key, value) in [
        ("flip", serde_json::json!(true)),
        ("sharpness", serde_json::json!(7)),
        ("edge", serde_json::json!(37.3)),
        ("fade", serde_json::json!([1.5, 3.25])),
    ] {
        v["structure"][key] = value;
    }
    std::fs::write(&flipped, v.to_string()).expect("write model");
    models.push(flipped.clone());
    let renders: [&[&str]; 7] = [
        &["--size", "64"],
        &["--size", "48x32", "--origin", "1e9,-3e9"],
        &["--size", "40", "--origin", "1e12,1e12", "--scale", "0.5"],
        &["--size", "40", "--scale", "3", "--origin", "-7.3,2.1"],
        &["--size", "40", "--scale", "0.3"],
        &["--size", "40", "--scale", "0.3", "--no-aa"],
        &["--size", "32", "--scale", "0.05"],
    ];
    for model in &models {
        for (k, args) in renders.iter().enumerate() {
            check(&python, model, args, dir.path(), k == 0);
        }
        check(
            &python,
            model,
            &["--size", "40", "--z", "7.5"],
            dir.path(),
            false,
        );
    }
    // Normal maps: the layer's analytic gradient (docs/FORMAT.md §9 "Gradients").
    check_maps(
        &python,
        &models[0],
        &["normal"],
        &["--size", "48"],
        dir.path(),
    );
    check_maps(
        &python,
        &flipped,
        &["albedo", "normal"],
        &["--size", "40", "--scale", "0.3", "--origin", "1e9,-2e9"],
        dir.path(),
    );
    // A truncated embedded image: pistex refuses it in one line naming the field, the script too.
    let detail = v["structure"]["detail"]
        .as_str()
        .expect("detail")
        .to_string();
    v["structure"]["detail"] = serde_json::json!(detail[..detail.len() / 8 * 4]);
    let broken = dir.path().join("truncated.pistex.json");
    std::fs::write(&broken, v.to_string()).expect("write model");
    let out = pistex()
        .arg("render")
        .arg(&broken)
        .arg("-o")
        .arg(dir.path().join("never.npy"))
        .output()
        .expect("run pistex");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && err.trim().lines().count() == 1
            && err.contains("structure.detail"),
        "pistex renders a truncated detail image: {err}"
    );
    assert!(!dir.path().join("never.npy").exists(), "no partial output");
    let script = Process::new(&python)
        .arg(script())
        .arg(&broken)
        .args(["-o", &dir.path().join("never2.npy").display().to_string()])
        .output()
        .expect("run format_check.py");
    assert_eq!(
        script.status.code(),
        Some(2),
        "format_check.py reads a truncated detail image: {}",
        String::from_utf8_lossy(&script.stderr)
    );
}
