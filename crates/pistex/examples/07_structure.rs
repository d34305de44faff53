//! Photos of objects beside their Gaussian model and their structured model (docs/METHOD.md §21),
//! one row per photo, each panel `SIZE` px square (a crop of the photo; renders at scale 1 at an
//! origin far from anything the analysis saw):
//! `cargo run --release -p pistex --example 07_structure -- OUT.png SIZE PHOTO…`.

use pistex::{AnalysisParams, Example, Frame, StructureMode};

/// White gap between panels, px.
const GAP: u32 = 8;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    const USAGE: &str = "usage: 07_structure OUT.png SIZE PHOTO...";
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
    let frame = Frame {
        origin: [20000.0, -30000.0],
        ..Frame::new(size, size)
    };
    for (row, photo) in photos.iter().enumerate() {
        let example = Example::open(photo)?;
        let row = row as u32;
        put(0, row, example.pixels(), example.width(), example.height());
        for (panel, mode) in [(1, StructureMode::Off), (2, StructureMode::On)] {
            let params = AnalysisParams::default().with_structure(mode);
            let texture = pistex::analyze_with(&example, &params)?;
            put(panel, row, &texture.render(&frame)?, size, size);
        }
    }
    sheet.save(&out)?;
    Ok(())
}
