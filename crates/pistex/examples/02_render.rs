//! A photo beside its procedural texture, each `SIZE` px square (a crop of the photo, a render of
//! the texture at scale 1):
//! `cargo run --release -p pistex --example 02_render -- PHOTO OUT.png [SIZE]`.

use pistex::{AnalysisParams, Frame};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let photo = args.next().ok_or("usage: 02_render PHOTO OUT.png [SIZE]")?;
    let out = args.next().ok_or("usage: 02_render PHOTO OUT.png [SIZE]")?;
    let size: u32 = args.next().map_or(Ok(256), |s| s.parse())?;
    let image = image::open(&photo)?.to_rgb8();
    let texture = pistex::analyze_path(&photo, &AnalysisParams::default())?;
    let render = texture.render(&Frame::new(size, size))?;
    let mut side = image::RgbImage::new(2 * size + 8, size);
    for y in 0..size {
        for x in 0..size {
            let p = image.get_pixel(x % image.width(), y % image.height());
            side.put_pixel(x, y, *p);
            let v = render[(y * size + x) as usize];
            let q = v.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8);
            side.put_pixel(size + 8 + x, y, image::Rgb(q));
        }
        for x in size..size + 8 {
            side.put_pixel(x, y, image::Rgb([255, 255, 255]));
        }
    }
    side.save(&out)?;
    Ok(())
}
