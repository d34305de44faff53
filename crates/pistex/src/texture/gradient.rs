//! Analytic derivatives of the 2D texture (docs/METHOD.md §17): the value of [`Texture::eval`] and
//! its gradient, through the B-spline, the blend, the transfer curves, the colour rotation and the
//! clamps, for normal maps and for any use that needs slopes without finite differences.

use super::{Frame, Output, Point, Texture, limit_coordinate};
use crate::error::Result;
use crate::noise::{
    SAMPLE_PHASE, Tiling, blended_taps_gradient, cell_with_slopes, split_2d, taps_2d_gradient,
};

/// A colour and its gradient: `value[c]` as [`Texture::eval`] gives it, `gradient[c] = [∂/∂x,
/// ∂/∂y]` of channel `c`, per exemplar pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gradient {
    /// The colour, equal to [`Texture::eval`] at the same point.
    pub value: [f32; 3],
    /// Per channel, `[∂/∂x, ∂/∂y]`.
    pub gradient: [[f32; 2]; 3],
}

impl Texture {
    /// [`Self::eval`] at `p` with its analytic gradient (docs/METHOD.md §17.1).
    ///
    /// The value is [`Self::eval`]'s, bit for bit. The gradient is exact for the function `eval`
    /// computes (up to `f32` rounding): the texture is continuously differentiable except on the
    /// edges of the blending triangles (the blend weights are piecewise affine), where a pixel's
    /// triangle decides, and where a transfer curve or the RGB range clamps, where the gradient is
    /// 0. It costs 1.18× [`Self::eval`] (docs/PERFORMANCE.md, `eval/2d-blend-gradient`).
    #[must_use]
    pub fn eval_with_gradient(&self, p: impl Point<2>) -> Gradient {
        let (z, dz) = self.sums_with_gradient(p.coords());
        self.finish_with_gradient(z, dz)
    }

