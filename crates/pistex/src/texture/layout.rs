//! The model as the shaders read it: [`ShaderModel`], the `Model` struct of `shader/pistex.wgsl`.
//!
//! This struct is the one description of the GPU layout: [`Texture::shader_words`] is its bytes,
//! the shader module's constants are written from the Rust constants, and a test checks every
//! member's offset against the WGSL struct as naga lays it out.

use bytemuck::{Pod, Zeroable};

use super::{Output, Texture};
use crate::histogram::Z_MAX;
use crate::model::Model;
use crate::noise::Tiling;

/// Bands the shader layout holds: [`Model::MAX_BANDS`].
pub const SHADER_MAX_BANDS: usize = Model::MAX_BANDS;
/// Transfer intervals (quantiles − 1) the shader layout holds.
pub const SHADER_MAX_INTERVALS: usize = Model::MAX_QUANTILES - 1;
/// Words (`u32`) of a [`ShaderModel`].
pub const MODEL_WORDS: usize = size_of::<ShaderModel>() / 4;

/// One channel of [`ShaderModel`]: the WGSL `Channel` struct. Every member is a `vec4` or an array
/// of them, so that the uniform and storage layouts agree and there is no padding.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct ShaderChannel {
    /// RGB axis of the channel (w unused).
    pub axis: [f32; 4],
    /// Transfer curve: `z0`, `1/step`, `step`, number of intervals (`K − 1`).
    pub curve: [f32; 4],
    /// Tails: `q_0`, `m_0`, `q_{K−1}`, `m_{K−1}`; for a Gaussian channel `x` is the mean.
    pub tails: [f32; 4],
    /// `x`: 0 = quantiles, 1 = Gaussian; `y`: the channel's band count.
    pub kind: [u32; 4],
    /// The output's clamp: `min`, `max`, 0, 0 (`∓f32::MAX` for none).
    pub range: [f32; 4],
    /// Gain of each band on the 2D tile, 4 per `vec4`.
    pub gains: [[f32; 4]; SHADER_MAX_BANDS / 4],
    /// Gain of each band on the 3D tile.
    pub gains_3d: [[f32; 4]; SHADER_MAX_BANDS / 4],
    /// Per band: 2D tile offset `x`, `y`, the blending key `hash32(salt)`, and the first row of the
    /// band's tile in the stacked 2D tile texture ([`Texture::shader_tile_2d`]: 0 for an isotropic
    /// model, `i·n` for band `i` of an anisotropic one).
    pub offsets: [[u32; 4]; SHADER_MAX_BANDS],
    /// Per band: 3D tile offset `x`, `y`, `z`, 0.
    pub offsets_3d: [[u32; 4]; SHADER_MAX_BANDS],
    /// Per interval `j` of the transfer curve: `c0 + t(c1 + t(c2 + t·c3))`.
    pub cubics: [[f32; 4]; SHADER_MAX_INTERVALS],
}

/// The model as the shaders read it (uniform buffer at group 0, binding 0): the WGSL `Model`
/// struct.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct ShaderModel {
    /// Channels, bands (the largest count), tile edge `n`, 3D tile edge `n3`.
    pub info: [u32; 4],
    /// `x`: tiling (0 periodic, 1 blend); `y`: 1 if solid bands carry phase gains; `z`: solid
    /// tiling (0 periodic, 1 blend); `w`: tile coefficients per pixel in band 0
    /// ([`crate::noise::NoiseKind::density`]: 1 Cook–DeRose, 2 isotropic).
    pub flags: [u32; 4],
    /// The 3D tile's phase coefficients `k0..k7` ([`crate::noise::Tile::phase_coefficients`]).
    pub solid_phase: [[f32; 4]; 2],
    /// The clamp of the output colour: the photo's RGB minimum (`-f32::MAX` for none), 0.
    pub rgb_min: [f32; 4],
    /// The photo's RGB maximum (`f32::MAX` for none), 0.
    pub rgb_max: [f32; 4],
    /// Up to three channels; unused ones are zero.
    pub channels: [ShaderChannel; 3],
    /// Per band, the split of the origin that the shader's 2D points are relative to
    /// ([`Self::with_origin`], docs/METHOD.md §20): `e_x, e_y` (the origin less the band's
    /// shift, in exemplar pixels) and `ρ_x, ρ_y` (the shift modulo the tile edge). All 0 for the
    /// origin 0, where points are absolute.
    pub origin: [[f32; 4]; SHADER_MAX_BANDS],
    /// Per band, the blending-lattice shift of the 2D origin's split: `x`, `y`, 0, 0.
    pub origin_lattice: [[i32; 4]; SHADER_MAX_BANDS],
    /// Per band, `e_x, e_y, e_z, 0` of the 3D origin's split.
    pub origin_3d: [[f32; 4]; SHADER_MAX_BANDS],
    /// Per band, `ρ_x, ρ_y, ρ_z, 0` of the 3D origin's split.
    pub origin_3d_tile: [[f32; 4]; SHADER_MAX_BANDS],
    /// Per band, the blending-lattice shift of the 3D origin's split: `x`, `y`, `z`, 0.
    pub origin_3d_lattice: [[i32; 4]; SHADER_MAX_BANDS],
    /// The structure layer (docs/METHOD.md §21): all zero for a model without one.
    pub structure: ShaderStructure,
}

