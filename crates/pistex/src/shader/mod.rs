//! Shaders: one WGSL source ([`SOURCE`]) that evaluates a model, exported through naga to every
//! shading language (docs/SHADERS.md).
//!
//! A shader module is the source plus a header that says where the model comes from
//! ([`Binding`]) and an entry point ([`Entry`]). Its resources:
//!
//! | group 0 | what |
//! |---|---|
//! | binding 0 | `model: Model` (uniform buffer of [`Texture::shader_words`]; absent when baked) |
//! | binding 1 | `tile_2d: texture_2d<f32>` (r32float, [`Texture::shader_tile_2d`]: the tile row by row, or a directional model's band tiles stacked) |
//! | binding 2 | `tile_3d: texture_3d<f32>` (r32float) |
//! | binding 3 | `frame: FrameParams` (compute entry only) |
//! | binding 4 | `pixels: array<vec4<f32>>` (compute entry only, storage, RGBA row-major) |
//!

mod layout;
mod material;

#[cfg(feature = "gpu")]
pub(crate) use material::compute_texels;
pub use material::{
    MATERIAL_SOURCE, MATERIAL_STRUCTURE_SOURCE, MAX_TARGETS, export_material, material_wgsl,
};

use crate::error::{Error, Result};
use crate::noise::{BLEND_CELL, EXACT_LIMIT, INV_SQRT3, SAMPLE_PHASE};
use crate::{SHADER_MAX_BANDS, SHADER_MAX_INTERVALS, Texture};

#[cfg(feature = "gpu")]
pub(crate) use layout::{FrameParams, Resource, resources_of};

/// The WGSL source of the evaluation functions (no constants, bindings or entry point: see
/// [`prelude`] and [`wgsl`]).
pub const SOURCE: &str = include_str!("pistex.wgsl");

/// The WGSL source of the structure layer (docs/METHOD.md §21), written after [`SOURCE`] and
/// [`STRUCTURE_LATTICE_SOURCE`] for a texture with a layer: the functions `structure` and
/// `structure_gradient`, which read the detail texture `detail` (group 0, binding 5) through
/// `detail_sampler` (binding 6).
pub const STRUCTURE_SOURCE: &str = include_str!("structure.wgsl");

/// The WGSL source of the structure layer's placement (lattice, hash, flips, blend weights), written
/// before [`STRUCTURE_SOURCE`] (and a structured material's shader).
pub const STRUCTURE_LATTICE_SOURCE: &str = include_str!("structure_lattice.wgsl");

/// What a shader of a model without a structure layer has in place of [`STRUCTURE_SOURCE`].
const STRUCTURE_STUBS: &str = "
fn structure(p: vec2<f32>, footprint: f32) -> vec3<f32> {
    return vec3<f32>(0.0);
}
fn structure_gradient(p: vec2<f32>) -> Gradient {
    return Gradient(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
}
";

/// The bindings of the structure layer's detail texture and its sampler.
const STRUCTURE_BINDINGS: &str = "@group(0) @binding(5) var detail: texture_2d<f32>;
     @group(0) @binding(6) var detail_sampler: sampler;
";

/// The structure layer's source for `texture` (with its bindings), or the stubs.
fn structure_part(texture: &Texture) -> String {
    if texture.has_structure() {
        format!("{STRUCTURE_BINDINGS}{STRUCTURE_LATTICE_SOURCE}\n{STRUCTURE_SOURCE}")
    } else {
        STRUCTURE_STUBS.to_owned()
    }
}

/// Where the model's numbers come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binding {
    /// Baked into the shader as a private variable: the shader needs only the tiles.
    Baked,
    /// A uniform buffer at group 0, binding 0 (upload [`Texture::shader_words`]): one shader for
    /// every model.
    Bound,
}

/// The entry point of a shader module.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Entry {
    /// `@fragment fn fragment(@location(0) p: vec2<f32>)`: the texture at `p` (exemplar pixels),
    /// anti-aliased by the pixel footprint from screen-space derivatives.
    Fragment,
    /// `@fragment fn fragment_solid(@location(0) p: vec3<f32>, @location(1) shade: f32)`: the solid
    /// texture at `p` (exemplar pixels) times `shade`, for surfaces carved out of it (a slice with
    /// `shade` = 1, a lit object).
    Solid,
    /// `@compute @workgroup_size(8, 8) fn render`: one pixel per invocation into `pixels`, as
    /// `pistex render` lays out a frame.
    Compute,
    /// No entry point: the functions `eval`, `eval_filtered`, `eval_3d` to call from your own.
    Function,
}

