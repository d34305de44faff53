//! What the Rust side reads from the WGSL source itself, through naga: the `Model` struct's layout
//! (to write a baked model's constructor), and the compute entry's resources and workgroup size
//! (to build the GPU pipeline). So the bindings, the workgroup size and the struct layout are
//! written once, in the shader, and [`crate::ShaderModel`] is checked against it by a test.

use std::fmt::Write as _;
use std::sync::OnceLock;

#[cfg(any(feature = "gpu", test))]
use bytemuck::{Pod, Zeroable};
use naga::{ArraySize, Module, ScalarKind, TypeInner, VectorSize};

use super::{Entry, SOURCE, STRUCTURE_STUBS, entry_source, prelude, shader_error, validate};
use crate::error::Result;

/// The frame of the compute entry: the WGSL `FrameParams` struct (binding 3).
#[cfg(any(feature = "gpu", test))]
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub(crate) struct FrameParams {
    /// Exemplar coordinates of the top-left corner.
    pub(crate) origin: [f32; 2],
    /// Output pixels per exemplar pixel.
    pub(crate) scale: f32,
    /// Depth of a slice of the solid texture.
    pub(crate) depth: f32,
    /// Width and rows of this dispatch.
    pub(crate) size: [u32; 2],
    /// 1 for a slice of the solid texture.
    pub(crate) solid: u32,
    /// The frame row of `pixels[0]`.
    pub(crate) first_row: u32,
}

/// The module of the compute entry with a bound model: every struct and resource the shaders
/// declare. Parsed once per process.
fn module() -> Result<&'static Module> {
    static MODULE: OnceLock<std::result::Result<Module, String>> = OnceLock::new();
    MODULE
        .get_or_init(|| {
            let source = format!(
                "{}@group(0) @binding(0) var<uniform> model: Model;\n\
                 @group(0) @binding(1) var tile_2d: texture_2d<f32>;\n\
                 @group(0) @binding(2) var tile_3d: texture_3d<f32>;\n{SOURCE}\n{STRUCTURE_STUBS}\n{}",
                prelude(),
                entry_source(Entry::Compute)
            );
            validate(&source).map(|(m, _)| m).map_err(|e| e.to_string())
        })
        .as_ref()
        .map_err(shader_error)
}

/// The WGSL constructor of the struct `name`, its members read from `words` (laid out as naga lays
/// the struct out): e.g. `Model(vec4<u32>(3u, 9u, 128u, 64u), …)`.
pub(crate) fn constructor(name: &str, words: &[u32]) -> Result<String> {
    let module = module()?;
    let ty = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .map(|(h, _)| h)
        .ok_or_else(|| shader_error(format!("the shader has no struct {name}")))?;
    let mut out = String::new();
    write_value(module, ty, words, 0, &mut out)?;
    Ok(out)
}

/// Appends the constructor of a value of type `ty` at byte `offset` of `words`.
fn write_value(
    module: &Module,
    ty: naga::Handle<naga::Type>,
    words: &[u32],
    offset: u32,
    out: &mut String,
) -> Result<()> {
    let word = |k: u32| {
        words
            .get(((offset / 4) + k) as usize)
            .copied()
            .ok_or_else(|| shader_error("the model's words are shorter than the shader's struct"))
    };
    match &module.types[ty].inner {
        TypeInner::Scalar(s) => write_scalar(s.kind, word(0)?, out),
        TypeInner::Vector { size, scalar } => {
            let n = vector_len(*size);
            let _ = write!(out, "vec{n}<{}>(", scalar_name(scalar.kind));
            for k in 0..n {
                if k > 0 {
                    out.push_str(", ");
                }
                write_scalar(scalar.kind, word(k)?, out);
            }
            out.push(')');
        }
        TypeInner::Array {
            base,
            size: ArraySize::Constant(n),
            stride,
        } => {
            let _ = write!(out, "array<{}, {n}>(", type_name(module, *base)?);
            for k in 0..n.get() {
                if k > 0 {
                    out.push_str(", ");
                }
                write_value(module, *base, words, offset + k * stride, out)?;
            }
            out.push(')');
        }
        TypeInner::Struct { members, .. } => {
            out.push_str(&type_name(module, ty)?);
            out.push('(');
            for (k, m) in members.iter().enumerate() {
                if k > 0 {
                    out.push_str(", ");
                }
                write_value(module, m.ty, words, offset + m.offset, out)?;
            }
            out.push(')');
        }
        other => return Err(shader_error(format!("unexpected member type {other:?}"))),
    }
    Ok(())
}

fn write_scalar(kind: ScalarKind, bits: u32, out: &mut String) {
    let _ = match kind {
        ScalarKind::Float => write!(out, "{:?}f", f32::from_bits(bits)),
        ScalarKind::Sint => write!(out, "{}i", bits as i32),
        _ => write!(out, "{bits}u"),
    };
}

fn scalar_name(kind: ScalarKind) -> &'static str {
    match kind {
        ScalarKind::Float => "f32",
        ScalarKind::Sint => "i32",
        _ => "u32",
    }
}