    /// [`Self::eval_with_gradient`] at the centre of every pixel of a 2D `frame`, row-major, of the
    /// texture the frame renders ([`Self::for_frame`]: anti-aliased when it zooms out), in parallel:
    /// the gradients of the pixels [`Self::render`] gives (to its rounding), for normal maps. Per
    /// exemplar pixel, as `eval_with_gradient`; the GPU's `render_gradient` is its twin.
    ///
    /// # Errors
    /// [`Error::InvalidParam`](crate::Error::InvalidParam) for an invalid frame, a solid one
    /// (`z`) or one beyond [`Frame::MAX_BUFFER_PIXELS`].
    pub fn render_gradient(&self, frame: &Frame) -> Result<Vec<Gradient>> {
        let pixels = frame.validate_planar_buffer()?;
        let filtered = self.for_frame(frame);
        let t = filtered.as_ref().unwrap_or(self);
        let w = frame.width as usize;
        let mut out = vec![
            Gradient {
                value: [0.0; 3],
                gradient: [[0.0; 2]; 3],
            };
            pixels
        ];
        let row = |(r, line): (usize, &mut [Gradient])| {
            let y = frame.origin[1] + (r as f64 + 0.5) / frame.scale;
            for (i, px) in line.iter_mut().enumerate() {
                let x = frame.origin[0] + (i as f64 + 0.5) / frame.scale;
                *px = t.eval_with_gradient([x, y]);
            }
        };
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            out.par_chunks_mut(w).enumerate().for_each(row);
        }
        #[cfg(not(feature = "rayon"))]
        out.chunks_mut(w).enumerate().for_each(row);
        Ok(out)
    }

    /// [`Self::band_noise`] with its gradient: per channel `[v, ∂v/∂x, ∂v/∂y]` (per exemplar pixel).
    pub(crate) fn band_noise_with_gradient(&self, i: usize, p: [f64; 2], s: f64) -> [[f32; 3]; 3] {
        let mut out = [[0.0f32; 3]; 3];
        if !self.active[i] {
            return out;
        }
        let tile = self.band_tile(i);
        let (n, data) = (tile.size(), tile.data());
        let split = split_2d([(p[0] - 0.5) * s, (p[1] - 0.5) * s]);
        let u = split.tile(n);
        let (cx, sx) = cell_with_slopes(u[0] + SAMPLE_PHASE, n);
        let (cy, sy) = cell_with_slopes(u[1] + SAMPLE_PHASE, n);
        let corners = match self.model.tiling {
            Tiling::Blend => Some(split.corners_with_slopes()),
            Tiling::Periodic => None,
        };
        let s = s as f32;
        for (c, ch) in self.channels.iter().enumerate() {
            let Some(&o) = ch.off.get(i) else {
                continue;
            };
            let [v, vx, vy] = match &corners {
                Some((k, dw)) => {
                    blended_taps_gradient(data, n, k, dw, (&cx, &sx), (&cy, &sy), o, ch.key[i])
                }
                None => taps_2d_gradient(data, n, (&cx, &sx), (&cy, &sy), o),
            };
            out[c] = [v, vx * s, vy * s];
        }
        out
    }

    /// [`Self::transfer`] with the chain rule: per channel the value and `[∂/∂x, ∂/∂y]`.
    pub(crate) fn transfer_with_gradient(
        &self,
        z: [f32; 3],
        dz: [[f32; 2]; 3],
    ) -> ([f32; 3], [[f32; 2]; 3]) {
        let mut d = [0.0f32; 3];
        let mut dd = [[0.0f32; 2]; 3];
        for (c, ch) in self.channels.iter().enumerate() {
            let (v, slope) = ch.output.apply_with_slope(z[c]);
            d[c] = v;
            dd[c] = [slope * dz[c][0], slope * dz[c][1]];
        }
        (d, dd)
    }

    /// The channel sums `z_c` at `p` (before the transfer curves) and their gradients.
    fn sums_with_gradient(&self, p: [f64; 2]) -> ([f32; 3], [[f32; 2]; 3]) {
        let p = p.map(limit_coordinate);
        let mut z = [0.0f32; 3];
        let mut dz = [[0.0f32; 2]; 3];
        let mut s = f64::from(self.model.noise.density());
        for i in 0..self.bands {
            let noise = self.band_noise_with_gradient(i, p, s);
            for (c, ch) in self.channels.iter().enumerate() {
                if let Some(&g) = ch.gains.get(i) {
                    // As `eval_filtered` at footprint 0, whose fade is exactly 1.
                    let [v, vx, vy] = noise[c];
                    z[c] += g * v;
                    dz[c][0] += g * vx;
                    dz[c][1] += g * vy;
                }
            }
            s *= 0.5;
        }
        self.add_structure_with_gradient(p, &mut z, &mut dz);
        (z, dz)
    }

    /// [`Self::add_structure`] at the texture's own level of detail with the layer's gradient
    /// added to `dz` (`p` within the coordinate limit).
    #[inline]
    pub(crate) fn add_structure_with_gradient(
        &self,
        p: [f64; 2],
        z: &mut [f32],
        dz: &mut [[f32; 2]],
    ) {
        if let Some(st) = &self.structure {
            st.layer.add_with_gradient(&st.lattice, &st.lod, p, z, dz);
        }
    }

    /// [`Self::finish`] with the chain rule through the transfer curves, the rotation and the
    /// clamp to the RGB range.
    fn finish_with_gradient(&self, z: [f32; 3], dz: [[f32; 2]; 3]) -> Gradient {
        let (d, dd) = self.transfer_with_gradient(z, dz);
        let nc = self.channels.len();
        let rgb = self.basis.correlate(&d[..nc]);
        let mut gradient = [[0.0f32; 2]; 3];
        for (a, g) in self.basis.axes().iter().zip(&dd) {
            for k in 0..3 {
                gradient[k][0] += a[k] * g[0];
                gradient[k][1] += a[k] * g[1];
            }
        }
        let value = match &self.model.rgb_range {
            Some([lo, hi]) => [0, 1, 2].map(|k| {
                if rgb[k] < lo[k] || rgb[k] > hi[k] {
                    gradient[k] = [0.0; 2];
                }
                rgb[k].max(lo[k]).min(hi[k])
            }),
            None => rgb,
        };
        Gradient { value, gradient }
    }
}

