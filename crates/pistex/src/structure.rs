//! The structure layer (docs/METHOD.md §21, docs/FORMAT.md §9): the photo's own fine detail,
//! placed by an integer hash over a triangle lattice and blended so that its variance is kept, on
//! top of the procedural model's coarse octaves.
//!
//! A [`Layer`] holds the detail band of a photo's Gaussianised PCA channels (zero-mean, in the
//! units of the channels' `z`, docs/FORMAT.md §5) with its mips, and the numbers that place it.
//! [`Layer::add`] adds its value at a point to the channel sums before the transfer curves; the
//! same arithmetic runs in every evaluation path (points, rasters, anti-aliased renders,
//! gradients), and in `f64` for the lattice so that far origins keep their precision.

use std::sync::Arc;

use crate::error::{Error, Result};

/// Smallest edge of a detail image, in texels.
pub const MIN_DETAIL_SIZE: u32 = 16;
/// Largest edge of a detail image, in texels.
pub const MAX_DETAIL_SIZE: u32 = 4096;
/// Most mip levels of a detail image.
pub const MAX_LEVELS: u32 = 12;
/// Largest weight exponent γ.
pub const MAX_SHARPNESS: u32 = 16;
/// A lattice vertex whose share `w_k` of a point's weight is below this is left out of the blend
/// (docs/FORMAT.md §9, step 4): its patch is not read, and the others' factors are renormalised
/// so that the variance is kept. About a third of the reads are saved (2.1 patches per point on
/// average instead of 3 at γ = 4), and a blend factor moves by at most 0.006.
pub const MIN_WEIGHT: f32 = 1.0 / 256.0;
/// How much finer than `log2` of the footprint the layer's mip level is read (docs/FORMAT.md §9
/// step 5): a bilinear read of a box-filtered mip blurs more than the footprint's own box, so
/// half a level finer is closer to a supersampled render (docs/METHOD.md §21.5).
pub const LOD_BIAS: f32 = 0.5;
/// Most channels of a material's layer: a material's decorrelated channels
/// (`MapInfo::MAX_CHANNELS`, which is this constant).
pub const MAX_CHANNELS: usize = 16;
/// Channels per embedded image of a material's layer (docs/FORMAT.md §9, "Materials"): the
/// channel count of a material's evaluation groups.
pub const GROUP: usize = 3;

/// The integer hash of the layer (docs/FORMAT.md §9): `lowbias32` (C. Wellons), the hash the
/// noise's blending corners use, the same bits in every language with 32-bit wrapping
/// multiplication.
pub use crate::noise::hash32 as lowbias32;

/// How a layer is placed (everything but its detail image and band gains).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// Lattice edge `e` in exemplar pixels.
    pub edge: f64,
    /// Weight exponent γ (`1..=MAX_SHARPNESS`): the barycentric weights are raised to it, so that
    /// one patch dominates most of each triangle.
    pub sharpness: u32,
    /// Seed of the hash.
    pub seed: u32,
    /// Each patch takes one of the eight axis flips and swaps.
    pub flip: bool,
    /// Mip levels of the detail image.
    pub levels: u32,
    /// The layer fades out between these footprint levels (`log2` of exemplar pixels per pixel).
    pub fade: [f32; 2],
}

/// The structure layer of a model (docs/FORMAT.md §9). Built by the analysis ([`Layer::new`]) or
/// read from a model file, where the detail is an embedded 16-bit PNG; cheap to clone.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "LayerFile", into = "LayerFile")]
pub struct Layer {
    size: [u32; 2],
    placement: Placement,
    scale: Vec<f32>,
    band_gain: Vec<Vec<f32>>,
    /// The embedded PNGs, base64, as stored: one (a photo's layer), or one per [`GROUP`]
    /// channels (a material's, `grouped`).
    detail: Arc<[String]>,
    /// A material's layer: the detail is stored as a list of images (docs/FORMAT.md §9).
    grouped: bool,
    /// Per level, texel-major with the channels interleaved.
    mips: Arc<Vec<Vec<f32>>>,
    /// Per level, per channel: the mean square of the texels.
    variance: Arc<Vec<Vec<f64>>>,
}

impl std::fmt::Debug for Layer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Layer")
            .field("size", &self.size)
            .field("placement", &self.placement)
            .field("scale", &self.scale)
            .field("band_gain", &self.band_gain)
            .field("grouped", &self.grouped)
            .field("detail_base64_len", &self.encoded_len())
            .finish_non_exhaustive()
    }
}

impl PartialEq for Layer {
    fn eq(&self, other: &Self) -> bool {
        self.size == other.size
            && self.placement == other.placement
            && self.scale == other.scale
            && self.band_gain == other.band_gain
            && self.grouped == other.grouped
            && self.detail == other.detail
    }
}

/// The layer as the model file stores it (docs/FORMAT.md §9).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct LayerFile {
    size: [u32; 2],
    levels: u32,
    edge: f64,
    sharpness: u32,
    seed: u32,
    flip: bool,
    fade: [f32; 2],
    scale: Vec<f32>,
    band_gain: Vec<Vec<f32>>,
    detail: DetailFile,
}

/// `detail` as the file stores it: one image (a photo's layer) or a list of them (a material's).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
enum DetailFile {
    One(String),
    Groups(Vec<String>),
}

impl From<Layer> for LayerFile {
    fn from(l: Layer) -> Self {
        let p = l.placement;
        Self {
            size: l.size,
            levels: p.levels,
            edge: p.edge,
            sharpness: p.sharpness,
            seed: p.seed,
            flip: p.flip,
            fade: p.fade,
            scale: l.scale,
            band_gain: l.band_gain,
            detail: if l.grouped {
                DetailFile::Groups(l.detail.to_vec())
            } else {
                DetailFile::One(l.detail[0].clone())
            },
        }
    }
}

impl TryFrom<LayerFile> for Layer {
    type Error = Error;

    fn try_from(f: LayerFile) -> Result<Self> {
        let placement = Placement {
            edge: f.edge,
            sharpness: f.sharpness,
            seed: f.seed,
            flip: f.flip,
            levels: f.levels,
            fade: f.fade,
        };
        check_placement(f.size, &placement)?;
        let channels = f.scale.len();
        let grouped = matches!(f.detail, DetailFile::Groups(_));
        check_scales(&f.scale, grouped)?;
        check_band_gain(&f.band_gain, channels)?;
        let (q, detail) = match f.detail {
            DetailFile::One(d) => (decode_png(&d, f.size, channels)?, vec![d]),
            DetailFile::Groups(d) => (decode_groups(&d, f.size, channels)?, d),
        };
        Ok(Self::from_quantised(
            f.size,
            placement,
            f.scale,
            f.band_gain,
            (detail.into(), grouped),
            &q,
        ))
    }
}

/// An error of the layer's field `field`.
fn bad(field: &str, problem: impl Into<String>) -> Error {
    Error::InvalidModel {
        field: format!("structure.{field}"),
        problem: problem.into(),
    }
}

