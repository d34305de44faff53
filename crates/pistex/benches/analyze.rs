//! Analysis benchmarks: `cargo bench -p pistex --bench analyze`.

use criterion::{Criterion, criterion_group, criterion_main};
use pistex::analysis::{Window, band_powers};
use pistex::{AnalysisParams, Example};
use std::hint::black_box;

fn analyze(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/rock_nexuiz.png"
    );
    let example = Example::from_image(&image::open(path).expect("test photo")).expect("finite");
    let mut group = c.benchmark_group("analyze");
    group.sample_size(10);
    for (name, params) in [
        ("default/512x512", AnalysisParams::default()),
        ("paper/512x512", AnalysisParams::paper()),
    ] {
        // The leakage matrix is cached per process, as in a long-running tool; the first call of
        // the default configuration pays for it (about 0.2 s at 512²).
        group.bench_function(name, |b| {
            b.iter(|| pistex::analyze_with(black_box(&example), &params).expect("analysis"));
        });
    }
    group.finish();
}

fn spectrum(c: &mut Criterion) {
    let values: Vec<f64> = (0..512 * 512)
        .map(|i| f64::from((i * 7919) % 1013))
        .collect();
    let mut group = c.benchmark_group("spectrum");
    for window in [Window::None, Window::Hann] {
        group.bench_function(format!("band_powers/{window:?}/512x512"), |b| {
            b.iter(|| band_powers(black_box(&values), 512, 512, 9, window));
        });
    }
    group.finish();
}

criterion_group!(benches, analyze, spectrum);
criterion_main!(benches);
