//! `pistex render MODEL --maps all -o FOLDER`: every map of a material (or a photo's albedo) and
//! its normal map, of the same frame, one file each.

use std::io::BufWriter;
use std::path::Path;

use anyhow::{Context, Result, bail};
use pistex::{Frame, MapName, Material};

use super::{MapsConfig, RenderConfig as Config};
use crate::output::MapFormat;
use crate::output::{Depth, write_atomic};
use crate::progress::Bar;

/// The derived map: tangent-space normals from the height's analytic gradient.
const NORMAL: &str = "normal";

/// Channel `k` of pixel `px` of a file being written.
type Channel<'a> = dyn Fn(usize, usize) -> f32 + 'a;

/// One file to write: a map's outputs, or the normal map.
enum Wanted {
    Map(usize),
    Normal,
}

/// Where a packed channel comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Source {
    /// An output (a grey map's channel).
    Output(usize),
    /// One minus an output.
    Inverted(usize),
    /// A constant.
    Constant(f32),
}

/// A `--pack`: a file name and 3 or 4 channel sources.
pub(crate) struct Pack {
    pub(crate) name: String,
    pub(crate) sources: Vec<Source>,
}

impl Pack {
    /// Channel `k` of pixel `px` of the packing, from the material's `values` (`n` per pixel).
    pub(crate) fn value(&self, values: &[f32], n: usize, px: usize, k: usize) -> f32 {
        match self.sources[k] {
            Source::Output(o) => values[px * n + o],
            Source::Inverted(o) => 1.0 - values[px * n + o],
            Source::Constant(v) => v,
        }
    }
}

/// Parses a `--pack` specification against the material's maps; with `orm`, also the one-line
/// note of the channels that have no map ([`orm_pack`]).
pub(crate) fn pack(material: &Material, spec: &str) -> Result<(Pack, Option<String>)> {
    if spec == "orm" {
        return orm_pack(material);
    }
    let (name, list) = spec
        .split_once('=')
        .ok_or_else(|| anyhow::anyhow!("--pack `{spec}` is not `orm` or NAME=SRC,SRC,SRC[,SRC]"))?;
    if !pistex::MapInfo::is_valid_name(name) || material.map_index(name).is_some() || name == NORMAL
    {
        bail!(
            "--pack `{spec}`: `{name}` is not a free file name (letters, digits, '_', '-'; not a map's name)"
        );
    }
    let sources = list
        .split(',')
        .map(|src| pack_source(material, spec, src.trim()))
        .collect::<Result<Vec<_>>>()?;
    if sources.len() != 3 && sources.len() != 4 {
        bail!(
            "--pack `{spec}`: {} channels; 3 (RGB) or 4 (RGBA) expected",
            sources.len()
        );
    }
    Ok((
        Pack {
            name: name.into(),
            sources,
        },
        None,
    ))
}

/// The index of the material's map that `name` names: the map of that name, else the map whose
/// name means the same (`rough` and `roughness`, [`pistex::MapName`]).
pub(crate) fn find_map(material: &Material, name: &str) -> Option<usize> {
    material.map_index(name).or_else(|| {
        let want = MapName::canonical(name);
        material
            .maps()
            .iter()
            .position(|m| MapName::canonical(&m.name) == want)
    })
}

/// The material's albedo: the map named so (or an alias), else its first RGB map, else its first.
pub(crate) fn albedo_index(material: &Material) -> usize {
    find_map(material, "albedo")
        .or_else(|| material.maps().iter().position(|m| m.channels == 3))
        .unwrap_or(0)
}

/// The output of the material's grey map `name` (or an alias), if it has one.
fn grey_output(material: &Material, name: &str) -> Option<usize> {
    find_map(material, name)
        .filter(|&m| material.maps()[m].channels == 1)
        .map(|m| material.map_outputs(m).start)
}

