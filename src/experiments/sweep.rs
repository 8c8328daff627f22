//! Sweeps: variations of one scenario, each a set of dotted-path overrides, run in parallel,
//! one row of metrics per run.
//!
//! PATH syntax (docs/control.md):
//! - `params.NAME`: a scale factor on the parameter's value (`params.k_p=0.5,1,2` runs with
//!   half, the same and twice the friction of the scenario's parameter file);
//! - any other dotted path: the scenario TOML key, set to the value
//!   (`controller.cfsf.pitch_down.k_p_per_s=2,3,4`, `sensors.imu.noise_scale=0.5,1`,
//!   `seed=1,2,3`). Values parse as integer, float, `true`/`false`, else string.
//!
//! Grid specs multiply (cartesian product); random plans draw each varied path uniformly
//! from `lo..hi` or from a list, seeded. Every varied path is checked against the scenario's
//! schema before any run starts ([`check_paths`]); a value out of range fails only its run.
//!
//! Must not: print, parse command lines.

use super::{scenario_metrics, true_axis, ExperimentError};
use crate::scenario::{OverrideValue, Scenario};
use crate::trajectory::Axis;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::io::Write;

/// One run's settings: (dotted path, value) pairs, applied in order.
pub type RunSettings = Vec<(String, OverrideValue)>;

/// The varied paths and, for each run, the values it sets.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPlan {
    /// The varied paths (the CSV's setting columns), in spec order.
    pub paths: Vec<String>,
    /// One entry per run.
    pub runs: Vec<RunSettings>,
}

/// `PATH=…` split into path and value text.
fn split_spec(spec: &str) -> Result<(String, String), ExperimentError> {
    let bad = |why: &str| ExperimentError::Spec(format!("`{spec}`: {why}"));
    let (p, v) = spec
        .split_once('=')
        .ok_or_else(|| bad("expected PATH=VALUES"))?;
    let p = p.trim();
    if p.is_empty() || p.split('.').any(|s| s.trim().is_empty()) {
        return Err(bad("empty path segment"));
    }
    Ok((p.to_string(), v.trim().to_string()))
}

fn parse_list(spec: &str, v: &str) -> Result<Vec<OverrideValue>, ExperimentError> {
    let vals: Vec<OverrideValue> = v
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(OverrideValue::parse)
        .collect();
    if vals.is_empty() {
        return Err(ExperimentError::Spec(format!("`{spec}`: no values")));
    }
    Ok(vals)
}

/// One random variation.
enum Vary {
    Range(f64, f64),
    Choice(Vec<OverrideValue>),
}

impl SweepPlan {
    /// Every combination of the grid specs `PATH=v1,v2,…`.
    pub fn grid(specs: &[String]) -> Result<Self, ExperimentError> {
        if specs.is_empty() {
            return Err(ExperimentError::Spec(
                "nothing to vary: give at least one PATH=v1,v2".into(),
            ));
        }
        let mut axes = Vec::new();
        for g in specs {
            let (p, v) = split_spec(g)?;
            let vals = parse_list(g, &v)?;
            axes.push((p, vals));
        }
        let paths = axes.iter().map(|(p, _)| p.clone()).collect();
        let mut runs: Vec<RunSettings> = vec![Vec::new()];
        for (p, vals) in &axes {
            let mut next = Vec::with_capacity(runs.len() * vals.len());
            for r in &runs {
                for v in vals {
                    let mut r2 = r.clone();
                    r2.push((p.clone(), v.clone()));
                    next.push(r2);
                }
            }
            runs = next;
        }
        Ok(Self { paths, runs })
    }

    /// `n` runs drawing each `PATH=lo..hi` (uniform) or `PATH=v1,v2,…` (one of them), seeded.
    pub fn random(n: usize, specs: &[String], seed: u64) -> Result<Self, ExperimentError> {
        if specs.is_empty() {
            return Err(ExperimentError::Spec(
                "a random sweep needs at least one PATH=lo..hi".into(),
            ));
        }
        let mut vs = Vec::new();
        for s in specs {
            let (p, v) = split_spec(s)?;
            let vary = if let Some((lo, hi)) = v.split_once("..") {
                let num = |t: &str, which: &str| {
                    t.trim().parse::<f64>().map_err(|_| {
                        ExperimentError::Spec(format!("`{s}`: bad {which} bound `{}`", t.trim()))
                    })
                };
                let (lo, hi) = (num(lo, "lower")?, num(hi, "upper")?);
                if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                    return Err(ExperimentError::Spec(format!("`{s}`: need finite lo ≤ hi")));
                }
                Vary::Range(lo, hi)
            } else {
                Vary::Choice(parse_list(s, &v)?)
            };
            vs.push((p, vary));
        }
        let paths = vs.iter().map(|(p, _)| p.clone()).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let runs = (0..n)
            .map(|_| {
                vs.iter()
                    .map(|(p, v)| {
                        let val = match v {
                            Vary::Range(lo, hi) => OverrideValue::Float(if hi > lo {
                                rng.random_range(*lo..*hi)
                            } else {
                                *lo
                            }),
                            Vary::Choice(c) => c[rng.random_range(0..c.len())].clone(),
                        };
                        (p.clone(), val)
                    })
                    .collect()
            })
            .collect();
        Ok(Self { paths, runs })
    }
}

