//! A raster view of a texture.

use crate::error::{Error, Result};

/// A raster view of a texture: which part of the plane, at what resolution.
///
/// Output pixel `(i, j)` shows the texture at `origin + ((i + 0.5)/scale, (j + 0.5)/scale)` exemplar
/// pixels: with `origin = [0, 0]` and `scale = 1`, the render lines up pixel for pixel with the example.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Exemplar coordinates of the output's top-left corner.
    pub origin: [f64; 2],
    /// Output pixels per exemplar pixel (> 0; below 1 zooms out).
    pub scale: f64,
    /// Output width in pixels (≥ 1).
    pub width: u32,
    /// Output height in pixels (≥ 1).
    pub height: u32,
    /// `Some(z)` renders the plane at depth `z` (exemplar pixels) of the solid texture.
    pub z: Option<f64>,
    /// Anti-aliasing by frequency clamping when zooming out (`scale < 1`): see
    /// [`crate::Texture::filtered`]. On by default.
    pub antialias: bool,
}

impl Frame {
    /// A `width × height` frame at origin 0, scale 1, in 2D.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            origin: [0.0, 0.0],
            scale: 1.0,
            width,
            height,
            z: None,
            antialias: true,
        }
    }

    /// Sets [`Self::origin`].
    #[must_use]
    pub fn with_origin(mut self, origin: [f64; 2]) -> Self {
        self.origin = origin;
        self
    }

    /// Sets [`Self::scale`].
    #[must_use]
    pub fn with_scale(mut self, scale: f64) -> Self {
        self.scale = scale;
        self
    }

    /// Sets [`Self::antialias`].
    #[must_use]
    pub fn with_antialias(mut self, antialias: bool) -> Self {
        self.antialias = antialias;
        self
    }

    /// Sets [`Self::z`].
    #[must_use]
    pub fn with_z(mut self, z: Option<f64>) -> Self {
        self.z = z;
        self
    }

    /// Largest frame [`crate::Texture::render`] renders into one buffer (3 GiB of RGB `f32`).
    pub const MAX_BUFFER_PIXELS: u64 = 1 << 28;

    /// Largest exemplar coordinate a frame may reach (origin, far corner, depth): beyond it `f32`
    /// coordinates overflow.
    pub const MAX_COORDINATE: f64 = 1e30;

    /// Checks the frame.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] for a zero size, a scale that is not a positive finite number, or an
    /// origin, far corner or depth that is not finite or beyond [`Self::MAX_COORDINATE`].
    pub fn validate(&self) -> Result<()> {
        let invalid = |name, value: f64, range| Error::InvalidParam { name, value, range };
        if self.width == 0 {
            return Err(invalid("width", 0.0, "1.."));
        }
        if self.height == 0 {
            return Err(invalid("height", 0.0, "1.."));
        }
        if !(self.scale.is_finite() && self.scale > 0.0) {
            return Err(invalid("scale", self.scale, "finite numbers > 0"));
        }
        let within = |v: f64| v.is_finite() && v.abs() <= Self::MAX_COORDINATE;
        let range = "finite numbers within ±1e30";
        for v in self.origin {
            if !within(v) {
                return Err(invalid("origin", v, range));
            }
        }
        let extent = f64::from(self.width.max(self.height)) / self.scale;
        if !within(self.origin[0].abs().max(self.origin[1].abs()) + extent) {
            return Err(invalid(
                "scale",
                self.scale,
                "values that keep the frame within ±1e30",
            ));
        }
        if let Some(z) = self.z
            && !within(z)
        {
            return Err(invalid("z", z, range));
        }
        Ok(())
    }

    /// Checks that `out` holds whole rows of this (valid) frame: what `render_rows` writes into.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] for the frame (see [`Self::validate`]) or for `out`.
    pub fn validate_rows(&self, out: &[[f32; 3]]) -> Result<()> {
        self.validate()?;
        if !out.len().is_multiple_of(self.width as usize) {
            return Err(Error::InvalidParam {
                name: "out",
                value: out.len() as f64,
                range: "whole rows of the frame's width",
            });
        }
        Ok(())
    }

    /// Checks that the whole frame fits one buffer ([`Self::MAX_BUFFER_PIXELS`]) and returns its
    /// pixel count.
    ///
    /// # Errors
    /// [`Self::validate_buffer`] for a 2D frame: also [`Error::InvalidParam`] for a slice of the
    /// solid texture (`z`), for what only the 2D texture has (gradients).
    ///
    /// # Errors
    /// As [`Self::validate_buffer`], and for a frame with `z`.
    pub fn validate_planar_buffer(&self) -> Result<usize> {
        if let Some(z) = self.z {
            return Err(Error::InvalidParam {
                name: "z",
                value: z,
                range: "none: gradients are of the 2D texture",
            });
        }
        self.validate_buffer()
    }

    /// [`Error::InvalidParam`] for the frame (see [`Self::validate`]) or a frame too large.
    pub fn validate_buffer(&self) -> Result<usize> {
        self.validate()?;
        let pixels = u64::from(self.width) * u64::from(self.height);
        if pixels > Self::MAX_BUFFER_PIXELS {
            return Err(Error::InvalidParam {
                name: "frame",
                value: pixels as f64,
                range: "at most 2^28 pixels in one buffer (render_rows streams larger frames)",
            });
        }
        Ok(pixels as usize)
    }
}
