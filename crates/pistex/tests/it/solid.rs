//! The solid texture: a planar slice against the photo, compared with the 2D texture.

use pistex::measure::compare;
use pistex::{AnalysisParams, Frame};

use crate::common::photo as load;

#[test]
fn slice_matches_the_photo_as_well_as_the_2d_texture() {
    for name in ["rock_nexuiz", "gravel_skimage", "sand_etr"] {
        let ex = load(name);
        let t = pistex::analyze_with(&ex, &AnalysisParams::default()).expect("analysis");
        let size = [1024, 1024];
        let flat = t.render(&Frame::new(size[0], size[1])).expect("2d");
        let slice = t
            .render(&Frame::new(size[0], size[1]).with_z(Some(40.5)))
            .expect("slice");
        let psize = [ex.width(), ex.height()];
        let a = compare(ex.pixels(), psize, &flat, size).expect("valid input");
        let b = compare(ex.pixels(), psize, &slice, size).expect("valid input");
        // Measured (band error dB 2D/slice, W1 2D/slice): rock 0.53/0.28, 0.48/0.49; gravel
        // 0.35/0.52, 0.43/0.59; sand 0.63/0.62, 0.44/0.68. With the plain σ-ratio 3D gains the
        // slices read 0.64, 2.21 and 1.46 dB.
        assert!(
            b.mean_band_error_db <= a.mean_band_error_db + 0.5,
            "{name}: slice band error {:.2} dB against 2D {:.2} dB",
            b.mean_band_error_db,
            a.mean_band_error_db
        );
        assert!(
            b.mean_wasserstein <= a.mean_wasserstein + 1.0,
            "{name}: slice W1 {:.2} against 2D {:.2}",
            b.mean_wasserstein,
            a.mean_wasserstein
        );
    }
}