fn check_placement(size: [u32; 2], p: &Placement) -> Result<()> {
    if !(1..=MAX_LEVELS).contains(&p.levels) {
        return Err(bad(
            "levels",
            format!("= {} is not in 1..={MAX_LEVELS}", p.levels),
        ));
    }
    let step = 1u32 << (p.levels - 1);
    for (k, &s) in size.iter().enumerate() {
        if !(MIN_DETAIL_SIZE..=MAX_DETAIL_SIZE).contains(&s) || !s.is_multiple_of(step) {
            return Err(bad(
                &format!("size[{k}]"),
                format!(
                    "= {s} is not in {MIN_DETAIL_SIZE}..={MAX_DETAIL_SIZE} and a multiple of \
                     2^(levels − 1) = {step}"
                ),
            ));
        }
    }
    let min = f64::from(size[0].min(size[1]));
    if !(p.edge.is_finite() && p.edge >= 4.0 && p.edge <= min) {
        return Err(bad(
            "edge",
            format!("= {} is not a number in 4..={min}", p.edge),
        ));
    }
    if !(1..=MAX_SHARPNESS).contains(&p.sharpness) {
        return Err(bad(
            "sharpness",
            format!("= {} is not in 1..={MAX_SHARPNESS}", p.sharpness),
        ));
    }
    let [a, b] = p.fade;
    let top = (p.levels - 1) as f32;
    if !(a.is_finite() && b.is_finite() && 0.0 <= a && a < b && b <= top) {
        return Err(bad(
            "fade",
            format!("= [{a}, {b}] is not 0 <= start < end <= levels − 1 = {top}"),
        ));
    }
    Ok(())
}

fn check_scales(scale: &[f32], grouped: bool) -> Result<()> {
    let max = MAX_CHANNELS;
    if grouped && !(1..=max).contains(&scale.len()) {
        return Err(bad(
            "scale",
            format!(
                "has {} entries; 1 to {max} (a material's channels) expected",
                scale.len()
            ),
        ));
    }
    if !grouped && scale.len() != 1 && scale.len() != 3 {
        return Err(bad(
            "scale",
            format!(
                "has {} entries; 1 or 3 expected (a material's layer stores `detail` as a list of \
                 images, one per {GROUP} channels)",
                scale.len()
            ),
        ));
    }
    for (c, &s) in scale.iter().enumerate() {
        if !(s.is_finite() && s > 0.0 && s <= 1.0) {
            return Err(bad(
                &format!("scale[{c}]"),
                format!("= {s} is not a number in (0, 1]"),
            ));
        }
    }
    Ok(())
}

fn check_band_gain(gains: &[Vec<f32>], channels: usize) -> Result<()> {
    if gains.len() != channels {
        return Err(bad(
            "band_gain",
            format!(
                "has {} entries; one per channel ({channels}) expected",
                gains.len()
            ),
        ));
    }
    for (c, g) in gains.iter().enumerate() {
        for (i, &v) in g.iter().enumerate() {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(bad(
                    &format!("band_gain[{c}][{i}]"),
                    format!("= {v} is not a number in 0..=1"),
                ));
            }
        }
    }
    Ok(())
}

/// The 16-bit samples of the embedded PNG `detail` (base64), checked to be a `size` image of
/// `channels` channels; everything else (bad base64, not a PNG, another depth or colour type,
/// truncated data, more data than the size holds) is refused.
fn decode_png(detail: &str, size: [u32; 2], channels: usize) -> Result<Vec<u16>> {
    use base64::Engine as _;
    let raw = size[0] as usize * size[1] as usize * channels * 2;
    // A PNG of noise is at most a little larger than its samples (filter bytes, stored blocks).
    let max_png = raw + raw / 64 + (1 << 16);
    if detail.len() > max_png.div_ceil(3) * 4 + 4 {
        return Err(bad(
            "detail",
            format!(
                "holds {} base64 characters, more than a {}×{} image needs",
                detail.len(),
                size[0],
                size[1]
            ),
        ));
    }
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(detail)
        .map_err(|e| bad("detail", format!("is not valid base64 ({e})")))?;
    let mut decoder = png::Decoder::new_with_limits(
        std::io::Cursor::new(&bytes),
        png::Limits {
            bytes: raw + (1 << 16),
        },
    );
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder
        .read_info()
        .map_err(|e| bad("detail", format!("is not a readable PNG ({e})")))?;
    let info = reader.info();
    let colour = png_colour(channels);
    if info.width != size[0] || info.height != size[1] {
        return Err(bad(
            "detail",
            format!(
                "is a {}×{} image; size says {}×{}",
                info.width, info.height, size[0], size[1]
            ),
        ));
    }
    if info.bit_depth != png::BitDepth::Sixteen || info.color_type != colour {
        return Err(bad(
            "detail",
            format!(
                "is a {:?} {:?}-bit image; 16-bit {} expected",
                info.color_type,
                info.bit_depth as u8,
                colour_name(channels)
            ),
        ));
    }
    if info.interlaced {
        return Err(bad(
            "detail",
            "is an interlaced PNG; a non-interlaced one expected",
        ));
    }
    check_image_data(&bytes, size, channels)?;
    let mut buf = vec![0u8; raw];
    reader
        .next_frame(&mut buf)
        .map_err(|e| bad("detail", format!("cannot be decoded ({e})")))?;
    // The rest of the stream: more image data than the size holds, or damaged chunks after it,
    // are refused too (at most the length bound above is ever inflated).
    reader
        .finish()
        .map_err(|e| bad("detail", format!("has data beyond its image ({e})")))?;
    Ok(buf
        .chunks_exact(2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .collect())
}

/// The PNG colour type of an image of `channels` channels: grey, grey and alpha, or RGB.
fn png_colour(channels: usize) -> png::ColorType {
    match channels {
        1 => png::ColorType::Grayscale,
        2 => png::ColorType::GrayscaleAlpha,
        _ => png::ColorType::Rgb,
    }
}

/// How docs/FORMAT.md §9 names the colour type of [`png_colour`].
fn colour_name(channels: usize) -> &'static str {
    match channels {
        1 => "grey",
        2 => "grey and alpha",
        _ => "RGB",
    }
}

/// The channels of image `g` of a material's layer of `channels` channels: [`GROUP`], or what
/// is left for the last one.
fn group_channels(g: usize, channels: usize) -> usize {
    (channels - g * GROUP).min(GROUP)
}

/// The 16-bit samples of a material's layer (`channels` interleaved per texel) from its images
/// `detail`, one per [`GROUP`] channels ([`decode_png`] each, errors naming `detail[g]`).
fn decode_groups(detail: &[String], size: [u32; 2], channels: usize) -> Result<Vec<u16>> {
    let groups = channels.div_ceil(GROUP);
    if detail.len() != groups {
        return Err(bad(
            "detail",
            format!(
                "has {} images; one per {GROUP} channels ({groups} for {channels} channels) expected",
                detail.len()
            ),
        ));
    }
    let texels = size[0] as usize * size[1] as usize;
    let mut q = vec![0u16; texels * channels];
    for (g, d) in detail.iter().enumerate() {
        let k = group_channels(g, channels);
        let part = decode_png(d, size, k).map_err(|e| match e {
            Error::InvalidModel { field, problem } => Error::InvalidModel {
                field: field.replacen("structure.detail", &format!("structure.detail[{g}]"), 1),
                problem,
            },
            e => e,
        })?;
        for t in 0..texels {
            q[t * channels + g * GROUP..t * channels + g * GROUP + k]
                .copy_from_slice(&part[t * k..(t + 1) * k]);
        }
    }
    Ok(q)
}

