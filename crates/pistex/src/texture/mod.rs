//! The procedural texture: evaluation at any point, in 2D and 3D, and raster rendering.

use std::sync::{Arc, OnceLock};

use crate::color::ColorBasis;
use crate::error::{Error, Result};
use crate::histogram::TransferCurve;
use crate::model::{Model, Transfer};
use crate::noise::{
    Cell, Dims, SAMPLE_PHASE, Tile, Tiling, band_offsets, blended_band_3d, blended_taps, cell,
    phase_gain_3d, split_2d, split_3d, taps_2d, taps_3d,
};
use crate::progress::{Progress, Stage};
use wide::f32x4;

mod filter;
mod frame;
mod gradient;
mod layout;
mod points;
mod raster;
mod solid;

pub use filter::{FilteredLevels, band_fade};
pub use frame::Frame;
pub use gradient::Gradient;
pub use layout::{
    DetailLevel, MODEL_WORDS, SHADER_MAX_BANDS, SHADER_MAX_INTERVALS, ShaderChannel, ShaderModel,
    ShaderStructure,
};
use solid::Solid;

/// A procedural texture: a [`Model`] with its noise tiles built, ready to evaluate.
///
/// Cheap to clone (tiles are shared). The 3D tile is built on the first solid evaluation.
#[derive(Clone)]
pub struct Texture {
    model: Model,
    basis: ColorBasis,
    tile: Arc<Tile>,
    channels: Vec<ChannelEval>,
    /// Largest band count over the channels.
    bands: usize,
    /// Per band: whether any channel gives it a non-zero gain (others are skipped).
    active: Vec<bool>,
    /// The index of channel 0 among the channels whose band offsets it shares a seed with (0, or a
    /// material's group, [`Self::with_tile_at`]).
    channel_base: usize,
    solid: Arc<OnceLock<Solid>>,
    /// Per channel, where the solid's gains come from: the model's `weights_3d`, or the 2D gains
    /// they are refitted from (the channels' own, except for a tileable texture, whose rescaled 2D
    /// gains leave the solid texture as it was).
    solid_basis: Arc<Vec<SolidSource>>,
    /// Per band, its own 2D tile (tileable textures, [`Self::tileable`]); `None`: the model's tile.
    band_tiles: Option<Arc<Vec<Arc<Tile>>>>,
    /// The structure layer, the lattice it is placed on and the level of detail it is read at
    /// (docs/METHOD.md §21); `None` without one.
    structure: Option<Structure>,
}

/// A texture's structure layer as it evaluates it.
#[derive(Clone, Debug)]
struct Structure {
    layer: crate::structure::Layer,
    lattice: crate::structure::Lattice,
    lod: crate::structure::Lod,
}

#[derive(Clone, Debug)]
struct ChannelEval {
    /// Gain of each band on the 2D tile: `w_i/σ_M` with histogram matching, `w_i` without.
    gains: Vec<f32>,
    /// What turns a weight into a gain: `1/σ_M` with histogram matching, 1 without.
    scale: f64,
    /// Integer tile offset `o_i` per band, per axis (2D).
    off: Vec<[u32; 2]>,
    /// `hash32` of the blending salt, per band.
    key: Vec<u32>,
    output: Output,
}

#[derive(Clone, Debug)]
enum Output {
    Curve(TransferCurve),
    /// `mean + z`, clamped to the range if there is one.
    Gaussian(f32, Option<[f32; 2]>),
}

impl std::fmt::Debug for Texture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Texture")
            .field("model", &self.model)
            .field("noise_variance", &self.tile.variance())
            .finish_non_exhaustive()
    }
}

/// Where a channel's solid (3D) gains come from (docs/FORMAT.md §7).
#[derive(Clone, Debug)]
enum SolidSource {
    /// The model's `weights_3d`, as gains.
    Stored(Vec<f32>),
    /// Refitted from these 2D gains on first 3D use.
    Refit(Vec<f32>),
}

impl SolidSource {
    fn gains_mut(&mut self) -> &mut Vec<f32> {
        match self {
            Self::Stored(g) | Self::Refit(g) => g,
        }
    }

    fn len(&self) -> usize {
        match self {
            Self::Stored(g) | Self::Refit(g) => g.len(),
        }
    }
}

/// The weights `w` times `scale`, as `f32` gains.
fn scaled(w: &[f32], scale: f64) -> Vec<f32> {
    w.iter().map(|&w| (f64::from(w) * scale) as f32).collect()
}

