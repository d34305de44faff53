//! `pistex compare PHOTO CANDIDATE [--json]`: the quality report.

use std::path::PathBuf;

use std::io::Write as _;

use anyhow::Result;
use pistex::measure::compare;

use crate::input::read_photo;

/// Validated arguments of `compare`.
pub(crate) struct Config {
    pub(crate) photo: PathBuf,
    pub(crate) candidate: PathBuf,
    pub(crate) json: bool,
}

/// `compare`: the quality report of the candidate against the photo, as text or JSON on stdout.
pub(crate) fn run(c: &Config) -> Result<()> {
    let photo = read_photo(&c.photo)?;
    let cand = read_photo(&c.candidate)?;
    let r = compare(
        photo.pixels(),
        [photo.width(), photo.height()],
        cand.pixels(),
        [cand.width(), cand.height()],
    )?;
    let mut out = std::io::stdout().lock();
    if c.json {
        writeln!(out, "{}", serde_json::to_string(&r)?)?;
        return Ok(());
    }
    write_sources(&mut out, c, &photo, &cand)?;
    write_metrics(&mut out, &r)
}

/// The report's first lines: the photo's and the candidate's files and sizes.
fn write_sources(
    out: &mut impl std::io::Write,
    c: &Config,
    photo: &pistex::Example,
    cand: &pistex::Example,
) -> Result<()> {
    writeln!(
        out,
        "photo      {} ({}x{})",
        c.photo.display(),
        photo.width(),
        photo.height()
    )?;
    writeln!(
        out,
        "candidate  {} ({}x{})",
        c.candidate.display(),
        cand.width(),
        cand.height()
    )?;
    Ok(())
}

/// The report's measures, one a line.
fn write_metrics(out: &mut impl std::io::Write, r: &pistex::measure::Comparison) -> Result<()> {
    let bands: Vec<String> = r.band_error_db.iter().map(|e| format!("{e:+.2}")).collect();
    writeln!(
        out,
        "band energy error (dB, band 0 finest)  {}",
        bands.join(" ")
    )?;
    writeln!(
        out,
        "mean |band error|                      {:.2} dB",
        r.mean_band_error_db
    )?;
    writeln!(
        out,
        "histogram W1 (0-255) R G B             {:.2} {:.2} {:.2}  (mean {:.2})",
        r.wasserstein[0], r.wasserstein[1], r.wasserstein[2], r.mean_wasserstein
    )?;
    writeln!(
        out,
        "covariance error (relative Frobenius)  {:.4}",
        r.covariance_error
    )?;
    writeln!(
        out,
        "periodicity photo / candidate          {:.3} / {:.3}",
        r.periodicity_photo, r.periodicity_candidate
    )?;
    let rings = |v: &[f64; 4]| v.map(|e| format!("{e:+.2}")).join(" ");
    writeln!(
        out,
        "axis/diagonal (dB, 4 rings) photo      {}",
        rings(&r.anisotropy_photo_db)
    )?;
    writeln!(
        out,
        "axis/diagonal (dB, 4 rings) candidate  {}",
        rings(&r.anisotropy_candidate_db)
    )?;
    writeln!(
        out,
        "angular spectrum error (4 rings × 8)   {:.2} dB",
        r.angular_error_db
    )?;
    writeln!(
        out,
        "direction photo / candidate (deg)      {:.1} / {:.1}  (directionality {:.2} / {:.2})",
        r.direction_photo_deg,
        r.direction_candidate_deg,
        r.directionality_photo,
        r.directionality_candidate
    )?;
    write_structure(out, r)
}

/// The structure block: each gap beside the photo's own half-to-half floor, then the verdict.
fn write_structure(out: &mut impl std::io::Write, r: &pistex::measure::Comparison) -> Result<()> {
    let per_scale = |s: &pistex::measure::StructureStats| {
        s.kurtosis_by_scale()
            .iter()
            .map(|k| format!("{k:.2}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let line = |out: &mut dyn std::io::Write, label: &str, value: String| {
        writeln!(out, "{label:<39}{value}")
    };
    line(
        out,
        "kurtosis by scale photo (finest first)",
        per_scale(&r.structure_photo),
    )?;
    line(
        out,
        "kurtosis by scale candidate",
        per_scale(&r.structure_candidate),
    )?;
    line(
        out,
        "kurtosis gap (photo's own floor)",
        format!(
            "{:.3}  ({:.3}; Gaussian texture {:.3})",
            r.kurtosis_gap, r.kurtosis_gap_floor, r.kurtosis_gap_gaussian
        ),
    )?;
    line(
        out,
        "kurtosis gap per channel (floor)",
        format!(
            "{:.3}  ({:.3})",
            r.kurtosis_gap_channels, r.kurtosis_gap_channels_floor
        ),
    )?;
    line(
        out,
        "magnitude correlation gap (floor)",
        format!(
            "{:.3}  ({:.3})",
            r.magnitude_correlation_gap, r.magnitude_correlation_gap_floor
        ),
    )?;
    line(out, "structure", r.structure_verdict.to_string())?;
    Ok(())
}
