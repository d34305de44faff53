//! The solid texture: slices against the 2D texture and the photo, at any depth.

use pistex::measure::{band_energies_db, compare};
use pistex::{AnalysisParams, Frame, Texture};

// The solid texture is the Gaussian model's (a structure layer is 2D, docs/METHOD.md §21.5): the
// tests compare slices with the 2D texture of that model.
use crate::common::{gaussian_texture as texture, photo as load};

/// Luminance band energies (dB) of a `size²` render of `t` at depth `z` (2D for `None`), at
/// `origin`.
fn energies(t: &Texture, size: u32, z: Option<f64>, origin: [f64; 2]) -> Vec<f64> {
    let frame = Frame::new(size, size).with_z(z).with_origin(origin);
    let px = t.render(&frame).expect("render");
    band_energies_db(&px, size, size).expect("size")
}

#[test]
fn slice_band_powers_do_not_depend_on_the_depth() {
    // A slice samples each 3D band at one depth phase; without phase gains band 0's variance is
    // 1.15× at phase 0 and 0.85× at phase 0.5. Nearby depths hold nearly the same coarse bands and
    // many-bin fine bands, so their band powers must agree. Measured (rock, sand; 512², z = 10 +
    // {0, 0.25, 0.5, 0.75}): spreads of bands 0–3 of 0.02–0.17 dB (largest: sand band 2, whose
    // slice mixes the depth phases of ~80 blending corners); before phase gains and the corners'
    // depth phases, up to 0.63 dB (rock band 0). The mixing needs corners: at 384² rock's band 2
    // spread over 0.29 dB.
    for name in ["rock_nexuiz", "sand_etr"] {
        let t = texture(name);
        let e: Vec<Vec<f64>> = [10.0, 10.25, 10.5, 10.75]
            .iter()
            .map(|&z| energies(&t, 512, Some(z), [0.0, 0.0]))
            .collect();
        // Bands 0–3: the coarser ones hold too few blending corners in a slice this size to mix
        // their depth phases (docs/QUALITY.md has bands 0–5 at 2048²).
        for band in 0..4 {
            let (lo, hi) = e
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v[band]), hi.max(v[band]))
                });
            eprintln!("{name} band {band}: depth spread {:.3} dB", hi - lo);
            assert!(
                hi - lo <= 0.2,
                "{name} band {band}: slices spread over {:.2} dB ({lo:.2}..{hi:.2})",
                hi - lo
            );
        }
    }
}

#[test]
fn slices_have_the_band_powers_of_the_2d_texture() {
    // Averaged over 8 independent slices and 8 regions of the 2D texture (512² each) so that the
    // realisations' own spread stays below the bar: bands 0–3. Measured (isotropic bands): rock
    // +0.08, +0.06, +0.07, −0.02 dB; gravel −0.06, −0.11, +0.06, −0.21 (with 4 of each, gravel's
    // band 3 read −0.38: the spread of 4 realisations). Not asphalt: its spectrum peaks (a grain
    // size), and no slice of an isotropic 3D texture can peak as steeply (docs/METHOD.md §10.4).
    for name in ["rock_nexuiz", "gravel_skimage"] {
        let t = texture(name);
        let mean = |runs: Vec<Vec<f64>>| -> Vec<f64> {
            (0..runs[0].len())
                .map(|b| {
                    let p: f64 = runs.iter().map(|r| 10f64.powf(r[b] / 10.0)).sum();
                    10.0 * (p / runs.len() as f64).log10()
                })
                .collect()
        };
        let flat = mean(
            (0..8)
                .map(|k| energies(&t, 512, None, [5000.0 * f64::from(k), 0.0]))
                .collect(),
        );
        let slices = mean(
            (0..8)
                .map(|k| energies(&t, 512, Some(700.0 * f64::from(k) + 3.3), [0.0, 0.0]))
                .collect(),
        );
        for band in 0..4 {
            let d = slices[band] - flat[band];
            eprintln!("{name} band {band}: slice − 2D {d:+.3} dB");
            assert!(
                d.abs() <= 0.3,
                "{name} band {band}: slice {:.2} dB against 2D {:.2} dB",
                slices[band],
                flat[band]
            );
        }
    }
}