/// The `orm` packing (glTF's occlusion-roughness-metallic): R the `ao` map, G the `roughness` map
/// or one minus the `gloss` map, B the `metalness` map (README, "Map names"). A channel without
/// its map is constant (ao 1, roughness 1, metalness 0) and the note says so in one line; a
/// material with none of these maps is refused: its ORM image would be constant.
fn orm_pack(material: &Material) -> Result<(Pack, Option<String>)> {
    let grey = |name: &str| grey_output(material, name);
    let r = grey("ao").map(Source::Output);
    let g = grey("roughness")
        .map(Source::Output)
        .or_else(|| grey("gloss").map(Source::Inverted));
    let b = grey("metalness").map(Source::Output);
    if r.is_none() && g.is_none() && b.is_none() {
        bail!(
            "--pack orm: the model has no grey ao, roughness, gloss or metalness map (its maps: {}){}; the ORM image would be constant (pack other maps with --pack NAME=SRC,…)",
            map_names(material),
            unused_note(material)
        );
    }
    let mut missing = Vec::new();
    if r.is_none() {
        missing.push("no ao map: R (occlusion) is 1");
    }
    if g.is_none() {
        missing.push("no roughness or gloss map: G (roughness) is 1");
    }
    if b.is_none() {
        missing.push("no metalness map: B (metalness) is 0");
    }
    let note = (!missing.is_empty()).then(|| format!("orm: {}", missing.join("; ")));
    Ok((
        Pack {
            name: "orm".into(),
            sources: vec![
                r.unwrap_or(Source::Constant(1.0)),
                g.unwrap_or(Source::Constant(1.0)),
                b.unwrap_or(Source::Constant(0.0)),
            ],
        },
        note,
    ))
}

/// The maps that `--pack orm` and `gltf` do not use (`specular`, custom names), as `; NAME is
/// not used (why), …`, or nothing.
pub(crate) fn unused_note(material: &Material) -> String {
    let used = [
        "albedo",
        "height",
        "normal",
        "roughness",
        "gloss",
        "metalness",
        "ao",
    ];
    let unused: Vec<String> = material
        .maps()
        .iter()
        .filter(|m| !used.contains(&MapName::canonical(&m.name)))
        .map(|m| match MapName::find(&m.name) {
            Some(known) if known.name == "specular" => format!(
                "`{}` is a specular level, which has no metallic-roughness channel and is not converted",
                m.name
            ),
            _ => format!("`{}` is not a known map name", m.name),
        })
        .collect();
    if unused.is_empty() {
        String::new()
    } else {
        format!("; {}", unused.join(", "))
    }
}

/// One channel source `src` (trimmed) of the `--pack` `spec`: `0`, `1`, a grey map or `1-` and one.
fn pack_source(material: &Material, spec: &str, src: &str) -> Result<Source> {
    match src {
        "0" => Ok(Source::Constant(0.0)),
        "1" => Ok(Source::Constant(1.0)),
        _ => {
            let (inverted, map) = match src.strip_prefix("1-") {
                Some(m) => (true, m),
                None => (false, src),
            };
            let o = grey_output(material, map).ok_or_else(|| {
                anyhow::anyhow!(
                    "--pack `{spec}`: `{map}` is not a grey map of the model (its maps: {})",
                    map_names(material)
                )
            })?;
            Ok(if inverted {
                Source::Inverted(o)
            } else {
                Source::Output(o)
            })
        }
    }
}

/// Most bytes `--maps` and `gltf` hold: every map of the frame is rendered before the files are
/// written.
const MAX_MAPS_BYTES: u64 = 8 << 30;

/// An error if `size` with `values` `f32`s per pixel would need more than [`MAX_MAPS_BYTES`].
pub(crate) fn check_memory(size: [u32; 2], values: usize) -> Result<()> {
    let bytes = u64::from(size[0]) * u64::from(size[1]) * values as u64 * 4;
    if bytes > MAX_MAPS_BYTES {
        bail!(
            "maps of {}x{} px need {:.1} GB in memory (they are rendered before they are written), above the limit of {} GB; render a smaller --size",
            size[0],
            size[1],
            bytes as f64 / 1e9,
            MAX_MAPS_BYTES >> 30
        );
    }
    Ok(())
}

