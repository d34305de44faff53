//! Command-line arguments. The only file that knows clap: everything is converted here into
//! validated `cmd::*::Config` values.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand};
use pistex::noise::NoiseKind;
use pistex::shader::{Entry, Lang};

use crate::cmd;
use crate::output::{Compression, Depth, MapFormat, PngOptions};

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
    /// Render a model file to PNG (8 or 16 bit) or OpenEXR (when OUT ends in .exr): a photo's
    /// texture, a material's albedo (or --map NAME), or a material's maps into a folder (--maps).
    Render(RenderArgs),
    /// Analyse a photo and render its procedural texture in one step.
    Synth(SynthArgs),
    /// Self-test of the analysis: make noise from random band weights, analyse it, and report how
    /// closely the weights come back (docs/METHOD.md §5.3).
    Validate(ValidateArgs),
    /// Print what a model holds: its bands and their weights, its value spread, histogram
    /// quantiles, maps and parameter count.
    Info(InfoArgs),
    /// Quality report: compare a candidate image (any tool's) with a photo (docs/QUALITY.md).
    Compare(CompareArgs),
    /// Export a shader that evaluates a model: WGSL, GLSL, GLSL ES, HLSL, MSL or SPIR-V (docs/SHADERS.md).
    Shader(ShaderArgs),
    /// Edit a model's bands, contrast and orientation (frequency-based editing) into a new model
    /// file; a material's maps are edited together.
    Edit(EditArgs),
    /// Morph between two models (two photos', or two materials with the same maps): one model at
    /// -t, or a strip of --frames renders.
    Morph(MorphArgs),
    /// Render a test scene: a sphere, a cube and a ground plane carved out of the models' solid
    /// (3D) textures, lit by one light; a material is lit with the normals of its height map.
    Scene(SceneArgs),
    /// Write a glTF 2.0 asset (a quad or a sphere, PBR metallic-roughness) textured with a
    /// material's rendered maps: base colour, normal (from the height), occlusion-roughness-metallic.
    Gltf(GltfArgs),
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
    /// Largest accepted upload (photo or model), in MiB, 1..=4096.
    #[arg(long, default_value_t = 32, value_name = "MIB",
          value_parser = clap::value_parser!(u32).range(1..=4096))]
    max_upload_mb: u32,
    /// Largest render the API makes, in megapixels (at least 1).
    #[arg(long, default_value_t = 64, value_name = "MP",
          value_parser = clap::value_parser!(u32).range(1..))]
    max_megapixels: u32,
    /// Seconds a client may take to send a request's headers, and again its body, 0.1..=86400.
    #[arg(long, default_value_t = 30.0, value_name = "S", value_parser = timeout)]
    request_timeout: f64,
}

#[derive(Debug, Args)]
struct GltfArgs {
    /// The model file (a material, or a photo's model: its albedo, and normals from luminance).
    texture: PathBuf,
    /// Output .gltf; `OUT.bin`, `OUT_basecolor.png` and `OUT_normal.png` go beside it, and
    /// `OUT_orm.png` when the material has an ao, roughness, gloss or metalness map (stderr says
    /// which are missing and which maps the asset leaves out).
    #[arg(short, long, value_name = "OUT.gltf")]
    output: PathBuf,
    /// Texture edge in pixels: a multiple of 64 within 64..=8192, so that the textures tile on
    /// the repeating sampler.
    #[arg(long, default_value_t = 1024, value_name = "N", value_parser = gltf_size)]
    size: u32,
    /// The mesh: quad or sphere.
    #[arg(long, default_value = "quad", value_name = "MESH")]
    mesh: MeshArg,
    /// How strongly the height tilts the normals: a full-range step of the height map (0 to 1)
    /// rises S exemplar pixels; 0 is flat, larger is bumpier, ≥ 0 [default: the model's fitted
    /// normal map, else 8].
    #[arg(long, value_name = "S", value_parser = non_negative_f32)]
    normal_strength: Option<f32>,
}

