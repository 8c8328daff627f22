//! Q and R from data (issue 14 item 5, its library part; docs/consistency.md): the
//! consistency statistics of a replay ([`replay_consistency`]), and the fit of a Kalman
//! filter's noise diagonals to a recording by maximum innovation likelihood ([`fit_qr`]).
//!
//! The fit replays the recorded sensors exactly as `dtras replay` does
//! ([`crate::sim::replay::reestimate`]) for each trial Q and R, and minimises the innovation
//! negative log-likelihood Σ ½ (ln det S + yᵀ S⁻¹ y) over the updates (the Gaussian
//! likelihood of the innovations, which for a linear filter with white noise is the
//! likelihood of the measurements) with argmin's Nelder–Mead. It searches ln(v / v₀) for each
//! chosen entry v (so every entry stays positive and moves by ratios), within a factor
//! [`MAX_RATIO`] of its start. Afterwards the NLL's Hessian in those coordinates (central
//! differences) gives each entry's standard deviation in ln units: a flat direction (Q and R
//! of one channel trading off, an entry the data do not reach) shows as a large or missing
//! standard deviation.
//!
//! Must not: print, read files, or change the setup it was given.

use crate::estimation::consistency::{
    self, ConsistencyConfig, ConsistencyError, ConsistencyReport, CHANNEL_KEYS,
};
use crate::estimation::{EstimationError, EstimatorKind, KalmanConfig};
use crate::sim::replay::{reestimate, ReplayOutput, ReplaySetup, TelemetryLog};
use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;
use nalgebra::DMatrix;
use std::cell::Cell;

/// Largest factor an entry may move from its start, either way (the search box).
pub const MAX_RATIO: f64 = 1e4;
/// Default most Nelder–Mead iterations.
pub const DEFAULT_MAX_ITERS: u64 = 300;
/// Half-width of the central differences of the Hessian [ln units].
const HESSIAN_STEP_LN: f64 = 0.05;
/// First simplex step of every entry [ln units] (a factor of ≈ 2).
const SIMPLEX_STEP_LN: f64 = 0.7;

/// Errors of the consistency replay and the fit.
#[derive(Debug, thiserror::Error)]
pub enum QrFitError {
    /// The estimator makes no measurement updates (`truth`, `complementary`).
    #[error(
        "estimator `{kind}` makes no measurement updates: consistency and the Q/R fit need \
         kf, ekf or ukf"
    )]
    NotKalman {
        /// The estimator's name.
        kind: &'static str,
    },
    /// The log has no fresh IMU sample, so no filter update happens.
    #[error(
        "the log has no fresh IMU sample (no row with imu_fresh = 1): nothing to judge or fit"
    )]
    NoImuSamples,
    /// The estimator could not be built or its settings are invalid.
    #[error(transparent)]
    Estimation(#[from] EstimationError),
    /// The statistics could not be computed.
    #[error(transparent)]
    Consistency(#[from] ConsistencyError),
    /// No entry was chosen.
    #[error("nothing to fit: choose at least one Q or R entry")]
    NothingToFit,
    /// An entry was chosen twice.
    #[error("entry `{entry}` is chosen twice")]
    DuplicateEntry {
        /// Its key.
        entry: String,
    },
    /// An entry starts at zero, where a search in ln(v / v₀) cannot start.
    #[error(
        "entry `{entry}` starts at 0: the fit scales entries by ratios, give it a positive start"
    )]
    ZeroStart {
        /// Its key.
        entry: String,
    },
    /// The optimiser failed.
    #[error("Nelder–Mead: {0}")]
    Optimiser(String),
}

/// Which diagonal an entry belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum NoiseMatrix {
    /// Process noise Q (per IMU period).
    Q,
    /// Measurement noise R.
    R,
}

/// One diagonal entry of Q or R, in state order θ, θ̇, ψ, ψ̇.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NoiseEntry {
    /// Q or R.
    pub matrix: NoiseMatrix,
    /// Index 0–3 into the diagonal.
    pub index: usize,
}

impl NoiseEntry {
    /// The four entries of R.
    pub const R_ALL: [Self; 4] = [Self::r(0), Self::r(1), Self::r(2), Self::r(3)];
    /// The four entries of Q.
    pub const Q_ALL: [Self; 4] = [Self::q(0), Self::q(1), Self::q(2), Self::q(3)];

    const fn r(index: usize) -> Self {
        Self {
            matrix: NoiseMatrix::R,
            index,
        }
    }

    const fn q(index: usize) -> Self {
        Self {
            matrix: NoiseMatrix::Q,
            index,
        }
    }

