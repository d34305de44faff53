//! The model file: the few numbers that make a procedural texture (docs/FORMAT.md).

use crate::error::{Error, Result};
use crate::noise::{Dims, NoiseKind, Tiling};

/// The model format this version writes for a single photo. It reads this one, every earlier one
/// ([`MIN_FORMAT`]), [`MATERIAL_FORMAT`] and [`STRUCTURE_FORMAT`].
pub const FORMAT: u32 = 2;
/// The model format of a material (a set of maps, [`Model::maps`]): format 2 plus the `maps`
/// field, written only when there is more than one map, so that single-photo files stay format 2.
pub const MATERIAL_FORMAT: u32 = 3;
/// The model format of a model with a structure layer ([`Model::structure`], docs/FORMAT.md §9):
/// format 2 plus the `structure` field (and for a material format 3's fields), written only when
/// the model has the layer. The newest format this version reads.
pub const STRUCTURE_FORMAT: u32 = 4;
/// The oldest model format this version reads: format 1 (no `noise` field, Cook–DeRose tiles).
pub const MIN_FORMAT: u32 = 1;

/// A procedural texture as stored in a `.pistex.json` file; see docs/FORMAT.md for the meaning of
/// every field and how to evaluate it in another language.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// Format version, [`FORMAT`].
    pub format: u32,
    /// Seed of the noise tiles and band offsets.
    pub seed: u64,
    /// Edge of the 2D noise tile in coefficients (even, `8..=2048`).
    pub tile_size: u32,
    /// Edge of the 3D noise tile in coefficients (even, `8..=256`).
    pub tile_size_3d: u32,
    /// How each band's tile covers the plane.
    pub tiling: Tiling,
    /// How the noise tiles are made (format 2). Absent (format 1): Cook–DeRose wavelet noise.
    #[serde(default)]
    pub noise: NoiseKind,
    /// Width and height of the analysed example in pixels (informative; evaluation does not use it).
    pub example_size: [u32; 2],
    /// One entry per decorrelated channel: 1 (grey) or 3 (colour) for a photo; for a material, as
    /// many as the maps have channels together.
    pub channels: Vec<Channel>,
    /// The photo's RGB range, `[[min r, g, b], [max r, g, b]]`: the output colour is clamped to it
    /// (docs/METHOD.md §8). Absent (models written before it): no clamp.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rgb_range: Option<[[f32; 3]; 2]>,
    /// How the solid (3D) texture is evaluated. Absent (models written before these options):
    /// periodic 3D bands without phase gains.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solid: Option<SolidOptions>,
    /// The angular power profile of each band (docs/FORMAT.md §2c): anisotropic textures. Absent:
    /// an isotropic model, which renders exactly as before the field existed. Needs `noise` =
    /// isotropic.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anisotropy: Option<Anisotropy>,
    /// The maps of a material (format 3, docs/FORMAT.md §2d): co-registered photos of one surface
    /// (albedo, height, roughness, …) analysed together. Their channels, in order, are the outputs
    /// the channels' axes span. Absent: a single photo, whose output is RGB.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub maps: Option<Vec<MapInfo>>,
    /// Per band, how a material's decorrelated channels' noise is shared between them
    /// (docs/FORMAT.md §2d, docs/METHOD.md §18.2): the lower-triangular factor `L_i` of the band's
    /// coherence matrix, row-major (`C(C+1)/2` entries for `C` channels, rows of unit length).
    /// Channel `c`'s band `i` is `w_ci Σ_{e ≤ c} L_i[c][e] N_ie` instead of `w_ci N_ic`. Bands
    /// beyond the list, and a model without it, have independent channels. Needs `maps`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band_coherence: Option<Vec<Vec<f32>>>,
    /// How the photographed normal map relates to the `height` map (docs/FORMAT.md §2d): the
    /// strength and convention that normal maps rendered from this material use by default.
    /// Absent: strength [`crate::Material::DEFAULT_NORMAL_STRENGTH`], OpenGL. Needs `maps`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal_map: Option<NormalFit>,
    /// The structure layer (format 4, docs/FORMAT.md §9, docs/METHOD.md §21): the photo's own
    /// fine detail, hash-placed over a triangle lattice and blended over the procedural model's
    /// coarse octaves in 2D. Absent: the Gaussian model alone, as in formats 1–3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub structure: Option<crate::structure::Layer>,
}

/// One map of a material model (docs/FORMAT.md §2d).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapInfo {
    /// The map's name (`albedo`, `height`, `roughness`, …; free-form, 1 to 32 ASCII letters,
    /// digits, `_` or `-`): the output file of `pistex render --maps all` is `NAME.png`.
    pub name: String,
    /// Channels of the map: 1 (grey) or 3 (RGB).
    pub channels: u32,
    /// `[[min…], [max…]]` of each of the map's channels in its photo: the output is clamped to it
    /// (as [`Model::rgb_range`] for a photo).
    pub range: [Vec<f32>; 2],
}

