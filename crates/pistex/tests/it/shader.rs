//! The WGSL shader: naga validation of every export, and the GPU renderer against the CPU on a real
//! Vulkan driver (Mesa's llvmpipe in CI).

use pistex::noise::Tiling;
use pistex::shader::{Binding, Entry, Lang, export, validate, wgsl};
use pistex::{Frame, Model, Texture};

fn rock() -> Texture {
    crate::common::texture("rock_nexuiz")
}

pub(crate) const LANGS: [Lang; 6] = [
    Lang::Wgsl,
    Lang::Glsl,
    Lang::GlslEs,
    Lang::Hlsl,
    Lang::Msl,
    Lang::Spv,
];

/// A texture of pebbles with the structure layer (docs/METHOD.md §21).
fn structured() -> Texture {
    let t = crate::common::texture_with(
        "pebbles_sweethome3d",
        &pistex::AnalysisParams::default().with_structure(pistex::StructureMode::On),
    );
    assert!(t.has_structure(), "on adds the layer");
    t
}

/// Every language × entry × binding that can exist is written by naga after validation; the ones
/// that cannot (GLSL or SPIR-V without an entry point, GLSL ES compute) fail with a clear message.
fn assert_every_export_is_valid(t: &Texture) {
    for binding in [Binding::Baked, Binding::Bound] {
        for entry in [
            Entry::Fragment,
            Entry::Solid,
            Entry::Compute,
            Entry::Function,
        ] {
            validate(&wgsl(t, binding, entry).expect("layout")).expect("WGSL module validates");
            for lang in LANGS {
                let impossible = matches!(
                    (lang, entry),
                    (Lang::Glsl | Lang::GlslEs | Lang::Spv, Entry::Function)
                        | (Lang::GlslEs, Entry::Compute)
                );
                match export(t, lang, entry, binding) {
                    Ok(code) => {
                        assert!(!impossible, "{lang:?} {entry:?} should be refused");
                        assert!(
                            code.len() > 1000,
                            "{lang:?} {entry:?}: {} bytes",
                            code.len()
                        );
                    }
                    Err(e) => assert!(impossible, "{lang:?} {entry:?} {binding:?}: {e}"),
                }
            }
        }
    }
}

#[test]
fn every_export_is_valid() {
    assert_every_export_is_valid(&rock());
}

/// The structure layer is in every export of a structured texture, with its detail texture and
/// sampler; a Gaussian texture's shader has neither. A tileable structured texture (its lattice
/// repeats) is refused with a message rather than rendered without the repeat.
#[test]
fn structured_exports_are_valid() {
    let t = structured();
    assert_every_export_is_valid(&t);
    let code = wgsl(&t, Binding::Bound, Entry::Fragment).expect("wgsl");
    assert!(
        code.contains("var detail: texture_2d<f32>") && code.contains("textureSampleLevel"),
        "the detail texture, read at the footprint's level"
    );
    let plain = wgsl(&t.without_structure(), Binding::Bound, Entry::Fragment).expect("wgsl");
    assert!(
        !plain.contains("var detail"),
        "a Gaussian shader binds no detail"
    );
    let e = wgsl(
        &t.tileable(256).expect("tileable"),
        Binding::Bound,
        Entry::Compute,
    )
    .expect_err("tileable");
    assert!(e.to_string().contains("tileable"), "{e}");
    let levels = t.shader_detail().expect("a layer");
    let (layer, _) = t.structure().expect("a layer");
    assert_eq!(levels.len() as u32, layer.placement().levels);
    assert_eq!(levels[0].size, layer.size());
    assert_eq!(
        levels[1].texels.len() as u32 * 4,
        layer.size()[0] * layer.size()[1],
        "level 1 is half the size"
    );
}

/// Whether `glslangValidator` runs here (Debian's glslang-tools); panics when it does not but
/// `PISTEX_REQUIRE_TOOLS` is set (CI).
pub(crate) fn have_glslang() -> bool {
    let have = std::process::Command::new("glslangValidator")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        assert!(
            std::env::var_os("PISTEX_REQUIRE_TOOLS").is_none(),
            "glslangValidator is required here but not installed"
        );
        crate::common::skipped("glslangValidator not installed (apt-get install glslang-tools)");
    }
    have
}

/// `glslangValidator` accepts `code`, written to `dir/name` (the extension names the stage).
pub(crate) fn assert_glslang(dir: &std::path::Path, name: &str, code: &[u8]) {
    let path = dir.join(name);
    std::fs::write(&path, code).expect("write");
    let out = std::process::Command::new("glslangValidator")
        .arg(&path)
        .output()
        .expect("run glslangValidator");
    assert!(
        out.status.success(),
        "glslangValidator rejects {name}: {}",
        String::from_utf8_lossy(&out.stdout)
    );
}

