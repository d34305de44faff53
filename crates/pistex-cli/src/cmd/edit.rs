//! `pistex edit TEXTURE -o OUT [--band-gain B=G,…] [--lowpass B] [--highpass B] [--contrast C]`

use std::path::PathBuf;

use anyhow::{Context, Result};
use pistex::Texture;
use pistex::edit::Edit;

use super::analyze::save_model;
use crate::input::read_texture;

/// Validated arguments of `edit`.
pub(crate) struct Config {
    pub(crate) texture: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) edit: Edit,
}

pub(crate) fn run(c: &Config) -> Result<()> {
    let texture = read_texture(&c.texture)?;
    let model = pistex::edit::apply(texture.model(), &c.edit)
        .with_context(|| format!("cannot edit {}", c.texture.display()))?;
    save_model(&Texture::from_model(model)?, &c.output)
}
