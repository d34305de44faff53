//! The power spectrum of one noise band, Cook–DeRose (left) against isotropic (right): the
//! square band against the round one (docs/METHOD.md §1.5). Band 1 of bare noise, `SIZE`² renders
//! averaged over 16 seeds, log power over `[−½, ½)²` cycles per pixel, 0 dB (white) to −30 dB
//! (black), zero frequency in the centre:
//! `cargo run --release -p pistex --example 04_band_spectra -- OUT.png [SIZE]`.

use pistex::noise::{NoiseKind, Tiling};
use pistex::{Frame, Model, Texture};
use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

/// Seeds averaged.
const SEEDS: u64 = 16;
/// Dynamic range shown, dB.
const RANGE_DB: f64 = 30.0;
/// White gap between the panels, px.
const GAP: u32 = 8;

/// The mean power spectrum of band 1 of `kind` over the seeds, `size²` values, row-major,
/// not shifted.
fn band_spectrum(kind: NoiseKind, size: usize) -> Result<Vec<f64>, pistex::Error> {
    let mut planner = FftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(size);
    let mut power = vec![0.0; size * size];
    for seed in 0..SEEDS {
        let mut model = Model::noise(seed + 1, 128, Tiling::Periodic, vec![0.0, 1.0]);
        model.noise = kind;
        let texture = Texture::from_model(model)?;
        let px = texture.render(&Frame::new(size as u32, size as u32))?;
        let mut buf: Vec<Complex<f64>> = px
            .iter()
            .map(|p| Complex::new(f64::from(p[0]), 0.0))
            .collect();
        for row in buf.chunks_mut(size) {
            fft.process(row);
        }
        let mut column = vec![Complex::new(0.0, 0.0); size];
        for x in 0..size {
            for y in 0..size {
                column[y] = buf[y * size + x];
            }
            fft.process(&mut column);
            for y in 0..size {
                power[y * size + x] += column[y].norm_sqr();
            }
        }
    }
    Ok(power)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = args.next().ok_or("usage: 04_band_spectra OUT.png [SIZE]")?;
    let size: usize = args.next().map_or(Ok(256), |s| s.parse())?;
    let spectra = [
        band_spectrum(NoiseKind::CookDeRose, size)?,
        band_spectrum(NoiseKind::Isotropic, size)?,
    ];
    let peak = spectra.iter().flatten().fold(0.0f64, |m, &v| m.max(v));
    let s = size as u32;
    let mut sheet = image::GrayImage::from_pixel(2 * s + GAP, s, image::Luma([255]));
    for (k, power) in spectra.iter().enumerate() {
        let x0 = k as u32 * (s + GAP);
        for y in 0..size {
            for x in 0..size {
                // Shift: zero frequency at (size/2, size/2).
                let v = power[((y + size / 2) % size) * size + (x + size / 2) % size];
                let db = 10.0 * (v.max(1e-300) / peak).log10();
                let g = ((db + RANGE_DB) / RANGE_DB).clamp(0.0, 1.0);
                sheet.put_pixel(
                    x0 + x as u32,
                    y as u32,
                    image::Luma([(g * 255.0).round() as u8]),
                );
            }
        }
    }
    sheet.save(&out)?;
    Ok(())
}
