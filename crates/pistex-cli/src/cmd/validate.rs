//! `pistex validate`: the paper's fig. 4 experiment.

use std::io::Write as _;

use anyhow::Result;
use pistex::measure::fig4;

/// Validated arguments of `validate`.
pub(crate) struct Config {
    pub(crate) size: u32,
    pub(crate) seeds: u32,
    pub(crate) tiling: pistex::noise::Tiling,
    pub(crate) noise: pistex::noise::NoiseKind,
    pub(crate) json: bool,
}

pub(crate) fn run(c: &Config) -> Result<()> {
    let report = fig4(c.size, c.seeds, c.tiling, c.noise)?;
    let mut out = std::io::stdout().lock();
    if c.json {
        writeln!(out, "{}", serde_json::to_string(&report)?)?;
        return Ok(());
    }
    writeln!(
        out,
        "fig. 4: {} seeds, {}x{} {} noise ({:?} tiling), random weights in [0.2, 1]",
        report.seeds, report.size, report.size, report.noise, report.tiling
    )?;
    writeln!(
        out,
        "            eq. 12 (paper)          leakage NNLS (default)"
    )?;
    writeln!(
        out,
        "band  true  estimated  |rel.err|  estimated  |rel.err|"
    )?;
    for b in &report.bands {
        writeln!(
            out,
            "{:>4}  {:.3}  {:>9.3}  {:>8.1}%  {:>9.3}  {:>8.1}%",
            b.band,
            b.true_mean,
            b.paper_mean,
            100.0 * b.paper_error,
            b.leakage_mean,
            100.0 * b.leakage_error
        )?;
    }
    Ok(())
}