/// Checks that the PNG `bytes` hold exactly the image data of a non-interlaced 16-bit `size`
/// image of `channels` channels: its IDAT stream inflates to `H·(1 + 2·C·W)` bytes, never more
/// (a decompression bomb is refused after inflating at most that much).
fn check_image_data(bytes: &[u8], size: [u32; 2], channels: usize) -> Result<()> {
    let expected = size[1] as usize * (1 + 2 * channels * size[0] as usize);
    let mut idat = Vec::new();
    let mut at = 8;
    while at + 8 <= bytes.len() {
        let len = u32::from_be_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
        let kind = &bytes[at + 4..at + 8];
        let end = at + 12 + len as usize;
        if end > bytes.len() {
            return Err(bad("detail", "is a truncated PNG"));
        }
        if kind == b"IDAT" {
            idat.extend_from_slice(&bytes[at + 8..end - 4]);
        }
        if kind == b"IEND" {
            break;
        }
        at = end;
    }
    match miniz_oxide::inflate::decompress_to_vec_zlib_with_limit(&idat, expected) {
        Ok(data) if data.len() == expected => Ok(()),
        Ok(data) => Err(bad(
            "detail",
            format!(
                "holds {} bytes of image data; a {}×{} image needs {expected}",
                data.len(),
                size[0],
                size[1]
            ),
        )),
        Err(e) if e.status == miniz_oxide::inflate::TINFLStatus::HasMoreOutput => Err(bad(
            "detail",
            format!(
                "inflates to more than the {expected} bytes a {}×{} image holds",
                size[0], size[1]
            ),
        )),
        Err(_) => Err(bad("detail", "holds damaged image data")),
    }
}

/// The 16-bit PNG of quantised samples `q` (texel-major, `channels` interleaved), base64.
fn encode_png(q: &[u16], size: [u32; 2], channels: usize) -> Result<String> {
    use base64::Engine as _;
    let mut out = Vec::new();
    {
        let mut e = png::Encoder::new(&mut out, size[0], size[1]);
        e.set_color(png_colour(channels));
        e.set_depth(png::BitDepth::Sixteen);
        e.set_compression(png::Compression::Balanced);
        let mut w = e
            .write_header()
            .map_err(|e| Error::Io(std::io::Error::other(e)))?;
        let bytes: Vec<u8> = q.iter().flat_map(|v| v.to_be_bytes()).collect();
        w.write_image_data(&bytes)
            .map_err(|e| Error::Io(std::io::Error::other(e)))?;
        w.finish()
            .map_err(|e| Error::Io(std::io::Error::other(e)))?;
    }
    Ok(base64::engine::general_purpose::STANDARD.encode(out))
}

impl Layer {
    /// A layer of the detail image `detail` (one `W·H` row-major plane per channel, 1 or 3
    /// channels, zero-mean values in z units), placed by `placement`, with the 2D band gains
    /// `band_gain` (per channel, per band, in 0..=1). The detail is quantised to 16 bits per
    /// channel (the largest magnitude maps to ±32767) and the mips are built from the quantised
    /// values, so that a layer read back from its file is the same layer.
    ///
    /// # Errors
    /// [`Error::InvalidModel`] for sizes, placements or gains out of range, or planes of the wrong
    /// length.
    pub fn new(
        detail: &[Vec<f32>],
        size: [u32; 2],
        placement: Placement,
        band_gain: Vec<Vec<f32>>,
    ) -> Result<Self> {
        Self::from_planes(detail, size, placement, band_gain, false)
    }

    /// [`Self::new`] for a material (docs/FORMAT.md §9, "Materials"): `detail` holds one plane per
    /// decorrelated channel of the material (1 to [`MAX_CHANNELS`]), stored as one
    /// 16-bit image per [`GROUP`] channels. A material evaluates it group by group
    /// ([`Self::group`]), every group with the same placement.
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn grouped(
        detail: &[Vec<f32>],
        size: [u32; 2],
        placement: Placement,
        band_gain: Vec<Vec<f32>>,
    ) -> Result<Self> {
        Self::from_planes(detail, size, placement, band_gain, true)
    }

    /// [`Self::new`] (`grouped` false: 1 or 3 planes in one image) or [`Self::grouped`] (1 to
    /// [`MAX_CHANNELS`] planes, one image per [`GROUP`] channels).
    fn from_planes(
        detail: &[Vec<f32>],
        size: [u32; 2],
        placement: Placement,
        band_gain: Vec<Vec<f32>>,
        grouped: bool,
    ) -> Result<Self> {
        check_placement(size, &placement)?;
        let channels = detail.len();
        let texels = size[0] as usize * size[1] as usize;
        let (fits, counts) = if grouped {
            (
                (1..=MAX_CHANNELS).contains(&channels),
                format!("1 to {MAX_CHANNELS}"),
            )
        } else {
            (channels == 1 || channels == 3, "1 or 3".to_owned())
        };
        if !fits || detail.iter().any(|d| d.len() != texels) {
            return Err(bad(
                "detail",
                format!("needs {counts} planes of {texels} values"),
            ));
        }
        check_band_gain(&band_gain, channels)?;
        let (scale, q) = quantise(detail, texels);
        let pngs = if grouped {
            (0..channels.div_ceil(GROUP))
                .map(|g| {
                    let k = group_channels(g, channels);
                    let part: Vec<u16> = q
                        .chunks_exact(channels)
                        .flat_map(|t| t[g * GROUP..g * GROUP + k].iter().copied())
                        .collect();
                    encode_png(&part, size, k)
                })
                .collect::<Result<Vec<String>>>()?
        } else {
            vec![encode_png(&q, size, channels)?]
        };
        Ok(Self::from_quantised(
            size,
            placement,
            scale,
            band_gain,
            (pngs.into(), grouped),
            &q,
        ))
    }

    /// Whether this is a material's layer ([`Self::grouped`]): its detail is stored as one image
    /// per [`GROUP`] channels.
    #[must_use]
    pub fn is_grouped(&self) -> bool {
        self.grouped
    }

