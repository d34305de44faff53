//! Fuzzing harnesses: each takes arbitrary bytes and panics only on a bug (docs/RELIABILITY.md).
//!
//! `fuzz/` runs them under cargo-afl (AFL++ on the stable toolchain); `tests/corpus.rs` replays the
//! committed corpus, so every input the fuzzers kept stays a regression test.

use pistex::shader::{Binding, Entry, Lang, export, validate, wgsl};
use pistex::{Frame, Texture};

/// Largest 3D tile the harnesses evaluate: bigger ones are valid but take seconds to build, which
/// the fuzzer would report as hangs.
const MAX_FUZZ_TILE_3D: u32 = 32;

fn finite(what: &str, v: [f32; 3]) {
    assert!(
        v.iter().all(|c| c.is_finite()),
        "{what} is not finite: {v:?}"
    );
}

/// A model from the bytes, or `None` when the loader refuses them (which it must do cleanly).
fn texture(data: &[u8]) -> Option<Texture> {
    let text = std::str::from_utf8(data).ok()?;
    Texture::from_json(text).ok()
}

/// Model loader: bytes → model → one evaluation in 2D (plain and anti-aliased), a small raster and,
/// for small 3D tiles, one solid evaluation. Whatever the loader accepts must evaluate to finite
/// colours.
pub fn model(data: &[u8]) {
    let Some(t) = texture(data) else { return };
    finite("eval", t.eval([12.25, -7.5]));
    finite("eval far", t.eval([3.0e7, -1.0e9]));
    finite("eval_filtered", t.eval_filtered([1.5, 2.5], 37.0));
    let px = t
        .render(&Frame::new(4, 3).with_scale(0.3).with_origin([-5.0, 9.0]))
        .expect("a valid model renders");
    for p in px {
        finite("render", p);
    }
    if t.model().tile_size_3d <= MAX_FUZZ_TILE_3D {
        finite("eval_3d", t.eval_3d([0.5, -3.0, 11.0]));
    }
}

/// Analysis: bytes → image decode (the limits of `Example::decode`) → analysis of a small image →
/// one evaluation.
pub fn analysis(data: &[u8]) {
    // Keep the fuzzer on small images: decoding a huge valid one is slow, not wrong.
    let small = image::ImageReader::new(std::io::Cursor::new(data))
        .with_guessed_format()
        .ok()
        .and_then(|r| r.into_dimensions().ok())
        .is_some_and(|(w, h)| w <= 256 && h <= 256);
    if !small {
        return;
    }
    let Ok(example) = pistex::Example::decode(data) else {
        return;
    };
    let Ok(t) = pistex::analyze(&example) else {
        return;
    };
    finite("eval of an analysed photo", t.eval([3.5, 4.5]));
    let again = Texture::from_json(&t.to_json()).expect("an analysed model reloads");
    assert_eq!(again.model(), t.model(), "model JSON round trip");
}

/// Shader exporter: bytes → model → WGSL (bound and baked) → naga validation, and the GLSL ES
/// fragment export. Every model the loader accepts must give a valid shader.
pub fn shader(data: &[u8]) {
    let Some(t) = texture(data) else { return };
    for binding in [Binding::Bound, Binding::Baked] {
        let source = wgsl(&t, binding, Entry::Fragment).expect("the shader's layout reads");
        if let Err(e) = validate(&source) {
            panic!("invalid WGSL for a valid model ({binding:?}): {e}");
        }
    }
    export(&t, Lang::GlslEs, Entry::Fragment, Binding::Baked).expect("GLSL ES export");
}
