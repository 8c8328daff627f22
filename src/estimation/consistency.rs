//! Estimator consistency from the innovations (issue 14 item 5; docs/consistency.md): the
//! normalised innovation squared NIS = yᵀ S⁻¹ y of every measurement update against its χ²(m)
//! bounds, its average over a trailing window of N updates against χ²(N·m)/N, the
//! per-channel normalised innovations y_i/√S_ii with the share outside ±2σ, a verdict per
//! channel and overall ("Q/R too tight", "consistent", "too loose"), and the innovation
//! negative log-likelihood Σ ½ (ln det S + NIS) that the Q/R fit minimises. The χ² quantiles
//! come from statrs. The same code serves a live loop ([`ConsistencyMonitor::push`] per
//! record), a recording and a replay ([`analyse`]).
//!
//! Innovations are SI inside (rad, rad/s, as the filters report them); the CSV and the
//! people-facing numbers are in degrees.
//!
//! Must not: run an estimator, read files or print (the CSV goes to a writer it is given).

use super::covariance::UpdateReport;
use super::state::N_STATES;
use crate::units::rad_to_deg;
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};
use std::collections::VecDeque;
use std::io::Write;

/// Dimension m of the measurement every Kalman filter updates with (z = [θ, θ̇, ψ, ψ̇], H = I
/// or [I 0], SPEC §5.6).
pub const MEASUREMENT_DIM: usize = N_STATES;
/// Channel keys in the order of z (CSV and JSON names).
pub const CHANNEL_KEYS: [&str; MEASUREMENT_DIM] = ["theta", "theta_rate", "psi", "psi_rate"];
/// Channel labels for people.
pub const CHANNEL_LABELS: [&str; MEASUREMENT_DIM] = ["θ", "θ̇", "ψ", "ψ̇"];
/// Unit suffix of each channel's innovation in the CSV (deg, deg/s).
pub const CHANNEL_SUFFIXES: [&str; MEASUREMENT_DIM] = ["deg", "dps", "deg", "dps"];
/// Default two-sided confidence of the bounds.
pub const DEFAULT_CONFIDENCE: f64 = 0.95;
/// Default window of the averaged NIS [updates] (0.9 s at the default 110 Hz IMU).
pub const DEFAULT_WINDOW: usize = 100;
/// Longest window accepted [updates] (each window length's bounds are computed once).
pub const MAX_WINDOW: usize = 10_000;

/// Errors of the consistency statistics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConsistencyError {
    /// No measurement update with a positive definite S (an estimator without updates, such
    /// as `complementary` or `truth`, or a log without fresh IMU samples).
    #[error("no measurement update to judge ({skipped} without a positive definite S)")]
    NoUpdates {
        /// Updates seen whose S was not positive definite.
        skipped: usize,
    },
    /// The confidence is not strictly between 0 and 1.
    #[error("confidence must be in (0, 1), got {got}")]
    InvalidConfidence {
        /// The value given.
        got: f64,
    },
    /// The window is 0 or longer than [`MAX_WINDOW`].
    #[error("window must be 1 to {MAX_WINDOW} updates, got {got}")]
    InvalidWindow {
        /// The value given.
        got: usize,
    },
    /// A χ² distribution with these degrees of freedom does not exist.
    #[error("χ² degrees of freedom must be finite and > 0, got {got}")]
    InvalidDegreesOfFreedom {
        /// The value given.
        got: f64,
    },
    /// An update report holds a non-finite or impossible value.
    #[error("update at t = {t_s} s: `{field}` is {value}")]
    InvalidUpdate {
        /// Time of the update [s].
        t_s: f64,
        /// Which value (`nis`, `innovation[2]`, `innovation_var[1]`, `t_s`).
        field: String,
        /// The value found.
        value: f64,
    },
}

/// How the statistics are judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConsistencyConfig {
    /// Two-sided confidence of every bound (0.95: the 2.5 % and 97.5 % quantiles).
    pub confidence: f64,
    /// Updates in the trailing window of the averaged NIS; also the number of updates the
    /// run's mean is judged as (see [`ConsistencyReport::judged_over`]).
    pub window: usize,
}

