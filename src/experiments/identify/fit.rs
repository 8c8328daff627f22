//! The fit procedure: pick the axes each recording excites and the parameters to fit, leave
//! out those the recordings cannot identify (zero or collinear columns of J at the start),
//! minimise Σ r² by Nelder–Mead and polish by Gauss–Newton (both argmin's), check the
//! identifiability again at the optimum (refitting without a parameter that lost it), and
//! report σ, correlations, residuals and the parameter set to write.
//!
//! Determinism: every step is a fixed sequence of simulations; the parallel parts (sessions,
//! Jacobian columns) collect their results in order, so the same recordings and options give
//! the same result bit for bit.
//!
//! Must not: print, or read files.

use super::covariance::{uncertainty, unidentifiable};
use super::fit_param::{default_names, FitParam};
use super::matrix::Matrix;
use super::outcome::{self, DynamicFit, FittedValue, Overlay};
use super::problem::{ssr, FitProgress, Problem, Watch};
use super::recording::Recording;
use super::IdentifyError;
use crate::model::params::ResidualSummary;
use crate::model::ParamSet;
use argmin::core::{Executor, State};
use argmin::solver::gaussnewton::GaussNewton;
use argmin::solver::neldermead::NelderMead;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// An axis whose recorded angle spans fewer encoder counts than this is not excited by the
/// recording and stays out of its residual (its constant quantisation error would only
/// shrink σ).
pub const EXCITED_COUNTS: f64 = 4.0;

/// First Nelder–Mead simplex: the start plus this step along each coordinate (±10 % of a
/// positive parameter, 0.1 of a signed one's scale, 0.1 % duty of an ESC offset).
const SIMPLEX_STEP: f64 = 0.1;

/// Residual RMS [encoder counts] above which a session's axis is reported as not explained by
/// the fit (uniform quantisation alone gives 1/√12 ≈ 0.29).
pub const POOR_FIT_COUNTS: f64 = 1.0;

/// Most restarts of Nelder–Mead from its best point.
const NM_RESTARTS: usize = 3;

/// What to fit and how hard to try.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicFitSpec {
    /// Parameter names to fit; empty: [`default_names`] for the excited axes.
    pub fit: Vec<String>,
    /// Most Nelder–Mead iterations.
    pub max_nm_iters: u64,
    /// Most Gauss–Newton iterations.
    pub max_gn_iters: u64,
    /// The start parameter file's name (provenance of the result).
    pub start_name: String,
}

impl Default for DynamicFitSpec {
    fn default() -> Self {
        Self {
            fit: Vec::new(),
            max_nm_iters: 600,
            max_gn_iters: 20,
            start_name: "assets/params/default.toml".into(),
        }
    }
}

/// Fit `spec.fit` (or the default set) of `base` to `recs` (see the module doc).
pub fn fit(
    recs: &[Recording],
    base: &ParamSet,
    spec: &DynamicFitSpec,
) -> Result<DynamicFit, IdentifyError> {
    fit_with_progress(recs, base, spec, &|_| {}, &AtomicBool::new(false))
}

