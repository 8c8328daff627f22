//! Auto-tuning (issue 14 item 4, its command-line part): Nelder–Mead (argmin's) on the chosen
//! controller's gains, minimising a step-response cost averaged over Monte-Carlo draws of the
//! model parameters. Every evaluation runs the same draws (common random numbers), so the
//! cost is a deterministic function of the gains; the search works on ln(gain / default), so
//! every gain stays positive and moves by ratios.
//!
//! Cost of one run, each term relative to the defaults' run on the nominal model (so 1 per
//! term is "as good as the defaults"): for each stepping axis ISE + ½ overshoot (against at
//! least 5 %) + ½ settling time about the final value (unsettled: the window), then
//! 0.2 · control effort, plus 2 × the share of ticks with a motor at the duty ceiling.
//! After the search the tuned and the default gains are compared on fresh draws (another
//! seed): the share of draws on which the tuned gains cost less is reported.
//!
//! Must not: print, or change the scenario it was given.

use super::montecarlo::{self, MonteCarloSpec, DEFAULT_PARAMS};
use super::shard::Shard;
use super::sweep::{variant, RunSettings, SweepPlan};
use super::{scenario_metrics, true_axis, ExperimentError};
use crate::control::ControllerKind;
use crate::scenario::{OverrideValue, Scenario};
use crate::trajectory::Axis;
use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;

/// The gains tuned for each controller (dotted scenario paths).
pub fn gain_paths(kind: ControllerKind) -> Vec<String> {
    let cross = |pre: &str, groups: &[&str], names: &[&str]| -> Vec<String> {
        groups
            .iter()
            .flat_map(|g| names.iter().map(move |n| format!("{pre}.{g}.{n}")))
            .collect()
    };
    match kind {
        ControllerKind::Cfsf => cross(
            "controller.cfsf",
            &["pitch_down", "pitch_up", "yaw"],
            &["k_p_per_s", "k_v_per_s"],
        ),
        ControllerKind::Pid => cross(
            "controller.pid",
            &["pitch_down", "pitch_up", "yaw"],
            &["k_p_pct_per_deg", "k_i_pct_per_deg_s", "k_d_pct_per_dps"],
        ),
        ControllerKind::Lqr => cross(
            "controller.lqr",
            &["pitch", "yaw"],
            &["angle_deg", "rate_dps"],
        ),
        ControllerKind::Fuzzy => cross(
            "controller.fuzzy",
            &["pitch", "yaw"],
            &["edot_scale_per_dps", "k_out_pct", "rate_demand_per_s"],
        ),
        ControllerKind::OpenLoop => Vec::new(),
    }
}

/// What to tune and how hard.
#[derive(Debug, Clone, PartialEq)]
pub struct TuneSpec {
    /// The controller whose gains are tuned (the scenario's controller is set to it).
    pub controller: ControllerKind,
    /// Monte-Carlo draws per evaluation.
    pub draws: usize,
    /// Parameter spread of the draws [± %].
    pub spread_pct: f64,
    /// Seed of the draws (the fresh draws use seed + 1).
    pub seed: u64,
    /// Most Nelder–Mead iterations.
    pub max_iters: u64,
    /// Fresh draws for the before/after comparison.
    pub fresh_draws: usize,
}

/// What the search found.
#[derive(Debug, Clone, PartialEq)]
pub struct TuneResult {
    /// The tuned paths.
    pub paths: Vec<String>,
    /// The scenario's gains.
    pub initial: Vec<f64>,
    /// The tuned gains.
    pub tuned: Vec<f64>,
    /// Robust cost of the scenario's gains (1 per term ≈ the defaults on the nominal model).
    pub cost_initial: f64,
    /// Robust cost of the tuned gains.
    pub cost_tuned: f64,
    /// Cost evaluations (each runs every draw).
    pub evaluations: usize,
    /// Share of the fresh draws on which the tuned gains cost less than the scenario's.
    pub fresh_beaten_share: f64,
    /// Number of fresh draws.
    pub fresh_draws: usize,
}

/// How far a search has got (what a progress display shows).
#[derive(Debug, Clone, PartialEq)]
pub struct TuneProgress {
    /// Cost evaluations so far (each runs every draw).
    pub evaluations: usize,
    /// The lowest robust cost so far.
    pub best_cost: f64,
    /// Its gains (in the order of [`gain_paths`]).
    pub best_gains: Vec<f64>,
}

/// One run's metrics that enter the cost.
#[derive(Debug, Clone, Copy)]
struct RunCost {
    ise: [f64; 2],
    overshoot: [f64; 2],
    settling: [f64; 2],
    effort: f64,
    at_ceiling: f64,
    stepped: [bool; 2],
}

