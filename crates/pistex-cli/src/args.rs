//! Command-line arguments. The only file that knows clap: everything is converted here into
//! validated `cmd::*::Config` values.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};

use crate::cmd;
use crate::output::Depth;

/// Turn a photo of an isotropic stochastic texture into a procedural texture, and render it.
#[derive(Debug, Parser)]
#[command(name = "pistex", version, about, long_about = None, propagate_version = true)]
pub(crate) struct Cli {
    /// Hide progress bars.
    #[arg(long, short, global = true)]
    quiet: bool,
    /// Print the effective parameters on stderr.
    #[arg(long, short, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Analyse a photo into a model file (NAME.pistex.json).
    Analyze(AnalyzeArgs),
    /// Render a model file to PNG (8 or 16 bit) or OpenEXR (when OUT ends in .exr).
    Render(RenderArgs),
    /// Analyse a photo and render its procedural texture in one step.
    Synth(SynthArgs),
    /// The paper's fig. 4 experiment: random weights → noise → weights estimated again.
    Validate(ValidateArgs),
    /// Print a model's bands, weights, σ, quantiles and parameter count.
    Info(InfoArgs),
    /// Quality report: compare a candidate image (any tool's) with a photo (docs/QUALITY.md).
    Compare(CompareArgs),
    /// Export a shader that evaluates a model: WGSL, GLSL, GLSL ES, HLSL, MSL or SPIR-V (docs/SHADERS.md).
    Shader(ShaderArgs),
    /// Edit a model's bands and contrast (frequency-based editing) into a new model file.
    Edit(EditArgs),
    /// Morph between two models: one model at -t, or a strip of --frames renders.
    Morph(MorphArgs),
    /// Ray-cast a sphere, a cube and a ground plane carved out of solid textures (paper fig. 11).
    Scene(SceneArgs),
    /// Start the browser editor: drop a photo, see its texture live, edit bands, morph (docs/EDITOR.md).
    Serve(ServeArgs),
}

#[derive(Debug, Args)]
struct ServeArgs {
    /// Port to listen on (0: any free port; the address is printed).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Address to listen on. Anything but a loopback address exposes the editor to your network.
    #[arg(long, default_value = "127.0.0.1", value_name = "ADDR")]
    host: std::net::IpAddr,
    /// Open the editor in the default browser.
    #[arg(long)]
    open: bool,
    /// Largest accepted upload (photo or model), in MiB.
    #[arg(long, default_value_t = 32, value_name = "MIB")]
    max_upload_mb: u32,
    /// Largest render the API makes, in megapixels.
    #[arg(long, default_value_t = 64, value_name = "MP")]
    max_megapixels: u32,
    /// Seconds a client may take to send a request's headers, and again its body.
    #[arg(long, default_value_t = 30.0, value_name = "S")]
    request_timeout: f64,
}

#[derive(Debug, Args)]
struct SceneArgs {
    /// One to three model files: the sphere's, the cube's and the ground's (reused in turn).
    #[arg(required = true, num_args = 1..=3)]
    textures: Vec<PathBuf>,
    /// Output image (.png or .exr).
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// Image size in pixels.
    #[arg(long, default_value = "640x480", value_name = "W[xH]")]
    size: String,
    /// Exemplar pixels per scene unit (the sphere's radius is 1).
    #[arg(long, default_value_t = 160.0, value_name = "PX")]
    texture_scale: f64,
}

#[derive(Debug, Args)]
struct EditArgs {
    /// The model file.
    texture: PathBuf,
    /// Output model file.
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// Band gains, e.g. `0=0.5,1=0.7` (band 0 the finest; gain >= 0 scales the band's amplitude).
    #[arg(long, value_name = "B=G,...")]
    band_gain: Option<String>,
    /// Keep band B and coarser ones (zero the finer bands).
    #[arg(long, value_name = "B")]
    lowpass: Option<usize>,
    /// Keep band B and finer ones (zero the coarser bands).
    #[arg(long, value_name = "B")]
    highpass: Option<usize>,
    /// Scale the histogram's spread around its median by C (> 0).
    #[arg(long, value_name = "C", allow_hyphen_values = true)]
    contrast: Option<f32>,
}

