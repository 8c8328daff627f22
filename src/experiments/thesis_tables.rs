//! The thesis's step experiments (Table 5.1) and noise sweep (Table 5.2), run on the shipped
//! step scenarios and printed beside the thesis's numbers.
//!
//! Each experiment is `step_<controller>.toml` with one axis stepping (its step from the
//! file) and the other held at 0°, the chosen estimator in the loop, metrics on the true
//! state (SPEC §8). Noise level R: the IMU's noise (every source) is scaled by √(R / 0.1), so
//! R is a noise variance relative to the UM7 datasheet noise at R = 0.1 (docs/control.md).
//!
//! Must not: print or parse command lines.

use super::{run, scenario_metrics, true_axis, ExperimentError};
use crate::control::ControllerKind;
use crate::error::FileError;
use crate::estimation::{AccelSource, EstimatorKind};
use crate::metrics::StepMetrics;
use crate::scenario::Scenario;
use crate::trajectory::{Axis, Trajectory};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Noise levels of Table 5.2: the thesis's 0.1, 0.3, 0.5, and beyond (SPEC §11) to show where
/// the ISE grows steeply.
pub const NOISE_LEVELS: [f64; 5] = [0.1, 0.3, 0.5, 1.0, 2.0];
/// Seconds after the step from which Table 5.2's ISE is integrated, to the end of the run
/// (SPEC §11: a fixed post-transient window).
pub const POST_TRANSIENT_AFTER_STEP_S: f64 = 3.0;
/// Runs (seeds 1 ..= this) averaged per level in Table 5.2's noise path: the noise's effect on
/// the ISE is small beside one run's seed-to-seed spread (docs/table_5_2.md).
pub const NOISE_SEEDS: u64 = 16;
/// R at which the IMU runs at its nominal (datasheet) noise.
pub const NOMINAL_R: f64 = 0.1;
/// Controllers in the thesis tables, then ours.
pub const CONTROLLERS: [ControllerKind; 4] = crate::control::FEEDBACK_KINDS;
/// Seconds after the step from which the "late" ISE is counted (the issue-4 settling bound).
pub const LATE_AFTER_STEP_S: f64 = 5.0;

/// How a table is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableFormat {
    /// Markdown with the thesis's numbers beside ours.
    Markdown,
    /// CSV in the thesis table's columns (our numbers only).
    Csv,
}

/// One experiment: a controller, an estimator, the stepping axis, a noise level R.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Experiment {
    /// Controller in the loop.
    pub controller: ControllerKind,
    /// Estimator in the loop.
    pub estimator: EstimatorKind,
    /// The axis that steps (the other is held at 0°).
    pub axis: Axis,
    /// Measurement noise level R (0.1 = datasheet noise).
    pub noise_r: f64,
    /// Table 5.2's noise path (SPEC §11): R is the variance of white noise on the fused
    /// measurement at the filter's input [deg², (deg/s)²], the filter's R set to it, θ̈ from
    /// the measured rate. Otherwise R scales the IMU's own noise (Table 5.1 at 0.1: nominal).
    pub noise_at_filter: bool,
}

/// Result of an experiment: step metrics of the stepping axis, its whole-run ISE and the
/// ISE after the transient (from [`LATE_AFTER_STEP_S`] after the step to the end) [rad²·s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Metrics of the first step (None: the axis never stepped).
    pub step: Option<StepMetrics>,
    /// ∫ e² dt over the whole run [rad²·s].
    pub ise: f64,
    /// ∫ e² dt from 5 s after the step [rad²·s].
    pub ise_late: f64,
    /// ∫ e² dt from [`POST_TRANSIENT_AFTER_STEP_S`] after the step to the end [rad²·s]
    /// (Table 5.2).
    pub ise_post_transient: f64,
}

/// The shipped scenarios folder.
pub fn shipped_scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios")
}

/// The shipped thesis-table folder.
pub fn shipped_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/data")
}

/// Scenario name of an axis.
pub fn axis_name(a: Axis) -> &'static str {
    match a {
        Axis::Pitch => "pitch",
        Axis::Yaw => "yaw",
    }
}