#[derive(Debug, Args)]
struct SceneArgs {
    /// One to three model files: the sphere's, the cube's and the ground's (reused in turn).
    #[arg(required = true, num_args = 1..=3)]
    textures: Vec<PathBuf>,
    /// Output image (.png, .exr or .npy).
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// Image size in pixels, at most 64 megapixels.
    #[arg(long, default_value = "640x480", value_name = "W[xH]", value_parser = scene_size)]
    size: [u32; 2],
    /// Exemplar pixels per scene unit (the sphere's radius is 1), > 0.
    #[arg(long, default_value_t = 160.0, value_name = "PX", value_parser = positive)]
    texture_scale: f64,
    /// Point-sample N×N times per pixel without anti-aliasing (a reference for the filtered
    /// default), 1..=32.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=32))]
    supersample: Option<u32>,
    /// How strongly a material's height tilts its shading normals: a full-range step of the
    /// height map (0 to 1) rises S exemplar pixels; 0 is flat, ≥ 0 [default: the model's fitted
    /// normal map, else 8].
    #[arg(long, value_name = "S", value_parser = non_negative_f32)]
    normal_strength: Option<f32>,
}

#[derive(Debug, Args)]
struct EditArgs {
    /// The model file (a photo's or a material's).
    texture: PathBuf,
    /// Output model file.
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// Band gains, e.g. `0=0.5,1=0.7` (band 0 the finest; gain >= 0 scales the band's amplitude).
    #[arg(long, value_name = "B=G,...", value_parser = band_gains)]
    band_gain: Option<BandGains>,
    /// Keep band B and coarser ones (zero the finer bands).
    #[arg(long, value_name = "B")]
    lowpass: Option<usize>,
    /// Keep band B and finer ones (zero the coarser bands).
    #[arg(long, value_name = "B")]
    highpass: Option<usize>,
    /// Scale the histogram's spread around its median by C (> 0).
    #[arg(long, value_name = "C", allow_hyphen_values = true, value_parser = positive_f32)]
    contrast: Option<f32>,
    /// Turn the texture's orientation by DEG degrees (from +x towards +y, y down; directional
    /// models only).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true, value_parser = finite_f64)]
    rotate: Option<f64>,
    /// Scale the direction contrast (in dB) by S >= 0: 0 isotropic, 1 as fitted, 2 doubled
    /// (directional models only).
    #[arg(long, value_name = "S", allow_hyphen_values = true, value_parser = non_negative_f32)]
    anisotropy: Option<f32>,
}

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("mode").required(true).args(["t", "frames"])))]
struct MorphArgs {
    /// The model at t = 0.
    a: PathBuf,
    /// The model at t = 1.
    b: PathBuf,
    /// Output: a model file with -t, a PNG strip with --frames (a material's albedo).
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// Where between A (0) and B (1).
    #[arg(
        short,
        value_name = "T",
        allow_hyphen_values = true,
        value_parser = unit_interval
    )]
    t: Option<f32>,
    /// Number of frames of a strip from A to B, 2..=64.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(2..=64))]
    frames: Option<u32>,
    /// Edge of each frame of the strip in pixels, 1..=4096.
    #[arg(long, default_value_t = 256, value_name = "PX",
          value_parser = clap::value_parser!(u32).range(1..=4096))]
    frame_size: u32,
}

