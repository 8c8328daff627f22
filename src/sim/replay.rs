//! Re-estimation of a recorded raw-sensor log: the telemetry CSV that `dtras sim` and the
//! hardware recorder write (docs/telemetry-format.md), read back by [`super::telemetry::read`]
//! into per-tick [`Measurement`]s and the duties that were applied, runs any estimator over them, so Q
//! and R can be re-tuned on recorded data. With the same estimator and settings the replay
//! reproduces the in-loop estimates: the IMU columns are shortest round-trip floats and the
//! duties are fed with the same one-tick delay as in the loop.
//!
//! Must not: run the plant, or accept a non-finite number from the file.

pub use super::telemetry::read::*;

#[cfg(test)]
use super::telemetry::CSV_COLUMNS;
use crate::estimation::{
    self, Estimate, EstimationError, Estimator, EstimatorContext, EstimatorSection, Measurement,
    UpdateReport,
};
#[cfg(test)]
use crate::model::RigState;
use crate::propulsion::MotorDuties;
use crate::scenario::Scenario;
use crate::sensors::EncoderConfig;
use std::io::Write;

/// The estimator context a scenario's simulation builds (same model, IMU settings and rate,
/// encoders and initial state as `Simulation::new`), so a replay sees what the loop saw.
pub fn context_from_scenario(sc: &Scenario) -> EstimatorContext {
    sc.estimator_context(sc.initial_state())
}

/// What a replay produced.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOutput {
    /// Tick times [s].
    pub t_s: Vec<f64>,
    /// One estimate per tick.
    pub estimates: Vec<Estimate>,
    /// RMS error against the true state [deg, deg/s, deg, deg/s], when the log has it.
    pub rms_vs_truth: Option<[f64; 4]>,
    /// RMS angle error against the encoder angles [θ deg, ψ deg].
    pub rms_vs_encoder_deg: [f64; 2],
}

impl ReplayOutput {
    /// Time and report of every measurement update, in order (what
    /// [`crate::estimation::consistency::analyse`] takes).
    pub fn updates(&self) -> impl Iterator<Item = (f64, &UpdateReport)> + '_ {
        self.t_s
            .iter()
            .zip(&self.estimates)
            .filter_map(|(t, e)| e.update.as_ref().map(|u| (*t, u)))
    }
}

/// How a replay feeds the estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// Step [s] (the loop's 1/rate); None: the time between rows.
    pub dt_s: Option<f64>,
    /// Give the estimator the log's true-state columns, as the simulation does (the hardware
    /// loop has no true state and gives none).
    pub feed_truth: bool,
    /// Rows (0-based, sorted) before whose tick the duties were set to zero between ticks (an
    /// emergency stop or a disarm): the estimator is fed zero duties there, as in the loop.
    pub zero_duties_rows: Vec<usize>,
    /// Duties applied before the first row (zero, except after a simulation's pre-roll).
    pub initial_duties: MotorDuties,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            dt_s: None,
            feed_truth: true,
            zero_duties_rows: Vec::new(),
            initial_duties: MotorDuties::zero(),
        }
    }
}

/// Everything a replay needs besides the log: which estimator with which settings, its
/// context (model, sensors, start state) and how to feed it.
#[derive(Debug, Clone)]
pub struct ReplaySetup {
    /// Estimator settings (kind included).
    pub section: EstimatorSection,
    /// Model, sensor settings and the state the estimator is reset to.
    pub ctx: EstimatorContext,
    /// Feeding.
    pub options: ReplayOptions,
    /// A simulated run that began after a pre-roll (`[initial] settle_s`): the scenario, with
    /// the replayed estimator in it, whose pre-roll is run again (it is deterministic) so the
    /// estimator starts where the run's did.
    pub pre_roll: Option<Box<crate::scenario::Scenario>>,
}

/// Build the estimator of `setup`, reset it to `setup.ctx.x0` (or bring it through the run's
/// pre-roll) and run it over `log`.
pub fn reestimate(
    log: &TelemetryLog,
    setup: &ReplaySetup,
) -> Result<ReplayOutput, EstimationError> {
    let mut options = setup.options.clone();
    let mut est = match &setup.pre_roll {
        Some(sc) => {
            let sim = super::Simulation::new(sc).map_err(|e| {
                EstimationError::InvalidSetting(crate::error::SettingError::new(
                    "initial.settle_s",
                    format!("the pre-roll cannot be run again: {e}"),
                ))
            })?;
            // The duties the pre-roll left applied reach the first tick, as in the run.
            options.initial_duties = sim.plant().duties();
            sim.into_estimator()
        }
        None => {
            let mut est = estimation::build(&setup.section, &setup.ctx)?;
            est.reset(&setup.ctx.x0);
            est
        }
    };
    Ok(replay_with(
        log,
        est.as_mut(),
        &options,
        &setup.ctx.encoders,
    ))
}

/// Run `est` over the log. The caller resets the estimator first. Tick k is stepped with the
/// duties of row k − 1 (those applied up to this tick; zero at the start) and `dt_s`, or with
/// the time step between rows when `dt_s` is `None`.
pub fn replay(
    log: &TelemetryLog,
    est: &mut dyn Estimator,
    dt_s: Option<f64>,
    encoders: &EncoderConfig,
) -> ReplayOutput {
    let opts = ReplayOptions {
        dt_s,
        ..Default::default()
    };
    replay_with(log, est, &opts, encoders)
}

