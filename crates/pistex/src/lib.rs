//! # pistex: procedural isotropic stochastic textures by example
//!
//! pistex turns a photograph of an isotropic stochastic texture (sand, gravel, rock, soil, grass…)
//! into a *procedural* texture: a few dozen numbers that can be evaluated at any point, at any
//! resolution, with no seams or size limit, on the CPU or in a GPU shader. It implements Lagae,
//! Vangorp, Lenaerts & Dutré, *Procedural Isotropic Stochastic Textures by Example* (Computers &
//! Graphics 2010), built on Cook & DeRose's *Wavelet Noise* (SIGGRAPH 2005).
//!
//! ```
//! use pistex::{AnalysisParams, Example, Frame};
//! # fn main() -> pistex::Result<()> {
//! // A 64×64 example (normally a photo: `pistex::analyze_path("gravel.png", &params)`).
//! let pixels: Vec<[f32; 3]> = (0..64 * 64)
//!     .map(|i| {
//!         let v = ((i * 7919) % 101) as f32 / 101.0;
//!         [v, 0.8 * v, 0.5]
//!     })
//!     .collect();
//! let example = Example::from_rgb(64, 64, pixels)?;
//! let params = AnalysisParams::default().with_seed(7);
//! let texture = pistex::analyze_with(&example, &params)?;
//!
//! let rgb: [f32; 3] = texture.eval([12.5, -3.25]);          // any finite coordinates
//! let solid: [f32; 3] = texture.eval_3d([0.1, 0.2, 0.3]);   // solid texture
//! let image = texture.render(&Frame::new(128, 128))?;       // raster, in parallel
//! let json = texture.to_json();                             // the model file
//! assert_eq!(pistex::Texture::from_json(&json)?.eval([3.0, 4.0]), texture.eval([3.0, 4.0]));
//! # let _ = (rgb, solid, image);
//! # Ok(())
//! # }
//! ```
//!
//! ## Feature flags
//! - `image` (default): [`Example::from_image`], [`Example::open`], [`Example::decode`] and
//!   [`analyze_path`], through the `image` crate (re-exported as [`image`]).
//! - `rayon` (default): [`Texture::render`] runs rows in parallel. Output is identical either way.
//! - `shader`: [`shader`], the WGSL source and its exports to GLSL, GLSL ES, HLSL, MSL and SPIR-V
//!   through naga (re-exported as [`naga`]).
//! - `gpu` (implies `shader`): [`gpu`], a renderer on wgpu (Vulkan, Metal, DX12, GL).
//!
//! ## Conventions
//! - Coordinates are in exemplar pixels: x right, y down; pixel `(i, j)` covers
//!   `[i, i+1) × [j, j+1)`, its centre is `(i + 0.5, j + 0.5)`.
//! - Colour values are the example's own stored values scaled to `[0, 1]` (sRGB-encoded for
//!   ordinary photos); no colour-space conversion happens anywhere.
//! - The seed fixes the noise tile and band offsets through a generator defined in
//!   [`noise::SplitMix64`]: the same model evaluates to the same values on every platform.
//! - Analysis sums in `f64`; the model and evaluation are `f32`, like the shaders.
//!
//! ## Modules, in pipeline order
//! [`noise`] (tiles and bands) → [`measure`] (spectra, leakage, fits, quality statistics) →
//! [`Texture`] (evaluation and rendering) → [`analyze`] (photo → model), and beside them [`edit`],
//! [`shader`] and [`gpu`]. The method is described in `docs/METHOD.md`, the model file in
//! `docs/FORMAT.md`.

#![cfg_attr(docsrs, feature(doc_cfg))]

mod analysis;
mod cache;
mod color;
pub mod edit;
mod error;
mod example;
#[cfg(feature = "gpu")]
pub mod gpu;
mod histogram;
mod material;
pub mod measure;
mod model;
pub mod noise;
mod params;
mod progress;
#[cfg(feature = "shader")]
pub mod shader;
pub mod simd;
pub mod structure;
mod texture;

#[cfg(feature = "image")]
pub use analysis::analyze_path;
pub use analysis::{
    MIN_EXAMPLE_SIZE, analyze, analyze_maps, analyze_maps_with_progress, analyze_with,
    analyze_with_progress, fit_normal_map,
};
pub use error::{Error, Result};
pub use example::{Example, MAP_NAMES, MAX_PHOTO_ALLOC, MAX_PHOTO_SIDE, MapExample, MapName};
pub use histogram::{Z_MAX, quantile_levels};
pub use material::{Material, MaterialGradient, normal_from_gradient};
pub use model::{
    Anisotropy, Channel, FORMAT, MATERIAL_FORMAT, MIN_FORMAT, MapInfo, Model, NormalConvention,
    NormalFit, STRUCTURE_FORMAT, SolidOptions, Transfer,
};
pub use params::{AnalysisParams, Estimator, StructureMode, Window};
pub use progress::{Progress, Stage};
pub use texture::{
    DetailLevel, EVAL_BATCH, FilteredLevels, Frame, Gradient, MAX_EVAL_COORDINATE, MODEL_WORDS,
    Point, SHADER_MAX_BANDS, SHADER_MAX_INTERVALS, ShaderChannel, ShaderModel, ShaderStructure,
    Texture, band_fade,
};

/// The `image` crate, whose types [`Example::from_image`] and [`Error::Image`] use.
#[cfg(feature = "image")]
pub use image;
/// The `naga` crate, whose module and info [`shader::validate`] returns.
#[cfg(feature = "shader")]
pub use naga;
