//! Directional photos beside their isotropic and directional models (docs/QUALITY.md,
//! "Direction"), one row per photo, each panel `SIZE` px square:
//! `cargo run --release -p pistex --example 05_direction -- OUT.png SIZE PHOTO…`. A photo written
//! `stretch:PHOTO` is first stretched 3× along 30° (bilinear, a `SIZE²` crop about its centre):
//! the constructive case of the tests.

use pistex::{AnalysisParams, Example, Frame};

/// White gap between panels, px.
const GAP: u32 = 8;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    const USAGE: &str = "usage: 05_direction OUT.png SIZE PHOTO|stretch:PHOTO...";
    let mut args = std::env::args().skip(1);
    let out = args.next().ok_or(USAGE)?;
    let size: u32 = args.next().ok_or(USAGE)?.parse()?;
    let photos: Vec<String> = args.collect();
    if photos.is_empty() {
        return Err(USAGE.into());
    }
    let rows = photos.len() as u32;
    let mut sheet = image::RgbImage::from_pixel(
        3 * size + 2 * GAP,
        rows * size + (rows - 1) * GAP,
        image::Rgb([255, 255, 255]),
    );
    let mut put = |panel: u32, row: u32, px: &[[f32; 3]], w: u32, h: u32| {
        for y in 0..size {
            for x in 0..size {
                let v = px[((y % h) * w + x % w) as usize];
                let q = v.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8);
                sheet.put_pixel(
                    panel * (size + GAP) + x,
                    row * (size + GAP) + y,
                    image::Rgb(q),
                );
            }
        }
    };
    for (row, photo) in photos.iter().enumerate() {
        let example = match photo.strip_prefix("stretch:") {
            Some(path) => stretched(&Example::open(path)?, size, 3.0, 30.0)?,
            None => Example::open(photo)?,
        };
        let row = row as u32;
        put(0, row, example.pixels(), example.width(), example.height());
        for (panel, harmonics) in [(1, 0), (2, AnalysisParams::DEFAULT_HARMONICS)] {
            let params = AnalysisParams::default().with_harmonics(harmonics);
            let texture = pistex::analyze_with(&example, &params)?;
            let render = texture.render(&Frame::new(size, size))?;
            put(panel, row, &render, size, size);
        }
    }
    sheet.save(&out)?;
    Ok(())
}

/// A `size²` crop of `ex` stretched `factor`× along `deg` degrees (from `+x` towards `+y`) about
/// its centre, resampled bilinearly.
fn stretched(ex: &Example, size: u32, factor: f64, deg: f64) -> pistex::Result<Example> {
    let (w, h) = (ex.width() as usize, ex.height() as usize);
    let (s, c) = deg.to_radians().sin_cos();
    let half = f64::from(size) / 2.0;
    let px: Vec<[f32; 3]> = (0..size * size)
        .map(|i| {
            let (x, y) = (
                f64::from(i % size) + 0.5 - half,
                f64::from(i / size) + 0.5 - half,
            );
            let (u, v) = ((x * c + y * s) / factor, -x * s + y * c);
            let sx = (w as f64 / 2.0 + u * c - v * s - 0.5).clamp(0.0, (w - 2) as f64);
            let sy = (h as f64 / 2.0 + u * s + v * c - 0.5).clamp(0.0, (h - 2) as f64);
            let (x0, y0) = (sx as usize, sy as usize);
            let (fx, fy) = ((sx - x0 as f64) as f32, (sy - y0 as f64) as f32);
            let at = |dx: usize, dy: usize| ex.pixels()[(y0 + dy) * w + x0 + dx];
            [0, 1, 2].map(|k| {
                let top = at(0, 0)[k] + fx * (at(1, 0)[k] - at(0, 0)[k]);
                let bottom = at(0, 1)[k] + fx * (at(1, 1)[k] - at(0, 1)[k]);
                top + fy * (bottom - top)
            })
        })
        .collect();
    Example::from_rgb(size, size, px)
}
