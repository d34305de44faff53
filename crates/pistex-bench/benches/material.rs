//! Material render benchmarks: `cargo bench -p pistex-bench --bench material`.
//!
//! - `render_material`: the CPU raster of the bark map set (albedo and height: 4 decorrelated
//!   channels in two groups, with band coherence), 512², one thread, with the structure layer
//!   (`--structure on`) and the Gaussian material (`--structure off`) of the same set, and their
//!   ratio (docs/PERFORMANCE.md).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pistex::{AnalysisParams, Example, Frame, MapExample, Material, StructureMode};
use pistex_bench::{median_ns, one_thread};
use std::hint::black_box;

/// The map `name` of the shipped set `set`.
fn map(set: &str, name: &str) -> MapExample {
    let path = format!(
        "{}/../../testdata/maps/{set}/{name}.png",
        env!("CARGO_MANIFEST_DIR")
    );
    MapExample::new(name, Example::open(&path).expect("test map"))
}

fn bark(structure: StructureMode) -> Material {
    let maps = [map("bark_nexuiz", "albedo"), map("bark_nexuiz", "height")];
    pistex::analyze_maps(&maps, &AnalysisParams::default().with_structure(structure))
        .expect("analysis")
}

fn render_material(c: &mut Criterion) {
    let mut group = c.benchmark_group("render_material");
    group.sample_size(10);
    let pool = one_thread();
    let frame = Frame::new(512, 512);
    group.throughput(Throughput::Elements(512 * 512));
    let variants = [
        ("structured", bark(StructureMode::On)),
        ("gaussian", bark(StructureMode::Off)),
    ];
    for (name, material) in &variants {
        group.bench_function(format!("bark-{name}-1-thread/512x512"), |b| {
            b.iter(|| pool.install(|| material.render(black_box(&frame)).expect("render")));
        });
    }
    group.finish();
    let id = |name: &str| median_ns("render_material", &format!("bark-{name}-1-thread_512x512"));
    if let (Some(s), Some(g)) = (id("structured"), id("gaussian")) {
        println!(
            "render_material 1-thread/512x512: structured / gaussian = {:.2}",
            s / g
        );
    }
}

criterion_group!(benches, render_material);
criterion_main!(benches);