fn run_cost(sc: &Scenario) -> Result<RunCost, ExperimentError> {
    let recs = super::run(sc, || format!("scenario {}", sc.file.name))?;
    let m = scenario_metrics(sc, &recs);
    let mut c = RunCost {
        ise: [0.0; 2],
        overshoot: [0.0; 2],
        settling: [0.0; 2],
        effort: m.control_effort,
        at_ceiling: 0.0,
        stepped: [false; 2],
    };
    for (i, axis) in [Axis::Pitch, Axis::Yaw].into_iter().enumerate() {
        if let Some(am) = true_axis(&m, axis) {
            c.ise[i] = am.ise;
            if let Some(s) = am.steps.first() {
                c.stepped[i] = true;
                c.overshoot[i] = s.overshoot_pct;
                c.settling[i] = s.settling_time_final_s.unwrap_or(sc.file.duration_s);
            }
        }
    }
    let ceiling = sc.file.controller.duty_ceiling_pct - 1e-6;
    let hits = recs
        .iter()
        .filter(|r| r.duties.to_array().iter().any(|d| *d >= ceiling))
        .count();
    c.at_ceiling = hits as f64 / recs.len().max(1) as f64;
    Ok(c)
}

/// The cost of run `c` against `r`, the scenario's gains on the nominal model.
fn cost_of(c: &RunCost, r: &RunCost) -> f64 {
    let mut j = 0.0;
    for i in 0..2 {
        if r.ise[i] > 0.0 {
            j += c.ise[i] / r.ise[i];
        }
        if c.stepped[i] {
            j += 0.5 * c.overshoot[i] / r.overshoot[i].max(5.0);
            j += 0.5 * c.settling[i] / r.settling[i].max(0.1);
        }
    }
    if r.effort > 0.0 {
        j += 0.2 * c.effort / r.effort;
    }
    j + 2.0 * c.at_ceiling
}

/// The robust cost as argmin sees it: ln-gain vector → mean cost over the draws.
struct Problem<'a> {
    base: &'a Scenario,
    paths: &'a [String],
    initial: &'a [f64],
    draws: &'a [RunSettings],
    reference: RunCost,
    evaluations: std::sync::atomic::AtomicUsize,
    /// Lowest cost seen and its ln-gains.
    best: std::sync::Mutex<Option<(f64, Vec<f64>)>>,
    progress: &'a (dyn Fn(&TuneProgress) + Sync),
    cancel: &'a std::sync::atomic::AtomicBool,
}

impl Problem<'_> {
    fn gains(&self, x: &[f64]) -> Vec<f64> {
        self.initial
            .iter()
            .zip(x)
            .map(|(g, v)| g * v.exp())
            .collect()
    }

    /// Mean cost of `gains` over `draws`; a run that fails costs 1e3 (the search moves away).
    fn mean_cost(&self, gains: &[f64], draws: &[RunSettings]) -> Vec<f64> {
        draws
            .par_iter()
            .map(|d| {
                let mut set = d.clone();
                set.extend(
                    self.paths
                        .iter()
                        .zip(gains)
                        .map(|(p, g)| (p.clone(), OverrideValue::Float(*g))),
                );
                variant(self.base, &set)
                    .and_then(|sc| run_cost(&sc))
                    .map_or(1e3, |c| cost_of(&c, &self.reference))
            })
            .collect()
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Self::Param) -> Result<f64, argmin::core::Error> {
        use std::sync::atomic::Ordering;
        // Cancelled: no more runs; a huge cost lets Nelder–Mead run out its iterations at once
        // (an error from here would make argmin panic), and the caller reports the cancel.
        if self.cancel.load(Ordering::Relaxed) {
            return Ok(f64::MAX);
        }
        let evaluations = self.evaluations.fetch_add(1, Ordering::Relaxed) + 1;
        let gains = self.gains(x);
        let c = self.mean_cost(&gains, self.draws);
        let cost = c.iter().sum::<f64>() / c.len().max(1) as f64;
        let mut best = self
            .best
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if best.as_ref().is_none_or(|(b, _)| cost < *b) {
            *best = Some((cost, x.clone()));
            (self.progress)(&TuneProgress {
                evaluations,
                best_cost: cost,
                best_gains: gains,
            });
        }
        Ok(cost)
    }
}

