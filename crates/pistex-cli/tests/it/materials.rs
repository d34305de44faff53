//! Materials wherever a photo's texture goes (docs/METHOD.md §18.4): `render` without `--maps`,
//! `edit`, `morph`, `scene`; and map names (README, "Map names"): aliases, custom maps, what
//! `--pack orm` and `gltf` do with maps they cannot use.

use std::path::{Path, PathBuf};

use crate::common::{
    analyze_maps as analyze, analyze_photo, assert_fails, assert_usage, files_in, map, pistex,
    render_ok, testdata,
};

fn bark(dir: &Path) -> PathBuf {
    let model = dir.join("bark.pistex.json");
    analyze(
        &model,
        &[
            ("albedo", "bark_nexuiz", "albedo"),
            ("height", "bark_nexuiz", "height"),
        ],
    );
    model
}

/// `pistex render MODEL -o OUT ARGS…` (8-bit RGB), decoded.
fn render(model: &Path, out: &Path, args: &[&str]) -> image::RgbImage {
    render_ok(model, out, args);
    image::open(out).expect("image").to_rgb8()
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64;
    (m, var.sqrt())
}

/// Channel `k` of every pixel, in 0..=1.
fn channel(img: &image::RgbImage, k: usize) -> Vec<f64> {
    img.pixels().map(|p| f64::from(p.0[k]) / 255.0).collect()
}

/// `render` of a material without `--maps` is its albedo; `--map NAME` (or an alias) another map
/// as grey RGB; an unknown map is one line naming the maps there are.
#[test]
fn render_takes_a_materials_albedo_or_a_named_map() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = bark(dir.path());
    let folder = dir.path().join("maps");
    pistex()
        .args(["render", "--maps", "albedo,height", "--size", "64x48"])
        .arg(&model)
        .arg("-o")
        .arg(&folder)
        .assert()
        .success();
    let albedo = image::open(folder.join("albedo.png"))
        .expect("albedo")
        .to_rgb8();
    let height = image::open(folder.join("height.png"))
        .expect("height")
        .to_luma8();
    let image = render(&model, &dir.path().join("a.png"), &["--size", "64x48"]);
    let worst = image
        .pixels()
        .zip(albedo.pixels())
        .flat_map(|(a, b)| (0..3).map(move |k| (i32::from(a.0[k]) - i32::from(b.0[k])).abs()))
        .max()
        .unwrap_or(0);
    assert!(worst <= 1, "render is the albedo map: {worst} levels apart");
    // On the GPU (`GpuMaterial`) where there is an adapter.
    let gpu = dir.path().join("g.png");
    let run = pistex()
        .args(["render", "--gpu", "--size", "64x48"])
        .arg(&model)
        .arg("-o")
        .arg(&gpu)
        .output()
        .expect("run");
    if run.status.success() {
        let g = image::open(&gpu).expect("gpu").to_rgb8();
        let worst = g
            .pixels()
            .zip(image.pixels())
            .flat_map(|(a, b)| (0..3).map(move |k| a.0[k].abs_diff(b.0[k])))
            .max()
            .unwrap_or(0);
        // Measured on llvmpipe: the same bytes.
        assert!(worst <= 1, "GPU render is the CPU's: {worst} levels apart");
    } else {
        eprintln!(
            "skipped the GPU render: {}",
            String::from_utf8_lossy(&run.stderr).trim()
        );
    }
    for name in ["height", "disp"] {
        let h = render(
            &model,
            &dir.path().join(format!("{name}.png")),
            &["--size", "64x48", "--map", name],
        );
        for (p, q) in h.pixels().zip(height.pixels()) {
            assert!(p.0[0] == p.0[1] && p.0[1] == p.0[2], "{name}: grey");
            assert!(p.0[0].abs_diff(q.0[0]) <= 1, "{name}: the height map");
        }
    }
    let out = dir.path().join("r.png");
    assert_fails(
        pistex()
            .args(["render", "--map", "roughness"])
            .arg(&model)
            .arg("-o")
            .arg(&out),
        &["--map roughness", "bark.pistex.json", "albedo, height"],
    );
    assert!(!out.exists(), "nothing written");
}

