//! clap definitions, one file per subcommand: parse, call the library, print.

mod compare;
#[cfg(feature = "hardware")]
mod emulate;
#[cfg(feature = "app")]
mod figures;
mod frf;
mod fuzzy;
mod identify;
#[cfg(feature = "app")]
mod montecarlo;
mod params;
mod plant;
mod replay;
#[cfg(feature = "hardware")]
mod rig;
#[cfg(feature = "app")]
mod screenshot;
mod sim;
mod sweep;
mod tune;
mod um7;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// DTRAS Studio: simulate, estimate, control and inspect the Double Twin Rotor Aerodynamic System.
#[derive(Parser, Debug)]
#[command(name = "dtras", version, about, long_about = None)]
pub struct Cli {
    /// Without a subcommand the desktop app opens (feature `app`).
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario headless and write its telemetry CSV.
    Sim(sim::SimArgs),
    /// Fit thrust curves and gravity/cable coefficients from static-test tables.
    Identify(identify::IdentifyArgs),
    /// Inspect parameter sets.
    Params(params::ParamsArgs),
    /// Run the simulated rig behind a pseudo-terminal (prints its device path).
    #[cfg(feature = "hardware")]
    Emulate(emulate::EmulateArgs),
    /// Run a scenario on a connected rig without the GUI (arms only with --arm).
    #[cfg(feature = "hardware")]
    Rig(rig::RigArgs),
    /// The scenario's plant on stdin/stdout for the firmware-in-the-loop harness (docs/hardware.md).
    Plant(plant::PlantArgs),
    /// UM7 IMU tools: decode a captured packet stream.
    Um7(um7::Um7Args),
    /// Re-run an estimator over a recorded telemetry log.
    Replay(replay::ReplayArgs),
    /// Regenerate the thesis figures (SPEC §9) as PNGs plus Tables 5.1/5.2 (CSV, Markdown).
    #[cfg(feature = "app")]
    Figures(figures::FiguresArgs),
    /// Fuzzy controller surfaces and single evaluations (thesis Fig. 4.11/4.12).
    Fuzzy(fuzzy::FuzzyArgs),
    /// Thesis Table 5.1 / 5.2 experiments for every controller, beside the thesis's numbers.
    Compare(compare::CompareArgs),
    /// Run variations of a scenario in parallel and write one CSV row of metrics per run.
    Sweep(sweep::SweepArgs),
    /// Frequency response of one axis from a logarithmic chirp: Welch H1, coherence and the
    /// linearised loop (poles, zeros, margins) as CSV and a summary.
    Frf(frf::FrfArgs),
    /// Tune a controller's gains by Nelder–Mead, robust over random draws of the model.
    Tune(tune::TuneArgs),
    /// Step metrics over random draws of the model parameters (robustness), with histograms.
    #[cfg(feature = "app")]
    Montecarlo(montecarlo::MonteCarloArgs),
    /// Run a scenario to a time and render one view off-screen to a PNG.
    #[cfg(feature = "app")]
    Screenshot(screenshot::ScreenshotArgs),
    /// Open DTRAS Studio, the desktop app (the default without a subcommand).
    App(AppArgs),
}

/// Arguments of `dtras app`.
#[derive(clap::Args, Debug, Default)]
struct AppArgs {
    /// Scenario TOML to open (default: the built-in default scenario).
    #[arg(long)]
    scenario: Option<std::path::PathBuf>,
}

#[cfg(feature = "app")]
fn run_app(a: AppArgs) -> anyhow::Result<()> {
    dtras::app::run(dtras::app::AppOptions {
        scenario: a.scenario,
        ..Default::default()
    })
}

#[cfg(not(feature = "app"))]
fn run_app(_a: AppArgs) -> anyhow::Result<()> {
    anyhow::bail!("this build has no desktop app (built without the `app` feature)")
}

/// Entry point: run the chosen subcommand, print errors with their causes.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Sim(a)) => sim::run(a),
        Some(Command::Identify(a)) => identify::run(a),
        Some(Command::Params(a)) => params::run(a),
        Some(Command::Um7(a)) => um7::run(a),
        Some(Command::Plant(a)) => plant::run(a),
        #[cfg(feature = "hardware")]
        Some(Command::Emulate(a)) => emulate::run(a),
        #[cfg(feature = "hardware")]
        Some(Command::Rig(a)) => rig::run(a),
        Some(Command::Replay(a)) => replay::run(a),
        Some(Command::Fuzzy(a)) => fuzzy::run(a),
        #[cfg(feature = "app")]
        Some(Command::Figures(a)) => figures::run(a),
        Some(Command::Compare(a)) => compare::run(a),
        Some(Command::Sweep(a)) => sweep::run(a),
        Some(Command::Tune(a)) => tune::run(a),
        Some(Command::Frf(a)) => frf::run(a),
        #[cfg(feature = "app")]
        Some(Command::Montecarlo(a)) => montecarlo::run(a),
        Some(Command::App(a)) => run_app(a),
        #[cfg(feature = "app")]
        Some(Command::Screenshot(a)) => screenshot::run(a),
        None => run_app(AppArgs::default()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Write a file atomically: to a temporary sibling first, renamed into place on success, so a
/// failed command leaves no partial output.
pub fn write_atomic(
    path: &std::path::Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    use anyhow::Context;
    use std::io::Write;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.partial-{}", std::process::id()));
    let res = (|| -> anyhow::Result<()> {
        let f =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut w = std::io::BufWriter::new(f);
        write(&mut w)?;
        w.flush()?;
        Ok(())
    })();
    match res {
        Ok(()) => {
            std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// The rerun target of `--rerun T` or `--rrd` (the latter: `session.rrd` in the record folder).
#[cfg(feature = "rerun")]
pub fn rerun_target(
    target: Option<dtras::rerun_log::RerunTarget>,
    rrd_in_record: bool,
    record_dir: Option<&std::path::Path>,
) -> Option<dtras::rerun_log::RerunTarget> {
    match (target, rrd_in_record, record_dir) {
        (Some(t), _, _) => Some(t),
        (None, true, Some(dir)) => Some(dtras::rerun_log::RerunTarget::Save(
            dir.join(dtras::rerun_log::SESSION_RRD_FILE),
        )),
        _ => None,
    }
}

/// The first event of a logged run: which scenario, controller and estimator.
#[cfg(feature = "rerun")]
pub fn run_start_event(
    sc: &dtras::scenario::Scenario,
    sim: &dtras::sim::Simulation,
) -> dtras::record::Event {
    dtras::record::Event {
        t_s: 0.0,
        row: 0,
        kind: "run_start".into(),
        detail: serde_json::json!({
            "scenario": sc.file.name,
            "controller": sim.controller_kind().as_str(),
            "estimator": sim.estimator_kind().as_str(),
            "seed": sc.file.seed,
        }),
    }
}