/// The scenario of one run: `base` with every setting applied in order (`params.NAME` scales
/// the base value; see the module doc).
pub fn variant(base: &Scenario, set: &RunSettings) -> Result<Scenario, ExperimentError> {
    let mut sc = base.clone();
    for (path, v) in set {
        sc = match path.strip_prefix("params.") {
            Some(name) => {
                let f = v.as_f64().ok_or_else(|| {
                    ExperimentError::Spec(format!(
                        "`{path}`: a parameter's scale factor must be a number, got `{v}`"
                    ))
                })?;
                let value = sc
                    .params
                    .scalars()
                    .iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, p)| p.value * f)
                    // An unknown name: let with_override report it with the known ones.
                    .unwrap_or(f);
                sc.with_override(path, &OverrideValue::Float(value))?
            }
            None => sc.with_override(path, v)?,
        };
    }
    Ok(sc)
}

/// Check every varied path against the base scenario's schema before anything runs: a path
/// that names no setting stops the sweep (values out of range are each run's own error).
pub fn check_paths(base: &Scenario, plan: &SweepPlan) -> Result<(), ExperimentError> {
    let Some(first) = plan.runs.first() else {
        return Ok(());
    };
    for (path, sample) in first {
        // `params.NAME` is a scale factor: any number checks the name.
        base.check_override_path(path, sample)?;
    }
    Ok(())
}

/// Every run's scenario, or why its settings are invalid (one line naming the field).
pub fn variants(base: &Scenario, plan: &SweepPlan) -> Vec<Result<Scenario, String>> {
    plan.runs
        .iter()
        .map(|set| variant(base, set).map_err(|e| e.to_string()))
        .collect()
}

/// Metric columns of a sweep row.
pub const METRIC_COLUMNS: [&str; 18] = [
    "pitch_overshoot_pct",
    "pitch_peak_time_s",
    "pitch_settling_time_s",
    "pitch_settling_time_final_s",
    "pitch_steady_state_error_deg",
    "pitch_ise",
    "pitch_iae",
    "pitch_max_error_late_deg",
    "yaw_overshoot_pct",
    "yaw_peak_time_s",
    "yaw_settling_time_s",
    "yaw_settling_time_final_s",
    "yaw_steady_state_error_deg",
    "yaw_ise",
    "yaw_iae",
    "yaw_max_error_late_deg",
    "control_effort",
    "energy_j",
];

/// Run a scenario and format its [`METRIC_COLUMNS`] cells.
pub fn metrics_row(sc: &Scenario) -> Result<Vec<String>, ExperimentError> {
    let recs = super::run(sc, || format!("scenario {}", sc.file.name))?;
    let m = scenario_metrics(sc, &recs);
    let mut row = Vec::with_capacity(METRIC_COLUMNS.len());
    for axis in [Axis::Pitch, Axis::Yaw] {
        let Some(am) = true_axis(&m, axis) else {
            return Err(ExperimentError::Spec("missing axis metrics".into()));
        };
        let s = am.steps.first();
        let f = |v: Option<f64>| v.map(|x| format!("{x:.6}")).unwrap_or_default();
        row.push(f(s.map(|s| s.overshoot_pct)));
        row.push(f(s.map(|s| s.peak_time_s)));
        row.push(f(s.and_then(|s| s.settling_time_s)));
        row.push(f(s.and_then(|s| s.settling_time_final_s)));
        row.push(f(s.map(|s| s.steady_state_error_deg)));
        row.push(format!("{:.8}", am.ise));
        row.push(format!("{:.8}", am.iae));
        // Largest |r − y| over the second half of the run [deg] (the issue-4 criterion).
        let half = sc.file.duration_s / 2.0;
        let late = recs
            .iter()
            .filter(|r| r.t_s >= half)
            .map(|r| match axis {
                Axis::Pitch => (r.reference.theta_rad - r.truth.theta_rad).abs(),
                Axis::Yaw => (r.reference.psi_rad - r.truth.psi_rad).abs(),
            })
            .fold(0.0, f64::max);
        row.push(format!("{:.4}", late.to_degrees()));
    }
    row.push(format!("{:.3}", m.control_effort));
    row.push(format!("{:.3}", m.energy_j));
    Ok(row)
}

/// One run's result: its metric cells, or why it failed (one line).
pub type SweepRow = Result<Vec<String>, String>;

/// Run every valid scenario in parallel on the current rayon pool (an invalid one keeps its
/// error as its row); `on_done` is called after each.
pub fn run_all(scenarios: &[Result<Scenario, String>], on_done: impl Fn() + Sync) -> Vec<SweepRow> {
    scenarios
        .par_iter()
        .map(|sc| {
            let r = match sc {
                Ok(sc) => metrics_row(sc).map_err(|e| e.to_string()),
                Err(e) => Err(e.clone()),
            };
            on_done();
            r
        })
        .collect()
}

