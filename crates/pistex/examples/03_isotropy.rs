//! Photos beside their textures with the paper's Cook–DeRose bands and with pistex's isotropic
//! bands (docs/QUALITY.md, "Isotropy"), one row per photo, each panel `SIZE` px square:
//! `cargo run --release -p pistex --example 03_isotropy -- OUT.png SIZE PHOTO…`.

use pistex::noise::NoiseKind;
use pistex::{AnalysisParams, Frame};

/// White gap between panels, px.
const GAP: u32 = 8;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    const USAGE: &str = "usage: 03_isotropy OUT.png SIZE PHOTO...";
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
    for (row, photo) in photos.iter().enumerate() {
        let y0 = row as u32 * (size + GAP);
        let image = image::open(photo)?.to_rgb8();
        for y in 0..size {
            for x in 0..size {
                let p = image.get_pixel(x % image.width(), y % image.height());
                sheet.put_pixel(x, y0 + y, *p);
            }
        }
        for (k, kind) in [NoiseKind::CookDeRose, NoiseKind::Isotropic]
            .into_iter()
            .enumerate()
        {
            let params = AnalysisParams::default().with_noise(kind).with_harmonics(0);
            let texture = pistex::analyze_path(photo, &params)?;
            let render = texture.render(&Frame::new(size, size))?;
            let x0 = (k as u32 + 1) * (size + GAP);
            for y in 0..size {
                for x in 0..size {
                    let v = render[(y * size + x) as usize];
                    let q = v.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8);
                    sheet.put_pixel(x0 + x, y0 + y, image::Rgb(q));
                }
            }
        }
    }
    sheet.save(&out)?;
    Ok(())
}
