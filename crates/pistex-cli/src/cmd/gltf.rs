//! `pistex gltf MODEL -o OUT.gltf --size N [--mesh quad|sphere]`: a glTF 2.0 asset (PBR
//! metallic-roughness) whose textures are the material's rendered maps.
//!
//! Files: `OUT.gltf` (JSON), `OUT.bin` (geometry), `OUT_basecolor.png`, `OUT_normal.png` and,
//! when the material has an ao, roughness (or gloss) or metalness map, `OUT_orm.png` (glTF's
//! occlusion in R, roughness in G, metalness in B); stderr says in one line which of them is
//! missing and which maps the asset does not carry. The size is a multiple of 64, so the textures
//! tile, and the sampler repeats them: the sphere wraps twice around its equator so that the
//! texture keeps its aspect.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use pistex::{Frame, NormalConvention};

use super::maps::{Source, albedo_index, pack, read_material, render_all, unused_note, write_map};
use crate::output::MapFormat;
use crate::output::{Depth, write_atomic};
use crate::progress::Bar;

/// The mesh the material is put on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Mesh {
    /// A 2 × 2 square in the XY plane, facing +Z.
    Quad,
    /// A UV sphere of radius 1 (64 × 32 segments).
    Sphere,
}

/// Validated arguments of `gltf`.
pub(crate) struct Config {
    pub(crate) texture: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) size: u32,
    pub(crate) mesh: Mesh,
    pub(crate) strength: Option<f32>,
}

/// `gltf`: renders the material's maps, and writes them as the textures of a glTF asset with its
/// mesh's buffer and JSON.
pub(crate) fn run(c: &Config, quiet: bool) -> Result<()> {
    let (stem, dir) = output_names(&c.output)?;
    let (material, values, normals) = render_maps(c, quiet)?;
    let (orm, occlusion, note) =
        write_textures(&material, (&values, &normals), &dir, &stem, c.size)?;
    let (geometry, counts) = match c.mesh {
        Mesh::Quad => quad(),
        Mesh::Sphere => sphere(64, 32),
    };
    let bin = format!("{stem}.bin");
    write_atomic(&dir.join(&bin), |f| {
        f.write_all(&geometry.bytes())?;
        Ok(())
    })?;
    let json = document(&stem, &bin, &geometry, counts, orm, occlusion, &c.texture);
    write_atomic(&c.output, |f| {
        f.write_all(serde_json::to_string_pretty(&json)?.as_bytes())?;
        f.write_all(b"\n")?;
        Ok(())
    })?;
    if let Some(note) = note {
        eprintln!("pistex: {note}");
    }
    Ok(())
}

/// The file stem of the `.gltf` `output` and its folder (`.` for none).
fn output_names(output: &Path) -> Result<(String, PathBuf)> {
    let ext = output.extension().and_then(|e| e.to_str());
    if ext.map(str::to_ascii_lowercase).as_deref() != Some("gltf") {
        bail!(
            "cannot write {}: the output must end in .gltf",
            output.display()
        );
    }
    let stem = output
        .file_stem()
        .and_then(|s| s.to_str())
        .context("the output needs a file name")?
        .to_owned();
    let dir = match output.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok((stem, dir))
}

/// The material of `c`, tileable (its size is a multiple of 64: `args`), every output of its
/// square frame and its normal map in glTF's convention.
fn render_maps(c: &Config, quiet: bool) -> Result<(pistex::Material, Vec<f32>, Vec<[f32; 3]>)> {
    let size = c.size;
    if !size.is_multiple_of(64) {
        bail!("--size {size}: the textures repeat, so their edge must be a multiple of 64");
    }
    let material = read_material(&c.texture)?.tileable(size)?;
    super::maps::check_memory([size, size], material.outputs() + 3)?;
    let frame = Frame::new(size, size);
    let (default_strength, _) = material.normal_defaults();
    // glTF's normal textures are OpenGL's convention (+Y up), whatever the photographed map's.
    let strength = c.strength.unwrap_or(default_strength);
    let weights = material.height_weights();
    let bar = Bar::new(quiet, "render", u64::from(size));
    let (values, normals) = render_all(
        &material,
        &frame,
        Some((weights.as_slice(), strength, NormalConvention::OpenGl)),
        &bar,
    )?;
    bar.finish();
    Ok((material, values, normals))
}

