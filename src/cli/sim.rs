//! `dtras sim SCENARIO --out run.csv [--metrics]`.

use anyhow::Context;
use clap::Args;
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
    /// Record the run into this session folder (scenario, events, telemetry written as it runs).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Pace the simulation to the wall clock (1 s simulated per second).
    #[arg(long)]
    pub realtime: bool,
    /// Log the run to rerun: `spawn` (start a viewer), `connect[=ADDR]` (a running viewer) or
    /// `save=FILE.rrd`.
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "TARGET")]
    pub rerun: Option<dtras::rerun_log::RerunTarget>,
    /// With --record: also write the rerun log as `session.rrd` into the session folder.
    #[cfg(feature = "rerun")]
    #[arg(long, requires = "record", conflicts_with = "rerun")]
    pub rrd: bool,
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
    let mut recorder = match &a.record {
        Some(dir) => Some(dtras::record::Recorder::create(dir, &sc)?),
        None => None,
    };
    #[cfg(feature = "rerun")]
    let mut rerun = super::rerun_target(a.rerun.clone(), a.rrd, a.record.as_deref())
        .map(|t| {
            let mut l = dtras::rerun_log::RerunLogger::open(&t, &sc, &sc.file.name)?;
            l.event(&super::run_start_event(&sc, &sim))?;
            anyhow::Ok(l)
        })
        .transpose()?;
    let start = std::time::Instant::now();
    // Records are kept in memory only for --metrics; the CSV is streamed to a temporary file
    // that is renamed into place only when the whole run succeeded.
    let mut recs = Vec::new();
    let mut n_records = 0usize;
    let mut step_all = |sim: &mut Simulation,
                        sink: &mut dyn FnMut(&dtras::sim::LoopRecord) -> anyhow::Result<()>|
     -> anyhow::Result<()> {
        while !sim.finished() {
            let r = sim.step();
            if let Some(rec) = recorder.as_mut() {
                rec.record(&r)?;
            }
            #[cfg(feature = "rerun")]
            if let Some(l) = rerun.as_mut() {
                l.record(&r)?;
            }
            if a.realtime {
                let ahead = r.t_s - start.elapsed().as_secs_f64();
                if ahead > 0.0 {
                    std::thread::sleep(std::time::Duration::from_secs_f64(ahead));
                }
            }
            sink(&r)?;
            n_records += 1;
            if a.metrics {
                recs.push(r);
            }
        }
        Ok(())
    };
    match &a.out {
        Some(out) => {
            super::write_atomic(out, |w| {
                let mut tw = TelemetryWriter::new(w)?;
                step_all(&mut sim, &mut |r| Ok(tw.write(r)?))?;
                tw.flush()?;
                Ok(())
            })?;
        }
        None => step_all(&mut sim, &mut |_| Ok(()))?,
    }
    #[cfg(feature = "rerun")]
    if let Some(mut l) = rerun {
        l.event(&dtras::record::Event {
            t_s: sim.time_s(),
            row: n_records as u64,
            kind: "run_end".into(),
            detail: serde_json::Value::Null,
        })?;
        let n = l.finish()?;
        eprintln!("logged {n} rows to rerun");
    }
    if let Some(rec) = recorder {
        let dir = rec.dir().to_path_buf();
        let n = rec.finish()?;
        eprintln!("recorded {n} rows to {}", dir.display());
    }
    if let Some(out) = &a.out {
        eprintln!("wrote {n_records} records to {}", out.display());
    }
    if a.metrics {
        let m = dtras::experiments::scenario_metrics(&sc, &recs);
        let json = serde_json::json!({
            "scenario": sc.file.name,
            "controller": sim.controller_kind().as_str(),
            "estimator": sim.estimator_kind().as_str(),
            "seed": sc.file.seed,
            "metrics": m,
        });
        println!("{}", serde_json::to_string_pretty(&json)?);
    }
    if a.out.is_none() && !a.metrics {
        eprintln!(
            "simulated {} s ({} records); pass --out FILE.csv and/or --metrics",
            sc.file.duration_s, n_records
        );
    }
    Ok(())
}