    /// Group `g` of a material's layer (channels `GROUP·g..`, as a material's evaluation groups
    /// cut them): a layer of 1 or 3 channels with the same size, placement and mips, so that
    /// [`Self::add`] places its patches where every other group's are. A group of two channels is
    /// padded with a third of zeros (band gains 1, `pad_bands` of them), as a material pads its
    /// group of two. Its detail is the group's stored image.
    ///
    /// # Panics
    /// If the layer has no channel `GROUP·g`.
    #[must_use]
    pub fn group(&self, g: usize, pad_bands: usize) -> Layer {
        let nc = self.channels();
        let (first, k) = (g * GROUP, group_channels(g, nc));
        let out = if k == 1 { 1 } else { GROUP };
        let pick = |v: &[f32]| -> Vec<f32> {
            v.chunks_exact(nc)
                .flat_map(|t| (0..out).map(move |c| if c < k { t[first + c] } else { 0.0 }))
                .collect()
        };
        let mips = self.mips.iter().map(|m| pick(m)).collect();
        let variance = self
            .variance
            .iter()
            .map(|v| {
                (0..out)
                    .map(|c| if c < k { v[first + c] } else { 0.0 })
                    .collect()
            })
            .collect();
        let mut scale = self.scale[first..first + k].to_vec();
        let mut band_gain = self.band_gain[first..first + k].to_vec();
        if out > k {
            scale.resize(out, 1.0);
            band_gain.resize(out, vec![1.0; pad_bands]);
        }
        let detail = if self.grouped {
            vec![self.detail[g].clone()]
        } else {
            self.detail.to_vec()
        };
        Self {
            size: self.size,
            placement: self.placement,
            scale,
            band_gain,
            detail: detail.into(),
            grouped: false,
            mips: Arc::new(mips),
            variance: Arc::new(variance),
        }
    }
}

/// The quantisation of docs/FORMAT.md §9: per plane of `detail` its step, and the 16-bit samples,
/// texel-major with the channels interleaved.
fn quantise(detail: &[Vec<f32>], texels: usize) -> (Vec<f32>, Vec<u16>) {
    let channels = detail.len();
    let scale: Vec<f32> = detail
        .iter()
        .map(|d| {
            let m = d.iter().fold(
                0.0f32,
                |m, v| if v.is_finite() { m.max(v.abs()) } else { m },
            );
            if m > 0.0 { (m / 32767.0).min(1.0) } else { 1.0 }
        })
        .collect();
    let mut q = vec![0u16; texels * channels];
    for (c, (d, &s)) in detail.iter().zip(&scale).enumerate() {
        for (t, &v) in d.iter().enumerate() {
            let v = if v.is_finite() { v } else { 0.0 };
            q[t * channels + c] = ((v / s).round().clamp(-32767.0, 32767.0) + 32768.0) as u16;
        }
    }
    (scale, q)
}

impl Layer {
    fn from_quantised(
        size: [u32; 2],
        placement: Placement,
        scale: Vec<f32>,
        band_gain: Vec<Vec<f32>>,
        (detail, grouped): (Arc<[String]>, bool),
        q: &[u16],
    ) -> Self {
        let nc = scale.len();
        let mut level: Vec<f32> = q
            .iter()
            .enumerate()
            .map(|(k, &v)| (f32::from(v) - 32768.0) * scale[k % nc])
            .collect();
        let (mut w, mut h) = (size[0] as usize, size[1] as usize);
        let mut mips = Vec::with_capacity(placement.levels as usize);
        for l in 0..placement.levels {
            if l > 0 {
                let (w2, h2) = (w / 2, h / 2);
                let mut next = vec![0.0f32; w2 * h2 * nc];
                for y in 0..h2 {
                    for x in 0..w2 {
                        for c in 0..nc {
                            let at = |xx: usize, yy: usize| level[(yy * w + xx) * nc + c];
                            next[(y * w2 + x) * nc + c] = (at(2 * x, 2 * y)
                                + at(2 * x + 1, 2 * y)
                                + at(2 * x, 2 * y + 1)
                                + at(2 * x + 1, 2 * y + 1))
                                * 0.25;
                        }
                    }
                }
                mips.push(std::mem::replace(&mut level, next));
                (w, h) = (w2, h2);
            }
        }
        mips.push(level);
        // Level 0 as a scale-1 render reads it (texel centres); coarser levels as zoomed-out
        // renders do, between texels: the mean square of the bilinear sample over 16 phases.
        let variance = mips
            .iter()
            .enumerate()
            .map(|(l, m)| {
                let (w, h) = ((size[0] >> l) as usize, (size[1] >> l) as usize);
                (0..nc)
                    .map(|c| mean_square(m, w, h, nc, c, l > 0))
                    .collect()
            })
            .collect();
        Self {
            size,
            placement,
            scale,
            band_gain,
            detail,
            grouped,
            mips: Arc::new(mips),
            variance: Arc::new(variance),
        }
    }

    /// The detail image's size in texels (one texel per exemplar pixel).
    #[must_use]
    pub fn size(&self) -> [u32; 2] {
        self.size
    }

    /// How the layer is placed.
    #[must_use]
    pub fn placement(&self) -> &Placement {
        &self.placement
    }

    /// The number of channels (1 or 3; a material's layer, [`Self::grouped`], has one per
    /// decorrelated channel of the material).
    #[must_use]
    pub fn channels(&self) -> usize {
        self.scale.len()
    }

    /// Per channel, per band: the factor on the band's 2D gain (the procedural model keeps the
    /// low band, docs/METHOD.md §21.2).
    #[must_use]
    pub fn band_gain(&self) -> &[Vec<f32>] {
        &self.band_gain
    }

    /// Per channel, the dequantisation step: a sample `q` stands for `(q − 32768)·scale`.
    #[must_use]
    pub fn scale(&self) -> &[f32] {
        &self.scale
    }

    /// Per channel, the detail's variance at full resolution (z units).
    #[must_use]
    pub fn variance(&self) -> &[f64] {
        &self.variance[0]
    }

    /// Mip level `l`'s texels, texel-major with the channels interleaved.
    #[must_use]
    pub fn level(&self, l: usize) -> &[f32] {
        &self.mips[l]
    }

    /// The size of the embedded images in bytes of base64.
    #[must_use]
    pub fn encoded_len(&self) -> usize {
        self.detail.iter().map(String::len).sum()
    }

    /// Where a footprint of `footprint` exemplar pixels per pixel samples the layer.
    #[must_use]
    pub fn lod(&self, footprint: f32) -> Lod {
        let lambda = if footprint > 1.0 {
            footprint.log2()
        } else {
            0.0
        };
        let [a, b] = self.placement.fade;
        if lambda.is_nan() || lambda >= b {
            return Lod {
                alpha: 0.0,
                level: 0,
                t: 0.0,
            };
        }
        let alpha = ((b - lambda) / (b - a)).clamp(0.0, 1.0);
        let top = self.placement.levels as usize - 1;
        let m = (lambda - LOD_BIAS).max(0.0);
        let level = (m.floor() as usize).min(top);
        let t = if level == top { 0.0 } else { m - level as f32 };
        Lod { alpha, level, t }
    }