impl Default for ConsistencyConfig {
    fn default() -> Self {
        Self {
            confidence: DEFAULT_CONFIDENCE,
            window: DEFAULT_WINDOW,
        }
    }
}

impl ConsistencyConfig {
    /// Check the settings.
    pub fn validate(&self) -> Result<(), ConsistencyError> {
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(ConsistencyError::InvalidConfidence {
                got: self.confidence,
            });
        }
        if !(1..=MAX_WINDOW).contains(&self.window) {
            return Err(ConsistencyError::InvalidWindow { got: self.window });
        }
        Ok(())
    }
}

/// What the NIS says about the filter's noise settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// NIS above its bounds: S = H P⁻ Hᵀ + R is smaller than the innovations show, so Q or R
    /// is too small (the filter trusts itself or the sensor too much).
    TooTight,
    /// NIS inside its bounds.
    Consistent,
    /// NIS below its bounds: S is larger than the innovations show, so Q or R is too large.
    TooLoose,
}

impl Verdict {
    /// Short name (JSON, CSV).
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::TooTight => "too_tight",
            Self::Consistent => "consistent",
            Self::TooLoose => "too_loose",
        }
    }

    /// The verdict for people.
    pub fn describe(&self) -> &'static str {
        match self {
            Self::TooTight => "Q/R too tight (NIS too high)",
            Self::Consistent => "consistent",
            Self::TooLoose => "Q/R too loose (NIS too low)",
        }
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.describe())
    }
}

/// A two-sided interval [lo, hi] of a χ²-distributed statistic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChiSquareBounds {
    /// Lower bound ((1 − confidence)/2 quantile).
    pub lo: f64,
    /// Upper bound ((1 + confidence)/2 quantile).
    pub hi: f64,
}

impl ChiSquareBounds {
    /// Where `v` lies: above the interval (too tight), inside, or below (too loose).
    pub fn judge(&self, v: f64) -> Verdict {
        if v > self.hi {
            Verdict::TooTight
        } else if v < self.lo {
            Verdict::TooLoose
        } else {
            Verdict::Consistent
        }
    }

    /// Whether `v` lies inside [lo, hi].
    pub fn contains(&self, v: f64) -> bool {
        self.judge(v) == Verdict::Consistent
    }

    /// The interval divided by `n` (a sum's bounds → its mean's).
    fn per(self, n: f64) -> Self {
        Self {
            lo: self.lo / n,
            hi: self.hi / n,
        }
    }
}

/// Two-sided `confidence` bounds of a χ² variable with `dof` degrees of freedom (statrs).
pub fn chi_square_bounds(dof: f64, confidence: f64) -> Result<ChiSquareBounds, ConsistencyError> {
    if !(confidence > 0.0 && confidence < 1.0) {
        return Err(ConsistencyError::InvalidConfidence { got: confidence });
    }
    if !(dof.is_finite() && dof > 0.0) {
        return Err(ConsistencyError::InvalidDegreesOfFreedom { got: dof });
    }
    let chi2 =
        ChiSquared::new(dof).map_err(|_| ConsistencyError::InvalidDegreesOfFreedom { got: dof })?;
    let tail = 0.5 * (1.0 - confidence);
    Ok(ChiSquareBounds {
        lo: quantile(&chi2, tail),
        hi: quantile(&chi2, 1.0 - tail),
    })
}