/// Table 5.1's experiments: each axis, each controller, each estimator, at nominal noise.
pub fn table_5_1_experiments(estimators: &[EstimatorKind]) -> Vec<Experiment> {
    let mut xs = Vec::new();
    for axis in [Axis::Pitch, Axis::Yaw] {
        for controller in CONTROLLERS {
            for estimator in estimators {
                xs.push(Experiment {
                    controller,
                    estimator: *estimator,
                    axis,
                    noise_r: NOMINAL_R,
                    noise_at_filter: false,
                });
            }
        }
    }
    xs
}

/// Table 5.2's experiments: each axis, each controller, each noise level, one estimator.
pub fn noise_sweep_experiments(estimator: EstimatorKind) -> Vec<Experiment> {
    let mut xs = Vec::new();
    for axis in [Axis::Pitch, Axis::Yaw] {
        for controller in CONTROLLERS {
            for noise_r in NOISE_LEVELS {
                xs.push(Experiment {
                    controller,
                    estimator,
                    axis,
                    noise_r,
                    noise_at_filter: true,
                });
            }
        }
    }
    xs
}

/// The scenario of an experiment: `step_<controller>.toml` in `dir`, the other axis held at
/// 0°, the estimator and the noise level set.
pub fn experiment_scenario(dir: &Path, x: &Experiment) -> Result<Scenario, FileError> {
    let mut sc = Scenario::load(&dir.join(format!("step_{}.toml", x.controller.as_str())))?;
    sc.file.estimator.kind = x.estimator;
    let hold = Trajectory::Constant { value_deg: 0.0 };
    match x.axis {
        Axis::Pitch => sc.file.trajectory.yaw = hold,
        Axis::Yaw => sc.file.trajectory.pitch = hold,
    }
    if x.noise_at_filter {
        let r = [x.noise_r; 4];
        sc.file.sensors.fused_noise_r_diag_deg2 = r;
        let e = &mut sc.file.estimator;
        for k in [&mut e.kf, &mut e.ekf, &mut e.ukf] {
            k.r_diag_deg2 = r;
        }
        e.accel.source = AccelSource::MeasuredRate;
        // R is all the measurement noise there is, so the filter's R matches it exactly.
        sc.file.sensors.imu.noise_scale = 0.0;
    } else {
        sc.file.sensors.imu.noise_scale = (x.noise_r / NOMINAL_R).sqrt();
    }
    Ok(sc)
}

/// Run one experiment: one run, or in Table 5.2's noise path the mean over seeds
/// 1 ..= [`NOISE_SEEDS`] of the ISEs (the step metrics of seed 1).
pub fn run_experiment(dir: &Path, x: &Experiment) -> Result<Outcome, ExperimentError> {
    let sc = experiment_scenario(dir, x)?;
    if !x.noise_at_filter {
        return run_one(&sc, x);
    }
    let mut mean = None::<Outcome>;
    for seed in 1..=NOISE_SEEDS {
        let mut s = sc.clone();
        s.file.seed = seed;
        let o = run_one(&s, x)?;
        let k = 1.0 / NOISE_SEEDS as f64;
        match &mut mean {
            None => {
                mean = Some(Outcome {
                    ise: o.ise * k,
                    ise_late: o.ise_late * k,
                    ise_post_transient: o.ise_post_transient * k,
                    ..o
                });
            }
            Some(m) => {
                m.ise += o.ise * k;
                m.ise_late += o.ise_late * k;
                m.ise_post_transient += o.ise_post_transient * k;
            }
        }
    }
    mean.ok_or_else(|| ExperimentError::Spec("no noise seeds".into()))
}