/// Writes the base colour (the albedo, else the first RGB map, else the first map), normal and,
/// when the material has one of their maps, ORM textures into `dir` as `STEM_SUFFIX.png`: returns
/// whether the ORM texture was written, whether it holds an occlusion, and the one-line note of
/// what the asset lacks or leaves out.
fn write_textures(
    material: &pistex::Material,
    (values, normals): (&[f32], &[[f32; 3]]),
    dir: &Path,
    stem: &str,
    size: u32,
) -> Result<(bool, bool, Option<String>)> {
    let n = material.outputs();
    let outputs = material.map_outputs(albedo_index(material));
    let grey = outputs.len() == 1;
    let orm_pack = pack(material, "orm");
    let occlusion =
        super::maps::find_map(material, "ao").is_some_and(|m| material.maps()[m].channels == 1);
    let unused = unused_note(material);
    let note = match &orm_pack {
        Err(_) => Some(format!(
            "gltf: no {stem}_orm.png: the model has no ao, roughness, gloss or metalness map, so the asset is fully rough and not metallic{unused}"
        )),
        Ok((p, Some(_))) => {
            let mut missing = Vec::new();
            if p.sources[0] == Source::Constant(1.0) {
                missing.push("no ao map, so no occlusion texture");
            }
            if p.sources[1] == Source::Constant(1.0) {
                missing.push("no roughness or gloss map, so fully rough");
            }
            if p.sources[2] == Source::Constant(0.0) {
                missing.push("no metalness map, so not metallic");
            }
            Some(format!(
                "gltf: {stem}_orm.png has {}{unused}",
                missing.join(", ")
            ))
        }
        Ok((_, None)) if !unused.is_empty() => Some(format!("gltf: {}", &unused[2..])),
        Ok((_, None)) => None,
    };

    let file = |suffix: &str| format!("{stem}_{suffix}.png");
    let write = |suffix: &str, get: &dyn Fn(usize, usize) -> f32| {
        write_map(
            &dir.join(file(suffix)),
            [size, size],
            3,
            get,
            MapFormat::Png,
            Depth::Eight,
        )
    };
    let basecolor = |px: usize, k: usize| values[px * n + outputs.start + if grey { 0 } else { k }];
    write("basecolor", &basecolor)?;
    let normal = |px: usize, k: usize| 0.5 * (normals[px][k] + 1.0);
    write("normal", &normal)?;
    let orm = match orm_pack {
        Ok((p, _)) => {
            let get = |px: usize, k: usize| p.value(values, n, px, k);
            write("orm", &get)?;
            true
        }
        Err(_) => false,
    };
    Ok((orm, occlusion, note))
}

/// A mesh's vertex attributes and triangle indices.
struct Geometry {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    tangents: Vec<[f32; 4]>,
    uvs: Vec<[f32; 2]>,
    indices: Vec<u32>,
}

impl Geometry {
    /// The buffer: positions, normals, tangents, uvs, indices, each 4-byte aligned.
    fn bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        let floats = self
            .positions
            .iter()
            .flatten()
            .chain(self.normals.iter().flatten())
            .chain(self.tangents.iter().flatten())
            .chain(self.uvs.iter().flatten());
        for v in floats {
            out.extend(v.to_le_bytes());
        }
        for i in &self.indices {
            out.extend(i.to_le_bytes());
        }
        out
    }
}

/// A 2 × 2 quad facing +Z, UV (0, 0) at its top left.
fn quad() -> (Geometry, usize) {
    let corners = [[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]];
    let g = Geometry {
        positions: corners.iter().map(|c| [c[0], c[1], 0.0]).collect(),
        normals: vec![[0.0, 0.0, 1.0]; 4],
        tangents: vec![[1.0, 0.0, 0.0, 1.0]; 4],
        uvs: corners
            .iter()
            .map(|c| [0.5 * (c[0] + 1.0), 0.5 * (1.0 - c[1])])
            .collect(),
        indices: vec![0, 3, 2, 0, 2, 1],
    };
    (g, 4)
}