    /// Per channel, the detail variance (z units) a footprint of `footprint` takes away: the
    /// full-resolution variance less what the faded mip keeps (docs/FORMAT.md §9).
    #[must_use]
    pub fn removed_variance(&self, footprint: f32) -> Vec<f64> {
        let lod = self.lod(footprint);
        let v = &self.variance;
        (0..self.channels())
            .map(|c| {
                let kept = if lod.alpha > 0.0 {
                    let t = f64::from(lod.t);
                    let next = v.get(lod.level + 1).map_or(0.0, |n| n[c]);
                    f64::from(lod.alpha).powi(2) * ((1.0 - t) * v[lod.level][c] + t * next)
                } else {
                    0.0
                };
                (v[0][c] - kept).max(0.0)
            })
            .collect()
    }

    /// The detail value at `p` (exemplar pixels) for the lattice `lattice` at `lod`, added to the
    /// channel sums `z` (docs/FORMAT.md §9).
    #[inline]
    pub fn add(&self, lattice: &Lattice, lod: &Lod, p: [f64; 2], z: &mut [f32]) {
        self.add_cached(lattice, lod, p, z, &mut PatchCache::default());
    }

    /// [`Self::add`], remembering the patches of the last vertices in `cache`: neighbouring
    /// points share them (a raster row's pixels, a patch ~100 px wide), so that their hashes and
    /// offsets are computed once. The same bits as [`Self::add`]. Always inlined, so that the
    /// raster's copies for wider instruction sets compile it for them too (`floor` as one
    /// instruction rather than a call).
    #[inline(always)]
    pub fn add_cached(
        &self,
        lattice: &Lattice,
        lod: &Lod,
        p: [f64; 2],
        z: &mut [f32],
        cache: &mut PatchCache,
    ) {
        if lod.alpha <= 0.0 {
            return;
        }
        let nc = self.channels().min(z.len());
        let (verts, beta) = lattice.triangle(p);
        let pw = beta.map(|b| power(b, self.placement.sharpness));
        let sum = pw[0] + pw[1] + pw[2];
        let w = pw.map(|v| share(v / sum));
        let norm = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        let patches = cache.triangle(self, lattice, verts);
        let mut acc = [0.0f32; 3];
        for (patch, &wk) in patches.iter().zip(&w) {
            if wk == 0.0 {
                continue;
            }
            let k = wk / norm;
            let (u, _) = patch.at(p);
            let mut x = [0.0f32; 3];
            self.sample(lod.level, u, &mut x);
            if lod.t > 0.0 {
                let mut x2 = [0.0f32; 3];
                self.sample(lod.level + 1, u, &mut x2);
                for c in 0..nc {
                    x[c] = (1.0 - lod.t) * x[c] + lod.t * x2[c];
                }
            }
            for c in 0..nc {
                acc[c] += k * x[c];
            }
        }
        for c in 0..nc {
            z[c] += lod.alpha * acc[c];
        }
    }

    /// The patch of lattice vertex `v` (docs/FORMAT.md §9): its centre, offset and flip.
    #[inline(always)]
    fn patch_of(&self, lattice: &Lattice, v: Vertex) -> Patch {
        let (ids, c) = lattice.vertex(v);
        let key = lowbias32(self.placement.seed);
        let h = lowbias32(lowbias32(key ^ ids[0] as u32) ^ ids[1] as u32);
        let ox = h % self.size[0];
        let oy = lowbias32(h.wrapping_add(1)) % self.size[1];
        let flip = if self.placement.flip {
            lowbias32(h.wrapping_add(2)) >> 29
        } else {
            0
        };
        Patch {
            centre: c,
            offset: [ox as f32, oy as f32],
            flip,
        }
    }

    /// Where the patch of lattice vertex `v` reads the detail for the point `p` (level-0 texels),
    /// and `∂u/∂p` (a signed permutation: the patch's flip).
    #[cfg(test)]
    fn patch(&self, lattice: &Lattice, v: Vertex, p: [f64; 2]) -> ([f32; 2], [[f32; 2]; 2]) {
        self.patch_of(lattice, v).at(p)
    }

    /// [`Self::add`] with the gradient: the value added to `z` and its `[∂/∂x, ∂/∂y]` added to
    /// `dz`, exact for the function [`Self::add`] computes (bilinear texels and affine barycentrics
    /// are piecewise smooth; on a texel or triangle edge one side's slope is taken).
    pub fn add_with_gradient(
        &self,
        lattice: &Lattice,
        lod: &Lod,
        p: [f64; 2],
        z: &mut [f32],
        dz: &mut [[f32; 2]],
    ) {
        if lod.alpha <= 0.0 {
            return;
        }
        let nc = self.channels().min(z.len()).min(dz.len());
        let (verts, beta, dbeta) = lattice.triangle_with_slopes(p);
        let gamma = self.placement.sharpness;
        // p_k = β_k^γ, w_k = p_k / S, k_k = w_k / ‖w‖ = p_k / ‖p‖ over the vertices kept (a
        // vertex below MIN_WEIGHT has p_k = 0 where it is left out).
        let mut pw = beta.map(|b| power(b, gamma));
        let mut dpw: [[f32; 2]; 3] = std::array::from_fn(|k| {
            let g = gamma as f32 * power(beta[k], gamma - 1);
            [g * dbeta[k][0], g * dbeta[k][1]]
        });
        let sum = pw[0] + pw[1] + pw[2];
        let w = pw.map(|v| share(v / sum));
        for k in 0..3 {
            if w[k] == 0.0 {
                pw[k] = 0.0;
                dpw[k] = [0.0; 2];
            }
        }
        let n2 = pw[0] * pw[0] + pw[1] * pw[1] + pw[2] * pw[2];
        let norm = n2.sqrt();
        let dn: [f32; 2] =
            std::array::from_fn(|a| (0..3).map(|k| pw[k] * dpw[k][a]).sum::<f32>() / norm);
        let wnorm = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        let mut acc = [0.0f32; 3];
        let mut dacc = [[0.0f32; 2]; 3];
        for (k, v) in verts.iter().enumerate() {
            if w[k] == 0.0 {
                continue;
            }
            let kk = w[k] / wnorm;
            let dk: [f32; 2] = std::array::from_fn(|a| (dpw[k][a] * norm - pw[k] * dn[a]) / n2);
            let (u, jac) = self.patch_of(lattice, *v).at(p);
            let mut x = [0.0f32; 3];
            let mut dx = [[0.0f32; 2]; 3];
            self.sample_with_slopes(lod.level, u, &mut x, &mut dx);
            if lod.t > 0.0 {
                let mut x2 = [0.0f32; 3];
                let mut dx2 = [[0.0f32; 2]; 3];
                self.sample_with_slopes(lod.level + 1, u, &mut x2, &mut dx2);
                for c in 0..nc {
                    x[c] = (1.0 - lod.t) * x[c] + lod.t * x2[c];
                    for a in 0..2 {
                        dx[c][a] = (1.0 - lod.t) * dx[c][a] + lod.t * dx2[c][a];
                    }
                }
            }
            for c in 0..nc {
                acc[c] += kk * x[c];
                // ∂X/∂p_a = Σ_b ∂X/∂u_b · ∂u_b/∂p_a.
                for a in 0..2 {
                    let dxa = dx[c][0] * jac[0][a] + dx[c][1] * jac[1][a];
                    dacc[c][a] += dk[a] * x[c] + kk * dxa;
                }
            }
        }
        for c in 0..nc {
            z[c] += lod.alpha * acc[c];
            for a in 0..2 {
                dz[c][a] += lod.alpha * dacc[c][a];
            }
        }
    }