/// The exported WGSL (of a Gaussian and a structured texture) is WGSL naga reads back, and the
/// GLSL passes glslangValidator where it is installed (Debian's glslang-tools; CI installs it and sets `PISTEX_REQUIRE_TOOLS=1`).
#[test]
fn exports_pass_external_validators() {
    let t = rock();
    let structured = structured();
    for t in [&t, &structured] {
        let text = export(t, Lang::Wgsl, Entry::Fragment, Binding::Baked).expect("wgsl");
        validate(std::str::from_utf8(&text).expect("utf-8")).expect("exported WGSL reparses");
    }
    if !have_glslang() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    for (lang, entry, ext) in [
        (Lang::Glsl, Entry::Fragment, "frag"),
        (Lang::Glsl, Entry::Compute, "comp"),
        (Lang::GlslEs, Entry::Fragment, "frag"),
        (Lang::GlslEs, Entry::Solid, "frag"),
        (Lang::Glsl, Entry::Solid, "frag"),
    ] {
        for binding in [Binding::Baked, Binding::Bound] {
            for (k, t) in [&t, &structured].into_iter().enumerate() {
                let code = export(t, lang, entry, binding).expect("export");
                assert_glslang(
                    dir.path(),
                    &format!("{lang:?}-{entry:?}-{binding:?}-{k}.{ext}"),
                    &code,
                );
            }
        }
    }
}

#[test]
fn shader_words_hold_the_model() {
    let t = rock();
    let w = t.shader_words();
    assert_eq!(w.len(), pistex::MODEL_WORDS, "layout size");
    assert_eq!(&w[0..4], &[3, 9, 128, 64], "channels, bands, tile edges");
    assert_eq!(w[4], 1, "blend tiling");
}

/// The GPU renderer `made`, or `None` (the test skips) where no adapter exists; a failure when
/// `PISTEX_REQUIRE_GPU` is set (CI).
#[cfg(feature = "gpu")]
pub(crate) fn gpu_or_skip<T>(made: pistex::Result<T>) -> Option<T> {
    match made {
        Ok(g) => Some(g),
        Err(e) => {
            assert!(
                std::env::var_os("PISTEX_REQUIRE_GPU").is_none(),
                "PISTEX_REQUIRE_GPU is set but: {e}"
            );
            crate::common::skipped(&format!("no GPU: {e}"));
            None
        }
    }
}

/// wgpu on the machine's adapter (llvmpipe in CI) against the CPU raster path: 256², a colour model
/// with histogram matching, directional (both tilings) and isotropic, 2D and a solid slice.
#[cfg(feature = "gpu")]
#[test]
fn gpu_render_matches_cpu() {
    let blend = crate::common::gaussian_texture("bark_fissured_ufoai");
    let periodic = Texture::from_model(Model {
        tiling: Tiling::Periodic,
        ..blend.model().clone()
    })
    .expect("model");
    // The default analysis of fissured bark gives a directional model (a tile per band); this one
    // has the single tile of an isotropic model.
    let isotropic = crate::common::texture_with(
        "bark_fissured_ufoai",
        &pistex::AnalysisParams::default()
            .with_harmonics(0)
            .with_structure(pistex::StructureMode::Off),
    );
    assert!(blend.is_anisotropic() && !isotropic.is_anisotropic());
    for t in [&blend, &periodic, &isotropic] {
        let Some(gpu) = gpu_or_skip(pistex::gpu::GpuRenderer::new(t)) else {
            return;
        };
        eprintln!("adapter: {}", gpu.adapter());
        for frame in [
            Frame::new(256, 256),
            Frame::new(256, 256)
                .with_origin([-100.5, 37.25])
                .with_scale(0.5),
            Frame::new(256, 256).with_z(Some(11.3)),
            // Far from the origin: the shader's points relative to the frame's corner, whose
            // split per band the model carries (docs/METHOD.md §20).
            Frame::new(256, 256).with_origin([1.0e9 + 0.25, -3.0e9]),
            Frame::new(128, 128)
                .with_origin([1.0e12, 1.0e12])
                .with_z(Some(-4.0e12)),
        ] {
            let worst = max_abs_diff(
                &t.render(&frame).expect("cpu"),
                &gpu.render(&frame).expect("gpu"),
            );
            eprintln!(
                "{:?} {frame:?}: max |gpu − cpu| = {worst:e}",
                t.model().tiling
            );
            assert!(
                worst <= 2e-3,
                "GPU differs from CPU by {worst} on {frame:?}"
            );
        }
    }
}

