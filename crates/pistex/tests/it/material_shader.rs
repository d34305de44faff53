//! Material shaders (docs/SHADERS.md "Materials"): every export of a material's shader validates,
//! and its compute entry on the machine's GPU adapter (llvmpipe in CI) gives the CPU's maps,
//! gradients and normals.

use crate::common::map_set;
use pistex::shader::{Binding, Entry, Lang, export_material, material_wgsl, validate};
use pistex::{AnalysisParams, Frame, Material};

/// `plaster_cube2`'s albedo, height and specular analysed together (band coherence on, the default).
fn plaster() -> Material {
    let maps = map_set("plaster_cube2", &["albedo", "height", "specular"]);
    pistex::analyze_maps(
        &maps,
        &AnalysisParams::default().with_structure(pistex::StructureMode::Off),
    )
    .expect("analysis")
}

/// Every language × entry × binding a material's shader can have is written by naga after
/// validation (the fragment entry with one colour target per map and one for the normal); the
/// solid entry and the impossible combinations are refused with a message. A single photo's model
/// as a material has the same shader.
#[test]
fn every_material_export_is_valid() {
    let photo =
        Material::from_model(crate::common::texture("sand_etr").model().clone()).expect("material");
    let plaster = plaster();
    assert!(plaster.model().band_coherence.is_some(), "coherence on");
    for m in [&plaster, &photo] {
        for binding in [Binding::Baked, Binding::Bound] {
            for entry in [Entry::Fragment, Entry::Compute, Entry::Function] {
                let source = material_wgsl(m, binding, entry).expect("material shader");
                validate(&source).expect("WGSL module validates");
                for lang in crate::shader::LANGS {
                    let impossible = matches!(
                        (lang, entry),
                        (Lang::Glsl | Lang::GlslEs | Lang::Spv, Entry::Function)
                            | (Lang::GlslEs, Entry::Compute)
                    );
                    match export_material(m, lang, entry, binding) {
                        Ok(_) => assert!(!impossible, "{lang:?} {entry:?} should be refused"),
                        Err(e) => assert!(impossible, "{lang:?} {entry:?} {binding:?}: {e}"),
                    }
                }
            }
            let e = export_material(m, Lang::Wgsl, Entry::Solid, binding).expect_err("no solid");
            assert!(e.to_string().contains("no solid entry"), "{e}");
        }
    }
    // One colour target per map, then the normal.
    let source = material_wgsl(&plaster, Binding::Baked, Entry::Fragment).expect("fragment");
    for (k, name) in ["map_albedo", "map_height", "map_specular", "normal"]
        .iter()
        .enumerate()
    {
        assert!(
            source.contains(&format!("@location({k}) {name}: vec4<f32>")),
            "target {k} is {name}"
        );
    }
}

/// The GLSL ES fragment (WebGL2) and the GLSL fragment and compute entries of a material pass
/// glslangValidator (required in CI).
#[test]
fn material_exports_pass_glslang() {
    if !crate::shader::have_glslang() {
        return;
    }
    let m = plaster();
    let dir = tempfile::tempdir().expect("tempdir");
    for (lang, entry, ext) in [
        (Lang::GlslEs, Entry::Fragment, "frag"),
        (Lang::Glsl, Entry::Fragment, "frag"),
        (Lang::Glsl, Entry::Compute, "comp"),
    ] {
        for binding in [Binding::Baked, Binding::Bound] {
            let code = export_material(&m, lang, entry, binding).expect("export");
            crate::shader::assert_glslang(
                dir.path(),
                &format!("{lang:?}-{entry:?}-{binding:?}.{ext}"),
                &code,
            );
        }
    }
}

/// The material's compute entry against the CPU: values against `Material::render` (at scale 1
/// and zoomed out, anti-aliased), gradients against `Material::eval_with_gradient`, normals
/// against `Material::render_normal_rows` at the default strength and convention; with band
/// coherence (plaster, the default analysis) and without (bark analysed with it off).
#[cfg(feature = "gpu")]
#[test]
fn gpu_material_matches_cpu() {
    let bark = {
        let maps = map_set("bark_nexuiz", &["albedo", "height"]);
        let mut model = pistex::analyze_maps(
            &maps,
            &AnalysisParams::default().with_structure(pistex::StructureMode::Off),
        )
        .expect("analysis")
        .model()
        .clone();
        model.band_coherence = None;
        Material::from_model(model).expect("material")
    };
    for m in [plaster(), bark] {
        if !assert_gpu_material_matches_cpu(&m) {
            return;
        }
    }
}

