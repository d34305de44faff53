//! Materials: the co-registered maps of one surface (albedo, height, roughness, …) as one
//! procedural texture, and normal maps from its analytic height gradient (docs/METHOD.md §18).
//!
//! A material's maps are analysed together ([`crate::analyze_maps`]): all their channels go
//! through one principal component analysis, so the output keeps the maps' correlations (dark
//! crevices that are low and rough stay low and rough). Each decorrelated channel is a channel as
//! in a single photo's model: its band weights, its transfer curve, its own noise. Evaluation runs
//! the channels in groups of three through the single-photo machinery (one [`Texture`] per group,
//! with the group's band offsets) and rotates the group values back into the maps' channels.

use std::sync::Arc;

use crate::error::{Error, Result};
use crate::model::{
    Channel, FORMAT, MATERIAL_FORMAT, MapInfo, Model, NormalConvention, STRUCTURE_FORMAT, Transfer,
};
use crate::noise::{Dims, Tile};
use crate::texture::{Frame, Point, Texture};

/// Decorrelated channels per group: the channel count of the single-photo evaluation (and of
/// each image of a material's structure layer).
pub(crate) const GROUP: usize = crate::structure::GROUP;
/// Lanes of the group values: every channel of the largest material, in whole groups.
const LANES: usize = MapInfo::MAX_CHANNELS.div_ceil(GROUP) * GROUP;

/// A material: a [`Model`] with maps (or a single photo's model, as one map named `albedo`) ready
/// to evaluate. Cheap to clone (tiles are shared).
#[derive(Clone, Debug)]
pub struct Material {
    pub(crate) model: Model,
    pub(crate) maps: Vec<MapInfo>,
    /// The first output of each map.
    pub(crate) starts: Vec<usize>,
    /// Groups of up to three decorrelated channels; `None` in `mix` means one group that is a
    /// single photo's texture, whose RGB output is the material's.
    pub(crate) groups: Vec<Texture>,
    /// For each decorrelated channel, its lane among the groups' values (`3g + k`; padding
    /// channels have none).
    pub(crate) lanes: Vec<usize>,
    /// `outputs × channels`, row-major: output `j = Σ_c mix[j·C + c] · v_c`; `None`: passthrough.
    pub(crate) mix: Option<Arc<Vec<f32>>>,
    /// Per output, the clamp `[lo, hi]`.
    pub(crate) lo: Vec<f32>,
    pub(crate) hi: Vec<f32>,
    /// Per band, the coherence factor `L_i` as a full `C × C` row-major matrix (zeros above the
    /// diagonal); `None`: independent channels, evaluated group by group.
    pub(crate) coherence: Option<Arc<Vec<Vec<f32>>>>,
}

/// A value and its gradient per output of a material: `value[j]` as [`Material::eval`] gives it,
/// `gradient[j] = [∂/∂x, ∂/∂y]` per exemplar pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialGradient {
    /// One value per output.
    pub value: Vec<f32>,
    /// Per output, `[∂/∂x, ∂/∂y]`.
    pub gradient: Vec<[f32; 2]>,
}

/// The tangent-space unit normal of a height field `z = strength · h(x, y)` (x right, y down, in
/// exemplar pixels) whose gradient is `[∂h/∂x, ∂h/∂y]`: `normalize(−s·∂h/∂x, ±s·∂h/∂y, 1)`, `+`
/// for OpenGL (green up, so a slope rising down the image tilts the normal up), `−` for DirectX
/// (docs/METHOD.md §18.3).
#[must_use]
pub fn normal_from_gradient(
    gradient: [f32; 2],
    strength: f32,
    convention: NormalConvention,
) -> [f32; 3] {
    let sign = match convention {
        NormalConvention::OpenGl => 1.0,
        NormalConvention::DirectX => -1.0,
    };
    let n = [-strength * gradient[0], sign * strength * gradient[1], 1.0];
    let len = (n[0] * n[0] + n[1] * n[1] + 1.0).sqrt();
    n.map(|v| v / len)
}

impl Material {
    /// The normal strength of a material without a fitted normal map ([`Model::normal_map`]):
    /// a full-range height step (0 to 1) rises 8 exemplar pixels, about the middle of the three
    /// map sets in `testdata/maps` (fitted strengths 3.8, 8.5 and 11.9; docs/QUALITY.md).
    pub const DEFAULT_NORMAL_STRENGTH: f32 = 8.0;

    /// The strength and convention of the normal maps this material renders by default: the
    /// fitted ones of [`Model::normal_map`], else [`Self::DEFAULT_NORMAL_STRENGTH`] and OpenGL.
    #[must_use]
    pub fn normal_defaults(&self) -> (f32, NormalConvention) {
        self.model.normal_map.map_or(
            (Self::DEFAULT_NORMAL_STRENGTH, NormalConvention::OpenGl),
            |f| (f.strength, f.convention),
        )
    }

    /// Builds the material of a model: one with maps (format 3), or a single photo's model as a
    /// material of one map named `albedo` (RGB).
    ///
    /// # Errors
    /// As [`Texture::from_model`]: the model must be valid.
    pub fn from_model(model: Model) -> Result<Self> {
        model.validate()?;
        let Some(maps) = model.maps.clone() else {
            return Self::of_photo(model);
        };
        let (groups, lanes) = Self::groups_of(&model)?;
        let (outputs, channels) = (model.outputs(), model.channels.len());
        let mut mix = vec![0.0f32; outputs * channels];
        for (c, ch) in model.channels.iter().enumerate() {
            for (j, &a) in ch.axis.iter().enumerate() {
                mix[j * channels + c] = a;
            }
        }
        let (lo, hi) = maps
            .iter()
            .flat_map(|m| m.range[0].iter().copied().zip(m.range[1].iter().copied()))
            .unzip();
        let starts = maps
            .iter()
            .scan(0usize, |s, m| {
                let start = *s;
                *s += m.channels as usize;
                Some(start)
            })
            .collect();
        let coherence = model
            .band_coherence
            .as_ref()
            .map(|bands| Arc::new(full_coherence(bands, channels)));
        Ok(Self {
            model,
            maps,
            starts,
            groups,
            lanes,
            mix: Some(Arc::new(mix)),
            lo,
            hi,
            coherence,
        })
    }