impl MapInfo {
    /// Most maps a material may have.
    pub const MAX_MAPS: usize = 8;
    /// Most channels the maps of a material may have together.
    pub const MAX_CHANNELS: usize = crate::structure::MAX_CHANNELS;
    /// Longest map name.
    pub const MAX_NAME: usize = 32;

    /// Whether `name` is a valid map name: 1 to [`Self::MAX_NAME`] ASCII letters, digits, `_`, `-`
    /// (it becomes a file name).
    #[must_use]
    pub fn is_valid_name(name: &str) -> bool {
        !name.is_empty()
            && name.len() <= Self::MAX_NAME
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    }

    fn validate(&self, m: usize) -> Result<()> {
        let field = |f: &str| format!("maps[{m}].{f}");
        if !Self::is_valid_name(&self.name) {
            return Err(bad(
                field("name"),
                format!(
                    "= {:?} is not 1 to 32 ASCII letters, digits, '_' or '-'",
                    self.name
                ),
            ));
        }
        if self.channels != 1 && self.channels != 3 {
            return Err(bad(
                field("channels"),
                format!("= {}; 1 (grey) or 3 (RGB) expected", self.channels),
            ));
        }
        let [lo, hi] = &self.range;
        if lo.len() != self.channels as usize || hi.len() != self.channels as usize {
            return Err(bad(
                field("range"),
                format!(
                    "has {} and {} bounds for {} channels",
                    lo.len(),
                    hi.len(),
                    self.channels
                ),
            ));
        }
        if lo.iter().zip(hi).any(|(l, h)| {
            !(l.is_finite() && h.is_finite() && l <= h && l.abs().max(h.abs()) <= Model::MAX_VALUE)
        }) {
            return Err(bad(
                field("range"),
                "is not a finite range within ±1e6 with min <= max",
            ));
        }
        Ok(())
    }
}

/// The angular power profiles of an anisotropic model (docs/FORMAT.md §2c, docs/METHOD.md §16).
///
/// Band `i`'s noise has, at frequency direction `θ` (from `+x` towards `+y`, y down), its power
/// times `exp(Σ_k a_k cos 2kθ + b_k sin 2kθ)` with `bands[i] = [a_1, b_1, …, a_K, b_K]`
/// ([`crate::noise::angular_power`]), normalised so that the band keeps its variance. One profile
/// per band, shared by the channels (each keeps its own band weights).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Anisotropy {
    /// Per band, `2K` coefficients (natural-log power). Bands beyond the list are isotropic; a
    /// band's list may be shorter than another's.
    pub bands: Vec<Vec<f32>>,
}

impl Anisotropy {
    /// Highest harmonic `K` a profile may have.
    pub const MAX_HARMONICS: usize = 16;
    /// Largest `Σ_k |a_k| + |b_k|` of a band: its profile's power then spans at most
    /// `e^(2·24)` (208 dB) between directions, enough for any photo and finite in `f32`.
    pub const MAX_LOG_RANGE: f64 = 24.0;

    /// Whether every band is isotropic (every coefficient zero).
    #[must_use]
    pub fn is_isotropic(&self) -> bool {
        self.bands.iter().flatten().all(|&v| v == 0.0)
    }

    /// Number of stored coefficients.
    #[must_use]
    pub fn parameter_count(&self) -> usize {
        self.bands.iter().map(Vec::len).sum()
    }

    /// The profile of band `i` (empty: isotropic).
    #[must_use]
    pub fn band(&self, i: usize) -> &[f32] {
        self.bands.get(i).map_or(&[], Vec::as_slice)
    }

    /// The profile of every band turned by `degrees` (the texture's orientation, from `+x`
    /// towards `+y`): `P'(θ) = P(θ − φ)`, exactly, harmonic by harmonic.
    #[must_use]
    pub fn rotated(&self, degrees: f64) -> Self {
        let phi = degrees.to_radians();
        let bands = self
            .bands
            .iter()
            .map(|b| {
                b.chunks_exact(2)
                    .enumerate()
                    .flat_map(|(k, ab)| {
                        let t = 2.0 * (k + 1) as f64 * phi;
                        let (a, bb) = (f64::from(ab[0]), f64::from(ab[1]));
                        [
                            (a * t.cos() - bb * t.sin()) as f32,
                            (a * t.sin() + bb * t.cos()) as f32,
                        ]
                    })
                    .collect()
            })
            .collect();
        Self { bands }
    }

    /// The profiles with every coefficient times `strength` (0: isotropic, 1: as fitted; in dB
    /// the direction contrast scales by `strength`).
    #[must_use]
    pub fn scaled(&self, strength: f64) -> Self {
        Self {
            bands: self
                .bands
                .iter()
                .map(|b| {
                    b.iter()
                        .map(|&v| (f64::from(v) * strength) as f32)
                        .collect()
                })
                .collect(),
        }
    }