/// Shading languages naga writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Lang {
    /// WGSL (wgpu, Bevy, WebGPU).
    Wgsl,
    /// GLSL 4.50 core (OpenGL, Vulkan GLSL tooling, Godot's GLSL-like shaders).
    Glsl,
    /// GLSL ES 3.00 (WebGL2, OpenGL ES 3).
    GlslEs,
    /// HLSL shader model 5.1 (Direct3D, Unity).
    Hlsl,
    /// Metal Shading Language 2.1.
    Msl,
    /// SPIR-V binary (Vulkan).
    Spv,
}

/// The constants the source uses, written from the Rust constants of the same meaning, so that
/// the shader cannot drift from the CPU: the layout's array sizes, the sampling phase, the blending
/// lattice, the coordinate beyond which cells are reduced modulo the tile, and the structure
/// layer's smallest weight and mip-level bias.
#[must_use]
pub fn prelude() -> String {
    format!(
        "const MAX_BANDS: u32 = {}u;\n\
         const MAX_INTERVALS: u32 = {}u;\n\
         const SAMPLE_PHASE: f32 = {:?};\n\
         const BLEND_CELL: f32 = {:?};\n\
         const INV_SQRT3: f32 = {:?};\n\
         const EXACT_LIMIT: f32 = {:?};\n\
         const STRUCTURE_MIN_WEIGHT: f32 = {:?};\n\
         const STRUCTURE_LOD_BIAS: f32 = {:?};\n",
        SHADER_MAX_BANDS,
        SHADER_MAX_INTERVALS,
        SAMPLE_PHASE,
        BLEND_CELL,
        INV_SQRT3,
        EXACT_LIMIT,
        crate::structure::MIN_WEIGHT,
        crate::structure::LOD_BIAS,
    )
}

/// The header that declares `model` and the tiles.
fn header(texture: &Texture, binding: Binding) -> Result<String> {
    let mut s = prelude();
    match binding {
        Binding::Bound => s.push_str("@group(0) @binding(0) var<uniform> model: Model;\n"),
        Binding::Baked => {
            s.push_str("var<private> model: Model = ");
            s.push_str(&layout::constructor(
                "Model",
                bytemuck::cast_slice(&[texture.shader_model()]),
            )?);
            s.push_str(";\n");
        }
    }
    s.push_str("@group(0) @binding(1) var tile_2d: texture_2d<f32>;\n");
    s.push_str("@group(0) @binding(2) var tile_3d: texture_3d<f32>;\n");
    Ok(s)
}

impl Lang {
    /// Every language, in the order of [`Self::NAMES`].
    pub const ALL: [Self; 6] = [
        Self::Wgsl,
        Self::Glsl,
        Self::GlslEs,
        Self::Hlsl,
        Self::Msl,
        Self::Spv,
    ];
    /// The names [`FromStr`](std::str::FromStr) reads and [`Self::name`] writes.
    pub const NAMES: [&'static str; 6] = ["wgsl", "glsl", "glsl-es", "hlsl", "msl", "spv"];

    /// The language's name, as `pistex shader --lang` spells it.
    #[must_use]
    pub fn name(self) -> &'static str {
        Self::NAMES[Self::ALL.iter().position(|&l| l == self).unwrap_or(0)]
    }
}

impl Entry {
    /// Every entry, in the order of [`Self::NAMES`].
    pub const ALL: [Self; 4] = [Self::Fragment, Self::Solid, Self::Compute, Self::Function];
    /// The names [`FromStr`](std::str::FromStr) reads and [`Self::name`] writes.
    pub const NAMES: [&'static str; 4] = ["fragment", "solid", "compute", "function"];

    /// The entry's name, as `pistex shader --entry` spells it.
    #[must_use]
    pub fn name(self) -> &'static str {
        Self::NAMES[Self::ALL.iter().position(|&e| e == self).unwrap_or(0)]
    }
}

/// Finds `s` among `names` (the `NAMES` of `all`).
fn parse_name<T: Copy>(s: &str, all: &[T], names: &[&str], what: &str) -> Result<T> {
    names
        .iter()
        .position(|n| *n == s)
        .map(|i| all[i])
        .ok_or_else(|| shader_error(format!("unknown {what} {s:?}; one of {}", names.join(", "))))
}

impl std::str::FromStr for Lang {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        parse_name(s, &Self::ALL, &Self::NAMES, "shading language")
    }
}

impl std::str::FromStr for Entry {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        parse_name(s, &Self::ALL, &Self::NAMES, "shader entry")
    }
}