/// Each [`METRIC_COLUMNS`] entry with its finite values over the rows that ran (what the
/// histograms of a batch are made of).
pub fn metric_columns(rows: &[SweepRow]) -> Vec<(String, Vec<f64>)> {
    METRIC_COLUMNS
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let vals = rows
                .iter()
                .filter_map(|r| r.as_ref().ok())
                .filter_map(|cells| cells.get(i).and_then(|c| c.parse::<f64>().ok()))
                .filter(|v| v.is_finite())
                .collect();
            ((*name).to_string(), vals)
        })
        .collect()
}

/// Write the sweep CSV: `run`, the varied paths, [`METRIC_COLUMNS`], `error`.
pub fn write_csv(w: &mut dyn Write, plan: &SweepPlan, rows: &[SweepRow]) -> std::io::Result<()> {
    write_csv_shard(w, plan, rows, super::shard::Shard::ALL)
}

/// [`write_csv`] for one shard: `rows` are the results of the shard's runs
/// ([`super::shard::Shard::range`] of the plan), numbered with their global index; only shard
/// 1 writes the header, so the shards' files concatenate to the unsharded one.
pub fn write_csv_shard(
    w: &mut dyn Write,
    plan: &SweepPlan,
    rows: &[SweepRow],
    shard: super::shard::Shard,
) -> std::io::Result<()> {
    if shard.writes_header() {
        let mut header = vec!["run".to_string()];
        header.extend(plan.paths.iter().cloned());
        header.extend(METRIC_COLUMNS.iter().map(std::string::ToString::to_string));
        header.push("error".into());
        writeln!(w, "{}", header.join(","))?;
    }
    let range = shard.range(plan.runs.len());
    for (i, (set, row)) in plan.runs[range.clone()]
        .iter()
        .zip(rows)
        .enumerate()
        .map(|(k, x)| (range.start + k, x))
    {
        let mut cells = vec![i.to_string()];
        cells.extend(set.iter().map(|(_, v)| v.to_string()));
        match row {
            Ok(m) => {
                cells.extend(m.iter().cloned());
                cells.push(String::new());
            }
            Err(e) => {
                cells.extend(std::iter::repeat_n(String::new(), METRIC_COLUMNS.len()));
                cells.push(format!("\"{}\"", e.replace('"', "'")));
            }
        }
        writeln!(w, "{}", cells.join(","))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn base() -> Scenario {
        Scenario::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/step_cfsf.toml"),
        )
        .expect("shipped scenario loads")
    }

    #[test]
    fn grid_specs_multiply() {
        let plan = SweepPlan::grid(&["a.b=1,2,3".into(), "params.k_p=0.5,2".into()]).unwrap();
        assert_eq!(plan.paths, vec!["a.b", "params.k_p"]);
        assert_eq!(plan.runs.len(), 6);
        assert_eq!(plan.runs[5][0].1, OverrideValue::Int(3));
        assert_eq!(plan.runs[5][1].1, OverrideValue::Int(2));
    }

    #[test]
    fn params_paths_scale_the_base_value() {
        let b = base();
        let sc = variant(&b, &vec![("params.k_p".into(), OverrideValue::Int(2))]).expect("ok");
        assert_eq!(sc.params.k_p.value, 2.0 * b.params.k_p.value);
    }

    #[test]
    fn an_unknown_path_stops_the_sweep_before_any_run() {
        let b = base();
        let plan = SweepPlan::random(3, &["controller.cfsf.nope=1..2".into()], 0).unwrap();
        let e = check_paths(&b, &plan).expect_err("unknown path");
        let msg = e.to_string();
        assert!(
            msg.starts_with(
                "field `controller.cfsf.nope`: unknown setting: `controller.cfsf` has no `nope`"
            ),
            "{msg}"
        );
        let plan = SweepPlan::grid(&["params.nope=1,2".into()]).unwrap();
        assert!(check_paths(&b, &plan).is_err());
        // A value out of range is its run's error, not the sweep's.
        let plan = SweepPlan::grid(&["controller.cfsf.pitch_down.k_p_per_s=2,-1".into()]).unwrap();
        check_paths(&b, &plan).expect("known path");
        let v = variants(&b, &plan);
        assert!(v[0].is_ok());
        let e = v[1].as_ref().expect_err("negative gain");
        assert!(e.contains("controller.cfsf.pitch_down.k_p_per_s"), "{e}");
    }

    #[test]
    fn malformed_specs_say_which_and_why() {
        let e = SweepPlan::grid(&["noequals".into()]).expect_err("no =");
        assert_eq!(e.to_string(), "`noequals`: expected PATH=VALUES");
        let e = SweepPlan::random(2, &["seed=5..x".into()], 0).expect_err("bad bound");
        assert_eq!(e.to_string(), "`seed=5..x`: bad upper bound `x`");
    }
}