/// The structure layer of [`ShaderModel`]: the WGSL `Structure` struct, read by
/// `shader/structure.wgsl` (docs/SHADERS.md, "The structure layer").
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct ShaderStructure {
    /// 1 with a layer, the weight exponent γ, the hash key `lowbias32(seed)`, 1 if patches flip.
    pub info: [u32; 4],
    /// The detail image's width and height in texels, its mip levels, 0.
    pub size: [u32; 4],
    /// `1/e_x`, `1/e_y` of the lattice (per exemplar pixel), the fade's start and end (`log2` of
    /// the footprint).
    pub lattice: [f32; 4],
    /// `e_x` and `e_y` each split into a part with 8 fractional bits and the rest (`hi`, `lo`,
    /// `hi`, `lo`), so that vertex centres are whole pixels as in `f64`.
    pub edge: [f32; 4],
    /// The fractions of the origin vertex's centre before rounding (`x` hi, lo, `y` hi, lo).
    pub centre: [f32; 4],
    /// The origin's lattice coordinates less its vertex (`a`, `b`), and that vertex's rounded
    /// centre less the origin (`x`, `y`, exemplar pixels).
    pub origin: [f32; 4],
    /// The origin's lattice vertex (`a`, `b`, wrapped to 32 bits as the hash reads them), 0, 0.
    pub origin_ids: [i32; 4],
    /// The level of detail of `eval`: the layer's share `alpha`, the mip level `level + t`, 0, 0.
    pub lod: [f32; 4],
    /// The lattice edge `e_x` as the low and high words of an `f64` (for
    /// [`ShaderModel::with_origin`]; the shader does not read it), 0, 0.
    pub edge_f64: [u32; 4],
}

/// One mip level of the structure layer's detail texture ([`Texture::shader_detail`]).
#[derive(Clone, Debug, PartialEq)]
pub struct DetailLevel {
    /// Width and height in texels.
    pub size: [u32; 2],
    /// RGBA texels, row by row.
    pub texels: Vec<[f32; 4]>,
}

impl ShaderStructure {
    /// The layer placed for points relative to `origin`, with its lattice edges `[e_x, e_y]`.
    fn place(&mut self, [ex, ey]: [f64; 2], origin: [f64; 2]) {
        // Split so that `hi + e_hi·k` is exact in f32 for |k·e| < 2^15.
        let hi = |v: f64| ((v * 256.0).round() / 256.0) as f32;
        let split = |v: f64| [hi(v), (v - f64::from(hi(v))) as f32];
        let b = origin[1] / ey;
        let a = origin[0] / ex - 0.5 * b;
        let (ia, ib) = (a.floor(), b.floor());
        let kx = ex * (ia + 0.5 * ib);
        let ky = ey * ib;
        let (cx, cy) = (kx.floor(), ky.floor());
        let [ex_hi, ex_lo] = split(ex);
        let [ey_hi, ey_lo] = split(ey);
        self.edge = [ex_hi, ex_lo, ey_hi, ey_lo];
        let [fx_hi, fx_lo] = split(kx - cx);
        let [fy_hi, fy_lo] = split(ky - cy);
        self.centre = [fx_hi, fx_lo, fy_hi, fy_lo];
        self.origin = [
            (a - ia) as f32,
            (b - ib) as f32,
            (cx - origin[0]) as f32,
            (cy - origin[1]) as f32,
        ];
        // The hash reads a vertex's coordinates modulo 2^32 (docs/FORMAT.md §9).
        self.origin_ids = [ia as i64 as i32, ib as i64 as i32, 0, 0];
        self.lattice[0] = (1.0 / ex) as f32;
        self.lattice[1] = (1.0 / ey) as f32;
        let bits = ex.to_bits();
        self.edge_f64 = [bits as u32, (bits >> 32) as u32, 0, 0];
    }