impl std::fmt::Display for Lang {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::fmt::Display for Entry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The compute entries' frame (binding 3, the Rust `FrameParams`) and output (binding 4).
const COMPUTE_RESOURCES: &str = "
struct FrameParams {
    // Exemplar coordinates of the top-left corner, output pixels per exemplar pixel, depth.
    origin: vec2<f32>,
    scale: f32,
    depth: f32,
    // Width and height, 1 for a slice of the solid texture, the frame row of pixels[0].
    size: vec2<u32>,
    solid: u32,
    first_row: u32,
}
@group(0) @binding(3) var<uniform> frame: FrameParams;
@group(0) @binding(4) var<storage, read_write> pixels: array<vec4<f32>>;
";

/// The WGSL of an entry point (the compute entry after [`COMPUTE_RESOURCES`]).
fn entry_source(entry: Entry) -> String {
    let code = entry_code(entry);
    if entry == Entry::Compute {
        format!("{COMPUTE_RESOURCES}{code}")
    } else {
        code.to_owned()
    }
}

/// The entry point's own code.
fn entry_code(entry: Entry) -> &'static str {
    match entry {
        Entry::Function => "",
        Entry::Fragment => {
            "
@fragment
fn fragment(@location(0) p: vec2<f32>) -> @location(0) vec4<f32> {
    let footprint = max(length(dpdx(p)), length(dpdy(p)));
    return vec4<f32>(eval_filtered(p, footprint), 1.0);
}
"
        }
        Entry::Solid => {
            "
@fragment
fn fragment_solid(@location(0) p: vec3<f32>, @location(1) shade: f32) -> @location(0) vec4<f32> {
    return vec4<f32>(eval_3d(p) * shade, 1.0);
}
"
        }
        Entry::Compute => {
            "
@compute @workgroup_size(8, 8)
fn render(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= frame.size.x || id.y >= frame.size.y) {
        return;
    }
    let pixel = vec2<f32>(f32(id.x) + 0.5, f32(id.y + frame.first_row) + 0.5);
    let p = frame.origin + pixel / frame.scale;
    var rgb: vec3<f32>;
    if (frame.solid == 1u) {
        rgb = eval_3d(vec3<f32>(p, frame.depth));
    } else {
        rgb = eval(p);
    }
    pixels[id.y * frame.size.x + id.x] = vec4<f32>(rgb, 1.0);
}

// The colour and its analytic gradient per pixel (2D): three vec4s each, value, d/dx, d/dy.
@compute @workgroup_size(8, 8)
fn render_gradient(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= frame.size.x || id.y >= frame.size.y) {
        return;
    }
    let pixel = vec2<f32>(f32(id.x) + 0.5, f32(id.y + frame.first_row) + 0.5);
    let g = eval_with_gradient(frame.origin + pixel / frame.scale);
    let i = 3u * (id.y * frame.size.x + id.x);
    pixels[i] = vec4<f32>(g.value, 1.0);
    pixels[i + 1u] = vec4<f32>(g.dx, 0.0);
    pixels[i + 2u] = vec4<f32>(g.dy, 0.0);
}
"
        }
    }
}

/// The complete WGSL module for `texture` with `binding` and `entry`.
///
/// # Errors
/// [`Error::Shader`] if the shader's own `Model` struct cannot be read (a bug, caught by the
/// layout test), or for a tileable texture with a structure layer (its periodic lattice renders on
/// the CPU).
pub fn wgsl(texture: &Texture, binding: Binding, entry: Entry) -> Result<String> {
    refuse_tileable_layers([texture], "texture")?;
    Ok(format!(
        "{}\n{SOURCE}\n{}\n{}",
        header(texture, binding)?,
        structure_part(texture),
        entry_source(entry)
    ))
}

/// Refuses a structure layer on a periodic lattice among `textures` (a tileable `what`'s): it
/// renders on the CPU, whose lattice repeats with the period.
fn refuse_tileable_layers<'a>(
    textures: impl IntoIterator<Item = &'a Texture>,
    what: &str,
) -> Result<()> {
    if textures
        .into_iter()
        .any(|t| t.structure().is_some_and(|(_, l)| l.is_periodic()))
    {
        return Err(shader_error(format!(
            "a tileable {what} with a structure layer renders on the CPU (its lattice repeats)"
        )));
    }
    Ok(())
}

fn shader_error(what: impl std::fmt::Display) -> Error {
    Error::Shader(what.to_string())
}

/// Parses and validates a WGSL module with naga.
///
/// # Errors
/// [`Error::Shader`] with naga's message.
pub fn validate(source: &str) -> Result<(naga::Module, naga::valid::ModuleInfo)> {
    let module =
        naga::front::wgsl::parse_str(source).map_err(|e| shader_error(e.emit_to_string(source)))?;
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .map_err(|e| shader_error(e.emit_to_string(source)))?;
    Ok((module, info))
}

