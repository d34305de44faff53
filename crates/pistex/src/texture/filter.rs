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
        // Each band's own tile variance: a tileable texture's bands read tiles of their own.
        let sigma2: Vec<f64> = (0..self.bands)
            .map(|i| self.band_tile(i).variance())
            .collect();
        let detail = self
            .structure
            .as_ref()
            .map(|s| s.layer.removed_variance(footprint));
        if fade_gains && let Some(s) = &mut out.structure {
            s.lod = s.layer.lod(footprint);
        }
        for (c, ch) in out.channels.iter_mut().enumerate() {
            // The detail the structure layer's mips and fade take away (docs/FORMAT.md §9).
            let mut removed = detail
                .as_ref()
                .map_or(0.0, |d| d.get(c).copied().unwrap_or(0.0));
            for (i, g) in ch.gains.iter_mut().enumerate() {
                let f = band_fade(i as u32, footprint);
                removed += f64::from(*g).powi(2) * sigma2[i] * (1.0 - f64::from(f * f));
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
        if fade_gains {
            // The solid texture of the faded bands (a zoomed-out slice): stored 3D gains faded
            // alike, or the refit of the faded 2D gains (docs/FORMAT.md §7b).
            let mut basis = (*self.solid_basis).clone();
            for source in &mut basis {
                for (i, g) in source.gains_mut().iter_mut().enumerate() {
                    *g *= band_fade(i as u32, footprint);
                }
            }
            out.solid_basis = Arc::new(basis);
            out.solid = Arc::new(OnceLock::new());
        }
        out
    }
}

/// A texture pre-filtered at footprints `2^(k/2)` exemplar pixels, `k = 0, 1, …` until every band
/// has faded: the anti-aliasing of [`Texture::filtered`] for renderers whose pixel footprint varies
/// from pixel to pixel (a ray caster, a perspective view). An evaluation at footprint `f` blends
/// the two levels around it linearly in `log2 f`; `f ≤ 1` is the texture itself.
#[derive(Clone, Debug)]
pub struct FilteredLevels {
    levels: Vec<Texture>,
}

impl Texture {
    /// This texture filtered at every level of [`FilteredLevels`] (cheap: the tiles are shared;
    /// each level's solid data is built on its first 3D evaluation).
    #[must_use]
    pub fn filtered_levels(&self) -> FilteredLevels {
        // Band i is gone at a footprint of 2^(i+1): levels up to that of the coarsest band.
        let last = 2 * (self.bands + 1);
        let levels = (0..=last)
            .map(|k| {
                if k == 0 {
                    self.clone()
                } else {
                    self.filtered(2f32.powf(k as f32 / 2.0))
                }
            })
            .collect();
        FilteredLevels { levels }
    }
}

impl FilteredLevels {
    /// The two levels around footprint `f` and the weight of the second.
    fn around(&self, footprint: f32) -> (&Texture, &Texture, f32) {
        let last = self.levels.len() - 1;
        let x = if footprint > 1.0 {
            2.0 * footprint.log2()
        } else {
            0.0
        };
        if x.is_nan() || x >= last as f32 {
            return (&self.levels[last], &self.levels[last], 0.0);
        }
        let k = x as usize;
        (&self.levels[k], &self.levels[k + 1], x - k as f32)
    }

    /// The texture at `p` for a pixel of `footprint` exemplar pixels.
    #[must_use]
    pub fn eval(&self, p: impl super::Point<2>, footprint: f32) -> [f32; 3] {
        let (a, b, t) = self.around(footprint);
        blend(a.eval(p), || b.eval(p), t)
    }

    /// The solid texture at `p` for a pixel of `footprint` exemplar pixels.
    #[must_use]
    pub fn eval_3d(&self, p: impl super::Point<3>, footprint: f32) -> [f32; 3] {
        let (a, b, t) = self.around(footprint);
        blend(a.eval_3d(p), || b.eval_3d(p), t)
    }
}

/// `(1 − t)·a + t·b`, evaluating `b` only when it is needed.
fn blend(a: [f32; 3], b: impl FnOnce() -> [f32; 3], t: f32) -> [f32; 3] {
    if t <= 0.0 {
        return a;
    }
    let b = b();
    [0, 1, 2].map(|k| (1.0 - t) * a[k] + t * b[k])
}