    /// The bilinear sample of level `l` at `u` (level-0 texels) into `out`.
    #[inline(always)]
    fn sample(&self, l: usize, u: [f32; 2], out: &mut [f32; 3]) {
        let (taps, f) = self.taps(l, u);
        let m = &self.mips[l];
        // A material's layer is read group by group ([`Self::group`]): at most 3 channels here.
        let nc = self.channels().min(GROUP);
        if f == [0.0, 0.0] {
            // At a texel centre (every read of a scale-1 render): the bilinear sum below is the
            // texel itself, bit for bit (`t + 0·d = t`; no level holds −0).
            for c in 0..nc {
                out[c] = m[taps[0] + c];
            }
            return;
        }
        for c in 0..nc {
            let t = |k: usize| m[taps[k] + c];
            let top = t(0) + f[0] * (t(1) - t(0));
            let bottom = t(2) + f[0] * (t(3) - t(2));
            out[c] = top + f[1] * (bottom - top);
        }
    }

    /// [`Self::sample`] with its slopes per level-0 texel.
    fn sample_with_slopes(&self, l: usize, u: [f32; 2], out: &mut [f32; 3], d: &mut [[f32; 2]; 3]) {
        let (taps, f) = self.taps(l, u);
        let m = &self.mips[l];
        let inv = 1.0 / (1u32 << l) as f32;
        for c in 0..self.channels().min(GROUP) {
            let t = |k: usize| m[taps[k] + c];
            let top = t(0) + f[0] * (t(1) - t(0));
            let bottom = t(2) + f[0] * (t(3) - t(2));
            out[c] = top + f[1] * (bottom - top);
            let dxt = t(1) - t(0);
            let dxb = t(3) - t(2);
            d[c] = [(dxt + f[1] * (dxb - dxt)) * inv, (bottom - top) * inv];
        }
    }

    /// The four texel indices (top-left, top-right, bottom-left, bottom-right, times the channel
    /// count) of level `l` around `u` and the fractions between them.
    #[inline(always)]
    fn taps(&self, l: usize, u: [f32; 2]) -> ([usize; 4], [f32; 2]) {
        let inv = 1.0 / (1u32 << l) as f32;
        let (w, h) = ((self.size[0] >> l) as i32, (self.size[1] >> l) as i32);
        let gx = u[0] * inv - 0.5;
        let gy = u[1] * inv - 0.5;
        let (fx, fy) = (gx.floor(), gy.floor());
        let x0 = wrap(fx as i32, w);
        let y0 = wrap(fy as i32, h);
        let x1 = if x0 + 1 == w { 0 } else { x0 + 1 };
        let y1 = if y0 + 1 == h { 0 } else { y0 + 1 };
        let nc = self.channels();
        let at = |x: i32, y: i32| (y as usize * w as usize + x as usize) * nc;
        (
            [at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1)],
            [gx - fx, gy - fy],
        )
    }
}

/// `i mod n` (non-negative) for the `i` of a patch coordinate, which lies within one period of
/// `0..n` but for the rare point near a patch's far corner.
#[inline(always)]
fn wrap(i: i32, n: i32) -> i32 {
    if i < 0 {
        if i >= -n { i + n } else { i.rem_euclid(n) }
    } else if i >= n {
        if i < 2 * n { i - n } else { i.rem_euclid(n) }
    } else {
        i
    }
}

/// A lattice vertex's patch: its centre in whole exemplar pixels, its offset into the detail in
/// whole texels and its flip bits (docs/FORMAT.md §9).
#[derive(Clone, Copy, Debug)]
struct Patch {
    centre: [f64; 2],
    offset: [f32; 2],
    flip: u32,
}

impl Patch {
    /// Where the patch reads the detail for the point `p` (level-0 texels), and `∂u/∂p`.
    #[inline(always)]
    fn at(&self, p: [f64; 2]) -> ([f32; 2], [[f32; 2]; 2]) {
        let mut d = [
            (p[0] - self.centre[0]) as f32,
            (p[1] - self.centre[1]) as f32,
        ];
        let mut jac = [[1.0f32, 0.0], [0.0, 1.0]];
        let t = self.flip;
        if t & 1 != 0 {
            d = [d[1], d[0]];
            jac = [jac[1], jac[0]];
        }
        if t & 2 != 0 {
            d[0] = -d[0];
            jac[0] = jac[0].map(|v| -v);
        }
        if t & 4 != 0 {
            d[1] = -d[1];
            jac[1] = jac[1].map(|v| -v);
        }
        ([d[0] + self.offset[0], d[1] + self.offset[1]], jac)
    }
}

/// The patches of the last few lattice vertices a run of points used ([`Layer::add_cached`]).
#[derive(Clone, Debug, Default)]
pub struct PatchCache {
    entries: [Option<(Vertex, Patch)>; 6],
    next: usize,
    /// The last triangle's vertices and their patches: neighbouring points mostly share it.
    last: Option<([Vertex; 3], [Patch; 3])>,
}

impl PatchCache {
    /// The patches of the triangle `verts` of `lattice` in `layer`: the last triangle's, or from
    /// [`Self::get`].
    #[inline(always)]
    fn triangle(&mut self, layer: &Layer, lattice: &Lattice, verts: [Vertex; 3]) -> [Patch; 3] {
        if let Some((v, p)) = &self.last
            && *v == verts
        {
            return *p;
        }
        let p = verts.map(|v| self.get(layer, lattice, v));
        self.last = Some((verts, p));
        p
    }

    /// The patch of vertex `v` of `lattice` in `layer`, from the cache or computed.
    #[inline(always)]
    fn get(&mut self, layer: &Layer, lattice: &Lattice, v: Vertex) -> Patch {
        for (w, p) in self.entries.iter().flatten() {
            if *w == v {
                return *p;
            }
        }
        let p = layer.patch_of(lattice, v);
        self.entries[self.next] = Some((v, p));
        self.next = (self.next + 1) % self.entries.len();
        p
    }
}

/// The mean square of channel `c` of a `w × h` level `m` (`nc` channels interleaved): of its texels,
/// or with `between` of its bilinear samples at the 16 phases `(k + 0.5)/4` between texels.
fn mean_square(m: &[f32], w: usize, h: usize, nc: usize, c: usize, between: bool) -> f64 {
    let at = |x: usize, y: usize| f64::from(m[((y % h) * w + x % w) * nc + c]);
    if !between {
        let n = (w * h).max(1) as f64;
        return (0..w * h).map(|k| at(k % w, k / w).powi(2)).sum::<f64>() / n;
    }
    let mut sum = 0.0;
    for py in 0..4 {
        for px in 0..4 {
            let (fx, fy) = ((px as f64 + 0.5) / 4.0, (py as f64 + 0.5) / 4.0);
            for y in 0..h {
                for x in 0..w {
                    let top = at(x, y) + fx * (at(x + 1, y) - at(x, y));
                    let bottom = at(x, y + 1) + fx * (at(x + 1, y + 1) - at(x, y + 1));
                    sum += (top + fy * (bottom - top)).powi(2);
                }
            }
        }
    }
    sum / (16 * w * h).max(1) as f64
}