/// [`fit`], calling `progress` after every residual evaluation and stopping with
/// [`IdentifyError::Cancelled`] once `cancel` is set (checked before each evaluation). The
/// callbacks change nothing else: the same input gives the same fit bit for bit.
pub fn fit_with_progress(
    recs: &[Recording],
    base: &ParamSet,
    spec: &DynamicFitSpec,
    progress: &(dyn Fn(&FitProgress) + Sync),
    cancel: &AtomicBool,
) -> Result<DynamicFit, IdentifyError> {
    let watch = Watch::new(progress, cancel);
    if recs.is_empty() {
        return Err(IdentifyError::Nothing("no session given".into()));
    }
    for r in recs {
        r.validate()?;
    }
    base.validate().map_err(IdentifyError::Setting)?;
    let axes: Vec<[bool; 2]> = recs
        .iter()
        .map(|r| {
            [
                r.range_counts(0) >= EXCITED_COUNTS,
                r.range_counts(1) >= EXCITED_COUNTS,
            ]
        })
        .collect();
    let excited = [axes.iter().any(|a| a[0]), axes.iter().any(|a| a[1])];
    if !(excited[0] || excited[1]) {
        return Err(IdentifyError::Nothing(format!(
            "no session moves either axis by {EXCITED_COUNTS} encoder counts or more"
        )));
    }
    let names = if spec.fit.is_empty() {
        default_names(excited)
    } else {
        spec.fit.clone()
    };
    let mut asked: Vec<FitParam> = Vec::new();
    for n in &names {
        let f = FitParam::parse(n, base)?;
        if asked.iter().any(|a| a.name == f.name) {
            return Err(IdentifyError::Duplicate { name: f.name });
        }
        asked.push(f);
    }

    let mut active = asked.clone();
    let mut x: Vec<f64> = vec![0.0; active.len()];
    let mut dropped: Vec<(String, String)> = Vec::new();
    let mut iterations = [0u64; 2];
    let mut evaluations = 0usize;
    let mut checked_start = false;
    let (x, j, problem) = loop {
        if active.is_empty() {
            return Err(IdentifyError::Nothing(format!(
                "no parameter asked for is identifiable from these sessions ({})",
                dropped
                    .iter()
                    .map(|(n, why)| format!("{n}: {why}"))
                    .collect::<Vec<_>>()
                    .join("; ")
            )));
        }
        let problem = Problem {
            recs,
            base,
            fit: active.clone(),
            axes: &axes,
            evaluations: Arc::new(AtomicUsize::new(0)),
            watch: &watch,
        };
        if !checked_start {
            checked_start = true;
            let j0 = problem.jacobian_at(&x)?;
            let bad = unidentifiable(&j0.gram());
            if !bad.is_empty() {
                evaluations += problem.evaluations.load(Ordering::Relaxed);
                drop_params(&mut active, &mut x, &mut dropped, bad);
                continue;
            }
        }
        let (xo, it, evals) = optimise(&problem, &x, spec)?;
        evaluations += evals;
        iterations[0] += it[0];
        iterations[1] += it[1];
        let j = problem.jacobian_at(&xo)?;
        let mut bad = unidentifiable(&j.gram());
        x = xo;
        if bad.is_empty() {
            bad = too_uncertain(&problem, &active, &x, &j)?;
        }
        if bad.is_empty() {
            break (x, j, problem);
        }
        evaluations += problem.evaluations.load(Ordering::Relaxed);
        drop_params(&mut active, &mut x, &mut dropped, bad);
    };

    let start_sims = problem.responses(&vec![0.0; x.len()])?;
    let fit_sims = problem.responses(&x)?;
    evaluations += problem.evaluations.load(Ordering::Relaxed);
    let r = problem.stack(&fit_sims);
    let slopes: Vec<f64> = active
        .iter()
        .zip(&x)
        .map(|(f, xi)| f.slope_at(*xi))
        .collect();
    let unc = uncertainty(&j.0, &r, &problem.series(), &slopes);
    let fitted: Vec<FittedValue> = active
        .iter()
        .zip(&x)
        .enumerate()
        .map(|(i, (f, xi))| FittedValue {
            name: f.name.clone(),
            unit: f.unit.clone(),
            start: f.start,
            value: f.value_at(*xi),
            std: unc.as_ref().map(|u| u.std[i]),
            std_white: unc.as_ref().map(|u| u.std_white[i]),
        })
        .collect();
    let residuals = summaries(recs, &axes, &start_sims, &fit_sims);
    let mut warnings = Vec::new();
    for r in &residuals {
        let a = usize::from(r.axis == "yaw");
        let Some(rec) = recs.iter().find(|rec| rec.name == r.session) else {
            continue;
        };
        let counts = crate::units::deg_to_rad(r.rms_deg) / rec.count_rad[a];
        if counts > POOR_FIT_COUNTS {
            warnings.push(format!(
                "{} {}: residual RMS {counts:.2} encoder counts (quantisation alone leaves 0.29): the model does not explain this recording (a local minimum, or an effect the fitted parameters cannot express), and the σ understate the uncertainty",
                r.session, r.axis
            ));
        }
    }
    let overlay = recs
        .iter()
        .zip(&axes)
        .zip(start_sims.into_iter().zip(fit_sims))
        .map(|((rec, a), (start, fitted))| Overlay {
            session: rec.name.clone(),
            axes: *a,
            t_s: rec.t_s.clone(),
            recorded_rad: rec.measured_rad.clone(),
            start_rad: start,
            fitted_rad: fitted,
        })
        .collect();
    let mut out = DynamicFit {
        params: base.clone(),
        fitted,
        correlation: unc.as_ref().map(|u| u.correlation.clone()),
        not_identifiable: dropped,
        sigma_counts: unc.as_ref().map_or(f64::NAN, |u| u.sigma),
        lags: unc.as_ref().map(|u| u.lags.clone()).unwrap_or_default(),
        samples: r.len(),
        iterations,
        evaluations,
        residuals,
        overlay,
        start_name: spec.start_name.clone(),
        warnings,
    };
    out.params = outcome::fitted_params(base, &active, &out);
    Ok(out)
}