#[derive(Debug, Args)]
struct ShaderArgs {
    /// The model file.
    texture: PathBuf,
    /// Shading language.
    #[arg(long, value_name = "LANG", value_parser = names::<Lang>(&Lang::NAMES))]
    lang: Lang,
    /// Output shader file; the noise tiles go beside it as OUT.tile2d.f32 and OUT.tile3d.f32.
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// Entry point: a fragment shader (2D, or `solid` for surfaces in the solid texture), a compute
    /// shader, or the functions alone.
    #[arg(long, default_value = "fragment", value_name = "ENTRY",
          value_parser = names::<Entry>(&Entry::NAMES))]
    entry: Entry,
    /// Read the model from a uniform buffer (group 0, binding 0) instead of baking its numbers in.
    #[arg(long)]
    bind: bool,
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
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=16))]
    bands: Option<u32>,
    /// Quantile samples per channel, 2..=64 [default: 10].
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(2..=64))]
    quantiles: Option<u32>,
    /// Seed of the noise [default: 1].
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Edge of the stored random-noise tile the texture is built from, in noise samples (not
    /// pixels), even, 8..=2048: a larger tile makes each octave's noise less repetitive and takes
    /// longer to build [default: 128].
    #[arg(long, value_name = "N", value_parser = tile_size)]
    tile_size: Option<u32>,
    /// How band tiles cover the plane: `blend` (no repetition) or `periodic` (the paper; faster)
    /// [default: blend].
    #[arg(long, value_name = "MODE")]
    tiling: Option<TilingArg>,
    /// Noise bands: `isotropic` (round bands, no axis-aligned streaks) or `cook-derose` (the
    /// paper's wavelet noise) [default: isotropic].
    #[arg(long, value_name = "KIND", value_parser = names::<NoiseKind>(&NoiseKind::NAMES))]
    noise: Option<NoiseKind>,
    /// Highest even harmonic of each band's fitted angular profile (directional textures), 0..=16;
    /// harmonics within the photo's estimation noise are dropped [default: 6].
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(0..=16))]
    harmonics: Option<u32>,
    /// Fit no angular profile: an isotropic model (the paper's class), as `--harmonics 0`.
    #[arg(long, conflicts_with = "harmonics")]
    isotropic: bool,
    /// How each octave's strength is measured from the photo: `leakage` (accounts for the noise
    /// of one octave spilling into its neighbours, so each octave's energy comes out closer to
    /// the photo's) or `paper` (the original method, each octave on its own) [default: leakage].
    #[arg(long, value_name = "E")]
    estimator: Option<EstimatorArg>,
    /// Experimental: rounds of re-measuring the octave strengths after the histogram matching,
    /// which can shift them; 0..=8 [default: 0, off].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(0..=8))]
    histogram_iterations: Option<u32>,
    /// Do not window the photo's spectrum (the paper); by default a Hann window keeps a
    /// non-periodic photo's border jump out of the spectrum.
    #[arg(long)]
    no_window: bool,
    /// The original method exactly as published: periodic Cook–DeRose tiles, the `paper`
    /// estimator, no window, no histogram correction (other flags still override).
    #[arg(long)]
    paper: bool,
    /// Keep the photo's own shapes: `on` adds a structure layer (the photo's fine detail,
    /// placed at random without seams over the procedural coarse octaves: stones, leaves and
    /// flakes come out as themselves, not as noise), `off` gives the Gaussian model alone, `auto`
    /// adds it when the photo's detail is made of edges and blobs [default: auto]. Maps (--map)
    /// take one layer for all of them, cut in the same places; `auto` decides on the albedo.
    #[arg(long, value_name = "MODE")]
    structure: Option<StructureArg>,
    /// Largest edge in pixels of the photo detail the structure layer keeps (a central crop at
    /// full resolution), 16..=4096: smaller model files, fewer distinct patches [default: 1024].
    #[arg(long, value_name = "PX", value_parser = clap::value_parser!(u32).range(16..=4096))]
    structure_size: Option<u32>,
    /// Analysis parameters from a TOML file (fields of `AnalysisParams`); flags override it.
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum StructureArg {
    Auto,
    On,
    Off,
}

impl From<StructureArg> for pistex::StructureMode {
    fn from(s: StructureArg) -> Self {
        match s {
            StructureArg::Auto => Self::Auto,
            StructureArg::On => Self::On,
            StructureArg::Off => Self::Off,
        }
    }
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
#[command(after_help = map_names_help())]
struct AnalyzeArgs {
    /// The photo (any format the `image` crate reads; alpha is ignored). Omit it to analyse a
    /// material's maps given with --map.
    #[arg(required_unless_present = "maps", conflicts_with = "maps")]
    photo: Option<PathBuf>,
    /// A map of a material, `NAME=PATH` (repeat it: `--map albedo=a.png --map height=h.png
    /// --map roughness=r.png`); all maps the same size, analysed together so that the render
    /// keeps their correlations. The names are listed below; `normal=PATH` is not analysed but
    /// fitted to the height map (strength and convention of the normal maps `render --maps`
    /// writes).
    #[arg(long = "map", value_name = "NAME=PATH", value_parser = map_arg)]
    maps: Vec<(String, PathBuf)>,
    /// Output model file.
    #[arg(short, long, value_name = "TEXTURE.pistex.json")]
    output: PathBuf,
    #[command(flatten)]
    analysis: AnalysisFlags,
}

#[derive(Debug, Args)]
struct RasterFlags {
    /// Output size in pixels: `W` or `WxH`, each 1..=65536 [default: the photo's size].
    #[arg(long, value_name = "W[xH]", value_parser = size)]
    size: Option<[u32; 2]>,
    /// Bits per channel of PNG output: 8 or 16.
    #[arg(long, default_value = "8", value_name = "BITS")]
    depth: DepthArg,
    /// PNG compression: `fast` (zlib level 1), `none`, `balanced` (level 6, 1% smaller, 5× slower)
    /// or `high` (level 9). Rendered noise compresses little; see docs/PERFORMANCE.md.
    #[arg(long, default_value = "fast", value_name = "LEVEL")]
    compression: CompressionArg,
    /// Largest output in megapixels (guards against typos such as --size 1000000), at least 1.
    #[arg(long, default_value_t = 1100, value_name = "MPX",
          value_parser = clap::value_parser!(u32).range(1..))]
    max_megapixels: u32,
}