/// A vertex's share `w` of a point's weight, or 0 below [`MIN_WEIGHT`].
#[inline(always)]
fn share(w: f32) -> f32 {
    if w < MIN_WEIGHT { 0.0 } else { w }
}

/// `b^n` by repeated multiplication (`1` for `n = 0`): the same bits in every language.
#[inline(always)]
fn power(b: f32, n: u32) -> f32 {
    let mut v = 1.0f32;
    for _ in 0..n {
        v *= b;
    }
    v
}

/// Where a footprint samples a layer ([`Layer::lod`]): the fade `alpha`, the mip `level` and the
/// weight `t` of the next one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lod {
    /// The layer's share (1: whole, 0: faded out).
    pub alpha: f32,
    /// The finer of the two mip levels blended.
    pub level: usize,
    /// The weight of `level + 1`.
    pub t: f32,
}

impl Lod {
    /// Full resolution, no fade: a footprint of at most one exemplar pixel.
    pub const FULL: Self = Self {
        alpha: 1.0,
        level: 0,
        t: 0.0,
    };
}

/// The triangle lattice a layer is placed on (docs/FORMAT.md §9): equilateral with edge `e`, or
/// stretched slightly so that it repeats with a period ([`Lattice::periodic`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lattice {
    ex: f64,
    ey: f64,
    period: Option<Period>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Period {
    nx: i64,
    ny: i64,
    p: f64,
}

/// A lattice vertex: its integer coordinates `(a, b)`.
pub type Vertex = [i64; 2];

impl Lattice {
    /// The equilateral lattice of edge `edge` exemplar pixels.
    #[must_use]
    pub fn new(edge: f64) -> Self {
        Self {
            ex: edge,
            ey: edge * 3f64.sqrt() / 2.0,
            period: None,
        }
    }

    /// The nearest lattice to [`Self::new`]`(edge)` that repeats every `period` pixels in x and y:
    /// `round(period/e)` vertices per row, an even number of rows, so that its hash, offsets and
    /// patches repeat too (tileable renders).
    #[must_use]
    pub fn periodic(edge: f64, period: u32) -> Self {
        let p = f64::from(period);
        let nx = ((p / edge).round() as i64).max(1);
        let ny = (2 * (p / (3f64.sqrt() * edge)).round() as i64).max(2);
        Self {
            ex: p / nx as f64,
            ey: p / ny as f64,
            period: Some(Period { nx, ny, p }),
        }
    }

    /// The edges `[e_x, e_y]`: the spacing of vertices along a row and of the rows.
    #[must_use]
    pub fn edges(&self) -> [f64; 2] {
        [self.ex, self.ey]
    }

    /// Whether the lattice repeats ([`Self::periodic`]).
    #[must_use]
    pub fn is_periodic(&self) -> bool {
        self.period.is_some()
    }

    /// The triangle around `p`: its vertices and barycentric weights.
    #[inline(always)]
    fn triangle(&self, p: [f64; 2]) -> ([Vertex; 3], [f32; 3]) {
        let b = p[1] / self.ey;
        let a = p[0] / self.ex - 0.5 * b;
        let (fi, fj) = (a.floor(), b.floor());
        let (i, j) = (fi as i64, fj as i64);
        let fa = (a - fi) as f32;
        let fb = (b - fj) as f32;
        let z = 1.0 - fa - fb;
        if z > 0.0 {
            ([[i, j], [i, j + 1], [i + 1, j]], [z, fb, fa])
        } else {
            (
                [[i + 1, j + 1], [i + 1, j], [i, j + 1]],
                [-z, 1.0 - fb, 1.0 - fa],
            )
        }
    }

    /// [`Self::triangle`] with the slopes of the barycentrics per exemplar pixel.
    fn triangle_with_slopes(&self, p: [f64; 2]) -> ([Vertex; 3], [f32; 3], [[f32; 2]; 3]) {
        let (v, w) = self.triangle(p);
        // ∂a/∂x = 1/ex, ∂a/∂y = −1/(2ey), ∂b/∂y = 1/ey.
        let da = [(1.0 / self.ex) as f32, (-0.5 / self.ey) as f32];
        let db = [0.0f32, (1.0 / self.ey) as f32];
        let lower = v[0] == [v[2][0] - 1, v[2][1]];
        let slopes = if lower {
            // (1 − fa − fb, fb, fa)
            [[-da[0] - db[0], -da[1] - db[1]], db, da]
        } else {
            // (fa + fb − 1, 1 − fb, 1 − fa)
            [
                [da[0] + db[0], da[1] + db[1]],
                db.map(|v| -v),
                da.map(|v| -v),
            ]
        };
        (v, w, slopes)
    }

