//! `pistex scene A.pistex.json [B C] -o scene.png`: the paper's fig. 11 from the user's models.
//!
//! A ray-caster: a sphere, a cube and a ground plane, each carved out of a solid texture (the model
//! evaluated at the 3D hit point), diffuse shading with one light and some ambient, 2×2 samples per
//! pixel. Each sample evaluates the solid texture filtered for its footprint on the surface (its
//! distance and incidence: `pistex::FilteredLevels`), so far surfaces converge to their mean colour
//! instead of sparkling; `--supersample N` point-samples N×N per pixel instead (the reference).
//!
//! A material's object takes its colour from the albedo and its shading normal from the height
//! (docs/METHOD.md §18.3): the solid height's slopes along the surface, by differences over the
//! sample's footprint, tilt the geometric normal by the normal strength.

use std::path::PathBuf;

use anyhow::Result;
use pistex::{FilteredLevels, Material};
use rayon::prelude::*;

use super::maps::{albedo_index, read_material};
use crate::output::{check_image_path, write_rows};

/// Validated arguments of `scene`.
pub(crate) struct Config {
    pub(crate) textures: Vec<PathBuf>,
    pub(crate) output: PathBuf,
    pub(crate) size: [u32; 2],
    /// Exemplar pixels per scene unit (the sphere has radius 1).
    pub(crate) texture_scale: f64,
    /// `Some(n)`: n×n point samples per pixel, without anti-aliasing; `None`: 2×2 filtered samples.
    pub(crate) supersample: Option<u32>,
    /// Normal strength of materials (exemplar pixels per unit of height); `None`: each material's
    /// default (its fitted normal map, else 8).
    pub(crate) normal_strength: Option<f32>,
}

/// What an object is carved from: a photo's texture, or a material (its albedo for the colour,
/// its height for the shading normal).
struct Surface {
    material: Material,
    /// Each group's filtered levels ([`Material::filtered_levels`]).
    levels: Vec<FilteredLevels>,
    /// The albedo's outputs.
    albedo: std::ops::Range<usize>,
    /// The height's weights per output ([`Material::height_weights`]) and the normal strength;
    /// `None` for a photo's texture (lit with the geometric normal).
    height: Option<(Vec<f32>, f64)>,
}

impl Surface {
    fn new(material: Material, strength: Option<f32>) -> Self {
        let levels = material.filtered_levels();
        let albedo = material.map_outputs(albedo_index(&material));
        let height = material.model().maps.is_some().then(|| {
            let k = strength.unwrap_or_else(|| material.normal_defaults().0);
            (material.height_weights(), f64::from(k))
        });
        Self {
            material,
            levels,
            albedo,
            height,
        }
    }

    /// Every output at `q` (exemplar pixels) for a sample of `footprint` (`None`: a point sample).
    fn eval(&self, q: V3, footprint: Option<f64>) -> Vec<f32> {
        let p = [q[0] as f32, q[1] as f32, q[2] as f32];
        match footprint {
            Some(f) => self.material.eval_3d_filtered(&self.levels, p, f as f32),
            None => self.material.eval_3d(p),
        }
    }

    /// The albedo of the outputs `v`.
    fn colour(&self, v: &[f32]) -> [f32; 3] {
        let r = &self.albedo;
        if r.len() == 1 {
            [v[r.start]; 3]
        } else {
            [v[r.start], v[r.start + 1], v[r.start + 2]]
        }
    }
}

