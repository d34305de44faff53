//! The procedural texture: evaluation at any point, in 2D and 3D, and raster rendering.

use std::sync::{Arc, OnceLock};

use crate::color::ColorBasis;
use crate::error::{Error, Result};
use crate::histogram::TransferCurve;
use crate::model::{Model, Tiling, Transfer};
use crate::noise::band::{blended_taps, taps_2d, taps_3d};
use crate::noise::rng::SplitMix64;
use crate::noise::{Cell, Tile, blend_corners, cell, hash32};
use crate::progress::{Progress, Stage};

mod layout;
mod raster;

pub use layout::{MODEL_WORDS, SHADER_MAX_BANDS, SHADER_MAX_INTERVALS};

/// Fractional phase at which band 0 samples its tile at pixel centres.
///
/// The variance of band-limited wavelet noise sampled on a grid depends on the grid's phase
/// (METHOD §8: ≈ 0.363 at integer positions, ≈ 0.171 at half-integers, 0.269 on average for n = 128).
/// Band `i` at exemplar position `x` reads its tile at `q = (x − 0.5)·2^-i + o_i + SAMPLE_PHASE`
/// with an integer offset `o_i`, so pixel centres of a scale-1 render put band 0 exactly at this
/// phase, where the grid variance equals the mean variance σ_N² the weights are computed with
/// (the grid variance over σ_N² is 1.349 at phase 0, 0.636 at 0.5, and 1.0000 at 0.2597 for every
/// one of 64 seeds of 128² tiles).
/// Coarser bands sample 2^i phases per coefficient and average out.
/// (Test `band_0_pixel_variance_matches_sigma`.)
pub const SAMPLE_PHASE: f32 = 0.2597;

/// First offset stream; channel `c`, band `i` uses stream `OFFSET_STREAM_BASE + 64·c + i`.
pub const OFFSET_STREAM_BASE: u64 = 0x1000;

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
    solid: Arc<OnceLock<Solid>>,
    /// Whether the 3D gains are refitted for slices ([`Self::solid_gains`]).
    solid_fit: bool,
    /// Per band, its own 2D tile (tileable textures, [`Self::tileable`]); `None`: the model's tile.
    band_tiles: Option<Arc<Vec<Arc<Tile>>>>,
}

#[derive(Clone, Debug)]
struct ChannelEval {
    /// Gain of each band on the 2D tile: `w_i/σ_M` with histogram matching, `w_i` without.
    gains: Vec<f32>,
    /// Integer tile offset `o_i` per band, per axis (2D).
    off: Vec<[u32; 2]>,
    /// `hash32` of the blending salt, per band.
    key: Vec<u32>,
    output: Output,
}

#[derive(Clone, Debug)]
enum Output {
    Curve(TransferCurve),
    Gaussian(f32),
}

#[derive(Debug)]
struct Solid {
    tile: Arc<Tile>,
    /// Per channel, per band: gain on the 3D tile, scaled by `σ_N(2D)/σ_N(3D)`.
    gains: Vec<Vec<f32>>,
    /// Per channel, per band: integer 3D tile offset.
    off: Vec<Vec<[u32; 3]>>,
}

impl std::fmt::Debug for Texture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Texture")
            .field("model", &self.model)
            .field("noise_variance", &self.tile.variance())
            .finish_non_exhaustive()
    }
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

/// The share of band `i` kept for a pixel footprint of `footprint` exemplar pixels (0: no
/// filtering): whole while the footprint is at most one tile coefficient of the band (`2^i` px),
/// fading linearly to nothing at two. The rule of [`Texture::eval_filtered`] and of the shader.
#[must_use]
pub fn band_fade(i: u32, footprint: f32) -> f32 {
    let spacing = (1u32 << i.min(31)) as f32;
    (2.0 - footprint / spacing).clamp(0.0, 1.0)
}

/// Integer tile offsets and the blending salt of channel `c`, band `i` (FORMAT.md §4).
fn offsets(seed: u64, c: usize, i: usize, n2: u32, n3: u32) -> ([u32; 2], [u32; 3], u32) {
    let mut rng = SplitMix64::new(seed, OFFSET_STREAM_BASE + 64 * c as u64 + i as u64);
    let o2 = [rng.next_below(n2), rng.next_below(n2)];
    let o3 = [rng.next_below(n3), rng.next_below(n3), rng.next_below(n3)];
    let salt = (rng.next_u64() >> 32) as u32;
    (o2, o3, salt)
}

