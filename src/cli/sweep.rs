//! `dtras sweep SCENARIO (--grid "PATH=v1,v2,…")… | --random N --vary "PATH=lo..hi"…
//! [--seed S] --out FILE.csv`: runs variations of a scenario in parallel on all cores
//! (rayon) with a progress bar and writes one CSV row of metrics per run.
//!
//! PATH syntax (docs/control.md):
//! - `params.NAME`: a scale factor on the parameter's value (`params.k_p=0.5,1,2` runs with
//!   half, the same and twice the friction of the scenario's parameter file);
//! - any other dotted path: the scenario TOML key, set to the value
//!   (`controller.cfsf.pitch_down.k_p_per_s=2,3,4`, `sensors.imu.noise_scale=0.5,1`,
//!   `seed=1,2,3`). Values parse as integer, float, `true`/`false`, else string.
//!
//! `--grid` specs multiply (cartesian product). `--random N` draws N runs; each `--vary` is
//! `PATH=lo..hi` (uniform) or `PATH=v1,v2,…` (one of them), seeded by `--seed` (default 0).

use anyhow::{bail, Context};
use clap::Args;
use dtras::metrics::{self, Signal};
use dtras::scenario::Scenario;
use dtras::sim;
use dtras::trajectory::Axis;
use indicatif::{ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `dtras sweep`.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// Base scenario TOML.
    pub scenario: PathBuf,
    /// Grid axis `PATH=v1,v2,…` (repeatable; all combinations run).
    #[arg(long)]
    pub grid: Vec<String>,
    /// Number of random runs (with --vary).
    #[arg(long)]
    pub random: Option<usize>,
    /// Random variation `PATH=lo..hi` or `PATH=v1,v2,…` (repeatable; with --random).
    #[arg(long)]
    pub vary: Vec<String>,
    /// Seed of the random draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output CSV.
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// A value to set.
#[derive(Debug, Clone, PartialEq)]
enum Value {
    Num(f64),
    Int(i64),
    Bool(bool),
    Str(String),
}

impl Value {
    fn parse(s: &str) -> Self {
        let s = s.trim();
        if let Ok(i) = s.parse::<i64>() {
            Value::Int(i)
        } else if let Ok(f) = s.parse::<f64>() {
            Value::Num(f)
        } else if s == "true" || s == "false" {
            Value::Bool(s == "true")
        } else {
            Value::Str(s.trim_matches('"').to_string())
        }
    }
    fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Num(f) => Some(*f),
            Value::Int(i) => Some(*i as f64),
            _ => None,
        }
    }
    fn to_toml(&self, existing: Option<&toml::Value>) -> toml::Value {
        match self {
            // An integer written where the file has a float stays a float (gains).
            Value::Int(i) if matches!(existing, Some(toml::Value::Float(_)) | None) => {
                toml::Value::Float(*i as f64)
            }
            Value::Int(i) => toml::Value::Integer(*i),
            Value::Num(f) => toml::Value::Float(*f),
            Value::Bool(b) => toml::Value::Boolean(*b),
            Value::Str(s) => toml::Value::String(s.clone()),
        }
    }
    fn csv(&self) -> String {
        match self {
            Value::Num(f) => format!("{f}"),
            Value::Int(i) => format!("{i}"),
            Value::Bool(b) => format!("{b}"),
            Value::Str(s) => s.clone(),
        }
    }
}

/// `PATH=…` split into path and value text.
fn split_spec(spec: &str) -> anyhow::Result<(String, String)> {
    let (p, v) = spec
        .split_once('=')
        .with_context(|| format!("`{spec}`: expected PATH=VALUES"))?;
    let p = p.trim();
    if p.is_empty() || p.split('.').any(str::is_empty) {
        bail!("`{spec}`: empty path segment");
    }
    Ok((p.to_string(), v.trim().to_string()))
}

fn parse_list(path: &str, v: &str) -> anyhow::Result<Vec<Value>> {
    let vals: Vec<Value> = v
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(Value::parse)
        .collect();
    if vals.is_empty() {
        bail!("`{path}`: no values");
    }
    Ok(vals)
}

/// One random variation.
enum Vary {
    Range(f64, f64),
    Choice(Vec<Value>),
}

