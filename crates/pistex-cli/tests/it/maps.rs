//! `pistex analyze --map` and `pistex render --maps` (docs/METHOD.md §18): the files written are
//! the library's values, grey maps are grey files, normals follow the chosen convention, and bad
//! map sets fail with one line and no output.

use std::path::{Path, PathBuf};

use crate::common::{analyze_maps, assert_fails, assert_usage, files_in, map, pistex};

/// `pistex analyze --map albedo=… --map height=… [--map normal=…] -o MODEL`.
fn analyze_bark(model: &Path, with_normal: bool) {
    let names: &[&str] = if with_normal {
        &["albedo", "height", "normal"]
    } else {
        &["albedo", "height"]
    };
    let maps: Vec<(&str, &str, &str)> = names.iter().map(|n| (*n, "bark_nexuiz", *n)).collect();
    analyze_maps(model, &maps);
}

#[test]
fn maps_render_the_librarys_values() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("bark.pistex.json");
    analyze_bark(&model, true);
    let info = pistex().arg("info").arg(&model).assert().success();
    let info = String::from_utf8_lossy(&info.get_output().stdout).into_owned();
    assert!(
        info.contains("material") && info.contains("map        height"),
        "{info}"
    );
    assert!(info.contains("OpenGL"), "the fitted normal map: {info}");

    let out = dir.path().join("out");
    std::fs::create_dir(&out).expect("dir");
    pistex()
        .args([
            "render", "--maps", "all", "--size", "96x64", "--origin", "10,-20",
        ])
        .arg(&model)
        .arg("-o")
        .arg(&out)
        .assert()
        .success();
    assert_eq!(
        files_in(&out),
        ["albedo.png", "height.png", "normal.png"],
        "one file per map"
    );
    let albedo = image::open(out.join("albedo.png")).expect("albedo");
    let height = image::open(out.join("height.png")).expect("height");
    assert!(
        matches!(albedo, image::DynamicImage::ImageRgb8(_)),
        "RGB albedo"
    );
    assert!(
        matches!(height, image::DynamicImage::ImageLuma8(_)),
        "grey height"
    );
    let (albedo, height) = (albedo.to_rgb8(), height.to_luma8());

    // The library's values for the same frame, quantised as the files are.
    let text = std::fs::read_to_string(&model).expect("model");
    let material = pistex::Material::from_json(&text).expect("material");
    let frame = pistex::Frame::new(96, 64).with_origin([10.0, -20.0]);
    let values = material.render(&frame).expect("render");
    let n = material.outputs();
    let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    for y in 0..64u32 {
        for x in 0..96u32 {
            let i = (y * 96 + x) as usize * n;
            let a = albedo.get_pixel(x, y).0;
            assert_eq!(
                a,
                [q(values[i]), q(values[i + 1]), q(values[i + 2])],
                "albedo ({x},{y})"
            );
            assert_eq!(
                height.get_pixel(x, y).0[0],
                q(values[i + 3]),
                "height ({x},{y})"
            );
        }
    }

    // The other convention flips green and nothing else; normals decode to unit length.
    let dx = dir.path().join("dx");
    std::fs::create_dir(&dx).expect("dir");
    pistex()
        .args([
            "render",
            "--maps",
            "normal",
            "--normal-convention",
            "directx",
        ])
        .args(["--size", "96x64", "--origin", "10,-20"])
        .arg(&model)
        .arg("-o")
        .arg(&dx)
        .assert()
        .success();
    assert_eq!(files_in(&dx), ["normal.png"], "just the map asked for");
    let gl = image::open(out.join("normal.png")).expect("gl").to_rgb8();
    let dxn = image::open(dx.join("normal.png")).expect("dx").to_rgb8();
    for (a, b) in gl.pixels().zip(dxn.pixels()) {
        assert_eq!(a.0[0], b.0[0], "red is the same");
        assert!(
            (i32::from(a.0[1]) + i32::from(b.0[1]) - 255).abs() <= 1,
            "green flipped"
        );
        let v = a.0.map(|c| f32::from(c) / 127.5 - 1.0);
        let len = v.iter().map(|c| c * c).sum::<f32>().sqrt();
        assert!((len - 1.0).abs() < 0.02, "unit normal: {len}");
    }
}

