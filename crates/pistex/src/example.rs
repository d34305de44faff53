//! The example image handed to analysis.

use crate::error::{Error, Result};

/// An example photograph: `width × height` RGB pixels, row-major, values as stored in the file
/// (for 8- and 16-bit images: the encoded value divided by 255 or 65535, so sRGB-encoded for
/// ordinary photos). pistex does not convert colour spaces: the texture reproduces the values it
/// was given.
#[derive(Clone, Debug, PartialEq)]
pub struct Example {
    width: u32,
    height: u32,
    pixels: Vec<[f32; 3]>,
}

impl Example {
    /// An example from RGB pixels.
    ///
    /// # Errors
    /// [`Error::ExampleSize`] if `pixels.len() != width · height`; [`Error::NonFinitePixel`] for a
    /// NaN or infinite value.
    pub fn from_rgb(width: u32, height: u32, pixels: Vec<[f32; 3]>) -> Result<Self> {
        let expected = width as usize * height as usize;
        if pixels.len() != expected {
            return Err(Error::ExampleSize {
                width,
                height,
                len: pixels.len(),
                expected,
            });
        }
        if let Some(i) = pixels.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(Error::NonFinitePixel {
                x: (i % width as usize) as u32,
                y: (i / width as usize) as u32,
            });
        }
        Ok(Self {
            width,
            height,
            pixels,
        })
    }

    /// An example from grey values.
    ///
    /// # Errors
    /// As [`Self::from_rgb`].
    pub fn from_luma(width: u32, height: u32, values: &[f32]) -> Result<Self> {
        Self::from_rgb(width, height, values.iter().map(|&v| [v; 3]).collect())
    }

    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The pixels, row-major.
    #[must_use]
    pub fn pixels(&self) -> &[[f32; 3]] {
        &self.pixels
    }
}

/// Largest photo side [`Example::decode`] and [`Example::open`] accept, in pixels.
pub const MAX_PHOTO_SIDE: u32 = 32768;

/// Most memory the image decoder of [`Example::decode`] and [`Example::open`] may allocate, in
/// bytes.
pub const MAX_PHOTO_ALLOC: u64 = 2 << 30;

#[cfg(feature = "image")]
impl Example {
    /// Decodes the bytes of an image file (any format the `image` crate reads, recognised from the
    /// content) with bounded memory: a side above [`MAX_PHOTO_SIDE`] or decoder allocations above
    /// [`MAX_PHOTO_ALLOC`] are refused before pixels are decoded, so a small file that claims a
    /// huge size (a decompression bomb) costs nothing.
    ///
    /// # Errors
    /// [`Error::Image`] if the bytes are not a decodable image within the limits, then as
    /// [`Self::from_image`].
    ///
    /// [`Error::Image`]: crate::Error::Image
    pub fn decode(bytes: &[u8]) -> Result<Self> {
        Self::decode_as(bytes, None)
    }

    /// [`Self::decode`] of an image file (format from the content, else the extension).
    ///
    /// # Errors
    /// [`Error::Io`] if the file cannot be read, then as [`Self::decode`].
    ///
    /// [`Error::Io`]: crate::Error::Io
    pub fn open(path: impl AsRef<std::path::Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = std::fs::read(path)?;
        Self::decode_as(&bytes, image::ImageFormat::from_path(path).ok())
    }