    /// The material of a single photo's model: one map, `albedo`, whose group is the photo's
    /// texture.
    fn of_photo(model: Model) -> Result<Self> {
        let texture = Texture::from_model(model.clone())?;
        let [lo, hi] = model.rgb_range.unwrap_or([[-f32::MAX; 3], [f32::MAX; 3]]);
        Ok(Self {
            maps: vec![MapInfo {
                name: "albedo".into(),
                channels: 3,
                range: [lo.to_vec(), hi.to_vec()],
            }],
            starts: vec![0],
            groups: vec![texture],
            lanes: vec![0, 1, 2],
            mix: None,
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            coherence: None,
            model,
        })
    }

    /// A material model's channels cut into groups of [`GROUP`], each built as a photo's texture
    /// on the shared tile at its channels' place, and the lanes of the real channels.
    fn groups_of(model: &Model) -> Result<(Vec<Texture>, Vec<usize>)> {
        let tile = Tile::shared(model.seed, model.tile_size, Dims::Two, model.noise)?;
        let bands = model.bands();
        let mut groups = Vec::new();
        let mut lanes = Vec::new();
        for (g, chunk) in model.channels.chunks(GROUP).enumerate() {
            let mut group: Vec<Channel> = chunk
                .iter()
                .enumerate()
                .map(|(k, ch)| Channel {
                    axis: unit(k, chunk.len()),
                    ..ch.clone()
                })
                .collect();
            // A group of two is padded with a silent channel (weights 0, value 0), so that every
            // group has the 1 or 3 channels of a photo's model.
            if group.len() == 2 {
                group.push(Channel {
                    axis: unit(2, 3),
                    weights: vec![0.0; bands.max(1)],
                    weights_3d: None,
                    transfer: Transfer::Gaussian { mean: 0.0 },
                    sigma: None,
                    range: None,
                });
            }
            // Every group reads its slice of the one layer with the one placement, so that every
            // map's patches coincide (docs/METHOD.md §21.6).
            let structure = model
                .structure
                .as_ref()
                .map(|layer| layer.group(g, bands.max(1)));
            let sub = Model {
                format: if structure.is_some() {
                    STRUCTURE_FORMAT
                } else {
                    FORMAT
                },
                channels: group,
                rgb_range: None,
                maps: None,
                band_coherence: None,
                normal_map: None,
                structure,
                ..model.clone()
            };
            sub.validate()?;
            groups.push(Texture::with_tile_at(sub, Arc::clone(&tile), g * GROUP));
            lanes.extend((0..chunk.len()).map(|k| g * GROUP + k));
        }
        Ok((groups, lanes))
    }

    /// Parses and builds a material from the JSON of a model file (with maps or without).
    ///
    /// # Errors
    /// As [`Model::from_json`].
    pub fn from_json(text: &str) -> Result<Self> {
        Self::from_model(Model::from_json(text)?)
    }

    /// The model behind this material.
    #[must_use]
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Whether the material has a structure layer (docs/METHOD.md §21.6).
    #[must_use]
    pub fn has_structure(&self) -> bool {
        self.model.structure.is_some()
    }

    /// This material without its structure layer: the Gaussian material it was fitted as, every
    /// band at its full gain (what `--structure off` analyses). The same material when it has no
    /// layer.
    ///
    /// # Errors
    /// As [`Self::from_model`] (never for a material built from a valid model).
    pub fn without_structure(&self) -> Result<Material> {
        if !self.has_structure() {
            return Ok(self.clone());
        }
        let mut model = self.model.clone();
        model.structure = None;
        model.format = if model.maps.is_some() {
            MATERIAL_FORMAT
        } else {
            FORMAT
        };
        Self::from_model(model)
    }

    /// The model with every channel's `weights_3d` filled in (docs/FORMAT.md §7): the solid gains
    /// this material evaluates, times σ_M, group by group as [`Texture::with_weights_3d`] gives
    /// them, so that the file alone defines the solid texture. What the command-line tool writes.
    #[must_use]
    pub fn with_weights_3d(&self) -> Model {
        if let Some(t) = self.as_texture() {
            return t.with_weights_3d();
        }
        let mut model = self.model.clone();
        for (g, t) in self.groups.iter().enumerate() {
            let group = t.with_weights_3d();
            // A padding channel (the third of a last group of two) has no channel of its own.
            for (ch, from) in model.channels[g * GROUP..].iter_mut().zip(group.channels) {
                if ch.weights_3d.is_none() {
                    ch.weights_3d = from.weights_3d;
                }
            }
        }
        model
    }

    /// The maps, in output order.
    #[must_use]
    pub fn maps(&self) -> &[MapInfo] {
        &self.maps
    }

    /// The index of the map named `name`.
    #[must_use]
    pub fn map_index(&self, name: &str) -> Option<usize> {
        self.maps.iter().position(|m| m.name == name)
    }

    /// The outputs of map `m`: `start..start + channels` of every point's values.
    #[must_use]
    pub fn map_outputs(&self, m: usize) -> std::ops::Range<usize> {
        let start = self.starts[m];
        start..start + self.maps[m].channels as usize
    }

    /// Values per point: the maps' channels together.
    #[must_use]
    pub fn outputs(&self) -> usize {
        self.lo.len()
    }

    /// The texture of a single photo's model (a material of one map), `None` for a material with
    /// maps.
    #[must_use]
    pub fn as_texture(&self) -> Option<&Texture> {
        match self.mix {
            None => self.groups.first(),
            Some(_) => None,
        }
    }

    /// Every output at `p = [x, y]` (exemplar pixels, as [`Texture::eval`]) into `out`, which
    /// holds [`Self::outputs`] values: map by map, in the order of [`Self::maps`].
    ///
    /// # Panics
    /// If `out` is shorter than [`Self::outputs`].
    pub fn eval_into(&self, p: impl Point<2>, out: &mut [f32]) {
        let p = p.coords();
        let mut v = [0.0f32; LANES];
        match &self.coherence {
            None => {
                for (g, t) in self.groups.iter().enumerate() {
                    v[g * GROUP..g * GROUP + GROUP].copy_from_slice(&t.eval(p));
                }
            }
            Some(l) => {
                let z = self.coherent_sums(l, p);
                for (g, t) in self.groups.iter().enumerate() {
                    let zg = [z[g * GROUP], z[g * GROUP + 1], z[g * GROUP + 2]];
                    v[g * GROUP..g * GROUP + GROUP].copy_from_slice(&t.transfer(zg));
                }
            }
        }
        self.mix_into(&v, out);
    }

