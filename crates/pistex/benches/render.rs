//! Rendering and evaluation benchmarks: `cargo bench -p pistex --bench render`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use pistex::{AnalysisParams, Example, Frame, Texture, Tiling};
use std::hint::black_box;

fn rock(tiling: Tiling) -> Texture {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/rock_nexuiz.png"
    );
    let example = Example::from_image(&image::open(path).expect("test photo")).expect("finite");
    pistex::analyze_with(&example, &AnalysisParams::default().with_tiling(tiling))
        .expect("analysis")
}

fn render(c: &mut Criterion) {
    let mut group = c.benchmark_group("render");
    group.sample_size(10);
    for (name, tiling) in [("blend", Tiling::Blend), ("periodic", Tiling::Periodic)] {
        let texture = rock(tiling);
        let frame = Frame::new(512, 512);
        group.throughput(Throughput::Elements(512 * 512));
        group.bench_with_input(BenchmarkId::new(name, "512x512"), &frame, |b, f| {
            b.iter(|| texture.render(black_box(f)).expect("render"));
        });
    }
    group.finish();
}

fn eval(c: &mut Criterion) {
    let mut group = c.benchmark_group("eval");
    let texture = rock(Tiling::Blend);
    let points: Vec<[f32; 2]> = (0..4096)
        .map(|i| [i as f32 * 1.618 - 3000.0, i as f32 * -0.577 + 77.0])
        .collect();
    group.throughput(Throughput::Elements(points.len() as u64));
    group.bench_function("2d/4096-points", |b| {
        b.iter(|| {
            for p in &points {
                black_box(texture.eval(black_box(*p)));
            }
        });
    });
    group.bench_function("3d/4096-points", |b| {
        b.iter(|| {
            for p in &points {
                black_box(texture.eval_3d(black_box([p[0], p[1], 5.5])));
            }
        });
    });
    group.finish();
}

criterion_group!(benches, render, eval);
criterion_main!(benches);
