//! What every statistic of an image needs first: its size checked and its luminance.

use crate::error::{Error, Result};

/// Checks that `pixels` holds a `width × height` image with at least one pixel.
pub(super) fn check_size(pixels: &[[f32; 3]], width: u32, height: u32) -> Result<()> {
    let expected = u64::from(width) * u64::from(height);
    if pixels.is_empty() || pixels.len() as u64 != expected {
        return Err(Error::ExampleSize {
            width,
            height,
            len: pixels.len(),
            expected: usize::try_from(expected).unwrap_or(usize::MAX),
        });
    }
    Ok(())
}

/// Rec. 709 luma weights applied to the stored (encoded) values.
pub(crate) const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// Luminance of every pixel.
#[must_use]
pub fn luminance(pixels: &[[f32; 3]]) -> Vec<f64> {
    pixels
        .iter()
        .map(|p| LUMA[0] * f64::from(p[0]) + LUMA[1] * f64::from(p[1]) + LUMA[2] * f64::from(p[2]))
        .collect()
}