type V3 = [f64; 3];

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn mul(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: V3) -> V3 {
    mul(a, 1.0 / dot(a, a).sqrt())
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The nearest hit of a ray: distance, normal, object index.
fn hit(origin: V3, dir: V3) -> Option<(f64, V3, usize)> {
    let mut best: Option<(f64, V3, usize)> = None;
    let mut keep = |t: f64, n: V3, k: usize| {
        if t > 1e-6 && best.is_none_or(|b| t < b.0) {
            best = Some((t, n, k));
        }
    };
    // Sphere: centre (−1.1, 1, 0.3), radius 1.
    let c = [-1.1, 1.0, 0.3];
    let oc = add(origin, mul(c, -1.0));
    let (b, cc) = (dot(oc, dir), dot(oc, oc) - 1.0);
    let disc = b * b - cc;
    if disc > 0.0 {
        let t = -b - disc.sqrt();
        let p = add(origin, mul(dir, t));
        keep(t, norm(add(p, mul(c, -1.0))), 0);
    }
    // Cube: centre (1.2, 0.7, −0.2), half edge 0.7, turned 30° about y.
    let (cx, half, ang) = ([1.2, 0.7, -0.2], 0.7, 30f64.to_radians());
    let (s, co) = ang.sin_cos();
    let to_local = |v: V3| [co * v[0] + s * v[2], v[1], -s * v[0] + co * v[2]];
    let from_local = |v: V3| [co * v[0] - s * v[2], v[1], s * v[0] + co * v[2]];
    let (lo, ld) = (to_local(add(origin, mul(cx, -1.0))), to_local(dir));
    let (mut tmin, mut tmax, mut axis) = (f64::NEG_INFINITY, f64::INFINITY, 0);
    for k in 0..3 {
        if ld[k].abs() < 1e-12 {
            if lo[k].abs() > half {
                tmax = f64::NEG_INFINITY;
            }
            continue;
        }
        let (a, b) = ((-half - lo[k]) / ld[k], (half - lo[k]) / ld[k]);
        let (a, b) = (a.min(b), a.max(b));
        if a > tmin {
            tmin = a;
            axis = k;
        }
        tmax = tmax.min(b);
    }
    if tmin <= tmax && tmin > 0.0 {
        let mut n = [0.0; 3];
        n[axis] = -ld[axis].signum();
        keep(tmin, from_local(n), 1);
    }
    // Ground plane y = 0.
    if dir[1] < -1e-9 {
        keep(-origin[1] / dir[1], [0.0, 1.0, 0.0], 2);
    }
    best
}

/// `scene`: ray-casts the scene with the models' solid textures and writes the image.
pub(crate) fn run(c: &Config, quiet: bool) -> Result<()> {
    check_image_path(&c.output)?;
    let surfaces: Vec<Surface> = c
        .textures
        .iter()
        .map(|p| Ok(Surface::new(read_material(p)?, c.normal_strength)))
        .collect::<Result<_>>()?;
    let (grid, filtered) = match c.supersample {
        Some(n) => (n, false),
        None => (2, true),
    };
    let [w, h] = c.size;
    let scene = Scene::new(c, &surfaces, grid, filtered);
    let rows = move |first: u32, out: &mut [[f32; 3]]| {
        out.par_chunks_mut(w as usize)
            .enumerate()
            .for_each(|(r, line)| {
                let y = f64::from(first) + r as f64;
                let step = 1.0 / f64::from(grid);
                let weight = (step * step) as f32;
                for (x, o) in line.iter_mut().enumerate() {
                    let mut acc = [0.0f32; 3];
                    for j in 0..grid {
                        for i in 0..grid {
                            let (dx, dy) =
                                ((f64::from(i) + 0.5) * step, (f64::from(j) + 0.5) * step);
                            let s = scene.shade(x as f64 + dx, y + dy);
                            for k in 0..3 {
                                acc[k] += weight * s[k];
                            }
                        }
                    }
                    *o = acc;
                }
            });
        Ok(())
    };
    write_rows(&rows, [w, h], &c.output, "scene", quiet)?;
    Ok(())
}

/// The scene's camera and light, and the textures its objects are carved from.
struct Scene<'a> {
    surfaces: &'a [Surface],
    /// Exemplar pixels per scene unit.
    texture_scale: f64,
    /// Filtered samples (footprints from the `grid` × `grid` sample width), or point samples.
    filtered: bool,
    size: [u32; 2],
    eye: V3,
    forward: V3,
    right: V3,
    up: V3,
    light: V3,
    aspect: f64,
    /// The width of one sample in the image plane at unit distance.
    sample: f64,
}