/// `p`-quantile of `chi2`: statrs's own, or where that is not finite (statrs 0.18 returns
/// NaN for the lower tail of χ²(1), whose density is unbounded at 0) the root of
/// cdf(x) = p by bisection on statrs's cdf, to 1e-12 relative.
fn quantile(chi2: &ChiSquared, p: f64) -> f64 {
    let q = chi2.inverse_cdf(p);
    if q.is_finite() {
        return q;
    }
    let (mut lo, mut hi) = (0.0f64, chi2.freedom().max(1.0));
    while chi2.cdf(hi) < p {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2.cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Bounds of one update's NIS: χ²(m) for an m-dimensional measurement.
pub fn nis_bounds(dim: usize, confidence: f64) -> Result<ChiSquareBounds, ConsistencyError> {
    chi_square_bounds(dim as f64, confidence)
}

/// Bounds of the NIS averaged over `n` updates: the sum of n independent χ²(m) is χ²(n·m),
/// so the average is χ²(n·m)/n.
pub fn mean_nis_bounds(
    dim: usize,
    n: usize,
    confidence: f64,
) -> Result<ChiSquareBounds, ConsistencyError> {
    Ok(chi_square_bounds((dim * n) as f64, confidence)?.per(n as f64))
}

/// Share of a standard normal variable outside ±2 (≈ 4.55 %): what the ±2σ share of a
/// consistent channel tends to.
pub fn expected_outside_two_sigma() -> f64 {
    // Normal::new(0, 1) exists; the fallback is never taken.
    Normal::new(0.0, 1.0).map_or(0.0455, |n| 2.0 * n.cdf(-2.0))
}

/// One measurement update, as the consistency view plots it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdatePoint {
    /// Time of the update [s].
    pub t_s: f64,
    /// NIS = yᵀ S⁻¹ y.
    pub nis: f64,
    /// Mean NIS over the last `window_len` updates (this one included).
    pub window_mean_nis: f64,
    /// Updates in that mean (the window, or fewer at the start).
    pub window_len: usize,
    /// Bounds of that mean: χ²(window_len·m)/window_len.
    pub window_bounds: ChiSquareBounds,
    /// Innovation y = z − H x̂⁻ (SI: rad, rad/s).
    pub innovation: [f64; MEASUREMENT_DIM],
    /// √S_ii, the innovation's predicted standard deviation (SI).
    pub innovation_std: [f64; MEASUREMENT_DIM],
    /// Whether the update was applied (a gated one is judged too: its S was known).
    pub accepted: bool,
}

impl UpdatePoint {
    /// Normalised innovations y_i/√S_ii (dimensionless; ±2 is the 2σ band).
    pub fn normalised(&self) -> [f64; MEASUREMENT_DIM] {
        std::array::from_fn(|i| self.innovation[i] / self.innovation_std[i])
    }
}

/// Running statistics for a live loop: push each record's update report, get its
/// [`UpdatePoint`] (NIS, trailing-window mean and bounds). Bounded memory: the window's NIS
/// values and the bounds of each window length up to the window.
#[derive(Debug, Clone)]
pub struct ConsistencyMonitor {
    cfg: ConsistencyConfig,
    nis_bounds: ChiSquareBounds,
    /// Bounds of the mean over n updates, index n − 1, filled as the window fills.
    window_bounds: Vec<ChiSquareBounds>,
    recent: VecDeque<f64>,
    skipped: usize,
}

impl ConsistencyMonitor {
    /// A monitor with these settings (checked).
    pub fn new(cfg: ConsistencyConfig) -> Result<Self, ConsistencyError> {
        cfg.validate()?;
        Ok(Self {
            nis_bounds: nis_bounds(MEASUREMENT_DIM, cfg.confidence)?,
            window_bounds: Vec::new(),
            recent: VecDeque::with_capacity(cfg.window),
            skipped: 0,
            cfg,
        })
    }

    /// The settings.
    pub fn config(&self) -> &ConsistencyConfig {
        &self.cfg
    }

    /// Bounds of one update's NIS (χ²(m)).
    pub fn nis_bounds(&self) -> ChiSquareBounds {
        self.nis_bounds
    }

    /// Updates pushed without a NIS (S not positive definite, or a file without the column).
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    /// Forget the window (after a filter reset).
    pub fn clear(&mut self) {
        self.recent.clear();
        self.skipped = 0;
    }

    /// Take one update at `t_s`: its point, or `None` when it has no NIS. A non-finite or
    /// impossible value (a negative variance) is an error and changes nothing.
    pub fn push(
        &mut self,
        t_s: f64,
        u: &UpdateReport,
    ) -> Result<Option<UpdatePoint>, ConsistencyError> {
        let Some(nis) = u.nis else {
            self.skipped += 1;
            return Ok(None);
        };
        let bad = |field: String, value: f64| ConsistencyError::InvalidUpdate { t_s, field, value };
        if !t_s.is_finite() {
            return Err(bad("t_s".into(), t_s));
        }
        if !(nis.is_finite() && nis >= 0.0) {
            return Err(bad("nis".into(), nis));
        }
        for i in 0..MEASUREMENT_DIM {
            if !u.innovation[i].is_finite() {
                return Err(bad(format!("innovation[{i}]"), u.innovation[i]));
            }
            let v = u.innovation_var[i];
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(format!("innovation_var[{i}]"), v));
            }
        }
        if self.recent.len() == self.cfg.window {
            self.recent.pop_front();
        }
        self.recent.push_back(nis);
        let n = self.recent.len();
        while self.window_bounds.len() < n {
            let k = self.window_bounds.len() + 1;
            self.window_bounds
                .push(mean_nis_bounds(MEASUREMENT_DIM, k, self.cfg.confidence)?);
        }
        // Summed afresh each time (≤ window values): no drift, the same bits on every replay.
        let mean = self.recent.iter().sum::<f64>() / n as f64;
        Ok(Some(UpdatePoint {
            t_s,
            nis,
            window_mean_nis: mean,
            window_len: n,
            window_bounds: self.window_bounds[n - 1],
            innovation: u.innovation,
            innovation_std: u.innovation_var.map(f64::sqrt),
            accepted: u.accepted,
        }))
    }
}