#[cfg(test)]
mod tests {
    use super::super::Output;
    use crate::histogram::TransferCurve;
    use crate::model::{Model, Transfer};
    use crate::noise::Tiling;
    use crate::texture::Texture;

    /// A footprint picks the levels `2·log2(f)` falls between, with its fractional part as the
    /// weight; footprints up to one pixel are the unfiltered texture.
    #[test]
    fn levels_are_blended_by_the_log_of_the_footprint() {
        let q = [0.0f32, 0.05, 0.2, 0.5, 0.9, 1.6];
        let mut m = Model::noise(3, 32, Tiling::Periodic, vec![1.0, 0.8, 0.6, 0.4]);
        m.channels[0].transfer = Transfer::Quantiles(q.to_vec());
        let t = Texture::from_model(m).expect("valid model");
        let levels = t.filtered_levels();
        for p in [[3.3f32, 7.1], [-20.5, 4.25], [11.0, -9.75]] {
            assert_eq!(levels.eval(p, 0.5), t.eval(p), "footprint 1/2 at {p:?}");
            assert_eq!(levels.eval(p, 1.0), t.eval(p), "footprint 1 at {p:?}");
            assert_eq!(
                levels.eval(p, 4.0),
                t.filtered(4.0).eval(p),
                "footprint 4 at {p:?}"
            );
            // 2·log2(2√2) = 3 exactly.
            let f = 2.0 * std::f32::consts::SQRT_2;
            let (a, b) = (t.filtered(f).eval(p), levels.eval(p, f));
            for k in 0..3 {
                assert!(
                    (a[k] - b[k]).abs() < 1e-5,
                    "footprint 2√2 at {p:?}: {a:?} vs {b:?}"
                );
            }
            // Between levels 4 and 5 (footprints 4 and 4√2), at weight 1/2.
            let (lo, hi) = (
                t.filtered(4.0).eval(p),
                t.filtered(4.0 * std::f32::consts::SQRT_2).eval(p),
            );
            let mid = levels.eval(p, 4.0 * 2f32.powf(0.25));
            for k in 0..3 {
                let want = 0.5 * (lo[k] + hi[k]);
                assert!(
                    (mid[k] - want).abs() < 1e-5,
                    "between levels at {p:?}: {mid:?} vs {want}"
                );
            }
        }
    }

    #[test]
    fn removed_variance_is_that_of_the_faded_amplitudes() {
        // Footprint 6 px: bands 0 and 1 (1 and 2 px per coefficient) go, band 2 (4 px) is faded to
        // amplitude 2 − 6/4 = 0.5 and so loses 1 − 0.5² of its variance, band 3 (8 px) stays
        // (docs/METHOD.md §11). The curve must be averaged over exactly that much variance, in z.
        // Taking 1 − f instead of 1 − f² moves the curve by 1.2e-4 at z = −2.9.
        let q = [0.0f32, 0.05, 0.2, 0.5, 0.9, 1.6];
        let mut m = Model::noise(3, 32, Tiling::Periodic, vec![1.0, 0.8, 0.6, 0.4]);
        m.channels[0].transfer = Transfer::Quantiles(q.to_vec());
        let t = Texture::from_model(m).expect("valid model");
        let s2 = t.noise_variance();
        let sigma_m2 = s2 * (1.0 + 0.64 + 0.36 + 0.16);
        let removed = s2 * (1.0 + 0.64 + 0.36 * (1.0 - 0.25)) / sigma_m2;
        let want = TransferCurve::new(&q).smoothed(removed);
        let f = t.filtered(6.0);
        let Output::Curve(have) = &f.channels[0].output else {
            panic!("a quantile channel keeps a curve");
        };
        for k in -30..=30 {
            let z = k as f32 * 0.1;
            assert!(
                (have.eval(z) - want.eval(z)).abs() < 1e-5,
                "z = {z}: {} against {}",
                have.eval(z),
                want.eval(z)
            );
        }
    }
}