fn vector_len(size: VectorSize) -> u32 {
    match size {
        VectorSize::Bi => 2,
        VectorSize::Tri => 3,
        VectorSize::Quad => 4,
    }
}

/// The WGSL name of a member type (a struct's name, or `vecN<T>`).
fn type_name(module: &Module, ty: naga::Handle<naga::Type>) -> Result<String> {
    let t = &module.types[ty];
    Ok(match &t.inner {
        TypeInner::Struct { .. } => t
            .name
            .clone()
            .ok_or_else(|| shader_error("unnamed struct"))?,
        TypeInner::Vector { size, scalar } => {
            format!("vec{}<{}>", vector_len(*size), scalar_name(scalar.kind))
        }
        TypeInner::Scalar(s) => scalar_name(s.kind).to_owned(),
        other => return Err(shader_error(format!("unexpected array element {other:?}"))),
    })
}

/// A resource of the compute entry, as the pipeline must bind it.
#[cfg(any(feature = "gpu", test))]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Resource {
    /// A uniform buffer.
    Uniform,
    /// A storage buffer.
    Storage {
        /// Whether the shader only reads it.
        read_only: bool,
    },
    /// A sampled `f32` texture of 2 or 3 dimensions.
    Texture {
        /// 2 or 3.
        dims: u32,
        /// Whether it is read through a filtering sampler (the structure layer's detail); the
        /// noise tiles are r32float, read texel by texel.
        filterable: bool,
        /// Whether it is an array of 2D textures (a material's structure layer, one per group).
        arrayed: bool,
    },
    /// A filtering sampler.
    Sampler,
}

/// The compute entry's resources of group 0: (binding, variable name, kind), in binding order.
#[cfg(any(feature = "gpu", test))]
pub(crate) type Resources = Vec<(u32, String, Resource)>;

/// The compute entry's resources and its workgroup size (of a model without a structure layer).
#[cfg(test)]
pub(crate) fn compute_resources() -> Result<(Resources, [u32; 3])> {
    resources_of(module()?)
}

