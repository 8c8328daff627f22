//! What a dynamic fit reads from one recorded session: the recorded duties and times, the
//! encoder angles they are compared with, where the plant started, and the live changes to the
//! plant (pushes, holds) a replay must repeat. `record::fit_input` builds it from a session
//! folder; tests may build it in code.
//!
//! Must not: read files, or simulate.

use super::IdentifyError;
use crate::model::RigState;
use crate::propulsion::MotorDuties;
use crate::scenario::Scenario;
use crate::trajectory::Axis;

/// Where a recording came from: what the replay may assume about the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordingSource {
    /// The simulation: the scenario's disturbances and the live pushes and holds acted on the
    /// plant, and the replay applies them again.
    Simulation,
    /// The rig: nothing but the motors is known to have acted (the scenario's disturbances are
    /// the simulation's, not the room's), so the replay applies none.
    Hardware,
}

/// A live change to the plant, applied before the tick of row `row` (as the loop applied it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LiveEvent {
    /// A torque on an axis for a while (SPEC §7 push).
    Push {
        /// First row it acts on.
        row: usize,
        /// Axis.
        axis: Axis,
        /// Torque [N·m].
        torque_nm: f64,
        /// Duration [s].
        duration_s: f64,
    },
    /// The axis held at an angle until released.
    Hold {
        /// First row it acts on.
        row: usize,
        /// Axis.
        axis: Axis,
        /// Held angle [rad].
        angle_rad: f64,
    },
    /// The hold ends.
    Release {
        /// First row it acts on.
        row: usize,
    },
}

impl LiveEvent {
    /// The row the change acts from.
    pub fn row(&self) -> usize {
        match self {
            Self::Push { row, .. } | Self::Hold { row, .. } | Self::Release { row } => *row,
        }
    }
}

/// One session as the fit sees it: one row per control tick.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Session name (its folder's name) for reports, provenance and errors.
    pub name: String,
    /// The scenario as run: rates, encoders, disturbances (its parameters are ignored: the
    /// fit supplies each candidate's).
    pub scenario: Scenario,
    /// Simulation or rig.
    pub source: RecordingSource,
    /// Tick times [s], strictly increasing.
    pub t_s: Vec<f64>,
    /// Duties applied from each tick on [%] (the `duty_*_pct` columns).
    pub duties: Vec<MotorDuties>,
    /// Measured angles (θ, ψ) [rad] at each tick: the encoders' (the rig's ground truth, SPEC
    /// §0), at the centre of the count, with the rig's power-up pose added on hardware.
    pub measured_rad: Vec<[f64; 2]>,
    /// Encoder count sizes (pitch, yaw) [rad]: the unit of the residual.
    pub count_rad: [f64; 2],
    /// The rigid-body state at the first row.
    pub x0: RigState,
    /// Whether the motors stood still at the first row (a run recorded from its first tick
    /// without a pre-roll); otherwise they run at the steady speed of the first row's duties.
    pub motors_at_rest: bool,
    /// Live pushes and holds, in row order.
    pub live: Vec<LiveEvent>,
}

/// Fewest rows a recording must have to be fitted.
pub const MIN_ROWS: usize = 10;

impl Recording {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether the recording has no rows.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Check lengths, times and that every number is finite; the error names the session and
    /// the field.
    pub fn validate(&self) -> Result<(), IdentifyError> {
        let bad = |field: &str, reason: String| IdentifyError::Recording {
            session: self.name.clone(),
            field: field.to_string(),
            reason,
        };
        let n = self.t_s.len();
        if n < MIN_ROWS {
            return Err(bad(
                "t_s",
                format!("has {n} rows, a fit needs at least {MIN_ROWS}"),
            ));
        }
        if self.duties.len() != n || self.measured_rad.len() != n {
            return Err(bad(
                "rows",
                format!(
                    "{n} times, {} duty rows, {} angle rows",
                    self.duties.len(),
                    self.measured_rad.len()
                ),
            ));
        }
        for (k, w) in self.t_s.windows(2).enumerate() {
            if !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]) {
                return Err(bad(
                    "t_s",
                    format!("row {}: time must increase, {} after {}", k + 1, w[1], w[0]),
                ));
            }
        }
        if let Some(k) = self.duties.iter().position(|d| !d.is_finite()) {
            return Err(bad("duty_pct", format!("row {k}: not a finite duty")));
        }
        if let Some(k) = self
            .measured_rad
            .iter()
            .position(|a| !(a[0].is_finite() && a[1].is_finite()))
        {
            return Err(bad("angle", format!("row {k}: not a finite angle")));
        }
        if !self.x0.is_finite() {
            return Err(bad("x0", "the start state is not finite".into()));
        }
        if !self.count_rad.iter().all(|q| q.is_finite() && *q > 0.0) {
            return Err(bad(
                "encoders",
                format!("count sizes must be > 0, got {:?}", self.count_rad),
            ));
        }
        if let Some(e) = self.live.iter().find(|e| e.row() >= n) {
            return Err(bad(
                "events",
                format!("an event at row {} is past the last row {}", e.row(), n - 1),
            ));
        }
        Ok(())
    }

    /// Range of the measured angle of `axis` (0 pitch, 1 yaw) [encoder counts]: how much the
    /// recording excites it.
    pub fn range_counts(&self, axis: usize) -> f64 {
        let (lo, hi) = self
            .measured_rad
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), a| {
                (lo.min(a[axis]), hi.max(a[axis]))
            });
        (hi - lo) / self.count_rad[axis]
    }
}
