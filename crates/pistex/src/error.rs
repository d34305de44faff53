//! Errors of the library.

/// Everything that can go wrong in analysis, model loading and evaluation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    // --- the example image ---
    /// The example is smaller than analysis needs.
    #[error("example is {width}x{height} px; analysis needs at least {min}x{min}")]
    ExampleTooSmall {
        /// Width of the example in pixels.
        width: u32,
        /// Height of the example in pixels.
        height: u32,
        /// Smallest accepted edge in pixels.
        min: u32,
    },
    /// The pixel buffer does not hold `width · height` pixels.
    #[error("example buffer holds {len} pixels; {width}x{height} needs {expected}")]
    ExampleSize {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Pixels the buffer holds.
        len: usize,
        /// Pixels expected.
        expected: usize,
    },
    /// A pixel is NaN or infinite.
    #[error("example pixel ({x}, {y}) is not a finite number")]
    NonFinitePixel {
        /// Column of the pixel.
        x: u32,
        /// Row of the pixel.
        y: u32,
    },
    /// The image could not be decoded.
    #[cfg(feature = "image")]
    #[error("cannot decode image")]
    Image(#[from] image::ImageError),
    /// The file could not be read.
    #[error("cannot read file")]
    Io(#[from] std::io::Error),

    // --- parameters ---
    /// A parameter is out of range.
    #[error("parameter `{name}` = {value} is outside {range}")]
    InvalidParam {
        /// The parameter's name.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// The accepted range, in words.
        range: &'static str,
    },
    /// More bands were asked for than the example's size supports.
    #[error("{bands} bands asked for, but a {width}x{height} example supports at most {max}")]
    TooManyBands {
        /// Bands asked for.
        bands: u32,
        /// Most bands the example supports.
        max: u32,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },

    // --- the model file ---
    /// The model file is not valid JSON of the right shape.
    #[error("model file is not valid")]
    Model(#[from] serde_json::Error),
    /// The model declares a format this version cannot read.
    #[error("model format {found} is not supported (this pistex reads formats 1 to {supported})")]
    UnsupportedFormat {
        /// The `format` field found.
        found: u32,
        /// The format this version reads.
        supported: u32,
    },
    /// A field of the model has an invalid value.
    #[error("model field `{field}` {problem}")]
    InvalidModel {
        /// Path of the field, e.g. `channels[1].weights[3]`.
        field: String,
        /// What is wrong with it.
        problem: String,
    },

    /// A material model (several maps, [`crate::Material`]) was given where a single-photo model
    /// is needed.
    #[error(
        "the model is a material of {maps} maps; {what} takes a single-photo model (pistex::Material evaluates materials)"
    )]
    MaterialModel {
        /// The material's map count.
        maps: usize,
        /// What needed a single-photo model.
        what: &'static str,
    },

    /// The model has a structure layer (format 4), which this operation does not take.
    #[error(
        "the model has a structure layer (format 4); {what} takes only models without one (analyse with `--structure off`)"
    )]
    StructuredModel {
        /// What needed a model without the layer.
        what: &'static str,
    },

    // --- material maps ---
    /// The maps of a material are not all the same size, or not a valid set.
    #[error("map `{name}` {problem}")]
    InvalidMap {
        /// The map's name.
        name: String,
        /// What is wrong with it.
        problem: String,
    },

    // --- shaders and the GPU ---
    /// naga rejected a shader module, or a language cannot have the requested entry point.
    #[error("shader: {0}")]
    Shader(String),
    /// The GPU renderer failed (no adapter, device lost, …).
    #[error("GPU: {what}")]
    Gpu {
        /// What failed.
        what: String,
        /// The error wgpu reported, where there is one.
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
