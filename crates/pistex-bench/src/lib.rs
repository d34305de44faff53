//! pistex's benchmarks (`cargo bench -p pistex-bench`), in a crate of their own so that the peers they
//! are measured against (noise-rs, fastnoise-lite, texture-synthesis) and criterion stay out of the
//! library's test build.
//!
//! This library is their shared set-up: photos from `testdata/`, textures, one-thread pools and the
//! medians criterion recorded, for the ratios the peer benchmarks print.

use pistex::noise::Tiling;
use pistex::{AnalysisParams, Example, Model, Texture};

use std::path::PathBuf;

/// A photo of `testdata/`.
pub fn photo(name: &str) -> Example {
    let path = format!("{}/../../testdata/{name}.png", env!("CARGO_MANIFEST_DIR"));
    Example::from_image(&image::open(&path).expect("test photo")).expect("finite")
}

/// The default texture of `rock_nexuiz` (512² colour photo: 3 channels × 9 bands), with `tiling`.
pub fn rock(tiling: Tiling) -> Texture {
    let blend =
        pistex::analyze_with(&photo("rock_nexuiz"), &AnalysisParams::default()).expect("analysis");
    Texture::from_model(Model {
        tiling,
        ..blend.model().clone()
    })
    .expect("model")
}

/// Size of a 12-megapixel camera photo.
pub const CAMERA_SIZE: [u32; 2] = [4032, 3024];

/// A camera-sized photo ([`CAMERA_SIZE`]) with content at every scale up to its own: the default
/// texture of `rock_nexuiz` rendered at that size (blended, so it does not repeat), stored as an
/// 8-bit JPEG of quality 90 as a camera writes it, at `dir/pistex-camera-4032x3024.jpg`; returns
/// that file decoded.
pub fn camera_photo(dir: &std::path::Path) -> (Example, PathBuf) {
    let [w, h] = CAMERA_SIZE;
    let path = dir.join(format!("pistex-camera-{w}x{h}.jpg"));
    if !path.exists() {
        let pixels = rock(Tiling::Blend)
            .render(&pistex::Frame::new(w, h))
            .expect("render");
        let bytes: Vec<u8> = pixels
            .iter()
            .flat_map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
            .collect();
        let image = image::RgbImage::from_raw(w, h, bytes).expect("size");
        let mut file = std::io::BufWriter::new(std::fs::File::create(&path).expect("create"));
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut file, 90)
            .encode_image(&image)
            .expect("encode");
    }
    (Example::open(&path).expect("decode"), path)
}

/// A one-thread rayon pool.
pub fn one_thread() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
}

/// Where criterion writes its results (criterion's default: `target/criterion`).
pub fn criterion_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map_or_else(
            || PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../target")),
            PathBuf::from,
        )
        .join("criterion")
}

/// The median time (ns per iteration) criterion measured for `group/id` in this run.
pub fn median_ns(group: &str, id: &str) -> Option<f64> {
    let path = criterion_dir()
        .join(group)
        .join(id)
        .join("new/estimates.json");
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["median"]["point_estimate"].as_f64()
}
