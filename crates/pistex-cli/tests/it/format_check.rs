//! docs/FORMAT.md is complete: `docs/format_check.py`, an evaluator written from FORMAT.md alone
//! (Python and numpy, no pistex code), renders what `pistex render` renders.

use std::path::{Path, PathBuf};
use std::process::Command as Process;

use crate::common::{pistex, testdata};

/// Largest difference allowed between the two evaluators (values in 0..1): `f32` rounding in a
/// different order of operations, and FFTs of different libraries for the isotropic tiles.
const TOLERANCE: &str = "1e-5";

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
        eprintln!("skipped: python3 with numpy not installed (apt-get install python3-numpy)");
    }
    found
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/format_check.py")
}

/// Renders `model` with `pistex render … ARGS` to `.npy` and has the script render the same and
/// compare.
fn check(python: &Path, model: &Path, args: &[&str], dir: &Path) {
    let reference = dir.join("pistex.npy");
    pistex()
        .arg("render")
        .arg(model)
        .arg("-o")
        .arg(&reference)
        .args(args)
        .assert()
        .success();
    let out = Process::new(python)
        .arg(script())
        .arg(model)
        .args(args)
        .arg("--compare")
        .arg(&reference)
        .args(["--tol", TOLERANCE])
        .output()
        .expect("run format_check.py");
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    eprintln!("{} {args:?}: {}", model.display(), text.trim());
    assert!(
        out.status.success(),
        "format_check.py disagrees with pistex on {} {args:?}: {text}",
        model.display()
    );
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
        ("rock_nexuiz.png", &[][..]),
        ("wood_grain_straight_ufoai.png", &[][..]),
        ("walnut_gimp.png", &["--isotropic"][..]),
        ("gravel_skimage.png", &["--tiling", "periodic"][..]),
        ("sand_etr.png", &["--paper"][..]),
        (
            "pebbles_sweethome3d.png",
            &["--noise", "cook-derose", "--no-histogram"][..],
        ),
    ] {
        let model = dir.path().join(photo.replace(".png", ".pistex.json"));
        pistex()
            .arg("analyze")
            .arg(testdata(photo))
            .arg("-o")
            .arg(&model)
            .args(flags)
            .assert()
            .success();
        models.push(model);
    }
    let directional = |m: &PathBuf| {
        std::fs::read_to_string(m)
            .expect("model")
            .contains("\"anisotropy\"")
    };
    assert!(
        directional(&models[0]) && directional(&models[1]) && !directional(&models[2]),
        "the default analyses of rock and wood are directional, walnut --isotropic is not"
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
        for args in renders {
            check(&python, model, args, dir.path());
        }
    }
    // A format-1 file: 2D only (its solid is implementation-defined, docs/FORMAT.md §7).
    let old = testdata("format1/rock_nexuiz.pistex.json");
    for args in &renders[..5] {
        check(&python, &old, args, dir.path());
    }
}
