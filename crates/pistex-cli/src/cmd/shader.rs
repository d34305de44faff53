//! `pistex shader TEXTURE.pistex.json --lang LANG -o OUT`

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use pistex::shader::{Binding, Entry, Lang, export};

use crate::input::read_texture;
use crate::output::write_atomic;

/// Validated arguments of `shader`.
pub(crate) struct Config {
    pub(crate) texture: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) lang: Lang,
    pub(crate) entry: Entry,
    pub(crate) binding: Binding,
}

/// `OUT` with `suffix` appended to its file name.
fn beside(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(suffix);
    path.with_file_name(name)
}

/// Raw little-endian `f32` values.
fn write_f32(path: &Path, data: &[f32]) -> Result<()> {
    write_atomic(path, |file| {
        let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        file.write_all(&bytes).context("write failed")
    })
}

pub(crate) fn run(c: &Config) -> Result<()> {
    let texture = read_texture(&c.texture)?;
    let code = export(&texture, c.lang, c.entry, c.binding)
        .with_context(|| format!("cannot export {}", c.texture.display()))?;
    write_atomic(&c.output, |file| {
        file.write_all(&code).context("write failed")
    })?;
    let (rows, tile_2d) = texture.shader_tile_2d();
    write_f32(&beside(&c.output, ".tile2d.f32"), &tile_2d)?;
    if texture.is_anisotropic() {
        eprintln!(
            "{}: directional model: the 2D tile file holds one {n}×{n} tile per band, {n}×{rows} texels",
            beside(&c.output, ".tile2d.f32").display(),
            n = texture.model().tile_size
        );
    }
    write_f32(&beside(&c.output, ".tile3d.f32"), texture.tile_3d().data())?;
    Ok(())
}