/// The material's map names, comma-separated.
pub(crate) fn map_names(material: &Material) -> String {
    let v: Vec<&str> = material.maps().iter().map(|m| m.name.as_str()).collect();
    v.join(", ")
}

/// `render --maps`: renders the material's maps (and its normal map) of one frame and writes the
/// files `--maps` and `--pack` ask for into the `-o` folder.
pub(crate) fn run(c: &Config, maps: &MapsConfig, quiet: bool) -> Result<()> {
    check_run(c)?;
    let dir = &c.output;
    let material = read_material(&c.texture)?;
    let wanted = wanted(&material, &maps.list)?;
    let mut packs = Vec::new();
    let mut notes = Vec::new();
    for spec in &maps.packs {
        let (p, note) = pack(&material, spec)?;
        packs.push(p);
        notes.extend(note);
    }
    let [w, h] = c.raster.size_for(material.model().example_size)?;
    let normal = wanted.iter().any(|m| matches!(m, Wanted::Normal));
    if normal && c.z.is_some() {
        bail!("the normal map is 2D; drop --z or leave `normal` out of --maps");
    }
    let mut material = material;
    if c.tileable {
        material = material.tileable(super::tileable_period(w, h, c.z)?)?;
    }
    let frame = c.frame(w, h)?;
    let n = material.outputs();
    check_memory([w, h], n + if normal { 3 } else { 0 })?;
    let (values, normals) = render_maps(c, maps, &material, &frame, normal, quiet)?;
    if !dir.is_dir() {
        std::fs::create_dir(dir)
            .with_context(|| format!("cannot create the maps folder {}", dir.display()))?;
    }
    let ext = match maps.format {
        MapFormat::Png => "png",
        MapFormat::Exr => "exr",
    };
    for m in &wanted {
        let (name, channels, get) = wanted_channels(&material, m, &values, &normals);
        let path = dir.join(format!("{name}.{ext}"));
        write_map(
            &path,
            [w, h],
            channels,
            &get,
            maps.format,
            c.raster.png.depth,
        )?;
    }
    for p in &packs {
        let get = |px: usize, k: usize| p.value(&values, n, px, k);
        let path = dir.join(format!("{}.{ext}", p.name));
        write_map(
            &path,
            [w, h],
            p.sources.len(),
            &get,
            maps.format,
            c.raster.png.depth,
        )?;
    }
    for note in notes {
        eprintln!("pistex: {note}");
    }
    Ok(())
}

/// [`run`]'s checks of the flags that `--maps` does not combine with, and of the `-o` folder.
fn check_run(c: &Config) -> Result<()> {
    if c.gpu && c.tileable {
        bail!("--tileable renders on the CPU; drop --gpu");
    }
    if c.gpu && c.z.is_some() {
        bail!("a material's solid texture renders on the CPU; drop --gpu");
    }
    // With --maps, -o names a folder; a missing one is made (its parent must exist).
    let dir = &c.output;
    if dir.exists() && !dir.is_dir() {
        bail!(
            "cannot write maps into {}: it is a file; with --maps, -o names a folder",
            dir.display()
        );
    }
    if !dir.exists() {
        let parent = match dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if !parent.is_dir() {
            bail!(
                "cannot create the maps folder {}: {} is not a folder",
                dir.display(),
                parent.display()
            );
        }
    }
    Ok(())
}

