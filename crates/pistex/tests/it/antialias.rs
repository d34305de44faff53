//! Anti-aliasing by frequency clamping against a 16×16 supersampled, box-filtered reference.

use pistex::{Frame, Texture};

// Absolute bars on the RMS difference from the supersampled reference (8-bit levels), per scale:
// the measured value plus 10% (below). Taking (1 − f) for the removed variance instead of
// (1 − f²) gave 4.83 at 1/64, and no curve averaging more.
const BAR_1_2: f64 = 9.1;
const BAR_1_4: f64 = 8.5;
const BAR_1_8: f64 = 8.45;
const BAR_1_16: f64 = 6.3;
const BAR_1_32: f64 = 5.0;
const BAR_1_64: f64 = 4.05;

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
    for k in 1..=6 {
        let scale = 0.5f64.powi(k);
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
            "scale 1/{}: RMS vs reference {e_aa:.2} with AA, {e_plain:.2} without ({:.1}×)",
            1 << k,
            e_plain / e_aa
        );
        // Measured (8-bit levels, AA / plain): 1/2 8.28/12.76, 1/4 7.72/18.11, 1/8 7.68/25.73,
        // 1/16 5.72/28.89, 1/32 4.53/31.36, 1/64 3.68/32.50 (the same with the range clamps).
        let bar = [0.0, BAR_1_2, BAR_1_4, BAR_1_8, BAR_1_16, BAR_1_32, BAR_1_64][k as usize];
        assert!(
            e_aa <= bar,
            "scale 1/{}: AA RMS {e_aa:.2} above {bar}",
            1 << k
        );
        if k >= 3 {
            assert!(
                e_plain >= 3.0 * e_aa,
                "scale 1/{}: AA {e_aa:.2} is not 3× closer than {e_plain:.2}",
                1 << k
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
