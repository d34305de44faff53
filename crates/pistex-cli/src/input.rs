//! Reading photos and model files, with clear errors that name the file.

use std::path::Path;

use anyhow::{Context, Result};
use pistex::Example;

/// Largest model file read, in bytes: real models are a few kilobytes.
const MAX_MODEL_BYTES: u64 = 16 << 20;

/// Decodes a photo with bounded memory (`Example::open`: at most 32768 px a side and 2 GiB of
/// decoder allocations).
pub(crate) fn read_photo(path: &Path) -> Result<Example> {
    Example::open(path).with_context(|| format!("failed to read photo {}", path.display()))
}

/// [`read_photo`] of an uploaded file's bytes; `name` is the file name the errors give.
pub(crate) fn read_photo_bytes(bytes: &[u8], name: &str) -> Result<Example> {
    Example::decode(bytes).with_context(|| format!("failed to read photo {name}"))
}

/// Reads and validates a model file (a photo's or a material's).
pub(crate) fn read_model(path: &Path) -> Result<pistex::Model> {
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
    pistex::Model::from_json(&text).with_context(context)
}