/// The scenario's value of each of `paths` (gains: positive numbers).
pub fn current_gains(base: &Scenario, paths: &[String]) -> Result<Vec<f64>, ExperimentError> {
    let text = base.to_toml_string();
    let v: toml::Value = toml::from_str(&text)
        .map_err(|e| ExperimentError::Spec(format!("the scenario does not serialise: {e}")))?;
    paths
        .iter()
        .map(|p| {
            let mut node = &v;
            for seg in p.split('.') {
                node = node
                    .get(seg)
                    .ok_or_else(|| ExperimentError::Spec(format!("`{p}`: no such setting")))?;
            }
            node.as_float()
                .or_else(|| node.as_integer().map(|i| i as f64))
                .filter(|g| *g > 0.0)
                .ok_or_else(|| ExperimentError::Spec(format!("`{p}`: not a positive number")))
        })
        .collect()
}

/// `base` with `gains` at `paths` (the tuner's result applied; the controller kind set to the
/// paths' controller by the caller).
pub fn with_gains(
    base: &Scenario,
    paths: &[String],
    gains: &[f64],
) -> Result<Scenario, ExperimentError> {
    let set: RunSettings = paths
        .iter()
        .zip(gains)
        .map(|(p, g)| (p.clone(), OverrideValue::Float(*g)))
        .collect();
    variant(base, &set)
}

/// The Monte-Carlo plan of `draws` draws with `seed` the tuner runs on.
fn draw_plan(
    base: &Scenario,
    spec: &TuneSpec,
    draws: usize,
    seed: u64,
) -> Result<SweepPlan, ExperimentError> {
    montecarlo::plan(
        base,
        &MonteCarloSpec {
            draws,
            spread_pct: spec.spread_pct,
            params: DEFAULT_PARAMS.iter().map(|s| (*s).to_string()).collect(),
            seed,
        },
    )
}

/// The fresh draws the tuned gains are checked on: `spec.fresh_draws` with seed + 1.
fn fresh_plan(base: &Scenario, spec: &TuneSpec) -> Result<SweepPlan, ExperimentError> {
    draw_plan(
        base,
        spec,
        spec.fresh_draws.max(1),
        spec.seed.wrapping_add(1),
    )
}

/// One fresh draw of [`evaluate`]: the scenario's and the tuned gains' cost on it.
#[derive(Debug, Clone, PartialEq)]
pub struct DrawComparison {
    /// Global index of the draw (independent of the shard).
    pub run: usize,
    /// The draw's settings (parameter factors, then its seed), as in a sweep's CSV.
    pub settings: RunSettings,
    /// Cost of the scenario's gains.
    pub cost_before: f64,
    /// Cost of the tuned gains.
    pub cost_after: f64,
}

/// The tuner's before/after check of `tuned` (gains at [`gain_paths`] of `spec.controller`)
/// on the fresh draws of `spec`, only `shard`'s block of them: the check [`tune`] ends with,
/// sharded so that many fresh draws spread over a scheduler's tasks. Every draw keeps its
/// global index and seed, so the shards' rows concatenate to the unsharded ones.
pub fn evaluate(
    base: &Scenario,
    spec: &TuneSpec,
    tuned: &[f64],
    shard: Shard,
) -> Result<(SweepPlan, Vec<DrawComparison>), ExperimentError> {
    let paths = gain_paths(spec.controller);
    if tuned.len() != paths.len() {
        return Err(ExperimentError::Spec(format!(
            "{} tuned gains for the {} gains of {}",
            tuned.len(),
            paths.len(),
            spec.controller.as_str()
        )));
    }
    if let Some((p, g)) = paths
        .iter()
        .zip(tuned)
        .find(|(_, g)| !(g.is_finite() && **g > 0.0))
    {
        return Err(ExperimentError::Spec(format!(
            "`{p}` = {g}: not a positive number"
        )));
    }
    let mut base = base.clone();
    base.file.controller.kind = spec.controller;
    let initial = current_gains(&base, &paths)?;
    let plan = fresh_plan(&base, spec)?;
    let range = shard.range(plan.runs.len());
    let reference = run_cost(&base)?;
    let problem = Problem {
        base: &base,
        paths: &paths,
        initial: &initial,
        draws: &[],
        reference,
        evaluations: std::sync::atomic::AtomicUsize::new(0),
        best: std::sync::Mutex::new(None),
        progress: &|_| {},
        cancel: &std::sync::atomic::AtomicBool::new(false),
    };
    let block = &plan.runs[range.clone()];
    let before = problem.mean_cost(&initial, block);
    let after = problem.mean_cost(tuned, block);
    let rows = block
        .iter()
        .zip(before.into_iter().zip(after))
        .enumerate()
        .map(|(k, (set, (b, a)))| DrawComparison {
            run: range.start + k,
            settings: set.clone(),
            cost_before: b,
            cost_after: a,
        })
        .collect();
    Ok((plan, rows))
}

