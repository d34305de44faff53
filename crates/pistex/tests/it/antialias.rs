//! Anti-aliasing by frequency clamping against a 16×16 supersampled, box-filtered reference.

use pistex::{Frame, Texture};

// Absolute bars on the RMS difference from the supersampled reference (8-bit levels), per zoom-out
// factor: the measured value plus 10%. Measured (isotropic noise, 64² renders of rock at origin
// (−37, 91); RMS with AA / without): 1/2 7.39/12.75, 1/4 7.38/21.75, 1/8 6.75/26.70, 1/16
// 5.26/30.11, 1/32 4.66/31.68, 1/64 3.47/33.01, 1/3 4.56/18.34, 1/6 4.44/25.11, 1/12 3.67/28.34,
// 1/24 3.03/31.17. With no curve averaging: 6.14, 5.80, 5.02 at 1/16, 1/32, 1/64, above those
// bars. The factors 3, 6, 12 and 24 leave one band half faded; the amount of variance that removes
// is checked exactly by the unit test `removed_variance_is_that_of_the_faded_amplitudes`.
const BARS: [(u32, f64); 10] = [
    (2, 8.13),
    (4, 8.12),
    (8, 7.43),
    (16, 5.79),
    (32, 5.13),
    (64, 3.82),
    (3, 5.02),
    (6, 4.88),
    (12, 4.04),
    (24, 3.33),
];

fn rock() -> Texture {
    crate::common::texture("rock_nexuiz")
}

/// RMS difference in 8-bit levels.
fn rms(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .flat_map(|(p, q)| (0..3).map(move |c| f64::from(p[c] - q[c]).powi(2)))
        .sum();
    (s / (3 * a.len()) as f64).sqrt() * 255.0
}

/// The 16×16 box-filtered average of a render at 16× the scale, without anti-aliasing.
fn reference(t: &Texture, frame: &Frame) -> Vec<[f32; 3]> {
    const SS: u32 = 16;
    let fine = Frame::new(frame.width * SS, frame.height * SS)
        .with_origin(frame.origin)
        .with_scale(frame.scale * f64::from(SS))
        .with_antialias(false);
    let px = t.render(&fine).expect("reference");
    let (w, fw) = (frame.width as usize, fine.width as usize);
    let n = (SS * SS) as f32;
    (0..frame.height as usize * w)
        .map(|k| {
            let (i, j) = (k % w, k / w);
            let mut acc = [0.0f32; 3];
            for dy in 0..SS as usize {
                for dx in 0..SS as usize {
                    let p = px[(j * SS as usize + dy) * fw + i * SS as usize + dx];
                    for c in 0..3 {
                        acc[c] += p[c] / n;
                    }
                }
            }
            acc
        })
        .collect()
}

#[test]
fn zoomed_out_renders_do_not_alias() {
    let t = rock();
    for (k, bar) in BARS {
        let scale = 1.0 / f64::from(k);
        let frame = Frame::new(64, 64)
            .with_origin([-37.0, 91.0])
            .with_scale(scale);
        let reference = reference(&t, &frame);
        let aa = t.render(&frame).expect("aa");
        let plain = t
            .render(&frame.clone().with_antialias(false))
            .expect("plain");
        let (e_aa, e_plain) = (rms(&aa, &reference), rms(&plain, &reference));
        eprintln!(
            "scale 1/{k}: RMS vs reference {e_aa:.2} with AA, {e_plain:.2} without ({:.1}×)",
            e_plain / e_aa
        );
        assert!(e_aa <= bar, "scale 1/{k}: AA RMS {e_aa:.2} above {bar}");
        if k >= 8 {
            assert!(
                e_plain >= 3.0 * e_aa,
                "scale 1/{k}: AA {e_aa:.2} is not 3× closer than {e_plain:.2}"
            );
        }
    }
}

/// `band_fade` by its definition: whole up to a footprint of one coefficient of the band (`2^i`
/// px), linear to nothing at two.
#[test]
fn band_fade_is_one_then_linear_then_zero() {
    for (i, footprint, want) in [
        (0u32, 0.0f32, 1.0f32),
        (0, 1.0, 1.0),
        (0, 1.5, 0.5),
        (0, 2.0, 0.0),
        (1, 2.0, 1.0),
        (1, 3.0, 0.5),
        (1, 3.5, 0.25),
        (3, 12.0, 0.5),
        (3, 16.0, 0.0),
        (5, 1000.0, 0.0),
    ] {
        let got = pistex::band_fade(i, footprint);
        assert!(
            (got - want).abs() < 1e-6,
            "band {i} at {footprint}: {got} vs {want}"
        );
    }
}

/// A shader that fades bands per pixel (`eval_filtered`) with the curves of `filtered_curves`
/// renders what the CPU renders with `filtered`: the editor's live view relies on it.
#[test]
fn per_pixel_fading_with_filtered_curves_matches_filtered() {
    let t = rock();
    for footprint in [1.5f32, 4.0, 11.0, 64.0] {
        let whole = t.filtered(footprint);
        let curves = t.filtered_curves(footprint);
        let mut worst = 0.0f32;
        for k in 0..500 {
            let p = [k as f32 * 7.31 - 900.0, k as f32 * -3.17 + 55.5];
            let a = whole.eval(p);
            let b = curves.eval_filtered(p, footprint);
            for c in 0..3 {
                worst = worst.max((a[c] - b[c]).abs());
            }
        }
        // Float rounding only; without the smoothed curves the difference is 3e-3 at footprint 1.5.
        assert!(
            worst < 1e-5,
            "footprint {footprint}: max difference {worst}"
        );
    }
}

