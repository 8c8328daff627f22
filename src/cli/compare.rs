//! `dtras compare [--estimator kf|ekf|both] [--format table|csv]`: the thesis's step
//! experiments (Table 5.1) for every controller, beside the thesis's numbers;
//! `dtras compare --noise-sweep`: ISE against the measurement noise level R (Table 5.2).
//!
//! Each experiment is `assets/scenarios/step_<controller>.toml` with one axis stepping (its
//! step from the file) and the other held at 0°, the chosen estimator in the loop, metrics on
//! the true state (SPEC §8). Noise level R: the IMU's noise (every source) is scaled by
//! √(R / 0.1), so R is a noise variance relative to the UM7 datasheet noise at R = 0.1
//! (docs/control.md).

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use dtras::control::ControllerKind;
use dtras::estimation::EstimatorKind;
use dtras::metrics::{self, Signal, StepMetrics};
use dtras::scenario::Scenario;
use dtras::sim;
use dtras::trajectory::{Axis, Trajectory};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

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
    /// Print Table 5.2 (ISE at R = 0.1, 0.3, 0.5) instead of Table 5.1.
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

/// Noise levels of Table 5.2.
const NOISE_LEVELS: [f64; 3] = [0.1, 0.3, 0.5];
/// R at which the IMU runs at its nominal (datasheet) noise.
const NOMINAL_R: f64 = 0.1;
/// Controllers in the thesis tables, then ours.
const CONTROLLERS: [ControllerKind; 4] = [
    ControllerKind::Cfsf,
    ControllerKind::Pid,
    ControllerKind::Fuzzy,
    ControllerKind::Lqr,
];

fn asset_dir(opt: &Option<PathBuf>, sub: &str) -> PathBuf {
    opt.clone().unwrap_or_else(|| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets")
            .join(sub)
    })
}

fn estimator_kind(name: &str) -> anyhow::Result<EstimatorKind> {
    Ok(match name {
        "truth" => EstimatorKind::Truth,
        "complementary" => EstimatorKind::Complementary,
        "kf" => EstimatorKind::Kf,
        "ekf" => EstimatorKind::Ekf,
        "ukf" => EstimatorKind::Ukf,
        other => bail!("unknown estimator `{other}` (kf, ekf, both, truth, complementary, ukf)"),
    })
}

fn estimators(arg: &str) -> anyhow::Result<Vec<EstimatorKind>> {
    if arg == "both" {
        Ok(vec![EstimatorKind::Kf, EstimatorKind::Ekf])
    } else {
        Ok(vec![estimator_kind(arg)?])
    }
}

/// One experiment: a controller, an estimator, an axis, a noise level.
#[derive(Debug, Clone, Copy)]
struct Experiment {
    controller: ControllerKind,
    estimator: EstimatorKind,
    axis: Axis,
    r: f64,
}

/// Result: step metrics of the stepping axis, its whole-run ISE and the ISE after the
/// transient (from 5 s after the step to the end) [rad²·s].
#[derive(Debug, Clone, Copy)]
struct Outcome {
    step: Option<StepMetrics>,
    ise: f64,
    ise_late: f64,
}

/// Seconds after the step from which the "late" ISE is counted (the issue-4 settling bound).
const LATE_AFTER_STEP_S: f64 = 5.0;

fn axis_name(a: Axis) -> &'static str {
    match a {
        Axis::Pitch => "pitch",
        Axis::Yaw => "yaw",
    }
}

fn build(dir: &Path, x: &Experiment) -> anyhow::Result<Scenario> {
    let path = dir.join(format!("step_{}.toml", x.controller.as_str()));
    let mut sc =
        Scenario::load(&path).with_context(|| format!("loading scenario {}", path.display()))?;
    sc.file.estimator.kind = x.estimator;
    let hold = Trajectory::Constant { value_deg: 0.0 };
    match x.axis {
        Axis::Pitch => sc.file.trajectory.yaw = hold,
        Axis::Yaw => sc.file.trajectory.pitch = hold,
    }
    sc.file.sensors.imu.noise_scale = (x.r / NOMINAL_R).sqrt();
    Ok(sc)
}