/// Move the parameters `bad` names from `active` (and their coordinates from `x`) to
/// `dropped`, with the reason.
/// Largest standard deviation, relative to the fitted value, a parameter keeps: beyond it the
/// recorded responses barely depend on it (a yaw friction seen only through the coupling of
/// a pitch session), and the fit reports it as not identifiable instead of a number ± 10⁵ %.
pub const REL_STD_MAX: f64 = 1.0;

/// The parameter (at most one, the worst) whose σ exceeds [`REL_STD_MAX`] × its value at `x`.
fn too_uncertain(
    problem: &Problem<'_>,
    active: &[FitParam],
    x: &[f64],
    j: &Matrix,
) -> Result<Vec<(usize, String)>, IdentifyError> {
    let r = problem.stack(&problem.responses(x)?);
    let slopes: Vec<f64> = active
        .iter()
        .zip(x)
        .map(|(f, xi)| f.slope_at(*xi))
        .collect();
    let Some(unc) = uncertainty(&j.0, &r, &problem.series(), &slopes) else {
        return Ok(Vec::new());
    };
    let worst = active
        .iter()
        .zip(x)
        .enumerate()
        .map(|(i, (f, xi))| (i, unc.std[i] / f.value_at(*xi).abs().max(f64::MIN_POSITIVE)))
        .filter(|(_, rel)| {
            !matches!(
                rel.partial_cmp(&REL_STD_MAX),
                Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
            )
        })
        .fold(None, |a: Option<(usize, f64)>, b| match a {
            Some(a) if a.1 >= b.1 => Some(a),
            _ => Some(b),
        });
    Ok(worst
        .map(|(i, rel)| {
            vec![(
                i,
                format!(
                    "its σ would be {:.0} % of its value: the recorded responses barely depend on it",
                    100.0 * rel
                ),
            )]
        })
        .unwrap_or_default())
}

fn drop_params(
    active: &mut Vec<FitParam>,
    x: &mut Vec<f64>,
    dropped: &mut Vec<(String, String)>,
    bad: Vec<(usize, String)>,
) {
    let mut idx: Vec<usize> = bad.iter().map(|b| b.0).collect();
    for (i, why) in bad {
        dropped.push((active[i].name.clone(), why));
    }
    idx.sort_unstable();
    for i in idx.into_iter().rev() {
        active.remove(i);
        x.remove(i);
    }
}