impl<'a> Scene<'a> {
    /// The scene of `c` with `surfaces`, sampled `grid` × `grid` per pixel.
    fn new(c: &Config, surfaces: &'a [Surface], grid: u32, filtered: bool) -> Self {
        let [w, h] = c.size;
        let eye = [0.0, 2.2, -5.5];
        let forward = norm(add([0.0, 0.6, 0.0], mul(eye, -1.0)));
        let right = norm(cross([0.0, 1.0, 0.0], forward));
        let up = cross(forward, right);
        let light = norm([-0.6, 1.0, -0.5]);
        let aspect = f64::from(w) / f64::from(h);
        // The width of one sample in the image plane at unit distance.
        let sample = 0.9 / f64::from(h) / f64::from(grid);
        Self {
            surfaces,
            texture_scale: c.texture_scale,
            filtered,
            size: [w, h],
            eye,
            forward,
            right,
            up,
            light,
            aspect,
            sample,
        }
    }

    /// The colour seen through image point `(px, py)` (in pixels): the sky, or a lit object.
    fn shade(&self, px: f64, py: f64) -> [f32; 3] {
        let [w, h] = self.size;
        let (forward, right, up) = (self.forward, self.right, self.up);
        let sx = (2.0 * px / f64::from(w) - 1.0) * self.aspect * 0.45;
        let sy = (1.0 - 2.0 * py / f64::from(h)) * 0.45;
        let dir = norm(add(forward, add(mul(right, sx), mul(up, sy))));
        match hit(self.eye, dir) {
            None => {
                let t = (0.5 + 0.5 * dir[1]) as f32;
                [0.75 - 0.25 * t, 0.82 - 0.2 * t, 0.95 - 0.05 * t]
            }
            Some((t, n, k)) => {
                let (albedo, n) = self.surface(dir, (t, n, k));
                let lit = 0.3 + 0.7 * dot(n, self.light).max(0.0);
                albedo.map(|v| v * lit as f32)
            }
        }
    }

    /// The colour and shading normal of object `k` at the hit `t` along `dir` (geometric normal
    /// `n`), filtered for the sample's footprint or point-sampled. A material's normal is `n`
    /// tilted by its height's slopes along two tangents `u`, `v` (forward differences over the
    /// footprint, at least one exemplar pixel): `normalize(n − k (h_u u + h_v v))`, the tangent
    /// frame's `normalize(−k h_u, −k h_v, 1)` of docs/METHOD.md §18.3.
    fn surface(&self, dir: V3, (t, n, k): (f64, V3, usize)) -> ([f32; 3], V3) {
        let s = &self.surfaces[k % self.surfaces.len()];
        let q = mul(add(self.eye, mul(dir, t)), self.texture_scale);
        let footprint = self.footprint(dir, t, n);
        let v = s.eval(q, footprint);
        let colour = s.colour(&v);
        let Some((weights, strength)) = &s.height else {
            return (colour, n);
        };
        let height = |v: &[f32]| -> f64 {
            v.iter()
                .zip(weights)
                .map(|(&x, &w)| f64::from(x) * f64::from(w))
                .sum()
        };
        let h0 = height(&v);
        let step = footprint.unwrap_or(1.0).max(1.0);
        let helper = if n[1].abs() < 0.9 {
            [0.0, 1.0, 0.0]
        } else {
            [1.0, 0.0, 0.0]
        };
        let u = norm(cross(helper, n));
        let w = cross(n, u);
        let slope = |axis: V3| (height(&s.eval(add(q, mul(axis, step)), footprint)) - h0) / step;
        let (hu, hv) = (slope(u), slope(w));
        let tilted = add(n, add(mul(u, -strength * hu), mul(w, -strength * hv)));
        (colour, norm(tilted))
    }

    /// The sample's footprint on the surface at distance `t` along `dir` (surface normal `n`), in
    /// exemplar pixels; `None` for point samples.
    fn footprint(&self, dir: V3, t: f64, n: V3) -> Option<f64> {
        if self.filtered {
            // The sample's footprint on the surface, in exemplar pixels: its angular width
            // times the distance across the ray, stretched by 1/cos(incidence) along it;
            // an isotropic filter takes the geometric mean of the two axes (the longer
            // one alone blurred the far ground flat: variance 0 against a supersampled
            // reference's 19).
            let angular = self.sample * dot(dir, self.forward);
            let across = t * angular * self.texture_scale;
            Some(across / dot(n, dir).abs().max(1e-6).sqrt())
        } else {
            None
        }
    }
}