/// How far the GPU's values and gradients lie from the CPU's: the largest value difference, the
/// largest gradient difference in units of the CPU gradient's RMS, and that RMS.
#[cfg(feature = "gpu")]
fn gradient_gap(cpu: &[pistex::Gradient], gpu: &[pistex::Gradient]) -> (f32, f64, f64) {
    let rms = (cpu
        .iter()
        .flat_map(|g| g.gradient.iter().flatten())
        .map(|&v| f64::from(v).powi(2))
        .sum::<f64>()
        / (cpu.len() * 6) as f64)
        .sqrt();
    let (mut value, mut slope) = (0.0f32, 0.0f64);
    for (a, b) in cpu.iter().zip(gpu) {
        for c in 0..3 {
            value = value.max((a.value[c] - b.value[c]).abs());
            for k in 0..2 {
                let d = f64::from((a.gradient[c][k] - b.gradient[c][k]).abs());
                slope = slope.max(d / rms);
            }
        }
    }
    (value, slope, rms)
}

/// The largest difference of two renders, per channel.
#[cfg(feature = "gpu")]
fn max_abs_diff(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |c| (x[c] - y[c]).abs()))
        .fold(0.0f32, f32::max)
}

/// A structured texture renders on the GPU as on the CPU (the detail a rgba16float texture read
/// by the hardware's filtering): at scale 1, zoomed in, zoomed out with anti-aliasing (the layer
/// at a coarser mip, faded), far from the origin, and on a grey photo. Its gradient too.
#[cfg(feature = "gpu")]
#[test]
fn gpu_render_of_structured_textures_matches_cpu() {
    let grey = crate::common::texture_with(
        "gravel_skimage",
        &pistex::AnalysisParams::default().with_structure(pistex::StructureMode::On),
    );
    for t in [&structured(), &grey] {
        let Some(gpu) = gpu_or_skip(pistex::gpu::GpuRenderer::new(t)) else {
            return;
        };
        for frame in [
            Frame::new(256, 256),
            Frame::new(256, 192)
                .with_origin([-700.25, 313.5])
                .with_scale(2.5),
            Frame::new(256, 256)
                .with_origin([40.0, -20.0])
                .with_scale(0.3),
            Frame::new(256, 256).with_origin([1.0e9 + 0.25, -3.0e9]),
        ] {
            let worst = max_abs_diff(
                &t.render(&frame).expect("cpu"),
                &gpu.render(&frame).expect("gpu"),
            );
            eprintln!("structured {frame:?}: max |gpu − cpu| = {worst:e}");
            assert!(
                worst <= 2e-3,
                "GPU differs from CPU by {worst} on {frame:?}"
            );
        }
        let frame = Frame::new(128, 96).with_origin([-300.25, 41.5]);
        let (_, slope, rms) = gradient_gap(
            &t.render_gradient(&frame).expect("cpu"),
            &gpu.render_gradient(&frame).expect("gpu"),
        );
        eprintln!("structured gradient: max |gpu − cpu| {slope:e} of its RMS {rms:.4}");
        assert!(slope <= 2e-2, "gradients differ by {slope} of their RMS");
    }
}

/// The shader's `eval_with_gradient` (the compute entry `render_gradient`) gives the CPU's
/// analytic gradient: blended and periodic, at scale 1 and zoomed out (anti-aliased).
#[cfg(feature = "gpu")]
#[test]
fn gpu_gradient_matches_cpu() {
    let blend = rock();
    let periodic = Texture::from_model(Model {
        tiling: Tiling::Periodic,
        ..blend.model().clone()
    })
    .expect("model");
    for t in [&blend, &periodic] {
        let Some(gpu) = gpu_or_skip(pistex::gpu::GpuRenderer::new(t)) else {
            return;
        };
        for frame in [
            Frame::new(128, 96).with_origin([-300.25, 41.5]),
            Frame::new(128, 96)
                .with_origin([17.0, -5.0])
                .with_scale(0.5),
            Frame::new(128, 96).with_origin([-4.0e12, 2.5e11]),
        ] {
            let (value, slope, rms) = gradient_gap(
                &t.render_gradient(&frame).expect("cpu"),
                &gpu.render_gradient(&frame).expect("gpu"),
            );
            eprintln!(
                "{:?} {frame:?}: max |gpu − cpu| value {value:e}, gradient {slope:e} of its RMS {rms:.4}",
                t.model().tiling
            );
            // Measured on llvmpipe: values equal, gradients within 9.4e-7 of their RMS. The bars
            // leave room for GPUs that round differently (the render's bar is 2e-3 too).
            assert!(value <= 2e-3, "values differ by {value}");
            assert!(slope <= 1e-2, "gradients differ by {slope} of their RMS");
        }
    }
}

/// The WGSL snippet of docs/SHADERS.md, after the function export, validates.
#[test]
fn doc_snippets_validate() {
    let doc = include_str!("../../../../docs/SHADERS.md");
    let start = doc.find("```wgsl\n").expect("wgsl snippet") + 8;
    let end = start + doc[start..].find("```").expect("snippet end");
    let t = rock();
    let functions = export(&t, Lang::Wgsl, Entry::Function, Binding::Baked).expect("export");
    let source = format!(
        "{}\n{}",
        std::str::from_utf8(&functions).expect("utf-8"),
        &doc[start..end]
    );
    validate(&source).expect("docs snippet validates");
}