/// Write [`evaluate`]'s rows as CSV: `run`, the draw's settings, `cost_before`, `cost_after`;
/// the header only from the first shard (so the shards' files concatenate).
pub fn write_evaluation_csv(
    w: &mut dyn std::io::Write,
    plan: &SweepPlan,
    rows: &[DrawComparison],
    shard: Shard,
) -> std::io::Result<()> {
    if shard.writes_header() {
        let mut header = vec!["run".to_string()];
        header.extend(plan.paths.iter().cloned());
        header.extend(["cost_before".to_string(), "cost_after".to_string()]);
        writeln!(w, "{}", header.join(","))?;
    }
    for r in rows {
        let mut cells = vec![r.run.to_string()];
        cells.extend(r.settings.iter().map(|(_, v)| v.to_string()));
        cells.extend([r.cost_before.to_string(), r.cost_after.to_string()]);
        writeln!(w, "{}", cells.join(","))?;
    }
    Ok(())
}

/// The message of a search stopped by its cancel flag.
pub const CANCELLED: &str = "tuning cancelled";

/// Tune the gains of `spec.controller` on `base` (see the module doc).
pub fn tune(base: &Scenario, spec: &TuneSpec) -> Result<TuneResult, ExperimentError> {
    tune_with_progress(
        base,
        spec,
        &|_| {},
        &std::sync::atomic::AtomicBool::new(false),
    )
}