/// Every output of `material` over `frame` and, when `normal`, its normal map (with `maps`'
/// strength and convention or the material's defaults), on the GPU with `--gpu`.
fn render_maps(
    c: &Config,
    maps: &MapsConfig,
    material: &Material,
    frame: &Frame,
    normal: bool,
    quiet: bool,
) -> Result<(Vec<f32>, Vec<[f32; 3]>)> {
    let h = frame.height;
    let (default_strength, default_convention) = material.normal_defaults();
    let strength = maps.strength.unwrap_or(default_strength);
    let convention = maps.convention.unwrap_or(default_convention);
    let weights = material.height_weights();
    Ok(if c.gpu {
        render_gpu(
            material,
            frame,
            normal,
            (&weights, strength, convention),
            quiet,
        )?
    } else {
        let bar = Bar::new(quiet, "render", u64::from(h));
        let out = render_all(
            material,
            frame,
            normal.then_some((weights.as_slice(), strength, convention)),
            &bar,
        )?;
        bar.finish();
        out
    })
}

/// The file name, channel count and channels of the wanted file `m`, from the rendered `values`
/// (the material's outputs per pixel) and `normals`.
fn wanted_channels<'a>(
    material: &'a Material,
    m: &Wanted,
    values: &'a [f32],
    normals: &'a [[f32; 3]],
) -> (&'a str, usize, Box<Channel<'a>>) {
    let n = material.outputs();
    match m {
        Wanted::Map(i) => {
            let r = material.map_outputs(*i);
            let start = r.start;
            (
                material.maps()[*i].name.as_str(),
                r.len(),
                Box::new(move |px, k| values[px * n + start + k]),
            )
        }
        Wanted::Normal => (
            NORMAL,
            3,
            Box::new(move |px, k| 0.5 * (normals[px][k] + 1.0)),
        ),
    }
}

/// Every output of `material` over `frame` on the GPU (the compute entry of its shader,
/// `GpuMaterial`) and, when `normal`, the normal map of the height `options` describes, from the
/// GPU's analytic gradients.
fn render_gpu(
    material: &Material,
    frame: &Frame,
    normal: bool,
    (weights, strength, convention): (&[f32], f32, pistex::NormalConvention),
    quiet: bool,
) -> Result<(Vec<f32>, Vec<[f32; 3]>)> {
    let gpu = pistex::gpu::GpuMaterial::new(material)
        .map_err(|e| anyhow::anyhow!("{e}; render without --gpu to use the CPU"))?;
    if !quiet {
        eprintln!("pistex: GPU {}", gpu.adapter());
    }
    if gpu.is_software() {
        crate::output::warn_software_gpu(gpu.adapter());
    }
    let f = gpu.render(frame).context("GPU render failed")?;
    let n = material.outputs();
    let normals = if normal {
        f.gradients
            .chunks_exact(n)
            .map(|g| {
                let (mut hx, mut hy) = (0.0f32, 0.0f32);
                for (wk, gk) in weights.iter().zip(g) {
                    hx += wk * gk[0];
                    hy += wk * gk[1];
                }
                pistex::normal_from_gradient([hx, hy], strength, convention)
            })
            .collect()
    } else {
        Vec::new()
    };
    Ok((f.values, normals))
}

/// Reads a model file as a material (with maps, or a photo's model as the map `albedo`).
pub(crate) fn read_material(path: &Path) -> Result<Material> {
    let model = crate::input::read_model(path)?;
    Material::from_model(model).with_context(|| format!("failed to read model {}", path.display()))
}

/// The files `--maps LIST` asks for, in order.
fn wanted(material: &Material, list: &str) -> Result<Vec<Wanted>> {
    if list == "all" {
        let mut out: Vec<Wanted> = (0..material.maps().len()).map(Wanted::Map).collect();
        if material.map_index(NORMAL).is_none() {
            out.push(Wanted::Normal);
        }
        return Ok(out);
    }
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim) {
        if let Some(i) = find_map(material, name).filter(|_| name != NORMAL) {
            out.push(Wanted::Map(i));
        } else if name == NORMAL {
            out.push(Wanted::Normal);
        } else {
            bail!(
                "--maps: the model has no map `{name}` (it has {}, and `normal`)",
                map_names(material)
            );
        }
    }
    if out.is_empty() {
        bail!("--maps: the list is empty");
    }
    Ok(out)
}

