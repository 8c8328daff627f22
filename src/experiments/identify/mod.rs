//! Dynamic identification from recordings (issue 14 item 3, the library part of
//! `dtras identify --dynamic`): fit friction, motor time constant, inertia scales, cable
//! springs or ESC offsets — any scalar of the parameter file, or a motor's
//! `esc_zero_duty_pct` — to recorded sessions by nonlinear least squares on the simulated
//! response, and say how well each is determined.
//!
//! ```text
//!  Recording (record::fit_input) ─┐
//!  start ParamSet ────────────────┼─▶ Problem: x ─▶ ParamSet ─▶ open-loop replay of the
//!  names to fit (fit_param) ──────┘   recorded duties (open_loop) ─▶ r = sim − enc [counts]
//!        Nelder–Mead on Σr² ─▶ Gauss–Newton (both argmin) ─▶ J at the optimum
//!        ─▶ σ² = SSR/(N−p), cov = σ²(JᵀJ)⁻¹, correlations (covariance) ─▶ DynamicFit
//! ```
//!
//! It sits above `sim` (not in `model::identification`, which is static and below it) because
//! a candidate runs through the same plant simulation the recording came from.
//!
//! Files: `recording.rs` (what a session gives the fit), `fit_param.rs` (names, scaling),
//! `open_loop.rs` (the replay), `problem.rs` (residuals, cost, Jacobian for argmin),
//! `matrix.rs` (the Jacobian type for argmin's Gauss–Newton), `covariance.rs` (σ,
//! correlations, identifiability), `fit.rs` (the procedure), `outcome.rs` (the result, its
//! report and parameter file), `overlay.rs` (simulated vs recorded CSV).
//!
//! Must not: read or write files (callers pass recordings and writers), print, or change the
//! start parameter set it was given.

mod covariance;
pub mod fit;
pub mod fit_param;
mod matrix;
pub mod open_loop;
pub mod outcome;
pub mod overlay;
mod problem;
pub mod recording;

pub use fit::{fit, fit_with_progress, DynamicFitSpec, EXCITED_COUNTS};
pub use outcome::{DynamicFit, FittedValue, Overlay};
pub use problem::FitProgress;
pub use recording::{LiveEvent, Recording, RecordingSource};

use crate::error::SettingError;

/// Errors of a dynamic fit; each is one line naming what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    /// A name in `--fit` is not a parameter.
    #[error("unknown parameter `{name}` in --fit (known: {known})")]
    UnknownParameter {
        /// The name given.
        name: String,
        /// Every name accepted.
        known: String,
    },
    /// A name in `--fit` appears twice.
    #[error("parameter `{name}` appears twice in --fit")]
    Duplicate {
        /// The name.
        name: String,
    },
    /// A recording cannot be fitted (too short, times not increasing, non-finite values).
    #[error("{session}: field `{field}`: {reason}")]
    Recording {
        /// Session name.
        session: String,
        /// Field (column or part) at fault.
        field: String,
        /// What is wrong, with the value.
        reason: String,
    },
    /// A candidate's simulation failed.
    #[error("{session}: simulation failed: {reason}")]
    Simulation {
        /// Session name.
        session: String,
        /// Why.
        reason: String,
    },
    /// A candidate parameter set (or the start set) is out of range.
    #[error("parameters: {0}")]
    Setting(SettingError),
    /// Nothing can be fitted.
    #[error("nothing to fit: {0}")]
    Nothing(String),
    /// The optimiser failed to start.
    #[error("optimiser: {0}")]
    Optimiser(String),
    /// The fit's cancel flag was set (the app's Cancel).
    #[error("{CANCELLED}")]
    Cancelled,
}

/// The message of a fit stopped by its cancel flag.
pub const CANCELLED: &str = "fit cancelled";