    /// The lattice edge `e_x` of [`Self::edge_f64`].
    fn edge_x(&self) -> f64 {
        f64::from_bits(u64::from(self.edge_f64[0]) | (u64::from(self.edge_f64[1]) << 32))
    }
}

impl ShaderModel {
    /// This model with its points relative to `origin` (exemplar pixels; `[x, y, z]`, `z` for the
    /// solid texture): the shader's `eval(p)` is then the texture at `origin + p`, with `origin`
    /// kept in `f64` on the CPU and each band's coordinate split as [`Texture::eval`] splits it
    /// (docs/METHOD.md §20). A shader far from the origin uploads this for a nearby origin and
    /// passes small offsets from it; the origin 0 gives the plain model.
    #[must_use]
    pub fn with_origin(mut self, origin: [f64; 3]) -> Self {
        use crate::noise::{
            lattice_2d, lattice_3d, limit_coordinate, split_axis_3d, split_x, split_y,
        };
        let o = origin.map(limit_coordinate);
        let (n, n3) = (self.info[2].max(1), self.info[3].max(1));
        let mut s = f64::from(self.flags[3].max(1));
        for i in 0..(self.info[1] as usize).min(SHADER_MAX_BANDS) {
            let (x, m) = split_x((o[0] - 0.5) * s);
            let (y, j) = split_y((o[1] - 0.5) * s);
            let e = |v: f64, shift: f64| (v - shift / s) as f32;
            let rho = |shift: f64, n: u32| shift.rem_euclid(f64::from(n)) as f32;
            self.origin[i] = [
                e(o[0], x.shift),
                e(o[1], y.shift),
                rho(x.shift, n),
                rho(y.shift, n),
            ];
            let k = lattice_2d(m, j);
            self.origin_lattice[i] = [k[0], k[1], 0, 0];
            let a = o.map(|v| split_axis_3d((v - 0.5) * s));
            self.origin_3d[i] = [
                e(o[0], a[0].0.shift),
                e(o[1], a[1].0.shift),
                e(o[2], a[2].0.shift),
                0.0,
            ];
            self.origin_3d_tile[i] = [
                rho(a[0].0.shift, n3),
                rho(a[1].0.shift, n3),
                rho(a[2].0.shift, n3),
                0.0,
            ];
            let k = lattice_3d(a.map(|v| v.1));
            self.origin_3d_lattice[i] = [k[0], k[1], k[2], 0];
            s *= 0.5;
        }
        if self.structure.info[0] == 1 {
            let ex = self.structure.edge_x();
            let lattice = crate::structure::Lattice::new(ex);
            self.structure.place(lattice.edges(), [o[0], o[1]]);
        }
        self
    }
}

