//! `pistex analyze PHOTO -o TEXTURE.pistex.json`

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result};
use pistex::{AnalysisParams, Stage};

use crate::input::read_photo;
use crate::output::write_atomic;
use crate::progress::Bar;

/// What `analyze` reads.
pub(crate) enum Input {
    /// One photo.
    Photo(PathBuf),
    /// A material's maps, `(name, path)`.
    Maps(Vec<(String, PathBuf)>),
}

/// Validated arguments of `analyze`.
pub(crate) struct Config {
    pub(crate) input: Input,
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

/// [`save_model`] of a material (or a photo's model as a material of one map).
pub(crate) fn save_material(material: &pistex::Material, path: &std::path::Path) -> Result<()> {
    // With `weights_3d`, so that the file alone defines the solid texture (FORMAT.md §7).
    let json = material.with_weights_3d().to_json();
    write_atomic(path, |f| {
        f.write_all(json.as_bytes())?;
        Ok(())
    })
}

/// The line that says `model` has a structure layer (`scope`, `whose` detail; `--structure off`
/// gives the Gaussian `what` alone), if it has one.
fn say_layer(model: &pistex::Model, scope: &str, whose: &str, what: &str) {
    if let Some(layer) = &model.structure {
        let [w, h] = layer.size();
        eprintln!(
            "pistex: added a structure layer{scope}: {w}x{h} px of {whose} detail ({} kB), patches of {:.0} px (--structure off for the Gaussian {what} alone)",
            layer.encoded_len() / 1000,
            layer.placement().edge
        );
    }
}

pub(crate) fn run(c: &Config, quiet: bool) -> Result<()> {
    match &c.input {
        Input::Photo(photo) => {
            let texture = analyze(photo, &c.params, c.verbose, quiet)?;
            save_model(&texture, &c.output)?;
            if !quiet {
                say_layer(texture.model(), "", "the photo's", "model");
            }
            Ok(())
        }
        Input::Maps(maps) => {
            let material = analyze_maps(maps, &c.params, c.verbose, quiet)?;
            save_material(&material, &c.output)?;
            if !quiet {
                say_layer(material.model(), " for every map", "the maps'", "material");
            }
            for (name, _) in maps {
                if let Some(note) = name_note(name) {
                    eprintln!("pistex: {note}");
                }
            }
            Ok(())
        }
    }
}

/// The one-line note on the map name `name` (README, "Map names"): an alias is stored under its
/// canonical name, a specular level and a custom name are kept but used by nothing beyond
/// `render --maps`.
fn name_note(name: &str) -> Option<String> {
    match pistex::MapName::find(name) {
        Some(known) if known.name == "specular" => Some(format!(
            "map `{name}` (specular level) is kept and written by `render --maps`, but `--pack orm` and `gltf` do not use it: a specular level is not a roughness"
        )),
        Some(known) if known.name != name => Some(format!(
            "map `{name}` is stored as `{}`: {}",
            known.name, known.meaning
        )),
        Some(_) => None,
        None => Some(format!(
            "map `{name}` is not a known name ({}); it is kept as a custom map that `render --maps` writes, but `--pack orm` and `gltf` do not use it",
            pistex::MapName::list()
        )),
    }
}

/// Reads and analyses a material's maps. Sizes are checked here, so that the error names both
/// files.
fn analyze_maps(
    maps: &[(String, PathBuf)],
    params: &AnalysisParams,
    verbose: bool,
    quiet: bool,
) -> Result<pistex::Material> {
    if verbose {
        eprintln!("pistex: analysis parameters {params:?}");
    }
    let mut examples: Vec<pistex::MapExample> = Vec::with_capacity(maps.len());
    for (i, (name, path)) in maps.iter().enumerate() {
        let canonical = pistex::MapName::canonical(name);
        if let Some((other_name, other)) = maps[..i]
            .iter()
            .find(|(n, _)| pistex::MapName::canonical(n) == canonical)
        {
            anyhow::bail!(
                "map `{name}` is given twice ({other_name}={} and {name}={}; both mean `{canonical}`)",
                other.display(),
                path.display()
            );
        }
        let example = read_photo(path)?;
        if let Some(first) = examples.first() {
            let (w, h) = (example.width(), example.height());
            let (fw, fh) = (first.example.width(), first.example.height());
            if (w, h) != (fw, fh) {
                anyhow::bail!(
                    "map `{name}` ({}) is {w}x{h} px but map `{}` ({}) is {fw}x{fh}: the maps of a material must be the same size",
                    path.display(),
                    first.name,
                    maps[0].1.display()
                );
            }
        }
        examples.push(pistex::MapExample::new(name.clone(), example));
    }
    let bar = Bar::new(quiet, "analyse", 100);
    let mut report = |_: Stage, done: u64, total: u64| {
        bar.set(done * 100 / total.max(1));
    };
    let names: Vec<&str> = maps.iter().map(|(n, _)| n.as_str()).collect();
    let material = pistex::analyze_maps_with_progress(&examples, params, &mut report)
        .with_context(|| format!("failed to analyse the maps {}", names.join(", ")))?;
    bar.finish();
    Ok(material)
}
