//! Monte-Carlo robustness (issue 14 item 6): the step metrics of a scenario over random draws
//! of its model parameters. Each draw scales every chosen parameter by a factor drawn uniformly
//! from 1 ± spread (seeded), and runs with its own seed (the scenario's seed + the draw's
//! index), so the sensor noise differs between draws and a draw's result never depends on how
//! the batch is sharded. The draws are a [`SweepPlan`], so they run, shard and write CSV as a
//! sweep does.
//!
//! The spread is the user's ± %, except for a parameter the parameter file gives a standard
//! deviation (`std`, written by `dtras identify --dynamic`, docs/identification.md): its factor
//! is 1 + δ/value with δ drawn from N(0, std²) (seeded, a stream of its own), and parameters
//! the file's `[dynamic_identification]` fitted together are drawn jointly with their fitted
//! correlation (δ = L z, L the Cholesky factor of the covariance, z standard normal). A draw
//! is cut at ±4σ; one that leaves a parameter's valid range fails as that run's error.
//!
//! Must not: print, or draw (the histograms are data, `figures::histogram`).

use super::sweep::SweepPlan;
use super::ExperimentError;
use crate::scenario::{OverrideValue, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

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
    // Parameters with a fitted σ: normal factors instead of the uniform ones (the uniform
    // stream is drawn as before, so the other parameters' draws do not change).
    for (i, factors) in normal_factors(base, spec)? {
        for (run, f) in plan.runs.iter_mut().zip(factors) {
            run[i].1 = OverrideValue::Float(f);
        }
    }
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

/// Seed offset of the normal draws' stream.
const NORMAL_STREAM: u64 = 0x4e4f_524d;

/// Largest |δ|/σ a normal draw keeps (beyond it the draw is cut to the bound).
const NORMAL_CUT_SIGMA: f64 = 4.0;

/// For each chosen parameter whose file gives a σ: its index in `spec.params` and its factor
/// per draw (see the module doc).
fn normal_factors(
    base: &Scenario,
    spec: &MonteCarloSpec,
) -> Result<Vec<(usize, Vec<f64>)>, ExperimentError> {
    let scalars = base.params.scalars();
    let with_std: Vec<(usize, &str, f64, f64)> = spec
        .params
        .iter()
        .enumerate()
        .filter_map(|(i, name)| {
            let (_, p) = scalars.iter().find(|(n, _)| *n == name.as_str())?;
            p.std
                .filter(|sd| *sd > 0.0)
                .map(|sd| (i, name.as_str(), p.value, sd))
        })
        .collect();
    if with_std.is_empty() {
        return Ok(Vec::new());
    }
    if let Some((_, name, ..)) = with_std.iter().find(|(_, _, v, _)| *v == 0.0) {
        return Err(ExperimentError::Spec(format!(
            "`{name}` has a σ but the value 0: a draw is a factor of the value"
        )));
    }
    let k = with_std.len();
    // Correlations of the parameters fitted together; independent otherwise.
    let report = base.params.dynamic_identification.as_ref();
    let corr = |a: &str, b: &str| -> f64 {
        if a == b {
            return 1.0;
        }
        report
            .and_then(|r| {
                let ia = r.fitted.iter().position(|n| n == a)?;
                let ib = r.fitted.iter().position(|n| n == b)?;
                r.correlation.get(ia)?.get(ib).copied()
            })
            .unwrap_or(0.0)
    };
    let cov = nalgebra::DMatrix::from_fn(k, k, |a, b| {
        let (sa, sb) = (with_std[a].3, with_std[b].3);
        corr(with_std[a].1, with_std[b].1) * sa * sb
    });
    // A correlation matrix that is not positive definite (rounded in the file): independent.
    let l = nalgebra::Cholesky::new(cov.clone()).map_or_else(
        || nalgebra::DMatrix::from_diagonal(&cov.diagonal().map(f64::sqrt)),
        |c| c.l(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed ^ NORMAL_STREAM);
    let mut out: Vec<(usize, Vec<f64>)> = with_std
        .iter()
        .map(|(i, ..)| (*i, Vec::with_capacity(spec.draws)))
        .collect();
    for _ in 0..spec.draws {
        let z = nalgebra::DVector::from_fn(k, |_, _| {
            let v: f64 = rng.sample(StandardNormal);
            v
        });
        let d = &l * z;
        for (a, (_, _, value, sd)) in with_std.iter().enumerate() {
            let cut = NORMAL_CUT_SIGMA * sd;
            out[a].1.push(1.0 + d[a].clamp(-cut, cut) / value);
        }
    }
    Ok(out)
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
    fn a_parameter_with_a_fitted_sigma_is_drawn_normally_with_its_correlation() {
        use crate::model::params::DynamicIdentificationReport;
        let mut b = base();
        let (kp, tau) = (b.params.k_p.value, b.params.tau_m.value);
        b.params.k_p.std = Some(0.1 * kp);
        b.params.tau_m.std = Some(0.2 * tau);
        b.params.dynamic_identification = Some(DynamicIdentificationReport {
            sessions: vec!["s".into()],
            start_params: "default.toml".into(),
            simulation: String::new(),
            fitted: vec!["tau_m".into(), "k_p".into()],
            start: vec![tau, kp],
            value: vec![tau, kp],
            std: vec![0.2 * tau, 0.1 * kp],
            std_white: vec![],
            correlation: vec![vec![1.0, 0.8], vec![0.8, 1.0]],
            not_identifiable: vec![],
            residual_sigma_counts: 0.3,
            samples: 100,
            iterations: vec![10, 2],
            residual: vec![],
        });
        b.params.validate().expect("valid");
        let spec = MonteCarloSpec {
            draws: 4000,
            spread_pct: 10.0,
            params: vec!["k_p".into(), "k_c_theta".into(), "tau_m".into()],
            seed: 9,
        };
        let p = plan(&b, &spec).expect("plan");
        let col = |i: usize| -> Vec<f64> {
            p.runs
                .iter()
                .map(|r| r[i].1.as_f64().expect("number"))
                .collect()
        };
        let (fk, fc, ft) = (col(0), col(1), col(2));
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let sd = |v: &[f64]| {
            let m = mean(v);
            (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
        };
        // Normal factors with the file's relative σ (±3 standard errors for 4000 draws).
        assert!((mean(&fk) - 1.0).abs() < 0.005, "{}", mean(&fk));
        assert!((sd(&fk) - 0.1).abs() < 0.004, "{}", sd(&fk));
        assert!((sd(&ft) - 0.2).abs() < 0.008, "{}", sd(&ft));
        let c = fk
            .iter()
            .zip(&ft)
            .map(|(a, b)| (a - mean(&fk)) * (b - mean(&ft)))
            .sum::<f64>()
            / ((fk.len() - 1) as f64 * sd(&fk) * sd(&ft));
        assert!((c - 0.8).abs() < 0.03, "correlation {c}");
        // The cable spring has no σ: uniform within ±10 %, as without any.
        assert!(fc.iter().all(|f| (0.9..=1.1).contains(f)));
        let plain = plan(&base(), &spec).expect("plan");
        assert_eq!(
            p.runs.iter().map(|r| r[1].clone()).collect::<Vec<_>>(),
            plain.runs.iter().map(|r| r[1].clone()).collect::<Vec<_>>()
        );
        // Deterministic.
        assert_eq!(plan(&b, &spec).expect("plan"), p);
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