    /// A vertex's hash coordinates (its canonical copy for a periodic lattice) and its centre
    /// in whole exemplar pixels.
    #[inline(always)]
    fn vertex(&self, [a, b]: Vertex) -> (Vertex, [f64; 2]) {
        match self.period {
            None => (
                [a, b],
                [
                    (self.ex * (a as f64 + 0.5 * b as f64)).floor(),
                    (self.ey * b as f64).floor(),
                ],
            ),
            Some(Period { nx, ny, p }) => {
                let s = b.div_euclid(ny);
                let j = b - s * ny;
                let a2 = a + s * (ny / 2);
                let r = a2.div_euclid(nx);
                let i = a2 - r * nx;
                (
                    [i, j],
                    [
                        (self.ex * (i as f64 + 0.5 * j as f64)).floor() + r as f64 * p,
                        (self.ey * j as f64).floor() + s as f64 * p,
                    ],
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(flip: bool) -> Layer {
        let size = [64u32, 32];
        let n = (size[0] * size[1]) as usize;
        let mut s = 1u32;
        let detail: Vec<Vec<f32>> = (0..3)
            .map(|_| {
                (0..n)
                    .map(|_| {
                        s = lowbias32(s);
                        (s as f32 / u32::MAX as f32) - 0.5
                    })
                    .collect()
            })
            .collect();
        let placement = Placement {
            edge: 12.0,
            sharpness: 4,
            seed: 7,
            flip,
            levels: 4,
            fade: [2.0, 3.0],
        };
        Layer::new(&detail, size, placement, vec![vec![0.5; 4]; 3]).expect("valid layer")
    }

    /// The file's base64 PNG decodes to the same layer: the same mips, bit for bit.
    #[test]
    fn a_layer_reads_back_from_its_file() {
        let l = layer(true);
        let json = serde_json::to_string(&l).expect("serializes");
        let back: Layer = serde_json::from_str(&json).expect("reads back");
        assert_eq!(back, l);
        for k in 0..4 {
            assert_eq!(back.level(k), l.level(k), "level {k}");
        }
    }

    /// Damaged images are refused, naming the field.
    #[test]
    fn damaged_images_are_refused() {
        let l = layer(false);
        let mut v: serde_json::Value = serde_json::to_value(&l).expect("serializes");
        let detail = v["detail"].as_str().expect("a string").to_string();
        for (what, bad) in [
            ("truncated", detail[..detail.len() / 2].to_string()),
            ("not base64", "***".to_string()),
            ("not a PNG", "AAAAAAAAAAAA".to_string()),
        ] {
            v["detail"] = serde_json::Value::String(bad);
            let e = serde_json::from_value::<Layer>(v.clone()).expect_err(what);
            assert!(e.to_string().contains("structure.detail"), "{what}: {e}");
        }
        v["detail"] = serde_json::Value::String(detail);
        v["size"] = serde_json::json!([32, 32]);
        let e = serde_json::from_value::<Layer>(v).expect_err("wrong size");
        assert!(e.to_string().contains("64×32"), "{e}");
    }

    /// The CRC-32 of PNG chunks (for the test's hand-made files).
    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    /// More image data than the size holds (a decompression bomb's shape: a PNG whose stream
    /// inflates past its image) is refused, not silently cut.
    #[test]
    fn data_beyond_the_image_is_refused() {
        use base64::Engine as _;
        let l = layer(false);
        let [w, h] = l.size();
        // A valid PNG one row taller, its header then made to say `h` rows.
        let q = vec![32768u16; (w * (h + 1) * 3) as usize];
        let tall = encode_png(&q, [w, h + 1], 3).expect("encodes");
        let mut png = base64::engine::general_purpose::STANDARD
            .decode(tall)
            .expect("base64");
        // IHDR data starts at byte 16 (8 signature, 4 length, 4 type); height at 20..24.
        png[20..24].copy_from_slice(&h.to_be_bytes());
        let crc = crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        let mut v: serde_json::Value = serde_json::to_value(&l).expect("serializes");
        v["detail"] =
            serde_json::Value::String(base64::engine::general_purpose::STANDARD.encode(&png));
        let e = serde_json::from_value::<Layer>(v).expect_err("an extra row");
        assert!(e.to_string().contains("structure.detail"), "{e}");
    }

    /// Whole-texel offsets: at pixel centres every patch reads a texel centre (no bilinear
    /// low-pass of the finest octave), with and without flips.
    #[test]
    fn pixel_centres_read_texel_centres() {
        for flip in [false, true] {
            let l = layer(flip);
            for lattice in [Lattice::new(12.0), Lattice::periodic(12.0, 128)] {
                for k in 0..500i64 {
                    let p = [
                        (k * 37 % 900 - 450) as f64 + 0.5,
                        (k * 53 % 700 - 350) as f64 + 0.5,
                    ];
                    let (verts, _) = lattice.triangle(p);
                    for v in verts {
                        let (u, _) = l.patch(&lattice, v, p);
                        for a in u {
                            let g = a - 0.5;
                            assert_eq!(g, g.floor(), "{p:?}, vertex {v:?}: patch at {u:?}");
                        }
                    }
                }
            }
        }
    }

    /// The blend keeps the detail's variance across the triangles: binned by the largest
    /// barycentric, the variance of the layer stays within 15 % of the detail's.
    #[test]
    fn the_blend_keeps_the_variance_everywhere() {
        let l = layer(false);
        let lattice = Lattice::new(12.0);
        let mut bins = [(0.0f64, 0usize); 4];
        for y in 0..400 {
            for x in 0..400 {
                let p = [x as f64 + 0.5, y as f64 + 0.5];
                let (_, beta) = lattice.triangle(p);
                let m = beta.iter().fold(0.0f32, |m, &b| m.max(b));
                let bin = (((m - 1.0 / 3.0) / (2.0 / 3.0)) * 4.0).min(3.0) as usize;
                let mut z = [0.0f32; 3];
                l.add(&lattice, &Lod::FULL, p, &mut z);
                bins[bin].0 += f64::from(z[0]).powi(2);
                bins[bin].1 += 1;
            }
        }
        let want = l.variance()[0];
        for (k, (s, n)) in bins.iter().enumerate() {
            let v = s / *n as f64;
            // Measured: 0.987–1.004 of the detail's variance in the four bins.
            assert!((v / want - 1.0).abs() < 0.15, "bin {k}: {v} vs {want}");
        }
    }

    /// A periodic lattice repeats: the layer at p and p + (P, 0), p + (0, P) is the same.
    #[test]
    fn a_periodic_lattice_repeats() {
        let l = layer(true);
        let lattice = Lattice::periodic(12.0, 128);
        for k in 0..200 {
            let p = [(k * 7 % 128) as f64 + 0.5, (k * 13 % 128) as f64 + 0.5];
            let mut a = [0.0f32; 3];
            l.add(&lattice, &Lod::FULL, p, &mut a);
            for q in [
                [p[0] + 128.0, p[1]],
                [p[0], p[1] + 128.0],
                [p[0] - 256.0, p[1] + 384.0],
            ] {
                let mut b = [0.0f32; 3];
                l.add(&lattice, &Lod::FULL, q, &mut b);
                for c in 0..3 {
                    assert!((a[c] - b[c]).abs() < 1e-6, "{p:?} vs {q:?}: {a:?} {b:?}");
                }
            }
        }
    }

    /// The analytic gradient matches central differences away from texel and triangle edges.
    #[test]
    fn the_gradient_is_the_derivative() {
        let l = layer(true);
        let lattice = Lattice::new(12.0);
        let lod = l.lod(2.5);
        let h = 1e-3;
        let mut checked = 0;
        for k in 0..300 {
            let p = [f64::from(k) * 1.37 + 0.21, f64::from(k) * 0.73 + 0.11];
            let mut z = [0.0f32; 3];
            let mut dz = [[0.0f32; 2]; 3];
            l.add_with_gradient(&lattice, &lod, p, &mut z, &mut dz);
            let mut z0 = [0.0f32; 3];
            l.add(&lattice, &lod, p, &mut z0);
            assert_eq!(z, z0, "the value is add's");
            let at = |q: [f64; 2]| {
                let mut z = [0.0f32; 3];
                l.add(&lattice, &lod, q, &mut z);
                z
            };
            for a in 0..2 {
                let mut lo = p;
                let mut hi = p;
                lo[a] -= h;
                hi[a] += h;
                let (zl, zh) = (at(lo), at(hi));
                for c in 0..3 {
                    let fd = (f64::from(zh[c]) - f64::from(zl[c])) / (2.0 * h);
                    let err = (fd - f64::from(dz[c][a])).abs();
                    // A texel or triangle edge inside ±h breaks the difference: skip those.
                    if err < 0.05 * (1.0 + fd.abs()) {
                        checked += 1;
                    }
                }
            }
        }
        // Measured: 1800 of 1800 agree (edges of 0.002 px are rare).
        assert!(checked > 1700, "{checked} of 1800 derivatives agree");
    }
}
