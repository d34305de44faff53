//! PNG encoding of a render at the levels of `pistex render --compression`:
//! `cargo bench -p pistex-bench --bench png` (prints each level's size against the raw pixels).
//!
//! The CLI streams 64-row blocks into the `png` crate's stream writer with its default (adaptive)
//! filter; this bench encodes a 1024² 8-bit render of the rock model the same way, without
//! rendering, so that the times are the encoder's alone.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pistex::Frame;
use pistex::noise::Tiling;
use pistex_bench::rock;
use std::hint::black_box;
use std::io::Write;

const SIZE: u32 = 1024;
/// The CLI's levels (crates/pistex-cli/src/output.rs): `none`, `fast` (the default), `balanced`,
/// `high`.
const LEVELS: [(&str, png::DeflateCompression); 4] = [
    ("none", png::DeflateCompression::NoCompression),
    ("fast", png::DeflateCompression::Level(1)),
    ("balanced", png::DeflateCompression::Level(6)),
    ("high", png::DeflateCompression::Level(9)),
];

fn encode(pixels: &[u8], level: png::DeflateCompression) -> Vec<u8> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, SIZE, SIZE);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_deflate_compression(level);
    let mut writer = encoder.write_header().expect("header");
    let mut stream = writer.stream_writer().expect("stream");
    for block in pixels.chunks(SIZE as usize * 3 * 64) {
        stream.write_all(block).expect("write");
    }
    stream.finish().expect("finish");
    drop(writer);
    out
}

fn png_levels(c: &mut Criterion) {
    let render = rock(Tiling::Blend)
        .render(&Frame::new(SIZE, SIZE))
        .expect("render");
    let pixels: Vec<u8> = render
        .iter()
        .flatten()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    let mut group = c.benchmark_group("png");
    group.sample_size(10);
    group.throughput(Throughput::Elements(u64::from(SIZE * SIZE)));
    // Not a CLI level: the `png` crate's own fast mode, measured for the record (docs/PERFORMANCE.md).
    let reference = ("fdeflate", png::DeflateCompression::FdeflateUltraFast);
    for (name, level) in LEVELS.into_iter().chain([reference]) {
        group.bench_function(format!("{name}/1024x1024"), |b| {
            b.iter(|| encode(black_box(&pixels), level));
        });
    }
    group.finish();
    println!("\nsizes (of the raw {} bytes):", pixels.len());
    for (name, level) in LEVELS.into_iter().chain([reference]) {
        let len = encode(&pixels, level).len();
        println!(
            "  {name}: {len} bytes, {:.3}",
            len as f64 / pixels.len() as f64
        );
    }
}

criterion_group!(benches, png_levels);
criterion_main!(benches);
