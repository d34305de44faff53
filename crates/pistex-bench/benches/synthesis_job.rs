//! The whole by-example job against Embark's texture-synthesis: `cargo bench -p pistex-bench --bench
//! synthesis_job`.
//!
//! A 256² crop of a photo in, a 512² texture out: pistex analyses and renders (default settings, all
//! threads); texture-synthesis runs with its defaults (all threads) once, since one run takes long.

use criterion::{Criterion, criterion_group, criterion_main};
use pistex::{AnalysisParams, Example, Frame};
use pistex_bench::median_ns;
use std::hint::black_box;
use std::time::Instant;

const GROUP: &str = "synthesis_job";
const PHOTO: &str = "rock_nexuiz";

fn crop() -> (Example, Vec<u8>) {
    let path = format!("{}/../../testdata/{PHOTO}.png", env!("CARGO_MANIFEST_DIR"));
    let img = image::open(&path)
        .expect("test photo")
        .crop_imm(0, 0, 256, 256);
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .expect("encode");
    (Example::from_image(&img).expect("finite"), png)
}

fn synthesis_job(c: &mut Criterion) {
    let (example, png) = crop();
    let mut group = c.benchmark_group(GROUP);
    group.sample_size(10);
    // The leakage matrix is cached per process; warm it up so that every sample is one job.
    let _ = pistex::analyze_with(&example, &AnalysisParams::default());
    group.bench_function("pistex-256-to-512", |b| {
        b.iter(|| {
            let t = pistex::analyze_with(black_box(&example), &AnalysisParams::default())
                .expect("analysis");
            t.render(&Frame::new(512, 512)).expect("render")
        });
    });
    group.finish();

    let start = Instant::now();
    let session = texture_synthesis::Session::builder()
        .add_example(texture_synthesis::Example::new(
            texture_synthesis::ImageSource::Memory(&png),
        ))
        .output_size(texture_synthesis::Dims::square(512))
        .build()
        .expect("texture-synthesis session");
    let out = session.run(None).into_image();
    let peer = start.elapsed().as_secs_f64() * 1e9;
    black_box(out);
    println!(
        "\n{GROUP}/texture-synthesis-256-to-512: one run, {:.2} s",
        peer * 1e-9
    );
    match median_ns(GROUP, "pistex-256-to-512") {
        Some(ours) => println!(
            "ratio texture-synthesis / pistex: {:.0}× (pistex median {:.1} ms)",
            peer / ours,
            ours * 1e-6
        ),
        None => println!("ratio: pistex not measured in this run"),
    }
}

criterion_group!(benches, synthesis_job);
criterion_main!(benches);