#[test]
fn maps_in_16_bit_and_exr() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("bark.pistex.json");
    analyze_bark(&model, false);
    let text = std::fs::read_to_string(&model).expect("model");
    let material = pistex::Material::from_json(&text).expect("material");
    let values = material
        .render(&pistex::Frame::new(32, 32))
        .expect("render");
    for (format, depth) in [("png", "16"), ("exr", "8")] {
        let out = dir.path().join(format);
        std::fs::create_dir(&out).expect("dir");
        pistex()
            .args([
                "render", "--maps", "height", "--size", "32", "--depth", depth,
            ])
            .args(["--map-format", format])
            .arg(&model)
            .arg("-o")
            .arg(&out)
            .assert()
            .success();
        let img = image::open(out.join(format!("height.{format}"))).expect("height");
        let worst = match img {
            image::DynamicImage::ImageLuma16(g) => g
                .pixels()
                .enumerate()
                .map(|(i, p)| (f32::from(p.0[0]) / 65535.0 - values[i * 4 + 3]).abs())
                .fold(0.0f32, f32::max),
            image::DynamicImage::ImageRgb32F(g) => g
                .pixels()
                .enumerate()
                .map(|(i, p)| {
                    (p.0[0] - values[i * 4 + 3])
                        .abs()
                        .max((p.0[2] - p.0[0]).abs())
                })
                .fold(0.0f32, f32::max),
            other => panic!("{format}: unexpected {:?}", other.color()),
        };
        // 16-bit: half a quantisation step; EXR: the f32 values themselves.
        assert!(worst <= 0.5 / 65535.0 + 1e-7, "{format}: {worst}");
    }
}

#[test]
fn bad_map_sets_fail_with_one_line_and_no_output() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("m.pistex.json");
    let albedo = map("bark_nexuiz", "albedo");
    let big = map("plaster_cube2", "height");
    assert_fails(
        pistex()
            .arg("analyze")
            .arg("--map")
            .arg(format!("albedo={}", albedo.display()))
            .arg("--map")
            .arg(format!("height={}", big.display()))
            .arg("-o")
            .arg(&model),
        &[
            "bark_nexuiz/albedo.png",
            "plaster_cube2/height.png",
            "512x512",
            "256x256",
        ],
    );
    assert_fails(
        pistex()
            .arg("analyze")
            .arg("--map")
            .arg(format!("albedo={}", albedo.display()))
            .arg("--map")
            .arg("height=/no/such/height.png")
            .arg("-o")
            .arg(&model),
        &["/no/such/height.png"],
    );
    assert_usage(
        pistex()
            .args(["analyze", "--map", "no-equals-sign", "-o"])
            .arg(&model),
        &["NAME=PATH"],
    );
    assert_usage(
        pistex()
            .args(["analyze", "--map", "../x=a.png", "-o"])
            .arg(&model),
        &["map name"],
    );
    assert_eq!(
        files_in(dir.path()),
        Vec::<String>::new(),
        "no model written"
    );

    analyze_bark(&model, false);
    let out = dir.path().join("out");
    assert_fails(
        pistex()
            .args(["render", "--maps", "all"])
            .arg(&model)
            .arg("-o")
            .arg(out.join("deeper")),
        &["out/deeper", "is not a folder"],
    );
    assert!(!out.exists(), "no folder made");
    std::fs::create_dir(&out).expect("dir");
    assert_fails(
        pistex()
            .args(["render", "--maps", "albedo,roughness"])
            .arg(&model)
            .arg("-o")
            .arg(&out),
        &["no map `roughness`", "albedo, height"],
    );
    assert_fails(
        pistex()
            .args([
                "render",
                "--maps",
                "all",
                "--size",
                "60000",
                "--max-megapixels",
                "5000",
            ])
            .arg(&model)
            .arg("-o")
            .arg(&out),
        &["GB in memory", "smaller --size"],
    );
    assert_fails(
        pistex()
            .args(["render", "--maps", "all", "--gpu", "--tileable"])
            .arg(&model)
            .arg("-o")
            .arg(&out),
        &["--tileable", "drop --gpu"],
    );
    let shader = dir.path().join("s.wgsl");
    assert_fails(
        pistex()
            .args(["shader", "--lang", "wgsl", "--entry", "solid"])
            .arg(&model)
            .arg("-o")
            .arg(&shader),
        &["m.pistex.json", "no solid entry"],
    );
    assert!(!shader.exists(), "no shader written");
    assert_eq!(files_in(&out), Vec::<String>::new(), "nothing written");
}