fn run_one(sc: &Scenario, x: &Experiment) -> Result<Outcome, ExperimentError> {
    let recs = run(sc, || {
        format!(
            "controller {}, estimator {}",
            x.controller.as_str(),
            x.estimator.as_str()
        )
    })?;
    let m = scenario_metrics(sc, &recs);
    let Some(am) = true_axis(&m, x.axis) else {
        return Err(ExperimentError::Spec(format!(
            "the run has no metrics for the {} axis",
            axis_name(x.axis)
        )));
    };
    let step = am.steps.first().copied();
    let t_step = step.map_or(0.0, |s| s.step_time_s);
    let ise_from = |from: f64| {
        let mut ise = 0.0;
        for w in recs.windows(2) {
            if w[0].t_s >= from {
                let e = match x.axis {
                    Axis::Pitch => w[0].reference.theta_rad - w[0].truth.theta_rad,
                    Axis::Yaw => w[0].reference.psi_rad - w[0].truth.psi_rad,
                };
                ise += e * e * (w[1].t_s - w[0].t_s);
            }
        }
        ise
    };
    Ok(Outcome {
        step,
        ise: am.ise,
        ise_late: ise_from(t_step + LATE_AFTER_STEP_S),
        ise_post_transient: ise_from(t_step + POST_TRANSIENT_AFTER_STEP_S),
    })
}

/// Run experiments in parallel (rayon), results in the same order.
pub fn run_experiments(dir: &Path, xs: &[Experiment]) -> Result<Vec<Outcome>, ExperimentError> {
    xs.par_iter().map(|x| run_experiment(dir, x)).collect()
}

/// A thesis table (CSV) as rows of cells, keyed by their first `key_cols` cells.
#[derive(Debug, Clone)]
pub struct ThesisTable {
    rows: Vec<(Vec<String>, Vec<String>)>,
}

impl ThesisTable {
    /// Read a thesis table whose first `key_cols` columns identify a row.
    pub fn read(path: &Path, key_cols: usize) -> Result<Self, FileError> {
        let t = crate::files::TextTable::read(path)?;
        let rows = t
            .rows
            .into_iter()
            .map(|(_, mut cells)| {
                let rest = cells.split_off(key_cols.min(cells.len()));
                (cells, rest)
            })
            .collect();
        Ok(Self { rows })
    }

    /// The cells after the key of the row whose key is `key`.
    pub fn row(&self, key: &[&str]) -> Option<&[String]> {
        self.rows
            .iter()
            .find(|(k, _)| k.iter().map(String::as_str).eq(key.iter().copied()))
            .map(|(_, v)| v.as_slice())
    }
}

/// A settling time in the Markdown table: two decimals, or "not settled".
fn settled(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.2}"))
        .unwrap_or_else(|| "not settled".into())
}

fn fmt_opt(v: Option<f64>, prec: usize) -> String {
    v.map(|x| format!("{x:.prec$}")).unwrap_or_default()
}

/// Table 5.1: run the step experiments for `estimators` and write them in `format` (the
/// Markdown form beside the thesis's numbers from `data/table_5_1_step_metrics.csv`).
pub fn table_5_1(
    scenarios: &Path,
    data: &Path,
    estimators: &[EstimatorKind],
    format: TableFormat,
) -> Result<String, ExperimentError> {
    let xs = table_5_1_experiments(estimators);
    let outs = run_experiments(scenarios, &xs)?;
    let thesis = ThesisTable::read(&data.join("table_5_1_step_metrics.csv"), 3)?;
    Ok(format_table_5_1(&xs, &outs, &thesis, format))
}