    /// The channel sums (lanes `3g + k`, before the transfer curves) with each band's noise shared
    /// between the channels by its coherence factor (docs/METHOD.md §18.2).
    fn coherent_sums(&self, l: &[Vec<f32>], p: [f64; 2]) -> [f32; LANES] {
        let groups = &self.groups;
        let p = p.map(crate::noise::limit_coordinate);
        let c = self.lanes.len();
        let (bands, mut s) = groups[0].band_layout();
        let mut z = [0.0f32; LANES];
        let mut noise = [0.0f32; LANES];
        for i in 0..bands {
            for (g, t) in groups.iter().enumerate() {
                noise[g * GROUP..g * GROUP + GROUP].copy_from_slice(&t.band_noise(i, p, s));
            }
            for (r, &lr) in self.lanes.iter().enumerate() {
                let gain = groups[lr / GROUP].gain(lr % GROUP, i);
                if gain == 0.0 {
                    continue;
                }
                let shared = match l.get(i) {
                    Some(f) => (0..=r).map(|e| f[r * c + e] * noise[self.lanes[e]]).sum(),
                    None => noise[lr],
                };
                z[lr] += gain * shared;
            }
            s *= 0.5;
        }
        for (g, t) in groups.iter().enumerate() {
            t.add_structure(p, 0.0, &mut z[g * GROUP..g * GROUP + GROUP]);
        }
        z
    }

    /// [`Self::coherent_sums`] with their gradients.
    fn coherent_sums_with_gradient(
        &self,
        groups: &[Texture],
        l: &[Vec<f32>],
        p: [f64; 2],
    ) -> ([f32; LANES], [[f32; 2]; LANES]) {
        let p = p.map(crate::noise::limit_coordinate);
        let c = self.lanes.len();
        let (bands, mut s) = groups[0].band_layout();
        let mut z = [0.0f32; LANES];
        let mut dz = [[0.0f32; 2]; LANES];
        let mut noise = [[0.0f32; 3]; LANES];
        for i in 0..bands {
            for (g, t) in groups.iter().enumerate() {
                noise[g * GROUP..g * GROUP + GROUP]
                    .copy_from_slice(&t.band_noise_with_gradient(i, p, s));
            }
            for (r, &lr) in self.lanes.iter().enumerate() {
                let gain = groups[lr / GROUP].gain(lr % GROUP, i);
                if gain == 0.0 {
                    continue;
                }
                let mut shared = [0.0f32; 3];
                match l.get(i) {
                    Some(f) => {
                        for e in 0..=r {
                            let (a, n) = (f[r * c + e], noise[self.lanes[e]]);
                            for k in 0..3 {
                                shared[k] += a * n[k];
                            }
                        }
                    }
                    None => shared = noise[lr],
                }
                z[lr] += gain * shared[0];
                dz[lr][0] += gain * shared[1];
                dz[lr][1] += gain * shared[2];
            }
            s *= 0.5;
        }
        for (g, t) in groups.iter().enumerate() {
            let k = g * GROUP;
            t.add_structure_with_gradient(p, &mut z[k..k + GROUP], &mut dz[k..k + GROUP]);
        }
        (z, dz)
    }

    /// [`Self::eval_into`] as a new vector.
    #[must_use]
    pub fn eval(&self, p: impl Point<2>) -> Vec<f32> {
        let mut out = vec![0.0; self.outputs()];
        self.eval_into(p, &mut out);
        out
    }

    /// [`Self::eval`] of the solid texture at `p = [x, y, z]` ([`Texture::eval_3d`]).
    #[must_use]
    pub fn eval_3d(&self, p: impl Point<3>) -> Vec<f32> {
        let p = p.coords();
        let mut v = [0.0f32; LANES];
        for (g, t) in self.groups.iter().enumerate() {
            v[g * GROUP..g * GROUP + GROUP].copy_from_slice(&t.eval_3d(p));
        }
        let mut out = vec![0.0; self.outputs()];
        self.mix_into(&v, &mut out);
        out
    }

    /// [`Self::eval`] with the analytic gradient of every output ([`Texture::eval_with_gradient`]
    /// per group, then the same rotation and clamps: 0 where an output is clamped).
    #[must_use]
    pub fn eval_with_gradient(&self, p: impl Point<2>) -> MaterialGradient {
        self.gradient_of(&self.groups, p.coords())
    }

    fn gradient_of(&self, groups: &[Texture], p: [f64; 2]) -> MaterialGradient {
        let n = self.outputs();
        let mut value = vec![0.0f32; n];
        let mut gradient = vec![[0.0f32; 2]; n];
        self.gradient_into(groups, p, &mut value, &mut gradient);
        MaterialGradient { value, gradient }
    }

    /// [`Self::gradient_of`] into `value` and `gradient` ([`Self::outputs`] entries each), without
    /// allocating: what the per-pixel loops call.
    fn gradient_into(
        &self,
        groups: &[Texture],
        p: [f64; 2],
        value: &mut [f32],
        gradient: &mut [[f32; 2]],
    ) {
        let n = self.outputs();
        let mut v = [0.0f32; LANES];
        let mut dv = [[0.0f32; 2]; LANES];
        match &self.coherence {
            None => {
                for (g, t) in groups.iter().enumerate() {
                    let r = t.eval_with_gradient(p);
                    v[g * GROUP..g * GROUP + GROUP].copy_from_slice(&r.value);
                    dv[g * GROUP..g * GROUP + GROUP].copy_from_slice(&r.gradient);
                }
            }
            Some(l) => {
                let (z, dz) = self.coherent_sums_with_gradient(groups, l, p);
                for (g, t) in groups.iter().enumerate() {
                    let k = g * GROUP;
                    let (d, dd) = t.transfer_with_gradient(
                        [z[k], z[k + 1], z[k + 2]],
                        [dz[k], dz[k + 1], dz[k + 2]],
                    );
                    v[k..k + GROUP].copy_from_slice(&d);
                    dv[k..k + GROUP].copy_from_slice(&dd);
                }
            }
        }
        match &self.mix {
            None => {
                value[..n].copy_from_slice(&v[..n]);
                gradient[..n].copy_from_slice(&dv[..n]);
            }
            Some(mix) => {
                let c = self.lanes.len();
                for j in 0..n {
                    let row = &mix[j * c..(j + 1) * c];
                    let (mut s, mut gx, mut gy) = (0.0f32, 0.0f32, 0.0f32);
                    for (&a, &l) in row.iter().zip(&self.lanes) {
                        s += a * v[l];
                        gx += a * dv[l][0];
                        gy += a * dv[l][1];
                    }
                    if s < self.lo[j] || s > self.hi[j] {
                        (gx, gy) = (0.0, 0.0);
                    }
                    value[j] = s.max(self.lo[j]).min(self.hi[j]);
                    gradient[j] = [gx, gy];
                }
            }
        }
    }

