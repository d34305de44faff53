//! The fit of a photographed normal map to its height map (docs/METHOD.md §18.3).

use crate::error::{Error, Result};
use crate::example::Example;
use crate::measure::correlation_matrix;
use crate::model::{NormalConvention, NormalFit};

/// Fits [`NormalFit`] to a height map and a normal map of the same surface (`normal`'s RGB
/// stores `(n + 1)/2`; `height`'s first channel is read). Gradients are central differences,
/// wrapping around the edges (texture tiles are periodic).
///
/// # Errors
/// [`Error::InvalidMap`] if the sizes differ or the height map is flat.
pub fn fit_normal_map(height: &Example, normal: &Example) -> Result<NormalFit> {
    let (w, h) = (height.width() as usize, height.height() as usize);
    if (normal.width() as usize, normal.height() as usize) != (w, h) {
        return Err(Error::InvalidMap {
            name: "normal".into(),
            problem: format!(
                "is {}x{} px but map `height` is {w}x{h}",
                normal.width(),
                normal.height()
            ),
        });
    }
    let hv = |x: usize, y: usize| f64::from(height.pixels()[y * w + x][0]);
    let (mut sxx, mut sy_gl, mut gg, mut ny_hy) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut pairs = Vec::with_capacity(2 * w * h);
    for y in 0..h {
        for x in 0..w {
            let hx = 0.5 * (hv((x + 1) % w, y) - hv((x + w - 1) % w, y));
            let hy = 0.5 * (hv(x, (y + 1) % h) - hv(x, (y + h - 1) % h));
            let n = normal.pixels()[y * w + x].map(|c| 2.0 * f64::from(c) - 1.0);
            let nz = n[2].max(1e-3);
            let (sx, sy) = (-n[0] / nz, n[1] / nz);
            sxx += sx * hx;
            sy_gl += sy * hy;
            gg += hx * hx + hy * hy;
            ny_hy += n[1] * hy;
            pairs.push((sx, hx, sy, hy));
        }
    }
    if gg <= 0.0 {
        return Err(Error::InvalidMap {
            name: "height".into(),
            problem: "is flat: no normal map can be fitted to it".into(),
        });
    }
    let convention = if ny_hy >= 0.0 {
        NormalConvention::OpenGl
    } else {
        NormalConvention::DirectX
    };
    let sign = if convention == NormalConvention::OpenGl {
        1.0
    } else {
        -1.0
    };
    let k = (sxx + sign * sy_gl) / gg;
    let model: Vec<f64> = pairs.iter().flat_map(|p| [k * p.1, k * p.3]).collect();
    let seen: Vec<f64> = pairs.iter().flat_map(|p| [p.0, sign * p.2]).collect();
    let r = correlation_matrix(&[model, seen])[0][1];
    Ok(NormalFit {
        strength: k.max(0.0) as f32,
        convention,
        correlation: r as f32,
    })
}
