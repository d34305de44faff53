//! pistex against the procedural noise crates, in the same run: `cargo bench -p pistex-bench --bench peers`.
//!
//! The same 1024² grid of RGB values, one thread each: pistex (the rock photo's model, 9 bands ×
//! 3 channels, both tilings), noise-rs `Fbm<Perlin>` (9 octaves, one generator per channel) and
//! fastnoise-lite fBm (`OpenSimplex2`, its default, 9 octaves, one generator per channel). The ratios
//! are printed at the end. `pistex-blend-LEVEL` is the default render capped at each instruction-set
//! level the processor has (`pistex::simd`).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fastnoise_lite::{FastNoiseLite, FractalType};
use noise::{Fbm, MultiFractal, NoiseFn, Perlin};
use pistex::Frame;
use pistex::noise::Tiling;
use pistex_bench::{median_ns, one_thread, rock};
use std::hint::black_box;

const SIZE: usize = 1024;
const GROUP: &str = "peers";

fn peers(c: &mut Criterion) {
    let mut group = c.benchmark_group(GROUP);
    group.sample_size(10);
    group.throughput(Throughput::Elements((SIZE * SIZE) as u64));
    let pool = one_thread();
    let frame = Frame::new(SIZE as u32, SIZE as u32);
    for (name, tiling) in [("blend", Tiling::Blend), ("periodic", Tiling::Periodic)] {
        let texture = rock(tiling);
        group.bench_function(format!("pistex-{name}"), |b| {
            b.iter(|| pool.install(|| texture.render(black_box(&frame)).expect("render")));
        });
    }
    // The default at each instruction-set level this processor has (the rows above run at
    // `pistex::simd::level()`: the best one unless `PISTEX_SIMD` caps it); every level renders the
    // same bits.
    let texture = rock(Tiling::Blend);
    for level in pistex::simd::Level::ALL {
        if level.is_available() {
            pistex::simd::set_max_level(Some(level));
            group.bench_function(format!("pistex-blend-{level}"), |b| {
                b.iter(|| pool.install(|| texture.render(black_box(&frame)).expect("render")));
            });
        }
    }
    pistex::simd::set_max_level(None);
    let fbm: Vec<Fbm<Perlin>> = (0..3)
        .map(|s| Fbm::<Perlin>::new(s).set_octaves(9))
        .collect();
    group.bench_function("noise-rs-fbm-perlin", |b| {
        b.iter(|| {
            let mut out = vec![[0.0f32; 3]; SIZE * SIZE];
            for (i, px) in out.iter_mut().enumerate() {
                let p = [(i % SIZE) as f64 / 64.0, (i / SIZE) as f64 / 64.0];
                for (v, f) in px.iter_mut().zip(&fbm) {
                    *v = f.get(p) as f32;
                }
            }
            out
        });
    });
    let fast: Vec<FastNoiseLite> = (0..3)
        .map(|s| {
            let mut f = FastNoiseLite::with_seed(s);
            f.set_fractal_type(Some(FractalType::FBm));
            f.set_fractal_octaves(Some(9));
            f.set_frequency(Some(1.0 / 64.0));
            f
        })
        .collect();
    group.bench_function("fastnoise-lite-fbm", |b| {
        b.iter(|| {
            let mut out = vec![[0.0f32; 3]; SIZE * SIZE];
            for (i, px) in out.iter_mut().enumerate() {
                let (x, y) = ((i % SIZE) as f32, (i / SIZE) as f32);
                for (v, f) in px.iter_mut().zip(&fast) {
                    *v = f.get_noise_2d(x, y);
                }
            }
            out
        });
    });
    group.finish();
    println!(
        "\nratios (peer median / pistex median, one thread, 1024² RGB, 9 octaves × 3 channels):"
    );
    for ours in ["pistex-blend", "pistex-periodic"] {
        for peer in ["noise-rs-fbm-perlin", "fastnoise-lite-fbm"] {
            match (median_ns(GROUP, ours), median_ns(GROUP, peer)) {
                (Some(a), Some(b)) => println!("  {ours} vs {peer}: {:.1}×", b / a),
                _ => println!("  {ours} vs {peer}: not measured in this run"),
            }
        }
    }
    if let Some(base) = median_ns(GROUP, "pistex-blend-baseline") {
        for level in &pistex::simd::Level::ALL[1..] {
            if let Some(t) = median_ns(GROUP, &format!("pistex-blend-{level}")) {
                println!("  pistex-blend at baseline / at {level}: {:.2}×", base / t);
            }
        }
    }
}

criterion_group!(benches, peers);
criterion_main!(benches);