/// The shader for `texture` in `lang`: text, or SPIR-V words as little-endian bytes.
///
/// # Errors
/// [`Error::Shader`] when naga rejects the module, or for an entry the language cannot have
/// (GLSL and SPIR-V need an entry point; GLSL ES 3.00 has no compute shaders).
pub fn export(texture: &Texture, lang: Lang, entry: Entry, binding: Binding) -> Result<Vec<u8>> {
    translate(&wgsl(texture, binding, entry)?, lang, stage_of(entry))
}

/// The WGSL module `source` in `lang`, with the entry point `stage` (none: functions only).
fn translate(source: &str, lang: Lang, stage: Option<Stage>) -> Result<Vec<u8>> {
    let (module, info) = validate(source)?;
    match lang {
        Lang::Wgsl => naga::back::wgsl::write_string(
            &module,
            &info,
            naga::back::wgsl::WriterFlags::EXPLICIT_TYPES,
        )
        .map(String::into_bytes)
        .map_err(shader_error),
        Lang::Glsl | Lang::GlslEs => glsl(&module, &info, lang, needs_entry(stage, lang)?),
        Lang::Hlsl => hlsl(&module, &info, stage),
        Lang::Msl => {
            let options = naga::back::msl::Options {
                lang_version: (2, 1),
                ..Default::default()
            };
            naga::back::msl::write_string(
                &module,
                &info,
                &options,
                &naga::back::msl::PipelineOptions::default(),
            )
            .map(|(s, _)| s.into_bytes())
            .map_err(shader_error)
        }
        Lang::Spv => spirv(&module, &info, needs_entry(stage, lang)?),
    }
}

/// A shader stage and its entry point's name.
type Stage = (naga::ShaderStage, &'static str);

/// The stage of `entry` (none for the functions alone).
fn stage_of(entry: Entry) -> Option<Stage> {
    match entry {
        Entry::Fragment => Some((naga::ShaderStage::Fragment, "fragment")),
        Entry::Solid => Some((naga::ShaderStage::Fragment, "fragment_solid")),
        Entry::Compute => Some((naga::ShaderStage::Compute, "render")),
        Entry::Function => None,
    }
}

fn needs_entry(stage: Option<Stage>, lang: Lang) -> Result<Stage> {
    stage.ok_or_else(|| {
        shader_error(format!(
            "{lang} needs an entry point: the fragment, solid or compute entry"
        ))
    })
}

fn glsl(
    module: &naga::Module,
    info: &naga::valid::ModuleInfo,
    lang: Lang,
    (stage, name): Stage,
) -> Result<Vec<u8>> {
    let version = if lang == Lang::Glsl {
        naga::back::glsl::Version::Desktop(450)
    } else {
        if stage == naga::ShaderStage::Compute {
            return Err(shader_error(
                "GLSL ES 3.00 has no compute shaders; use the fragment or solid entry",
            ));
        }
        naga::back::glsl::Version::Embedded {
            version: 300,
            is_webgl: true,
        }
    };
    let options = naga::back::glsl::Options {
        version,
        ..Default::default()
    };
    let pipeline = naga::back::glsl::PipelineOptions {
        shader_stage: stage,
        entry_point: name.to_owned(),
        multiview: None,
    };
    let mut out = String::new();
    naga::back::glsl::Writer::new(
        &mut out,
        module,
        info,
        &options,
        &pipeline,
        naga::proc::BoundsCheckPolicies::default(),
    )
    .and_then(|mut w| w.write().map(|_| ()))
    .map_err(shader_error)?;
    Ok(out.into_bytes())
}

fn hlsl(
    module: &naga::Module,
    info: &naga::valid::ModuleInfo,
    stage: Option<Stage>,
) -> Result<Vec<u8>> {
    let options = naga::back::hlsl::Options {
        shader_model: naga::back::hlsl::ShaderModel::V5_1,
        ..Default::default()
    };
    let pipeline = naga::back::hlsl::PipelineOptions {
        entry_point: stage.map(|(s, n)| (s, n.to_owned())),
    };
    let mut out = String::new();
    naga::back::hlsl::Writer::new(&mut out, &options, &pipeline)
        .write(module, info, None)
        .map_err(shader_error)?;
    Ok(out.into_bytes())
}

fn spirv(
    module: &naga::Module,
    info: &naga::valid::ModuleInfo,
    (stage, name): Stage,
) -> Result<Vec<u8>> {
    let pipeline = naga::back::spv::PipelineOptions {
        shader_stage: stage,
        entry_point: name.to_owned(),
    };
    naga::back::spv::write_vec(
        module,
        info,
        &naga::back::spv::Options::default(),
        Some(&pipeline),
    )
    .map(|words| words.iter().flat_map(|w| w.to_le_bytes()).collect())
    .map_err(shader_error)
}