    fn decode_as(bytes: &[u8], fallback: Option<image::ImageFormat>) -> Result<Self> {
        use image::ImageFormat;
        if bytes.is_empty() {
            return Err(crate::Error::Io(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "the file is empty",
            )));
        }
        let mut reader =
            image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format()?;
        if reader.format().is_none()
            && let Some(f) = fallback
        {
            reader.set_format(f);
        }
        // The JPEG decoder fills a truncated image with grey instead of failing; a photo cut off
        // half way must not be analysed as if it were whole.
        if reader.format() == Some(ImageFormat::Jpeg) && !jpeg_is_complete(bytes) {
            return Err(
                image::ImageError::Decoding(image::error::DecodingError::new(
                    image::error::ImageFormatHint::Exact(ImageFormat::Jpeg),
                    "the file ends before the image does (truncated JPEG: no end-of-image marker)",
                ))
                .into(),
            );
        }
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_PHOTO_SIDE);
        limits.max_image_height = Some(MAX_PHOTO_SIDE);
        limits.max_alloc = Some(MAX_PHOTO_ALLOC);
        reader.limits(limits);
        Self::from_image(&reader.decode()?)
    }

    /// An example from any decoded image: grey, grey + alpha, RGB or RGBA, 8-bit, 16-bit or float.
    /// Alpha is ignored.
    ///
    /// # Errors
    /// [`Error::NonFinitePixel`] for a NaN or infinite value in a float image.
    pub fn from_image(image: &image::DynamicImage) -> Result<Self> {
        // 8-bit RGB (every JPEG photo) straight to the pixels, as `to_rgb32f` converts it
        // (`v / 255`), without a second full-size `f32` copy.
        if let image::DynamicImage::ImageRgb8(rgb) = image {
            let (w, h) = rgb.dimensions();
            // The image's own bytes: its container may be longer.
            let raw = &rgb.as_raw()[..w as usize * h as usize * 3];
            let convert =
                |p: &[u8]| -> [f32; 3] { std::array::from_fn(|k| f32::from(p[k]) / 255.0) };
            // In parallel: a 12 MP photo's 145 MB of pixels (and their page faults) took 150 ms on
            // one thread.
            #[cfg(feature = "rayon")]
            let pixels = {
                use rayon::prelude::*;
                raw.par_chunks_exact(3).map(convert).collect()
            };
            #[cfg(not(feature = "rayon"))]
            let pixels = raw.chunks_exact(3).map(convert).collect();
            return Self::from_rgb(w, h, pixels);
        }
        let rgb = image.to_rgb32f();
        let (w, h) = rgb.dimensions();
        Self::from_rgb(w, h, rgb.pixels().map(|p| p.0).collect())
    }
}

/// Whether a JPEG's last scan is followed by its end-of-image marker `FF D9` (entropy-coded data
/// cannot contain one: its `FF` bytes are stuffed).
#[cfg(feature = "image")]
fn jpeg_is_complete(bytes: &[u8]) -> bool {
    let last_scan = bytes.windows(2).rposition(|w| w == [0xFF, 0xDA]);
    last_scan.is_some_and(|s| bytes[s..].windows(2).any(|w| w == [0xFF, 0xD9]))
}

#[cfg(all(test, feature = "image"))]
mod tests {
    use super::*;

    /// 8-bit RGB images skip `to_rgb32f`, and give exactly its values (every code, every channel).
    #[test]
    fn rgb8_pixels_are_what_to_rgb32f_gives() {
        let rgb = image::RgbImage::from_fn(256, 2, |x, y| {
            let v = x as u8;
            image::Rgb([v, v.wrapping_add(85 * y as u8 + 1), 255 - v])
        });
        let image = image::DynamicImage::ImageRgb8(rgb);
        let fast = Example::from_image(&image).expect("finite");
        let slow: Vec<[f32; 3]> = image.to_rgb32f().pixels().map(|p| p.0).collect();
        assert_eq!(fast.pixels(), &slow[..], "same values");
        assert_eq!((fast.width(), fast.height()), (256, 2), "same size");
    }
}

/// One map of a material to analyse: its name (`albedo`, `height`, `roughness`, …: see
/// [`crate::MapInfo::name`]) and its photo. A map whose pixels are all grey (R = G = B) is one channel,
/// any other three.
#[derive(Clone, Debug)]
pub struct MapExample {
    /// The map's name.
    pub name: String,
    /// The map's photo; every map of a material has the same size.
    pub example: Example,
}

impl MapExample {
    /// A named map.
    #[must_use]
    pub fn new(name: impl Into<String>, example: Example) -> Self {
        Self {
            name: name.into(),
            example,
        }
    }

    /// 1 for a grey map, 3 otherwise.
    pub(crate) fn channels(&self) -> usize {
        if self
            .example
            .pixels()
            .iter()
            .all(|p| p[0] == p[1] && p[1] == p[2])
        {
            1
        } else {
            3
        }
    }
}

/// A map name pistex knows, what the map means and what uses it (docs/METHOD.md §18.5). Any other
/// valid name is kept as a custom map: analysed and written by `render --maps`, used by nothing
/// else.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MapName {
    /// The canonical name: what the model stores and `render --maps` names the file.
    pub name: &'static str,
    /// Other names that mean the same map (matched without regard to case); analysis stores the
    /// canonical name.
    pub aliases: &'static [&'static str],
    /// What the map holds.
    pub meaning: &'static str,
    /// What pistex does with it beyond analysing it and writing it with `render --maps`, as a
    /// phrase (`used as ORM red …`).
    pub used_by: &'static str,
}