impl Texture {
    /// The model in the layout of the WGSL `Model` struct. Builds the 3D tile if needed (its gains
    /// are part of the layout).
    #[must_use]
    pub fn shader_model(&self) -> ShaderModel {
        let solid = self.solid();
        let mut m = ShaderModel::zeroed();
        m.info = [
            self.channels.len() as u32,
            self.bands as u32,
            self.model.tile_size,
            self.model.tile_size_3d,
        ];
        m.flags[0] = u32::from(self.model.tiling == Tiling::Blend);
        m.flags[2] = u32::from(solid.tiling == Tiling::Blend);
        m.flags[3] = self.model.noise.density() as u32;
        if let Some(k) = solid.phase {
            m.flags[1] = 1;
            m.solid_phase = [[k[0], k[1], k[2], k[3]], [k[4], k[5], k[6], k[7]]];
        }
        let [lo, hi] = self
            .model
            .rgb_range
            .unwrap_or([[-f32::MAX; 3], [f32::MAX; 3]]);
        m.rgb_min = [lo[0], lo[1], lo[2], 0.0];
        m.rgb_max = [hi[0], hi[1], hi[2], 0.0];
        for (c, (ch, out)) in self.channels.iter().zip(&mut m.channels).enumerate() {
            self.shader_channel(c, ch, (&solid.gains[c], &solid.off[c]), out);
        }
        if let Some(s) = &self.structure {
            let p = s.layer.placement();
            let size = s.layer.size();
            let st = &mut m.structure;
            st.info = [
                1,
                p.sharpness,
                crate::structure::lowbias32(p.seed),
                u32::from(p.flip),
            ];
            st.size = [size[0], size[1], p.levels, 0];
            st.lattice[2..].copy_from_slice(&p.fade);
            st.lod = [s.lod.alpha, s.lod.level as f32 + s.lod.t, 0.0, 0.0];
            st.place(s.lattice.edges(), [0.0, 0.0]);
        }
        m
    }

    /// Channel `c` of [`Self::shader_model`] (`ch`, and its 3D tile's gains and offsets): its
    /// axis, output range and transfer, and its bands' gains and offsets.
    fn shader_channel(
        &self,
        c: usize,
        ch: &super::ChannelEval,
        (gains_3d, off_3d): (&[f32], &[[u32; 3]]),
        out: &mut ShaderChannel,
    ) {
        let axis = &self.model.channels[c].axis;
        out.axis = [axis[0], axis[1], axis[2], 0.0];
        let range = match &ch.output {
            Output::Curve(t) => t.range(),
            Output::Gaussian(_, r) => *r,
        };
        let [lo, hi] = range.unwrap_or([-f32::MAX, f32::MAX]);
        out.range = [lo, hi, 0.0, 0.0];
        Self::shader_output(&ch.output, out);
        out.kind[1] = ch.gains.len() as u32;
        for (i, &g) in ch.gains.iter().enumerate().take(SHADER_MAX_BANDS) {
            out.gains[i / 4][i % 4] = g;
        }
        for (i, &g) in gains_3d.iter().enumerate().take(SHADER_MAX_BANDS) {
            out.gains_3d[i / 4][i % 4] = g;
        }
        for (i, (o, key)) in ch
            .off
            .iter()
            .zip(&ch.key)
            .enumerate()
            .take(SHADER_MAX_BANDS)
        {
            out.offsets[i] = [o[0], o[1], *key, self.shader_tile_row(i)];
        }
        for (i, o) in off_3d.iter().enumerate().take(SHADER_MAX_BANDS) {
            out.offsets_3d[i] = [o[0], o[1], o[2], 0];
        }
    }

    /// The transfer of a channel's `output` in [`ShaderChannel`]'s curve, tails, cubics and kind.
    fn shader_output(output: &Output, out: &mut ShaderChannel) {
        match output {
            Output::Curve(t) => {
                let (v, s) = (t.values(), t.slopes());
                let k = v.len();
                out.curve = [-Z_MAX, 1.0 / t.step(), t.step(), (k - 1) as f32];
                out.tails = [v[0], s[0], v[k - 1], s[k - 1]];
                for (dst, src) in out.cubics.iter_mut().zip(t.cubics()) {
                    *dst = *src;
                }
            }
            Output::Gaussian(mean, _) => {
                out.tails[0] = *mean;
                out.kind[0] = 1;
            }
        }
    }

    /// First row of band `i`'s tile in [`Self::shader_tile_2d`].
    fn shader_tile_row(&self, i: usize) -> u32 {
        if self.is_anisotropic() {
            i as u32 * self.model.tile_size
        } else {
            0
        }
    }

