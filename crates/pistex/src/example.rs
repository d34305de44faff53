//! The example image handed to analysis.

use crate::error::{Error, Result};

/// An example photograph: `width × height` RGB pixels, row-major, values as stored in the file
/// (for 8- and 16-bit images: the encoded value divided by 255 or 65535, so sRGB-encoded for
/// ordinary photos). pistex does not convert colour spaces: the texture reproduces the values it
/// was given.
#[derive(Clone, Debug, PartialEq)]
pub struct Example {
    width: u32,
    height: u32,
    pixels: Vec<[f32; 3]>,
}

impl Example {
    /// An example from RGB pixels.
    ///
    /// # Errors
    /// [`Error::ExampleSize`] if `pixels.len() != width · height`; [`Error::NonFinitePixel`] for a
    /// NaN or infinite value.
    pub fn from_rgb(width: u32, height: u32, pixels: Vec<[f32; 3]>) -> Result<Self> {
        let expected = width as usize * height as usize;
        if pixels.len() != expected {
            return Err(Error::ExampleSize {
                width,
                height,
                len: pixels.len(),
                expected,
            });
        }
        if let Some(i) = pixels.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(Error::NonFinitePixel {
                x: (i % width as usize) as u32,
                y: (i / width as usize) as u32,
            });
        }
        Ok(Self {
            width,
            height,
            pixels,
        })
    }

    /// An example from grey values.
    ///
    /// # Errors
    /// As [`Self::from_rgb`].
    pub fn from_luma(width: u32, height: u32, values: &[f32]) -> Result<Self> {
        Self::from_rgb(width, height, values.iter().map(|&v| [v; 3]).collect())
    }

    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The pixels, row-major.
    #[must_use]
    pub fn pixels(&self) -> &[[f32; 3]] {
        &self.pixels
    }
}

#[cfg(feature = "image")]
impl Example {
    /// An example from any decoded image: grey, grey + alpha, RGB or RGBA, 8-bit, 16-bit or float.
    /// Alpha is ignored.
    ///
    /// # Errors
    /// [`Error::NonFinitePixel`] for a NaN or infinite value in a float image.
    pub fn from_image(image: &image::DynamicImage) -> Result<Self> {
        let rgb = image.to_rgb32f();
        let (w, h) = rgb.dimensions();
        Self::from_rgb(w, h, rgb.pixels().map(|p| p.0).collect())
    }
}