    /// The outputs of the group values `v` (`3` lanes per group).
    fn mix_into(&self, v: &[f32], out: &mut [f32]) {
        let n = self.outputs();
        match &self.mix {
            None => out[..n].copy_from_slice(&v[..n]),
            Some(mix) => {
                let c = self.lanes.len();
                for (j, o) in out[..n].iter_mut().enumerate() {
                    let row = &mix[j * c..(j + 1) * c];
                    let s: f32 = row.iter().zip(&self.lanes).map(|(&a, &l)| a * v[l]).sum();
                    *o = s.max(self.lo[j]).min(self.hi[j]);
                }
            }
        }
    }

    /// A version of this material whose 2D renders repeat every `period` pixels
    /// ([`Texture::tileable`] for every group).
    ///
    /// # Errors
    /// As [`Texture::tileable`].
    pub fn tileable(&self, period: u32) -> Result<Self> {
        let mut out = self.clone();
        out.groups = self
            .groups
            .iter()
            .map(|t| t.tileable(period))
            .collect::<Result<_>>()?;
        Ok(out)
    }

    /// Renders the rows `first_row..` of `frame` that fit in `out`, [`Self::outputs`] values per
    /// pixel, row-major: each group by [`Texture::render_rows`] (the raster path, anti-aliased
    /// as the frame asks), then rotated into the maps' channels.
    ///
    /// # Errors
    /// As [`Texture::render_rows`]; [`Error::InvalidParam`] if `out` is not a whole number of rows.
    pub fn render_rows(&self, frame: &Frame, first_row: u32, out: &mut [f32]) -> Result<()> {
        let n = self.outputs();
        let row = frame.width as usize * n;
        if row == 0 || !out.len().is_multiple_of(row) {
            return Err(Error::InvalidParam {
                name: "out",
                value: out.len() as f64,
                range: "whole rows of outputs × width values",
            });
        }
        if let Some(l) = self.coherence.as_deref() {
            return match frame.z {
                Some(_) => self.render_rows_solid(frame, first_row, out),
                None => self.render_rows_coherent(l, frame, first_row, out),
            };
        }
        let pixels = out.len() / n;
        let stride = self.groups.len() * GROUP;
        let mut lanes = vec![0.0f32; pixels * stride];
        let mut buf = vec![[0.0f32; 3]; pixels];
        for (g, t) in self.groups.iter().enumerate() {
            t.render_rows(frame, first_row, &mut buf)?;
            for (px, v) in buf.iter().enumerate() {
                lanes[px * stride + g * GROUP..px * stride + g * GROUP + GROUP].copy_from_slice(v);
            }
        }
        let mix = |(v, o): (&[f32], &mut [f32])| {
            for (v, o) in v.chunks_exact(stride).zip(o.chunks_exact_mut(n)) {
                self.mix_into(v, o);
            }
        };
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            lanes
                .par_chunks(stride * frame.width as usize)
                .zip(out.par_chunks_mut(row))
                .for_each(mix);
        }
        #[cfg(not(feature = "rayon"))]
        lanes
            .chunks(stride * frame.width as usize)
            .zip(out.chunks_mut(row))
            .for_each(mix);
        Ok(())
    }

    /// [`Self::render_rows`] of a material with band coherence on the raster path: per band, each
    /// group's noise of that band alone ([`Texture::band_probe`], faded as the frame fades it),
    /// mixed across the channels by the band's coherence factor and added with the channels'
    /// gains, as [`Self::coherent_sums`] does per point; then the frame's transfer curves and
    /// the rotation into the maps.
    fn render_rows_coherent(
        &self,
        l: &[Vec<f32>],
        frame: &Frame,
        first_row: u32,
        out: &mut [f32],
    ) -> Result<()> {
        let n = self.outputs();
        let pixels = out.len() / n;
        let stride = self.groups.len() * GROUP;
        let (bands, _) = self.groups[0].band_layout();
        let mut z = vec![0.0f32; pixels * stride];
        let mut noise = vec![0.0f32; pixels * stride];
        let mut buf = vec![[0.0f32; 3]; pixels];
        let w = frame.width as usize;
        for i in 0..bands {
            for (g, t) in self.groups.iter().enumerate() {
                t.band_probe(i).render_rows(frame, first_row, &mut buf)?;
                for (px, v) in buf.iter().enumerate() {
                    noise[px * stride + g * GROUP..px * stride + g * GROUP + GROUP]
                        .copy_from_slice(v);
                }
            }
            self.add_coherent_band(i, l.get(i), &noise, w * stride, &mut z);
        }
        let transfer = self.for_frame(frame).groups;
        let finish = |(r, (zs, o)): (usize, (&[f32], &mut [f32]))| {
            let mut v = [0.0f32; LANES];
            // The structure layer of every group at the row's pixel centres (docs/METHOD.md §21.6).
            let mut layer = Vec::new();
            if transfer.iter().any(Texture::has_structure) {
                let y = crate::noise::limit_coordinate(
                    frame.origin[1] + (f64::from(first_row) + r as f64 + 0.5) / frame.scale,
                );
                layer = vec![[0.0f32; 4]; w * transfer.len()];
                for (g, t) in transfer.iter().enumerate() {
                    t.add_structure_row(frame, y, &mut layer[g * w..(g + 1) * w]);
                }
            }
            for (i, (zp, op)) in zs
                .chunks_exact(stride)
                .zip(o.chunks_exact_mut(n))
                .enumerate()
            {
                for (g, t) in transfer.iter().enumerate() {
                    let k = g * GROUP;
                    let mut zg = [zp[k], zp[k + 1], zp[k + 2]];
                    if let Some(hi) = layer.get(g * w + i) {
                        for (a, b) in zg.iter_mut().zip(hi) {
                            *a += b;
                        }
                    }
                    v[k..k + GROUP].copy_from_slice(&t.transfer(zg));
                }
                self.mix_into(&v, op);
            }
        };
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            z.par_chunks(w * stride)
                .zip(out.par_chunks_mut(w * n))
                .enumerate()
                .for_each(finish);
        }
        #[cfg(not(feature = "rayon"))]
        z.chunks(w * stride)
            .zip(out.chunks_mut(w * n))
            .enumerate()
            .for_each(finish);
        Ok(())
    }

    /// Adds band `i`'s unit-gain noise of every pixel (`noise`, [`GROUP`] lanes per group per
    /// pixel), mixed across the channels by the band's coherence factor `factor` (none: each
    /// channel its own noise) and scaled by each channel's gain, to the sums `z`; `row` values
    /// per row.
    fn add_coherent_band(
        &self,
        i: usize,
        factor: Option<&Vec<f32>>,
        noise: &[f32],
        row: usize,
        z: &mut [f32],
    ) {
        let (stride, c) = (self.groups.len() * GROUP, self.lanes.len());
        let gains: Vec<f32> = self
            .lanes
            .iter()
            .map(|&lr| self.groups[lr / GROUP].gain(lr % GROUP, i))
            .collect();
        let mix = |(zs, ns): (&mut [f32], &[f32])| {
            for (zp, np) in zs.chunks_exact_mut(stride).zip(ns.chunks_exact(stride)) {
                for (r, &lr) in self.lanes.iter().enumerate() {
                    let gain = gains[r];
                    if gain == 0.0 {
                        continue;
                    }
                    let shared = match factor {
                        Some(f) => (0..=r).map(|e| f[r * c + e] * np[self.lanes[e]]).sum(),
                        None => np[lr],
                    };
                    zp[lr] += gain * shared;
                }
            }
        };
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            z.par_chunks_mut(row)
                .zip(noise.par_chunks(row))
                .for_each(mix);
        }
        #[cfg(not(feature = "rayon"))]
        z.chunks_mut(row).zip(noise.chunks(row)).for_each(mix);
    }

    /// [`Self::render_rows`] of a slice of the solid texture (`frame.z`) of a material with band
    /// coherence, point by point with [`Self::eval_3d`].
    fn render_rows_solid(&self, frame: &Frame, first_row: u32, out: &mut [f32]) -> Result<()> {
        frame.validate()?;
        let n = self.outputs();
        let z = frame.z.unwrap_or(0.0);
        let w = frame.width as usize;
        let row = |(r, line): (usize, &mut [f32])| {
            let y = frame.origin[1] + (f64::from(first_row) + r as f64 + 0.5) / frame.scale;
            for (i, px) in line.chunks_exact_mut(n).enumerate() {
                let x = frame.origin[0] + (i as f64 + 0.5) / frame.scale;
                px.copy_from_slice(&self.eval_3d([x, y, z]));
            }
        };
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            out.par_chunks_mut(w * n).enumerate().for_each(row);
        }
        #[cfg(not(feature = "rayon"))]
        out.chunks_mut(w * n).enumerate().for_each(row);
        Ok(())
    }

    /// This material as `frame` renders it: each group anti-aliased for the frame's scale
    /// ([`Texture::for_frame`]).
    pub(crate) fn for_frame(&self, frame: &Frame) -> Self {
        let mut out = self.clone();
        out.groups = self
            .groups
            .iter()
            .map(|t| t.for_frame(frame).unwrap_or_else(|| t.clone()))
            .collect();
        out
    }

    /// Renders `frame` into a new buffer of `width · height · outputs` values.
    ///
    /// # Errors
    /// As [`Texture::render`].
    pub fn render(&self, frame: &Frame) -> Result<Vec<f32>> {
        let pixels = frame.validate_buffer()?;
        let mut out = vec![0.0f32; pixels * self.outputs()];
        self.render_rows(frame, 0, &mut out)?;
        Ok(out)
    }

    /// The weights of the height a normal map is made from, one per output: the map named
    /// `height` if there is one (a grey map), else the Rec. 601 luminance of the first RGB map
    /// (a proxy: bright is high), else the first map.
    #[must_use]
    pub fn height_weights(&self) -> Vec<f32> {
        let mut w = vec![0.0f32; self.outputs()];
        let pick = self
            .map_index("height")
            .filter(|&m| self.maps[m].channels == 1)
            .or_else(|| self.maps.iter().position(|m| m.channels == 3))
            .unwrap_or(0);
        let r = self.map_outputs(pick);
        if r.len() == 3 {
            w[r.start..r.end].copy_from_slice(&[0.299, 0.587, 0.114]);
        } else {
            w[r.start] = 1.0;
        }
        w
    }

    /// Renders the rows `first_row..` of `frame` as a tangent-space normal map of the height
    /// `Σ_j weights[j] · output_j` ([`Self::height_weights`]) raised by `strength` exemplar pixels
    /// per unit: each pixel's normal from the analytic gradient ([`Self::eval_with_gradient`] of
    /// the frame's anti-aliased texture, no finite differences), `normal_from_gradient`. `out`
    /// holds whole rows of unit normals (components in `[-1, 1]`; a PNG stores `(n + 1)/2`).
    ///
    /// # Errors
    /// [`Error::InvalidParam`] if the frame is not valid, `weights` does not have one entry per
    /// output, or `strength` is not finite and ≥ 0.
    pub fn render_normal_rows(
        &self,
        frame: &Frame,
        first_row: u32,
        normal: (&[f32], f32, NormalConvention),
        out: &mut [[f32; 3]],
    ) -> Result<()> {
        let (weights, strength, convention) = normal;
        frame.validate_rows(out)?;
        self.check_normal(weights, strength)?;
        if out.is_empty() {
            return Ok(());
        }
        self.normal_pass(frame, first_row, (weights, strength, convention), out, None)
    }

    /// Checks the normal options of [`Self::render_normal_rows`].
    fn check_normal(&self, weights: &[f32], strength: f32) -> Result<()> {
        if weights.len() != self.outputs() {
            return Err(Error::InvalidParam {
                name: "weights",
                value: weights.len() as f64,
                range: "one weight per output",
            });
        }
        if !(strength.is_finite() && strength >= 0.0) {
            return Err(Error::InvalidParam {
                name: "strength",
                value: f64::from(strength),
                range: "finite numbers >= 0",
            });
        }
        Ok(())
    }

    /// [`Self::render_rows`] and [`Self::render_normal_rows`] of the same rows (`out` holds
    /// [`Self::outputs`] values per pixel of `normals`' pixels). A material with band coherence,
    /// which renders point by point, takes each pixel's values and normal from one evaluation with
    /// its gradient (the values of [`Self::eval_with_gradient`], equal to the render's within
    /// `f32` rounding); the others render their values on the raster path.
    ///
    /// # Errors
    /// As [`Self::render_rows`] and [`Self::render_normal_rows`]; [`Error::InvalidParam`] if `out`
    /// and `normals` hold different rows.
    pub fn render_rows_with_normals(
        &self,
        frame: &Frame,
        first_row: u32,
        out: &mut [f32],
        normal: (&[f32], f32, NormalConvention),
        normals: &mut [[f32; 3]],
    ) -> Result<()> {
        if self.coherence.is_none() || frame.z.is_some() {
            self.render_rows(frame, first_row, out)?;
            return self.render_normal_rows(frame, first_row, normal, normals);
        }
        frame.validate_rows(normals)?;
        self.check_normal(normal.0, normal.1)?;
        if out.len() != normals.len() * self.outputs() {
            return Err(Error::InvalidParam {
                name: "out",
                value: out.len() as f64,
                range: "outputs × the normals' pixels values",
            });
        }
        if normals.is_empty() {
            return Ok(());
        }
        self.normal_pass(frame, first_row, normal, normals, Some(out))
    }

    /// The per-pixel pass of the normals (and, with `values`, of every output) of rows
    /// `first_row..` of `frame`.
    fn normal_pass(
        &self,
        frame: &Frame,
        first_row: u32,
        (weights, strength, convention): (&[f32], f32, NormalConvention),
        normals: &mut [[f32; 3]],
        values: Option<&mut [f32]>,
    ) -> Result<()> {
        let groups = self.for_frame(frame).groups;
        let (w, n) = (frame.width as usize, self.outputs());
        let row = |r: usize, line: &mut [[f32; 3]], mut vals: Option<&mut [f32]>| {
            let y = frame.origin[1] + (f64::from(first_row) + r as f64 + 0.5) / frame.scale;
            let mut v = [0.0f32; LANES];
            let mut g = [[0.0f32; 2]; LANES];
            for (i, px) in line.iter_mut().enumerate() {
                let x = frame.origin[0] + (i as f64 + 0.5) / frame.scale;
                self.gradient_into(&groups, [x, y], &mut v[..n], &mut g[..n]);
                let (mut hx, mut hy) = (0.0f32, 0.0f32);
                for (k, &wk) in weights.iter().enumerate() {
                    hx += wk * g[k][0];
                    hy += wk * g[k][1];
                }
                *px = normal_from_gradient([hx, hy], strength, convention);
                if let Some(o) = vals.as_deref_mut() {
                    o[i * n..(i + 1) * n].copy_from_slice(&v[..n]);
                }
            }
        };
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            match values {
                Some(out) => normals
                    .par_chunks_mut(w)
                    .zip(out.par_chunks_mut(w * n))
                    .enumerate()
                    .for_each(|(r, (line, vals))| row(r, line, Some(vals))),
                None => normals
                    .par_chunks_mut(w)
                    .enumerate()
                    .for_each(|(r, line)| row(r, line, None)),
            }
        }
        #[cfg(not(feature = "rayon"))]
        match values {
            Some(out) => normals
                .chunks_mut(w)
                .zip(out.chunks_mut(w * n))
                .enumerate()
                .for_each(|(r, (line, vals))| row(r, line, Some(vals))),
            None => normals
                .chunks_mut(w)
                .enumerate()
                .for_each(|(r, line)| row(r, line, None)),
        }
        Ok(())
    }
}