/// `pistex shader` of a material writes the library's material shader (a colour target per map,
/// then the normal) and its tiles, as for a photo's model.
#[test]
fn shader_of_a_material_is_the_librarys() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("bark.pistex.json");
    analyze_bark(&model, false);
    let out = dir.path().join("bark.frag");
    pistex()
        .args(["shader", "--lang", "glsl-es"])
        .arg(&model)
        .arg("-o")
        .arg(&out)
        .assert()
        .success();
    let material = pistex::Material::from_json(&std::fs::read_to_string(&model).expect("model"))
        .expect("material");
    let code = pistex::shader::export_material(
        &material,
        pistex::shader::Lang::GlslEs,
        pistex::shader::Entry::Fragment,
        pistex::shader::Binding::Baked,
    )
    .expect("export");
    assert!(
        std::fs::read(&out).expect("shader") == code,
        "the library's shader"
    );
    let text = String::from_utf8(code).expect("text");
    for k in 0..=material.maps().len() {
        assert!(
            text.contains(&format!("layout(location = {k}) out vec4")),
            "target {k} of albedo, height, normal"
        );
    }
    let (_, tile) = material.shader_tile_2d();
    let bytes = std::fs::metadata(dir.path().join("bark.frag.tile2d.f32"))
        .expect("tile")
        .len();
    assert_eq!(bytes, 4 * tile.len() as u64, "the 2D tile texels");
}

#[test]
fn packs_put_grey_maps_into_channels() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("bark.pistex.json");
    analyze_bark(&model, false);
    let out = dir.path().join("out");
    std::fs::create_dir(&out).expect("dir");
    pistex()
        .args([
            "render",
            "--maps",
            "height",
            "--pack",
            "m=height,1-height,0,1",
        ])
        .args(["--size", "48"])
        .arg(&model)
        .arg("-o")
        .arg(&out)
        .assert()
        .success();
    assert_eq!(files_in(&out), ["height.png", "m.png"], "maps and packs");
    let height = image::open(out.join("height.png"))
        .expect("height")
        .to_luma8();
    let m = image::open(out.join("m.png")).expect("m");
    assert!(
        matches!(m, image::DynamicImage::ImageRgba8(_)),
        "4 sources: RGBA"
    );
    let m = m.to_rgba8();
    for (h, p) in height.pixels().zip(m.pixels()) {
        assert_eq!(p.0[0], h.0[0], "R = height");
        assert!(
            (i32::from(p.0[1]) + i32::from(h.0[0]) - 255).abs() <= 1,
            "G = 1 - height"
        );
        assert_eq!([p.0[2], p.0[3]], [0, 255], "constants");
    }
    assert_fails(
        pistex()
            .args(["render", "--maps", "height", "--pack", "x=albedo,0,0"])
            .arg(&model)
            .arg("-o")
            .arg(&out),
        &["`albedo` is not a grey map", "albedo, height"],
    );
    // No ao, roughness, gloss or metalness map: the ORM image would be constant.
    assert_fails(
        pistex()
            .args(["render", "--maps", "height", "--pack", "orm"])
            .arg(&model)
            .arg("-o")
            .arg(&out),
        &[
            "--pack orm",
            "no grey ao, roughness, gloss or metalness map",
        ],
    );
}

/// `node` and the Khronos validator's npm package (`npm ci --prefix crates/pistex-cli/tests/tools`
/// installs the pinned version beside the script; `NODE_PATH` works too), or `None` (the test is
/// skipped, except in CI, which installs them and sets `PISTEX_REQUIRE_TOOLS`).
pub(crate) fn gltf_validator() -> Option<PathBuf> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/tools/gltf_validate.cjs");
    let found = std::process::Command::new("node")
        .args(["-e", "require.resolve('gltf-validator')"])
        .current_dir(script.parent().expect("tools folder"))
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        assert!(
            std::env::var_os("PISTEX_REQUIRE_TOOLS").is_none(),
            "node with the npm package gltf-validator is required here (npm ci --prefix crates/pistex-cli/tests/tools)"
        );
        crate::common::skipped(
            "node with gltf-validator not installed (npm ci --prefix crates/pistex-cli/tests/tools)",
        );
        return None;
    }
    Some(script)
}

/// The Khronos validator (`script`, from [`gltf_validator`]) accepts the asset `gltf` with no error
/// and no warning; `what` names it in the failure.
pub(crate) fn assert_gltf_valid(script: &Path, gltf: &Path, what: &str) {
    let run = std::process::Command::new("node")
        .arg(script)
        .arg(gltf)
        .output()
        .expect("node");
    let report = String::from_utf8_lossy(&run.stdout).into_owned();
    eprintln!("{report}{}", String::from_utf8_lossy(&run.stderr));
    assert!(
        run.status.success(),
        "{what}: the validator reports {report}"
    );
}

