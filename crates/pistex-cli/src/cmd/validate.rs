//! `pistex validate`: the paper's fig. 4 experiment.

use anyhow::Result;
use pistex::analysis::validate::fig4;

/// Validated arguments of `validate`.
pub(crate) struct Config {
    pub(crate) size: u32,
    pub(crate) seeds: u32,
    pub(crate) tiling: pistex::Tiling,
    pub(crate) json: bool,
}

pub(crate) fn run(c: &Config) -> Result<()> {
    let report = fig4(c.size, c.seeds, c.tiling);
    if c.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    println!(
        "fig. 4: {} seeds, {}x{} noise ({:?} tiling), random weights in [0.2, 1]",
        report.seeds, report.size, report.size, report.tiling
    );
    println!("            eq. 12 (paper)          leakage NNLS (default)");
    println!("band  true  estimated  |rel.err|  estimated  |rel.err|");
    for b in &report.bands {
        println!(
            "{:>4}  {:.3}  {:>9.3}  {:>8.1}%  {:>9.3}  {:>8.1}%",
            b.band,
            b.true_mean,
            b.paper_mean,
            100.0 * b.paper_error,
            b.leakage_mean,
            100.0 * b.leakage_error
        );
    }
    Ok(())
}