/// One channel of z over a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelConsistency {
    /// Mean of (y_i/√S_ii)²: 1 when the channel is consistent.
    pub mean_normalised_sq: f64,
    /// Its bounds: χ²(N)/N with N = [`ConsistencyReport::judged_over`].
    pub bounds: ChiSquareBounds,
    /// Share of updates with |y_i| > 2√S_ii (≈ 4.55 % when consistent and Gaussian).
    pub outside_two_sigma: f64,
    /// RMS innovation (SI: rad or rad/s).
    pub rms_innovation: f64,
    /// RMS of √S_ii, the predicted innovation std (SI).
    pub rms_predicted_std: f64,
    /// Lag-1 autocorrelation of y_i/√S_ii (0 for the white innovations of an optimal filter;
    /// clearly positive when the model lags the measurement, e.g. Q too small).
    pub lag1_autocorrelation: f64,
    /// What [`Self::mean_normalised_sq`] says.
    pub verdict: Verdict,
}

/// The statistics of a run of updates (a recording, a replay, the app's history).
#[derive(Debug, Clone, PartialEq)]
pub struct ConsistencyReport {
    /// The settings used.
    pub config: ConsistencyConfig,
    /// Measurement dimension m.
    pub dim: usize,
    /// Updates judged (those with a NIS).
    pub updates: usize,
    /// Updates without a NIS (S not positive definite, or read from a file without it).
    pub skipped: usize,
    /// Judged updates that were not applied (gated).
    pub refused: usize,
    /// Mean NIS (m when consistent).
    pub mean_nis: f64,
    /// Bounds of one update's NIS (χ²(m)).
    pub nis_bounds: ChiSquareBounds,
    /// Share of updates whose NIS is outside [`Self::nis_bounds`] (1 − confidence when
    /// consistent).
    pub outside_fraction: f64,
    /// Share above the upper bound.
    pub above_fraction: f64,
    /// Share below the lower bound.
    pub below_fraction: f64,
    /// N of the verdict: min(updates, window). The run's mean NIS is judged as the average of
    /// N updates, because a real filter's innovations are correlated in time and bounds over
    /// thousands of updates would call a few-percent mismatch inconsistent.
    pub judged_over: usize,
    /// Bounds of the verdict: χ²(N·m)/N with N = [`Self::judged_over`].
    pub mean_bounds: ChiSquareBounds,
    /// The textbook bounds of the run's mean over all its updates (χ²(updates·m)/updates),
    /// for independent innovations.
    pub strict_mean_bounds: ChiSquareBounds,
    /// Share of full windows whose mean NIS is outside the window's bounds.
    pub window_outside_fraction: f64,
    /// Per channel θ, θ̇, ψ, ψ̇.
    pub channels: [ChannelConsistency; MEASUREMENT_DIM],
    /// The run's verdict: [`Self::mean_nis`] against [`Self::mean_bounds`].
    pub verdict: Verdict,
    /// Innovation negative log-likelihood Σ ½ (ln det S + NIS) (SI units, without the constant
    /// ½ m ln 2π per update), when every judged update carries √det S.
    pub nll: Option<f64>,
    /// Every judged update, in order.
    pub points: Vec<UpdatePoint>,
}