fn run_one(dir: &Path, x: &Experiment) -> anyhow::Result<Outcome> {
    let sc = build(dir, x)?;
    let recs = sim::run_scenario(&sc).map_err(|e| {
        anyhow::anyhow!(
            "{e:#} (controller {}, estimator {}; until estimation lands, try --estimator truth)",
            x.controller.as_str(),
            x.estimator.as_str()
        )
    })?;
    let enc = &sc.file.sensors.encoders;
    let m = metrics::run_metrics(
        &recs,
        [&sc.file.trajectory.pitch, &sc.file.trajectory.yaw],
        sc.file.metrics.settle_band_pct,
        [enc.pitch_rad_per_count(), enc.yaw_rad_per_count()],
    );
    let am = m
        .axes
        .iter()
        .find(|a| a.axis == x.axis && a.signal == Signal::True)
        .context("metrics lack the stepping axis")?;
    let step = am.steps.first().copied();
    let from = step.map(|s| s.step_time_s).unwrap_or(0.0) + LATE_AFTER_STEP_S;
    let mut ise_late = 0.0;
    for w in recs.windows(2) {
        if w[0].t_s >= from {
            let e = match x.axis {
                Axis::Pitch => w[0].reference.theta_rad - w[0].truth.theta_rad,
                Axis::Yaw => w[0].reference.psi_rad - w[0].truth.psi_rad,
            };
            ise_late += e * e * (w[1].t_s - w[0].t_s);
        }
    }
    Ok(Outcome {
        step,
        ise: am.ise,
        ise_late,
    })
}

/// Thesis table rows keyed by their first columns.
fn read_thesis(path: &Path, key_cols: usize) -> anyhow::Result<Vec<(Vec<String>, Vec<String>)>> {
    let mut rd =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    for rec in rd.records() {
        let rec = rec.with_context(|| format!("parsing {}", path.display()))?;
        let v: Vec<String> = rec.iter().map(str::to_string).collect();
        let (k, rest) = v.split_at(key_cols.min(v.len()));
        out.push((k.to_vec(), rest.to_vec()));
    }
    Ok(out)
}

fn thesis_row<'a>(rows: &'a [(Vec<String>, Vec<String>)], key: &[&str]) -> Option<&'a [String]> {
    rows.iter()
        .find(|(k, _)| k.iter().map(String::as_str).eq(key.iter().copied()))
        .map(|(_, v)| v.as_slice())
}

fn fmt_opt(v: Option<f64>, prec: usize) -> String {
    v.map(|x| format!("{x:.prec$}")).unwrap_or_default()
}

fn run_all(dir: &Path, xs: &[Experiment]) -> anyhow::Result<Vec<Outcome>> {
    xs.par_iter().map(|x| run_one(dir, x)).collect()
}

/// Run the command.
pub fn run(a: CompareArgs) -> anyhow::Result<()> {
    let dir = asset_dir(&a.scenarios, "scenarios");
    let data = asset_dir(&a.data, "data");
    let ests = estimators(&a.estimator)?;
    let text = if a.noise_sweep {
        noise_sweep(&dir, &data, &ests, a.format)?
    } else {
        table_5_1(&dir, &data, &ests, a.format)?
    };
    print!("{text}");
    Ok(())
}

/// Write Tables 5.1 (KF and EKF) and 5.2 as CSV and Markdown into `out` (`dtras figures`).
pub fn write_tables(out: &Path) -> anyhow::Result<()> {
    let dir = asset_dir(&None, "scenarios");
    let data = asset_dir(&None, "data");
    let both = [EstimatorKind::Kf, EstimatorKind::Ekf];
    for (name, f) in [("csv", Format::Csv), ("md", Format::Table)] {
        std::fs::write(
            out.join(format!("table_5_1_step_metrics.{name}")),
            table_5_1(&dir, &data, &both, f)?,
        )?;
        std::fs::write(
            out.join(format!("table_5_2_ise_vs_r.{name}")),
            noise_sweep(&dir, &data, &[EstimatorKind::Ekf], f)?,
        )?;
    }
    Ok(())
}