#[derive(Debug, Args)]
struct MorphArgs {
    /// The model at t = 0.
    a: PathBuf,
    /// The model at t = 1.
    b: PathBuf,
    /// Output: a model file with -t, a PNG strip with --frames.
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// Where between A (0) and B (1).
    #[arg(
        short,
        value_name = "T",
        allow_hyphen_values = true,
        conflicts_with = "frames"
    )]
    t: Option<f32>,
    /// Number of frames of a strip from A to B, 2..=64.
    #[arg(long, value_name = "N")]
    frames: Option<u32>,
    /// Edge of each frame of the strip in pixels.
    #[arg(long, default_value_t = 256, value_name = "PX")]
    frame_size: u32,
}

#[derive(Debug, Args)]
struct ShaderArgs {
    /// The model file.
    texture: PathBuf,
    /// Shading language.
    #[arg(long, value_name = "LANG")]
    lang: LangArg,
    /// Output shader file; the noise tiles go beside it as OUT.tile2d.f32 and OUT.tile3d.f32.
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// Entry point: a fragment shader (2D, or `solid` for surfaces in the solid texture), a compute
    /// shader, or the functions alone.
    #[arg(long, default_value = "fragment", value_name = "ENTRY")]
    entry: EntryArg,
    /// Read the model from a uniform buffer (group 0, binding 0) instead of baking its numbers in.
    #[arg(long)]
    bind: bool,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum LangArg {
    Wgsl,
    Glsl,
    GlslEs,
    Hlsl,
    Msl,
    Spv,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum EntryArg {
    Fragment,
    Solid,
    Compute,
    Function,
}

#[derive(Debug, Args)]
struct CompareArgs {
    /// The photo.
    photo: PathBuf,
    /// The candidate image, e.g. a render of the photo's procedural texture.
    candidate: PathBuf,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
struct AnalysisFlags {
    /// Do not match histograms: each channel is Gaussian around its mean.
    #[arg(long)]
    no_histogram: bool,
    /// Number of octave bands, 1..=16 [default: all the photo supports, 9 for 512×512].
    #[arg(long, value_name = "N")]
    bands: Option<u32>,
    /// Quantile samples per channel, 2..=64 [default: 10].
    #[arg(long, value_name = "K")]
    quantiles: Option<u32>,
    /// Seed of the noise [default: 1].
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Edge of the 2D noise tile in coefficients, even, 8..=2048 [default: 128].
    #[arg(long, value_name = "N")]
    tile_size: Option<u32>,
    /// How band tiles cover the plane: `blend` (no repetition) or `periodic` (the paper; faster)
    /// [default: blend].
    #[arg(long, value_name = "MODE")]
    tiling: Option<TilingArg>,
    /// Band weight estimator: `leakage` (NNLS against our noise's band leakage) or `paper` (eq. 12)
    /// [default: leakage].
    #[arg(long, value_name = "E")]
    estimator: Option<EstimatorArg>,
    /// Experimental: fixed-point iterations correcting the weights for the histogram map, 0..=8
    /// [default: 0, off].
    #[arg(long, value_name = "N")]
    histogram_iterations: Option<u32>,
    /// Do not window the photo's spectrum (the paper); by default a Hann window keeps a
    /// non-periodic photo's border jump out of the spectrum.
    #[arg(long)]
    no_window: bool,
    /// The paper exactly as written: periodic tiles, eq. 12, no window, no histogram correction
    /// (other flags still override).
    #[arg(long)]
    paper: bool,
    /// Analysis parameters from a TOML file (fields of `AnalysisParams`); flags override it.
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum EstimatorArg {
    Leakage,
    Paper,
}

impl From<EstimatorArg> for pistex::Estimator {
    fn from(e: EstimatorArg) -> Self {
        match e {
            EstimatorArg::Leakage => Self::Leakage,
            EstimatorArg::Paper => Self::Paper,
        }
    }
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum TilingArg {
    Blend,
    Periodic,
}

impl From<TilingArg> for pistex::noise::Tiling {
    fn from(t: TilingArg) -> Self {
        match t {
            TilingArg::Blend => Self::Blend,
            TilingArg::Periodic => Self::Periodic,
        }
    }
}

#[derive(Debug, Args)]
struct AnalyzeArgs {
    /// The photo (any format the `image` crate reads; alpha is ignored).
    photo: PathBuf,
    /// Output model file.
    #[arg(short, long, value_name = "TEXTURE.pistex.json")]
    output: PathBuf,
    #[command(flatten)]
    analysis: AnalysisFlags,
}

#[derive(Debug, Args)]
struct RasterFlags {
    /// Output size in pixels: `W` or `WxH`, each 1..=65536 [default: the photo's size].
    #[arg(long, value_name = "W[xH]")]
    size: Option<String>,
    /// Bits per channel of PNG output: 8 or 16.
    #[arg(long, default_value_t = 8, value_name = "BITS")]
    depth: u8,
    /// Largest output in megapixels (guards against typos such as --size 1000000).
    #[arg(long, default_value_t = 1100, value_name = "MPX")]
    max_megapixels: u32,
}

#[derive(Debug, Args)]
struct RenderArgs {
    /// The model file.
    texture: PathBuf,
    /// Output image: .png, or .exr for 32-bit float; `-` writes PNG to stdout.
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    #[command(flatten)]
    raster: RasterFlags,
    /// Exemplar coordinates of the top-left corner, in exemplar pixels [default: 0,0].
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    origin: Option<String>,
    /// Output pixels per exemplar pixel, > 0; below 1 zooms out [default: 1].
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    scale: Option<f64>,
    /// Render the slice at depth Z (exemplar pixels) of the solid (3D) texture.
    #[arg(long, value_name = "Z", allow_hyphen_values = true)]
    z: Option<f64>,
    /// Render on the GPU (wgpu compute shader); same image as the CPU up to rounding.
    #[arg(long)]
    gpu: bool,
    /// No anti-aliasing when zooming out (--scale below 1): point samples, as the paper.
    #[arg(long)]
    no_aa: bool,
    /// Make the image tile without a seam: width and height must be multiples of 64 (the period
    /// is their greatest common divisor). 2D, CPU only.
    #[arg(long)]
    tileable: bool,
}

#[derive(Debug, Args)]
struct SynthArgs {
    /// The photo.
    photo: PathBuf,
    /// Output image (.png or .exr).
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// Also save the model file here.
    #[arg(long, value_name = "TEXTURE.pistex.json")]
    model: Option<PathBuf>,
    #[command(flatten)]
    raster: RasterFlags,
    #[command(flatten)]
    analysis: AnalysisFlags,
}

#[derive(Debug, Args)]
struct ValidateArgs {
    /// Edge of the noise images in pixels, 16..=4096.
    #[arg(long, default_value_t = 512)]
    size: u32,
    /// Number of random weight sets, 1..=1000.
    #[arg(long, default_value_t = 20)]
    seeds: u32,
    /// Tiling of the noise: blend or periodic.
    #[arg(long, default_value = "periodic", value_name = "MODE")]
    tiling: TilingArg,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
struct InfoArgs {
    /// The model file.
    texture: PathBuf,
}

impl Cli {
    /// Whether progress bars are wanted.
    pub(crate) fn quiet(&self) -> bool {
        self.quiet
    }

    /// Converts the arguments into a validated command.
    pub(crate) fn into_command(self) -> Result<cmd::Command> {
        let verbose = self.verbose;
        Ok(match self.command {
            Command::Analyze(a) => cmd::Command::Analyze(cmd::analyze::Config {
                photo: a.photo,
                output: a.output,
                params: a.analysis.into_params()?,
                verbose,
            }),
            Command::Render(r) => {
                let origin = match r.origin {
                    Some(s) => parse_origin(&s)?,
                    None => [0.0, 0.0],
                };
                cmd::Command::Render(cmd::render::Config {
                    texture: r.texture,
                    output: r.output,
                    raster: r.raster.into_config()?,
                    origin,
                    scale: r.scale.unwrap_or(1.0),
                    z: r.z,
                    gpu: r.gpu,
                    antialias: !r.no_aa,
                    tileable: r.tileable,
                    verbose,
                })
            }
            Command::Synth(s) => cmd::Command::Synth(cmd::synth::Config {
                photo: s.photo,
                output: s.output,
                model: s.model,
                raster: s.raster.into_config()?,
                params: s.analysis.into_params()?,
                verbose,
            }),
            Command::Validate(v) => {
                if !(16..=4096).contains(&v.size) {
                    bail!("--size {} is outside 16..=4096", v.size);
                }
                if !(1..=1000).contains(&v.seeds) {
                    bail!("--seeds {} is outside 1..=1000", v.seeds);
                }
                cmd::Command::Validate(cmd::validate::Config {
                    size: v.size,
                    seeds: v.seeds,
                    tiling: v.tiling.into(),
                    json: v.json,
                })
            }
            Command::Info(i) => cmd::Command::Info(cmd::info::Config { texture: i.texture }),
            Command::Compare(c) => cmd::Command::Compare(cmd::compare::Config {
                photo: c.photo,
                candidate: c.candidate,
                json: c.json,
            }),
            Command::Scene(s) => {
                let size = parse_size(&s.size)?;
                if u64::from(size[0]) * u64::from(size[1]) > 64 << 20 || size.contains(&0) {
                    bail!("--size {} is outside 1..=64 megapixels", s.size);
                }
                if !(s.texture_scale.is_finite() && s.texture_scale > 0.0) {
                    bail!(
                        "--texture-scale {} is not a finite number > 0",
                        s.texture_scale
                    );
                }
                cmd::Command::Scene(cmd::scene::Config {
                    textures: s.textures,
                    output: s.output,
                    size,
                    texture_scale: s.texture_scale,
                })
            }
            Command::Edit(e) => cmd::Command::Edit(cmd::edit::Config {
                texture: e.texture,
                output: e.output,
                edit: pistex::edit::Edit {
                    band_gains: match e.band_gain {
                        Some(s) => parse_band_gains(&s)?,
                        None => Vec::new(),
                    },
                    lowpass: e.lowpass,
                    highpass: e.highpass,
                    contrast: e.contrast,
                },
            }),
            Command::Morph(m) => cmd::Command::Morph(cmd::morph::Config {
                a: m.a,
                b: m.b,
                output: m.output,
                mode: match (m.t, m.frames) {
                    (Some(t), None) => cmd::morph::Mode::At(t),
                    (None, Some(frames)) => {
                        if !(1..=4096).contains(&m.frame_size) {
                            bail!("--frame-size {} is outside 1..=4096", m.frame_size);
                        }
                        cmd::morph::Mode::Strip {
                            frames,
                            size: m.frame_size,
                        }
                    }
                    _ => bail!("give either -t T (a model) or --frames N (a strip)"),
                },
            }),
            Command::Serve(s) => {
                if s.max_upload_mb == 0 || s.max_upload_mb > 4096 {
                    bail!("--max-upload-mb {} must be in 1..=4096", s.max_upload_mb);
                }
                if s.max_megapixels == 0 {
                    bail!("--max-megapixels must be at least 1");
                }
                if !(s.request_timeout.is_finite() && (0.1..=86400.0).contains(&s.request_timeout))
                {
                    bail!(
                        "--request-timeout {} must be within 0.1..=86400 seconds",
                        s.request_timeout
                    );
                }
                cmd::Command::Serve(cmd::serve::Config {
                    addr: std::net::SocketAddr::new(s.host, s.port),
                    open: s.open,
                    max_upload: (s.max_upload_mb as usize) << 20,
                    max_render_pixels: u64::from(s.max_megapixels) * 1_000_000,
                    request_timeout: std::time::Duration::from_secs_f64(s.request_timeout),
                })
            }
            Command::Shader(s) => cmd::Command::Shader(cmd::shader::Config {
                texture: s.texture,
                output: s.output,
                lang: match s.lang {
                    LangArg::Wgsl => pistex::shader::Lang::Wgsl,
                    LangArg::Glsl => pistex::shader::Lang::Glsl,
                    LangArg::GlslEs => pistex::shader::Lang::GlslEs,
                    LangArg::Hlsl => pistex::shader::Lang::Hlsl,
                    LangArg::Msl => pistex::shader::Lang::Msl,
                    LangArg::Spv => pistex::shader::Lang::Spv,
                },
                entry: match s.entry {
                    EntryArg::Fragment => pistex::shader::Entry::Fragment,
                    EntryArg::Solid => pistex::shader::Entry::Solid,
                    EntryArg::Compute => pistex::shader::Entry::Compute,
                    EntryArg::Function => pistex::shader::Entry::Function,
                },
                binding: if s.bind {
                    pistex::shader::Binding::Bound
                } else {
                    pistex::shader::Binding::Baked
                },
            }),
        })
    }
}

impl AnalysisFlags {
    fn into_params(self) -> Result<pistex::AnalysisParams> {
        let mut p = match &self.params {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("failed to read parameters {}", path.display()))?;
                toml::from_str(&text).map_err(|e| {
                    let at = e.span().map_or(String::new(), |span| {
                        let before = &text[..span.start.min(text.len())];
                        let line = before.matches('\n').count() + 1;
                        let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
                        format!(" at line {line}, column {column}")
                    });
                    anyhow::anyhow!(
                        "invalid parameters in {}{at}: {}",
                        path.display(),
                        e.message().trim()
                    )
                })?
            }
            None if self.paper => pistex::AnalysisParams::paper(),
            None => pistex::AnalysisParams::default(),
        };
        if self.paper && self.params.is_some() {
            bail!("--paper and --params cannot be combined; put the paper's settings in the file");
        }
        if self.no_histogram {
            p.histogram = false;
        }
        if let Some(b) = self.bands {
            p.bands = Some(b);
        }
        if let Some(q) = self.quantiles {
            p.quantiles = q;
        }
        if let Some(s) = self.seed {
            p.seed = s;
        }
        if let Some(t) = self.tile_size {
            p.tile_size = t;
        }
        if let Some(t) = self.tiling {
            p.tiling = t.into();
        }
        if let Some(e) = self.estimator {
            p.estimator = e.into();
        }
        if let Some(n) = self.histogram_iterations {
            p.histogram_iterations = n;
        }
        if self.no_window {
            p.window = pistex::Window::None;
        }
        p.validate().context("invalid analysis parameters")?;
        Ok(p)
    }
}

impl RasterFlags {
    fn into_config(self) -> Result<cmd::RasterConfig> {
        let size = match &self.size {
            Some(s) => Some(parse_size(s)?),
            None => None,
        };
        let depth = match self.depth {
            8 => Depth::Eight,
            16 => Depth::Sixteen,
            d => bail!("--depth {d} is not 8 or 16"),
        };
        if self.max_megapixels == 0 {
            bail!("--max-megapixels must be at least 1");
        }
        Ok(cmd::RasterConfig {
            size,
            depth,
            max_pixels: u64::from(self.max_megapixels) * 1_000_000,
        })
    }
}

/// `512` or `512x256`, each side 1..=65536.
/// `B=G,B=G,…` of `--band-gain`.
fn parse_band_gains(s: &str) -> Result<Vec<(usize, f32)>> {
    s.split(',')
        .map(|item| {
            let (b, g) = item
                .split_once('=')
                .with_context(|| format!("--band-gain {item:?}: expected BAND=GAIN"))?;
            let band = b
                .trim()
                .parse()
                .with_context(|| format!("--band-gain {item:?}: band {b:?} is not a number"))?;
            let gain = g
                .trim()
                .parse()
                .with_context(|| format!("--band-gain {item:?}: gain {g:?} is not a number"))?;
            Ok((band, gain))
        })
        .collect()
}

fn parse_size(s: &str) -> Result<[u32; 2]> {
    let parts: Vec<&str> = s.split(['x', 'X']).collect();
    let parse = |p: &str| -> Result<u32> {
        let v: u64 = p
            .trim()
            .parse()
            .with_context(|| format!("--size {s:?} is not W or WxH in pixels"))?;
        if !(1..=65536).contains(&v) {
            bail!("--size {s}: each side must be within 1..=65536 px");
        }
        Ok(v as u32)
    };
    match parts.as_slice() {
        [w] => {
            let w = parse(w)?;
            Ok([w, w])
        }
        [w, h] => Ok([parse(w)?, parse(h)?]),
        _ => bail!("--size {s:?} is not W or WxH in pixels"),
    }
}

/// `X,Y` in exemplar pixels, finite.
fn parse_origin(s: &str) -> Result<[f64; 2]> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 2 {
        bail!("--origin {s:?} is not X,Y");
    }
    let mut out = [0.0; 2];
    for (o, p) in out.iter_mut().zip(&parts) {
        let v: f64 = p
            .trim()
            .parse()
            .with_context(|| format!("--origin {s:?} is not X,Y"))?;
        if !v.is_finite() {
            bail!("--origin {s}: coordinates must be finite numbers");
        }
        *o = v;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn sizes_and_origins_parse() {
        assert_eq!(parse_size("512").ok(), Some([512, 512]), "square");
        assert_eq!(parse_size("640x480").ok(), Some([640, 480]), "rectangle");
        assert!(parse_size("0").is_err(), "zero");
        assert!(parse_size("1000000x2").is_err(), "absurd");
        assert!(parse_size("12x").is_err(), "half");
        assert_eq!(parse_origin("-3.5,2").ok(), Some([-3.5, 2.0]), "origin");
        assert!(parse_origin("nan,0").is_err(), "nan origin");
    }
}