    fn prefix(&self) -> &'static str {
        match self.matrix {
            NoiseMatrix::Q => "q",
            NoiseMatrix::R => "r",
        }
    }

    /// Command-line key: `r_theta`, `r_theta_rate`, `q_psi_rate`, ….
    pub fn key(&self) -> String {
        format!("{}_{}", self.prefix(), CHANNEL_KEYS[self.index])
    }

    /// Field in the `[estimator.<kind>]` table: `r_diag_deg2[1]`.
    pub fn field(&self) -> String {
        format!("{}_diag_deg2[{}]", self.prefix(), self.index)
    }

    /// Label as the Estimator panel shows it: `R θ`, `Q dψ/dt`.
    pub fn label(&self) -> String {
        let m = match self.matrix {
            NoiseMatrix::Q => "Q",
            NoiseMatrix::R => "R",
        };
        let s = ["θ", "dθ/dt", "ψ", "dψ/dt"][self.index];
        format!("{m} {s}")
    }

    /// Unit of the entry (°² for the angles, (°/s)² for the rates; SPEC §5.6).
    pub fn unit(&self) -> &'static str {
        if self.index % 2 == 0 {
            "°²"
        } else {
            "(°/s)²"
        }
    }

    /// Its value in `kc` [deg², (deg/s)²].
    pub fn get(&self, kc: &KalmanConfig) -> f64 {
        match self.matrix {
            NoiseMatrix::Q => kc.q_diag_deg2[self.index],
            NoiseMatrix::R => kc.r_diag_deg2[self.index],
        }
    }

    /// Set its value in `kc` [deg², (deg/s)²].
    pub fn set(&self, kc: &mut KalmanConfig, v: f64) {
        match self.matrix {
            NoiseMatrix::Q => kc.q_diag_deg2[self.index] = v,
            NoiseMatrix::R => kc.r_diag_deg2[self.index] = v,
        }
    }
}

impl std::fmt::Display for NoiseEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.key())
    }
}

impl std::str::FromStr for NoiseEntry {
    type Err = String;
    /// Parse a key (`r_theta`, `q_psi_rate`, …).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::R_ALL
            .into_iter()
            .chain(Self::Q_ALL)
            .find(|e| e.key() == s.trim())
            .ok_or_else(|| {
                format!(
                    "`{s}` is not a Q/R entry (r_theta, r_theta_rate, r_psi, r_psi_rate, \
                     q_theta, q_theta_rate, q_psi, q_psi_rate)"
                )
            })
    }
}

/// What to fit and how.
#[derive(Debug, Clone, PartialEq)]
pub struct QrFitSpec {
    /// The entries fitted (the others keep the setup's values).
    pub entries: Vec<NoiseEntry>,
    /// Most Nelder–Mead iterations.
    pub max_iters: u64,
    /// How the before/after statistics are judged.
    pub consistency: ConsistencyConfig,
}

impl Default for QrFitSpec {
    /// R only (the four entries), [`DEFAULT_MAX_ITERS`], default consistency settings.
    fn default() -> Self {
        Self {
            entries: NoiseEntry::R_ALL.to_vec(),
            max_iters: DEFAULT_MAX_ITERS,
            consistency: ConsistencyConfig::default(),
        }
    }
}

impl QrFitSpec {
    /// R and Q (all eight entries).
    pub fn with_q() -> Self {
        Self {
            entries: NoiseEntry::R_ALL
                .into_iter()
                .chain(NoiseEntry::Q_ALL)
                .collect(),
            ..Self::default()
        }
    }
}

/// One fitted entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FittedEntry {
    /// Which.
    pub entry: NoiseEntry,
    /// Value before the fit [deg², (deg/s)²].
    pub initial: f64,
    /// Fitted value [deg², (deg/s)²].
    pub fitted: f64,
    /// Standard deviation of ln(fitted) from the NLL's Hessian (≈ relative std; `None`
    /// where the Hessian is not positive definite: not identifiable from this log). It takes
    /// the innovations as independent, so on real data it is a lower bound.
    pub ln_std: Option<f64>,
    /// Whether the search ended at the edge of its box (a factor [`MAX_RATIO`] from the start).
    pub at_bound: bool,
}

impl FittedEntry {
    /// Whether the data pin this entry down: a finite ln std below 0.5 (a factor ≈ 1.6) and
    /// not at the search box's edge.
    pub fn identified(&self) -> bool {
        !self.at_bound && self.ln_std.is_some_and(|s| s < 0.5)
    }
}

/// What the fit found.
#[derive(Debug, Clone, PartialEq)]
pub struct QrFit {
    /// The estimator fitted.
    pub kind: EstimatorKind,
    /// Its settings before.
    pub initial: KalmanConfig,
    /// Its settings with the fitted entries.
    pub fitted: KalmanConfig,
    /// Every fitted entry, in the order asked.
    pub entries: Vec<FittedEntry>,
    /// Innovation NLL before (SI units, without the constant; `consistency::innovation_nll`).
    pub nll_initial: f64,
    /// Innovation NLL after.
    pub nll_fitted: f64,
    /// Updates in the NLL.
    pub updates: usize,
    /// Replays run (search and Hessian).
    pub evaluations: usize,
    /// Consistency with the initial settings.
    pub before: ConsistencyReport,
    /// Consistency with the fitted settings.
    pub after: ConsistencyReport,
}

