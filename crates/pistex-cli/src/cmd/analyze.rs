//! `pistex analyze PHOTO -o TEXTURE.pistex.json`

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result};
use pistex::{AnalysisParams, Stage};

use crate::input::read_photo;
use crate::output::write_atomic;
use crate::progress::Bar;

/// Validated arguments of `analyze`.
pub(crate) struct Config {
    pub(crate) photo: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) params: AnalysisParams,
    pub(crate) verbose: bool,
}

/// Analyses the photo and writes the model; returns the texture for `synth`.
pub(crate) fn analyze(
    photo: &std::path::Path,
    params: &AnalysisParams,
    verbose: bool,
    quiet: bool,
) -> Result<pistex::Texture> {
    if verbose {
        eprintln!("pistex: analysis parameters {params:?}");
    }
    let example = read_photo(photo)?;
    let bar = Bar::new(quiet, "analyse", 3);
    let mut report = |_: Stage, done: u64, total: u64| {
        bar.set(done * 3 / total.max(1));
    };
    let texture = pistex::analyze_with_progress(&example, params, &mut report)
        .with_context(|| format!("failed to analyse {}", photo.display()))?;
    bar.finish();
    Ok(texture)
}

/// Writes a model file atomically, with the solid texture's `weights_3d` (docs/FORMAT.md §7), so
/// that the file alone defines its 3D slices.
pub(crate) fn save_model(texture: &pistex::Texture, path: &std::path::Path) -> Result<()> {
    let json = texture.with_weights_3d().to_json();
    write_atomic(path, |f| {
        f.write_all(json.as_bytes())?;
        Ok(())
    })
}

pub(crate) fn run(c: &Config, quiet: bool) -> Result<()> {
    let texture = analyze(&c.photo, &c.params, c.verbose, quiet)?;
    save_model(&texture, &c.output)
}
