//! Shaders of materials (docs/SHADERS.md "Materials"): every map of a material at one point, from
//! the same WGSL as a photo's model ([`SOURCE`]) plus [`MATERIAL_SOURCE`].
//!
//! A material's shader is written for its layout (groups of channels, maps, band coherence): the
//! header declares the sizes, the mixing into the maps' channels, the clamps and the coherence
//! factors as private constants, and the groups' models either baked in or bound as one uniform
//! buffer `groups: array<Model, G>` at group 0, binding 0 ([`Material::shader_words`]). The tiles
//! are bindings 1 and 2 as for a photo's model ([`Material::shader_tile_2d`]).

use std::fmt::Write as _;

use super::{
    Binding, COMPUTE_RESOURCES, Entry, Lang, SOURCE, STRUCTURE_LATTICE_SOURCE, STRUCTURE_STUBS,
    Stage, layout, prelude, refuse_tileable_layers, shader_error, stage_of, translate,
};
use crate::error::Result;
use crate::material::GROUP;
use crate::model::NormalConvention;
use crate::{Material, Texture};

/// The WGSL of a material's evaluation: `material_sample` (every output and its gradient) and
/// `material_normal`, after [`SOURCE`] and a header from [`material_wgsl`].
pub const MATERIAL_SOURCE: &str = include_str!("material.wgsl");

/// The WGSL of a material's structure layer (`material_structure`), written with
/// [`super::STRUCTURE_LATTICE_SOURCE`] before [`MATERIAL_SOURCE`] for a material with a layer.
pub const MATERIAL_STRUCTURE_SOURCE: &str = include_str!("material_structure.wgsl");

/// Colour targets one fragment may write (the limit of WebGPU, Direct3D 11 and most GL drivers;
/// WebGL2 guarantees 4).
pub const MAX_TARGETS: usize = 8;

impl Material {
    /// The groups' models, one [`crate::MODEL_WORDS`] block each: the uniform buffer `groups` of a
    /// bound material shader.
    #[must_use]
    pub fn shader_words(&self) -> Vec<u32> {
        self.groups.iter().flat_map(Texture::shader_words).collect()
    }

    /// [`Self::shader_words`] for a shader whose points are relative to `origin`
    /// ([`crate::ShaderModel::with_origin`]).
    #[must_use]
    pub fn shader_words_at(&self, origin: [f64; 3]) -> Vec<u32> {
        self.groups
            .iter()
            .flat_map(|t| t.shader_words_at(origin))
            .collect()
    }

    /// The 2D tile texture of the material's shader (binding 1), as [`Texture::shader_tile_2d`]:
    /// the groups share it.
    #[must_use]
    pub fn shader_tile_2d(&self) -> (u32, std::borrow::Cow<'_, [f32]>) {
        self.groups[0].shader_tile_2d()
    }

    /// The 3D tile of the material's shader (binding 2; the solid texture is not in material
    /// shaders, but the model's source declares the binding).
    #[must_use]
    pub fn shader_tile_3d(&self) -> &crate::noise::Tile {
        self.groups[0].tile_3d()
    }

    /// The structure layer's detail of the material's shader (binding 5, `material_detail`, a 2D
    /// array texture of rgba32float, docs/SHADERS.md "The structure layer"): per group of three
    /// decorrelated channels (array layer), its mip levels as [`Texture::shader_detail`] gives
    /// them. `None` without a layer.
    #[must_use]
    pub fn shader_detail(&self) -> Option<Vec<Vec<crate::DetailLevel>>> {
        self.groups.iter().map(Texture::shader_detail).collect()
    }

    /// The decorrelated channels (`C`) and the `outputs × C` matrix into the maps' channels: the
    /// material's own, or for a single photo's model its RGB axes.
    fn shader_mix(&self) -> (usize, Vec<f32>) {
        match &self.mix {
            Some(mix) => (self.lanes.len(), mix.to_vec()),
            None => {
                let channels = &self.model.channels;
                let c = channels.len();
                let mut mix = vec![0.0f32; 3 * c];
                for (k, ch) in channels.iter().enumerate() {
                    for (j, &a) in ch.axis.iter().take(3).enumerate() {
                        mix[j * c + k] = a;
                    }
                }
                (c, mix)
            }
        }
    }
}

/// `var<private> name: array<f32, n> = …;` (at least one entry: WGSL has no empty arrays).
fn floats(name: &str, values: &[f32]) -> String {
    let mut v = values.to_vec();
    if v.is_empty() {
        v.push(0.0);
    }
    let mut s = format!(
        "var<private> {name}: array<f32, {n}> = array<f32, {n}>(",
        n = v.len()
    );
    for (k, x) in v.iter().enumerate() {
        if k > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "{x:?}f");
    }
    s.push_str(");\n");
    s
}