impl Material {
    /// Each group of this material filtered at every level of [`crate::FilteredLevels`] (cheap:
    /// the tiles are shared), for [`Self::eval_3d_filtered`].
    #[must_use]
    pub fn filtered_levels(&self) -> Vec<crate::FilteredLevels> {
        self.groups.iter().map(Texture::filtered_levels).collect()
    }

    /// [`Self::eval_3d`] for a sample of `footprint` exemplar pixels (a ray caster's): each group
    /// from its `levels` ([`Self::filtered_levels`] of this material), then the rotation into
    /// the maps and their clamps. Equal to [`Self::eval_3d`] for a footprint of 1 or less.
    ///
    /// # Panics
    /// If `levels` is not this material's.
    #[must_use]
    pub fn eval_3d_filtered(
        &self,
        levels: &[crate::FilteredLevels],
        p: impl Point<3>,
        footprint: f32,
    ) -> Vec<f32> {
        assert_eq!(
            levels.len(),
            self.groups.len(),
            "levels of another material"
        );
        let p = p.coords();
        let mut v = [0.0f32; LANES];
        for (g, l) in levels.iter().enumerate() {
            v[g * GROUP..g * GROUP + GROUP].copy_from_slice(&l.eval_3d(p, footprint));
        }
        let mut out = vec![0.0; self.outputs()];
        self.mix_into(&v, &mut out);
        out
    }
}

