//! Round trip on real photos (testdata/, with their sources in testdata/SOURCES.md): analysis then a render of
//! the photo's size must reproduce the photo's histograms, colour covariance and band energies.

use pistex::measure::{band_energies_db, channel_255, covariance_error, wasserstein_1};
use pistex::{AnalysisParams, Example, Frame};

/// The isotropic photos of testdata/SOURCES.md.
const ISOTROPIC: [&str; 8] = [
    "gravel_skimage",
    "grass_skimage",
    "pebbles_sweethome3d",
    "sand_etr",
    "rock_nexuiz",
    "soil_ufoai",
    "asphalt_nexuiz",
    "walnut_gimp",
];

use crate::common::photo as load;

struct Stats {
    w1: f64,
    cov: f64,
    band_db: f64,
}

fn round_trip(example: &Example, params: &AnalysisParams) -> Stats {
    let texture = pistex::analyze_with(example, params).expect("analysis");
    let (w, h) = (example.width(), example.height());
    let render = texture.render(&Frame::new(w, h)).expect("render");
    let w1 = (0..3)
        .map(|k| wasserstein_1(&channel_255(example.pixels(), k), &channel_255(&render, k)))
        .sum::<f64>()
        / 3.0;
    let a = band_energies_db(example.pixels(), w, h).expect("valid input");
    let b = band_energies_db(&render, w, h).expect("valid input");
    let band_db = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).sum::<f64>() / a.len() as f64;
    Stats {
        w1,
        cov: covariance_error(example.pixels(), &render),
        band_db,
    }
}

#[test]
fn isotropic_photos_round_trip() {
    let params = AnalysisParams::default();
    let stats: Vec<Stats> = ISOTROPIC
        .iter()
        .map(|n| round_trip(&load(n), &params))
        .collect();
    let mean = |f: fn(&Stats) -> f64| stats.iter().map(f).sum::<f64>() / stats.len() as f64;
    let (w1, cov, band) = (mean(|s| s.w1), mean(|s| s.cov), mean(|s| s.band_db));
    let detail: Vec<String> = ISOTROPIC
        .iter()
        .zip(&stats)
        .map(|(n, s)| {
            format!(
                "{n}: W1 {:.2} cov {:.3} band {:.2} dB",
                s.w1, s.cov, s.band_db
            )
        })
        .collect();
    // The bars (means over the photos); measured through the CLI (8-bit PNG) with the
    // defaults W1 1.48, cov 0.032, band 1.06 dB (with --paper: W1 1.17, cov 0.016, band 1.38 dB).
    assert!(w1 <= 3.0, "mean W1 {w1:.2}: {detail:#?}");
    assert!(cov <= 0.15, "mean covariance error {cov:.3}: {detail:#?}");
    assert!(band <= 1.5, "mean band error {band:.2} dB: {detail:#?}");
}

#[test]
fn without_histogram_matching_colours_still_match() {
    // Gaussian channels keep the covariance and the spectrum; histograms are only approximate.
    let example = load("rock_nexuiz");
    let s = round_trip(&example, &AnalysisParams::default().with_histogram(false));
    // Measured: cov 0.027, band 0.34 dB, W1 3.51.
    assert!(s.cov <= 0.05, "covariance error {:.3}", s.cov);
    assert!(s.band_db <= 1.5, "band error {:.2} dB", s.band_db);
    assert!(s.w1 <= 6.0, "W1 {:.2}", s.w1);
}
