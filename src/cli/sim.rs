//! `dtras sim SCENARIO --out run.csv [--metrics]`.

use anyhow::Context;
use clap::Args;
use dtras::metrics;
use dtras::scenario::Scenario;
use dtras::sim::{Simulation, TelemetryWriter};
use std::path::PathBuf;

/// Arguments of `dtras sim`.
#[derive(Args, Debug)]
pub struct SimArgs {
    /// Scenario TOML file.
    pub scenario: PathBuf,
    /// Telemetry CSV to write (every column named with its unit).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print step metrics (SPEC §8) as JSON on stdout.
    #[arg(long)]
    pub metrics: bool,
    /// Override the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
}

/// Run the command.
pub fn run(a: SimArgs) -> anyhow::Result<()> {
    let mut sc = Scenario::load(&a.scenario)
        .with_context(|| format!("loading scenario {}", a.scenario.display()))?;
    if let Some(s) = a.seed {
        sc.file.seed = s;
    }
    let mut sim = Simulation::new(&sc)
        .with_context(|| format!("building simulation of {}", a.scenario.display()))?;
    let recs = sim.run_collect();
    if let Some(out) = &a.out {
        super::write_atomic(out, |w| {
            let mut tw = TelemetryWriter::new(w)?;
            for r in &recs {
                tw.write(r)?;
            }
            tw.flush()?;
            Ok(())
        })?;
        eprintln!("wrote {} records to {}", recs.len(), out.display());
    }
    if a.metrics {
        let enc = &sc.file.sensors.encoders;
        let m = metrics::run_metrics(
            &recs,
            [&sc.file.trajectory.pitch, &sc.file.trajectory.yaw],
            sc.file.metrics.settle_band_pct,
            [enc.pitch_rad_per_count(), enc.yaw_rad_per_count()],
        );
        let json = serde_json::json!({
            "scenario": sc.file.name,
            "controller": sim.controller_name(),
            "estimator": sim.estimator_name(),
            "seed": sc.file.seed,
            "metrics": m,
        });
        println!("{}", serde_json::to_string_pretty(&json)?);
    }
    if a.out.is_none() && !a.metrics {
        eprintln!(
            "simulated {} s ({} records); pass --out FILE.csv and/or --metrics",
            sc.file.duration_s,
            recs.len()
        );
    }
    Ok(())
}