/// Gravel and pebbles with the structure layer and without it (their Gaussian model).
fn structured_pairs() -> impl Iterator<Item = (&'static str, Texture, Texture)> {
    let on = pistex::AnalysisParams::default().with_structure(pistex::StructureMode::On);
    ["gravel_skimage", "pebbles_sweethome3d"]
        .into_iter()
        .map(move |name| {
            let structured = crate::common::texture_with(name, &on);
            let gaussian = structured.without_structure();
            (name, structured, gaussian)
        })
}

/// A structured texture's anti-aliased zoom-out (the layer's mips and fade, docs/METHOD.md §21.5)
/// is as close to the supersampled reference as the Gaussian model's of the same photo: gravel
/// and pebbles, 1/2 to 1/64. Point samples (no AA) alias far more.
#[test]
fn structured_zoom_outs_alias_no_more_than_gaussian_ones() {
    for (name, structured, gaussian) in structured_pairs() {
        let (mut sum_s, mut sum_g) = (0.0, 0.0);
        for k in [2u32, 3, 4, 8, 16, 32, 64] {
            let frame = Frame::new(64, 64)
                .with_origin([-37.0, 91.0])
                .with_scale(1.0 / f64::from(k));
            let e = |t: &Texture| rms(&t.render(&frame).expect("aa"), &reference(t, &frame));
            let (es, eg) = (e(&structured), e(&gaussian));
            let plain = rms(
                &structured
                    .render(&frame.clone().with_antialias(false))
                    .expect("plain"),
                &reference(&structured, &frame),
            );
            eprintln!(
                "{name} 1/{k}: RMS vs reference, structured {es:.2}, Gaussian {eg:.2}, structured without AA {plain:.2}"
            );
            // Measured (structured / Gaussian): gravel 2.57/5.46, 3.10/4.50, 4.02/7.78, 5.63/9.68,
            // 5.34/8.49, 4.46/5.97, 3.09/3.85; pebbles 4.39/10.81, 6.17/7.70, 8.66/13.63,
            // 7.59/12.34, 5.81/6.68, 3.28/3.39, 2.15/2.75 at 1/2 … 1/64.
            assert!(es <= 1.1 * eg, "{name} 1/{k}: {es:.2} vs {eg:.2}");
            if k >= 8 {
                assert!(
                    plain >= 2.0 * es,
                    "{name} 1/{k}: AA {es:.2}, plain {plain:.2}"
                );
            }
            sum_s += es;
            sum_g += eg;
        }
        eprintln!(
            "{name}: mean RMS structured {:.2}, Gaussian {:.2}",
            sum_s / 7.0,
            sum_g / 7.0
        );
        assert!(sum_s <= sum_g, "{name}: mean {sum_s:.2} vs {sum_g:.2}");
    }
}

/// Zoomed out, a structured texture does not shimmer more than its Gaussian model: moving the
/// view by half a pixel changes an anti-aliased render about as much as it changes the
/// supersampled reference (gravel and pebbles at 1/4, 1/8, 1/16).
#[test]
fn structured_zoom_outs_do_not_shimmer() {
    for (name, structured, gaussian) in structured_pairs() {
        for k in [4u32, 8, 16] {
            let scale = 1.0 / f64::from(k);
            let at = |x: f64| Frame::new(64, 64).with_origin([x, 91.0]).with_scale(scale);
            let (a, b) = (at(-37.0), at(-37.0 + 0.5 / scale));
            // Frame-to-frame change of the render, over that of the reference.
            let shimmer = |t: &Texture| {
                let change = rms(&t.render(&a).expect("a"), &t.render(&b).expect("b"));
                let truth = rms(&reference(t, &a), &reference(t, &b));
                change / truth
            };
            let (s, g) = (shimmer(&structured), shimmer(&gaussian));
            let plain = {
                let (pa, pb) = (
                    a.clone().with_antialias(false),
                    b.clone().with_antialias(false),
                );
                rms(
                    &structured.render(&pa).expect("a"),
                    &structured.render(&pb).expect("b"),
                ) / rms(&reference(&structured, &a), &reference(&structured, &b))
            };
            eprintln!(
                "{name} 1/{k}: half-pixel change over the reference's, structured {s:.2}, Gaussian {g:.2}, structured without AA {plain:.2}"
            );
            // Measured (structured / Gaussian / structured without AA): gravel 0.93/1.19/1.61,
            // 0.89/1.10/2.32, 0.87/0.89/3.73; pebbles 1.01/1.11/1.92, 0.92/0.77/3.48,
            // 0.96/0.58/6.82 at 1/4, 1/8, 1/16: about the reference's own change.
            assert!(s <= 1.15 * g.max(1.0), "{name} 1/{k}: {s:.2} vs {g:.2}");
            assert!(
                plain >= 1.4 * s,
                "{name} 1/{k}: without AA {plain:.2}, with {s:.2}"
            );
        }
    }
}