/// The header of a material's shader: sizes, mixing, clamps, coherence, normal defaults, `groups`
/// and `model`, the tiles.
fn header(material: &Material, binding: Binding) -> Result<String> {
    let (channels, mix) = material.shader_mix();
    let groups = material.groups.len();
    if material.mix.is_some() && material.lanes.iter().enumerate().any(|(r, &l)| l != r) {
        return Err(shader_error(
            "the material's channels are not in group order",
        ));
    }
    let outputs = material.outputs();
    let coherence = material.coherence.as_deref().map_or(&[][..], Vec::as_slice);
    let (strength, convention) = material.normal_defaults();
    let green = match convention {
        NormalConvention::OpenGl => 1.0f32,
        NormalConvention::DirectX => -1.0,
    };
    let mut s = prelude();
    let _ = write!(
        s,
        "const MATERIAL_GROUPS: u32 = {groups}u;\n\
         const MATERIAL_CHANNELS: u32 = {channels}u;\n\
         const MATERIAL_OUTPUTS: u32 = {outputs}u;\n\
         const MATERIAL_COHERENT_BANDS: u32 = {}u;\n\
         const MATERIAL_NORMAL_STRENGTH: f32 = {strength:?}f;\n\
         const MATERIAL_NORMAL_GREEN: f32 = {green:?}f;\n",
        coherence.len()
    );
    match binding {
        Binding::Bound => {
            let _ = writeln!(
                s,
                "@group(0) @binding(0) var<uniform> groups: array<Model, {groups}>;"
            );
        }
        Binding::Baked => {
            let words = material.shader_words();
            let _ = write!(
                s,
                "var<private> groups: array<Model, {groups}> = array<Model, {groups}>("
            );
            for (g, w) in words.chunks_exact(crate::MODEL_WORDS).enumerate() {
                if g > 0 {
                    s.push_str(", ");
                }
                s.push_str(&layout::constructor("Model", w)?);
            }
            s.push_str(");\n");
        }
    }
    s.push_str("var<private> model: Model;\n");
    s.push_str(&floats("material_mix", &mix));
    s.push_str(&floats("material_lo", &material.lo));
    s.push_str(&floats("material_hi", &material.hi));
    s.push_str(&floats("material_height", &material.height_weights()));
    let factors: Vec<f32> = coherence.iter().flatten().copied().collect();
    s.push_str(&floats("material_coherence", &factors));
    s.push_str("@group(0) @binding(1) var tile_2d: texture_2d<f32>;\n");
    s.push_str("@group(0) @binding(2) var tile_3d: texture_3d<f32>;\n");
    Ok(s)
}

/// What a material's shader without a structure layer has in place of
/// [`MATERIAL_STRUCTURE_SOURCE`]: the layer's share of every channel, none.
const MATERIAL_STRUCTURE_STUB: &str = "
struct MaterialStructure {
    z: array<f32, MATERIAL_LANES>,
    zx: array<f32, MATERIAL_LANES>,
    zy: array<f32, MATERIAL_LANES>,
}
fn material_structure(p: vec2<f32>, footprint: f32) -> MaterialStructure {
    var out: MaterialStructure;
    return out;
}
";

/// The structure layer's part of `material`'s shader: its detail's binding, the lattice and
/// [`MATERIAL_STRUCTURE_SOURCE`], or the stub.
fn structure_part(material: &Material) -> String {
    if material.has_structure() {
        format!(
            "@group(0) @binding(5) var material_detail: texture_2d_array<f32>;\n\
             {STRUCTURE_LATTICE_SOURCE}\n{MATERIAL_STRUCTURE_SOURCE}"
        )
    } else {
        MATERIAL_STRUCTURE_STUB.to_owned()
    }
}

/// A WGSL identifier for each map's colour target: `map_` and the name with every character
/// outside `[A-Za-z0-9_]` as `_`, numbered where two would be equal.
fn target_names(material: &Material) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for (k, m) in material.maps().iter().enumerate() {
        let clean: String = m
            .name
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let mut name = format!("map_{clean}");
        if out.contains(&name) {
            name = format!("{name}_{k}");
        }
        out.push(name);
    }
    out
}

/// The WGSL of `material`'s entry point.
fn entry_source(material: &Material, entry: Entry) -> Result<String> {
    let normal =
        "material_normal(m, material_height, MATERIAL_NORMAL_STRENGTH, MATERIAL_NORMAL_GREEN)";
    Ok(match entry {
        Entry::Function => String::new(),
        Entry::Solid => {
            return Err(shader_error(
                "a material's shader has no solid entry; use the fragment, compute or function entry",
            ));
        }
        Entry::Fragment => fragment_source(material, normal)?,
        Entry::Compute => compute_source(normal),
    })
}

