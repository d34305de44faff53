//! `pistex render TEXTURE.pistex.json -o OUT.png`

use std::path::PathBuf;

use anyhow::{Context, Result};
use pistex::Frame;

use super::RasterConfig;
use crate::input::read_texture;
use crate::output::{Rows, check_image_path, write_render};
use crate::progress::Bar;

/// Validated arguments of `render`.
pub(crate) struct Config {
    pub(crate) texture: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) raster: RasterConfig,
    pub(crate) origin: [f64; 2],
    pub(crate) scale: f64,
    pub(crate) z: Option<f64>,
    pub(crate) gpu: bool,
    pub(crate) antialias: bool,
    pub(crate) tileable: bool,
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

impl Config {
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

/// Renders one image; `render --maps` goes to [`super::maps::run`] instead ([`super::Command::run`]).
pub(crate) fn run(c: &Config, quiet: bool) -> Result<()> {
    check_image_path(&c.output)?;
    let mut texture = read_texture(&c.texture)?;
    let [w, h] = c.raster.size_for(texture.model().example_size)?;
    if c.tileable {
        if c.gpu {
            anyhow::bail!("--tileable renders on the CPU; drop --gpu");
        }
        texture = texture.tileable(tileable_period(w, h, c.z)?)?;
    }
    let frame = c.frame(w, h)?;
    if c.verbose {
        eprintln!("pistex: render {frame:?}");
    }
    let source = if c.gpu {
        let gpu = pistex::gpu::GpuRenderer::new(&texture)
            .map_err(|e| anyhow::anyhow!("{e}; render without --gpu to use the CPU"))?;
        if c.verbose {
            eprintln!("pistex: GPU {}", gpu.adapter());
        }
        Rows::Gpu(Box::new(gpu))
    } else {
        Rows::Cpu(&texture)
    };
    let bar = Bar::new(quiet, "render", u64::from(h));
    write_render(&source, &frame, &c.output, c.raster.png, &bar)?;
    bar.finish();
    Ok(())
}