/// The Kalman settings of the setup's estimator, or the error naming the estimator.
fn kalman_of(setup: &ReplaySetup) -> Result<KalmanConfig, QrFitError> {
    setup
        .section
        .kalman()
        .cloned()
        .ok_or(QrFitError::NotKalman {
            kind: setup.section.kind.as_str(),
        })
}

/// `setup` with the estimator's Q/R settings replaced by `kc` (the pre-roll too).
fn setup_with(setup: &ReplaySetup, kc: &KalmanConfig) -> ReplaySetup {
    let mut s = setup.clone();
    if let Some(k) = s.section.kalman_mut() {
        *k = kc.clone();
    }
    if let Some(sc) = s.pre_roll.as_mut() {
        sc.file.estimator = s.section.clone();
    }
    s
}

fn check_log(log: &TelemetryLog) -> Result<(), QrFitError> {
    if log.rows.iter().any(|r| r.imu.is_some()) {
        Ok(())
    } else {
        Err(QrFitError::NoImuSamples)
    }
}

/// Replay `log` with `setup` and judge the filter's innovations: the replay and its
/// [`ConsistencyReport`] (per-update NIS with bounds in `points`).
pub fn replay_consistency(
    log: &TelemetryLog,
    setup: &ReplaySetup,
    cfg: &ConsistencyConfig,
) -> Result<(ReplayOutput, ConsistencyReport), QrFitError> {
    kalman_of(setup)?;
    check_log(log)?;
    cfg.validate()?;
    let out = reestimate(log, setup)?;
    let report = consistency::analyse(out.updates(), cfg)?;
    Ok((out, report))
}

/// The innovation NLL of a replay of `log` with `setup`, and the number of updates in it.
pub fn replay_nll(log: &TelemetryLog, setup: &ReplaySetup) -> Result<(f64, usize), QrFitError> {
    kalman_of(setup)?;
    let out = reestimate(log, setup)?;
    Ok(consistency::innovation_nll(out.updates().map(|(_, u)| u)))
}

/// The NLL as argmin sees it: ln(v / v₀) of each entry → NLL of the replay.
struct Problem<'a> {
    log: &'a TelemetryLog,
    setup: &'a ReplaySetup,
    base: KalmanConfig,
    entries: &'a [NoiseEntry],
    /// Updates in the NLL at the start: a trial that loses some is refused (+∞).
    updates: usize,
    evaluations: Cell<usize>,
}

impl Problem<'_> {
    fn config(&self, x: &[f64]) -> KalmanConfig {
        let bound = MAX_RATIO.ln();
        let mut kc = self.base.clone();
        for (e, xi) in self.entries.iter().zip(x) {
            e.set(&mut kc, e.get(&self.base) * xi.clamp(-bound, bound).exp());
        }
        kc
    }

    fn nll(&self, x: &[f64]) -> Result<f64, QrFitError> {
        self.evaluations.set(self.evaluations.get() + 1);
        let (v, n) = replay_nll(self.log, &setup_with(self.setup, &self.config(x)))?;
        Ok(if n < self.updates { f64::INFINITY } else { v })
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Self::Param) -> Result<f64, argmin::core::Error> {
        let bound = MAX_RATIO.ln();
        // Outside the box the NLL is that of the clamped point plus a slope back inside.
        let outside: f64 = x.iter().map(|v| (v.abs() - bound).max(0.0)).sum();
        let nll = self
            .nll(x)
            .map_err(|e| argmin::core::Error::msg(e.to_string()))?;
        Ok(nll + 1e3 * outside)
    }
}

/// The NLL's Hessian at `x` by central differences, and from its inverse each coordinate's
/// standard deviation (`None` where the Hessian is not positive definite).
fn ln_std_devs(p: &Problem<'_>, x: &[f64], f0: f64) -> Result<Vec<Option<f64>>, QrFitError> {
    let n = x.len();
    let h = HESSIAN_STEP_LN;
    let at = |d: &[(usize, f64)]| -> Result<f64, QrFitError> {
        let mut y = x.to_vec();
        for (i, s) in d {
            y[*i] += s;
        }
        p.nll(&y)
    };
    let mut hess = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        let (fp, fm) = (at(&[(i, h)])?, at(&[(i, -h)])?);
        hess[(i, i)] = (fp - 2.0 * f0 + fm) / (h * h);
        for j in 0..i {
            let v = (at(&[(i, h), (j, h)])? - at(&[(i, h), (j, -h)])? - at(&[(i, -h), (j, h)])?
                + at(&[(i, -h), (j, -h)])?)
                / (4.0 * h * h);
            hess[(i, j)] = v;
            hess[(j, i)] = v;
        }
    }
    if !hess.iter().all(|v| v.is_finite()) {
        return Ok(vec![None; n]);
    }
    Ok(match hess.cholesky() {
        Some(c) => {
            let cov = c.inverse();
            (0..n)
                .map(|i| Some(cov[(i, i)]).filter(|v| *v > 0.0).map(f64::sqrt))
                .collect()
        }
        None => vec![None; n],
    })
}