/// Write Table 5.1 rows (experiments and their outcomes, same order).
pub fn format_table_5_1(
    xs: &[Experiment],
    outs: &[Outcome],
    thesis: &ThesisTable,
    format: TableFormat,
) -> String {
    let mut out = String::new();
    match format {
        TableFormat::Csv => {
            let _ = writeln!(out, "axis,controller,estimator,overshoot_pct,peak_time_s,settling_time_s,steady_state_error_deg,settling_time_about_r_s");
            for (x, o) in xs.iter().zip(outs) {
                let s = o.step;
                let _ = writeln!(
                    out,
                    "{},{},{},{},{},{},{},{}",
                    axis_name(x.axis),
                    x.controller.as_str(),
                    x.estimator.as_str(),
                    fmt_opt(s.map(|s| s.overshoot_pct), 2),
                    fmt_opt(s.map(|s| s.peak_time_s), 3),
                    // The thesis's columns, its convention (about the final value, SPEC §11);
                    // the one about r (SPEC §8) appended.
                    fmt_opt(s.and_then(|s| s.settling_time_final_s), 3),
                    fmt_opt(s.map(|s| s.steady_state_error_deg), 3),
                    fmt_opt(s.and_then(|s| s.settling_time_s), 3),
                );
            }
        }
        TableFormat::Markdown => {
            let _ = writeln!(out, "| axis | controller | estimator (ours; thesis: kf, else ekf) | overshoot % (ours / thesis) | peak time s | settling time s (2 % about the final value, the thesis's convention) | steady-state error ° | settling time s (2 % about r, SPEC §8) |");
            let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
            for (x, o) in xs.iter().zip(outs) {
                let s = o.step;
                // The thesis has KF and EKF rows only (no LQR): other estimators are shown
                // beside its EKF numbers.
                let th_est = match x.estimator {
                    EstimatorKind::Kf => "kf",
                    _ => "ekf",
                };
                let th = thesis.row(&[axis_name(x.axis), x.controller.as_str(), th_est]);
                let t = |i: usize| {
                    th.and_then(|r| r.get(i))
                        .cloned()
                        .unwrap_or_else(|| "—".into())
                };
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} / {} | {} / {} | {} / {} | {} / {} | {} |",
                    axis_name(x.axis),
                    x.controller.as_str(),
                    x.estimator.as_str(),
                    fmt_opt(s.map(|s| s.overshoot_pct), 1),
                    t(0),
                    fmt_opt(s.map(|s| s.peak_time_s), 2),
                    t(1),
                    settled(s.and_then(|s| s.settling_time_final_s)),
                    t(2),
                    fmt_opt(s.map(|s| s.steady_state_error_deg), 2),
                    t(3),
                    // About r a steady-state error wider than the band never settles; say
                    // why rather than "not settled" beside a thesis number (SPEC §11).
                    s.and_then(|s| s.settling_time_s)
                        .map_or_else(|| "e_ss > band".to_string(), |v| format!("{v:.2}")),
                );
            }
        }
    }
    out
}

/// The one estimator of Table 5.2 for a requested set: the thesis's EKF when more than one
/// (or none) is asked for.
pub fn noise_sweep_estimator(estimators: &[EstimatorKind]) -> EstimatorKind {
    match estimators {
        [one] => *one,
        _ => EstimatorKind::Ekf,
    }
}

/// Table 5.2: ISE against the noise level R for every controller with `estimator` in the
/// loop, in `format` (Markdown: beside `data/table_5_2_ise_vs_r.csv`).
pub fn noise_sweep(
    scenarios: &Path,
    data: &Path,
    estimator: EstimatorKind,
    format: TableFormat,
) -> Result<String, ExperimentError> {
    let xs = noise_sweep_experiments(estimator);
    let outs = run_experiments(scenarios, &xs)?;
    let thesis = ThesisTable::read(&data.join("table_5_2_ise_vs_r.csv"), 3)?;
    Ok(format_noise_sweep(&xs, &outs, &thesis, estimator, format))
}

/// ISE(R)/ISE(0.1) of row `i` of a noise sweep, against the first level of the same axis and
/// controller (the rows come grouped by axis and controller, levels in order).
fn ratio_to_first(xs: &[Experiment], vals: &[Option<f64>], i: usize) -> Option<f64> {
    let x = xs[i];
    let first = (0..=i).find(|&j| xs[j].axis == x.axis && xs[j].controller == x.controller)?;
    let (v, v0) = (vals[i]?, vals[first]?);
    (v0 > 0.0).then(|| v / v0)
}

