//! Anti-aliasing by frequency clamping against a 16×16 supersampled, box-filtered reference.

use pistex::{Frame, Texture};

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
        // Measured (8-bit levels, AA / plain): 1/2 8.28/12.77, 1/4 7.72/18.11, 1/8 7.68/25.73,
        // 1/16 5.72/28.89, 1/32 4.53/31.36, 1/64 3.68/32.50.
        if k >= 3 {
            assert!(
                e_plain >= 3.0 * e_aa,
                "scale 1/{}: AA {e_aa:.2} is not 3× closer than {e_plain:.2}",
                1 << k
            );
        }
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