/// Mean squared difference of horizontally adjacent pixels (the finest bands' power) and the
/// variance of 16 × 16 block means (the coarse bands'), of channel 0.
fn fine_and_coarse(img: &image::RgbImage) -> (f64, f64) {
    let (w, h) = img.dimensions();
    let v = |x: u32, y: u32| f64::from(img.get_pixel(x, y).0[0]) / 255.0;
    let mut fine = 0.0;
    for y in 0..h {
        for x in 0..w - 1 {
            fine += (v(x + 1, y) - v(x, y)).powi(2);
        }
    }
    fine /= f64::from(h * (w - 1));
    let mut blocks = Vec::new();
    for by in 0..h / 16 {
        for bx in 0..w / 16 {
            let mut s = 0.0;
            for y in 0..16 {
                for x in 0..16 {
                    s += v(bx * 16 + x, by * 16 + y);
                }
            }
            blocks.push(s / 256.0);
        }
    }
    (fine, mean_std(&blocks).1.powi(2))
}

/// `edit` of a material: a band gain below 1 on the finest band lowers the height map's fine
/// power and leaves its coarse power; zeroing coarse bands lowers the coarse power; the edited
/// file is still a material with its maps and band coherence.
#[test]
fn edit_changes_a_materials_bands() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = bark(dir.path());
    let edit = |name: &str, args: &[&str]| {
        let out = dir.path().join(name);
        pistex()
            .arg("edit")
            .arg(&model)
            .arg("-o")
            .arg(&out)
            .args(args)
            .assert()
            .success();
        out
    };
    let fine = edit("fine.json", &["--band-gain", "0=0.2,1=0.2"]);
    let coarse = edit("coarse.json", &["--lowpass", "0", "--highpass", "3"]);
    let text = std::fs::read_to_string(&fine).expect("edited");
    let m = pistex::Material::from_json(&text).expect("a valid material");
    let names: Vec<&str> = m.maps().iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["albedo", "height"], "the maps are kept");
    assert!(
        m.model().band_coherence.is_some(),
        "the band coherence is kept"
    );
    let args = ["--size", "256", "--map", "height"];
    let measure =
        |model: &Path, name: &str| fine_and_coarse(&render(model, &dir.path().join(name), &args));
    let (f0, c0) = measure(&model, "h0.png");
    let (f1, c1) = measure(&fine, "h1.png");
    let (f2, c2) = measure(&coarse, "h2.png");
    eprintln!(
        "height fine/coarse power: original {f0:.2e}/{c0:.2e}, finest bands × 0.2 {f1:.2e}/{c1:.2e}, coarse bands off {f2:.2e}/{c2:.2e}"
    );
    // Measured: fine power × 0.58 (the adjacent differences also hold bands 2 and 3), coarse
    // power × 1.01; coarse bands off, coarse power × 0.04.
    assert!(f1 < 0.75 * f0, "finest bands weaker: {f1} against {f0}");
    assert!(
        (c1 / c0 - 1.0).abs() < 0.3,
        "coarse power kept: {c1} against {c0}"
    );
    assert!(c2 < 0.5 * c0, "coarse bands off: {c2} against {c0}");
}