/// Fit `spec.entries` of the setup's Kalman filter to `log` (see the module doc).
pub fn fit_qr(
    log: &TelemetryLog,
    setup: &ReplaySetup,
    spec: &QrFitSpec,
) -> Result<QrFit, QrFitError> {
    let initial = kalman_of(setup)?;
    check_log(log)?;
    spec.consistency.validate()?;
    setup
        .section
        .validate()
        .map_err(|e| QrFitError::Estimation(EstimationError::InvalidSetting(e)))?;
    if spec.entries.is_empty() {
        return Err(QrFitError::NothingToFit);
    }
    for (k, e) in spec.entries.iter().enumerate() {
        if spec.entries[..k].contains(e) {
            return Err(QrFitError::DuplicateEntry { entry: e.key() });
        }
        if e.get(&initial) <= 0.0 {
            return Err(QrFitError::ZeroStart { entry: e.key() });
        }
    }
    let (_, before) = replay_consistency(log, setup, &spec.consistency)?;
    let (nll_initial, updates) = replay_nll(log, setup)?;
    let problem = Problem {
        log,
        setup,
        base: initial.clone(),
        entries: &spec.entries,
        updates,
        evaluations: Cell::new(0),
    };
    let n = spec.entries.len();
    let mut simplex = vec![vec![0.0; n]];
    for i in 0..n {
        let mut v = vec![0.0; n];
        v[i] = SIMPLEX_STEP_LN;
        simplex.push(v);
    }
    // Stop when the simplex's NLL values agree to 1e-4 (a likelihood ratio of 1.0001).
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-4)
        .map_err(|e| QrFitError::Optimiser(e.to_string()))?;
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(spec.max_iters))
        .run()
        .map_err(|e| QrFitError::Optimiser(e.to_string()))?;
    let state = res.state();
    // The start stays when the search found nothing better.
    let best = match &state.best_param {
        Some(x) if state.best_cost < nll_initial => x.clone(),
        _ => vec![0.0; n],
    };
    let problem = res
        .problem
        .problem
        .as_ref()
        .ok_or_else(|| QrFitError::Optimiser("returned no problem".into()))?;
    let bound = MAX_RATIO.ln();
    let best: Vec<f64> = best.iter().map(|v| v.clamp(-bound, bound)).collect();
    let fitted = problem.config(&best);
    let nll_fitted = problem.nll(&best)?;
    let stds = ln_std_devs(problem, &best, nll_fitted)?;
    let entries = spec
        .entries
        .iter()
        .zip(&best)
        .zip(stds)
        .map(|((e, x), s)| FittedEntry {
            entry: *e,
            initial: e.get(&initial),
            fitted: e.get(&fitted),
            ln_std: s,
            at_bound: x.abs() > bound - 1e-6,
        })
        .collect();
    let (_, after) = replay_consistency(log, &setup_with(setup, &fitted), &spec.consistency)?;
    Ok(QrFit {
        kind: setup.section.kind,
        initial,
        fitted,
        entries,
        nll_initial,
        nll_fitted,
        updates,
        evaluations: problem.evaluations.get(),
        before,
        after,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_parse_from_their_keys_and_name_their_field_label_and_unit() {
        for e in NoiseEntry::R_ALL.into_iter().chain(NoiseEntry::Q_ALL) {
            assert_eq!(e.key().parse::<NoiseEntry>(), Ok(e));
        }
        let e: NoiseEntry = "r_theta_rate".parse().expect("known");
        assert_eq!(
            (e.field(), e.label(), e.unit()),
            (
                "r_diag_deg2[1]".to_string(),
                "R dθ/dt".to_string(),
                "(°/s)²"
            )
        );
        let q: NoiseEntry = "q_psi".parse().expect("known");
        assert_eq!((q.field(), q.unit()), ("q_diag_deg2[2]".to_string(), "°²"));
        assert!("r_phi"
            .parse::<NoiseEntry>()
            .unwrap_err()
            .contains("`r_phi`"));
        let mut kc = KalmanConfig::default();
        e.set(&mut kc, 3.0);
        assert_eq!((e.get(&kc), kc.r_diag_deg2[1]), (3.0, 3.0));
    }
}