/// Set `path` in a TOML table, creating intermediate tables.
fn set_path(root: &mut toml::Table, path: &str, v: &Value) -> anyhow::Result<()> {
    let parts: Vec<&str> = path.split('.').collect();
    let (last, init) = parts.split_last().context("empty path")?;
    let mut t = root;
    for p in init {
        let entry = t
            .entry((*p).to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .with_context(|| format!("`{path}`: `{p}` is not a table"))?;
    }
    let new = v.to_toml(t.get(*last));
    t.insert((*last).to_string(), new);
    Ok(())
}

/// Change one section of the already loaded scenario (no re-reading of the scenario and
/// parameter files: the fast path for gains, estimator and sensor settings).
fn section_variant(base: &Scenario, keys: &[&(String, Value)]) -> anyhow::Result<Scenario> {
    fn edit<T: serde::Serialize + serde::de::DeserializeOwned>(
        sec: &T,
        name: &str,
        keys: &[&(String, Value)],
    ) -> anyhow::Result<Option<T>> {
        let mine: Vec<_> = keys
            .iter()
            .filter(|(p, _)| p.split('.').next() == Some(name))
            .collect();
        if mine.is_empty() {
            return Ok(None);
        }
        let mut root = toml::Table::new();
        root.insert(
            name.to_string(),
            toml::Value::try_from(sec).with_context(|| format!("writing `{name}`"))?,
        );
        for (p, v) in mine {
            set_path(&mut root, p, v)?;
        }
        let val = root.remove(name).context("section vanished")?;
        Ok(Some(val.try_into().map_err(|e: toml::de::Error| {
            anyhow::anyhow!("`{name}`: {}", e.message())
        })?))
    }
    let mut sc = base.clone();
    if let Some(c) = edit(&base.file.controller, "controller", keys)? {
        sc.file.controller = c;
        sc.file
            .controller
            .load_files(&base.base_dir())
            .map_err(|(line, f, r)| anyhow::anyhow!("controller.{f} (line {line}): {r}"))?;
    }
    if let Some(e) = edit(&base.file.estimator, "estimator", keys)? {
        sc.file.estimator = e;
    }
    if let Some(s) = edit(&base.file.sensors, "sensors", keys)? {
        sc.file.sensors = s;
    }
    if let Some(m) = edit(&base.file.metrics, "metrics", keys)? {
        sc.file.metrics = m;
    }
    sc.file
        .validate()
        .map_err(|(f, r)| anyhow::anyhow!("field `{f}`: {r}"))?;
    Ok(sc)
}

/// Build the scenario of one run.
fn variant(
    base_text: &str,
    base: &Scenario,
    path: &Path,
    set: &[(String, Value)],
) -> anyhow::Result<Scenario> {
    let (params, keys): (Vec<_>, Vec<_>) = set.iter().partition(|(p, _)| p.starts_with("params."));
    let fast = keys.iter().all(|(p, _)| {
        matches!(
            p.split('.').next(),
            Some("controller" | "estimator" | "sensors" | "metrics")
        ) && p.contains('.')
    });
    let mut sc = if keys.is_empty() {
        base.clone()
    } else if fast {
        section_variant(base, &keys)?
    } else {
        let mut t: toml::Table = toml::from_str(base_text).context("parsing scenario")?;
        for (p, v) in &keys {
            set_path(&mut t, p, v)?;
        }
        let text = toml::to_string(&t).context("writing scenario")?;
        // The text is our re-serialisation, so its line numbers mean nothing to the user:
        // report the field and the reason only.
        Scenario::from_toml_str(&text, path).map_err(|e| match e {
            dtras::scenario::ScenarioError::Invalid { field, reason, .. } => {
                anyhow::anyhow!("field `{field}`: {reason}")
            }
            other => anyhow::anyhow!("{other}"),
        })?
    };
    for (p, v) in params {
        let name = &p["params.".len()..];
        let f = v
            .as_f64()
            .with_context(|| format!("`{p}`: a scale factor must be a number"))?;
        let par = sc
            .params
            .scalar_mut(name)
            .with_context(|| format!("`{p}`: no scalar parameter `{name}`"))?;
        par.value *= f;
    }
    if let Err((f, r)) = sc.params.validate() {
        bail!("parameters after scaling: {f}: {r}");
    }
    Ok(sc)
}

/// Metric columns of a row.
const METRIC_COLUMNS: [&str; 16] = [
    "pitch_overshoot_pct",
    "pitch_peak_time_s",
    "pitch_settling_time_s",
    "pitch_steady_state_error_deg",
    "pitch_ise",
    "pitch_iae",
    "pitch_max_error_late_deg",
    "yaw_overshoot_pct",
    "yaw_peak_time_s",
    "yaw_settling_time_s",
    "yaw_steady_state_error_deg",
    "yaw_ise",
    "yaw_iae",
    "yaw_max_error_late_deg",
    "control_effort",
    "energy_j",
];

fn metrics_row(sc: &Scenario) -> anyhow::Result<Vec<String>> {
    let recs = sim::run_scenario(sc).map_err(|e| anyhow::anyhow!("{e}"))?;
    let enc = &sc.file.sensors.encoders;
    let m = metrics::run_metrics(
        &recs,
        [&sc.file.trajectory.pitch, &sc.file.trajectory.yaw],
        sc.file.metrics.settle_band_pct,
        [enc.pitch_rad_per_count(), enc.yaw_rad_per_count()],
    );
    let mut row = Vec::with_capacity(METRIC_COLUMNS.len());
    for axis in [Axis::Pitch, Axis::Yaw] {
        let am = m
            .axes
            .iter()
            .find(|a| a.axis == axis && a.signal == Signal::True)
            .context("missing axis metrics")?;
        let s = am.steps.first();
        let f = |v: Option<f64>| v.map(|x| format!("{x:.6}")).unwrap_or_default();
        row.push(f(s.map(|s| s.overshoot_pct)));
        row.push(f(s.map(|s| s.peak_time_s)));
        row.push(f(s.and_then(|s| s.settling_time_s)));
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

/// One run's settings: (path, value) pairs.
type RunSet = Vec<(String, Value)>;

/// The varied paths and the runs: for each, the (path, value) pairs to apply.
fn plan(a: &SweepArgs) -> anyhow::Result<(Vec<String>, Vec<RunSet>)> {
    match (a.random, a.grid.is_empty()) {
        (Some(_), false) => bail!("use either --grid or --random/--vary, not both"),
        (None, true) => {
            bail!("nothing to vary: give --grid PATH=v1,v2 or --random N --vary PATH=lo..hi")
        }
        (None, false) => {
            let mut axes = Vec::new();
            for g in &a.grid {
                let (p, v) = split_spec(g)?;
                let vals = parse_list(&p, &v)?;
                axes.push((p, vals));
            }
            let names: Vec<String> = axes.iter().map(|(p, _)| p.clone()).collect();
            let mut runs: Vec<RunSet> = vec![Vec::new()];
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
            Ok((names, runs))
        }
        (Some(n), true) => {
            if a.vary.is_empty() {
                bail!("--random needs at least one --vary PATH=lo..hi");
            }
            let mut vs = Vec::new();
            for s in &a.vary {
                let (p, v) = split_spec(s)?;
                let vary = if let Some((lo, hi)) = v.split_once("..") {
                    let lo: f64 = lo
                        .trim()
                        .parse()
                        .with_context(|| format!("`{s}`: bad lower bound"))?;
                    let hi: f64 = hi
                        .trim()
                        .parse()
                        .with_context(|| format!("`{s}`: bad upper bound"))?;
                    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                        bail!("`{s}`: need finite lo ≤ hi");
                    }
                    Vary::Range(lo, hi)
                } else {
                    Vary::Choice(parse_list(&p, &v)?)
                };
                vs.push((p, vary));
            }
            let names = vs.iter().map(|(p, _)| p.clone()).collect();
            let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
            let runs = (0..n)
                .map(|_| {
                    vs.iter()
                        .map(|(p, v)| {
                            let val = match v {
                                Vary::Range(lo, hi) => Value::Num(if hi > lo {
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
            Ok((names, runs))
        }
    }
}

/// Run the command.
pub fn run(a: SweepArgs) -> anyhow::Result<()> {
    let base = Scenario::load(&a.scenario)
        .with_context(|| format!("loading scenario {}", a.scenario.display()))?;
    // Paths are set on the scenario with every default written out, so a partial gain set
    // (one field of `controller.cfsf.pitch_down`) keeps the others.
    let text = base.to_toml_string();
    let (names, runs) = plan(&a)?;
    let pool = {
        let mut b = rayon::ThreadPoolBuilder::new();
        if let Some(j) = a.jobs {
            b = b.num_threads(j.max(1));
        }
        b.build().context("starting worker threads")?
    };
    let pb = ProgressBar::new(runs.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let rows: Vec<Result<Vec<String>, String>> = pool.install(|| {
        runs.par_iter()
            .map(|set| {
                let r = variant(&text, &base, &a.scenario, set)
                    .and_then(|sc| metrics_row(&sc))
                    .map_err(|e| format!("{e:#}"));
                pb.inc(1);
                r
            })
            .collect()
    });
    pb.finish_and_clear();
    let failed = rows.iter().filter(|r| r.is_err()).count();
    super::write_atomic(&a.out, |w| {
        let mut header = vec!["run".to_string()];
        header.extend(names.iter().cloned());
        header.extend(METRIC_COLUMNS.iter().map(|s| s.to_string()));
        header.push("error".into());
        writeln!(w, "{}", header.join(","))?;
        for (i, (set, row)) in runs.iter().zip(&rows).enumerate() {
            let mut cells = vec![i.to_string()];
            cells.extend(set.iter().map(|(_, v)| v.csv()));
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
    })?;
    eprintln!(
        "{} runs ({} failed) written to {}",
        runs.len(),
        failed,
        a.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_specs_multiply() {
        let a = SweepArgs {
            scenario: PathBuf::new(),
            grid: vec!["a.b=1,2,3".into(), "params.k_p=0.5,2".into()],
            random: None,
            vary: vec![],
            seed: 0,
            out: PathBuf::new(),
            jobs: None,
        };
        let (names, runs) = plan(&a).unwrap();
        assert_eq!(names, vec!["a.b", "params.k_p"]);
        assert_eq!(runs.len(), 6);
        assert_eq!(runs[5][0].1, Value::Int(3));
        assert_eq!(runs[5][1].1, Value::Int(2));
    }

    #[test]
    fn set_path_creates_tables_and_keeps_floats() {
        let mut t: toml::Table = toml::from_str("[controller]\nkind = \"cfsf\"\n").unwrap();
        set_path(
            &mut t,
            "controller.cfsf.pitch_down.k_p_per_s",
            &Value::Int(3),
        )
        .unwrap();
        let v = &t["controller"]["cfsf"]["pitch_down"]["k_p_per_s"];
        assert_eq!(v.as_float(), Some(3.0));
    }
}
