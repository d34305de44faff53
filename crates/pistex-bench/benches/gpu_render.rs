//! GPU rendering speed: `cargo bench -p pistex-bench --features gpu --bench gpu_render`.
//!
//! 4096² RGB, 9 bands (the rock photo's model), through wgpu on the machine's adapter, including
//! the read-back to the CPU; with the CPU raster path (all threads) in the same run. Without an
//! adapter it prints why and measures nothing.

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

criterion_group!(benches, gpu_render);
criterion_main!(benches);