impl Texture {
    /// Builds the texture of a model: validates it, generates its 2D tile, derives the band gains.
    ///
    /// # Errors
    /// [`Error::InvalidModel`] or [`Error::UnsupportedFormat`] if the model is not valid.
    pub fn from_model(model: Model) -> Result<Self> {
        model.validate()?;
        let tile = Tile::shared(model.seed, model.tile_size, 2);
        Ok(Self::with_tile(model, tile))
    }

    /// Builds the texture of a validated model whose 2D tile is already built (analysis builds it
    /// once for σ_N²).
    pub(crate) fn with_tile(model: Model, tile: Arc<Tile>) -> Self {
        debug_assert!(
            tile.size() == model.tile_size && tile.dims() == 2,
            "tile must be the model's 2D tile"
        );
        let sigma2 = tile.variance();
        let channels: Vec<ChannelEval> = model
            .channels
            .iter()
            .enumerate()
            .map(|(c, ch)| {
                let sigma_m = ch.sigma.unwrap_or_else(|| ch.natural_sigma(sigma2));
                let (gains, output) = match &ch.transfer {
                    Transfer::Quantiles(q) => {
                        let scale = if sigma_m > 0.0 { 1.0 / sigma_m } else { 0.0 };
                        (
                            ch.weights
                                .iter()
                                .map(|&w| (f64::from(w) * scale) as f32)
                                .collect(),
                            Output::Curve(TransferCurve::new(q)),
                        )
                    }
                    Transfer::Gaussian { mean } => (ch.weights.clone(), Output::Gaussian(*mean)),
                };
                let (off, key) = (0..ch.weights.len())
                    .map(|i| {
                        let (o, _, salt) =
                            offsets(model.seed, c, i, model.tile_size, model.tile_size_3d);
                        (o, hash32(salt))
                    })
                    .unzip();
                ChannelEval {
                    gains,
                    off,
                    key,
                    output,
                }
            })
            .collect();
        let basis = ColorBasis::from_axes(model.channels.iter().map(|c| c.axis).collect());
        let bands = model.bands();
        let active = active_bands(&channels, bands);
        Self {
            bands,
            active,
            model,
            basis,
            tile,
            channels,
            solid: Arc::new(OnceLock::new()),
            solid_fit: true,
            band_tiles: None,
        }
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
    /// `[i, i+1) × [j, j+1)`). Defined for every finite coordinate; 3 channels × bands × 9 taps.
    #[must_use]
    pub fn eval(&self, p: [f32; 2]) -> [f32; 3] {
        self.eval_filtered(p, 0.0)
    }

    /// [`Self::eval`] for a pixel that covers `footprint` exemplar pixels: bands finer than the
    /// footprint are faded out by [`band_fade`] (frequency clamping, as the shader's fragment
    /// entry does with screen-space derivatives). The histogram map is applied to the filtered sum
    /// as it is, so heavy zoom-outs lose contrast.
    #[must_use]
    pub fn eval_filtered(&self, p: [f32; 2], footprint: f32) -> [f32; 3] {
        let mut z = [0.0f32; 3];
        let mut s = 1.0f32;
        for i in 0..self.bands {
            let fade = band_fade(i as u32, footprint);
            if self.active[i] && fade > 0.0 {
                let tile = self.band_tile(i);
                let (n, data) = (tile.size(), tile.data());
                let u = [(p[0] - 0.5) * s, (p[1] - 0.5) * s];
                let (cx, cy) = (cell(u[0] + SAMPLE_PHASE, n), cell(u[1] + SAMPLE_PHASE, n));
                let corners = match self.model.tiling {
                    Tiling::Blend => Some(blend_corners(u)),
                    Tiling::Periodic => None,
                };
                for (c, ch) in self.channels.iter().enumerate() {
                    let (Some(g), Some(&o)) = (ch.gains.get(i), ch.off.get(i)) else {
                        continue;
                    };
                    z[c] += fade
                        * g
                        * match &corners {
                            Some(k) => blended_taps(data, n, k, &cx, &cy, o, ch.key[i]),
                            None => taps_2d(data, n, &cx, &cy, o),
                        };
                }
            }
            s *= 0.5;
        }
        self.finish(z)
    }

    /// Transfer of the channel sums and recorrelation into RGB.
    #[inline]
    fn finish(&self, z: [f32; 3]) -> [f32; 3] {
        let mut d = [0.0f32; 3];
        for (c, ch) in self.channels.iter().enumerate() {
            d[c] = ch.output.apply(z[c]);
        }
        self.basis.correlate(&d[..self.channels.len()])
    }

    /// The colour of the solid texture at `p = [x, y, z]` in exemplar pixels: 3D wavelet noise with
    /// the same weights and histograms, each band scaled so that its variance equals the 2D band's.
    /// 3 channels × bands × 27 taps.
    #[must_use]
    pub fn eval_3d(&self, p: [f32; 3]) -> [f32; 3] {
        let solid = self.solid();
        let n = solid.tile.size();
        let data = solid.tile.data();
        let mut z = [0.0f32; 3];
        let mut s = 1.0f32;
        for i in 0..self.bands {
            if self.active[i] {
                let cells: [Cell; 3] = p.map(|v| cell((v - 0.5) * s + SAMPLE_PHASE, n));
                for (c, (gains, off)) in solid.gains.iter().zip(&solid.off).enumerate() {
                    if let (Some(g), Some(&o)) = (gains.get(i), off.get(i)) {
                        z[c] += g * taps_3d(data, n, &cells, o);
                    }
                }
            }
            s *= 0.5;
        }
        self.finish(z)
    }

    fn solid(&self) -> &Solid {
        self.solid.get_or_init(|| {
            let tile = Tile::shared(self.model.seed, self.model.tile_size_3d, 3);
            let ratio = (self.tile.variance() / tile.variance()).sqrt() as f32;
            let gains = self
                .channels
                .iter()
                .map(|ch| {
                    let plain: Vec<f32> = ch.gains.iter().map(|g| g * ratio).collect();
                    if self.solid_fit {
                        self.solid_gains(&ch.gains, tile.variance(), plain)
                    } else {
                        plain
                    }
                })
                .collect();
            let off = self
                .channels
                .iter()
                .enumerate()
                .map(|(c, ch)| {
                    (0..ch.gains.len())
                        .map(|i| {
                            let m = &self.model;
                            offsets(m.seed, c, i, m.tile_size, m.tile_size_3d).1
                        })
                        .collect()
                })
                .collect();
            Solid { tile, gains, off }
        })
    }

    /// 3D gains whose slices have the 2D texture's octave powers (docs/FORMAT.md §7): the powers
    /// `T_j = Σ_i L2[j][i] g_i² σ_N²(2D)` the 2D bands give, refitted by NNLS through the leakage
    /// `L3` of planar slices of 3D bands. Bands beyond the tenth keep the plain `plain` gains.
    fn solid_gains(&self, gains: &[f32], sigma3: f64, plain: Vec<f32>) -> Vec<f32> {
        use crate::analysis::{Window, leakage_matrix, leakage_weights, slice_leakage_matrix};
        let b = gains.len().min(10);
        if b == 0 || gains.iter().all(|&g| g == 0.0) {
            return plain;
        }
        let size = 1u32 << b.max(4);
        let sigma2 = self.tile.variance();
        let l2 = leakage_matrix(
            size,
            size,
            b,
            self.model.tile_size,
            self.model.tiling,
            Window::Hann,
        );
        let l3 = slice_leakage_matrix(size, b, self.model.tile_size_3d, Window::Hann);
        let target: Vec<f64> = (0..b)
            .map(|j| {
                (0..b)
                    .map(|i| l2[j][i] * f64::from(gains[i]).powi(2) * sigma2)
                    .sum()
            })
            .collect();
        let mut out = leakage_weights(&target, &l3, sigma3);
        out.extend_from_slice(&plain[b..]);
        out
    }

    /// The 2D tile band `i` reads.
    #[inline]
    fn band_tile(&self, i: usize) -> &Tile {
        self.band_tiles.as_ref().map_or(&self.tile, |t| &t[i])
    }

    /// A version of this texture whose 2D renders repeat every `period` pixels in x and y without
    /// a seam (`period` a multiple of 64). Each band reads a tile of its own whose period divides
    /// the band's share of the period, `period/2^i` coefficients: the largest even divisor of it up
    /// to the model's tile edge (so fine bands repeat inside the period, as with the paper's
    /// periodic tile). A band for which no tile of at least 8 coefficients fits (its wavelength
    /// is beyond `period/8` px) is left out, with its variance: a `period`-px image cannot hold it.
    /// Gains are rescaled by each tile's σ_N² and blending is off (the output repeats anyway).
    /// Solid (3D) evaluation is unchanged.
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
        for i in 0..self.bands {
            let step = 1u32 << i.min(31);
            let span = if period.is_multiple_of(step) {
                period / step
            } else {
                0
            };
            let edge = (8..=max.min(span))
                .rev()
                .find(|d| d % 2 == 0 && span.is_multiple_of(*d));
            let (tile, scale) = match edge {
                Some(d) => {
                    let t = Tile::shared(self.model.seed, d, 2);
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
        out.solid = Arc::new(OnceLock::new());
        Ok(out)
    }

    /// This texture with the plain 3D gains (`σ_N(2D)/σ_N(3D)` times the 2D ones): what the slice
    /// leakage is measured with.
    pub(crate) fn without_solid_fit(mut self) -> Self {
        self.solid_fit = false;
        self.solid = Arc::new(OnceLock::new());
        self
    }

    /// Renders `frame` into a new buffer of `width · height` RGB values, row-major.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] if the frame is not valid (see [`Frame::validate`]).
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
        frame.validate()?;
        let (w, h) = (frame.width as usize, frame.height as usize);
        let mut out = vec![[0.0f32; 3]; w * h];
        let block = 32;
        for (k, chunk) in out.chunks_mut(w * block).enumerate() {
            self.render_rows(frame, (k * block) as u32, chunk);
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
    /// and corner), which equals [`Self::eval`] up to rounding; frames reaching beyond 2^22 exemplar
    /// pixels from the origin are evaluated point by point.
    ///
    /// # Panics
    /// If `out.len()` is not a multiple of the frame's width.
    pub fn render_rows(&self, frame: &Frame, first_row: u32, out: &mut [[f32; 3]]) {
        assert_eq!(
            out.len() % frame.width as usize,
            0,
            "out must hold whole rows"
        );
        let filtered = self.for_frame(frame);
        let t = filtered.as_ref().unwrap_or(self);
        if Self::raster_fits(frame) {
            t.render_rows_raster(frame, first_row, out);
        } else {
            t.render_rows_points(frame, first_row, out);
        }
    }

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

    /// [`Self::render_rows`] by one [`Self::eval`] or [`Self::eval_3d`] per pixel (of
    /// [`Self::for_frame`]'s texture).
    ///
    /// # Panics
    /// If `out.len()` is not a multiple of the frame's width.
    pub fn render_rows_pointwise(&self, frame: &Frame, first_row: u32, out: &mut [[f32; 3]]) {
        let filtered = self.for_frame(frame);
        filtered
            .as_ref()
            .unwrap_or(self)
            .render_rows_points(frame, first_row, out);
    }

    fn render_rows_points(&self, frame: &Frame, first_row: u32, out: &mut [[f32; 3]]) {
        let w = frame.width as usize;
        assert_eq!(out.len() % w, 0, "out must hold whole rows");
        let row = |(r, line): (usize, &mut [[f32; 3]])| {
            let y = frame.origin[1] + (f64::from(first_row) + r as f64 + 0.5) / frame.scale;
            for (i, px) in line.iter_mut().enumerate() {
                let x = frame.origin[0] + (i as f64 + 0.5) / frame.scale;
                *px = match frame.z {
                    Some(z) => self.eval_3d([x as f32, y as f32, z as f32]),
                    None => self.eval([x as f32, y as f32]),
                };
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
    #[inline]
    fn apply(&self, z: f32) -> f32 {
        match self {
            Self::Curve(curve) => curve.eval(z),
            Self::Gaussian(mean) => mean + z,
        }
    }
}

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
    /// [`Texture::filtered`]. On by default.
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

    /// Checks the frame.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] for a zero size, a non-finite origin or depth, or a scale that is not a
    /// positive finite number.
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
        for v in self.origin {
            if !v.is_finite() {
                return Err(invalid("origin", v, "finite numbers"));
            }
        }
        if let Some(z) = self.z
            && !z.is_finite()
        {
            return Err(invalid("z", z, "finite numbers"));
        }
        Ok(())
    }
}