/// `--compression`: [`Compression`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum CompressionArg {
    /// Stored blocks: no compression.
    None,
    /// zlib level 1.
    Fast,
    /// zlib level 6 (the `png` crate's default).
    Balanced,
    /// zlib level 9.
    High,
}

impl From<CompressionArg> for Compression {
    fn from(c: CompressionArg) -> Self {
        match c {
            CompressionArg::None => Self::None,
            CompressionArg::Fast => Self::Fast,
            CompressionArg::Balanced => Self::Balanced,
            CompressionArg::High => Self::High,
        }
    }
}

/// `gltf --mesh`: [`cmd::gltf::Mesh`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum MeshArg {
    /// A 2 × 2 square in the XY plane, facing +Z.
    Quad,
    /// A UV sphere of radius 1 (64 × 32 segments).
    Sphere,
}

impl From<MeshArg> for cmd::gltf::Mesh {
    fn from(m: MeshArg) -> Self {
        match m {
            MeshArg::Quad => Self::Quad,
            MeshArg::Sphere => Self::Sphere,
        }
    }
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum DepthArg {
    #[value(name = "8")]
    Eight,
    #[value(name = "16")]
    Sixteen,
}

/// The value of `--band-gain`: `(band, gain)` pairs.
#[derive(Clone, Debug)]
struct BandGains(Vec<(usize, f32)>);

#[derive(Debug, Args)]
struct RenderArgs {
    /// The model file (a photo's or a material's).
    texture: PathBuf,
    /// Output image: .png, .exr (32-bit float) or .npy (numpy f32 array); `-` writes PNG to stdout.
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    #[command(flatten)]
    raster: RasterFlags,
    /// Exemplar coordinates of the top-left corner, in exemplar pixels [default: 0,0].
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true, value_parser = origin)]
    origin: Option<[f64; 2]>,
    /// Output pixels per exemplar pixel, > 0; below 1 zooms out [default: 1].
    #[arg(long, value_name = "S", allow_hyphen_values = true, value_parser = positive)]
    scale: Option<f64>,
    /// Render the slice at depth Z (exemplar pixels) of the solid (3D) texture.
    #[arg(long, value_name = "Z", allow_hyphen_values = true, value_parser = coordinate)]
    z: Option<f64>,
    /// Render on the GPU (wgpu compute shader); same image as the CPU up to rounding. With
    /// --maps, every map and the normal map from the material's shader.
    #[arg(long)]
    gpu: bool,
    /// The map of a material to render as the image [default: its albedo, else its first colour
    /// map, else its first map].
    #[arg(long, value_name = "NAME", conflicts_with = "maps")]
    map: Option<String>,
    /// No anti-aliasing when zooming out (--scale below 1): point samples, as the paper.
    #[arg(long)]
    no_aa: bool,
    /// Make the image tile without a seam: width and height must be multiples of 64 (the period
    /// is their greatest common divisor). 2D, CPU only.
    #[arg(long)]
    tileable: bool,
    /// Write maps of the same frame into the folder OUT (made if missing), one file each
    /// (NAME.png, or NAME.exr with --map-format exr): `all` (every map of the model and `normal`)
    /// or a comma-separated list of map names and `normal`. A single photo's model has the map
    /// `albedo`; its normal map is made from the albedo's luminance (bright is high).
    #[arg(long, value_name = "all|NAME,...")]
    maps: Option<String>,
    /// Also write channel packings into the --maps folder, as NAME.png (repeat it): `orm`
    /// (R = ao, G = roughness, B = metalness: glTF/Unreal occlusion-roughness-metallic;
    /// roughness falls back to 1 − gloss; a channel without its map is constant, ao 1,
    /// roughness 1, metalness 0, and stderr says so; a model with none of them is refused) or
    /// `NAME=SRC,SRC,SRC[,SRC]`, each SRC a grey map's name, `1-NAME` (inverted), `0` or `1`
    /// (e.g. Unity's mask map: `mask=metalness,ao,0,1-roughness`).
    #[arg(long = "pack", value_name = "orm|NAME=SRC,…", requires = "maps")]
    packs: Vec<String>,
    /// File format of --maps: png or exr.
    #[arg(long, default_value = "png", value_name = "FORMAT", requires = "maps")]
    map_format: MapFormatArg,
    /// How strongly the height tilts the normal map: a full-range step of the height map (0 to 1)
    /// rises S exemplar pixels; 0 is flat, larger is bumpier, ≥ 0 [default: the model's fitted
    /// normal map, else 8].
    #[arg(long, value_name = "S", value_parser = non_negative_f32, requires = "maps")]
    normal_strength: Option<f32>,
    /// Green channel of the normal map: opengl (+Y up: Blender, Unity, glTF) or directx (+Y
    /// down: Unreal) [default: the model's fitted normal map, else opengl].
    #[arg(long, value_name = "opengl|directx", value_parser = convention, requires = "maps")]
    normal_convention: Option<pistex::NormalConvention>,
}

