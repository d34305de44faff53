//! Photos from Python: a path, or a numpy array converted as an RGB image file of the same values
//! is decoded (`Example::from_image`), so that an array and an RGB PNG of the same pixels give the
//! same model.

use std::path::PathBuf;

use numpy::{PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods};
use pistex::Example;
use pistex::image::{DynamicImage, ImageBuffer};
use pyo3::prelude::*;

use crate::errors;

/// A photo argument: where it came from (for messages) and its pixels.
pub(crate) struct Photo {
    /// `photo gravel.png` or `the photo array`, as messages name it.
    pub(crate) name: String,
    /// The decoded pixels.
    pub(crate) example: Example,
}

/// Reads a photo argument: a `str` or `os.PathLike` path, or an `(H, W)` / `(H, W, C)` numpy array
/// of `uint8` (value / 255), `uint16` (value / 65535), `float32` or `float64` (values as given),
/// `C` = 1 (grey), 2 (grey, alpha), 3 (RGB) or 4 (RGBA); alpha is ignored.
pub(crate) fn read(py: Python<'_>, photo: &Bound<'_, PyAny>, what: &str) -> PyResult<Photo> {
    if let Ok(array) = photo.cast::<PyUntypedArray>() {
        let name = format!("the {what} array");
        let image = to_image(array).map_err(|m| errors::input(format!("{name}: {m}")))?;
        let example = Example::from_image(&image)
            .map_err(|e| errors::library(&e, &format!("failed to read {name}"), None))?;
        return Ok(Photo { name, example });
    }
    let path: PathBuf = photo.extract().map_err(|_| {
        errors::input(format!(
            "the {what} must be a path or a numpy array, not {}",
            type_name(photo)
        ))
    })?;
    let shown = path.display().to_string();
    let example = py.detach(|| Example::open(&path)).map_err(|e| {
        errors::library(&e, &format!("failed to read {what} {shown}"), Some(&shown))
    })?;
    Ok(Photo {
        name: format!("{what} {shown}"),
        example,
    })
}

/// The Python type name of `obj`, for messages.
pub(crate) fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map_or_else(|_| "an unknown type".to_owned(), |n| n.to_string())
}

/// `(height, width, channels)` of an image array, or why it is not one.
fn image_shape(shape: &[usize]) -> Result<(u32, u32, usize), String> {
    let (h, w, c) = match *shape {
        [h, w] => (h, w, 1),
        [h, w, c] if (1..=4).contains(&c) => (h, w, c),
        _ => {
            return Err(format!(
                "shape {shape:?} is not (H, W) or (H, W, C) with C = 1, 2, 3 or 4"
            ));
        }
    };
    let side = |v: usize| u32::try_from(v).map_err(|_| format!("side of {v} px is too large"));
    Ok((side(h)?, side(w)?, c))
}

/// The array's values in C order.
fn values<T: numpy::Element + Copy>(array: &Bound<'_, PyUntypedArray>) -> PyResult<Vec<T>> {
    let a: PyReadonlyArrayDyn<'_, T> = array.extract()?;
    Ok(a.as_array().iter().copied().collect())
}

/// The RGB values of `c`-channel pixels: grey repeated in R, G and B, alpha dropped.
fn to_rgb<T: Copy>(v: Vec<T>, c: usize) -> Vec<T> {
    match c {
        3 => v,
        1 => v.iter().flat_map(|&g| [g, g, g]).collect(),
        2 => v.chunks_exact(2).flat_map(|p| [p[0], p[0], p[0]]).collect(),
        _ => v.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect(),
    }
}

/// An RGB image of the array's pixels (grey repeated, alpha dropped), so that every layout of
/// the same values converts alike: 8-bit as `v / 255` in `f32` (the decoder's RGB path), 16-bit
/// as the decoder converts 16-bit RGB, floats as given (`float64` rounded to `f32` once).
fn to_image(array: &Bound<'_, PyUntypedArray>) -> Result<DynamicImage, String> {
    let (h, w, c) = image_shape(array.shape())?;
    let dtype = array.dtype().to_string();
    let err = |e: PyErr| e.to_string();
    let short = || format!("{w}x{h}x{c} values do not fill the image");
    match dtype.as_str() {
        "uint8" => {
            let v = to_rgb(values::<u8>(array).map_err(err)?, c);
            Ok(DynamicImage::ImageRgb8(
                ImageBuffer::from_raw(w, h, v).ok_or_else(short)?,
            ))
        }
        "uint16" => {
            let v = to_rgb(values::<u16>(array).map_err(err)?, c);
            Ok(DynamicImage::ImageRgb16(
                ImageBuffer::from_raw(w, h, v).ok_or_else(short)?,
            ))
        }
        "float32" | "float64" => {
            let v: Vec<f32> = if dtype == "float32" {
                values::<f32>(array).map_err(err)?
            } else {
                values::<f64>(array)
                    .map_err(err)?
                    .into_iter()
                    .map(|x| x as f32)
                    .collect()
            };
            let v = to_rgb(v, c);
            Ok(DynamicImage::ImageRgb32F(
                ImageBuffer::from_raw(w, h, v).ok_or_else(short)?,
            ))
        }
        other => Err(format!(
            "dtype {other} is not supported; use uint8 (0-255), uint16 (0-65535), float32 or float64"
        )),
    }
}