/// Per band: whether any channel gives it a non-zero gain.
fn active_bands(channels: &[ChannelEval], bands: usize) -> Vec<bool> {
    (0..bands)
        .map(|i| {
            channels
                .iter()
                .any(|c| c.gains.get(i).is_some_and(|&g| g != 0.0))
        })
        .collect()
}

/// The per-band tiles of an anisotropic model (docs/FORMAT.md §2c), `None` for an isotropic one.
/// Bands without a profile share the model's tile.
fn anisotropic_tiles(model: &Model, tile: &Arc<Tile>) -> Option<Arc<Vec<Arc<Tile>>>> {
    let a = model.anisotropy.as_ref().filter(|a| !a.is_isotropic())?;
    let sigma2 = tile.variance();
    let make = |i: usize| {
        let profile = a.band(i);
        if is_flat(profile) {
            return Arc::clone(tile);
        }
        // The model is validated, so the size is a valid 2D tile edge.
        Tile::shared_anisotropic(model.seed, model.tile_size, profile, sigma2)
            .unwrap_or_else(|_| Arc::clone(tile))
    };
    #[cfg(feature = "rayon")]
    let tiles = {
        use rayon::prelude::*;
        (0..model.bands()).into_par_iter().map(make).collect()
    };
    #[cfg(not(feature = "rayon"))]
    let tiles = (0..model.bands()).map(make).collect();
    Some(Arc::new(tiles))
}

/// Whether a band's angular profile is flat (empty or all zeros): the band reads the model's tile.
fn is_flat(profile: &[f32]) -> bool {
    profile.iter().all(|&v| v == 0.0)
}

use crate::noise::limit_coordinate;

/// The largest coordinate magnitude (exemplar pixels) evaluated as given: beyond it a coordinate
/// is evaluated at ±this limit (`2^52`, where an `f64` still resolves a pixel). Below `2^42`
/// (4.4·10¹²) a coordinate keeps better than a thousandth of a pixel: every band's coordinate is
/// split into a super-cell shift and an `f32` remainder (docs/METHOD.md §20).
pub const MAX_EVAL_COORDINATE: f64 = crate::noise::MAX_EVAL_COORDINATE;

/// A point's coordinates in exemplar pixels, as `[f64; N]` or `[f32; N]`: what the evaluation
/// functions take. `f64` keeps the precision of coordinates far from the origin (an `f32` of 10⁹
/// is a multiple of 64); an `f32` point evaluates as the same point in `f64`.
pub trait Point<const N: usize>: Copy {
    /// The coordinates in `f64`.
    fn coords(self) -> [f64; N];
}

impl<const N: usize> Point<N> for [f64; N] {
    #[inline(always)]
    fn coords(self) -> [f64; N] {
        self
    }
}

impl<const N: usize> Point<N> for [f32; N] {
    #[inline(always)]
    fn coords(self) -> [f64; N] {
        self.map(f64::from)
    }
}

/// Points per parallel task of [`Texture::eval_many`]: enough to outweigh a task's overhead (about
/// a microsecond) by far, few enough to share a few thousand points between the threads.
pub const EVAL_BATCH: usize = 256;

impl Texture {
    /// Builds the texture of a model: validates it, generates its 2D tile, derives the band gains.
    ///
    /// # Errors
    /// [`Error::InvalidModel`] or [`Error::UnsupportedFormat`] if the model is not valid.
    pub fn from_model(model: Model) -> Result<Self> {
        model.validate()?;
        if let Some(maps) = &model.maps {
            return Err(Error::MaterialModel {
                maps: maps.len(),
                what: "pistex::Texture",
            });
        }
        let tile = Tile::shared(model.seed, model.tile_size, Dims::Two, model.noise)?;
        Ok(Self::with_tile(model, tile))
    }

    /// Builds the texture of a validated model whose 2D tile is already built (analysis builds it
    /// once for σ_N²).
    pub(crate) fn with_tile(model: Model, tile: Arc<Tile>) -> Self {
        Self::with_tile_at(model, tile, 0)
    }