    /// `(1 − t)·a + t·b` coefficient by coefficient, missing ones (an isotropic end, fewer bands
    /// or harmonics) read as zero.
    #[must_use]
    pub fn lerp(a: Option<&Self>, b: Option<&Self>, t: f64) -> Option<Self> {
        let empty = Self { bands: Vec::new() };
        let (a, b) = (a.unwrap_or(&empty), b.unwrap_or(&empty));
        let bands = a.bands.len().max(b.bands.len());
        let out = Self {
            bands: (0..bands)
                .map(|i| {
                    let (x, y) = (a.band(i), b.band(i));
                    (0..x.len().max(y.len()))
                        .map(|j| {
                            let u = f64::from(x.get(j).copied().unwrap_or(0.0));
                            let v = f64::from(y.get(j).copied().unwrap_or(0.0));
                            ((1.0 - t) * u + t * v) as f32
                        })
                        .collect()
                })
                .collect(),
        };
        (!out.bands.is_empty()).then_some(out)
    }

    fn validate(&self, bands: usize) -> Result<()> {
        if self.bands.len() > bands {
            return Err(bad(
                "anisotropy.bands",
                format!("has {} profiles for {bands} bands", self.bands.len()),
            ));
        }
        for (i, b) in self.bands.iter().enumerate() {
            let field = || format!("anisotropy.bands[{i}]");
            if b.len() % 2 != 0 || b.len() > 2 * Self::MAX_HARMONICS {
                return Err(bad(
                    field(),
                    format!(
                        "has {} coefficients; an even number up to {} expected",
                        b.len(),
                        2 * Self::MAX_HARMONICS
                    ),
                ));
            }
            let range: f64 = b.iter().map(|v| f64::from(v.abs())).sum();
            if !range.is_finite() || range > Self::MAX_LOG_RANGE {
                return Err(bad(
                    field(),
                    format!(
                        "coefficients are not finite or sum to more than {} in magnitude",
                        Self::MAX_LOG_RANGE
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// How the solid (3D) texture is evaluated (docs/METHOD.md §10).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolidOptions {
    /// Each 3D band divided by the square root of its variance at the point's sampling phase
    /// ([`crate::noise::Tile::phase_coefficients`]), so that a slice has the same band powers at
    /// every depth.
    #[serde(default)]
    pub phase_gain: bool,
    /// How the 3D bands' tiles cover space: periodic (the tile repeats; models written before this
    /// option) or blended over a simplex lattice, without repetition (docs/METHOD.md §10.3).
    #[serde(default = "periodic")]
    pub tiling: Tiling,
    /// Which refit gives the 3D gains of a file without `weights_3d` (docs/METHOD.md §10.1):
    /// 1 (files without the field) fits the octaves of a `2^(b+1)`-pixel render with a ridge
    /// towards the plain gains; 2 (what analysis writes) fits the octaves of a 1024² render, as
    /// close to the best slice of an isotropic solid as the slices' leakage allows.
    #[serde(default = "refit_1", skip_serializing_if = "is_refit_1")]
    pub refit: u32,
}

fn periodic() -> Tiling {
    Tiling::Periodic
}

fn refit_1() -> u32 {
    1
}

fn is_refit_1(refit: &u32) -> bool {
    *refit == 1
}

impl SolidOptions {
    /// The newest refit of the 3D gains (docs/METHOD.md §10.1).
    pub const LATEST_REFIT: u32 = 2;

    /// What analysis writes: phase gains on, blended 3D bands, the newest refit.
    pub const DEFAULT: Self = Self {
        phase_gain: true,
        tiling: Tiling::Blend,
        refit: Self::LATEST_REFIT,
    };
}

/// One decorrelated channel.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Channel {
    /// Output direction of this channel: the output is `Σ_c value_c · axis_c`. Three entries (RGB)
    /// for a photo; for a material, one per channel of its maps ([`Model::maps`]).
    pub axis: Vec<f32>,
    /// Band weights `w_i` (paper eq. 12), band 0 the finest; 1 to 16 of them.
    pub weights: Vec<f32>,
    /// The solid texture's band weights (docs/FORMAT.md §7): band `i` has the gain
    /// `weights_3d[i]/σ_M` on the 3D tile, as many entries as [`Self::weights`]. Written by the
    /// command-line tool (they come from a measured refit, [`crate::Texture::with_weights_3d`]).
    /// Absent (older files, edits and morphs made with the library): refitted on first 3D use.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_3d: Option<Vec<f32>>,
    /// How the Gaussian noise becomes the channel's value.
    pub transfer: Transfer,
    /// The σ that divides the band sum before the histogram map (`z = M/σ`, quantile channels
    /// only). Absent (as analysis writes it): `σ_M = sqrt(σ_N² Σ w_i²)`. Edits and morphs set it so
    /// that a band gain changes that band and nothing else.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<f64>,
    /// `[min, max]` of the channel's values in the photo: the transfer's output is clamped to it, so
    /// the linear tails beyond the outer quantiles stay within what the photo holds
    /// (docs/METHOD.md §7.3). Absent (models written before it): no clamp.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[f32; 2]>,
}

impl Channel {
    /// Checks channel `c`'s fields (see [`Model::validate`]).
    fn validate(&self, c: usize) -> Result<()> {
        for (k, v) in self.axis.iter().enumerate() {
            if !v.is_finite() {
                return Err(bad(format!("channels[{c}].axis[{k}]"), "is not finite"));
            }
        }
        self.check_weights(c)?;
        self.check_sigma(c)?;
        if let Some([lo, hi]) = self.range
            && !(lo.is_finite()
                && hi.is_finite()
                && lo <= hi
                && lo.abs().max(hi.abs()) <= Model::MAX_VALUE)
        {
            return Err(bad(
                format!("channels[{c}].range"),
                format!("= [{lo}, {hi}] is not a finite range within ±1e6 with min <= max"),
            ));
        }
        self.transfer.validate(c)
    }

    fn check_weights(&self, c: usize) -> Result<()> {
        if self.weights.is_empty() || self.weights.len() > Model::MAX_BANDS {
            return Err(bad(
                format!("channels[{c}].weights"),
                format!(
                    "has {} entries; 1 to {} expected",
                    self.weights.len(),
                    Model::MAX_BANDS
                ),
            ));
        }
        check_values(&self.weights, || format!("channels[{c}].weights"))?;
        if let Some(w3) = &self.weights_3d {
            if w3.len() != self.weights.len() {
                return Err(bad(
                    format!("channels[{c}].weights_3d"),
                    format!(
                        "has {} entries; as many as weights ({}) expected",
                        w3.len(),
                        self.weights.len()
                    ),
                ));
            }
            check_values(w3, || format!("channels[{c}].weights_3d"))?;
        }
        Ok(())
    }

    fn check_sigma(&self, c: usize) -> Result<()> {
        let Some(sigma) = self.sigma else {
            return Ok(());
        };
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(bad(
                format!("channels[{c}].sigma"),
                format!("= {sigma} is not a finite number > 0"),
            ));
        }
        let w_max = self.weights.iter().fold(0.0f32, |m, &w| m.max(w));
        if f64::from(w_max) / sigma > Model::MAX_GAIN {
            return Err(bad(
                format!("channels[{c}].sigma"),
                format!(
                    "= {sigma} is too small for weights up to {w_max}: w/sigma must be at most 1e6"
                ),
            ));
        }
        Ok(())
    }

    /// `σ_M = sqrt(σ_N² Σ w_i²)` for a tile of variance `sigma2`: the σ of [`Self::sigma`] when it is
    /// absent.
    #[must_use]
    pub fn natural_sigma(&self, sigma2: f64) -> f64 {
        let sum_w2: f64 = self.weights.iter().map(|&w| f64::from(w).powi(2)).sum();
        (sigma2 * sum_w2).sqrt()
    }
}

/// Checks that every entry of the weights `w` (named by `name`) is finite in `0..=1e6`.
fn check_values(w: &[f32], name: impl Fn() -> String) -> Result<()> {
    match w
        .iter()
        .position(|w| !w.is_finite() || *w < 0.0 || *w > Model::MAX_VALUE)
    {
        Some(i) => Err(bad(
            format!("{}[{i}]", name()),
            format!("= {} is not a finite number in 0..=1e6", w[i]),
        )),
        None => Ok(()),
    }
}

/// The map from a channel's Gaussian multiresolution noise to its value.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Transfer {
    /// Histogram matching: the channel's quantiles at `z_j` standard deviations, `z_j` evenly spaced
    /// over `[-2.5, 2.5]` (non-decreasing, 2 to 64 values).
    Quantiles(Vec<f32>),
    /// No histogram matching: the value is `mean + M(x)`.
    Gaussian {
        /// Mean of the channel.
        mean: f32,
    },
}

impl Transfer {
    /// Checks the transfer of channel `c`.
    fn validate(&self, c: usize) -> Result<()> {
        let finite = |v: f32| v.is_finite() && v.abs() <= Model::MAX_VALUE;
        match self {
            Self::Quantiles(q) => {
                if q.len() < Model::MIN_QUANTILES || q.len() > Model::MAX_QUANTILES {
                    return Err(bad(
                        format!("channels[{c}].transfer.quantiles"),
                        format!("has {} entries; 2 to 64 expected", q.len()),
                    ));
                }
                if let Some(j) = q.iter().position(|&v| !finite(v)) {
                    return Err(bad(
                        format!("channels[{c}].transfer.quantiles[{j}]"),
                        format!("= {} is not a finite number within ±1e6", q[j]),
                    ));
                }
                if let Some(j) = q.windows(2).position(|w| w[1] < w[0]) {
                    return Err(bad(
                        format!("channels[{c}].transfer.quantiles[{}]", j + 1),
                        format!("= {} is below the one before it ({})", q[j + 1], q[j]),
                    ));
                }
            }
            Self::Gaussian { mean } => {
                if !finite(*mean) {
                    return Err(bad(
                        format!("channels[{c}].transfer.mean"),
                        format!("= {mean} is not a finite number within ±1e6"),
                    ));
                }
            }
        }
        Ok(())
    }
}

impl Model {
    /// Most bands a channel may have.
    pub const MAX_BANDS: usize = 16;
    /// Fewest quantiles of a histogram-matched channel.
    pub const MIN_QUANTILES: usize = 2;
    /// Most quantiles of a histogram-matched channel.
    pub const MAX_QUANTILES: usize = 64;
    /// Largest magnitude of a weight, a quantile or a mean.
    pub const MAX_VALUE: f32 = 1e6;
    /// Largest band gain `w_i / sigma` a model may ask for (a tiny σ would overflow the `f32` gains
    /// to infinity).
    pub const MAX_GAIN: f64 = 1e6;

    /// The largest band count over the channels.
    #[must_use]
    pub fn bands(&self) -> usize {
        self.channels
            .iter()
            .map(|c| c.weights.len())
            .max()
            .unwrap_or(0)
    }

    /// A grey model of bare multiresolution noise: one channel, mean 0, no histogram matching, so that
    /// it evaluates to `M(x) = Σ w_i N_i(x)` itself. What the experiments (leakage, fig. 4, tests)
    /// render. The 3D tile is the smallest (8³), since they render in 2D.
    #[must_use]
    pub fn noise(seed: u64, tile_size: u32, tiling: Tiling, weights: Vec<f32>) -> Self {
        Self {
            format: FORMAT,
            seed,
            tile_size,
            tile_size_3d: 8,
            tiling,
            noise: NoiseKind::CookDeRose,
            example_size: [0, 0],
            channels: vec![Channel {
                axis: vec![1.0, 1.0, 1.0],
                weights,
                weights_3d: None,
                transfer: Transfer::Gaussian { mean: 0.0 },
                sigma: None,
                range: None,
            }],
            rgb_range: None,
            solid: Some(SolidOptions::DEFAULT),
            anisotropy: None,
            maps: None,
            band_coherence: None,
            normal_map: None,
            structure: None,
        }
    }

    /// Parses a model from JSON, checking the format version first and then every field.
    ///
    /// # Errors
    /// [`Error::Model`] for malformed JSON, [`Error::UnsupportedFormat`] for another version,
    /// [`Error::InvalidModel`] for out-of-range values.
    pub fn from_json(text: &str) -> Result<Self> {
        let value: serde_json::Value = serde_json::from_str(text)?;
        match value.get("format").and_then(serde_json::Value::as_u64) {
            Some(f) if (u64::from(MIN_FORMAT)..=u64::from(STRUCTURE_FORMAT)).contains(&f) => {}
            Some(f) => {
                return Err(Error::UnsupportedFormat {
                    found: u32::try_from(f).unwrap_or(u32::MAX),
                    supported: STRUCTURE_FORMAT,
                });
            }
            None => return Err(bad("format", "is missing or not a whole number")),
        }
        let model: Self = serde_json::from_value(value)?;
        model.validate()?;
        Ok(model)
    }

    /// The model as pretty-printed JSON.
    #[must_use]
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a model always serializes");
        s.push('\n');
        s
    }

    /// Checks every field's range.
    ///
    /// # Errors
    /// [`Error::InvalidModel`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        self.check_format_and_tiles()?;
        self.check_material_fields()?;
        let outputs = self.check_maps()?;
        self.check_channels(outputs)?;
        self.check_rgb_range()?;
        self.check_structure()?;
        if let Some(solid) = &self.solid
            && !(1..=SolidOptions::LATEST_REFIT).contains(&solid.refit)
        {
            return Err(bad(
                "solid.refit",
                format!(
                    "= {} is not 1 or {}",
                    solid.refit,
                    SolidOptions::LATEST_REFIT
                ),
            ));
        }
        if let Some(a) = &self.anisotropy {
            if self.noise != NoiseKind::Isotropic {
                return Err(bad(
                    "anisotropy",
                    format!(
                        "needs noise = \"isotropic\" (this model's is {:?})",
                        self.noise.name()
                    ),
                ));
            }
            a.validate(self.bands())?;
        }
        self.check_orthonormal_axes()
    }

    /// The format, its noise kind and the tile sizes of [`Self::validate`].
    fn check_format_and_tiles(&self) -> Result<()> {
        if !(MIN_FORMAT..=STRUCTURE_FORMAT).contains(&self.format) {
            return Err(Error::UnsupportedFormat {
                found: self.format,
                supported: STRUCTURE_FORMAT,
            });
        }
        if self.format < 2 && self.noise != NoiseKind::CookDeRose {
            return Err(bad(
                "noise",
                format!(
                    "= {:?} needs format 2 (format 1 files have Cook–DeRose noise)",
                    self.noise.name()
                ),
            ));
        }
        for (name, size, dims) in [
            ("tile_size", self.tile_size, Dims::Two),
            ("tile_size_3d", self.tile_size_3d, Dims::Three),
        ] {
            if !dims.is_valid_tile_size(size) {
                return Err(bad(
                    name,
                    format!("= {size} is not one of the {}", dims.tile_sizes()),
                ));
            }
        }
        Ok(())
    }

    /// `band_coherence` and `normal_map` of [`Self::validate`]: only in materials, in range.
    fn check_material_fields(&self) -> Result<()> {
        if self.band_coherence.is_some() && self.maps.is_none() {
            return Err(bad("band_coherence", "needs maps (a material)"));
        }
        if let Some(n) = &self.normal_map {
            if self.maps.is_none() {
                return Err(bad("normal_map", "needs maps (a material)"));
            }
            let strength = n.strength.is_finite() && (0.0..=Self::MAX_VALUE).contains(&n.strength);
            let correlation = n.correlation.is_finite() && n.correlation.abs() <= 1.0;
            if !(strength && correlation) {
                return Err(bad(
                    "normal_map",
                    "needs a finite strength in 0..=1e6 and a correlation in -1..=1",
                ));
            }
        }
        Ok(())
    }

    /// The channels of [`Self::validate`]: 1 or 3 for a photo, each with `outputs` axis entries.
    fn check_channels(&self, outputs: usize) -> Result<()> {
        if self.maps.is_none() && self.channels.len() != 1 && self.channels.len() != 3 {
            return Err(bad(
                "channels",
                format!(
                    "has {} entries; 1 (grey) or 3 (colour) expected",
                    self.channels.len()
                ),
            ));
        }
        for (c, ch) in self.channels.iter().enumerate() {
            if ch.axis.len() != outputs {
                return Err(bad(
                    format!("channels[{c}].axis"),
                    format!("has {} entries; {outputs} expected", ch.axis.len()),
                ));
            }
            ch.validate(c)?;
        }
        Ok(())
    }

    /// `structure` of [`Self::validate`]: format 4, one plane and one list of band gains per
    /// channel, as many gains as the channel's weights; a material's detail stored as one image per
    /// group of channels, a photo's as one image (docs/FORMAT.md §9).
    fn check_structure(&self) -> Result<()> {
        let Some(layer) = &self.structure else {
            return Ok(());
        };
        if self.format < STRUCTURE_FORMAT {
            return Err(bad(
                "structure",
                format!(
                    "needs format {STRUCTURE_FORMAT} (this file says {})",
                    self.format
                ),
            ));
        }
        match (self.maps.is_some(), layer.is_grouped()) {
            (true, false) => {
                return Err(bad(
                    "structure.detail",
                    "is one image; a material's (a model with maps) is a list of images, one per 3 channels",
                ));
            }
            (false, true) => {
                return Err(bad(
                    "structure.detail",
                    "is a list of images; a photo's model (no maps) has one image",
                ));
            }
            _ => {}
        }
        if layer.channels() != self.channels.len() {
            return Err(bad(
                "structure",
                format!(
                    "has {} channels; the model has {}",
                    layer.channels(),
                    self.channels.len()
                ),
            ));
        }
        for (c, (g, ch)) in layer.band_gain().iter().zip(&self.channels).enumerate() {
            if g.len() != ch.weights.len() {
                return Err(bad(
                    format!("structure.band_gain[{c}]"),
                    format!(
                        "has {} entries; channel {c} has {} bands",
                        g.len(),
                        ch.weights.len()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// `rgb_range` of [`Self::validate`]: finite, ordered, within ±[`Self::MAX_VALUE`].
    fn check_rgb_range(&self) -> Result<()> {
        if let Some([lo, hi]) = self.rgb_range {
            for k in 0..3 {
                if !(lo[k].is_finite() && hi[k].is_finite() && lo[k] <= hi[k])
                    || lo[k].abs().max(hi[k].abs()) > Self::MAX_VALUE
                {
                    return Err(bad(
                        "rgb_range",
                        format!(
                            "= [{lo:?}, {hi:?}] is not a finite range within ±1e6 with min <= max"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Checks the maps of a material (format 3, one entry per map, channels as many as theirs
    /// together, no `rgb_range`) and returns the number of outputs: 3 (RGB) without maps.
    fn check_maps(&self) -> Result<usize> {
        let Some(maps) = &self.maps else {
            return Ok(3);
        };
        if self.format < MATERIAL_FORMAT {
            return Err(bad(
                "maps",
                format!(
                    "needs format {MATERIAL_FORMAT} (this file says {})",
                    self.format
                ),
            ));
        }
        if maps.is_empty() || maps.len() > MapInfo::MAX_MAPS {
            return Err(bad(
                "maps",
                format!(
                    "has {} entries; 1 to {} expected",
                    maps.len(),
                    MapInfo::MAX_MAPS
                ),
            ));
        }
        for (m, map) in maps.iter().enumerate() {
            map.validate(m)?;
            if maps[..m].iter().any(|o| o.name == map.name) {
                return Err(bad(
                    format!("maps[{m}].name"),
                    format!("= {:?} names an earlier map too", map.name),
                ));
            }
        }
        let outputs: usize = maps.iter().map(|m| m.channels as usize).sum();
        if outputs > MapInfo::MAX_CHANNELS {
            return Err(bad(
                "maps",
                format!(
                    "have {outputs} channels together; at most {} expected",
                    MapInfo::MAX_CHANNELS
                ),
            ));
        }
        if self.channels.len() != outputs {
            return Err(bad(
                "channels",
                format!(
                    "has {} entries; the maps have {outputs} channels",
                    self.channels.len()
                ),
            ));
        }
        if self.rgb_range.is_some() {
            return Err(bad(
                "rgb_range",
                "is for a single photo; a material's maps carry their own ranges",
            ));
        }
        self.check_coherence(outputs)?;
        Ok(outputs)
    }

    /// `band_coherence`: at most one factor per band, `C(C+1)/2` finite entries each, rows of unit
    /// length (to 1e-3) with a diagonal entry ≥ 0.
    fn check_coherence(&self, c: usize) -> Result<()> {
        let Some(bands) = &self.band_coherence else {
            return Ok(());
        };
        if bands.len() > self.bands() {
            return Err(bad(
                "band_coherence",
                format!("has {} factors for {} bands", bands.len(), self.bands()),
            ));
        }
        for (i, l) in bands.iter().enumerate() {
            let field = || format!("band_coherence[{i}]");
            if l.len() != c * (c + 1) / 2 {
                return Err(bad(
                    field(),
                    format!(
                        "has {} entries; {} expected for {c} channels",
                        l.len(),
                        c * (c + 1) / 2
                    ),
                ));
            }
            for r in 0..c {
                let row = &l[r * (r + 1) / 2..(r + 1) * (r + 2) / 2];
                let norm: f32 = row.iter().map(|v| v * v).sum();
                if !norm.is_finite() || (norm - 1.0).abs() > 1e-3 || row[r] < 0.0 {
                    return Err(bad(
                        field(),
                        format!("row {r} is not of unit length with a diagonal entry >= 0"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The number of output values per point: 3 (RGB) for a photo, the maps' channels together
    /// for a material.
    #[must_use]
    pub fn outputs(&self) -> usize {
        self.maps
            .as_ref()
            .map_or(3, |m| m.iter().map(|m| m.channels as usize).sum())
    }

    /// The axes of a colour model or a material must form a rotation (to 1e-3).
    fn check_orthonormal_axes(&self) -> Result<()> {
        let n = self.channels.len();
        if n == 1 && self.maps.is_none() {
            return Ok(());
        }
        for a in 0..n {
            for b in 0..n {
                let dot: f32 = (0..n)
                    .map(|k| self.channels[a].axis[k] * self.channels[b].axis[k])
                    .sum();
                let want = if a == b { 1.0 } else { 0.0 };
                if (dot - want).abs() > 1e-3 {
                    return Err(bad(
                        "channels[*].axis",
                        "vectors are not orthonormal (to 1e-3)",
                    ));
                }
            }
        }
        Ok(())
    }

    /// Number of real numbers describing the texture, beyond seed and sizes: axes, weights,
    /// transfer values, σ and ranges (78 for a 512×512 colour photo with 10 quantiles: 66 as in the
    /// paper, plus the 6 channel and 6 colour range bounds).
    #[must_use]
    pub fn parameter_count(&self) -> usize {
        let channels: usize = self
            .channels
            .iter()
            .map(|c| {
                c.axis.len()
                    + c.weights.len()
                    + match &c.transfer {
                        Transfer::Quantiles(q) => q.len(),
                        Transfer::Gaussian { .. } => 1,
                    }
                    + 2 * usize::from(c.range.is_some())
                    + usize::from(c.sigma.is_some())
            })
            .sum();
        let maps: usize = self
            .maps
            .as_ref()
            .map_or(0, |m| m.iter().map(|m| 2 * m.channels as usize).sum());
        let coherence: usize = self
            .band_coherence
            .as_ref()
            .map_or(0, |b| b.iter().map(Vec::len).sum());
        channels
            + maps
            + coherence
            + 6 * usize::from(self.rgb_range.is_some())
            + self
                .anisotropy
                .as_ref()
                .map_or(0, Anisotropy::parameter_count)
    }

    /// The texture's dominant direction and how strongly it shows, from the model's numbers
    /// (docs/METHOD.md §16): the angular power `Σ_c Σ_i w_ci² · A_i(θ)/mean(A_i)` over 720 directions,
    /// its direction of streaks in degrees in `[0, 180)` (from `+x` towards `+y`, y down;
    /// perpendicular to the mean spectral direction, as `pistex compare` reads a photo) and its
    /// max/min in dB. `None` for an isotropic model.
    #[must_use]
    pub fn direction(&self) -> Option<(f64, f64)> {
        let a = self.anisotropy.as_ref().filter(|a| !a.is_isotropic())?;
        let steps = 720;
        let theta = |j: usize| (j as f64 + 0.5) / steps as f64 * std::f64::consts::PI;
        let mut total = vec![0.0f64; steps];
        for i in 0..self.bands() {
            let p = a.band(i);
            let power: f64 = self
                .channels
                .iter()
                .map(|c| f64::from(c.weights.get(i).copied().unwrap_or(0.0)).powi(2))
                .sum();
            let shape: Vec<f64> = (0..steps)
                .map(|j| crate::noise::angular_power(p, theta(j)))
                .collect();
            let mean = shape.iter().sum::<f64>() / steps as f64;
            for (t, v) in total.iter_mut().zip(&shape) {
                *t += power * v / mean;
            }
        }
        let (mut c, mut s) = (0.0, 0.0);
        for (j, &p) in total.iter().enumerate() {
            c += p * (2.0 * theta(j)).cos();
            s += p * (2.0 * theta(j)).sin();
        }
        let max = total.iter().copied().fold(f64::MIN, f64::max);
        let min = total.iter().copied().fold(f64::MAX, f64::min);
        let spectral = 0.5 * s.atan2(c).to_degrees();
        Some((
            (spectral + 90.0).rem_euclid(180.0),
            10.0 * (max / min.max(f64::MIN_POSITIVE)).log10(),
        ))
    }

    /// The angular profile of band `i` (empty for an isotropic model or band).
    #[must_use]
    pub fn band_profile(&self, i: usize) -> &[f32] {
        self.anisotropy.as_ref().map_or(&[], |a| a.band(i))
    }
}

fn bad(field: impl Into<String>, problem: impl Into<String>) -> Error {
    Error::InvalidModel {
        field: field.into(),
        problem: problem.into(),
    }
}

/// The tangent-space convention of a normal map's green channel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NormalConvention {
    /// Green is +Y up (OpenGL, Blender, Unity, glTF).
    #[default]
    OpenGl,
    /// Green is +Y down (DirectX, Unreal).
    DirectX,
}

impl NormalConvention {
    /// Parses `opengl` / `gl` or `directx` / `dx`.
    #[must_use]
    pub fn parse(s: &str) -> Option<Self> {
        match s.to_ascii_lowercase().as_str() {
            "opengl" | "gl" => Some(Self::OpenGl),
            "directx" | "dx" => Some(Self::DirectX),
            _ => None,
        }
    }
}

/// How a photographed normal map relates to its height map: the strength and convention with
/// which [`crate::normal_from_gradient`] of the height's gradient best matches it (docs/METHOD.md §18.3).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormalFit {
    /// Height units per exemplar pixel of slope at unit gradient: the least-squares `k` of the
    /// normal map's slopes `(−n_x/n_z, ±n_y/n_z)` against `k · ∇h`.
    pub strength: f32,
    /// The green channel's convention: the sign of the correlation of `n_y` with `∂h/∂y`.
    pub convention: NormalConvention,
    /// Pearson correlation of the normal map's slopes with `k · ∇h` (both components together):
    /// near 1 when the normal map was made from this height map.
    pub correlation: f32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::angular_power;

    #[test]
    fn a_rotated_profile_is_the_profile_turned() {
        let a = Anisotropy {
            bands: vec![vec![0.9, -0.4, 0.3, 0.2, -0.1, 0.05]],
        };
        for deg in [30.0, -47.5, 90.0, 181.0] {
            let r = a.rotated(deg);
            for j in 0..90 {
                let theta = f64::from(j) * 0.0349;
                let want = angular_power(a.band(0), theta - f64::to_radians(deg));
                let have = angular_power(r.band(0), theta);
                assert!(
                    (have / want - 1.0).abs() < 1e-5,
                    "{deg}° at θ = {theta}: {have} vs {want}"
                );
            }
        }
        // Strength scales the log power; a lerp to an isotropic end halves it at t = ½.
        let half = Anisotropy::lerp(Some(&a), None, 0.5).expect("profile");
        let scaled = a.scaled(0.5);
        assert_eq!(half, scaled, "lerp to isotropic = half strength");
        assert!(
            Anisotropy::lerp(None, None, 0.3).is_none(),
            "two isotropic ends"
        );
    }

    #[test]
    fn lerp_mixes_both_ends_coefficient_by_coefficient() {
        // Ends of different lengths: the missing coefficients and bands read as zero.
        let a = Anisotropy {
            bands: vec![vec![0.8, -0.4], vec![0.2, 0.6, -0.3, 0.1]],
        };
        let b = Anisotropy {
            bands: vec![vec![-0.2, 0.4, 0.5, 0.5], vec![], vec![1.0, -1.0]],
        };
        for t in [0.0, 0.25, 0.5, 1.0] {
            let m = Anisotropy::lerp(Some(&a), Some(&b), t).expect("profile");
            assert_eq!(m.bands.len(), 3, "bands at t = {t}");
            for i in 0..3 {
                let n = a.band(i).len().max(b.band(i).len());
                assert_eq!(m.band(i).len(), n, "band {i} at t = {t}");
                for j in 0..n {
                    let x = f64::from(a.band(i).get(j).copied().unwrap_or(0.0));
                    let y = f64::from(b.band(i).get(j).copied().unwrap_or(0.0));
                    let want = x + t * (y - x);
                    let got = f64::from(m.band(i)[j]);
                    assert!(
                        (got - want).abs() < 1e-6,
                        "band {i}[{j}] at t = {t}: {got} vs {want}"
                    );
                }
            }
        }
    }
}
