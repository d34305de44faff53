//! Rendering and evaluation benchmarks: `cargo bench -p pistex-bench --bench render`.
//!
//! - `render`: 1024² RGB, 9 bands (the rock photo's model), raster path, one thread and all threads,
//!   both tilings and a solid slice; the point path (one `eval` per pixel) at 256² for comparison.
//! - `render_noise`: directional, isotropic and Cook–DeRose tiles, the same photo and path, and their ratios.
//! - `render_scaling`: one thread, blended tiling, cost against output size, band count and channel
//!   count (3 points each, docs/PERFORMANCE.md).
//! - `eval`: random-access points, 2D (with and without the gradient) and 3D.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use pistex::noise::{NoiseKind, Tiling};
use pistex::{AnalysisParams, Frame, Model, StructureMode, Texture};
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

/// The noise kinds on the same photo and path (1024², one thread, blended bands): the directional
/// model of the default analysis (a tile per band, docs/METHOD.md §16), the same analysis
/// isotropic (`harmonics` 0, one shared tile) and the paper's Cook–DeRose tiles. Prints the ratios
/// measured in this run, on the sand ripples (512²), whose default model is directional in 5 of its
/// 9 bands (rock's default model has none: docs/METHOD.md §16.2);
/// `all-directional` gives every band a profile of its own (the most tiles a 9-band model reads).
fn render_noise(c: &mut Criterion) {
    let mut group = c.benchmark_group("render_noise");
    group.sample_size(10);
    let pool = one_thread();
    let frame = Frame::new(1024, 1024);
    group.throughput(Throughput::Elements(1024 * 1024));
    let analysed = |params: AnalysisParams| {
        pistex::analyze_with(&photo("sand_ripples_wide_ufoai"), &params).expect("analysis")
    };
    let directional = analysed(AnalysisParams::default());
    let mut every = directional.model().clone();
    if let Some(a) = &mut every.anisotropy {
        let fill = a.bands[0].clone();
        a.bands
            .resize(every.channels[0].weights.len(), fill.clone());
        for b in &mut a.bands {
            if b.is_empty() {
                b.clone_from(&fill);
            }
        }
    }
    let variants = [
        ("directional", directional),
        (
            "all-directional",
            Texture::from_model(every).expect("model"),
        ),
        (
            "isotropic",
            analysed(AnalysisParams::default().with_harmonics(0)),
        ),
        (
            "cook-derose",
            analysed(AnalysisParams::default().with_noise(NoiseKind::CookDeRose)),
        ),
    ];
    for (name, texture) in &variants {
        group.bench_function(format!("{name}-1-thread/1024x1024"), |b| {
            b.iter(|| pool.install(|| texture.render(black_box(&frame)).expect("render")));
        });
    }
    group.finish();
    // What loading costs: one band's directional tile against the isotropic tile, built anew each
    // time; the seed's white-noise spectrum they share is cached after the first (as for every tile
    // of a model after its first, docs/PERFORMANCE.md).
    let profile = variants[0].1.model().band_profile(0).to_vec();
    let sigma2 = variants[0].1.noise_variance();
    let mut tiles = c.benchmark_group("tiles");
    tiles.sample_size(10);
    tiles.bench_function("directional-128", |b| {
        b.iter(|| {
            pistex::noise::Tile::anisotropic(1, 128, black_box(&profile), sigma2).expect("tile")
        });
    });
    tiles.bench_function("isotropic-128", |b| {
        b.iter(|| {
            pistex::noise::Tile::new(
                1,
                black_box(128),
                pistex::noise::Dims::Two,
                NoiseKind::Isotropic,
            )
            .expect("tile")
        });
    });
    tiles.finish();
    // Criterion stores `a/b` as the directory `a_b`.
    let median = |name: &str| median_ns("render_noise", &format!("{name}-1-thread_1024x1024"));
    for (a, b) in [
        ("directional", "isotropic"),
        ("all-directional", "isotropic"),
        ("isotropic", "cook-derose"),
    ] {
        if let (Some(x), Some(y)) = (median(a), median(b)) {
            println!("render_noise: {a} / {b} = {:.3}", x / y);
        }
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
    // A directional model's profiles go with their bands.
    if let Some(a) = &mut m.anisotropy {
        a.bands.truncate(bands);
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
    // The value and its analytic gradient (docs/METHOD.md §17), against `2d-blend` above.
    group.bench_function("2d-blend-gradient/4096-points", |b| {
        b.iter(|| {
            for p in &points {
                black_box(texture.eval_with_gradient(black_box(*p)));
            }
        });
    });
    let pool = one_thread();
    group.bench_function("2d-blend-many-1-thread/4096-points", |b| {
        b.iter(|| pool.install(|| texture.eval_many(black_box(&points))));
    });
    group.bench_function("2d-blend-many-all-threads/4096-points", |b| {
        b.iter(|| texture.eval_many(black_box(&points)));
    });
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

/// The structure layer's cost (docs/METHOD.md §21): a structured render against the default
/// blended Gaussian render of the same photo (gravel, 512², whose default model has the layer),
/// and against rock's default model (Gaussian), 1024², one thread; the point path too. Prints
/// the ratios measured in this run.
fn render_structure(c: &mut Criterion) {
    let mut group = c.benchmark_group("render_structure");
    group.sample_size(10);
    let pool = one_thread();
    let frame = Frame::new(1024, 1024);
    group.throughput(Throughput::Elements(1024 * 1024));
    let gravel = |mode| {
        pistex::analyze_with(
            &photo("gravel_skimage"),
            &AnalysisParams::default().with_structure(mode),
        )
        .expect("analysis")
    };
    let variants = [
        ("structured", gravel(StructureMode::On)),
        ("gaussian", gravel(StructureMode::Off)),
        ("rock-default", rock(Tiling::Blend)),
    ];
    for (name, texture) in &variants {
        group.bench_function(format!("{name}-1-thread/1024x1024"), |b| {
            b.iter(|| pool.install(|| texture.render(black_box(&frame)).expect("render")));
        });
    }
    let points: Vec<[f64; 2]> = (0..4096)
        .map(|i| {
            [
                f64::from(i % 64) * 1.37 + 0.5,
                f64::from(i / 64) * 2.11 + 0.5,
            ]
        })
        .collect();
    group.throughput(Throughput::Elements(points.len() as u64));
    for (name, texture) in &variants[..2] {
        group.bench_function(format!("{name}-eval/4096-points"), |b| {
            b.iter(|| {
                for &p in &points {
                    black_box(texture.eval(black_box(p)));
                }
            });
        });
    }
    group.finish();
    let id = |name: &str, what: &str| {
        median_ns(
            "render_structure",
            &format!("{name}-{}", what.replace('/', "_")),
        )
    };
    for what in ["1-thread/1024x1024", "eval/4096-points"] {
        if let (Some(s), Some(g)) = (id("structured", what), id("gaussian", what)) {
            println!(
                "render_structure {what}: structured / gaussian = {:.2}",
                s / g
            );
        }
    }
    if let (Some(s), Some(r)) = (
        id("structured", "1-thread/1024x1024"),
        id("rock-default", "1-thread/1024x1024"),
    ) {
        println!(
            "render_structure: structured gravel / rock default = {:.2}",
            s / r
        );
    }
}

criterion_group!(
    benches,
    render,
    render_noise,
    render_structure,
    render_scaling,
    eval
);
criterion_main!(benches);