/// File format of `render --maps`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum MapFormatArg {
    /// PNG, 8 or 16 bits (--depth); grey maps as grey PNG.
    Png,
    /// OpenEXR, 32-bit float RGB.
    Exr,
}

impl From<MapFormatArg> for MapFormat {
    fn from(f: MapFormatArg) -> Self {
        match f {
            MapFormatArg::Png => Self::Png,
            MapFormatArg::Exr => Self::Exr,
        }
    }
}

#[derive(Debug, Args)]
struct SynthArgs {
    /// The photo.
    photo: PathBuf,
    /// Output image (.png, .exr or .npy).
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
    /// Edge of the test noise images in pixels, 16..=4096.
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(16..=4096))]
    size: u32,
    /// Number of random weight sets, 1..=1000.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=1000))]
    seeds: u32,
    /// Tiling of the noise: blend or periodic.
    #[arg(long, default_value = "periodic", value_name = "MODE")]
    tiling: TilingArg,
    /// Noise bands: isotropic or cook-derose (the paper's).
    #[arg(long, default_value = "cook-derose", value_name = "KIND",
          value_parser = names::<NoiseKind>(&NoiseKind::NAMES))]
    noise: NoiseKind,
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
    /// The command line of this process, parsed (clap prints help and usage errors and exits).
    pub(crate) fn from_env() -> Self {
        Self::parse()
    }

    /// Whether progress bars are wanted.
    pub(crate) fn quiet(&self) -> bool {
        self.quiet
    }

    /// Converts the arguments into a validated command.
    pub(crate) fn into_command(self) -> Result<cmd::Command> {
        let verbose = self.verbose;
        Ok(match self.command {
            Command::Analyze(a) => cmd::Command::Analyze(cmd::analyze::Config {
                input: match a.photo {
                    Some(photo) => cmd::analyze::Input::Photo(photo),
                    None => cmd::analyze::Input::Maps(a.maps),
                },
                output: a.output,
                params: a.analysis.into_params()?,
                verbose,
            }),
            Command::Render(r) => cmd::Command::Render(r.into_config(verbose)),
            Command::Synth(s) => cmd::Command::Synth(cmd::synth::Config {
                photo: s.photo,
                output: s.output,
                model: s.model,
                raster: s.raster.into_config(),
                params: s.analysis.into_params()?,
                verbose,
            }),
            Command::Validate(v) => cmd::Command::Validate(cmd::validate::Config {
                size: v.size,
                seeds: v.seeds,
                tiling: v.tiling.into(),
                noise: v.noise,
                json: v.json,
            }),
            Command::Info(i) => cmd::Command::Info(cmd::info::Config { texture: i.texture }),
            Command::Compare(c) => cmd::Command::Compare(cmd::compare::Config {
                photo: c.photo,
                candidate: c.candidate,
                json: c.json,
            }),
            Command::Gltf(g) => cmd::Command::Gltf(cmd::gltf::Config {
                texture: g.texture,
                output: g.output,
                size: g.size,
                mesh: g.mesh.into(),
                strength: g.normal_strength,
            }),
            Command::Scene(s) => cmd::Command::Scene(cmd::scene::Config {
                textures: s.textures,
                output: s.output,
                size: s.size,
                texture_scale: s.texture_scale,
                supersample: s.supersample,
                normal_strength: s.normal_strength,
            }),
            Command::Edit(e) => cmd::Command::Edit(e.into_config()),
            Command::Morph(m) => cmd::Command::Morph(m.into_config()?),
            Command::Serve(s) => cmd::Command::Serve(s.into_config()),
            Command::Shader(s) => cmd::Command::Shader(s.into_config()),
        })
    }
}