/// Each band's lower-triangular coherence factor (row-major packed, as the model stores it) as
/// a full `channels × channels` matrix.
fn full_coherence(bands: &[Vec<f32>], channels: usize) -> Vec<Vec<f32>> {
    bands
        .iter()
        .map(|l| {
            let mut full = vec![0.0f32; channels * channels];
            for r in 0..channels {
                for e in 0..=r {
                    full[r * channels + e] = l[r * (r + 1) / 2 + e];
                }
            }
            full
        })
        .collect()
}

/// Unit vector `k` of `n` dimensions, or `(1, 1, 1)` for a group of one (a grey photo's axis).
fn unit(k: usize, n: usize) -> Vec<f32> {
    if n == 1 {
        return vec![1.0; 3];
    }
    (0..3).map(|j| if j == k { 1.0 } else { 0.0 }).collect()
}

#[cfg(all(test, feature = "image"))]
mod tests {
    use super::*;
    use crate::{AnalysisParams, Example, MapExample, fit_normal_map};

    fn map_set(set: &str, names: &[&str]) -> Vec<MapExample> {
        names
            .iter()
            .map(|n| {
                let path = format!(
                    "{}/../../testdata/maps/{set}/{n}.png",
                    env!("CARGO_MANIFEST_DIR")
                );
                MapExample::new(*n, Example::open(&path).expect("test map"))
            })
            .collect()
    }