    /// [`Self::with_tile`] for channels `channel_base..` of a larger set (a group of a material's
    /// channels, [`crate::Material`]): channel `c` of `model` takes the band offsets of channel
    /// `channel_base + c`, so that every channel of the material has noise of its own.
    pub(crate) fn with_tile_at(model: Model, tile: Arc<Tile>, channel_base: usize) -> Self {
        debug_assert!(
            tile.size() == model.tile_size && tile.dims() == Dims::Two,
            "tile must be the model's 2D tile"
        );
        let sigma2 = tile.variance();
        let mut channels: Vec<ChannelEval> = model
            .channels
            .iter()
            .enumerate()
            .map(|(c, ch)| Self::channel_eval(&model, ch, channel_base + c, sigma2))
            .collect();
        let basis = ColorBasis::from_axes(
            model
                .channels
                .iter()
                .map(|c| std::array::from_fn(|k| c.axis.get(k).copied().unwrap_or(0.0)))
                .collect(),
        );
        let bands = model.bands();
        let solid_basis = Arc::new(
            model
                .channels
                .iter()
                .zip(&channels)
                .map(|(ch, eval)| match &ch.weights_3d {
                    Some(w3) => SolidSource::Stored(scaled(w3, eval.scale)),
                    None => SolidSource::Refit(eval.gains.clone()),
                })
                .collect(),
        );
        // In 2D the procedural bands keep only the low band under a structure layer (the solid
        // texture above keeps the full gains: it has no layer, docs/METHOD.md §21.5).
        let structure = model.structure.as_ref().map(|layer| {
            for (ch, g) in channels.iter_mut().zip(layer.band_gain()) {
                for (x, &k) in ch.gains.iter_mut().zip(g) {
                    *x *= k;
                }
            }
            Structure {
                lattice: crate::structure::Lattice::new(layer.placement().edge),
                layer: layer.clone(),
                lod: crate::structure::Lod::FULL,
            }
        });
        let active = active_bands(&channels, bands);
        let band_tiles = anisotropic_tiles(&model, &tile);
        Self {
            structure,
            bands,
            active,
            channel_base,
            model,
            basis,
            tile,
            channels,
            solid: Arc::new(OnceLock::new()),
            solid_basis,
            band_tiles,
        }
    }

    /// The evaluation state of the model's channel `ch`, whose band offsets are those of channel
    /// `index` (of the material's channels), on a tile of variance `sigma2`.
    fn channel_eval(
        model: &Model,
        ch: &crate::model::Channel,
        index: usize,
        sigma2: f64,
    ) -> ChannelEval {
        let sigma_m = ch.sigma.unwrap_or_else(|| ch.natural_sigma(sigma2));
        let (scale, output) = match &ch.transfer {
            Transfer::Quantiles(q) => (
                if sigma_m > 0.0 { 1.0 / sigma_m } else { 0.0 },
                Output::Curve(TransferCurve::new(q).with_range(ch.range)),
            ),
            Transfer::Gaussian { mean } => (1.0, Output::Gaussian(*mean, ch.range)),
        };
        let gains = scaled(&ch.weights, scale);
        let (off, key) = (0..ch.weights.len())
            .map(|i| {
                let o = band_offsets(model.seed, index, i, model.tile_size, model.tile_size_3d);
                (o.tile_2d, o.key)
            })
            .unzip();
        ChannelEval {
            gains,
            scale,
            off,
            key,
            output,
        }
    }

    /// Whether the model has an angular profile (docs/FORMAT.md §2c): its bands read tiles of their
    /// own, shaped by direction.
    #[must_use]
    pub fn is_anisotropic(&self) -> bool {
        self.model
            .anisotropy
            .as_ref()
            .is_some_and(|a| !a.is_isotropic())
    }

    /// Parses and builds a texture from the JSON of a model file.
    ///
    /// # Errors
    /// As [`Model::from_json`].
    pub fn from_json(text: &str) -> Result<Self> {
        Self::from_model(Model::from_json(text)?)
    }

    /// The model as JSON text (docs/FORMAT.md).
    #[must_use]
    pub fn to_json(&self) -> String {
        self.model.to_json()
    }

    /// The model behind this texture.
    #[must_use]
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The 2D noise tile.
    #[must_use]
    pub fn tile(&self) -> &Tile {
        &self.tile
    }

    /// σ_N² of the 2D tile (see [`Tile::variance`]).
    #[must_use]
    pub fn noise_variance(&self) -> f64 {
        self.tile.variance()
    }

