//! Anti-aliasing by frequency clamping (docs/METHOD.md §11): bands finer than a pixel's footprint
//! fade out, and the histogram curve is averaged over the detail they took away.

use std::sync::{Arc, OnceLock};

use super::{Frame, Output, Texture, active_bands};

/// The share of band `i` kept for a pixel footprint of `footprint` exemplar pixels (0: no
/// filtering): whole while the footprint is at most one tile coefficient of the band (`2^i` px),
/// fading linearly to nothing at two. The rule of [`Texture::eval_filtered`] and of the shader. A
/// negative or NaN footprint filters nothing (1); an infinite one removes every band (0).
#[must_use]
pub fn band_fade(i: u32, footprint: f32) -> f32 {
    if footprint.is_nan() || footprint <= 0.0 {
        return 1.0;
    }
    let spacing = (1u32 << i.min(31)) as f32;
    (2.0 - footprint / spacing).clamp(0.0, 1.0)
}

impl Texture {
    /// The texture a frame renders: [`Self::filtered`] at the frame's pixel footprint when it
    /// zooms out with anti-aliasing on, `None` (this texture) otherwise.
    #[must_use]
    pub fn for_frame(&self, frame: &Frame) -> Option<Texture> {
        let footprint = (1.0 / frame.scale) as f32;
        (frame.antialias && footprint > 1.0).then(|| self.filtered(footprint))
    }

    /// The texture as pixels of `footprint` exemplar pixels see it (frequency clamping, Norton et
    /// al. 1982): band `i` is scaled by [`band_fade`]`(i, footprint)`, and the variance `v` taken
    /// away (in units of the channel's σ) is put back into the histogram map as its average over the
    /// missing detail, `S_v(z) = E[S(z + √v·u)]`, `u ~ N(0, 1)`, sampled at the knots. So a zoomed-out
    /// render keeps the photo's mean and contrast instead of the mapped filtered noise's.
    #[must_use]
    pub fn filtered(&self, footprint: f32) -> Texture {
        self.filter(footprint, true)
    }

    /// [`Self::filtered`] without fading the bands: only the histogram curves are averaged over
    /// the detail a footprint of `footprint` removes. For shaders that fade the bands themselves
    /// per pixel (the fragment entry's `eval_filtered`): upload this texture's
    /// [`Self::shader_words`] for a view whose pixels have that footprint, and the shader renders
    /// what [`Self::filtered`] renders on the CPU.
    #[must_use]
    pub fn filtered_curves(&self, footprint: f32) -> Texture {
        self.filter(footprint, false)
    }

    fn filter(&self, footprint: f32, fade_gains: bool) -> Texture {
        let mut out = self.clone();
        let sigma2 = self.tile.variance();
        for ch in &mut out.channels {
            let mut removed = 0.0f64;
            for (i, g) in ch.gains.iter_mut().enumerate() {
                let f = band_fade(i as u32, footprint);
                removed += f64::from(*g).powi(2) * sigma2 * (1.0 - f64::from(f * f));
                if fade_gains {
                    *g *= f;
                }
            }
            if let Output::Curve(curve) = &ch.output
                && removed > 0.0
            {
                ch.output = Output::Curve(curve.smoothed(removed));
            }
        }
        out.active = active_bands(&out.channels, out.bands);
        out.solid = Arc::new(OnceLock::new());
        out
    }
}
