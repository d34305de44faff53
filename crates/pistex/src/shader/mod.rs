//! Shaders: one WGSL source ([`SOURCE`]) that evaluates a model, exported through naga to every
//! shading language (docs/SHADERS.md).
//!
//! A shader module is the source plus a header that says where the model comes from
//! ([`Binding`]) and an entry point ([`Entry`]). Its resources:
//!
//! | group 0 | what |
//! |---|---|
//! | binding 0 | `model: Model` (uniform buffer of [`Texture::shader_words`]; absent when baked) |
//! | binding 1 | `tile_2d: texture_2d<f32>` (r32float, [`Tile::data`] row by row) |
//! | binding 2 | `tile_3d: texture_3d<f32>` (r32float) |
//! | binding 3 | `frame: FrameParams` (compute entry only) |
//! | binding 4 | `pixels: array<vec4<f32>>` (compute entry only, storage, RGBA row-major) |
//!
//! [`Tile::data`]: crate::noise::Tile::data

use std::fmt::Write as _;

use crate::Texture;
use crate::error::{Error, Result};

/// The WGSL source of the evaluation functions (no bindings, no entry point).
pub const SOURCE: &str = include_str!("pistex.wgsl");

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
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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

/// The header that declares `model` and the tiles.
fn header(texture: &Texture, binding: Binding) -> String {
    let mut s = String::new();
    match binding {
        Binding::Bound => s.push_str("@group(0) @binding(0) var<uniform> model: Model;\n"),
        Binding::Baked => {
            s.push_str("var<private> model: Model = ");
            s.push_str(&baked_model(&texture.shader_words()));
            s.push_str(";\n");
        }
    }
    s.push_str("@group(0) @binding(1) var tile_2d: texture_2d<f32>;\n");
    s.push_str("@group(0) @binding(2) var tile_3d: texture_3d<f32>;\n");
    s
}

/// The `Model(...)` constructor of a model's words.
fn baked_model(words: &[u32]) -> String {
    let vec4u = |w: &[u32]| format!("vec4<u32>({}u, {}u, {}u, {}u)", w[0], w[1], w[2], w[3]);
    let vec4f = |w: &[u32]| {
        let f = |i: usize| format!("{:?}f", f32::from_bits(w[i]));
        format!("vec4<f32>({}, {}, {}, {})", f(0), f(1), f(2), f(3))
    };
    let array = |kind: &str, n: usize, w: &[u32], each: &dyn Fn(&[u32]) -> String| {
        let items: Vec<String> = w.chunks(4).take(n).map(each).collect();
        format!("array<{kind}, {n}>({})", items.join(", "))
    };
    let mut s = format!(
        "Model({}, {}, array<Channel, 3>(",
        vec4u(&words[0..4]),
        vec4u(&words[4..8])
    );
    let per = (words.len() - 8) / 3;
    for c in 0..3 {
        let w = &words[8 + c * per..8 + (c + 1) * per];
        let mut at = 0;
        let mut take = |n: usize| {
            let part = &w[at..at + 4 * n];
            at += 4 * n;
            part
        };
        let axis = vec4f(take(1));
        let curve = vec4f(take(1));
        let tails = vec4f(take(1));
        let kind = vec4u(take(1));
        let gains = array("vec4<f32>", 4, take(4), &vec4f);
        let gains_3d = array("vec4<f32>", 4, take(4), &vec4f);
        let offsets = array("vec4<u32>", 16, take(16), &vec4u);
        let offsets_3d = array("vec4<u32>", 16, take(16), &vec4u);
        let cubics = array("vec4<f32>", 63, take(63), &vec4f);
        if c > 0 {
            s.push_str(", ");
        }
        let _ = write!(
            s,
            "Channel({axis}, {curve}, {tails}, {kind}, {gains}, {gains_3d}, {offsets}, {offsets_3d}, {cubics})"
        );
    }
    s.push_str("))");
    s
}

/// The WGSL of an entry point.
fn entry_source(entry: Entry) -> &'static str {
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
"
        }
    }
}

/// The complete WGSL module for `texture` with `binding` and `entry`.
#[must_use]
pub fn wgsl(texture: &Texture, binding: Binding, entry: Entry) -> String {
    format!(
        "{}\n{SOURCE}\n{}",
        header(texture, binding),
        entry_source(entry)
    )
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
    let source = wgsl(texture, binding, entry);
    let (module, info) = validate(&source)?;
    let stage_name = match entry {
        Entry::Fragment => Some((naga::ShaderStage::Fragment, "fragment")),
        Entry::Solid => Some((naga::ShaderStage::Fragment, "fragment_solid")),
        Entry::Compute => Some((naga::ShaderStage::Compute, "render")),
        Entry::Function => None,
    };
    let needs_entry = |lang: &str| {
        stage_name.ok_or_else(|| {
            shader_error(format!(
                "{lang} needs an entry point; use --entry fragment or compute"
            ))
        })
    };
    match lang {
        Lang::Wgsl => naga::back::wgsl::write_string(
            &module,
            &info,
            naga::back::wgsl::WriterFlags::EXPLICIT_TYPES,
        )
        .map(String::into_bytes)
        .map_err(shader_error),
        Lang::Glsl | Lang::GlslEs => {
            let (stage, name) = needs_entry("GLSL")?;
            let version = if lang == Lang::Glsl {
                naga::back::glsl::Version::Desktop(450)
            } else {
                if stage == naga::ShaderStage::Compute {
                    return Err(shader_error(
                        "GLSL ES 3.00 has no compute shaders; use --entry fragment",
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
                &module,
                &info,
                &options,
                &pipeline,
                naga::proc::BoundsCheckPolicies::default(),
            )
            .and_then(|mut w| w.write().map(|_| ()))
            .map_err(shader_error)?;
            Ok(out.into_bytes())
        }
        Lang::Hlsl => {
            let options = naga::back::hlsl::Options {
                shader_model: naga::back::hlsl::ShaderModel::V5_1,
                ..Default::default()
            };
            let pipeline = naga::back::hlsl::PipelineOptions {
                entry_point: stage_name.map(|(s, n)| (s, n.to_owned())),
            };
            let mut out = String::new();
            naga::back::hlsl::Writer::new(&mut out, &options, &pipeline)
                .write(&module, &info, None)
                .map_err(shader_error)?;
            Ok(out.into_bytes())
        }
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
        Lang::Spv => {
            let (stage, name) = needs_entry("SPIR-V")?;
            let pipeline = naga::back::spv::PipelineOptions {
                shader_stage: stage,
                entry_point: name.to_owned(),
            };
            naga::back::spv::write_vec(
                &module,
                &info,
                &naga::back::spv::Options::default(),
                Some(&pipeline),
            )
            .map(|words| words.iter().flat_map(|w| w.to_le_bytes()).collect())
            .map_err(shader_error)
        }
    }
}