/// `morph` of two materials with the same maps (given in another order): t = 0 and t = 1 have
/// each end's statistics and t = 0.5 lies between; a strip shows the albedo; different maps and
/// a material against a photo's model are refused with the reason.
#[test]
fn morph_blends_two_materials() {
    let dir = tempfile::tempdir().expect("tmp");
    let a = bark(dir.path());
    let b = dir.path().join("concrete.pistex.json");
    analyze(
        &b,
        &[
            ("height", "concrete_nexuiz", "height"),
            ("albedo", "concrete_nexuiz", "albedo"),
        ],
    );
    let stats = |model: &Path, name: &str| {
        let img = render(model, &dir.path().join(name), &["--size", "192"]);
        let h = render(
            model,
            &dir.path().join(format!("h{name}")),
            &["--size", "192", "--map", "height"],
        );
        (mean_std(&channel(&img, 1)).0, mean_std(&channel(&h, 0)).1)
    };
    let ends = [stats(&a, "a.png"), stats(&b, "b.png")];
    let mut at = Vec::new();
    for t in ["0", "0.5", "1"] {
        let out = dir.path().join(format!("m{t}.json"));
        pistex()
            .arg("morph")
            .arg(&a)
            .arg(&b)
            .args(["-t", t, "-o"])
            .arg(&out)
            .assert()
            .success();
        at.push(stats(&out, &format!("m{t}.png")));
    }
    eprintln!("albedo green mean, height std: ends {ends:?}, t = 0, 0.5, 1: {at:?}");
    // Measured: green mean 0.440 and 0.496 at the ends, 0.475 at t = 0.5; height std 0.170 and
    // 0.023, 0.093 at t = 0.5.
    for (got, want) in [(at[0], ends[0]), (at[2], ends[1])] {
        assert!(
            (got.0 - want.0).abs() < 0.01,
            "albedo mean {got:?} vs {want:?}"
        );
        assert!(
            (got.1 / want.1 - 1.0).abs() < 0.05,
            "height std {got:?} vs {want:?}"
        );
    }
    let between = |x: f64, p: f64, q: f64| {
        let margin = 0.1 * (p - q).abs();
        x > p.min(q) + margin && x < p.max(q) - margin
    };
    assert!(
        between(at[1].0, ends[0].0, ends[1].0),
        "albedo mid-way: {at:?}"
    );
    assert!(
        between(at[1].1, ends[0].1, ends[1].1),
        "height mid-way: {at:?}"
    );

    let strip = dir.path().join("strip.png");
    pistex()
        .arg("morph")
        .arg(&a)
        .arg(&b)
        .args(["--frames", "3", "--frame-size", "64", "-o"])
        .arg(&strip)
        .assert()
        .success();
    assert_eq!(image::open(&strip).expect("strip").width(), 192, "3 frames");

    let plaster = dir.path().join("plaster.pistex.json");
    analyze(
        &plaster,
        &[
            ("albedo", "plaster_cube2", "albedo"),
            ("height", "plaster_cube2", "height"),
            ("specular", "plaster_cube2", "specular"),
        ],
    );
    let photo = dir.path().join("gravel.pistex.json");
    // The Gaussian model, so that the material-against-photo refusal is the one that speaks.
    pistex()
        .arg("analyze")
        .arg(testdata("gravel_skimage.png"))
        .args(["--structure", "off", "-q", "-o"])
        .arg(&photo)
        .assert()
        .success();
    let out = dir.path().join("x.json");
    assert_fails(
        pistex()
            .arg("morph")
            .arg(&a)
            .arg(&plaster)
            .args(["-t", "0.5", "-o"])
            .arg(&out),
        &["albedo, height, specular", "same maps"],
    );
    assert_fails(
        pistex()
            .arg("morph")
            .arg(&photo)
            .arg(&a)
            .args(["-t", "0.5", "-o"])
            .arg(&out),
        &["photo's model", "material (albedo, height)"],
    );
    assert!(!out.exists(), "nothing written");
}

/// `scene` lights a material with the normals of its height: the objects change with the normal
/// strength and the sky does not; a photo's model is lit with the geometric normals.
#[test]
fn scene_lights_a_material_with_its_normals() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = bark(dir.path());
    let photo = dir.path().join("gravel.pistex.json");
    analyze_photo(&testdata("gravel_skimage.png"), &photo);
    let scene = |model: &Path, name: &str, strength: &str| {
        let out = dir.path().join(name);
        pistex()
            .args([
                "scene",
                "-q",
                "--size",
                "120x90",
                "--normal-strength",
                strength,
            ])
            .arg(model)
            .arg("-o")
            .arg(&out)
            .assert()
            .success();
        image::open(out).expect("scene").to_rgb8()
    };
    let (bumpy, flat) = (scene(&model, "b.png", "8"), scene(&model, "f.png", "0"));
    let (mut sky, mut objects, mut diff) = (0usize, 0usize, 0.0f64);
    for (y, (p, q)) in bumpy.rows().zip(flat.rows()).enumerate() {
        for (a, b) in p.zip(q) {
            let d: f64 = (0..3)
                .map(|k| f64::from(a.0[k].abs_diff(b.0[k])))
                .sum::<f64>()
                / 3.0;
            // The top rows are sky (the horizon is below the image's upper fifth).
            if y < 15 {
                sky += 1;
                assert!(d == 0.0, "the sky does not depend on normals");
            } else {
                objects += 1;
                diff += d;
            }
        }
    }
    let diff = diff / objects as f64;
    eprintln!("scene: mean |bumpy − flat| {diff:.2}/255 over {objects} pixels ({sky} of sky)");
    // Measured: 4.0/255 on average over the objects.
    assert!(diff > 2.0, "the height's normals light the objects: {diff}");
    assert_eq!(
        scene(&photo, "p8.png", "8"),
        scene(&photo, "p0.png", "0"),
        "a photo's model has no height: geometric normals"
    );
}

