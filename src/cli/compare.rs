//! `dtras compare [--estimator kf|ekf|both] [--format table|csv]`: the thesis's step
//! experiments (Table 5.1) for every controller, beside the thesis's numbers;
//! `dtras compare --noise-sweep`: ISE against the measurement noise level R (Table 5.2).
//! The experiments are `dtras::experiments::thesis_tables`; this file parses and prints.

use clap::{Args, ValueEnum};
use dtras::estimation::EstimatorKind;
use dtras::experiments::thesis_tables::{self, TableFormat};
use std::path::PathBuf;

/// Arguments of `dtras compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Estimator in the loop: kf, ekf, both (Table 5.1 has both), or any other estimator
    /// kind (e.g. truth, the encoder-quantised oracle) for development.
    #[arg(long, default_value = "both")]
    pub estimator: String,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,
    /// Print Table 5.2 instead of Table 5.1: ISE at R = 0.1, 0.3, 0.5, 1, 2 (noise on the fused
    /// measurement, the filter's R matched; mean of 16 seeds; docs/table_5_2.md).
    #[arg(long)]
    pub noise_sweep: bool,
    /// Folder of the step scenarios (default: the shipped assets/scenarios).
    #[arg(long)]
    pub scenarios: Option<PathBuf>,
    /// Folder of the thesis tables (default: the shipped assets/data).
    #[arg(long)]
    pub data: Option<PathBuf>,
}

/// Output format.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Markdown table with the thesis's numbers beside ours.
    Table,
    /// CSV in the thesis table's columns (our numbers only).
    Csv,
}

fn estimators(arg: &str) -> anyhow::Result<Vec<EstimatorKind>> {
    if arg == "both" {
        return Ok(vec![EstimatorKind::Kf, EstimatorKind::Ekf]);
    }
    let kind = arg
        .parse()
        .map_err(|e: String| anyhow::anyhow!("--estimator: {e} (or both)"))?;
    Ok(vec![kind])
}

/// Run the command.
pub fn run(a: CompareArgs) -> anyhow::Result<()> {
    let dir = a.scenarios.unwrap_or_else(thesis_tables::shipped_scenarios);
    let data = a.data.unwrap_or_else(thesis_tables::shipped_data);
    let ests = estimators(&a.estimator)?;
    let format = match a.format {
        Format::Table => TableFormat::Markdown,
        Format::Csv => TableFormat::Csv,
    };
    let text = if a.noise_sweep {
        let est = thesis_tables::noise_sweep_estimator(&ests);
        thesis_tables::noise_sweep(&dir, &data, est, format)?
    } else {
        thesis_tables::table_5_1(&dir, &data, &ests, format)?
    };
    print!("{text}");
    Ok(())
}