fn table_5_1(
    dir: &Path,
    data: &Path,
    ests: &[EstimatorKind],
    format: Format,
) -> anyhow::Result<String> {
    use std::fmt::Write as _;
    let mut out = String::new();
    let mut xs = Vec::new();
    for axis in [Axis::Pitch, Axis::Yaw] {
        for c in CONTROLLERS {
            for e in ests {
                xs.push(Experiment {
                    controller: c,
                    estimator: *e,
                    axis,
                    r: NOMINAL_R,
                });
            }
        }
    }
    let outs = run_all(dir, &xs)?;
    let thesis = read_thesis(&data.join("table_5_1_step_metrics.csv"), 3)?;
    match format {
        Format::Csv => {
            let _ = writeln!(out, "axis,controller,estimator,overshoot_pct,peak_time_s,settling_time_s,steady_state_error_deg");
            for (x, o) in xs.iter().zip(&outs) {
                let s = o.step;
                let _ = writeln!(
                    out,
                    "{},{},{},{},{},{},{}",
                    axis_name(x.axis),
                    x.controller.as_str(),
                    x.estimator.as_str(),
                    fmt_opt(s.map(|s| s.overshoot_pct), 2),
                    fmt_opt(s.map(|s| s.peak_time_s), 3),
                    fmt_opt(s.and_then(|s| s.settling_time_s), 3),
                    fmt_opt(s.map(|s| s.steady_state_error_deg), 3),
                );
            }
        }
        Format::Table => {
            let _ = writeln!(out, "| axis | controller | estimator (ours; thesis: kf, else ekf) | overshoot % (ours / thesis) | peak time s | settling time s (2 %) | steady-state error ° |");
            let _ = writeln!(out, "|---|---|---|---|---|---|---|");
            for (x, o) in xs.iter().zip(&outs) {
                let s = o.step;
                // The thesis has KF and EKF rows only (no LQR): other estimators are shown
                // beside its EKF numbers.
                let th_est = match x.estimator {
                    EstimatorKind::Kf => "kf",
                    _ => "ekf",
                };
                let th = thesis_row(&thesis, &[axis_name(x.axis), x.controller.as_str(), th_est]);
                let t = |i: usize| {
                    th.and_then(|r| r.get(i))
                        .cloned()
                        .unwrap_or_else(|| "—".into())
                };
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} / {} | {} / {} | {} / {} | {} / {} |",
                    axis_name(x.axis),
                    x.controller.as_str(),
                    x.estimator.as_str(),
                    fmt_opt(s.map(|s| s.overshoot_pct), 1),
                    t(0),
                    fmt_opt(s.map(|s| s.peak_time_s), 2),
                    t(1),
                    s.and_then(|s| s.settling_time_s)
                        .map(|v| format!("{v:.2}"))
                        .unwrap_or_else(|| "not settled".into()),
                    t(2),
                    fmt_opt(s.map(|s| s.steady_state_error_deg), 2),
                    t(3),
                );
            }
        }
    }
    Ok(out)
}

fn noise_sweep(
    dir: &Path,
    data: &Path,
    ests: &[EstimatorKind],
    format: Format,
) -> anyhow::Result<String> {
    use std::fmt::Write as _;
    let mut out = String::new();
    // Table 5.2 has one estimator (the thesis's EKF): with `both`, use the EKF.
    let est = if ests.len() > 1 {
        EstimatorKind::Ekf
    } else {
        ests.first().copied().unwrap_or(EstimatorKind::Ekf)
    };
    let mut xs = Vec::new();
    for axis in [Axis::Pitch, Axis::Yaw] {
        for c in CONTROLLERS {
            for r in NOISE_LEVELS {
                xs.push(Experiment {
                    controller: c,
                    estimator: est,
                    axis,
                    r,
                });
            }
        }
    }
    let outs = run_all(dir, &xs)?;
    let thesis = read_thesis(&data.join("table_5_2_ise_vs_r.csv"), 3)?;
    match format {
        Format::Csv => {
            let _ = writeln!(out, "axis,controller,r,ise");
            for (x, o) in xs.iter().zip(&outs) {
                let _ = writeln!(
                    out,
                    "{},{},{},{:.5}",
                    axis_name(x.axis),
                    x.controller.as_str(),
                    x.r,
                    o.ise
                );
            }
        }
        Format::Table => {
            let _ = writeln!(out,
                "| axis | controller | R | ISE rad²·s, whole run (ours, estimator {}) | ISE (thesis) | ISE from 5 s after the step (ours) |",
                est.as_str()
            );
            let _ = writeln!(out, "|---|---|---|---|---|---|");
            for (x, o) in xs.iter().zip(&outs) {
                let r = format!("{}", x.r);
                let th = thesis_row(&thesis, &[axis_name(x.axis), x.controller.as_str(), &r])
                    .and_then(|v| v.first().cloned())
                    .unwrap_or_else(|| "—".into());
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {:.5} | {} | {:.3e} |",
                    axis_name(x.axis),
                    x.controller.as_str(),
                    x.r,
                    o.ise,
                    th,
                    o.ise_late
                );
            }
        }
    }
    Ok(out)
}