/// `pistex gltf` writes assets the Khronos glTF validator accepts with no error and no warning
/// (a quad and a sphere), and its occlusion-roughness-metallic texture holds 1 − gloss as the
/// roughness of a material with a gloss map.
#[test]
fn gltf_assets_pass_the_khronos_validator() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("concrete.pistex.json");
    let set = |n: &str| format!("{n}={}", map("concrete_nexuiz", n).display());
    pistex()
        .args([
            "analyze",
            "--map",
            &set("albedo"),
            "--map",
            &set("gloss"),
            "--map",
            &set("height"),
        ])
        .arg("-o")
        .arg(&model)
        .assert()
        .success();
    let validator = gltf_validator();
    for (mesh, size) in [("quad", "64"), ("sphere", "128")] {
        let out = dir.path().join(format!("{mesh}.gltf"));
        pistex()
            .args(["gltf", "--mesh", mesh, "--size", size])
            .arg(&model)
            .arg("-o")
            .arg(&out)
            .assert()
            .success();
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).expect("gltf")).expect("json");
        let m = &json["materials"][0];
        assert_eq!(m["normalTexture"]["index"], 1, "{mesh}: a normal map");
        assert_eq!(
            m["pbrMetallicRoughness"]["metallicRoughnessTexture"]["index"], 2,
            "{mesh}: the gloss map gives a roughness texture"
        );
        if let Some(script) = &validator {
            assert_gltf_valid(script, &out, mesh);
        }
    }
    let orm = image::open(dir.path().join("quad_orm.png"))
        .expect("orm")
        .to_rgb8();
    let text = std::fs::read_to_string(&model).expect("model");
    let material = pistex::Material::from_json(&text).expect("material");
    let values = material
        .tileable(64)
        .expect("tileable")
        .render(&pistex::Frame::new(64, 64))
        .expect("render");
    let gloss = material
        .map_outputs(material.map_index("gloss").expect("gloss"))
        .start;
    let n = material.outputs();
    for (i, p) in orm.pixels().enumerate() {
        let want = ((1.0 - values[i * n + gloss]).clamp(0.0, 1.0) * 255.0).round() as u8;
        assert_eq!(
            p.0,
            [255, want, 0],
            "orm pixel {i}: no ao, roughness = 1 - gloss, no metal"
        );
    }
}

/// `render --maps all --gpu` (the material's compute shader, `GpuMaterial`) writes the maps and the
/// normal map the CPU writes, within one 8-bit level; with no adapter it fails with one line and
/// writes nothing.
#[test]
fn gpu_maps_equal_the_cpus() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("bark.pistex.json");
    analyze_bark(&model, false);
    let (gpu, cpu) = (dir.path().join("gpu"), dir.path().join("cpu"));
    std::fs::create_dir(&gpu).expect("dir");
    std::fs::create_dir(&cpu).expect("dir");
    let missing = if cfg!(windows) { "metal" } else { "dx12" };
    assert_fails(
        pistex()
            .env("WGPU_BACKEND", missing)
            .args(["render", "--maps", "all", "--gpu", "--size", "64"])
            .arg(&model)
            .arg("-o")
            .arg(&gpu),
        &["GPU", "without --gpu"],
    );
    assert_eq!(files_in(&gpu), Vec::<String>::new(), "nothing written");
    let args = [
        "render", "--maps", "all", "--size", "96x64", "--origin", "-40,17.5",
    ];
    let out = pistex()
        .args(args)
        .arg("--gpu")
        .arg(&model)
        .arg("-o")
        .arg(&gpu)
        .output()
        .expect("run");
    if !crate::common::gpu_ran(&out) {
        return;
    }
    pistex()
        .args(args)
        .arg(&model)
        .arg("-o")
        .arg(&cpu)
        .assert()
        .success();
    assert_eq!(files_in(&gpu), files_in(&cpu), "the same files");
    for name in files_in(&cpu) {
        let worst = crate::common::largest_difference(&gpu.join(&name), &cpu.join(&name));
        eprintln!("{name}: GPU vs CPU, largest difference {worst} levels");
        assert!(worst <= 1, "{name}: GPU and CPU differ by {worst} levels");
    }
}
