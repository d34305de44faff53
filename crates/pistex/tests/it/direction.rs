//! The angular spectrum and dominant direction of `compare` on real photos: a constructive case
//! with a known answer (an isotropic photo stretched along one axis and rotated) and the directional
//! photos of `testdata/`.

use pistex::measure::{angular_spectrum, direction_difference_deg};

use crate::common::photo;

/// A `size²` crop of the photo `name` stretched `stretch`× along the direction `deg` (degrees from
/// `+x` towards `+y`, y down) about its centre: bilinear resampling, nothing outside the photo.
fn stretched(name: &str, size: u32, stretch: f64, deg: f64) -> Vec<[f32; 3]> {
    let ex = photo(name);
    let (w, h) = (ex.width() as usize, ex.height() as usize);
    let px = ex.pixels();
    let (s, c) = deg.to_radians().sin_cos();
    let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
    let half = f64::from(size) / 2.0;
    (0..size * size)
        .map(|i| {
            let (x, y) = (
                f64::from(i % size) + 0.5 - half,
                f64::from(i / size) + 0.5 - half,
            );
            // Coordinates along and across the stretch direction; along is shrunk in the source.
            let along = (x * c + y * s) / stretch;
            let across = -x * s + y * c;
            let (sx, sy) = (
                cx + along * c - across * s - 0.5,
                cy + along * s + across * c - 0.5,
            );
            assert!(
                sx >= 0.0 && sy >= 0.0 && sx < (w - 1) as f64 && sy < (h - 1) as f64,
                "the crop stays inside the photo"
            );
            let (x0, y0) = (sx.floor() as usize, sy.floor() as usize);
            let (fx, fy) = ((sx - x0 as f64) as f32, (sy - y0 as f64) as f32);
            let at = |x: usize, y: usize| px[y * w + x];
            let mut out = [0.0f32; 3];
            for (k, o) in out.iter_mut().enumerate() {
                let top = at(x0, y0)[k] * (1.0 - fx) + at(x0 + 1, y0)[k] * fx;
                let bottom = at(x0, y0 + 1)[k] * (1.0 - fx) + at(x0 + 1, y0 + 1)[k] * fx;
                *o = top * (1.0 - fy) + bottom * fy;
            }
            out
        })
        .collect()
}

#[test]
fn a_stretched_and_rotated_photo_reads_its_direction() {
    // Gravel (isotropic, directionality 0.08 whole) stretched 3× along 30° and 120°: streaks along
    // them. Measured 29.49° (directionality 0.76) and 118.37° (0.69); unstretched crop 0.10.
    let size = 256;
    for deg in [30.0, 120.0] {
        let img = stretched("gravel_skimage", size, 3.0, deg);
        let a = angular_spectrum(&img, size, size).expect("size");
        let d = direction_difference_deg(a.direction_deg, deg);
        eprintln!(
            "gravel stretched 3× along {deg}°: direction {:.2}°, directionality {:.3}",
            a.direction_deg, a.directionality
        );
        assert!(d <= 3.0, "direction {:.1}° for {deg}°", a.direction_deg);
        assert!(
            a.directionality > 0.3,
            "directionality {}",
            a.directionality
        );
    }
    // The same crop unstretched has no strong direction.
    let img = stretched("gravel_skimage", size, 1.0, 30.0);
    let a = angular_spectrum(&img, size, size).expect("size");
    eprintln!("gravel unstretched: directionality {:.3}", a.directionality);
    assert!(
        a.directionality < 0.15,
        "directionality {}",
        a.directionality
    );
}

#[test]
fn directional_photos_read_the_direction_of_their_grain() {
    // SOURCES.md: wood grain and bark fissures vertical, sand ripples horizontal. Measured 93.0°
    // (0.65), 89.1° (0.62), 2.5° (0.37).
    for (name, deg) in [
        ("wood_grain_straight_ufoai", 90.0),
        ("bark_fissured_ufoai", 90.0),
        ("sand_ripples_wide_ufoai", 0.0),
    ] {
        let ex = photo(name);
        let a = angular_spectrum(ex.pixels(), ex.width(), ex.height()).expect("size");
        eprintln!(
            "{name}: direction {:.1}°, directionality {:.2}",
            a.direction_deg, a.directionality
        );
        assert!(
            direction_difference_deg(a.direction_deg, deg) <= 5.0,
            "{name}: {:.1}° against {deg}°",
            a.direction_deg
        );
        assert!(a.directionality > 0.3, "{name}: {}", a.directionality);
    }
}