    /// Central difference of output `j` along `axis` with step `h`.
    fn central(m: &Material, p: [f64; 2], axis: usize, h: f64) -> Vec<f64> {
        let (mut a, mut b) = (p, p);
        a[axis] += h;
        b[axis] -= h;
        let (fa, fb) = (m.eval(a), m.eval(b));
        fa.iter()
            .zip(&fb)
            .map(|(x, y)| (f64::from(*x) - f64::from(*y)) / (2.0 * h))
            .collect()
    }

    /// The material's gradient (coherent bands, two groups, transfer curves, the rotation into
    /// the maps and their clamps) against central differences of `eval` at 600 points. A point
    /// where the differences with two step sizes disagree lies near a kink (a curve's knot, a
    /// spline cell's boundary, a blending triangle's edge, a clamp) and is skipped; the others must
    /// agree to 1e-3 of the output's RMS gradient.
    #[test]
    fn material_gradient_matches_finite_differences() {
        for structure in [crate::StructureMode::Off, crate::StructureMode::On] {
            gradient_matches_finite_differences(structure);
        }
    }

    fn gradient_matches_finite_differences(structure: crate::StructureMode) {
        let maps = map_set("bark_nexuiz", &["albedo", "height"]);
        let m = crate::analyze_maps(&maps, &AnalysisParams::default().with_structure(structure))
            .expect("analysis");
        assert_eq!(
            m.has_structure(),
            structure == crate::StructureMode::On,
            "{structure:?}"
        );
        assert_eq!(m.outputs(), 4, "albedo RGB + height");
        assert!(m.coherence.is_some(), "a material has band coherence");
        let (h1, h2) = (1.0 / 128.0, 1.0 / 256.0);
        let mut rng = crate::noise::SplitMix64::new(0x5EED, 5);
        let points: Vec<[f64; 2]> = (0..600)
            .map(|_| {
                [0, 1]
                    .map(|_| (rng.next_f64() * 80.0 - 40.0) as f32)
                    .map(f64::from)
            })
            .collect();
        let grads: Vec<MaterialGradient> =
            points.iter().map(|&p| m.eval_with_gradient(p)).collect();
        let scale: Vec<f64> = (0..4)
            .map(|j| {
                let ss: f64 = grads
                    .iter()
                    .map(|g| {
                        g.gradient[j]
                            .iter()
                            .map(|&v| f64::from(v).powi(2))
                            .sum::<f64>()
                    })
                    .sum();
                (ss / grads.len() as f64).sqrt().max(1e-6)
            })
            .collect();
        let (mut skipped, mut worst) = (0usize, 0.0f64);
        for (p, g) in points.iter().zip(&grads) {
            assert_eq!(g.value, m.eval(*p), "value at {p:?}");
            let mut errs = Vec::new();
            let mut kink = false;
            for axis in 0..2 {
                let (d1, d2) = (central(&m, *p, axis, h1), central(&m, *p, axis, h2));
                for j in 0..4 {
                    if (d1[j] - d2[j]).abs() > 2e-4 * scale[j] {
                        kink = true;
                    }
                    errs.push((f64::from(g.gradient[j][axis]) - d1[j]).abs() / scale[j]);
                }
            }
            if kink {
                skipped += 1;
            } else {
                worst = errs.iter().copied().fold(worst, f64::max);
            }
        }
        let skipped = skipped as f64 / points.len() as f64;
        eprintln!(
            "bark material ({structure:?}): skipped {skipped:.3}, worst relative error {worst:.2e}"
        );
        // Measured: 28.5% skipped, worst 2.4e-4 (as a photo's texture: the differences' own
        // error); with the structure layer 24.3%, 2.6e-4.
        assert!(skipped < 0.4, "too many points near kinks: {skipped}");
        assert!(worst < 1e-3, "worst relative error {worst:.2e}");
    }

    /// The raster render equals the point evaluation (both paths: the coherent material and a
    /// photo's model as one map).
    #[test]
    fn render_equals_eval() {
        let maps = map_set("bark_nexuiz", &["albedo", "height"]);
        let m = crate::analyze_maps(
            &maps,
            &AnalysisParams::default().with_structure(crate::StructureMode::Off),
        )
        .expect("analysis");
        let photo = crate::analyze_maps(
            &maps[..1],
            &AnalysisParams::default().with_structure(crate::StructureMode::Off),
        )
        .expect("photo");
        for (what, mat) in [("material", &m), ("photo", &photo)] {
            let frame = Frame::new(48, 40).with_origin([-17.25, 300.5]);
            let img = mat.render(&frame).expect("render");
            let n = mat.outputs();
            let mut worst = 0.0f32;
            for y in 0..40u32 {
                for x in 0..48u32 {
                    let p = [-17.25 + f64::from(x) + 0.5, 300.5 + f64::from(y) + 0.5];
                    let e = mat.eval(p);
                    let i = (y * 48 + x) as usize * n;
                    for j in 0..n {
                        worst = worst.max((img[i + j] - e[j]).abs());
                    }
                }
            }
            // Measured: material 1.8e-7 (its bands rendered one at a time on the raster path),
            // photo 1.2e-7; the raster path's own tests allow 1e-5.
            eprintln!("{what}: render vs eval {worst:e}");
            assert!(worst < 2e-5, "{what}: render differs from eval by {worst}");
        }
    }