#[test]
fn slice_matches_the_photo_as_well_as_the_2d_texture() {
    // Four slices against four regions of the 2D texture (1024² each), both compared with the
    // photo and averaged: one slice's coarse bands hold a handful of coefficients, and its W1
    // moves with their realisation (rock, one slice at each of five depths: 0.66–2.24; 2D regions
    // 0.52–0.76).
    for name in ["rock_nexuiz", "gravel_skimage"] {
        let ex = load(name);
        let t = pistex::analyze_with(&ex, &AnalysisParams::default()).expect("analysis");
        let size = [1024, 1024];
        let psize = [ex.width(), ex.height()];
        let mut flat = Vec::new();
        let mut slices = Vec::new();
        for k in 0..4 {
            let f = Frame::new(size[0], size[1]);
            let a = t
                .render(&f.clone().with_origin([3000.0 * f64::from(k), 0.0]))
                .expect("2d");
            let b = t
                .render(&f.with_z(Some(40.5 + 977.0 * f64::from(k))))
                .expect("slice");
            flat.push(compare(ex.pixels(), psize, &a, size).expect("valid input"));
            slices.push(compare(ex.pixels(), psize, &b, size).expect("valid input"));
        }
        // Bands 0–5: the coarser ones hold a handful of bins in a photo-sized crop.
        let fine = |c: &[pistex::measure::Comparison]| {
            let n = c.len() as f64;
            c.iter()
                .map(|c| c.band_error_db.iter().take(6).map(|e| e.abs()).sum::<f64>() / 6.0)
                .sum::<f64>()
                / n
        };
        let w1 = |c: &[pistex::measure::Comparison]| {
            c.iter().map(|c| c.mean_wasserstein).sum::<f64>() / c.len() as f64
        };
        let (fa, fb) = (fine(&flat), fine(&slices));
        let (wa, wb) = (w1(&flat), w1(&slices));
        eprintln!("{name}: band error 2D {fa:.2} slice {fb:.2} dB; W1 2D {wa:.2} slice {wb:.2}");
        // Measured (mean over the four, 2D / slice): rock 0.27 / 0.40 dB, W1 0.64 / 1.33;
        // gravel 0.25 / 0.31 dB, W1 0.39 / 0.77. (Cook–DeRose bands, rock: W1 0.46 / 0.78.)
        assert!(
            fb <= fa + 0.2 && fb <= 0.6,
            "{name}: slice band error {fb:.2} dB against 2D {fa:.2} dB (bands 0–5)"
        );
        assert!(
            wb <= 2.0 * wa + 0.2 && wb <= 1.6,
            "{name}: slice W1 {wb:.2} against 2D {wa:.2}"
        );
    }
}

#[test]
fn blended_slices_do_not_repeat() {
    // A 64³ tile repeats band 0 every 64 px: a 1024² slice of periodic 3D bands shows it (the
    // periodicity statistic near 1); blended 3D bands must not.
    let t = texture("rock_nexuiz");
    let px = t
        .render(&Frame::new(1024, 1024).with_z(Some(12.3)))
        .expect("slice");
    let p = pistex::measure::periodicity(&px, 1024, 1024).expect("size");
    eprintln!("blended slice periodicity {p:.3}");
    // Measured 0.012 (the shipped photos themselves: 0.03–0.16; periodic 3D bands: near 1).
    assert!(p < 0.1, "slice periodicity {p}");
}

#[test]
fn refitted_slices_come_close_to_the_best_isotropic_slice() {
    // The refit's octave powers of a 1024² slice, predicted by the slices' leakage matrix (which
    // predicts rendered slices to within their realisation noise: walnut's band 6 −1.87 predicted,
    // −2.11 rendered with the earlier refit), against the best slice any isotropic solid can give
    // for the 2D texture's octaves (docs/METHOD.md §10.4), bands 0–6, first channel. Measured
    // (mean |dB| / largest): asphalt 0.14 / 0.51, grass 0.24 / 0.59, walnut 0.09 / 0.33, rock
    // 0.00 / 0.00; the earlier refit (fitted on a 2^(b+1)-pixel render with a stronger ridge) put
    // walnut's band 6 at −1.87, asphalt's at −1.29 and grass's band 5 at −3.49.
    use pistex::measure::{PlaneNoise, SliceNoise, best_slice_powers, leakage_matrix};
    use pistex::noise::{Dims, Tile};
    for name in [
        "asphalt_nexuiz",
        "grass_skimage",
        "walnut_gimp",
        "rock_nexuiz",
    ] {
        let m = texture(name).with_weights_3d();
        let s2 = Tile::shared(m.seed, m.tile_size, Dims::Two, m.noise)
            .expect("tile")
            .variance();
        let s3 = Tile::shared(m.seed, m.tile_size_3d, Dims::Three, m.noise)
            .expect("tile")
            .variance();
        let solid = m.solid.expect("analysis writes solid options");
        let l2 = leakage_matrix(
            1024,
            1024,
            10,
            PlaneNoise {
                tile_size: m.tile_size,
                tiling: m.tiling,
                kind: m.noise,
            },
            pistex::Window::Hann,
        )
        .expect("leakage");
        let l3 = pistex::measure::slice_leakage_matrix(
            1024,
            10,
            SliceNoise {
                tile_size_3d: m.tile_size_3d,
                phase_gain: solid.phase_gain,
                tiling: solid.tiling,
                kind: m.noise,
            },
            pistex::Window::Hann,
        )
        .expect("leakage");
        let ch = &m.channels[0];
        let w3 = ch.weights_3d.as_ref().expect("written");
        let power = |l: &[Vec<f64>], w: &[f32], s: f64, j: usize| -> f64 {
            w.iter()
                .take(10)
                .enumerate()
                .map(|(i, &w)| l[j][i] * f64::from(w).powi(2) * s)
                .sum()
        };
        let flat: Vec<f64> = (0..7).map(|j| power(&l2, &ch.weights, s2, j)).collect();
        let best = best_slice_powers(&flat).expect("bands");
        let d: Vec<f64> = (0..7)
            .map(|j| 10.0 * (power(&l3, w3, s3, j) / best[j]).log10())
            .collect();
        let mean = d.iter().map(|v| v.abs()).sum::<f64>() / 7.0;
        let max = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        eprintln!("{name}: slice − best {d:+.2?} dB, mean {mean:.2}, largest {max:.2}");
        assert!(
            mean <= 0.3 && max <= 1.0,
            "{name}: slices {d:+.2?} dB off the best isotropic slice"
        );
    }
}

