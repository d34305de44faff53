//! `pistex synth PHOTO -o OUT.png`: analyse and render in one step.

use std::path::PathBuf;

use anyhow::Result;
use pistex::{AnalysisParams, Frame};

use super::RasterConfig;
use super::analyze::{analyze, save_model};
use crate::output::{check_image_path, write_render};
use crate::progress::Bar;

/// Validated arguments of `synth`.
pub(crate) struct Config {
    pub(crate) photo: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) model: Option<PathBuf>,
    pub(crate) raster: RasterConfig,
    pub(crate) params: AnalysisParams,
    pub(crate) verbose: bool,
}

pub(crate) fn run(c: &Config, quiet: bool) -> Result<()> {
    check_image_path(&c.output)?;
    let texture = analyze(&c.photo, &c.params, c.verbose, quiet)?;
    let [w, h] = c.raster.size_for(texture.model().example_size)?;
    if let Some(path) = &c.model {
        save_model(&texture, path)?;
    }
    let bar = Bar::new(quiet, "render", u64::from(h));
    write_render(
        &crate::output::Rows::Cpu(&texture),
        &Frame::new(w, h),
        &c.output,
        c.raster.png,
        &bar,
    )?;
    bar.finish();
    if !quiet && c.output.as_os_str() != "-" {
        let model = c
            .model
            .as_ref()
            .map(|m| format!(", model {}", m.display()))
            .unwrap_or_default();
        eprintln!("wrote {} ({w}x{h} px){model}", c.output.display());
    }
    Ok(())
}
