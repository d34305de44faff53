//! Analysis benchmarks: `cargo bench -p pistex-bench --bench analyze`.
//!
//! - `analyze`: a 512² RGB photo, one thread, default and paper configurations; a 12 MP camera
//!   photo (4032×3024 JPEG, [`pistex_bench::camera_photo`]), default configuration, all threads;
//! - `spectrum`: the band powers alone.

use criterion::{Criterion, criterion_group, criterion_main};
use pistex::AnalysisParams;
use pistex::Window;
use pistex::measure::band_powers;
use pistex_bench::{camera_photo, one_thread, photo};
use std::hint::black_box;

fn analyze(c: &mut Criterion) {
    let example = photo("rock_nexuiz");
    let pool = one_thread();
    let mut group = c.benchmark_group("analyze");
    group.sample_size(10);
    for (name, params) in [
        ("default-1-thread/512x512", AnalysisParams::default()),
        ("paper-1-thread/512x512", AnalysisParams::paper()),
    ] {
        // The leakage matrix is cached per process, as in a long-running tool; warm it up so that
        // the samples time the analysis itself (the first call of a process pays for it once).
        let _ = pistex::analyze_with(&example, &params);
        group.bench_function(name, |b| {
            b.iter(|| {
                pool.install(|| pistex::analyze_with(black_box(&example), &params))
                    .expect("analysis")
            });
        });
    }
    // A camera photo: analysed from windows (docs/METHOD.md §4.4). The JPEG stays in the temp
    // directory for timing the whole `pistex analyze` process on it (docs/PERFORMANCE.md).
    let (camera, path) = camera_photo(&std::env::temp_dir());
    eprintln!("camera photo: {}", path.display());
    let params = AnalysisParams::default();
    let _ = pistex::analyze_with(&camera, &params);
    group.bench_function("default-all-threads/4032x3024", |b| {
        b.iter(|| pistex::analyze_with(black_box(&camera), &params).expect("analysis"));
    });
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