/// Mean band powers (linear) of `runs` (each a list of dB values).
fn mean_power(runs: &[Vec<f64>]) -> Vec<f64> {
    (0..runs[0].len())
        .map(|b| runs.iter().map(|r| 10f64.powf(r[b] / 10.0)).sum::<f64>() / runs.len() as f64)
        .collect()
}

/// Bands 0–6 of the 2D texture (`regions` regions far apart), of slices (`regions` depths far
/// apart) and of the best isotropic slice of the 2D powers (docs/METHOD.md §10.4), all `size²`:
/// returns (best − 2D, slices − best) in dB per band.
fn slices_against_best(t: &Texture, size: u32, regions: u32) -> (Vec<f64>, Vec<f64>) {
    let flat: Vec<Vec<f64>> = (0..regions)
        .map(|k| energies(t, size, None, [7000.0 * f64::from(k) + 1234.5, -3000.0]))
        .collect();
    let slices: Vec<Vec<f64>> = (0..regions)
        .map(|k| energies(t, size, Some(811.0 * f64::from(k) + 17.3), [0.0, 0.0]))
        .collect();
    let (flat, slices) = (mean_power(&flat), mean_power(&slices));
    let best = pistex::measure::best_slice_powers(&flat[..7]).expect("bands");
    let db = |a: f64, b: f64| 10.0 * (a / b).log10();
    (
        (0..7).map(|b| db(best[b], flat[b])).collect(),
        (0..7).map(|b| db(slices[b], best[b])).collect(),
    )
}

/// The measurement behind docs/QUALITY.md's table of slices against the best isotropic slice (run
/// with `--ignored --nocapture`): every photo of `testdata/`, 1024² float renders, four slices and four
/// regions of the 2D texture, bands 0–6.
#[test]
#[ignore = "a measurement (minutes), not a check"]
fn measure_slices_against_the_best_slice() {
    for name in crate::common::PHOTOS
        .into_iter()
        .chain(crate::common::DIRECTIONAL_PHOTOS)
    {
        let (best, ours) = slices_against_best(&texture(name), 1024, 4);
        let f = |v: &[f64]| {
            v.iter()
                .map(|d| format!("{d:+.2}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let mean = |v: &[f64]| v.iter().map(|d| d.abs()).sum::<f64>() / v.len() as f64;
        let max = |v: &[f64]| v.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        println!(
            "| {name} | {} | {:.2} | {} | {:.2} | {:.2} |",
            f(&best),
            mean(&best),
            f(&ours),
            mean(&ours),
            max(&ours)
        );
    }
}

/// The measurement behind docs/QUALITY.md's solid-texture table (run with `--ignored --nocapture`):
/// for every shipped photo, luminance band powers (dB) of 2048² float renders, the 2D texture
/// against slices at z = 10, 10.25, 10.5, 10.75: the slices' mean difference from 2D per band, and
/// their spread over the four depths.
#[test]
#[ignore = "a measurement (minutes), not a check"]
fn measure_slices_of_every_photo() {
    let size = 2048;
    for name in crate::common::PHOTOS {
        let t = texture(name);
        let flat = energies(&t, size, None, [0.0, 0.0]);
        let slices: Vec<Vec<f64>> = [10.0, 10.25, 10.5, 10.75]
            .iter()
            .map(|&z| energies(&t, size, Some(z), [0.0, 0.0]))
            .collect();
        let diff: Vec<String> = (0..6)
            .map(|b| {
                let mean = slices.iter().map(|s| s[b]).sum::<f64>() / 4.0;
                format!("{:+.2}", mean - flat[b])
            })
            .collect();
        let spread: Vec<String> = (0..6)
            .map(|b| {
                let (lo, hi) = slices
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), s| {
                        (l.min(s[b]), h.max(s[b]))
                    });
                format!("{:.2}", hi - lo)
            })
            .collect();
        println!("| {name} | {} | {} |", diff.join(" "), spread.join(" "));
    }
}
