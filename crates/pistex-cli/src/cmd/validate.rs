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
        "fig. 4: {} seeds, {}x{} noise, random weights in [0.2, 1], estimator: {} (eq. 12)",
        report.seeds, report.size, report.size, report.estimator
    );
    println!("band  true(mean)  estimated(mean)  mean |rel. error|");
    for b in &report.bands {
        println!(
            "{:>4}  {:>10.4}  {:>15.4}  {:>16.1}%",
            b.band,
            b.true_mean,
            b.estimated_mean,
            100.0 * b.mean_abs_rel_error
        );
    }
    Ok(())
}