/// [`replay`] with every feeding option (see [`ReplayOptions`]).
pub fn replay_with(
    log: &TelemetryLog,
    est: &mut dyn Estimator,
    opts: &ReplayOptions,
    encoders: &EncoderConfig,
) -> ReplayOutput {
    let dt_s = opts.dt_s;
    let n = log.rows.len();
    let mut out = ReplayOutput {
        t_s: Vec::with_capacity(n),
        estimates: Vec::with_capacity(n),
        rms_vs_truth: None,
        rms_vs_encoder_deg: [0.0; 2],
    };
    let mut duties = opts.initial_duties;
    let first_dt = match log.rows.get(1) {
        Some(r1) => r1.t_s - log.rows[0].t_s,
        None => 0.0,
    };
    let (mut sq_truth, mut sq_enc) = ([0.0; 4], [0.0; 2]);
    for (k, row) in log.rows.iter().enumerate() {
        let dt = dt_s.unwrap_or(if k == 0 {
            first_dt
        } else {
            row.t_s - log.rows[k - 1].t_s
        });
        let meas = Measurement {
            t_s: row.t_s,
            imu: row.imu,
            encoders: Some(row.encoders),
            truth: None,
        }
        .seen_by(est.kind(), row.truth.filter(|_| opts.feed_truth));
        if opts.zero_duties_rows.binary_search(&k).is_ok() {
            duties = MotorDuties::zero();
        }
        let e = est.step(dt, &meas, &duties);
        duties = row.duties;
        let x = e.state.to_array();
        if let Some(t) = row.truth {
            for (s, (a, b)) in sq_truth.iter_mut().zip(x.iter().zip(t.to_array())) {
                *s += (a - b).powi(2);
            }
        }
        let (th, ps) = encoders.angles_rad(&row.encoders);
        sq_enc[0] += (x[0] - th).powi(2);
        sq_enc[1] += (x[2] - ps).powi(2);
        out.t_s.push(row.t_s);
        out.estimates.push(e);
    }
    let nf = n.max(1) as f64;
    if log.has_truth() {
        out.rms_vs_truth = Some(sq_truth.map(|v| (v / nf).sqrt().to_degrees()));
    }
    out.rms_vs_encoder_deg = sq_enc.map(|v| (v / nf).sqrt().to_degrees());
    out
}

/// Columns of the estimate CSV that `dtras replay` writes.
pub const ESTIMATE_CSV_COLUMNS: &[&str] = &[
    "t_s",
    "est_theta_deg",
    "est_theta_rate_dps",
    "est_psi_deg",
    "est_psi_rate_dps",
    "est_theta_std_deg",
    "est_theta_rate_std_dps",
    "est_psi_std_deg",
    "est_psi_rate_std_dps",
    "est_theta_accel_dps2",
    "est_psi_accel_dps2",
    "est_rejected_count",
    "z_theta_deg",
    "z_theta_rate_dps",
    "z_psi_deg",
    "z_psi_rate_dps",
];

/// Write the estimates as CSV (degrees; the fused-measurement columns are empty on ticks
/// without a fresh IMU sample).
pub fn write_estimates_csv<W: Write>(w: &mut W, out: &ReplayOutput) -> std::io::Result<()> {
    writeln!(w, "{}", ESTIMATE_CSV_COLUMNS.join(","))?;
    for (t, e) in out.t_s.iter().zip(&out.estimates) {
        write!(w, "{t}")?;
        for v in e
            .state
            .to_array()
            .iter()
            .chain(&e.std_dev)
            .chain(&e.accel_rad_s2)
        {
            write!(w, ",{}", v.to_degrees())?;
        }
        write!(w, ",{}", e.rejected_count)?;
        match e.fused_measurement {
            Some(z) => {
                for v in z {
                    write!(w, ",{}", v.to_degrees())?;
                }
            }
            None => write!(w, ",,,,")?,
        }
        writeln!(w)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn header() -> String {
        CSV_COLUMNS.join(",")
    }

    #[test]
    fn zeroed_duties_and_no_truth_are_fed_as_asked() {
        struct Spy(Vec<(MotorDuties, bool)>);
        impl Estimator for Spy {
            fn kind(&self) -> crate::estimation::EstimatorKind {
                // The oracle: the one kind that may be fed the truth (here it is not asked to).
                crate::estimation::EstimatorKind::Truth
            }
            fn step(&mut self, _dt: f64, m: &Measurement, d: &MotorDuties) -> Estimate {
                self.0.push((*d, m.truth.is_some()));
                Estimate::default()
            }
            fn reset(&mut self, _x0: &RigState) {}
            fn set_config(&mut self, _c: &EstimatorSection) -> Result<(), EstimationError> {
                Ok(())
            }
        }
        let duty_row = |t: f64| -> String {
            CSV_COLUMNS
                .iter()
                .map(|c| match *c {
                    "t_s" => t.to_string(),
                    "duty_down_pct" => "50".into(),
                    "imu_fresh" => "1".into(),
                    _ => "0".into(),
                })
                .collect::<Vec<_>>()
                .join(",")
        };
        let text = format!(
            "{}\n{}\n{}\n{}\n",
            header(),
            duty_row(0.0),
            duty_row(0.005),
            duty_row(0.01)
        );
        let log = parse_log(&text, Path::new("x.csv")).expect("valid");
        let mut spy = Spy(Vec::new());
        let opts = ReplayOptions {
            dt_s: Some(0.005),
            feed_truth: false,
            zero_duties_rows: vec![2],
            ..Default::default()
        };
        replay_with(&log, &mut spy, &opts, &EncoderConfig::default());
        let downs: Vec<f64> = spy.0.iter().map(|(d, _)| d.down).collect();
        // Tick 0: nothing applied yet; tick 1: row 0's duties; tick 2: zeroed by the event.
        assert_eq!(downs, [0.0, 50.0, 0.0]);
        assert!(spy.0.iter().all(|(_, truth)| !truth));
    }
}