    /// The colour at `p = [x, y]` in exemplar pixels (x right, y down; pixel `(i, j)` covers
    /// `[i, i+1) × [j, j+1)`). Defined for every finite coordinate (beyond ±[`MAX_EVAL_COORDINATE`]
    /// it is evaluated at that limit); 3 channels × bands × 9 taps. Runs [`Self::eval_filtered`]
    /// compiled for the processor's instruction-set level ([`crate::simd::level`]): the same bits
    /// at every level.
    #[must_use]
    pub fn eval(&self, p: impl Point<2>) -> [f32; 3] {
        let mut out = [[0.0; 3]];
        self.eval_batch_at(crate::simd::level(), &[p.coords()], &mut out);
        out[0]
    }

    /// [`Self::eval`] at every point of `points`, in order: the same values, computed in parallel
    /// (rayon, with the `rayon` feature) in batches of [`EVAL_BATCH`] points, eight points at a
    /// time in SIMD lanes (about 2.3× `eval` point by point on one core). For points on a grid,
    /// [`Self::render`] is much faster (docs/PERFORMANCE.md).
    #[must_use]
    pub fn eval_many<P: Point<2> + Sync>(&self, points: &[P]) -> Vec<[f32; 3]> {
        self.eval_many_at(crate::simd::level(), points)
    }

