//! `pistex shader MODEL.pistex.json --lang LANG -o OUT` (a photo's model or a material's)

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use pistex::shader::{Binding, Entry, Lang, export, export_material};
use pistex::{Material, Texture};

use crate::input::read_model;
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
    let model = read_model(&c.texture)?;
    let context = || format!("failed to read model {}", c.texture.display());
    let (code, (rows, tile_2d), tile_3d, n, anisotropic);
    let texture;
    let material;
    if model.maps.is_some() {
        material = Material::from_model(model).with_context(context)?;
        code = export_material(&material, c.lang, c.entry, c.binding);
        (rows, tile_2d) = material.shader_tile_2d();
        tile_3d = material.shader_tile_3d().data();
        n = material.model().tile_size;
        anisotropic = material.model().anisotropy.is_some();
    } else {
        texture = Texture::from_model(model).with_context(context)?;
        code = export(&texture, c.lang, c.entry, c.binding);
        (rows, tile_2d) = texture.shader_tile_2d();
        tile_3d = texture.tile_3d().data();
        n = texture.model().tile_size;
        anisotropic = texture.is_anisotropic();
    }
    let code = code.with_context(|| format!("cannot export {}", c.texture.display()))?;
    write_atomic(&c.output, |file| {
        file.write_all(&code).context("write failed")
    })?;
    write_f32(&beside(&c.output, ".tile2d.f32"), &tile_2d)?;
    if anisotropic && rows > n {
        eprintln!(
            "{}: directional model: the 2D tile file holds one {n}×{n} tile per band, {n}×{rows} texels",
            beside(&c.output, ".tile2d.f32").display(),
        );
    }
    write_f32(&beside(&c.output, ".tile3d.f32"), tile_3d)?;
    Ok(())
}
