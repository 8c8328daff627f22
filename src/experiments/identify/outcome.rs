//! What a dynamic fit returns: the fitted values with their standard deviations, the
//! correlations, what could not be identified, the residuals per session and axis, the
//! simulated and recorded responses for an overlay, and the parameter set to write (the start
//! set with the fitted values, provenance `fitted`, their σ and a `[dynamic_identification]`
//! section naming the sessions). [`report`] is the text `dtras identify --dynamic` prints.
//!
//! Must not: run a fit, or write files.

use super::fit_param::FitParam;
use crate::model::params::{DynamicIdentificationReport, ResidualSummary};
use crate::model::ParamSet;
use std::fmt::Write as _;

/// How a candidate is simulated (written into the parameter file's report).
pub const SIMULATION: &str = "open-loop replay of the recorded duties through the simulated plant, from the recorded start state; residual = simulated − encoder angle";

/// One fitted parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedValue {
    /// Name as `--fit` takes it.
    pub name: String,
    /// Unit of the values.
    pub unit: String,
    /// Start value.
    pub start: f64,
    /// Fitted value.
    pub value: f64,
    /// Standard deviation (1σ), corrected for residuals correlated in time (the one reported
    /// and written); None when the covariance could not be formed.
    pub std: Option<f64>,
    /// The textbook σ (JᵀJ)⁻¹ one, which takes the residuals as independent.
    pub std_white: Option<f64>,
}

/// Recorded and simulated responses of one session (for the overlay CSV and a panel).
#[derive(Debug, Clone, PartialEq)]
pub struct Overlay {
    /// Session name.
    pub session: String,
    /// Axes (pitch, yaw) that entered the fit.
    pub axes: [bool; 2],
    /// Tick times [s].
    pub t_s: Vec<f64>,
    /// Recorded (encoder) angles (θ, ψ) [rad].
    pub recorded_rad: Vec<[f64; 2]>,
    /// Simulated with the start parameters [rad].
    pub start_rad: Vec<[f64; 2]>,
    /// Simulated with the fitted parameters [rad].
    pub fitted_rad: Vec<[f64; 2]>,
}

/// The result of a dynamic fit.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicFit {
    /// The parameter set to write.
    pub params: ParamSet,
    /// Fitted parameters, in fit order.
    pub fitted: Vec<FittedValue>,
    /// Their correlation matrix (None when the covariance could not be formed).
    pub correlation: Option<Vec<Vec<f64>>>,
    /// Parameters asked for that these sessions do not identify, with the reason (kept at
    /// their start values).
    pub not_identifiable: Vec<(String, String)>,
    /// Residual standard deviation σ = √(SSR/(N − p)) [encoder counts] (NaN without a covariance).
    pub sigma_counts: f64,
    /// Lag window of the correlation correction per residual series (session, axis) [ticks].
    pub lags: Vec<usize>,
    /// Residuals N in the fit.
    pub samples: usize,
    /// Iterations of Nelder–Mead and of Gauss–Newton.
    pub iterations: [u64; 2],
    /// Simulations of every session run.
    pub evaluations: usize,
    /// Residual RMS per session and axis.
    pub residuals: Vec<ResidualSummary>,
    /// Responses per session.
    pub overlay: Vec<Overlay>,
    /// The start parameter file's name.
    pub start_name: String,
    /// Sessions and axes the fit does not explain (one line each).
    pub warnings: Vec<String>,
}