/// Nelder–Mead from `x0`, then Gauss–Newton from its best: the better point, the iterations
/// of each and the simulations run (each of every recording).
fn optimise(
    problem: &Problem<'_>,
    x0: &[f64],
    spec: &DynamicFitSpec,
) -> Result<(Vec<f64>, [u64; 2], usize), IdentifyError> {
    let ssr0 = ssr(&problem.residuals(x0)?);
    if ssr0 == 0.0 {
        return Ok((x0.to_vec(), [0, 0], 0));
    }
    let n = x0.len();
    // Converged when the simplex's costs agree to 1e-12 of the start's: far below the change
    // of one σ of any parameter (≈ SSR/N) for any recording this program makes.
    let tol = ssr0 * 1e-12;
    let (mut x_nm, mut nm_cost) = (x0.to_vec(), ssr0);
    let (mut nm_iters, mut evaluations) = (0u64, 0usize);
    // Restarted from its best point with a fresh simplex until a restart gains < 1e-9 of the
    // cost (at most NM_RESTARTS times): a collapsed simplex is Nelder–Mead's known failure.
    for _ in 0..=NM_RESTARTS {
        let mut simplex = vec![x_nm.clone()];
        for i in 0..n {
            let mut v = x_nm.clone();
            v[i] += SIMPLEX_STEP;
            simplex.push(v);
        }
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(tol)
            .map_err(|e| IdentifyError::Optimiser(e.to_string()))?;
        let res = Executor::new(problem.fresh(), solver)
            .configure(|s| s.max_iters(spec.max_nm_iters))
            .run()
            .map_err(|e| {
                if problem.watch.cancelled() {
                    IdentifyError::Cancelled
                } else {
                    IdentifyError::Optimiser(format!("Nelder–Mead: {e}"))
                }
            })?;
        if problem.watch.cancelled() {
            return Err(IdentifyError::Cancelled);
        }
        nm_iters += res.state().get_iter();
        evaluations += res
            .problem
            .problem
            .as_ref()
            .map_or(0, |p| p.evaluations.load(Ordering::Relaxed));
        let cost = res.state().get_best_cost();
        let gain = nm_cost - cost;
        if let Some(x) = res.state().get_best_param() {
            if cost.is_finite() && cost < nm_cost {
                x_nm = x.clone();
                nm_cost = cost;
            }
        }
        if !matches!(
            gain.partial_cmp(&(1e-9 * nm_cost)),
            Some(std::cmp::Ordering::Greater)
        ) {
            break;
        }
    }
    // Gauss–Newton polishes (its cost is ‖r‖); it stops when ‖r‖ changes by < 1e-10 of itself.
    // A failure (singular JᵀJ, a diverged candidate) keeps the Nelder–Mead point.
    let gn = GaussNewton::new()
        .with_tolerance((nm_cost.sqrt() * 1e-10).max(f64::MIN_POSITIVE))
        .map_err(|e| IdentifyError::Optimiser(e.to_string()))?;
    let gn_problem = problem.fresh();
    let counter = gn_problem.evaluations_handle();
    let gn_run = Executor::new(gn_problem, gn)
        .configure(|s| s.param(x_nm.clone()).max_iters(spec.max_gn_iters))
        .run();
    evaluations += counter.load(Ordering::Relaxed);
    match gn_run {
        Ok(res) => {
            let it = res.state().get_iter();
            let cost = res.state().get_best_cost();
            match res.state().get_best_param() {
                Some(b) if cost.is_finite() && cost * cost < nm_cost => {
                    Ok((b.clone(), [nm_iters, it], evaluations))
                }
                _ => Ok((x_nm, [nm_iters, it], evaluations)),
            }
        }
        Err(_) if problem.watch.cancelled() => Err(IdentifyError::Cancelled),
        Err(_) => Ok((x_nm, [nm_iters, 0], evaluations)),
    }
}

/// Residual RMS per session and included axis, at the start and at the fit [deg].
fn summaries(
    recs: &[Recording],
    axes: &[[bool; 2]],
    start: &[Vec<[f64; 2]>],
    fitted: &[Vec<[f64; 2]>],
) -> Vec<ResidualSummary> {
    let mut v = Vec::new();
    for (k, rec) in recs.iter().enumerate() {
        for (a, name) in ["pitch", "yaw"].into_iter().enumerate() {
            if !axes[k][a] {
                continue;
            }
            let rms = |sim: &[[f64; 2]]| -> f64 {
                let (s, n) = sim
                    .iter()
                    .zip(&rec.measured_rad)
                    .skip(1)
                    .fold((0.0, 0usize), |(s, n), (x, m)| {
                        (s + (x[a] - m[a]).powi(2), n + 1)
                    });
                crate::units::rad_to_deg((s / n.max(1) as f64).sqrt())
            };
            v.push(ResidualSummary {
                session: rec.name.clone(),
                axis: name.into(),
                samples: rec.len().saturating_sub(1),
                rms_deg: rms(&fitted[k]),
                start_rms_deg: rms(&start[k]),
            });
        }
    }
    v
}