impl ConsistencyReport {
    /// Whether the run's mean NIS is also inside the strict bounds.
    pub fn strictly_consistent(&self) -> bool {
        self.strict_mean_bounds.contains(self.mean_nis)
    }
}

/// The statistics of `updates` (time and report of each measurement update, in order).
/// From records: `recs.iter().filter_map(|r| r.estimate.update.as_ref().map(|u| (r.t_s, u)))`;
/// from a replay: `ReplayOutput::updates`.
pub fn analyse<'a>(
    updates: impl IntoIterator<Item = (f64, &'a UpdateReport)>,
    cfg: &ConsistencyConfig,
) -> Result<ConsistencyReport, ConsistencyError> {
    let mut mon = ConsistencyMonitor::new(*cfg)?;
    let mut points = Vec::new();
    let mut nll = Some(0.0);
    for (t_s, u) in updates {
        if let Some(p) = mon.push(t_s, u)? {
            nll = nll
                .zip(u.ln_det_s())
                .map(|(acc, ld)| acc + 0.5 * (ld + p.nis));
            points.push(p);
        }
    }
    let n = points.len();
    if n == 0 {
        return Err(ConsistencyError::NoUpdates {
            skipped: mon.skipped(),
        });
    }
    let nf = n as f64;
    let m = MEASUREMENT_DIM;
    let nis_b = mon.nis_bounds();
    let mean_nis = points.iter().map(|p| p.nis).sum::<f64>() / nf;
    let share =
        |f: &dyn Fn(&UpdatePoint) -> bool| points.iter().filter(|p| f(p)).count() as f64 / nf;
    let above = share(&|p| p.nis > nis_b.hi);
    let below = share(&|p| p.nis < nis_b.lo);
    let judged_over = n.min(cfg.window);
    let mean_bounds = mean_nis_bounds(m, judged_over, cfg.confidence)?;
    let full: Vec<&UpdatePoint> = points
        .iter()
        .filter(|p| p.window_len == cfg.window)
        .collect();
    let window_outside = if full.is_empty() {
        0.0
    } else {
        full.iter()
            .filter(|p| !p.window_bounds.contains(p.window_mean_nis))
            .count() as f64
            / full.len() as f64
    };
    let channel_bounds =
        chi_square_bounds(judged_over as f64, cfg.confidence)?.per(judged_over as f64);
    let channels = std::array::from_fn(|i| channel_consistency(&points, i, channel_bounds));
    Ok(ConsistencyReport {
        config: *cfg,
        dim: m,
        updates: n,
        skipped: mon.skipped(),
        refused: points.iter().filter(|p| !p.accepted).count(),
        mean_nis,
        nis_bounds: nis_b,
        outside_fraction: above + below,
        above_fraction: above,
        below_fraction: below,
        judged_over,
        mean_bounds,
        strict_mean_bounds: mean_nis_bounds(m, n, cfg.confidence)?,
        window_outside_fraction: window_outside,
        channels,
        verdict: mean_bounds.judge(mean_nis),
        nll,
        points,
    })
}