    /// The 2D tile texture the shader reads (binding 1, r32float, `n` wide): the model's tile
    /// (`n` rows), or for an anisotropic model the tiles of its bands stacked from band 0 down
    /// (`bands · n` rows; band `i` at rows `i·n..(i+1)·n`). Texel `(x, y)` is entry `x + n·y`.
    /// Returns the row count and the texels.
    #[must_use]
    pub fn shader_tile_2d(&self) -> (u32, std::borrow::Cow<'_, [f32]>) {
        if !self.is_anisotropic() {
            return (
                self.model.tile_size,
                std::borrow::Cow::Borrowed(self.tile.data()),
            );
        }
        let mut data = Vec::with_capacity(self.bands * self.tile.data().len());
        for i in 0..self.bands {
            data.extend_from_slice(self.band_tile(i).data());
        }
        (
            self.bands as u32 * self.model.tile_size,
            std::borrow::Cow::Owned(data),
        )
    }

    /// The structure layer's detail texture the shader reads (binding 5, `detail`; docs/SHADERS.md,
    /// "The structure layer"): one entry per mip level, finest first, each its width and height
    /// and its RGBA texels row by row (the layer's channels in r, g, b; the rest 0). Upload it as
    /// rgba16float with these mip levels. `None` without a layer.
    #[must_use]
    pub fn shader_detail(&self) -> Option<Vec<DetailLevel>> {
        let s = self.structure.as_ref()?;
        let (layer, nc) = (&s.layer, s.layer.channels());
        let size = layer.size();
        Some(
            (0..layer.placement().levels as usize)
                .map(|l| {
                    let texels = layer
                        .level(l)
                        .chunks_exact(nc)
                        .map(|t| std::array::from_fn(|c| t.get(c).copied().unwrap_or(0.0)))
                        .collect();
                    DetailLevel {
                        size: [size[0] >> l, size[1] >> l],
                        texels,
                    }
                })
                .collect(),
        )
    }

    /// [`Self::shader_model`] as [`MODEL_WORDS`] 32-bit words (floats as their bits): what a uniform
    /// or storage buffer of the shader's `Model` holds.
    #[must_use]
    pub fn shader_words(&self) -> Vec<u32> {
        bytemuck::cast_slice(&[self.shader_model()]).to_vec()
    }

    /// [`Self::shader_words`] of the model [`ShaderModel::with_origin`] `origin`: for a shader
    /// whose points are relative to `origin`.
    #[must_use]
    pub fn shader_words_at(&self, origin: [f64; 3]) -> Vec<u32> {
        bytemuck::cast_slice(&[self.shader_model().with_origin(origin)]).to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::histogram::TransferCurve;

    /// The curve as a shader reads it from [`ShaderChannel`] (docs/FORMAT.md §5): the tails
    /// beyond the end knots, the interval's cubic inside.
    fn shader_curve(c: &ShaderChannel, z: f32) -> f32 {
        let [z0, inv_step, step, last] = c.curve;
        let [q0, m0, q1, m1] = c.tails;
        let s = (z - z0) * inv_step;
        if s <= 0.0 {
            q0 + m0 * (z - z0)
        } else if s >= last {
            q1 + m1 * (s - last) * step
        } else {
            let j = s as usize;
            let t = s - j as f32;
            let [c0, c1, c2, c3] = c.cubics[j];
            c0 + t * (c1 + t * (c2 + t * c3))
        }
    }

    #[test]
    fn shader_parameters_evaluate_to_the_curve() {
        let curve = TransferCurve::new(&[0.05, 0.1, 0.12, 0.3, 0.31, 0.31, 0.5, 0.7, 0.71, 0.95]);
        let mut out = ShaderChannel::zeroed();
        Texture::shader_output(&Output::Curve(curve.clone()), &mut out);
        assert_eq!(out.kind[0], 0, "a quantile channel");
        for i in 0..=800 {
            let z = -4.0 + 0.01 * i as f32;
            let (got, want) = (shader_curve(&out, z), curve.eval(z));
            // The same f32 operations as `eval`: measured equal.
            assert!((got - want).abs() < 1e-6, "z = {z}: {got} vs {want}");
        }
        let mut out = ShaderChannel::zeroed();
        Texture::shader_output(&Output::Gaussian(0.4, None), &mut out);
        assert_eq!((out.kind[0], out.tails[0]), (1, 0.4), "a Gaussian channel");
    }
}
