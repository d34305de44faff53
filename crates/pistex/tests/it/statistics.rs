//! Statistical checks of the noise and of the paper's fig. 4 experiment.

use pistex::measure::{band_powers, fig4};
use pistex::noise::{NoiseKind, Tiling};
use pistex::{Frame, Model, Texture, Window};

const TEST_SEED: u64 = 0x5EED;

fn grey_model(seed: u64, weights: Vec<f32>, tiling: Tiling) -> Model {
    Model::noise(seed, 128, tiling, weights)
}

fn render_grey(texture: &Texture, size: u32) -> Vec<f64> {
    texture
        .render(&Frame::new(size, size))
        .expect("valid frame")
        .iter()
        .map(|p| f64::from(p[0]))
        .collect()
}

fn variance(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64
}

#[test]
fn band_0_pixel_variance_matches_sigma() {
    // docs/METHOD.md §3.2: with pixel-centre sampling and an integer offset band 0 comes out ~2 dB low; at
    // SAMPLE_PHASE its grid variance is σ_N². A 128² render covers the tile once.
    let mut ratios = Vec::new();
    for seed in 0..8 {
        let model = grey_model(TEST_SEED + seed, vec![1.0], Tiling::Periodic);
        let texture = Texture::from_model(model).expect("valid");
        let v = variance(&render_grey(&texture, 128));
        ratios.push(v / texture.noise_variance());
    }
    for r in &ratios {
        // Measured 0.998–1.002 (the tile's mean is ~0; the rest is the grid-vs-mean match).
        assert!(
            (r - 1.0).abs() < 0.02,
            "band 0 variance / σ_N² = {ratios:?}"
        );
    }
    // Blending keeps it, up to the realisation's spread over a 512² render.
    let mut blended = Vec::new();
    for seed in 0..4 {
        let model = grey_model(TEST_SEED + seed, vec![1.0], Tiling::Blend);
        let texture = Texture::from_model(model).expect("valid");
        blended.push(variance(&render_grey(&texture, 512)) / texture.noise_variance());
    }
    for r in &blended {
        assert!(
            (r - 1.0).abs() < 0.05,
            "blended band 0 variance / σ_N² = {blended:?}"
        );
    }
}

#[test]
fn one_band_keeps_most_energy_in_its_octave() {
    // docs/METHOD.md §1.4: ~83% of a band's energy in its own octave.
    for tiling in [Tiling::Periodic, Tiling::Blend] {
        for band in [0usize, 1, 2] {
            let mut weights = vec![0.0; band + 1];
            weights[band] = 1.0;
            let model = grey_model(TEST_SEED, weights, tiling);
            let texture = Texture::from_model(model).expect("valid");
            let values = render_grey(&texture, 512);
            let p = band_powers(&values, 512, 512, 9, Window::None).expect("valid input");
            let share = p[band] / p.iter().sum::<f64>();
            assert!(
                share >= 0.75,
                "{tiling:?} band {band}: share {share:.3} of {p:?}"
            );
        }
    }
}

#[test]
fn fig4_estimators() {
    // The bar for eq. 12 as written: mean absolute relative error ≤ 20% for bands 0–5 at
    // 512², 20 seeds (measured 8.4, 9.4, 8.9, 13.1, 15.7, 18.7%).
    // The bar for the leakage fit: at least 2× lower on bands 1–4 (measured 1.1, 0.7, 2.6,
    // 5.6%), and no band worse than eq. 12 by more than a third.
    let report = fig4(512, 20, Tiling::Periodic, NoiseKind::CookDeRose).expect("valid input");
    for b in &report.bands[..6] {
        assert!(
            b.paper_error <= 0.20,
            "band {}: eq. 12 error {:.3} ({report:?})",
            b.band,
            b.paper_error
        );
    }
    for b in &report.bands[1..5] {
        assert!(
            b.leakage_error * 2.0 <= b.paper_error,
            "band {}: leakage {:.3} vs eq. 12 {:.3}",
            b.band,
            b.leakage_error,
            b.paper_error
        );
    }
    for b in &report.bands {
        assert!(
            b.leakage_error <= b.paper_error * 4.0 / 3.0,
            "band {}: leakage {:.3} worse than eq. 12 {:.3} by over a third",
            b.band,
            b.leakage_error,
            b.paper_error
        );
    }
}

/// Without histogram matching each channel is Gaussian around its mean, with the photo's own
/// variance: the fit sets the spectrum's shape, the pixels its total. A render of the photo's size
/// must have each RGB channel's variance within a few per cent of the photo's (an analysis that
/// took σ_N² 5% too large would lose 5%).
#[test]
fn gaussian_channels_keep_the_photos_variance() {
    for name in ["rock_nexuiz", "sand_etr"] {
        let ex = crate::common::photo(name);
        let params = pistex::AnalysisParams::default().with_histogram(false);
        let t = pistex::analyze_with(&ex, &params).expect("analysis");
        // Four regions of the texture, so that the coarse bands' realisation averages out.
        let (w, h) = (ex.width(), ex.height());
        let var = |px: &[[f32; 3]], k: usize| {
            let n = px.len() as f64;
            let m = px.iter().map(|p| f64::from(p[k])).sum::<f64>() / n;
            px.iter()
                .map(|p| (f64::from(p[k]) - m).powi(2))
                .sum::<f64>()
                / n
        };
        for k in 0..3 {
            let photo = var(ex.pixels(), k);
            let render: f64 = (0..4)
                .map(|r| {
                    let f = Frame::new(w, h).with_origin([f64::from(r) * 3000.0, 0.0]);
                    var(&t.render(&f).expect("render"), k)
                })
                .sum::<f64>()
                / 4.0;
            eprintln!("{name} channel {k}: variance ratio {:.4}", render / photo);
            // Measured ratios 0.992–1.012 (rock, sand); σ_N² taken 5% too large gives 0.95.
            assert!(
                (render / photo - 1.0).abs() < 0.035,
                "{name} channel {k}: variance {render:.5} against the photo's {photo:.5}"
            );
        }
    }
}
