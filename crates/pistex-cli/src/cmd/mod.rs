//! The subcommands, each with a validated `Config`.

pub(crate) mod analyze;
pub(crate) mod compare;
pub(crate) mod edit;
pub(crate) mod gltf;
pub(crate) mod info;
pub(crate) mod maps;
pub(crate) mod morph;
pub(crate) mod render;
pub(crate) mod scene;
pub(crate) mod serve;
pub(crate) mod shader;
pub(crate) mod synth;
pub(crate) mod validate;

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use pistex::Frame;

use crate::output::PngOptions;

/// A parsed, validated command.
pub(crate) enum Command {
    Analyze(analyze::Config),
    Render(render::Config),
    Synth(synth::Config),
    Validate(validate::Config),
    Info(info::Config),
    Compare(compare::Config),
    Shader(shader::Config),
    Edit(edit::Config),
    Morph(morph::Config),
    Scene(scene::Config),
    Gltf(gltf::Config),
    Serve(serve::Config),
}

impl Command {
    /// Runs the command; `quiet` hides progress bars.
    pub(crate) fn run(self, quiet: bool) -> Result<()> {
        match self {
            Self::Analyze(c) => analyze::run(&c, quiet),
            Self::Render(c) => match &c.maps {
                Some(maps) => maps::run(&c, maps, quiet),
                None => render::run(&c, quiet),
            },
            Self::Synth(c) => synth::run(&c, quiet),
            Self::Validate(c) => validate::run(&c),
            Self::Info(c) => info::run(&c),
            Self::Compare(c) => compare::run(&c),
            Self::Shader(c) => shader::run(&c),
            Self::Edit(c) => edit::run(&c),
            Self::Morph(c) => morph::run(&c, quiet),
            Self::Scene(c) => scene::run(&c, quiet),
            Self::Gltf(c) => gltf::run(&c, quiet),
            Self::Serve(c) => serve::run(&c),
        }
    }
}

/// Output raster options shared by `render` and `synth`.
pub(crate) struct RasterConfig {
    /// Output size; `None` takes the analysed photo's size.
    pub(crate) size: Option<[u32; 2]>,
    /// PNG bits per channel and compression.
    pub(crate) png: PngOptions,
    /// Largest accepted output in pixels.
    pub(crate) max_pixels: u64,
}

impl RasterConfig {
    /// The output size for a model analysed from a photo of `example_size`.
    pub(crate) fn size_for(&self, example_size: [u32; 2]) -> Result<[u32; 2]> {
        let [w, h] = self.size.unwrap_or(example_size);
        if w == 0 || h == 0 {
            bail!("output size {w}x{h} is empty; give --size");
        }
        let px = u64::from(w) * u64::from(h);
        if px > self.max_pixels {
            bail!(
                "output of {w}x{h} px is {:.0} megapixels, above the limit of {}; raise --max-megapixels if you mean it",
                px as f64 / 1e6,
                self.max_pixels / 1_000_000
            );
        }
        Ok([w, h])
    }
}

/// Validated arguments of `render` (here, not in `render`, because `render` and `maps` — the
/// one image and `render --maps` — both read them).
pub(crate) struct RenderConfig {
    pub(crate) texture: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) raster: RasterConfig,
    pub(crate) origin: [f64; 2],
    pub(crate) scale: f64,
    pub(crate) z: Option<f64>,
    pub(crate) gpu: bool,
    pub(crate) antialias: bool,
    pub(crate) tileable: bool,
    /// `--map NAME`: the map of a material to render (default: its albedo).
    pub(crate) map: Option<String>,
    /// `--maps`: write a folder of maps instead of one image.
    pub(crate) maps: Option<MapsConfig>,
    pub(crate) verbose: bool,
}

/// The options of `render --maps`.
pub(crate) struct MapsConfig {
    /// `all` or a comma-separated list of names.
    pub(crate) list: String,
    /// `--pack` specifications.
    pub(crate) packs: Vec<String>,
    pub(crate) format: crate::output::MapFormat,
    pub(crate) strength: Option<f32>,
    pub(crate) convention: Option<pistex::NormalConvention>,
}

impl RenderConfig {
    /// The validated frame of a `w × h` render with these options.
    pub(crate) fn frame(&self, w: u32, h: u32) -> Result<Frame> {
        let frame = Frame::new(w, h)
            .with_origin(self.origin)
            .with_scale(self.scale)
            .with_z(self.z)
            .with_antialias(self.antialias);
        frame.validate().context("invalid render options")?;
        Ok(frame)
    }
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// The period of `--tileable` for a `w × h` output: both multiples of 64, their greatest common
/// divisor; an error for a solid slice (`z`) or sizes that are not.
pub(crate) fn tileable_period(w: u32, h: u32, z: Option<f64>) -> Result<u32> {
    if z.is_some() {
        anyhow::bail!("--tileable renders 2D; drop --z");
    }
    if !(w.is_multiple_of(64) && h.is_multiple_of(64)) {
        anyhow::bail!(
            "--tileable needs a size whose width and height are multiples of 64, not {w}x{h}"
        );
    }
    Ok(gcd(w, h))
}