/// Writes one map atomically: grey (1 channel), RGB (3) or RGBA (4) PNG of `depth`, or float EXR
/// (RGB, a grey map as R = G = B, or RGBA).
pub(crate) fn write_map(
    path: &Path,
    [w, h]: [u32; 2],
    channels: usize,
    get: &dyn Fn(usize, usize) -> f32,
    format: MapFormat,
    depth: Depth,
) -> Result<()> {
    use image::ImageEncoder;
    let pixels = w as usize * h as usize;
    write_atomic(path, |file| {
        let out = BufWriter::new(file);
        match format {
            MapFormat::Exr => {
                let data: Vec<f32> = (0..pixels)
                    .flat_map(|px| (0..3).map(move |k| get(px, if channels == 1 { 0 } else { k })))
                    .collect();
                image::codecs::openexr::OpenExrEncoder::new(out)
                    .write_image(&bytemuck_f32(&data), w, h, image::ExtendedColorType::Rgb32F)
                    .context("OpenEXR encoding failed")?;
            }
            MapFormat::Png => {
                let color = match (channels, depth) {
                    (1, Depth::Eight) => image::ExtendedColorType::L8,
                    (1, Depth::Sixteen) => image::ExtendedColorType::L16,
                    (4, Depth::Eight) => image::ExtendedColorType::Rgba8,
                    (4, Depth::Sixteen) => image::ExtendedColorType::Rgba16,
                    (_, Depth::Eight) => image::ExtendedColorType::Rgb8,
                    (_, Depth::Sixteen) => image::ExtendedColorType::Rgb16,
                };
                let values = (0..pixels).flat_map(|px| (0..channels).map(move |k| get(px, k)));
                let bytes: Vec<u8> = match depth {
                    Depth::Eight => values
                        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
                        .collect(),
                    Depth::Sixteen => values
                        .flat_map(|v| ((v.clamp(0.0, 1.0) * 65535.0).round() as u16).to_ne_bytes())
                        .collect(),
                };
                image::codecs::png::PngEncoder::new_with_quality(
                    out,
                    image::codecs::png::CompressionType::Fast,
                    image::codecs::png::FilterType::Adaptive,
                )
                .write_image(&bytes, w, h, color)
                .context("PNG encoding failed")?;
            }
        }
        Ok(())
    })
}

/// The native-endian bytes of `f32` values, as the image encoders take them.
fn bytemuck_f32(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_ne_bytes()).collect()
}

/// Renders every output of `material` over `frame` (`outputs` values per pixel) and, with
/// `normal` = (height weights, strength, convention), its normal map (unit vectors), in blocks of
/// 64 rows, advancing `bar`.
pub(crate) fn render_all(
    material: &Material,
    frame: &Frame,
    normal: Option<(&[f32], f32, pistex::NormalConvention)>,
    bar: &Bar,
) -> Result<(Vec<f32>, Vec<[f32; 3]>)> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let n = material.outputs();
    let pixels = w * h;
    let mut values = vec![0.0f32; pixels * n];
    let mut normals = vec![[0.0f32; 3]; if normal.is_some() { pixels } else { 0 }];
    let block = 64usize;
    for (k, rows) in values.chunks_mut(w * n * block).enumerate() {
        let first = (k * block) as u32;
        match normal {
            Some(options) => {
                let end = pixels.min((k + 1) * block * w);
                let normals = &mut normals[k * block * w..end];
                material.render_rows_with_normals(frame, first, rows, options, normals)?;
            }
            None => material.render_rows(frame, first, rows)?,
        }
        bar.set(u64::from(first) + (rows.len() / (w * n)) as u64);
    }
    Ok((values, normals))
}