/// [`tune`], calling `progress` at every new best cost, and stopping with an error saying
/// [`CANCELLED`] once `cancel` is set (checked before each evaluation).
pub fn tune_with_progress(
    base: &Scenario,
    spec: &TuneSpec,
    progress: &(dyn Fn(&TuneProgress) + Sync),
    cancel: &std::sync::atomic::AtomicBool,
) -> Result<TuneResult, ExperimentError> {
    let paths = gain_paths(spec.controller);
    if paths.is_empty() {
        return Err(ExperimentError::Spec(format!(
            "{} has no gains to tune",
            spec.controller.as_str()
        )));
    }
    let mut base = base.clone();
    base.file.controller.kind = spec.controller;
    let initial = current_gains(&base, &paths)?;
    let mc = |draws: usize, seed: u64| draw_plan(&base, spec, draws, seed);
    let draws = mc(spec.draws, spec.seed)?.runs;
    let fresh = fresh_plan(&base, spec)?.runs;
    let reference = run_cost(&base)?;
    let problem = Problem {
        base: &base,
        paths: &paths,
        initial: &initial,
        draws: &draws,
        reference,
        evaluations: std::sync::atomic::AtomicUsize::new(0),
        best: std::sync::Mutex::new(None),
        progress,
        cancel,
    };
    let n = paths.len();
    let mut simplex = vec![vec![0.0; n]];
    for i in 0..n {
        let mut v = vec![0.0; n];
        v[i] = 0.3;
        simplex.push(v);
    }
    let cost_initial = problem
        .cost(&vec![0.0; n])
        .map_err(|e| ExperimentError::Spec(e.to_string()))?;
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-4)
        .map_err(|e| ExperimentError::Spec(e.to_string()))?;
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(spec.max_iters))
        .run()
        .map_err(|e| ExperimentError::Spec(format!("Nelder–Mead: {e}")))?;
    if cancel.load(std::sync::atomic::Ordering::Relaxed) {
        return Err(ExperimentError::Spec(CANCELLED.into()));
    }
    let problem = res
        .problem
        .problem
        .as_ref()
        .ok_or_else(|| ExperimentError::Spec("Nelder–Mead returned no problem".into()))?;
    let state = res.state();
    let best = state.best_param.clone().unwrap_or_else(|| vec![0.0; n]);
    let (tuned, cost_tuned) = if state.best_cost < cost_initial {
        (problem.gains(&best), state.best_cost)
    } else {
        (initial.clone(), cost_initial)
    };
    let before = problem.mean_cost(&initial, &fresh);
    let after = problem.mean_cost(&tuned, &fresh);
    let beaten = before.iter().zip(&after).filter(|(b, a)| a < b).count();
    Ok(TuneResult {
        evaluations: problem
            .evaluations
            .load(std::sync::atomic::Ordering::Relaxed),
        paths,
        initial,
        tuned,
        cost_initial,
        cost_tuned,
        fresh_beaten_share: beaten as f64 / fresh.len() as f64,
        fresh_draws: fresh.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn base() -> Scenario {
        Scenario::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/step_cfsf.toml"),
        )
        .expect("loads")
    }

    #[test]
    fn the_sharded_evaluation_is_the_tuners_fresh_check_and_concatenates() {
        let spec = TuneSpec {
            controller: ControllerKind::Cfsf,
            draws: 2,
            spread_pct: 10.0,
            seed: 3,
            max_iters: 3,
            fresh_draws: 5,
        };
        let r = tune(&base(), &spec).expect("tunes");
        let (plan, all) = evaluate(&base(), &spec, &r.tuned, Shard::ALL).expect("evaluates");
        assert_eq!(all.len(), 5);
        let beaten = all.iter().filter(|d| d.cost_after < d.cost_before).count();
        assert_eq!(beaten as f64 / 5.0, r.fresh_beaten_share);
        let mut whole = Vec::new();
        write_evaluation_csv(&mut whole, &plan, &all, Shard::ALL).expect("writes");
        let mut parts = Vec::new();
        for index in 1..=3 {
            let shard = Shard { index, count: 3 };
            let (plan, rows) = evaluate(&base(), &spec, &r.tuned, shard).expect("evaluates");
            write_evaluation_csv(&mut parts, &plan, &rows, shard).expect("writes");
        }
        assert_eq!(
            String::from_utf8(parts).expect("utf-8"),
            String::from_utf8(whole).expect("utf-8")
        );
        let bad = evaluate(&base(), &spec, &r.tuned[..2], Shard::ALL).expect_err("short");
        assert!(bad.to_string().contains("2 tuned gains for the 6"), "{bad}");
    }

    #[test]
    fn the_search_lowers_the_robust_cost_deterministically() {
        let spec = TuneSpec {
            controller: ControllerKind::Cfsf,
            draws: 3,
            spread_pct: 10.0,
            seed: 1,
            max_iters: 8,
            fresh_draws: 4,
        };
        let r = tune(&base(), &spec).expect("tunes");
        assert_eq!(r.paths.len(), 6);
        assert!(r.evaluations > r.paths.len(), "{}", r.evaluations);
        assert!(
            r.cost_tuned < r.cost_initial,
            "{} vs {}",
            r.cost_tuned,
            r.cost_initial
        );
        assert!(r.tuned.iter().all(|g| g.is_finite() && *g > 0.0));
        assert_ne!(r.tuned, r.initial);
        // The defaults on the nominal model cost about one per ISE term and ½ per overshoot
        // and settling term (less for a yaw overshoot under 5 %), + 0.2 for the effort.
        assert!((2.5..6.0).contains(&r.cost_initial), "{}", r.cost_initial);
        assert_eq!(
            tune(&base(), &spec).expect("again"),
            r,
            "same spec, same result"
        );
    }

    #[test]
    fn progress_reports_each_new_best_and_cancel_stops_the_search() {
        let spec = TuneSpec {
            controller: ControllerKind::Cfsf,
            draws: 2,
            spread_pct: 10.0,
            seed: 3,
            max_iters: 4,
            fresh_draws: 2,
        };
        let seen = std::sync::Mutex::new(Vec::new());
        let never = std::sync::atomic::AtomicBool::new(false);
        let r = tune_with_progress(
            &base(),
            &spec,
            &|p| seen.lock().unwrap().push(p.clone()),
            &never,
        )
        .expect("tunes");
        let seen = seen.into_inner().unwrap();
        assert!(seen.len() >= 2, "{} reports", seen.len());
        assert!(seen
            .windows(2)
            .all(|w| w[1].best_cost < w[0].best_cost && w[1].evaluations > w[0].evaluations));
        let last = seen.last().unwrap();
        assert_eq!(last.best_gains.len(), r.paths.len());
        assert!(last.best_cost <= r.cost_initial);

        let cancel = std::sync::atomic::AtomicBool::new(false);
        let e = tune_with_progress(
            &base(),
            &spec,
            &|_| cancel.store(true, std::sync::atomic::Ordering::Relaxed),
            &cancel,
        )
        .expect_err("cancelled after the first report");
        assert!(e.to_string().contains(CANCELLED), "{e}");
    }

    #[test]
    fn every_controller_names_existing_positive_gains() {
        let b = base();
        for kind in [
            ControllerKind::Cfsf,
            ControllerKind::Pid,
            ControllerKind::Lqr,
            ControllerKind::Fuzzy,
        ] {
            let mut sc = b.clone();
            sc.file.controller.kind = kind;
            let g = current_gains(&sc, &gain_paths(kind)).expect("every path is a positive number");
            assert!(!g.is_empty(), "{kind:?}");
        }
        assert!(gain_paths(ControllerKind::OpenLoop).is_empty());
    }
}