impl EditArgs {
    fn into_config(self) -> cmd::edit::Config {
        cmd::edit::Config {
            texture: self.texture,
            output: self.output,
            edit: pistex::edit::Edit {
                band_gains: self.band_gain.map(|g| g.0).unwrap_or_default(),
                lowpass: self.lowpass,
                highpass: self.highpass,
                contrast: self.contrast,
                anisotropy: self.anisotropy,
                rotate: self.rotate,
            },
        }
    }
}

impl ServeArgs {
    fn into_config(self) -> cmd::serve::Config {
        cmd::serve::Config {
            addr: std::net::SocketAddr::new(self.host, self.port),
            open: self.open,
            max_upload: (self.max_upload_mb as usize) << 20,
            max_render_pixels: u64::from(self.max_megapixels) * 1_000_000,
            request_timeout: std::time::Duration::from_secs_f64(self.request_timeout),
        }
    }
}

impl ShaderArgs {
    fn into_config(self) -> cmd::shader::Config {
        cmd::shader::Config {
            texture: self.texture,
            output: self.output,
            lang: self.lang,
            entry: self.entry,
            binding: if self.bind {
                pistex::shader::Binding::Bound
            } else {
                pistex::shader::Binding::Baked
            },
        }
    }
}

impl RenderArgs {
    fn into_config(self, verbose: bool) -> cmd::render::Config {
        cmd::render::Config {
            texture: self.texture,
            output: self.output,
            raster: self.raster.into_config(),
            origin: self.origin.unwrap_or([0.0, 0.0]),
            scale: self.scale.unwrap_or(1.0),
            z: self.z,
            gpu: self.gpu,
            antialias: !self.no_aa,
            tileable: self.tileable,
            map: self.map,
            maps: self.maps.map(|list| cmd::MapsConfig {
                list,
                packs: self.packs,
                format: self.map_format.into(),
                strength: self.normal_strength,
                convention: self.normal_convention,
            }),
            verbose,
        }
    }
}

