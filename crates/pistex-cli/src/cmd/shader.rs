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

/// Raw little-endian `u32` words.
fn write_u32(path: &Path, words: &[u32]) -> Result<()> {
    write_atomic(path, |file| {
        let bytes: Vec<u8> = words.iter().flat_map(|v| v.to_le_bytes()).collect();
        file.write_all(&bytes).context("write failed")
    })
}

pub(crate) fn run(c: &Config) -> Result<()> {
    let model = read_model(&c.texture)?;
    let context = || format!("failed to read model {}", c.texture.display());
    let (code, (rows, tile_2d), tile_3d, n, n3, words, detail);
    let texture;
    let material;
    let material_model = model.maps.is_some();
    if material_model {
        material = Material::from_model(model).with_context(context)?;
        code = export_material(&material, c.lang, c.entry, c.binding);
        (rows, tile_2d) = material.shader_tile_2d();
        tile_3d = material.shader_tile_3d().data();
        n = material.model().tile_size;
        n3 = material.model().tile_size_3d;
        words = material.shader_words();
        detail = material.shader_detail();
    } else {
        texture = Texture::from_model(model).with_context(context)?;
        code = export(&texture, c.lang, c.entry, c.binding);
        (rows, tile_2d) = texture.shader_tile_2d();
        tile_3d = texture.tile_3d().data();
        n = texture.model().tile_size;
        n3 = texture.model().tile_size_3d;
        words = texture.shader_words();
        detail = texture.shader_detail().map(|levels| vec![levels]);
    }
    let code = code.with_context(|| format!("cannot export {}", c.texture.display()))?;
    // Each file is written whole (a temporary file renamed into place), the shader last, so that
    // a shader never sits beside another model's resources.
    let file = |suffix: &str| beside(&c.output, suffix);
    let mut binds = Vec::new();
    if c.binding == Binding::Bound {
        write_u32(&file(".model.u32"), &words)?;
        binds.push(format!(
            "binding 0 {}: uniform buffer of {} bytes <- {}",
            if material_model { "groups" } else { "model" },
            4 * words.len(),
            file(".model.u32").display()
        ));
    }
    write_f32(&file(".tile2d.f32"), &tile_2d)?;
    let stacked = if rows > n {
        " (a directional model: one tile per band, stacked)"
    } else {
        ""
    };
    binds.push(format!(
        "binding 1 tile_2d: r32float {n}×{rows}{stacked} <- {}",
        file(".tile2d.f32").display()
    ));
    write_f32(&file(".tile3d.f32"), tile_3d)?;
    binds.push(format!(
        "binding 2 tile_3d: r32float {n3}×{n3}×{n3} <- {}",
        file(".tile3d.f32").display()
    ));
    if let Some(layers) = &detail {
        // Layer by layer (a material's groups), each layer's levels from level 0.
        let texels: Vec<f32> = layers
            .iter()
            .flatten()
            .flat_map(|l| l.texels.iter().flatten().copied())
            .collect();
        write_f32(&file(".detail.f32"), &texels)?;
        let [w, h] = layers[0][0].size;
        let levels = layers[0].len();
        let path = file(".detail.f32");
        if material_model {
            binds.push(format!(
                "binding 5 material_detail: rgba32float 2D array of {} layers (one per group of three channels) {w}×{h}, {levels} mip levels (RGBA f32 texels, layer by layer, each from level 0) <- {}",
                layers.len(),
                path.display()
            ));
        } else {
            binds.push(format!(
                "binding 5 detail: rgba16float {w}×{h}, {levels} mip levels (RGBA f32 texels, level 0 first) <- {}",
                path.display()
            ));
            binds.push(
                "binding 6 detail_sampler: linear min, mag and mip filters, repeat addressing"
                    .to_owned(),
            );
        }
    }
    write_atomic(&c.output, |file| {
        file.write_all(&code).context("write failed")
    })?;
    eprintln!("{}: bind (group 0):", c.output.display());
    for b in &binds {
        eprintln!("  {b}");
    }
    Ok(())
}