    /// One pass for values and normals gives what the two passes give, with band coherence (one
    /// evaluation with the gradient per pixel) and without (the raster path for the values).
    #[test]
    fn values_and_normals_in_one_pass_equal_two_passes() {
        let maps = map_set("bark_nexuiz", &["albedo", "height"]);
        let m = crate::analyze_maps(
            &maps,
            &AnalysisParams::default().with_structure(crate::StructureMode::Off),
        )
        .expect("analysis");
        let mut off = m.model().clone();
        off.band_coherence = None;
        let off = Material::from_model(off).expect("material");
        assert!(m.coherence.is_some() && off.coherence.is_none());
        for (what, mat) in [("coherent", &m), ("independent", &off)] {
            for frame in [
                Frame::new(40, 24).with_origin([-17.25, 300.5]),
                Frame::new(40, 24).with_origin([5.0, 9.0]).with_scale(0.25),
            ] {
                let n = mat.outputs();
                let (k, convention) = mat.normal_defaults();
                let weights = mat.height_weights();
                let options = (&weights[..], k, convention);
                let (mut v1, mut n1) = (vec![0.0f32; 40 * 24 * n], vec![[0.0f32; 3]; 40 * 24]);
                mat.render_rows(&frame, 0, &mut v1).expect("values");
                mat.render_normal_rows(&frame, 0, options, &mut n1)
                    .expect("normals");
                let (mut v2, mut n2) = (vec![0.0f32; 40 * 24 * n], vec![[0.0f32; 3]; 40 * 24]);
                mat.render_rows_with_normals(&frame, 0, &mut v2, options, &mut n2)
                    .expect("one pass");
                let dv = v1
                    .iter()
                    .zip(&v2)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0f32, f32::max);
                let dn = n1
                    .iter()
                    .flatten()
                    .zip(n2.iter().flatten())
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0f32, f32::max);
                eprintln!("{what} {frame:?}: values {dv:e}, normals {dn:e}");
                // Measured: both equal bit for bit (the gradient path's values are eval's). The
                // values' bar is render = eval's, which leaves room for a reordered sum.
                assert!(dv < 2e-5, "{what} {frame:?}: values differ by {dv}");
                assert!(dn == 0.0, "{what} {frame:?}: normals differ by {dn}");
            }
        }
        let mut short = vec![0.0f32; 3];
        let mut normals = vec![[0.0f32; 3]; 40];
        let weights = m.height_weights();
        assert!(
            m.render_rows_with_normals(
                &Frame::new(40, 24),
                0,
                &mut short,
                (&weights, 1.0, NormalConvention::OpenGl),
                &mut normals
            )
            .is_err(),
            "values of other rows than the normals' are refused"
        );
    }

    /// The normal map's green channel follows the convention: it rises with the height's slope
    /// down the image for OpenGL and falls for DirectX, and tilts against `∂h/∂x` in red.
    #[test]
    fn normal_conventions_follow_the_height_slope() {
        let maps = map_set("bark_nexuiz", &["albedo", "height"]);
        let m = crate::analyze_maps(
            &maps,
            &AnalysisParams::default().with_structure(crate::StructureMode::Off),
        )
        .expect("analysis");
        let (w, h) = (96u32, 96u32);
        let frame = Frame::new(w, h);
        let values = m.render(&frame).expect("render");
        let hi = m.map_outputs(m.map_index("height").expect("height")).start;
        let n = m.outputs();
        let height = |x: u32, y: u32| f64::from(values[(y * w + x) as usize * n + hi]);
        let weights = m.height_weights();
        assert_eq!(weights[hi], 1.0, "the height map is the height");
        for convention in [NormalConvention::OpenGl, NormalConvention::DirectX] {
            let mut normals = vec![[0.0f32; 3]; (w * h) as usize];
            m.render_normal_rows(&frame, 0, (&weights, 8.0, convention), &mut normals)
                .expect("normals");
            let (mut gx, mut gy) = (Vec::new(), Vec::new());
            let (mut nx, mut ny) = (Vec::new(), Vec::new());
            for y in 1..h - 1 {
                for x in 1..w - 1 {
                    gx.push(0.5 * (height(x + 1, y) - height(x - 1, y)));
                    gy.push(0.5 * (height(x, y + 1) - height(x, y - 1)));
                    let v = normals[(y * w + x) as usize];
                    nx.push(f64::from(v[0]));
                    ny.push(f64::from(v[1]));
                    let len = v.iter().map(|c| c * c).sum::<f32>().sqrt();
                    assert!((len - 1.0).abs() < 1e-5, "unit normal: {len}");
                }
            }
            let r = |a: Vec<f64>, b: Vec<f64>| crate::measure::correlation_matrix(&[a, b])[0][1];
            let (rx, ry) = (r(nx, gx), r(ny, gy));
            eprintln!("{convention:?}: r(n_x, dh/dx) = {rx:.3}, r(n_y, dh/dy) = {ry:.3}");
            // Measured on this render: |r| about 0.9 (finite differences of the rendered
            // height against the analytic normals).
            let sign = if convention == NormalConvention::OpenGl {
                1.0
            } else {
                -1.0
            };
            assert!(rx < -0.7, "{convention:?}: red falls with dh/dx (r = {rx})");
            assert!(
                sign * ry > 0.7,
                "{convention:?}: green follows the convention (r = {ry})"
            );
        }
    }

    /// The fit of a photographed normal map finds the conventions that the map set's SOURCES
    /// measured by the curl of the normal field: DirectX for `plaster_cube2`, OpenGL for the two
    /// Nexuiz sets.
    #[test]
    fn normal_map_fit_finds_each_sets_convention() {
        for (set, want) in [
            ("plaster_cube2", NormalConvention::DirectX),
            ("bark_nexuiz", NormalConvention::OpenGl),
            ("concrete_nexuiz", NormalConvention::OpenGl),
        ] {
            let maps = map_set(set, &["height", "normal"]);
            let fit = fit_normal_map(&maps[0].example, &maps[1].example).expect("fit");
            eprintln!("{set}: {fit:?}");
            assert_eq!(fit.convention, want, "{set}");
            // Measured: r = 0.82–0.96, strengths 3.8–11.9.
            assert!(fit.correlation > 0.7, "{set}: r = {}", fit.correlation);
            assert!(
                fit.strength > 1.0 && fit.strength < 30.0,
                "{set}: {}",
                fit.strength
            );
        }
    }
}