/// `NAME=PATH` of `analyze --map`.
fn map_arg(s: &str) -> Result<(String, PathBuf), String> {
    let (name, path) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}` is not NAME=PATH (e.g. height=rock_h.png)"))?;
    if !pistex::MapInfo::is_valid_name(name) {
        return Err(format!(
            "map name `{name}` is not 1 to 32 ASCII letters, digits, '_' or '-'"
        ));
    }
    if path.is_empty() {
        return Err(format!("map `{name}` has no file after '='"));
    }
    Ok((name.to_owned(), PathBuf::from(path)))
}

/// `--normal-convention`.
fn convention(s: &str) -> Result<pistex::NormalConvention, String> {
    pistex::NormalConvention::parse(s).ok_or_else(|| format!("`{s}` is not opengl or directx"))
}

impl MorphArgs {
    fn into_config(self) -> Result<cmd::morph::Config> {
        let mode = match (self.t, self.frames) {
            (Some(t), None) => cmd::morph::Mode::At(t),
            (None, Some(frames)) => cmd::morph::Mode::Strip {
                frames,
                size: self.frame_size,
            },
            _ => bail!("give either -t T (a model) or --frames N (a strip)"),
        };
        Ok(cmd::morph::Config {
            a: self.a,
            b: self.b,
            output: self.output,
            mode,
        })
    }
}

impl AnalysisFlags {
    fn into_params(self) -> Result<pistex::AnalysisParams> {
        let mut p = match &self.params {
            Some(path) => read_params(path)?,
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
        if let Some(n) = self.noise {
            p.noise = n;
        }
        if let Some(e) = self.estimator {
            p.estimator = e.into();
        }
        if let Some(k) = self.harmonics {
            p.harmonics = k;
        }
        if self.isotropic {
            p.harmonics = 0;
        }
        if let Some(n) = self.histogram_iterations {
            p.histogram_iterations = n;
        }
        if self.no_window {
            p.window = pistex::Window::None;
        }
        if let Some(s) = self.structure {
            p.structure = s.into();
        }
        if let Some(n) = self.structure_size {
            p.structure_size = n;
        }
        p.validate().context("invalid analysis parameters")?;
        Ok(p)
    }
}

/// The analysis parameters of the TOML file `path` (`--params`); a syntax error names its line
/// and column.
fn read_params(path: &std::path::Path) -> Result<pistex::AnalysisParams> {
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
    })
}

impl RasterFlags {
    fn into_config(self) -> cmd::RasterConfig {
        cmd::RasterConfig {
            size: self.size,
            png: PngOptions {
                depth: match self.depth {
                    DepthArg::Eight => Depth::Eight,
                    DepthArg::Sixteen => Depth::Sixteen,
                },
                compression: self.compression.into(),
            },
            max_pixels: u64::from(self.max_megapixels) * 1_000_000,
        }
    }
}

// Value parsers: clap calls them on the flag's text, so a malformed or out-of-range value is a
// usage error (exit 2) with clap's message, like any other.

/// A value parser that accepts the `names` of a type with `FromStr` (the shader's languages and
/// entries), listing them in `--help`.
fn names<T>(names: &'static [&'static str]) -> impl TypedValueParser<Value = T>
where
    T: std::str::FromStr + Clone + Send + Sync + 'static,
    T::Err: std::fmt::Display,
{
    PossibleValuesParser::new(names).try_map(|s| s.parse::<T>().map_err(|e| e.to_string()))
}

/// `512` or `512x256`, each side 1..=65536.
fn size(s: &str) -> Result<[u32; 2], String> {
    let parts: Vec<&str> = s.split(['x', 'X']).collect();
    let side = |p: &str| -> Result<u32, String> {
        let v: u64 = p
            .trim()
            .parse()
            .map_err(|_| format!("{s:?} is not W or WxH in pixels"))?;
        if !(1..=65536).contains(&v) {
            return Err(format!("{s}: each side must be within 1..=65536 px"));
        }
        Ok(v as u32)
    };
    match parts.as_slice() {
        [w] => side(w).map(|w| [w, w]),
        [w, h] => Ok([side(w)?, side(h)?]),
        _ => Err(format!("{s:?} is not W or WxH in pixels")),
    }
}

/// [`size`] of at most 64 megapixels (the scene).
fn scene_size(s: &str) -> Result<[u32; 2], String> {
    let v = size(s)?;
    if u64::from(v[0]) * u64::from(v[1]) > 64 << 20 {
        return Err(format!("{s} is more than 64 megapixels"));
    }
    Ok(v)
}

/// `X,Y` in exemplar pixels, each a [`coordinate`].
fn origin(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [x, y] = parts.as_slice() else {
        return Err(format!("{s:?} is not X,Y"));
    };
    Ok([coordinate(x)?, coordinate(y)?])
}

/// A finite number within ±1e30 (exemplar pixels).
fn coordinate(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !(v.is_finite() && v.abs() <= pistex::Frame::MAX_COORDINATE) {
        return Err(format!("{s} is not a finite number within ±1e30"));
    }
    Ok(v)
}

/// A finite number > 0.
fn positive(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("{s} is not a finite number > 0"));
    }
    Ok(v)
}

/// [`positive`] as `f32`.
fn positive_f32(s: &str) -> Result<f32, String> {
    let v = positive(s)?;
    if v > f64::from(f32::MAX) {
        return Err(format!("{s} is too large"));
    }
    Ok(v as f32)
}

/// A finite number.
fn finite_f64(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !v.is_finite() {
        return Err(format!("{s} is not finite"));
    }
    Ok(v)
}

/// A finite number >= 0 that fits an `f32`.
fn non_negative_f32(s: &str) -> Result<f32, String> {
    let v = finite_f64(s)?;
    if !(0.0..=f64::from(f32::MAX)).contains(&v) {
        return Err(format!("{s} is outside 0..=3.4e38"));
    }
    Ok(v as f32)
}

/// A number in `0..=1`.
fn unit_interval(s: &str) -> Result<f32, String> {
    let v: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !(0.0..=1.0).contains(&v) {
        return Err(format!("{s} is outside 0..=1"));
    }
    Ok(v)
}

/// Seconds within 0.1..=86400.
fn timeout(s: &str) -> Result<f64, String> {
    let v = positive(s)?;
    if !(0.1..=86400.0).contains(&v) {
        return Err(format!("{s} is outside 0.1..=86400 seconds"));
    }
    Ok(v)
}

/// `gltf --size`: a multiple of 64 within 64..=8192 (the textures tile on a repeating sampler).
fn gltf_size(s: &str) -> Result<u32, String> {
    let v: u32 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number"))?;
    if !(64..=8192).contains(&v) || !v.is_multiple_of(64) {
        let lo = (v / 64 * 64).clamp(64, 8192);
        let hi = (v.div_ceil(64) * 64).clamp(64, 8192);
        let near = if lo == hi {
            format!("{lo}")
        } else {
            format!("{lo} or {hi}")
        };
        return Err(format!(
            "{v} is not a multiple of 64 within 64..=8192, which the textures need to tile on the repeating sampler (try {near})"
        ));
    }
    Ok(v)
}

/// The table of map names for `analyze --help` (README, "Map names").
fn map_names_help() -> String {
    let mut out = String::from(
        "Map names (any case; an alias is stored as its name; any other name is kept as a custom map that `render --maps` writes and nothing else uses):\n",
    );
    for m in pistex::MAP_NAMES {
        let aliases = if m.aliases.is_empty() {
            String::new()
        } else {
            format!(" (also {})", m.aliases.join(", "))
        };
        out.push_str(&format!(
            "  {}{aliases}: {}; {}.\n",
            m.name, m.meaning, m.used_by
        ));
    }
    out
}

/// An even tile edge in 8..=2048.
fn tile_size(s: &str) -> Result<u32, String> {
    let v: u32 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number"))?;
    let dims = pistex::noise::Dims::Two;
    if !dims.is_valid_tile_size(v) {
        return Err(format!("{v} is not one of the {}", dims.tile_sizes()));
    }
    Ok(v)
}

/// `B=G,B=G,…`: band indices and gains ≥ 0.
fn band_gains(s: &str) -> Result<BandGains, String> {
    s.split(',')
        .map(|item| {
            let (b, g) = item
                .split_once('=')
                .ok_or_else(|| format!("{item:?}: expected BAND=GAIN"))?;
            let band = b
                .trim()
                .parse()
                .map_err(|_| format!("{item:?}: band {b:?} is not a whole number"))?;
            let gain: f32 = g
                .trim()
                .parse()
                .map_err(|_| format!("{item:?}: gain {g:?} is not a number"))?;
            if !(gain.is_finite() && gain >= 0.0) {
                return Err(format!("{item:?}: gain {gain} is not a finite number >= 0"));
            }
            Ok((band, gain))
        })
        .collect::<Result<_, _>>()
        .map(BandGains)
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
        assert_eq!(size("512").ok(), Some([512, 512]), "square");
        assert_eq!(size("640x480").ok(), Some([640, 480]), "rectangle");
        assert!(size("0").is_err(), "zero");
        assert!(size("1000000x2").is_err(), "absurd");
        assert!(size("12x").is_err(), "half");
        assert_eq!(origin("-3.5,2").ok(), Some([-3.5, 2.0]), "origin");
        assert!(origin("nan,0").is_err(), "nan origin");
        assert!(origin("x,1").is_err(), "not a number");
        assert!(positive("-2").is_err() && positive("nan").is_err(), "scale");
        assert!(scene_size("10000x10000").is_err(), "scene over 64 MP");
    }

    #[test]
    fn malformed_flags_are_usage_errors() {
        for args in [
            &["pistex", "render", "m.json", "-o", "o.png", "--size", "0"][..],
            &["pistex", "render", "m.json", "-o", "o.png", "--size", "abc"],
            &[
                "pistex", "render", "m.json", "-o", "o.png", "--origin", "x,1",
            ],
            &[
                "pistex", "render", "m.json", "-o", "o.png", "--scale", "nan",
            ],
            &["pistex", "render", "m.json", "-o", "o.png", "--scale", "-2"],
            &["pistex", "render", "m.json", "-o", "o.png", "--depth", "12"],
            &[
                "pistex",
                "analyze",
                "p.png",
                "-o",
                "m.json",
                "--tile-size",
                "7",
            ],
            &["pistex", "shader", "m.json", "-o", "s", "--lang", "cuda"],
            &["pistex", "morph", "a", "b", "-o", "m", "-t", "1.5"],
            &["pistex", "edit", "a", "-o", "m", "--band-gain", "0=-1"],
        ] {
            let err = Cli::try_parse_from(args).expect_err("must be refused");
            assert_eq!(err.exit_code(), 2, "{args:?}: {err}");
        }
    }
}