/// The statistics of channel `i` of z over `points` (in order), its mean (y_i/√S_ii)² judged
/// against `bounds` (χ²(N)/N: `mean_nis_bounds(1, N, confidence)`): the per-channel part of
/// [`analyse`], for a view that keeps its own points (the app's live window). `points` empty
/// gives NaN means.
pub fn channel_consistency(
    points: &[UpdatePoint],
    i: usize,
    bounds: ChiSquareBounds,
) -> ChannelConsistency {
    let n = points.len();
    let nf = n as f64;
    let nu: Vec<f64> = points.iter().map(|p| p.normalised()[i]).collect();
    let mean_sq = nu.iter().map(|v| v * v).sum::<f64>() / nf;
    let lag1 = if n > 1 && mean_sq > 0.0 {
        nu.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (nf - 1.0) / mean_sq
    } else {
        0.0
    };
    let rms = |f: &dyn Fn(&UpdatePoint) -> f64| {
        (points.iter().map(|p| f(p).powi(2)).sum::<f64>() / nf).sqrt()
    };
    ChannelConsistency {
        mean_normalised_sq: mean_sq,
        bounds,
        outside_two_sigma: nu.iter().filter(|v| v.abs() > 2.0).count() as f64 / nf,
        rms_innovation: rms(&|p| p.innovation[i]),
        rms_predicted_std: rms(&|p| p.innovation_std[i]),
        lag1_autocorrelation: lag1,
        verdict: bounds.judge(mean_sq),
    }
}

/// The innovation negative log-likelihood of `updates` (thesis eq. 3.73's S and y; the
/// Gaussian likelihood of the innovations): Σ ½ (ln det S + yᵀ S⁻¹ y) over the updates that
/// carry both terms, in SI units and without the constant ½ m ln 2π per update. Returns the
/// sum and the number of updates in it.
pub fn innovation_nll<'a>(updates: impl IntoIterator<Item = &'a UpdateReport>) -> (f64, usize) {
    let mut acc = 0.0;
    let mut n = 0;
    for u in updates {
        if let (Some(nis), Some(ld)) = (u.nis, u.ln_det_s()) {
            acc += 0.5 * (ld + nis);
            n += 1;
        }
    }
    (acc, n)
}

/// Columns of the per-update consistency CSV (`dtras replay --consistency-out`).
pub fn csv_columns() -> Vec<String> {
    let mut c: Vec<String> = [
        "t_s",
        "nis",
        "nis_lo",
        "nis_hi",
        "nis_window_mean",
        "nis_window_lo",
        "nis_window_hi",
    ]
    .iter()
    .map(|s| (*s).to_string())
    .collect();
    for (k, u) in CHANNEL_KEYS.iter().zip(CHANNEL_SUFFIXES) {
        c.push(format!("y_{k}_{u}"));
    }
    for (k, u) in CHANNEL_KEYS.iter().zip(CHANNEL_SUFFIXES) {
        c.push(format!("two_sigma_{k}_{u}"));
    }
    c.push("accepted".into());
    c
}

