//! GPU rendering speed: `cargo bench -p pistex-bench --features gpu --bench gpu_render`.
//!
//! 4096² RGB, 9 bands (the rock photo's model), through wgpu on the machine's adapter, including
//! the read-back to the CPU; with the CPU raster path (all threads) in the same run. Without an
//! adapter it prints why and measures nothing. `gpu_render_structure`: a structured texture against
//! the same photo's Gaussian model.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pistex::Frame;
use pistex::noise::Tiling;
use pistex_bench::rock;
use std::hint::black_box;

fn gpu_render(c: &mut Criterion) {
    let texture = rock(Tiling::Blend);
    let gpu = match pistex::gpu::GpuRenderer::new(&texture) {
        Ok(g) => g,
        Err(e) => {
            println!("gpu_render: skipped, {e}");
            return;
        }
    };
    println!("gpu_render: adapter {}", gpu.adapter());
    let mut group = c.benchmark_group("gpu_render");
    group.sample_size(10);
    let size: u32 = if gpu.is_software() { 512 } else { 4096 };
    let frame = Frame::new(size, size);
    group.throughput(Throughput::Elements(u64::from(size * size)));
    group.bench_function(format!("gpu/{size}x{size}"), |b| {
        b.iter(|| gpu.render(black_box(&frame)).expect("gpu render"));
    });
    group.bench_function(format!("cpu-all-threads/{size}x{size}"), |b| {
        b.iter(|| texture.render(black_box(&frame)).expect("cpu render"));
    });
    group.finish();
}

/// A structured texture (pebbles, the structure layer on: 3 filtered detail fetches per pixel on
/// top of the low band's tiles) against the same photo's Gaussian model, both on the GPU, in the
/// same run (docs/PERFORMANCE.md, "The structure layer").
fn gpu_render_structure(c: &mut Criterion) {
    let photo = pistex_bench::photo("pebbles_sweethome3d");
    let with = |mode| {
        pistex::analyze_with(
            &photo,
            &pistex::AnalysisParams::default().with_structure(mode),
        )
        .expect("analysis")
    };
    let structured = with(pistex::StructureMode::On);
    let gaussian = with(pistex::StructureMode::Off);
    let mut group = c.benchmark_group("gpu_render_structure");
    group.sample_size(10);
    for (name, texture) in [("gaussian", &gaussian), ("structured", &structured)] {
        let gpu = match pistex::gpu::GpuRenderer::new(texture) {
            Ok(g) => g,
            Err(e) => {
                println!("gpu_render_structure: skipped, {e}");
                return;
            }
        };
        let size: u32 = if gpu.is_software() { 512 } else { 4096 };
        let frame = Frame::new(size, size);
        group.throughput(Throughput::Elements(u64::from(size * size)));
        group.bench_function(format!("{name}/{size}x{size}"), |b| {
            b.iter(|| gpu.render(black_box(&frame)).expect("gpu render"));
        });
    }
    group.finish();
}

criterion_group!(benches, gpu_render, gpu_render_structure);
criterion_main!(benches);