/// Map names: an alias is stored under its name with a note, a custom name is kept with a note,
/// two names of one map are refused; `--pack orm` says which channels have no map, refuses a
/// material without any of them, and `render --maps` makes a missing folder; `gltf` writes the
/// ORM texture when it can and says why not when not.
#[test]
fn map_names_are_used_or_explained() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("rough.pistex.json");
    let notes = analyze(
        &model,
        &[
            ("albedo", "bark_nexuiz", "albedo"),
            ("height", "bark_nexuiz", "height"),
            ("rough", "bark_nexuiz", "height"),
            ("dirt", "bark_nexuiz", "height"),
        ],
    );
    let lines: Vec<&str> = notes.lines().collect();
    assert_eq!(lines.len(), 2, "one note per alias or custom name: {notes}");
    assert!(
        lines[0].contains("`rough` is stored as `roughness`"),
        "{notes}"
    );
    assert!(lines[1].contains("`dirt` is not a known name"), "{notes}");
    let out = dir.path().join("new");
    let run = pistex()
        .args(["render", "--maps", "all", "--pack", "orm", "--size", "32"])
        .arg(&model)
        .arg("-o")
        .arg(&out)
        .assert()
        .success();
    let stderr = String::from_utf8_lossy(&run.get_output().stderr).into_owned();
    assert_eq!(
        files_in(&out),
        [
            "albedo.png",
            "dirt.png",
            "height.png",
            "normal.png",
            "orm.png",
            "roughness.png"
        ],
        "the folder is made"
    );
    assert_eq!(stderr.lines().count(), 1, "one note: {stderr}");
    assert!(
        stderr.contains("no ao map") && stderr.contains("no metalness map"),
        "{stderr}"
    );
    let rough = image::open(out.join("roughness.png"))
        .expect("rough")
        .to_luma8();
    let orm = image::open(out.join("orm.png")).expect("orm").to_rgb8();
    for (r, o) in rough.pixels().zip(orm.pixels()) {
        assert_eq!(o.0, [255, r.0[0], 0], "G is the roughness map");
    }

    let gltf = dir.path().join("r.gltf");
    pistex()
        .args(["gltf", "--size", "64"])
        .arg(&model)
        .arg("-o")
        .arg(&gltf)
        .assert()
        .success();
    assert!(dir.path().join("r_orm.png").exists(), "an ORM texture");

    let plaster = dir.path().join("plaster.pistex.json");
    let notes = analyze(
        &plaster,
        &[
            ("albedo", "plaster_cube2", "albedo"),
            ("height", "plaster_cube2", "height"),
            ("spec", "plaster_cube2", "specular"),
        ],
    );
    assert!(
        notes.contains("specular level") && notes.lines().count() == 1,
        "{notes}"
    );
    let folder = dir.path().join("p");
    assert_fails(
        pistex()
            .args(["render", "--maps", "all", "--pack", "orm"])
            .arg(&plaster)
            .arg("-o")
            .arg(&folder),
        &["--pack orm", "albedo, height, specular", "specular level"],
    );
    assert!(!folder.exists(), "nothing written");
    let gltf = dir.path().join("p.gltf");
    let run = pistex()
        .args(["gltf", "--size", "64"])
        .arg(&plaster)
        .arg("-o")
        .arg(&gltf)
        .assert()
        .success();
    let stderr = String::from_utf8_lossy(&run.get_output().stderr).into_owned();
    assert!(
        stderr.lines().count() == 1
            && stderr.contains("no p_orm.png")
            && stderr.contains("specular"),
        "{stderr}"
    );
    assert!(
        !dir.path().join("p_orm.png").exists(),
        "no constant ORM texture"
    );
    assert_usage(
        pistex()
            .args(["gltf", "--size", "100"])
            .arg(&plaster)
            .arg("-o")
            .arg(&gltf),
        &["multiple of 64", "64 or 128"],
    );
    assert_fails(
        pistex()
            .args(["analyze", "--map"])
            .arg(format!("rough={}", map("bark_nexuiz", "height").display()))
            .arg("--map")
            .arg(format!(
                "roughness={}",
                map("bark_nexuiz", "height").display()
            ))
            .arg("-o")
            .arg(dir.path().join("twice.json")),
        &["given twice", "roughness"],
    );
}