    /// [`Self::eval_many`] at instruction-set level `level` (or the best available below it): each
    /// batch runs eight points at a time in lanes (points.rs), compiled for that level (raster.rs,
    /// `eval_batch_at`), with [`Self::eval`]'s bits at every level.
    pub(crate) fn eval_many_at<P: Point<2> + Sync>(
        &self,
        level: crate::simd::Level,
        points: &[P],
    ) -> Vec<[f32; 3]> {
        let level = level.available_at_most();
        let mut out = vec![[0.0f32; 3]; points.len()];
        let batch = |(p, o): (&[P], &mut [[f32; 3]])| {
            let mut at = [[0.0f64; 2]; EVAL_BATCH];
            for (a, p) in at.iter_mut().zip(p) {
                *a = p.coords();
            }
            self.eval_batch_at(level, &at[..p.len()], o);
        };
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            points
                .par_chunks(EVAL_BATCH)
                .zip(out.par_chunks_mut(EVAL_BATCH))
                .for_each(batch);
        }
        #[cfg(not(feature = "rayon"))]
        points
            .chunks(EVAL_BATCH)
            .zip(out.chunks_mut(EVAL_BATCH))
            .for_each(batch);
        out
    }

    /// [`Self::eval`] for a pixel that covers `footprint` exemplar pixels: bands finer than the
    /// footprint are faded out by [`band_fade`] (frequency clamping, as the shader's fragment
    /// entry does with screen-space derivatives). The histogram curves are this texture's: call it
    /// on [`Self::filtered_curves`] of the same footprint to keep the photo's contrast, as
    /// [`Self::filtered`] does for a whole frame.
    #[must_use]
    #[inline(always)]
    pub fn eval_filtered(&self, p: impl Point<2>, footprint: f32) -> [f32; 3] {
        let p = p.coords().map(limit_coordinate);
        let mut z = [0.0f32; 3];
        let mut s = f64::from(self.model.noise.density());
        for i in 0..self.bands {
            let fade = band_fade(i as u32, footprint);
            if fade > 0.0 {
                let noise = self.band_noise(i, p, s);
                for (c, ch) in self.channels.iter().enumerate() {
                    if let Some(&g) = ch.gains.get(i) {
                        z[c] += fade * g * noise[c];
                    }
                }
            }
            s *= 0.5;
        }
        self.add_structure(p, footprint, &mut z);
        self.finish(z)
    }

    /// Adds the structure layer's value at `p` (within [`MAX_EVAL_COORDINATE`]) to the channel
    /// sums `z`: read at `footprint` when it is positive, else at the texture's own level of detail
    /// (full resolution, or [`Self::filtered`]'s).
    #[inline(always)]
    pub(crate) fn add_structure(&self, p: [f64; 2], footprint: f32, z: &mut [f32]) {
        if let Some(s) = &self.structure {
            let lod = if footprint > 0.0 {
                s.layer.lod(footprint)
            } else {
                s.lod
            };
            s.layer.add(&s.lattice, &lod, p, z);
        }
    }

    /// [`Self::add_structure`] at the pixel centres of row `y` of `frame` (at `eval`'s
    /// coordinates), the patches of neighbouring pixels computed once: the same bits. Inlined
    /// into the raster's copies for each instruction set.
    #[inline(always)]
    pub(crate) fn add_structure_row(&self, frame: &Frame, y: f64, z: &mut [[f32; 4]]) {
        if let Some(s) = &self.structure {
            let mut cache = crate::structure::PatchCache::default();
            for (i, z) in z.iter_mut().enumerate() {
                let x = limit_coordinate(frame.origin[0] + (i as f64 + 0.5) / frame.scale);
                s.layer
                    .add_cached(&s.lattice, &s.lod, [x, y], &mut z[..3], &mut cache);
            }
        }
    }

    /// Whether the texture has a structure layer (docs/METHOD.md §21).
    #[must_use]
    pub fn has_structure(&self) -> bool {
        self.structure.is_some()
    }

    /// The structure layer and the lattice it is placed on, if the texture has one.
    #[must_use]
    pub fn structure(&self) -> Option<(&crate::structure::Layer, &crate::structure::Lattice)> {
        self.structure.as_ref().map(|s| (&s.layer, &s.lattice))
    }

    /// This texture without its structure layer: the Gaussian model it was refitted from, with
    /// every band at its full gain (what `--structure off` analyses, and what the solid texture
    /// evaluates). The same texture when it has no layer.
    #[must_use]
    pub fn without_structure(&self) -> Texture {
        if self.structure.is_none() {
            return self.clone();
        }
        let mut model = self.model.clone();
        model.structure = None;
        model.format = crate::model::FORMAT;
        Self::with_tile_at(model, Arc::clone(&self.tile), self.channel_base)
    }

    /// Band `i`'s unit-gain noise at `p` (already within [`MAX_EVAL_COORDINATE`]) for each channel,
    /// `s` the band's coefficients per pixel: what [`Self::eval_filtered`] multiplies by the
    /// channel's gain; 0 for a channel without band `i`. A material with band coherence mixes
    /// these between channels before the gains (docs/METHOD.md §18.2). The band coordinate
    /// `(p − 0.5)·s` is split into a super-cell shift and an `f32` remainder ([`split_2d`],
    /// docs/METHOD.md §20), so that any coordinate keeps its precision.
    #[inline(always)]
    pub(crate) fn band_noise(&self, i: usize, p: [f64; 2], s: f64) -> [f32; 3] {
        let mut out = [0.0f32; 3];
        if !self.active[i] {
            return out;
        }
        let tile = self.band_tile(i);
        let (n, data) = (tile.size(), tile.data());
        let split = split_2d([(p[0] - 0.5) * s, (p[1] - 0.5) * s]);
        let v = split.tile(n);
        let (cx, cy) = (cell(v[0] + SAMPLE_PHASE, n), cell(v[1] + SAMPLE_PHASE, n));
        let corners = match self.model.tiling {
            Tiling::Blend => Some(split.corners()),
            Tiling::Periodic => None,
        };
        for (c, ch) in self.channels.iter().enumerate() {
            let Some(&o) = ch.off.get(i) else {
                continue;
            };
            out[c] = match &corners {
                Some(k) => blended_taps(data, n, k, &cx, &cy, o, ch.key[i]),
                None => taps_2d(data, n, &cx, &cy, o),
            };
        }
        out
    }

    /// This texture with band `i` alone at unit gain and no transfer curve: each channel's
    /// render is its [`Self::band_noise`] of band `i` (0 for a channel without it, or for every
    /// channel when no channel gives it a gain), on the raster path. For textures whose rotation
    /// is the identity and that have no RGB clamp (a material's groups), which render their band
    /// noise through these one band at a time (docs/METHOD.md §18.2).
    pub(crate) fn band_probe(&self, i: usize) -> Texture {
        let mut t = self.clone();
        // The band's noise alone: a structure layer is added to the sums by the caller.
        t.structure = None;
        let on = self.active.get(i).copied().unwrap_or(false);
        for ch in &mut t.channels {
            for (b, g) in ch.gains.iter_mut().enumerate() {
                *g = if on && b == i { 1.0 } else { 0.0 };
            }
            ch.output = Output::Gaussian(0.0, None);
        }
        t.active = active_bands(&t.channels, t.bands);
        t
    }

    /// The gain of channel `c` on band `i` (0 beyond its bands).
    #[inline]
    pub(crate) fn gain(&self, c: usize, i: usize) -> f32 {
        self.channels
            .get(c)
            .and_then(|ch| ch.gains.get(i))
            .copied()
            .unwrap_or(0.0)
    }

    /// The band count and band 0's coefficients per pixel.
    pub(crate) fn band_layout(&self) -> (usize, f64) {
        (self.bands, f64::from(self.model.noise.density()))
    }

    /// The transfer of each channel's sum, without the rotation into RGB or its clamp.
    #[inline]
    pub(crate) fn transfer(&self, z: [f32; 3]) -> [f32; 3] {
        let mut d = [0.0f32; 3];
        for (c, ch) in self.channels.iter().enumerate() {
            d[c] = ch.output.apply(z[c]);
        }
        d
    }

    /// Transfer of the channel sums, recorrelation into RGB, and the clamp to the photo's RGB range.
    #[inline]
    fn finish(&self, z: [f32; 3]) -> [f32; 3] {
        let d = self.transfer(z);
        let rgb = self.basis.correlate(&d[..self.channels.len()]);
        match &self.model.rgb_range {
            Some([lo, hi]) => [0, 1, 2].map(|k| rgb[k].max(lo[k]).min(hi[k])),
            None => rgb,
        }
    }

    /// [`Self::finish`] of a whole row of channel sums `z` into `out`, with the same arithmetic per
    /// pixel (so the same bits), four pixels at a time: their sums transposed into one vector per
    /// channel, the curves, the recorrelation and the clamp in vectors, transposed back.
    #[inline(always)]
    pub(crate) fn finish_row(&self, z: &[[f32; 4]], out: &mut [[f32; 3]]) {
        let nc = self.channels.len();
        let axes = self.basis.axes();
        let range = self
            .model
            .rgb_range
            .map(|[lo, hi]| [lo.map(f32x4::splat), hi.map(f32x4::splat)]);
        let mut zs = z.chunks_exact(4);
        let mut outs = out.chunks_exact_mut(4);
        for (zc, oc) in (&mut zs).zip(&mut outs) {
            let planes = f32x4::transpose([zc[0], zc[1], zc[2], zc[3]].map(f32x4::from));
            let mut d = [f32x4::ZERO; 3];
            for ((d, ch), &p) in d.iter_mut().zip(&self.channels).zip(&planes) {
                *d = ch.output.apply4(p);
            }
            let mut rgb = [f32x4::ZERO; 3];
            for (a, &v) in axes.iter().zip(&d[..nc]) {
                for k in 0..3 {
                    rgb[k] += f32x4::splat(a[k]) * v;
                }
            }
            if let Some([lo, hi]) = range {
                for k in 0..3 {
                    rgb[k] = rgb[k].max(lo[k]).min(hi[k]);
                }
            }
            let px = f32x4::transpose([rgb[0], rgb[1], rgb[2], f32x4::ZERO]);
            for (o, p) in oc.iter_mut().zip(px) {
                let p = p.to_array();
                *o = [p[0], p[1], p[2]];
            }
        }
        for (o, z) in outs.into_remainder().iter_mut().zip(zs.remainder()) {
            *o = self.finish([z[0], z[1], z[2]]);
        }
    }

    /// The colour of the solid texture at `p = [x, y, z]` in exemplar pixels: 3D wavelet noise with
    /// the same histograms, its band gains refitted so that planar slices have the 2D texture's
    /// octave powers ([`Self::solid_gains`], docs/METHOD.md §10). 3 channels × bands × 27 taps.
    #[must_use]
    pub fn eval_3d(&self, p: impl Point<3>) -> [f32; 3] {
        let p = p.coords().map(limit_coordinate);
        let solid = self.solid();
        let n = solid.tile.size();
        let data = solid.tile.data();
        let mut z = [0.0f32; 3];
        let mut s = f64::from(self.model.noise.density());
        for i in 0..self.bands {
            if solid.active.get(i).copied().unwrap_or(false) {
                let split = split_3d(p.map(|v| (v - 0.5) * s));
                let u = split.tile(n);
                let cells: [Cell; 3] = u.map(|v| cell(v + SAMPLE_PHASE, n));
                let pg = solid.phase.map_or(1.0, |k| phase_gain_3d(&k, &cells));
                let corners = match solid.tiling {
                    Tiling::Blend => Some(split.corners()),
                    Tiling::Periodic => None,
                };
                let qz = u[2] + SAMPLE_PHASE;
                for (c, (gains, off)) in solid.gains.iter().zip(&solid.off).enumerate() {
                    if let (Some(g), Some(&o)) = (gains.get(i), off.get(i)) {
                        z[c] += g * match &corners {
                            Some(k) => {
                                let key = solid.key[c][i];
                                let phase = solid.phase.as_ref();
                                blended_band_3d(data, n, k, &cells[0], &cells[1], qz, o, key, phase)
                            }
                            None => pg * taps_3d(data, n, &cells, o),
                        };
                    }
                }
            }
            s *= 0.5;
        }
        self.finish(z)
    }

    /// The 2D tile band `i` reads: the model's tile, or for an anisotropic model (or a
    /// [`Self::tileable`] texture) the band's own. Panics for a band beyond the model's.
    #[inline]
    #[must_use]
    pub fn band_tile(&self, i: usize) -> &Tile {
        self.band_tiles.as_ref().map_or(&self.tile, |t| &t[i])
    }

    /// A version of this texture whose 2D renders repeat every `period` pixels in x and y without
    /// a seam (`period` a multiple of 64). Each band reads a tile of its own whose period divides
    /// the band's share of the period, `period·D/2^i` coefficients (`D` coefficients per pixel in
    /// band 0, [`crate::noise::NoiseKind::density`]): the largest even divisor of it up
    /// to the model's tile edge (so fine bands repeat inside the period, as with the paper's
    /// periodic tile). A band for which no tile of at least 8 coefficients fits (its wavelength
    /// is beyond `period/8` px) is left out, with its variance: a `period`-px image cannot hold it.
    /// Gains are rescaled by each tile's σ_N² and blending is off (the output repeats anyway).
    /// Solid (3D) evaluation is unchanged: [`Self::eval_3d`] gives the same values as this texture's
    /// source.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] if `period` is not a positive multiple of 64.
    pub fn tileable(&self, period: u32) -> Result<Texture> {
        if period == 0 || !period.is_multiple_of(64) {
            return Err(Error::InvalidParam {
                name: "period",
                value: f64::from(period),
                range: "positive multiples of 64",
            });
        }
        let mut out = self.clone();
        out.model.tiling = Tiling::Periodic;
        let sigma2 = self.tile.variance();
        let max = self.model.tile_size;
        let mut tiles = Vec::with_capacity(self.bands);
        // Coefficients of band i per `period` px: period·D/2^i (D per pixel in band 0).
        let coefficients = u64::from(period) * self.model.noise.density() as u64;
        for i in 0..self.bands {
            let step = 1u64 << i.min(63);
            let span = if coefficients.is_multiple_of(step) {
                u32::try_from(coefficients / step).unwrap_or(0)
            } else {
                0
            };
            let edge = (8..=max.min(span))
                .rev()
                .find(|d| d % 2 == 0 && span.is_multiple_of(*d));
            let profile = self.model.band_profile(i);
            let (tile, scale) = match edge {
                Some(d) => {
                    let t = if is_flat(profile) {
                        Tile::shared(self.model.seed, d, Dims::Two, self.model.noise)?
                    } else {
                        Tile::shared_anisotropic(self.model.seed, d, profile, sigma2)?
                    };
                    let scale = (sigma2 / t.variance()).sqrt() as f32;
                    (t, scale)
                }
                None => (Arc::clone(&self.tile), 0.0),
            };
            for ch in &mut out.channels {
                if let Some(g) = ch.gains.get_mut(i) {
                    *g *= scale;
                }
            }
            tiles.push(tile);
        }
        out.active = active_bands(&out.channels, out.bands);
        out.band_tiles = Some(Arc::new(tiles));
        if let Some(s) = &mut out.structure {
            s.lattice = crate::structure::Lattice::periodic(s.layer.placement().edge, period);
        }
        // `solid` and `solid_basis` stay shared with the source: the same solid texture.
        Ok(out)
    }

    /// Renders `frame` into a new buffer of `width · height` RGB values, row-major.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] if the frame is not valid (see [`Frame::validate`]) or holds more
    /// than [`Frame::MAX_BUFFER_PIXELS`] pixels (stream larger frames with [`Self::render_rows`]).
    pub fn render(&self, frame: &Frame) -> Result<Vec<[f32; 3]>> {
        self.render_with_progress(frame, &mut ())
    }

    /// As [`Self::render`], reporting rows done to `progress` ([`Stage::Render`]).
    ///
    /// # Errors
    /// As [`Self::render`].
    pub fn render_with_progress(
        &self,
        frame: &Frame,
        progress: &mut dyn Progress,
    ) -> Result<Vec<[f32; 3]>> {
        let pixels = frame.validate_buffer()?;
        let (w, h) = (frame.width as usize, frame.height as usize);
        let mut out = vec![[0.0f32; 3]; pixels];
        let block = 32;
        for (k, chunk) in out.chunks_mut(w * block).enumerate() {
            self.render_rows(frame, (k * block) as u32, chunk)?;
            let done = ((k + 1) * block).min(h) as u64;
            progress.report(Stage::Render, done, h as u64);
        }
        Ok(out)
    }

    /// Renders the rows `first_row..` of `frame` that fit in `out` (a whole number of rows), in
    /// parallel when the `rayon` feature is on. Every row is computed on its own, so the output is
    /// the same for any number of threads. This is the building block of streaming renders.
    ///
    /// Uses the raster path (shared spline weights and filtered tile rows, 3 taps per band, channel
    /// and corner), which equals [`Self::eval`] up to rounding, at any origin (docs/METHOD.md §20).
    ///
    /// # Errors
    /// [`Error::InvalidParam`] if the frame is not valid (see [`Frame::validate`]), or if `out` is
    /// not a whole number of rows.
    pub fn render_rows(&self, frame: &Frame, first_row: u32, out: &mut [[f32; 3]]) -> Result<()> {
        frame.validate_rows(out)?;
        if out.is_empty() {
            return Ok(());
        }
        let filtered = self.for_frame(frame);
        let t = filtered.as_ref().unwrap_or(self);
        t.render_rows_raster(frame, first_row, out);
        Ok(())
    }

    /// [`Self::render_rows`] by one [`Self::eval`] or [`Self::eval_3d`] per pixel (of
    /// [`Self::for_frame`]'s texture): the reference of the raster path's tests. `out` holds whole
    /// rows of a valid frame.
    #[cfg(test)]
    pub(crate) fn render_rows_pointwise(
        &self,
        frame: &Frame,
        first_row: u32,
        out: &mut [[f32; 3]],
    ) {
        let filtered = self.for_frame(frame);
        filtered
            .as_ref()
            .unwrap_or(self)
            .render_rows_points(frame, first_row, out);
    }

    /// [`Self::render_rows`] of a whole frame, by the raster path
    /// at instruction-set level `level`: for the tests of the levels.
    #[cfg(test)]
    pub(crate) fn render_rows_at(
        &self,
        level: crate::simd::Level,
        frame: &Frame,
        out: &mut [[f32; 3]],
    ) {
        let filtered = self.for_frame(frame);
        filtered
            .as_ref()
            .unwrap_or(self)
            .render_rows_raster_at(level, frame, 0, out);
    }

    #[cfg(test)]
    fn render_rows_points(&self, frame: &Frame, first_row: u32, out: &mut [[f32; 3]]) {
        let w = frame.width as usize;
        let level = crate::simd::level();
        let row = |(r, line): (usize, &mut [[f32; 3]])| {
            let y = frame.origin[1] + (f64::from(first_row) + r as f64 + 0.5) / frame.scale;
            let x = |i: usize| frame.origin[0] + (i as f64 + 0.5) / frame.scale;
            match frame.z {
                Some(z) => {
                    for (i, px) in line.iter_mut().enumerate() {
                        *px = self.eval_3d([x(i), y, z]);
                    }
                }
                // The row's points through `eval`'s batches, eight in lanes: `eval`'s values.
                None => {
                    let points: Vec<[f64; 2]> = (0..line.len()).map(|i| [x(i), y]).collect();
                    self.eval_batch_at(level, &points, line);
                }
            }
        };
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            out.par_chunks_mut(w).enumerate().for_each(row);
        }
        #[cfg(not(feature = "rayon"))]
        out.chunks_mut(w).enumerate().for_each(row);
    }
}

impl Output {
    /// [`Self::apply`] in four lanes, the same bits.
    #[inline(always)]
    fn apply4(&self, z: f32x4) -> f32x4 {
        match self {
            Self::Curve(curve) => curve.eval4(z),
            Self::Gaussian(mean, None) => f32x4::splat(*mean) + z,
            Self::Gaussian(mean, Some([lo, hi])) => (f32x4::splat(*mean) + z)
                .max(f32x4::splat(*lo))
                .min(f32x4::splat(*hi)),
        }
    }

    #[inline]
    fn apply(&self, z: f32) -> f32 {
        match self {
            Self::Curve(curve) => curve.eval(z),
            Self::Gaussian(mean, None) => mean + z,
            Self::Gaussian(mean, Some([lo, hi])) => (mean + z).max(*lo).min(*hi),
        }
    }
}