/// The map names pistex knows (docs/METHOD.md §18.5; the README's "Map names" table).
pub const MAP_NAMES: &[MapName] = &[
    MapName {
        name: "albedo",
        aliases: &[
            "col",
            "color",
            "colour",
            "diffuse",
            "diff",
            "basecolor",
            "base_color",
            "base-color",
        ],
        meaning: "surface colour (RGB or grey)",
        used_by: "used by `render` without --maps, the glTF base colour and `scene`'s colour",
    },
    MapName {
        name: "height",
        aliases: &["disp", "displacement", "bump", "heightmap"],
        meaning: "height, bright is high (grey)",
        used_by: "used for every normal map: `render --maps normal`, the glTF normal texture, `scene`'s lighting",
    },
    MapName {
        name: "normal",
        aliases: &["nor", "nrm", "normals", "normalmap"],
        meaning: "a photographed tangent-space normal map (RGB)",
        used_by: "not analysed: fitted to `height` for the strength and green convention of rendered normal maps",
    },
    MapName {
        name: "roughness",
        aliases: &["rough", "rgh"],
        meaning: "microfacet roughness, 0 smooth to 1 rough (grey)",
        used_by: "used as ORM green (`--pack orm`, glTF roughness)",
    },
    MapName {
        name: "gloss",
        aliases: &["glossiness", "smoothness", "smooth"],
        meaning: "gloss, the inverse of roughness (grey)",
        used_by: "used as ORM green, 1 − gloss, where there is no roughness map",
    },
    MapName {
        name: "metalness",
        aliases: &["metal", "metallic", "mtl"],
        meaning: "metal 1, dielectric 0 (grey)",
        used_by: "used as ORM blue (`--pack orm`, glTF metalness)",
    },
    MapName {
        name: "ao",
        aliases: &["occlusion", "ambientocclusion", "ambient_occlusion"],
        meaning: "ambient occlusion, 1 unoccluded (grey)",
        used_by: "used as ORM red (`--pack orm`, glTF occlusion)",
    },
    MapName {
        name: "specular",
        aliases: &["spec", "specularity", "specular_level"],
        meaning: "specular level: how strongly the surface reflects, not how sharply (grey)",
        used_by: "used by nothing else: metallic-roughness has no channel for it, and a specular level is not a roughness (pack it yourself with `--pack NAME=…`)",
    },
];

impl MapName {
    /// The known map that `name` names (its canonical name or an alias, any case), if any.
    #[must_use]
    pub fn find(name: &str) -> Option<&'static Self> {
        MAP_NAMES.iter().find(|m| {
            m.name.eq_ignore_ascii_case(name)
                || m.aliases.iter().any(|a| a.eq_ignore_ascii_case(name))
        })
    }

    /// `name`'s canonical name: the known map's, else `name` itself (a custom map).
    #[must_use]
    pub fn canonical(name: &str) -> &str {
        Self::find(name).map_or(name, |m| m.name)
    }

    /// The canonical names, comma-separated (for messages).
    #[must_use]
    pub fn list() -> String {
        let v: Vec<&str> = MAP_NAMES.iter().map(|m| m.name).collect();
        v.join(", ")
    }
}

#[cfg(test)]
mod map_name_tests {
    use super::*;

    #[test]
    fn aliases_find_their_canonical_map() {
        for (alias, want) in [
            ("rough", "roughness"),
            ("Roughness", "roughness"),
            ("spec", "specular"),
            ("AO", "ao"),
            ("occlusion", "ao"),
            ("metal", "metalness"),
            ("metallic", "metalness"),
            ("disp", "height"),
            ("displacement", "height"),
            ("diffuse", "albedo"),
            ("basecolor", "albedo"),
            ("col", "albedo"),
            ("smoothness", "gloss"),
        ] {
            assert_eq!(MapName::canonical(alias), want, "{alias}");
        }
        assert_eq!(
            MapName::canonical("dirt"),
            "dirt",
            "custom maps keep their name"
        );
        let mut all: Vec<&str> = MAP_NAMES
            .iter()
            .flat_map(|m| std::iter::once(m.name).chain(m.aliases.iter().copied()))
            .inspect(|&n| assert!(crate::MapInfo::is_valid_name(n), "{n}"))
            .collect();
        let n = all.len();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), n, "no name in two entries");
    }
}