/// The material's compute entry against the CPU (see `gpu_material_matches_cpu`); false when no
/// GPU adapter exists (the test skips).
#[cfg(feature = "gpu")]
fn assert_gpu_material_matches_cpu(m: &Material) -> bool {
    let Some(gpu) = crate::shader::gpu_or_skip(pistex::gpu::GpuMaterial::new(m)) else {
        return false;
    };
    let n = m.outputs();
    let (strength, convention) = m.normal_defaults();
    for frame in [
        Frame::new(96, 64).with_origin([-300.25, 41.5]),
        Frame::new(96, 64).with_origin([17.0, -5.0]).with_scale(0.5),
    ] {
        let cpu = m.render(&frame).expect("cpu");
        let mut normals = vec![[0.0f32; 3]; 96 * 64];
        m.render_normal_rows(
            &frame,
            0,
            (&m.height_weights(), strength, convention),
            &mut normals,
        )
        .expect("normals");
        let g = gpu.render(&frame).expect("gpu");
        let value = cpu
            .iter()
            .zip(&g.values)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        let normal = normals
            .iter()
            .zip(&g.normals)
            .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
            .fold(0.0f32, f32::max);
        // Gradients where the CPU's point evaluation is the render's (scale 1, no filtering).
        let mut slope = 0.0f64;
        if frame.scale == 1.0 {
            let mut sq = 0.0f64;
            let mut d = 0.0f64;
            for y in 0..64 {
                for x in 0..96 {
                    let p = [
                        (frame.origin[0] + x as f64 + 0.5) as f32,
                        (frame.origin[1] + y as f64 + 0.5) as f32,
                    ];
                    let c = m.eval_with_gradient(p);
                    let gpu_px = &g.gradients[(y * 96 + x) * n..(y * 96 + x + 1) * n];
                    for (a, b) in c.gradient.iter().zip(gpu_px) {
                        for (u, v) in a.iter().zip(b) {
                            sq += f64::from(*u).powi(2);
                            d = d.max(f64::from((u - v).abs()));
                        }
                    }
                }
            }
            slope = d / (sq / (96.0 * 64.0 * 2.0 * n as f64)).sqrt();
        }
        eprintln!(
            "{} maps, coherence {}, {frame:?}: max |gpu − cpu| values {value:e}, normals {normal:e}, gradients {slope:e} of their RMS",
            m.maps().len(),
            m.model().band_coherence.is_some()
        );
        // The bars of the model's GPU tests (renders 2e-3, gradients 1e-2 of their RMS).
        assert!(value <= 2e-3, "values differ by {value}");
        assert!(normal <= 2e-3, "normals differ by {normal}");
        assert!(slope <= 1e-2, "gradients differ by {slope} of their RMS");
    }
    true
}

/// A structured material (bark's albedo and height, one layer for both) on the GPU: every export
/// validates and glslangValidator takes its GLSL, and the compute entry gives the CPU's values,
/// gradients and normals (the detail as a 2D array texture, one layer per group).
#[test]
fn structured_material_shaders_match_the_cpu() {
    let maps = map_set("bark_nexuiz", &["albedo", "height"]);
    let m = pistex::analyze_maps(
        &maps,
        &AnalysisParams::default().with_structure(pistex::StructureMode::On),
    )
    .expect("analysis");
    assert!(m.has_structure(), "on adds the layer");
    let source = material_wgsl(&m, Binding::Bound, Entry::Compute).expect("shader");
    assert!(
        source.contains("var material_detail: texture_2d_array<f32>"),
        "the groups' detail"
    );
    for binding in [Binding::Baked, Binding::Bound] {
        for entry in [Entry::Fragment, Entry::Compute, Entry::Function] {
            validate(&material_wgsl(&m, binding, entry).expect("shader")).expect("validates");
        }
        for lang in crate::shader::LANGS {
            export_material(&m, lang, Entry::Fragment, binding)
                .or_else(|_| export_material(&m, lang, Entry::Compute, binding))
                .unwrap_or_else(|e| panic!("{lang:?}: {e}"));
        }
    }
    if crate::shader::have_glslang() {
        let dir = tempfile::tempdir().expect("tempdir");
        for (lang, entry, ext) in [
            (Lang::GlslEs, Entry::Fragment, "frag"),
            (Lang::Glsl, Entry::Compute, "comp"),
        ] {
            let code = export_material(&m, lang, entry, Binding::Bound).expect("export");
            crate::shader::assert_glslang(dir.path(), &format!("{lang:?}.{ext}"), &code);
        }
    }
    let layers = m.shader_detail().expect("a layer");
    assert_eq!(
        layers.len(),
        m.model().channels.len().div_ceil(3),
        "one per group"
    );
    #[cfg(feature = "gpu")]
    assert_gpu_material_matches_cpu(&m);
}
