//! Monte-Carlo robustness (issue 14 item 6): the step metrics of a scenario over random draws
//! of its model parameters. Each draw scales every chosen parameter by a factor drawn uniformly
//! from 1 ± spread (seeded), and runs with its own seed (the scenario's seed + the draw's
//! index), so the sensor noise differs between draws and a draw's result never depends on how
//! the batch is sharded. The draws are a [`SweepPlan`], so they run, shard and write CSV as a
//! sweep does.
//!
//! The spread is the user's ± %: the parameter file holds no uncertainty yet (that comes with
//! identification from recordings, issue 14 item 3).
//!
//! Must not: print, or draw (the histograms are data, `figures::histogram`).

use super::sweep::SweepPlan;
use super::ExperimentError;
use crate::scenario::{OverrideValue, Scenario};

/// Parameters drawn by default: the dynamic ones static identification cannot pin down
/// (friction, cable springs, motor time constant; SPEC §11).
pub const DEFAULT_PARAMS: [&str; 5] = ["k_p", "k_y", "k_c_theta", "k_c_psi", "tau_m"];

/// What to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarloSpec {
    /// Number of draws.
    pub draws: usize,
    /// Each parameter is scaled by a factor in 1 ± spread_pct / 100 [%].
    pub spread_pct: f64,
    /// Parameter names (as in the parameter file).
    pub params: Vec<String>,
    /// Seed of the draws.
    pub seed: u64,
}

/// The draws as a sweep plan: `params.NAME` scale factors, then `seed` per draw.
pub fn plan(base: &Scenario, spec: &MonteCarloSpec) -> Result<SweepPlan, ExperimentError> {
    if spec.draws == 0 {
        return Err(ExperimentError::Spec("--draws must be at least 1".into()));
    }
    if !(spec.spread_pct.is_finite() && spec.spread_pct > 0.0 && spec.spread_pct < 100.0) {
        return Err(ExperimentError::Spec(format!(
            "--spread-pct must be in (0, 100), got {}",
            spec.spread_pct
        )));
    }
    if spec.params.is_empty() {
        return Err(ExperimentError::Spec("no parameter to draw".into()));
    }
    let known: Vec<&str> = base.params.scalars().iter().map(|(n, _)| *n).collect();
    for p in &spec.params {
        if !known.contains(&p.as_str()) {
            return Err(ExperimentError::Spec(format!(
                "unknown parameter `{p}` (known: {})",
                known.join(", ")
            )));
        }
    }
    let s = spec.spread_pct / 100.0;
    let specs: Vec<String> = spec
        .params
        .iter()
        .map(|p| format!("params.{p}={}..{}", 1.0 - s, 1.0 + s))
        .collect();
    let mut plan = SweepPlan::random(spec.draws, &specs, spec.seed)?;
    plan.paths.push("seed".into());
    for (k, run) in plan.runs.iter_mut().enumerate() {
        let seed = base.file.seed.wrapping_add(k as u64);
        // A seed beyond i64 would not survive the TOML override; wrap into its range.
        run.push((
            "seed".into(),
            OverrideValue::Int((seed & (i64::MAX as u64)) as i64),
        ));
    }
    Ok(plan)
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
    fn draws_stay_in_the_spread_and_each_has_its_own_seed() {
        let b = base();
        let spec = MonteCarloSpec {
            draws: 50,
            spread_pct: 20.0,
            params: vec!["k_p".into(), "tau_m".into()],
            seed: 3,
        };
        let p = plan(&b, &spec).expect("plan");
        assert_eq!(p.paths, ["params.k_p", "params.tau_m", "seed"]);
        assert_eq!(p.runs.len(), 50);
        for (k, run) in p.runs.iter().enumerate() {
            for (_, v) in &run[..2] {
                let f = v.as_f64().expect("number");
                assert!((0.8..=1.2).contains(&f), "{f}");
            }
            assert_eq!(run[2].1, OverrideValue::Int(b.file.seed as i64 + k as i64));
        }
        // The same spec draws the same factors; another seed others.
        assert_eq!(plan(&b, &spec).expect("plan"), p);
        let other = plan(
            &b,
            &MonteCarloSpec {
                seed: 4,
                ..spec.clone()
            },
        )
        .expect("plan");
        assert_ne!(other.runs[0][0], p.runs[0][0]);
    }

    #[test]
    fn bad_specs_are_one_clear_error() {
        let b = base();
        let ok = MonteCarloSpec {
            draws: 2,
            spread_pct: 10.0,
            params: vec!["k_p".into()],
            seed: 0,
        };
        for (spec, msg) in [
            (
                MonteCarloSpec {
                    draws: 0,
                    ..ok.clone()
                },
                "--draws must be at least 1",
            ),
            (
                MonteCarloSpec {
                    spread_pct: 100.0,
                    ..ok.clone()
                },
                "--spread-pct must be in (0, 100)",
            ),
            (
                MonteCarloSpec {
                    params: vec!["nope".into()],
                    ..ok.clone()
                },
                "unknown parameter `nope`",
            ),
        ] {
            let e = plan(&b, &spec).expect_err(msg).to_string();
            assert!(e.starts_with(msg), "{e}");
        }
    }
}
