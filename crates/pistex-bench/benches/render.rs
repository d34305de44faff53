//! Rendering and evaluation benchmarks: `cargo bench -p pistex-bench --bench render`.
//!
//! - `render`: 1024² RGB, 9 bands (the rock photo's model), raster path, one thread and all threads,
//!   both tilings and a solid slice; the point path (one `eval` per pixel) at 256² for comparison.
//! - `render_noise`: isotropic against Cook–DeRose tiles, the same photo and path, and their ratio.
//! - `render_scaling`: one thread, blended tiling, cost against output size, band count and channel
//!   count (3 points each, docs/PERFORMANCE.md).
//! - `eval`: random-access points, 2D and 3D.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use pistex::noise::{NoiseKind, Tiling};
use pistex::{AnalysisParams, Frame, Model, Texture};
use pistex_bench::{median_ns, one_thread, photo, rock};
use std::hint::black_box;

fn render(c: &mut Criterion) {
    let mut group = c.benchmark_group("render");
    group.sample_size(10);
    let pool = one_thread();
    let frame = Frame::new(1024, 1024);
    group.throughput(Throughput::Elements(1024 * 1024));
    for (name, tiling) in [("blend", Tiling::Blend), ("periodic", Tiling::Periodic)] {
        let texture = rock(tiling);
        group.bench_function(format!("{name}-1-thread/1024x1024"), |b| {
            b.iter(|| pool.install(|| texture.render(black_box(&frame)).expect("render")));
        });
        group.bench_function(format!("{name}-all-threads/1024x1024"), |b| {
            b.iter(|| texture.render(black_box(&frame)).expect("render"));
        });
    }
    let texture = rock(Tiling::Blend);
    let slice = frame.clone().with_z(Some(3.0));
    let _ = texture.eval_3d([0.0; 3]); // build the 3D tile outside the timing
    group.bench_function("solid-1-thread/1024x1024", |b| {
        b.iter(|| pool.install(|| texture.render(black_box(&slice)).expect("render")));
    });
    // Anti-aliasing costs nothing extra: the filtered texture skips the bands it fades out.
    let zoomed = Frame::new(1024, 1024).with_scale(0.125);
    for (name, aa) in [("zoom-1-8-aa", true), ("zoom-1-8-no-aa", false)] {
        let f = zoomed.clone().with_antialias(aa);
        group.bench_function(format!("{name}-1-thread/1024x1024"), |b| {
            b.iter(|| pool.install(|| texture.render(black_box(&f)).expect("render")));
        });
    }
    group.throughput(Throughput::Elements(256 * 256));
    // The point path as a user's own loop calls it: one eval (or eval_3d) per pixel centre.
    for (name, solid) in [("blend", false), ("solid", true)] {
        let mut out = vec![[0.0f32; 3]; 256 * 256];
        group.bench_function(format!("{name}-pointwise-1-thread/256x256"), |b| {
            b.iter(|| {
                for (i, px) in out.iter_mut().enumerate() {
                    let (x, y) = ((i % 256) as f32 + 0.5, (i / 256) as f32 + 0.5);
                    *px = if solid {
                        texture.eval_3d(black_box([x, y, 3.0]))
                    } else {
                        texture.eval(black_box([x, y]))
                    };
                }
            });
        });
    }
    group.finish();
}

/// The two noise kinds on the same photo and path (1024², one thread, blended bands): the
/// isotropic tiles (the default) against the paper's Cook–DeRose tiles, analysed alike. Prints
/// their ratio, measured in this run.
fn render_noise(c: &mut Criterion) {
    let mut group = c.benchmark_group("render_noise");
    group.sample_size(10);
    let pool = one_thread();
    let frame = Frame::new(1024, 1024);
    group.throughput(Throughput::Elements(1024 * 1024));
    for kind in [NoiseKind::Isotropic, NoiseKind::CookDeRose] {
        let params = AnalysisParams::default().with_noise(kind);
        let texture = pistex::analyze_with(&photo("rock_nexuiz"), &params).expect("analysis");
        group.bench_function(format!("{kind}-1-thread/1024x1024"), |b| {
            b.iter(|| pool.install(|| texture.render(black_box(&frame)).expect("render")));
        });
    }
    group.finish();
    // Criterion stores `a/b` as the directory `a_b`.
    let id = |kind: NoiseKind| format!("{kind}-1-thread_1024x1024");
    if let (Some(iso), Some(cd)) = (
        median_ns("render_noise", &id(NoiseKind::Isotropic)),
        median_ns("render_noise", &id(NoiseKind::CookDeRose)),
    ) {
        println!("render_noise: isotropic / cook-derose = {:.3}", iso / cd);
    }
}

/// `model` with only its first `bands` bands and `channels` active channels (the format has 1 or 3
/// channels: 2 active channels are 3 with the last one's weights zero).
fn trimmed(model: &Model, bands: usize, channels: usize) -> Texture {
    let mut m = model.clone();
    if channels == 1 {
        m.channels.truncate(1);
    }
    for (c, ch) in m.channels.iter_mut().enumerate() {
        ch.weights.truncate(bands);
        if c >= channels {
            ch.weights.iter_mut().for_each(|w| *w = 0.0);
        }
    }
    Texture::from_model(m).expect("trimmed model")
}

fn render_scaling(c: &mut Criterion) {
    let mut group = c.benchmark_group("render_scaling");
    group.sample_size(10);
    let pool = one_thread();
    let full = rock(Tiling::Blend);
    for size in [256u32, 512, 1024] {
        let frame = Frame::new(size, size);
        group.throughput(Throughput::Elements(u64::from(size * size)));
        group.bench_with_input(BenchmarkId::new("size", size), &frame, |b, f| {
            b.iter(|| pool.install(|| full.render(black_box(f)).expect("render")));
        });
    }
    let frame = Frame::new(512, 512);
    group.throughput(Throughput::Elements(512 * 512));
    for bands in [3usize, 6, 9] {
        let t = trimmed(full.model(), bands, 3);
        group.bench_with_input(BenchmarkId::new("bands", bands), &frame, |b, f| {
            b.iter(|| pool.install(|| t.render(black_box(f)).expect("render")));
        });
    }
    for channels in [1usize, 2, 3] {
        let t = trimmed(full.model(), 9, channels);
        group.bench_with_input(BenchmarkId::new("channels", channels), &frame, |b, f| {
            b.iter(|| pool.install(|| t.render(black_box(f)).expect("render")));
        });
    }
    group.finish();
}

fn eval(c: &mut Criterion) {
    let mut group = c.benchmark_group("eval");
    let points: Vec<[f32; 2]> = (0..4096)
        .map(|i| [i as f32 * 1.618 - 3000.0, i as f32 * -0.577 + 77.0])
        .collect();
    group.throughput(Throughput::Elements(points.len() as u64));
    for (name, tiling) in [("blend", Tiling::Blend), ("periodic", Tiling::Periodic)] {
        let texture = rock(tiling);
        group.bench_function(format!("2d-{name}/4096-points"), |b| {
            b.iter(|| {
                for p in &points {
                    black_box(texture.eval(black_box(*p)));
                }
            });
        });
    }
    let texture = rock(Tiling::Blend);
    let _ = texture.eval_3d([0.0; 3]);
    group.bench_function("3d/4096-points", |b| {
        b.iter(|| {
            for p in &points {
                black_box(texture.eval_3d(black_box([p[0], p[1], 5.5])));
            }
        });
    });
    group.finish();
}

criterion_group!(benches, render, render_noise, render_scaling, eval);
criterion_main!(benches);