/// Write one row per judged update: time, NIS and its bounds, the window mean and its
/// bounds, the innovations and their ±2σ half-widths 2√S_ii in degrees, and whether the
/// update was applied (0/1).
pub fn write_csv<W: Write>(w: &mut W, report: &ConsistencyReport) -> std::io::Result<()> {
    writeln!(w, "{}", csv_columns().join(","))?;
    let b = report.nis_bounds;
    for p in &report.points {
        write!(
            w,
            "{},{},{},{},{},{},{}",
            p.t_s, p.nis, b.lo, b.hi, p.window_mean_nis, p.window_bounds.lo, p.window_bounds.hi
        )?;
        for v in p.innovation {
            write!(w, ",{}", rad_to_deg(v))?;
        }
        for s in p.innovation_std {
            write!(w, ",{}", rad_to_deg(2.0 * s))?;
        }
        writeln!(w, ",{}", u8::from(p.accepted))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// Updates whose innovations are drawn with variance `true_var` while the filter claims
    /// `claimed_var` (diagonal S), so the NIS mean is m · true/claimed.
    fn updates(n: usize, true_var: f64, claimed_var: f64, seed: u64) -> Vec<UpdateReport> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let y: [f64; 4] = std::array::from_fn(|_| {
                    let e: f64 = StandardNormal.sample(&mut rng);
                    e * true_var.sqrt()
                });
                UpdateReport {
                    innovation: y,
                    innovation_var: [claimed_var; 4],
                    gate_ratio: 0.0,
                    accepted: true,
                    nis: Some(y.iter().map(|v| v * v / claimed_var).sum()),
                    sqrt_det_s: Some(claimed_var.powi(2)),
                }
            })
            .collect()
    }

    fn report(u: &[UpdateReport]) -> ConsistencyReport {
        let t: Vec<(f64, &UpdateReport)> = u
            .iter()
            .enumerate()
            .map(|(k, u)| (k as f64 * 0.01, u))
            .collect();
        analyse(t, &ConsistencyConfig::default()).expect("updates")
    }

    #[test]
    fn chi_square_bounds_match_the_published_quantiles() {
        // χ²(1): 0.000982, 5.024; χ²(4): 0.4844, 11.143 (two-sided 95 %).
        let b = nis_bounds(1, 0.95).expect("dof 1");
        assert!((b.lo - 0.000_982_07).abs() < 1e-6, "{b:?}");
        assert!((b.hi - 5.023_886).abs() < 1e-4, "{b:?}");
        let b = nis_bounds(4, 0.95).expect("dof 4");
        assert!((b.lo - 0.484_418_6).abs() < 1e-5, "{b:?}");
        assert!((b.hi - 11.143_29).abs() < 1e-4, "{b:?}");
        // χ²(400)/100 (a window of 100 updates of a 4-d measurement): 3.4648, 4.5731 by the
        // Wilson–Hilferty approximation, accurate to ~1e-4 at 400 degrees of freedom.
        let b = mean_nis_bounds(4, 100, 0.95).expect("dof 400");
        assert!((b.lo - 3.4648).abs() < 2e-3, "{b:?}");
        assert!((b.hi - 4.5731).abs() < 2e-3, "{b:?}");
        assert!((expected_outside_two_sigma() - 0.0455).abs() < 1e-4);
    }

    #[test]
    fn bad_settings_are_refused_with_their_values() {
        assert_eq!(
            ConsistencyMonitor::new(ConsistencyConfig {
                confidence: 1.0,
                window: 10
            })
            .unwrap_err(),
            ConsistencyError::InvalidConfidence { got: 1.0 }
        );
        assert_eq!(
            ConsistencyConfig {
                confidence: 0.9,
                window: 0
            }
            .validate()
            .unwrap_err(),
            ConsistencyError::InvalidWindow { got: 0 }
        );
        assert!(chi_square_bounds(f64::NAN, 0.95).is_err());
    }

    #[test]
    fn matched_innovations_are_consistent_with_mean_nis_near_m() {
        let r = report(&updates(3000, 2e-4, 2e-4, 1));
        assert_eq!(r.verdict, Verdict::Consistent, "{}", r.mean_nis);
        assert!((r.mean_nis - 4.0).abs() < 0.15, "{}", r.mean_nis);
        assert!(
            r.strictly_consistent(),
            "white matched innovations pass the strict test"
        );
        assert!(
            (r.outside_fraction - 0.05).abs() < 0.015,
            "{}",
            r.outside_fraction
        );
        assert!(
            r.window_outside_fraction < 0.2,
            "{}",
            r.window_outside_fraction
        );
        for c in &r.channels {
            assert_eq!(c.verdict, Verdict::Consistent);
            assert!((c.outside_two_sigma - 0.0455).abs() < 0.015);
            assert!(c.lag1_autocorrelation.abs() < 0.06);
        }
    }

    #[test]
    fn claimed_variance_ten_times_too_small_is_too_tight_and_ten_times_too_large_too_loose() {
        let tight = report(&updates(500, 1e-3, 1e-4, 2));
        assert_eq!(tight.verdict, Verdict::TooTight);
        assert!(tight.mean_nis > 30.0);
        assert!(tight
            .channels
            .iter()
            .all(|c| c.verdict == Verdict::TooTight));
        let loose = report(&updates(500, 1e-5, 1e-4, 3));
        assert_eq!(loose.verdict, Verdict::TooLoose);
        assert!(loose.below_fraction > 0.5);
    }

    #[test]
    fn the_window_mean_follows_the_last_updates_and_its_bounds_narrow_as_it_fills() {
        let u = updates(150, 1e-4, 1e-4, 4);
        let r = report(&u);
        let p = &r.points;
        assert_eq!(
            (p[0].window_len, p[99].window_len, p[149].window_len),
            (1, 100, 100)
        );
        let last: f64 = u[50..].iter().map(|u| u.nis.expect("set")).sum::<f64>() / 100.0;
        assert!((p[149].window_mean_nis - last).abs() < 1e-12);
        assert!(p[0].window_bounds.hi > p[99].window_bounds.hi);
        assert_eq!(p[0].window_bounds, r.nis_bounds);
    }

    #[test]
    fn updates_without_nis_are_skipped_and_none_at_all_is_an_error() {
        let mut u = updates(10, 1e-4, 1e-4, 5);
        u[3].nis = None;
        let r = report(&u);
        assert_eq!((r.updates, r.skipped), (9, 1));
        assert!(
            r.nll.is_some(),
            "nll kept when every judged update has √det S"
        );
        let none: Vec<UpdateReport> = u.iter().map(|x| UpdateReport { nis: None, ..*x }).collect();
        let t = none.iter().map(|u| (0.0, u));
        assert_eq!(
            analyse(t, &ConsistencyConfig::default()).unwrap_err(),
            ConsistencyError::NoUpdates { skipped: 10 }
        );
    }

    #[test]
    fn a_non_finite_update_is_refused_naming_the_field() {
        let mut u = updates(3, 1e-4, 1e-4, 6);
        u[1].innovation[2] = f64::NAN;
        let t = u.iter().enumerate().map(|(k, u)| (k as f64, u));
        let e = analyse(t, &ConsistencyConfig::default()).unwrap_err();
        assert!(e.to_string().contains("`innovation[2]`"), "{e}");
        assert!(e.to_string().contains("t = 1 s"), "{e}");
    }

    #[test]
    fn nll_is_half_log_det_plus_half_nis_and_is_smallest_at_the_true_variance() {
        let nll_at = |claimed: f64| {
            let u = updates(2000, 1e-4, claimed, 7);
            let (v, n) = innovation_nll(&u);
            assert_eq!(n, 2000);
            let r = report(&u);
            assert!((r.nll.expect("√det S known") - v).abs() < 1e-9 * v.abs());
            v
        };
        let at = nll_at(1e-4);
        assert!(at < nll_at(0.8e-4) && at < nll_at(1.25e-4));
        let u = updates(1, 1e-4, 1e-4, 8);
        let (v, _) = innovation_nll(&u);
        let expect = 0.5 * ((1e-4f64).powi(4).ln() + u[0].nis.expect("set"));
        assert!((v - expect).abs() < 1e-12);
    }

    #[test]
    fn the_csv_has_a_header_and_one_row_per_update_in_degrees() {
        let u = updates(5, 1e-4, 1e-4, 9);
        let r = report(&u);
        let mut out = Vec::new();
        write_csv(&mut out, &r).expect("write");
        let text = String::from_utf8(out).expect("utf8");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 6);
        assert!(
            lines[0].starts_with("t_s,nis,nis_lo,nis_hi,"),
            "{}",
            lines[0]
        );
        assert!(lines[0].contains("y_theta_rate_dps") && lines[0].ends_with(",accepted"));
        let cols: Vec<f64> = lines[1]
            .split(',')
            .map(|v| v.parse().expect("number"))
            .collect();
        assert_eq!(cols.len(), csv_columns().len());
        assert!((cols[7] - u[0].innovation[0].to_degrees()).abs() < 1e-12);
        assert!((cols[11] - 2.0 * (1e-4f64).sqrt().to_degrees()).abs() < 1e-12);
    }
}
