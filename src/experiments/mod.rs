//! The experiments the thesis reports and the sweeps a user runs, as a library: the Table 5.1
//! step experiments and the Table 5.2 noise sweep ([`thesis_tables`]), sweeps over dotted-path
//! overrides of a scenario ([`sweep`]), the one call that turns a scenario and its records
//! into metrics ([`scenario_metrics`]), and the fit of a Kalman filter's Q and R to a recording
//! ([`qr_fit`]). The CLI (`dtras compare`, `dtras sweep`, `dtras figures`, `dtras replay`),
//! the app and the tests call this.
//!
//! Must not: parse command lines, print, or know about progress bars (callers pass a
//! callback).

pub mod frf;
pub mod identify;
pub mod montecarlo;
pub mod qr_fit;
pub mod shard;
pub mod sweep;
pub mod thesis_tables;
pub mod tune;

use crate::error::{FileError, SettingError};
use crate::metrics::{self, AxisMetrics, RunMetrics, Signal};
use crate::scenario::Scenario;
use crate::sim::{LoopRecord, SimError};
use crate::trajectory::Axis;

pub use sweep::{RunSettings, SweepPlan, SweepRow, METRIC_COLUMNS};
pub use thesis_tables::{Experiment, Outcome, TableFormat, CONTROLLERS, NOISE_LEVELS, NOMINAL_R};

/// Errors of an experiment or a sweep.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A scenario, parameter file or table failed to load.
    #[error(transparent)]
    File(#[from] FileError),
    /// An override or another setting is unknown or out of range.
    #[error(transparent)]
    Setting(#[from] SettingError),
    /// A sweep or experiment specification is malformed (`PATH=VALUES`, ranges).
    #[error("{0}")]
    Spec(String),
    /// A simulation could not be built.
    #[error("{run}: {error}")]
    Sim {
        /// Which run (`controller cfsf, estimator ekf`).
        run: String,
        /// Why.
        error: SimError,
    },
}

/// All metrics of a run of `sc` (SPEC §8): the scenario's trajectories, its settling band
/// and its encoder resolutions as the narrowest band.
pub fn scenario_metrics(sc: &Scenario, recs: &[LoopRecord]) -> RunMetrics {
    let enc = &sc.file.sensors.encoders;
    metrics::run_metrics(
        recs,
        [&sc.file.trajectory.pitch, &sc.file.trajectory.yaw],
        sc.file.metrics.settle_band_pct,
        [enc.pitch_rad_per_count(), enc.yaw_rad_per_count()],
    )
}

/// The metrics of one axis on the true state (always present in [`RunMetrics`]).
pub fn true_axis(m: &RunMetrics, axis: Axis) -> Option<&AxisMetrics> {
    m.axes
        .iter()
        .find(|a| a.axis == axis && a.signal == Signal::True)
}

/// Run a scenario to its end and return its records; `name` says which run in errors.
pub fn run(
    sc: &Scenario,
    name: impl FnOnce() -> String,
) -> Result<Vec<LoopRecord>, ExperimentError> {
    crate::sim::run_scenario(sc).map_err(|error| ExperimentError::Sim { run: name(), error })
}
