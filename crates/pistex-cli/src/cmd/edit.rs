//! `pistex edit MODEL -o OUT [--band-gain B=G,…] [--lowpass B] [--highpass B] [--contrast C]`: a
//! photo's model or a material's (every map's channels, docs/METHOD.md §18.4).

use std::path::PathBuf;

use anyhow::{Context, Result};
use pistex::Material;
use pistex::edit::Edit;

use super::analyze::save_material;
use crate::input::read_model;

/// Validated arguments of `edit`.
pub(crate) struct Config {
    pub(crate) texture: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) edit: Edit,
}

pub(crate) fn run(c: &Config) -> Result<()> {
    let model = read_model(&c.texture)?;
    let edited = pistex::edit::apply(&model, &c.edit)
        .and_then(Material::from_model)
        .with_context(|| format!("cannot edit {}", c.texture.display()))?;
    save_material(&edited, &c.output)
}