/// The fragment entry of `material`: one colour target per map (grey maps as grey, RGBA as
/// RGBA) and one for `normal` (the WGSL of the height's normal), after a check of their count.
fn fragment_source(material: &Material, normal: &str) -> Result<String> {
    let maps = material.maps();
    if maps.len() + 1 > MAX_TARGETS {
        return Err(shader_error(format!(
            "the fragment entry writes one colour target per map and one for the normal: {} maps need {}, above the {MAX_TARGETS} a fragment may write",
            maps.len(),
            maps.len() + 1
        )));
    }
    let names = target_names(material);
    let mut s = String::from(
        "\n// One colour target per map (grey maps as grey, RGBA as RGBA, alpha 1 otherwise), and\n\
         // the tangent-space normal of the height, stored as (n + 1) / 2.\n\
         struct MaterialTargets {\n",
    );
    for (k, name) in names.iter().enumerate() {
        let _ = writeln!(s, "    @location({k}) {name}: vec4<f32>,");
    }
    let _ = writeln!(s, "    @location({}) normal: vec4<f32>,\n}}", names.len());
    s.push_str(
        "\n@fragment\n\
         fn fragment(@location(0) p: vec2<f32>) -> MaterialTargets {\n\
         \x20   let footprint = max(length(dpdx(p)), length(dpdy(p)));\n\
         \x20   let m = material_sample(p, footprint);\n\
         \x20   var t: MaterialTargets;\n",
    );
    for (k, name) in names.iter().enumerate() {
        let r = material.map_outputs(k);
        let v = |i: usize| format!("m.values[{}u]", r.start + i);
        let value = match r.len() {
            1 => format!("vec4<f32>({0}, {0}, {0}, 1.0)", v(0)),
            2 => format!("vec4<f32>({}, {}, 0.0, 1.0)", v(0), v(1)),
            3 => format!("vec4<f32>({}, {}, {}, 1.0)", v(0), v(1), v(2)),
            _ => format!("vec4<f32>({}, {}, {}, {})", v(0), v(1), v(2), v(3)),
        };
        let _ = writeln!(s, "    t.{name} = {value};");
    }
    let _ = write!(
        s,
        "    t.normal = vec4<f32>(0.5 * {normal} + vec3<f32>(0.5), 1.0);\n    return t;\n}}\n"
    );
    Ok(s)
}

/// The compute entry `render`: the outputs, their gradients and `normal` (the WGSL of the
/// height's normal) of every pixel of a frame.
fn compute_source(normal: &str) -> String {
    format!(
        "{COMPUTE_RESOURCES}
// Per pixel, MATERIAL_TEXELS vec4s: the outputs packed four to a vec4, their d/dx, their d/dy,
// then the unit normal of the height (Material::render_normal_rows with the default strength).
const MATERIAL_QUADS: u32 = (MATERIAL_OUTPUTS + 3u) / 4u;
const MATERIAL_TEXELS: u32 = 3u * MATERIAL_QUADS + 1u;

@compute @workgroup_size(8, 8)
fn render(@builtin(global_invocation_id) id: vec3<u32>) {{
    if (id.x >= frame.size.x || id.y >= frame.size.y) {{
        return;
    }}
    let pixel = vec2<f32>(f32(id.x) + 0.5, f32(id.y + frame.first_row) + 0.5);
    let m = material_sample(frame.origin + pixel / frame.scale, 0.0);
    let base = MATERIAL_TEXELS * (id.y * frame.size.x + id.x);
    for (var j = 0u; j < MATERIAL_OUTPUTS; j++) {{
        pixels[base + j / 4u][j % 4u] = m.values[j];
        pixels[base + MATERIAL_QUADS + j / 4u][j % 4u] = m.dx[j];
        pixels[base + 2u * MATERIAL_QUADS + j / 4u][j % 4u] = m.dy[j];
    }}
    pixels[base + 3u * MATERIAL_QUADS] = vec4<f32>({normal}, 1.0);
}}
"
    )
}

/// The complete WGSL module of `material` with `binding` and `entry`: the fragment entry writes
/// every map to a colour target of its own (and the normal to the last), the compute entry
/// `render` the outputs, their gradients and the normal of every pixel of a frame.
///
/// # Errors
/// [`crate::Error::Shader`] for the solid entry (materials have none in the shader), a fragment
/// entry with more targets than [`MAX_TARGETS`], a layout the shader cannot read (a bug), or a
/// tileable material with a structure layer (its lattice repeats: it renders on the CPU).
pub fn material_wgsl(material: &Material, binding: Binding, entry: Entry) -> Result<String> {
    refuse_tileable_layers(&material.groups, "material")?;
    Ok(format!(
        "{}\n{SOURCE}\n{STRUCTURE_STUBS}\n{}\n{MATERIAL_SOURCE}\n{}",
        header(material, binding)?,
        structure_part(material),
        entry_source(material, entry)?
    ))
}

/// [`super::export`] of a material's shader.
///
/// # Errors
/// As [`material_wgsl`] and [`super::export`].
pub fn export_material(
    material: &Material,
    lang: Lang,
    entry: Entry,
    binding: Binding,
) -> Result<Vec<u8>> {
    let stage: Option<Stage> = stage_of(entry);
    translate(&material_wgsl(material, binding, entry)?, lang, stage)
}

/// Values per pixel in the compute entry's output, in `vec4` texels.
#[cfg(feature = "gpu")]
pub(crate) fn compute_texels(material: &Material) -> usize {
    3 * material.outputs().div_ceil(4) + 1
}

const _: () = assert!(GROUP == 3, "material.wgsl indexes channels as r / 3, r % 3");