impl Output {
    /// [`Self::apply`] and its slope `d value / d z` (0 where clamped).
    #[inline]
    fn apply_with_slope(&self, z: f32) -> (f32, f32) {
        match self {
            Self::Curve(curve) => curve.eval_with_slope(z),
            Self::Gaussian(mean, range) => {
                let v = mean + z;
                match range {
                    Some([lo, hi]) if v < *lo || v > *hi => (v.max(*lo).min(*hi), 0.0),
                    _ => (v, 1.0),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::Tiling;
    use crate::{AnalysisParams, Example, Model};

    fn photo(name: &str) -> Example {
        let path = format!("{}/../../testdata/{name}.png", env!("CARGO_MANIFEST_DIR"));
        Example::from_image(&image::open(&path).expect("test photo")).expect("finite")
    }

    fn texture(name: &str, tiling: Tiling) -> Texture {
        // The Gaussian model: the structure layer's gradient has its own test (structure.rs).
        let params = AnalysisParams::default().with_structure(crate::StructureMode::Off);
        let t = crate::analyze_with(&photo(name), &params).expect("analysis");
        Texture::from_model(Model {
            tiling,
            ..t.model().clone()
        })
        .expect("model")
    }

    /// The central difference of `eval` along `axis` with step `h`, per channel. Between the cells'
    /// boundaries the bands are quadratic in each axis, for which it is exact; what is left is the
    /// transfer curves' and the blend norm's curvature, and the `f32` rounding of `eval`.
    fn central(t: &Texture, p: [f64; 2], axis: usize, h: f64) -> [f32; 3] {
        let (mut a, mut b) = (p, p);
        a[axis] += h;
        b[axis] -= h;
        let (fa, fb) = (t.eval(a), t.eval(b));
        [0, 1, 2].map(|c| ((f64::from(fa[c]) - f64::from(fb[c])) / (2.0 * h)) as f32)
    }

    /// The knot interval of each channel's transfer curve at `p`.
    fn knots(t: &Texture, p: [f64; 2]) -> [i64; 3] {
        let (z, _) = t.sums_with_gradient(p);
        let mut k = [0; 3];
        for (c, ch) in t.channels.iter().enumerate() {
            if let Output::Curve(curve) = &ch.output {
                k[c] = curve.interval(z[c]);
            }
        }
        k
    }

    /// Whether a kink lies within `h` of `p` along an axis: a knot of a transfer curve or a
    /// boundary of a band's spline cells (where the second derivative jumps), or an edge of a
    /// band's blending triangles (where the first does).
    fn near_a_kink(t: &Texture, p: [f64; 2], h: f64) -> bool {
        let steps = [[-h, 0.0], [h, 0.0], [0.0, -h], [0.0, h]].map(|d| [p[0] + d[0], p[1] + d[1]]);
        let mut near = steps.iter().any(|&q| knots(t, q) != knots(t, p));
        let mut s = f64::from(t.model.noise.density());
        for i in 0..t.bands {
            let n = t.band_tile(i).size();
            let at = |q: [f64; 2]| {
                let split = split_2d(q.map(|v| (v - 0.5) * s));
                let mids = split
                    .tile(n)
                    .map(|v| crate::noise::cell(v + SAMPLE_PHASE, n).mid);
                let ids = match t.model.tiling {
                    Tiling::Blend => Some(split.corners().ids),
                    Tiling::Periodic => None,
                };
                (mids, ids)
            };
            let here = at(p);
            near |= steps.iter().any(|&q| at(q) != here);
            s *= 0.5;
        }
        near
    }

    /// The gradient against central differences of `eval` at 1500 points, per channel and axis.
    /// Points within a step of a kink are skipped: of a transfer curve's knot, a spline cell or a
    /// blending triangle (found from the curves, cells and corners), of a clamp (found by two step
    /// sizes disagreeing); the rest must agree to 1e-3 of the gradient's scale.
    /// Returns the fraction of points skipped and the largest relative error.
    fn check(t: &Texture) -> (f64, f64) {
        let (h1, h2) = (1.0 / 128.0, 1.0 / 256.0);
        let mut rng = crate::noise::SplitMix64::new(0x5EED, 3);
        let points: Vec<[f64; 2]> = (0..1500)
            .map(|_| {
                [0, 1]
                    .map(|_| (rng.next_f64() * 80.0 - 40.0) as f32)
                    .map(f64::from)
            })
            .collect();
        // The gradient's scale: its RMS over the points, per channel.
        let grads: Vec<Gradient> = points.iter().map(|&p| t.eval_with_gradient(p)).collect();
        let scale: [f64; 3] = [0, 1, 2].map(|c| {
            let ss: f64 = grads
                .iter()
                .map(|g| {
                    g.gradient[c]
                        .iter()
                        .map(|&v| f64::from(v).powi(2))
                        .sum::<f64>()
                })
                .sum();
            (ss / grads.len() as f64).sqrt().max(1e-6)
        });
        let (mut skipped, mut worst) = (0usize, 0.0f64);
        for (p, g) in points.iter().zip(&grads) {
            assert_eq!(g.value, t.eval(*p), "value at {p:?}");
            let mut errs = Vec::new();
            let mut kink = near_a_kink(t, *p, h1);
            for axis in 0..2 {
                let (d1, d2) = (central(t, *p, axis, h1), central(t, *p, axis, h2));
                for c in 0..3 {
                    let fd = f64::from(d1[c]);
                    if (f64::from(d1[c]) - f64::from(d2[c])).abs() > 2e-3 * scale[c] {
                        kink = true;
                    }
                    errs.push((f64::from(g.gradient[c][axis]) - fd).abs() / scale[c]);
                }
            }
            if kink {
                skipped += 1;
            } else {
                worst = errs.iter().copied().fold(worst, f64::max);
            }
        }
        (skipped as f64 / points.len() as f64, worst)
    }

    #[test]
    fn gradient_matches_finite_differences() {
        for (name, tiling) in [
            ("gravel_skimage", Tiling::Blend),
            ("rock_nexuiz", Tiling::Blend),
            ("rock_nexuiz", Tiling::Periodic),
        ] {
            let t = texture(name, tiling);
            let (skipped, worst) = check(&t);
            eprintln!("{name} {tiling:?}: skipped {skipped:.3}, worst relative error {worst:.2e}");
            // Measured: 14–20% of the points skipped, worst errors 2.9e-4 (rock, periodic) to
            // 4.6e-4 (gravel): the central differences' own error (the curves' curvature, f32).
            assert!(
                skipped < 0.3,
                "{name} {tiling:?}: {skipped} of the points near a kink"
            );
            assert!(
                worst < 1e-3,
                "{name} {tiling:?}: gradient off by {worst:.2e} of its scale"
            );
        }
    }

    #[test]
    fn gradient_of_a_flat_region_is_zero_where_it_clamps() {
        // A model whose RGB range is a single value everywhere: every channel clamps.
        let t = texture("gravel_skimage", Tiling::Blend);
        let mut model = t.model().clone();
        model.rgb_range = Some([[0.5; 3], [0.5; 3]]);
        let t = Texture::from_model(model).expect("model");
        let g = t.eval_with_gradient([10.3, -4.2]);
        assert_eq!(g.value, [0.5; 3], "clamped value");
        assert_eq!(g.gradient, [[0.0; 2]; 3], "clamped gradient");
    }
}