/// Write Table 5.2 rows: ISE over the post-transient window, its ratio to the first level
/// (R = 0.1), beside the thesis's ISE and ratio where it has them.
pub fn format_noise_sweep(
    xs: &[Experiment],
    outs: &[Outcome],
    thesis: &ThesisTable,
    estimator: EstimatorKind,
    format: TableFormat,
) -> String {
    let ours: Vec<Option<f64>> = outs.iter().map(|o| Some(o.ise_post_transient)).collect();
    let theirs: Vec<Option<f64>> = xs
        .iter()
        .map(|x| {
            thesis
                .row(&[
                    axis_name(x.axis),
                    x.controller.as_str(),
                    &format!("{}", x.noise_r),
                ])
                .and_then(|v| v.first())
                .and_then(|c| c.parse().ok())
        })
        .collect();
    let cell = |v: Option<f64>, prec: usize| v.map_or_else(String::new, |v| format!("{v:.prec$}"));
    let mut out = String::new();
    match format {
        TableFormat::Csv => {
            let _ = writeln!(
                out,
                "axis,controller,r,ise,ise_ratio,thesis_ise,thesis_ise_ratio,ise_whole_run"
            );
            for (i, (x, o)) in xs.iter().zip(outs).enumerate() {
                let _ = writeln!(
                    out,
                    "{},{},{},{:.6e},{},{},{},{:.6e}",
                    axis_name(x.axis),
                    x.controller.as_str(),
                    x.noise_r,
                    o.ise_post_transient,
                    cell(ratio_to_first(xs, &ours, i), 3),
                    theirs[i].map_or_else(String::new, |v| format!("{v}")),
                    cell(ratio_to_first(xs, &theirs, i), 3),
                    o.ise,
                );
            }
        }
        TableFormat::Markdown => {
            let _ = writeln!(out,
                "| axis | controller | R [deg², (deg/s)²] | ISE rad²·s from {POST_TRANSIENT_AFTER_STEP_S} s after the step (ours, estimator {}) | ISE(R)/ISE(0.1) ours / thesis | ISE (thesis) | ISE, whole run (ours) |",
                estimator.as_str()
            );
            let _ = writeln!(out, "|---|---|---|---|---|---|---|");
            for (i, (x, o)) in xs.iter().zip(outs).enumerate() {
                let dash = |s: String| if s.is_empty() { "—".to_string() } else { s };
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {:.3e} | {} / {} | {} | {:.4} |",
                    axis_name(x.axis),
                    x.controller.as_str(),
                    x.noise_r,
                    o.ise_post_transient,
                    dash(cell(ratio_to_first(xs, &ours, i), 2)),
                    dash(cell(ratio_to_first(xs, &theirs, i), 2)),
                    dash(theirs[i].map_or_else(String::new, |v| format!("{v}"))),
                    o.ise,
                );
            }
        }
    }
    out
}

/// The files `dtras figures` writes beside the figures: Tables 5.1 (KF and EKF) and 5.2
/// (EKF) as CSV and Markdown, as (file name, content), from the shipped assets.
pub fn thesis_table_files() -> Result<Vec<(String, String)>, ExperimentError> {
    let (dir, data) = (shipped_scenarios(), shipped_data());
    let both = [EstimatorKind::Kf, EstimatorKind::Ekf];
    let mut out = Vec::new();
    for (ext, f) in [("csv", TableFormat::Csv), ("md", TableFormat::Markdown)] {
        out.push((
            format!("table_5_1_step_metrics.{ext}"),
            table_5_1(&dir, &data, &both, f)?,
        ));
        out.push((
            format!("table_5_2_ise_vs_r.{ext}"),
            noise_sweep(&dir, &data, EstimatorKind::Ekf, f)?,
        ));
    }
    Ok(out)
}

/// `sc` once per controller of the chapter-5 figures, the EKF in the loop, each named
/// `<name> (<controller>)`.
pub fn controller_variants(sc: &Scenario) -> Vec<(ControllerKind, Scenario)> {
    CONTROLLERS
        .iter()
        .map(|k| {
            let mut v = sc.clone();
            v.file.controller.kind = *k;
            v.file.estimator.kind = EstimatorKind::Ekf;
            v.file.name = format!("{} ({})", sc.file.name, k.as_str());
            (*k, v)
        })
        .collect()
}