/// A UV sphere of radius 1: `seg` segments around, `rings` from pole to pole; `u` runs twice
/// around (the texture repeats) and `v` once from the north pole, so a texel keeps its aspect.
fn sphere(seg: u32, rings: u32) -> (Geometry, usize) {
    use std::f32::consts::PI;
    let mut g = Geometry {
        positions: Vec::new(),
        normals: Vec::new(),
        tangents: Vec::new(),
        uvs: Vec::new(),
        indices: Vec::new(),
    };
    for r in 0..=rings {
        let theta = PI * r as f32 / rings as f32;
        for s in 0..=seg {
            let phi = 2.0 * PI * s as f32 / seg as f32;
            let p = [
                theta.sin() * phi.cos(),
                theta.cos(),
                -theta.sin() * phi.sin(),
            ];
            g.positions.push(p);
            g.normals.push(p);
            // d/dφ of the position, normalised: the direction of increasing u. With +Y the
            // north pole and v growing southwards, cross(normal, tangent) points north (image up,
            // as glTF's +Y normal-texture convention wants): w = +1.
            g.tangents.push([-phi.sin(), 0.0, -phi.cos(), 1.0]);
            g.uvs
                .push([2.0 * s as f32 / seg as f32, r as f32 / rings as f32]);
        }
    }
    let row = seg + 1;
    for r in 0..rings {
        for s in 0..seg {
            let (a, b) = (r * row + s, (r + 1) * row + s);
            if r > 0 {
                g.indices.extend([a, b, a + 1]);
            }
            if r + 1 < rings {
                g.indices.extend([a + 1, b, b + 1]);
            }
        }
    }
    let count = g.positions.len();
    (g, count)
}

/// The glTF JSON of the asset.
fn document(
    stem: &str,
    bin: &str,
    g: &Geometry,
    vertices: usize,
    orm: bool,
    occlusion: bool,
    model: &Path,
) -> serde_json::Value {
    use serde_json::json;
    let v = vertices;
    let (pos, nrm, tan, uv) = (0usize, 12 * v, 24 * v, 40 * v);
    let idx = 48 * v;
    let total = idx + 4 * g.indices.len();
    let (lo, hi) = bounds(&g.positions);
    let (images, textures) = images_json(stem, orm);
    let material = material_json(stem, orm, occlusion);
    json!({
        "asset": {
            "version": "2.0",
            "generator": format!("pistex {} from {}", env!("CARGO_PKG_VERSION"), model.display()),
        },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": stem }],
        "meshes": [{
            "name": stem,
            "primitives": [{
                "attributes": { "POSITION": 0, "NORMAL": 1, "TANGENT": 2, "TEXCOORD_0": 3 },
                "indices": 4,
                "material": 0,
            }],
        }],
        "materials": [material],
        "samplers": [{ "magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497 }],
        "images": images,
        "textures": textures,
        "buffers": [{ "uri": bin, "byteLength": total }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": pos, "byteLength": 12 * v, "target": 34962 },
            { "buffer": 0, "byteOffset": nrm, "byteLength": 12 * v, "target": 34962 },
            { "buffer": 0, "byteOffset": tan, "byteLength": 16 * v, "target": 34962 },
            { "buffer": 0, "byteOffset": uv, "byteLength": 8 * v, "target": 34962 },
            { "buffer": 0, "byteOffset": idx, "byteLength": 4 * g.indices.len(), "target": 34963 },
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": v, "type": "VEC3", "min": lo, "max": hi },
            { "bufferView": 1, "componentType": 5126, "count": v, "type": "VEC3" },
            { "bufferView": 2, "componentType": 5126, "count": v, "type": "VEC4" },
            { "bufferView": 3, "componentType": 5126, "count": v, "type": "VEC2" },
            { "bufferView": 4, "componentType": 5125, "count": g.indices.len(), "type": "SCALAR" },
        ],
    })
}

/// The smallest and largest coordinates of `positions`, per axis.
fn bounds(positions: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for p in positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// The glTF images (base colour, normal and, with `orm`, ORM PNGs) and a texture of each.
fn images_json(stem: &str, orm: bool) -> (Vec<serde_json::Value>, Vec<serde_json::Value>) {
    use serde_json::json;
    let mut images = vec![
        json!({ "uri": format!("{stem}_basecolor.png") }),
        json!({ "uri": format!("{stem}_normal.png") }),
    ];
    if orm {
        images.push(json!({ "uri": format!("{stem}_orm.png") }));
    }
    let textures: Vec<_> = (0..images.len())
        .map(|i| json!({ "sampler": 0, "source": i }))
        .collect();
    (images, textures)
}

/// The glTF material: PBR metallic-roughness of the textures of [`images_json`], the ORM texture's
/// occlusion when it has one.
fn material_json(stem: &str, orm: bool, occlusion: bool) -> serde_json::Value {
    use serde_json::json;
    let mut pbr = json!({
        "baseColorTexture": { "index": 0 },
        "metallicFactor": if orm { 1.0 } else { 0.0 },
        "roughnessFactor": 1.0,
    });
    if orm {
        pbr["metallicRoughnessTexture"] = json!({ "index": 2 });
    }
    let mut material = json!({
        "name": stem,
        "pbrMetallicRoughness": pbr,
        "normalTexture": { "index": 1 },
    });
    if occlusion {
        material["occlusionTexture"] = json!({ "index": 2 });
    }
    material
}
