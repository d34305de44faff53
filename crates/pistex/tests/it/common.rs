//! What the test modules share: the shipped photos and their default textures.

use pistex::{AnalysisParams, Example, MapExample, Texture};

/// The photos of `testdata/` of the isotropic and structured classes (testdata/SOURCES.md).
pub(crate) const PHOTOS: [&str; 11] = [
    "asphalt_nexuiz",
    "bark_nexuiz",
    "brick_skimage",
    "flagstone_gimp",
    "grass_skimage",
    "gravel_skimage",
    "pebbles_sweethome3d",
    "rock_nexuiz",
    "sand_etr",
    "soil_ufoai",
    "walnut_gimp",
];

/// The photos of `testdata/` of the isotropic class (testdata/SOURCES.md).
pub(crate) const ISOTROPIC_PHOTOS: [&str; 8] = [
    "asphalt_nexuiz",
    "grass_skimage",
    "gravel_skimage",
    "pebbles_sweethome3d",
    "rock_nexuiz",
    "sand_etr",
    "soil_ufoai",
    "walnut_gimp",
];

/// The photos of `testdata/` of the anisotropic class.
pub(crate) const DIRECTIONAL_PHOTOS: [&str; 3] = [
    "bark_fissured_ufoai",
    "sand_ripples_wide_ufoai",
    "wood_grain_straight_ufoai",
];

/// A photo of `testdata/` (`name` without `.png`).
pub(crate) fn photo(name: &str) -> Example {
    let path = format!("{}/../../testdata/{name}.png", env!("CARGO_MANIFEST_DIR"));
    let image = image::open(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    Example::from_image(&image).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The texture of `testdata/{name}.png` analysed with `params`.
pub(crate) fn texture_with(name: &str, params: &AnalysisParams) -> Texture {
    pistex::analyze_with(&photo(name), params).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The texture of `testdata/{name}.png` with the default analysis.
pub(crate) fn texture(name: &str) -> Texture {
    texture_with(name, &AnalysisParams::default())
}

/// The texture of `testdata/{name}.png` with the default analysis but no structure layer: the
/// Gaussian model, which the shader evaluates.
pub(crate) fn gaussian_texture(name: &str) -> Texture {
    texture_with(
        name,
        &AnalysisParams::default().with_structure(pistex::StructureMode::Off),
    )
}

/// The maps `names` of `testdata/maps/{set}/`.
pub(crate) fn map_set(set: &str, names: &[&str]) -> Vec<MapExample> {
    names
        .iter()
        .map(|n| {
            let path = format!(
                "{}/../../testdata/maps/{set}/{n}.png",
                env!("CARGO_MANIFEST_DIR")
            );
            MapExample::new(
                *n,
                Example::open(&path).unwrap_or_else(|e| panic!("{path}: {e}")),
            )
        })
        .collect()
}

/// Mean and standard deviation of channel 0 of rendered pixels.
pub(crate) fn mean_std_0(px: &[[f32; 3]]) -> (f64, f64) {
    let n = px.len() as f64;
    let mean = px.iter().map(|p| f64::from(p[0])).sum::<f64>() / n;
    let var = px
        .iter()
        .map(|p| (f64::from(p[0]) - mean).powi(2))
        .sum::<f64>()
        / n;
    (mean, var.sqrt())
}

/// Records that the running test skipped a check, and why: `skipped: REASON` on stderr and
/// `PACKAGE TEST: REASON` appended to `target/tmp/skipped-tests.txt`, which `./test.sh` prints at
/// its end (a test that skips still passes as `ok`).
pub(crate) fn skipped(reason: &str) {
    use std::io::Write;
    eprintln!("skipped: {reason}");
    let test = std::thread::current()
        .name()
        .unwrap_or("(unnamed test)")
        .to_owned();
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("skipped-tests.txt");
    if let Ok(mut file) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
    {
        // One write per line: lines of tests running in parallel do not interleave.
        let _ = file.write_all(format!("{} {test}: {reason}\n", env!("CARGO_PKG_NAME")).as_bytes());
    }
}