/// The resources and workgroup size of the compute entry of `module`.
#[cfg(any(feature = "gpu", test))]
pub(crate) fn resources_of(module: &Module) -> Result<(Resources, [u32; 3])> {
    let mut out = Vec::new();
    for (_, var) in module.global_variables.iter() {
        let Some(b) = &var.binding else { continue };
        let resource = match var.space {
            naga::AddressSpace::Uniform => Resource::Uniform,
            naga::AddressSpace::Storage { access } => Resource::Storage {
                read_only: !access.contains(naga::StorageAccess::STORE),
            },
            naga::AddressSpace::Handle => match module.types[var.ty].inner {
                TypeInner::Image { dim, arrayed, .. } => Resource::Texture {
                    dims: if dim == naga::ImageDimension::D3 {
                        3
                    } else {
                        2
                    },
                    filterable: var.name.as_deref() == Some("detail"),
                    arrayed,
                },
                TypeInner::Sampler { comparison: false } => Resource::Sampler,
                _ => return Err(shader_error("unexpected handle resource")),
            },
            _ => continue,
        };
        if b.group != 0 {
            return Err(shader_error("resources must be in group 0"));
        }
        out.push((b.binding, var.name.clone().unwrap_or_default(), resource));
    }
    out.sort_by_key(|(b, ..)| *b);
    let workgroup = module
        .entry_points
        .iter()
        .find(|e| e.stage == naga::ShaderStage::Compute)
        .map(|e| e.workgroup_size)
        .ok_or_else(|| shader_error("the compute module has no compute entry"))?;
    Ok((out, workgroup))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ShaderChannel, ShaderModel, ShaderStructure};
    use std::mem::offset_of;

    /// The members of the WGSL struct `name`: (member name, offset), and its size.
    fn wgsl_struct(name: &str) -> (Vec<(String, u32)>, u32) {
        let module = module().expect("the shader parses");
        let (_, t) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no struct {name}"));
        match &t.inner {
            TypeInner::Struct { members, span } => (
                members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect(),
                *span,
            ),
            other => panic!("{name} is {other:?}"),
        }
    }

    fn check(name: &str, rust: &[(&str, usize)], size: usize) {
        let (members, span) = wgsl_struct(name);
        assert_eq!(span as usize, size, "size of {name}");
        let names: Vec<&str> = members.iter().map(|(n, _)| n.as_str()).collect();
        let rust_names: Vec<&str> = rust.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, rust_names, "members of {name}");
        for ((n, wgsl), (_, r)) in members.iter().zip(rust) {
            assert_eq!(*wgsl as usize, *r, "offset of {name}.{n}");
        }
    }

    #[test]
    fn rust_structs_have_the_shader_layout() {
        check(
            "Model",
            &[
                ("info", offset_of!(ShaderModel, info)),
                ("flags", offset_of!(ShaderModel, flags)),
                ("solid_phase", offset_of!(ShaderModel, solid_phase)),
                ("rgb_min", offset_of!(ShaderModel, rgb_min)),
                ("rgb_max", offset_of!(ShaderModel, rgb_max)),
                ("channels", offset_of!(ShaderModel, channels)),
                ("origin", offset_of!(ShaderModel, origin)),
                ("origin_lattice", offset_of!(ShaderModel, origin_lattice)),
                ("origin_3d", offset_of!(ShaderModel, origin_3d)),
                ("origin_3d_tile", offset_of!(ShaderModel, origin_3d_tile)),
                (
                    "origin_3d_lattice",
                    offset_of!(ShaderModel, origin_3d_lattice),
                ),
                ("structure", offset_of!(ShaderModel, structure)),
            ],
            size_of::<ShaderModel>(),
        );
        check(
            "Structure",
            &[
                ("info", offset_of!(ShaderStructure, info)),
                ("size", offset_of!(ShaderStructure, size)),
                ("lattice", offset_of!(ShaderStructure, lattice)),
                ("edge", offset_of!(ShaderStructure, edge)),
                ("centre", offset_of!(ShaderStructure, centre)),
                ("origin", offset_of!(ShaderStructure, origin)),
                ("origin_ids", offset_of!(ShaderStructure, origin_ids)),
                ("lod", offset_of!(ShaderStructure, lod)),
                ("edge_f64", offset_of!(ShaderStructure, edge_f64)),
            ],
            size_of::<ShaderStructure>(),
        );
        check(
            "Channel",
            &[
                ("axis", offset_of!(ShaderChannel, axis)),
                ("curve", offset_of!(ShaderChannel, curve)),
                ("tails", offset_of!(ShaderChannel, tails)),
                ("kind", offset_of!(ShaderChannel, kind)),
                ("range", offset_of!(ShaderChannel, range)),
                ("gains", offset_of!(ShaderChannel, gains)),
                ("gains_3d", offset_of!(ShaderChannel, gains_3d)),
                ("offsets", offset_of!(ShaderChannel, offsets)),
                ("offsets_3d", offset_of!(ShaderChannel, offsets_3d)),
                ("cubics", offset_of!(ShaderChannel, cubics)),
            ],
            size_of::<ShaderChannel>(),
        );
        check(
            "FrameParams",
            &[
                ("origin", offset_of!(FrameParams, origin)),
                ("scale", offset_of!(FrameParams, scale)),
                ("depth", offset_of!(FrameParams, depth)),
                ("size", offset_of!(FrameParams, size)),
                ("solid", offset_of!(FrameParams, solid)),
                ("first_row", offset_of!(FrameParams, first_row)),
            ],
            size_of::<FrameParams>(),
        );
    }

    #[test]
    fn prelude_constants_are_the_rust_ones() {
        // The constants as naga evaluated them from the prelude's text.
        let module = module().expect("the shader parses");
        let value = |name: &str| -> f64 {
            let (_, c) = module
                .constants
                .iter()
                .find(|(_, c)| c.name.as_deref() == Some(name))
                .unwrap_or_else(|| panic!("no constant {name}"));
            match module.global_expressions[c.init] {
                naga::Expression::Literal(naga::Literal::F32(v)) => f64::from(v),
                naga::Expression::Literal(naga::Literal::U32(v)) => f64::from(v),
                ref e => panic!("{name} = {e:?}"),
            }
        };
        assert_eq!(
            value("SAMPLE_PHASE"),
            f64::from(crate::noise::SAMPLE_PHASE),
            "phase"
        );
        assert_eq!(
            value("BLEND_CELL"),
            f64::from(BLEND_CELL_RUST),
            "blend cell"
        );
        assert_eq!(
            value("INV_SQRT3"),
            f64::from(crate::noise::INV_SQRT3),
            "1/√3"
        );
        assert_eq!(
            value("EXACT_LIMIT"),
            f64::from(crate::noise::EXACT_LIMIT),
            "limit"
        );
        assert_eq!(
            value("MAX_BANDS") as usize,
            crate::SHADER_MAX_BANDS,
            "bands"
        );
        assert_eq!(
            value("MAX_INTERVALS") as usize,
            crate::SHADER_MAX_INTERVALS,
            "intervals"
        );
    }

    const BLEND_CELL_RUST: f32 = crate::noise::BLEND_CELL;

    #[test]
    fn compute_resources_are_read_from_the_shader() {
        let (resources, workgroup) = compute_resources().expect("resources");
        let kinds: Vec<(u32, &str, Resource)> = resources
            .iter()
            .map(|(b, n, r)| (*b, n.as_str(), *r))
            .collect();
        assert_eq!(
            kinds,
            vec![
                (0, "model", Resource::Uniform),
                (
                    1,
                    "tile_2d",
                    Resource::Texture {
                        dims: 2,
                        filterable: false,
                        arrayed: false
                    }
                ),
                (
                    2,
                    "tile_3d",
                    Resource::Texture {
                        dims: 3,
                        filterable: false,
                        arrayed: false
                    }
                ),
                (3, "frame", Resource::Uniform),
                (4, "pixels", Resource::Storage { read_only: false }),
            ],
            "bindings"
        );
        assert_eq!(workgroup, [8, 8, 1], "workgroup size");
    }
}
