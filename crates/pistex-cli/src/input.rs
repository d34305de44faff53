//! Reading photos and model files, with clear errors that name the file.

use std::path::Path;

use anyhow::{Context, Result};
use pistex::{Example, Texture};

/// Largest model file read, in bytes: real models are a few kilobytes.
const MAX_MODEL_BYTES: u64 = 16 << 20;

/// Decodes a photo with bounded memory: at most 32768 px a side and 2 GiB of allocations.
pub(crate) fn read_photo(path: &Path) -> Result<Example> {
    let context = || format!("failed to read photo {}", path.display());
    let reader = image::ImageReader::open(path)
        .with_context(context)?
        .with_guessed_format()
        .with_context(context)?;
    decode(reader).with_context(context)
}

/// [`read_photo`] of an uploaded file's bytes; `name` is the file name the errors give.
pub(crate) fn read_photo_bytes(bytes: &[u8], name: &str) -> Result<Example> {
    let context = || format!("failed to read photo {name}");
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .with_context(context)?;
    decode(reader).with_context(context)
}

fn decode<R: std::io::BufRead + std::io::Seek>(
    mut reader: image::ImageReader<R>,
) -> Result<Example> {
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(32768);
    limits.max_image_height = Some(32768);
    limits.max_alloc = Some(2 << 30);
    reader.limits(limits);
    let image = reader.decode()?;
    Ok(Example::from_image(&image)?)
}

/// Reads and validates a model file.
pub(crate) fn read_texture(path: &Path) -> Result<Texture> {
    let context = || format!("failed to read model {}", path.display());
    let meta = std::fs::metadata(path).with_context(context)?;
    if meta.len() > MAX_MODEL_BYTES {
        anyhow::bail!(
            "failed to read model {}: file is {} bytes; model files are at most {} bytes",
            path.display(),
            meta.len(),
            MAX_MODEL_BYTES
        );
    }
    let text = std::fs::read_to_string(path).with_context(context)?;
    Texture::from_json(&text).with_context(context)
}