/// The start set with the fit recorded in it (see the module doc).
pub fn fitted_params(base: &ParamSet, active: &[FitParam], fit: &DynamicFit) -> ParamSet {
    let mut set = base.clone();
    let sessions: Vec<String> = fit.overlay.iter().map(|o| o.session.clone()).collect();
    let list = sessions.join(", ");
    for (f, v) in active.iter().zip(&fit.fitted) {
        let sd = v
            .std
            .map_or_else(|| "σ unknown".to_string(), |s| format!("± {s:.3e} (1σ)"));
        let source = format!(
            "dtras identify --dynamic on {list}: {:.6e} {sd} {}, from {:.6e}",
            v.value, v.unit, v.start
        );
        f.record(&mut set, v.value, v.std, &source);
    }
    set.name = format!("{} + dynamic fit to {list}", base.name);
    let p = fit.fitted.len();
    set.dynamic_identification = Some(DynamicIdentificationReport {
        sessions,
        start_params: fit.start_name.clone(),
        simulation: SIMULATION.into(),
        fitted: fit.fitted.iter().map(|v| v.name.clone()).collect(),
        start: fit.fitted.iter().map(|v| v.start).collect(),
        value: fit.fitted.iter().map(|v| v.value).collect(),
        // Without a covariance the σ is unknown; the report then holds none (p = 0 rows).
        std: fit.fitted.iter().map(|v| v.std.unwrap_or(0.0)).collect(),
        std_white: fit
            .fitted
            .iter()
            .map(|v| v.std_white.unwrap_or(0.0))
            .collect(),
        correlation: fit.correlation.clone().unwrap_or_else(|| identity(p)),
        not_identifiable: fit
            .not_identifiable
            .iter()
            .map(|(n, _)| n.clone())
            .collect(),
        residual_sigma_counts: if fit.sigma_counts.is_finite() {
            fit.sigma_counts
        } else {
            0.0
        },
        samples: fit.samples,
        iterations: fit.iterations.to_vec(),
        residual: fit.residuals.clone(),
    });
    set
}

fn identity(p: usize) -> Vec<Vec<f64>> {
    (0..p)
        .map(|i| (0..p).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect()
}

/// The text `dtras identify --dynamic` prints: residuals per session and axis, each fitted
/// value with its σ, the correlations, one warning line per parameter not identifiable, the
/// iterations.
pub fn report(fit: &DynamicFit) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Dynamic identification: {} session(s), {} residuals, {} parameter(s); {}",
        fit.overlay.len(),
        fit.samples,
        fit.fitted.len(),
        SIMULATION
    );
    for o in &fit.overlay {
        for (a, axis) in ["pitch", "yaw"].into_iter().enumerate() {
            if let Some(r) = fit
                .residuals
                .iter()
                .find(|r| r.session == o.session && r.axis == axis)
            {
                let _ = writeln!(
                    s,
                    "  {} {axis}: {} samples, residual RMS {:.4} deg (start {:.4} deg)",
                    o.session, r.samples, r.rms_deg, r.start_rms_deg
                );
            } else if !o.axes[a] {
                let _ = writeln!(
                    s,
                    "  {} {axis}: not excited (moves < {} encoder counts), left out",
                    o.session,
                    super::EXCITED_COUNTS
                );
            }
        }
    }
    let lags: Vec<String> = fit.lags.iter().map(usize::to_string).collect();
    let _ = writeln!(
        s,
        "Fitted values ± 1σ: residual σ = √(SSR/(N − p)) = {:.4} encoder counts; σ of each from the sandwich (JᵀJ)⁻¹ S (JᵀJ)⁻¹ for residuals correlated over {} ticks (the textbook σ²(JᵀJ)⁻¹ beside it, \"white\"):",
        fit.sigma_counts,
        lags.join("/")
    );
    for v in &fit.fitted {
        let rel = |sd: f64| {
            if v.value != 0.0 {
                format!(" ({:.2} %)", 100.0 * sd / v.value.abs())
            } else {
                String::new()
            }
        };
        let sd = match (v.std, v.std_white) {
            (Some(sd), Some(w)) => format!("± {sd:.4e}{} [white ± {w:.2e}]", rel(sd)),
            _ => "(σ unknown)".into(),
        };
        let _ = writeln!(
            s,
            "  {:<32} {:>13.6e} {} {sd}   (start {:.6e})",
            v.name, v.value, v.unit, v.start
        );
    }
    if let Some(c) = &fit.correlation {
        if c.len() > 1 {
            let _ = writeln!(s, "Correlations:");
            for (v, row) in fit.fitted.iter().zip(c) {
                let cells: Vec<String> = row.iter().map(|x| format!("{x:+.3}")).collect();
                let _ = writeln!(s, "  {:<32} {}", v.name, cells.join(" "));
            }
        }
    }
    for w in &fit.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    for (name, why) in &fit.not_identifiable {
        let _ = writeln!(
            s,
            "warning: `{name}` is not identifiable from these sessions ({why}): kept at its start value, no σ"
        );
    }
    let _ = writeln!(
        s,
        "Iterations: Nelder–Mead {}, Gauss–Newton {}; {} simulations of every session",
        fit.iterations[0], fit.iterations[1], fit.evaluations
    );
    s
}
