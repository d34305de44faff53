//! Measurement: power spectra and their octave bands, the band-to-band leakage of our own noise,
//! the weight fits (eq. 12 and NNLS), the solid-gain refit, the quality statistics of a render
//! against its photo (with the structure statistics of a steerable pyramid), and the paper's fig. 4 experiment (docs/METHOD.md §4, §5, §10, §14).
//!
//! Everything here works on pixel values and on the [`crate::noise`] building blocks; nothing needs
//! a [`crate::Texture`], which is built on these measurements.

mod angular;
pub(crate) mod fft;
mod fig4;
mod fit;
mod large;
mod leakage;
mod maps;
mod pixels;
mod quality;
mod render;
mod solid;
mod spectrum;
mod structure;

pub(crate) use angular::large_band_profiles;
pub use angular::{BandProfile, band_profiles, fit_anisotropy, profile_sectors};
pub use fig4::{FIG4_MAX_SEEDS, FIG4_MAX_SIZE, FIG4_MIN_SIZE, Fig4Band, Fig4Report, fig4};
pub use fit::{band_weights, leakage_weights, nnls};
pub(crate) use large::{LARGE_PHOTO_PIXELS, LargePlan, LargeSpectra};
pub use leakage::{Leakage, MAX_LEAKAGE_PIXELS, leakage_matrix, slice_leakage_matrix};
pub use maps::{MapsComparison, compare_maps, correlation_matrix};
pub use pixels::luminance;
pub use quality::{
    AngularSpectrum, Comparison, StructureVerdict, angular_error_db, angular_spectrum,
    anisotropy_db, band_energies_db, channel_255, compare, covariance, covariance_error,
    direction_difference_deg, periodicity, wasserstein_1,
};
pub use render::{PlaneNoise, SliceNoise};
pub use solid::{SolidNoise, best_slice_powers, solid_gains};
pub use spectrum::{band_of, band_powers, natural_bands, wraps_around};
pub use structure::{
    GAUSSIAN_KURTOSIS, STRUCTURE_FINEST, STRUCTURE_MAX_SCALES, STRUCTURE_MIN_SIZE,
    STRUCTURE_ORIENTATIONS, StructureStats, gaussian_kurtosis_gap, gaussian_kurtosis_gap_channels,
    kurtosis_gap, kurtosis_gap_by_scale, kurtosis_gap_channels, kurtosis_log_ratio,
    magnitude_correlation_gap, structure_scales, structure_stats,
};
