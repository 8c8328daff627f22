//! Re-estimation of a recorded raw-sensor log: reads the telemetry CSV that `dtras sim` writes
//! (and the hardware recorder will write; docs/telemetry-format.md) back into per-tick
//! [`Measurement`]s and the duties that were applied, and runs any estimator over them, so Q
//! and R can be re-tuned on recorded data. With the same estimator and settings the replay
//! reproduces the in-loop estimates: the IMU columns are shortest round-trip floats and the
//! duties are fed with the same one-tick delay as in the loop.
//!
//! Must not: run the plant, or accept a non-finite number from the file.

use super::telemetry::CSV_COLUMNS;
use crate::estimation::{Estimate, Estimator, EstimatorContext, Measurement};
use crate::model::{Model, RigState};
use crate::propulsion::MotorDuties;
use crate::scenario::Scenario;
use crate::sensors::{EncoderConfig, EncoderReading, ImuSample};
use crate::units::deg_to_rad;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Errors reading a log.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file could not be read.
    #[error("cannot read log {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// A required column is missing from the header.
    #[error("{path}:1: missing column `{column}`")]
    MissingColumn {
        /// File.
        path: PathBuf,
        /// Column name.
        column: String,
    },
    /// A value cannot be used.
    #[error("{path}:{line}: column `{column}`: {reason}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// What is wrong.
        reason: String,
    },
    /// The log has no data rows.
    #[error("{path}: no data rows")]
    Empty {
        /// File.
        path: PathBuf,
    },
}

/// Columns a log must have (the raw-sensor part of [`CSV_COLUMNS`]).
pub const REQUIRED_COLUMNS: &[&str] = &[
    "t_s",
    "imu_fresh",
    "gyro_x_dps",
    "gyro_y_dps",
    "gyro_z_dps",
    "accel_x_mps2",
    "accel_y_mps2",
    "accel_z_mps2",
    "mag_x_ut",
    "mag_y_ut",
    "mag_z_ut",
    "enc_pitch_counts",
    "enc_yaw_counts",
    "duty_down_pct",
    "duty_up_pct",
    "duty_left_pct",
    "duty_right_pct",
];

/// True-state columns (present in simulation logs only).
pub const TRUTH_COLUMNS: [&str; 4] = ["theta_deg", "theta_rate_dps", "psi_deg", "psi_rate_dps"];

/// In-loop estimate columns (optional).
pub const ESTIMATE_COLUMNS: [&str; 4] = [
    "est_theta_deg",
    "est_theta_rate_dps",
    "est_psi_deg",
    "est_psi_rate_dps",
];

/// One control tick of a log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogRow {
    /// Time [s].
    pub t_s: f64,
    /// The IMU sample, when one arrived in this tick (`imu_fresh = 1`).
    pub imu: Option<ImuSample>,
    /// Encoder counts.
    pub encoders: EncoderReading,
    /// Duties applied from this tick on [%].
    pub duties: MotorDuties,
    /// True state, when the log has it (SI).
    pub truth: Option<RigState>,
    /// The estimate recorded in the loop, when the log has it (SI).
    pub logged_estimate: Option<RigState>,
}

/// A parsed log.
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryLog {
    /// Rows in file order.
    pub rows: Vec<LogRow>,
}

impl TelemetryLog {
    /// Whether every row has the true state.
    pub fn has_truth(&self) -> bool {
        !self.rows.is_empty() && self.rows.iter().all(|r| r.truth.is_some())
    }
}

/// Read and parse a log file.
pub fn read_log(path: &Path) -> Result<TelemetryLog, ReplayError> {
    let text = std::fs::read_to_string(path).map_err(|source| ReplayError::Io {
        path: path.into(),
        source,
    })?;
    parse_log(&text, path)
}

/// Parse log text (`path` names it in errors). Columns are found by name, so extra columns
/// and any order are accepted.
pub fn parse_log(text: &str, path: &Path) -> Result<TelemetryLog, ReplayError> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = rdr
        .headers()
        .map_err(|e| ReplayError::Invalid {
            path: path.into(),
            line: 1,
            column: String::new(),
            reason: e.to_string(),
        })?
        .clone();
    let find = |name: &str| headers.iter().position(|h| h == name);
    let mut req = [0usize; 17];
    for (slot, name) in req.iter_mut().zip(REQUIRED_COLUMNS) {
        *slot = find(name).ok_or_else(|| ReplayError::MissingColumn {
            path: path.into(),
            column: (*name).into(),
        })?;
    }
    let opt4 = |names: [&str; 4]| -> Option<[usize; 4]> {
        let v: Vec<usize> = names.iter().filter_map(|n| find(n)).collect();
        (v.len() == 4).then(|| [v[0], v[1], v[2], v[3]])
    };
    let truth_idx = opt4(TRUTH_COLUMNS);
    let est_idx = opt4(ESTIMATE_COLUMNS);
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| ReplayError::Invalid {
            path: path.into(),
            line: e.position().map(|p| p.line()).unwrap_or(0),
            column: String::new(),
            reason: e.to_string(),
        })?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        let bad = |col: usize, reason: String| ReplayError::Invalid {
            path: path.into(),
            line,
            column: headers.get(col).unwrap_or("").to_string(),
            reason,
        };
        let num = |col: usize| -> Result<f64, ReplayError> {
            let s = rec
                .get(col)
                .ok_or_else(|| bad(col, "missing value".into()))?;
            let v: f64 = s
                .parse()
                .map_err(|_| bad(col, format!("not a number: `{s}`")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(bad(col, format!("not a finite number: `{s}`")))
            }
        };
        let int = |col: usize| -> Result<i64, ReplayError> {
            let s = rec
                .get(col)
                .ok_or_else(|| bad(col, "missing value".into()))?;
            s.parse()
                .map_err(|_| bad(col, format!("not an integer: `{s}`")))
        };
        let t_s = num(req[0])?;
        let fresh = match int(req[1])? {
            0 => false,
            1 => true,
            v => return Err(bad(req[1], format!("must be 0 or 1, got {v}"))),
        };
        let tri = |k: usize| -> Result<[f64; 3], ReplayError> {
            Ok([num(req[k])?, num(req[k + 1])?, num(req[k + 2])?])
        };
        let imu = ImuSample {
            gyro_dps: tri(2)?,
            accel_mps2: tri(5)?,
            mag_ut: tri(8)?,
        };
        let encoders = EncoderReading {
            pitch_counts: int(req[11])?,
            yaw_counts: int(req[12])?,
        };
        let duties = MotorDuties {
            down: num(req[13])?,
            up: num(req[14])?,
            left: num(req[15])?,
            right: num(req[16])?,
        };
        let state_of = |idx: Option<[usize; 4]>| -> Result<Option<RigState>, ReplayError> {
            let Some(i) = idx else { return Ok(None) };
            Ok(Some(RigState {
                theta_rad: deg_to_rad(num(i[0])?),
                theta_rate_rad_s: deg_to_rad(num(i[1])?),
                psi_rad: deg_to_rad(num(i[2])?),
                psi_rate_rad_s: deg_to_rad(num(i[3])?),
            }))
        };
        if let Some(prev) = rows.last().map(|r: &LogRow| r.t_s) {
            if t_s <= prev {
                return Err(bad(
                    req[0],
                    format!("time must increase, {t_s} after {prev}"),
                ));
            }
        }
        rows.push(LogRow {
            t_s,
            imu: fresh.then_some(imu),
            encoders,
            duties,
            truth: state_of(truth_idx)?,
            logged_estimate: state_of(est_idx)?,
        });
    }
    if rows.is_empty() {
        return Err(ReplayError::Empty { path: path.into() });
    }
    Ok(TelemetryLog { rows })
}

/// The estimator context a scenario's simulation builds (same model, IMU settings, encoders and
/// initial state as `Simulation::new`), so a replay sees what the loop saw.
pub fn context_from_scenario(sc: &Scenario) -> EstimatorContext {
    let f = &sc.file;
    let mut imu = f.sensors.imu.clone();
    imu.rate_hz = f.rates.imu_hz;
    EstimatorContext {
        model: Model::from_params(&sc.params, f.thesis_exact),
        imu,
        encoders: f.sensors.encoders.clone(),
        x0: RigState {
            theta_rad: deg_to_rad(f.initial.theta_deg),
            theta_rate_rad_s: deg_to_rad(f.initial.theta_rate_dps),
            psi_rad: deg_to_rad(f.initial.psi_deg),
            psi_rate_rad_s: deg_to_rad(f.initial.psi_rate_dps),
        },
    }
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

/// Run `est` over the log. The caller resets the estimator first. Tick k is stepped with the
/// duties of row k − 1 (those applied up to this tick; zero at the start) and `dt_s`, or with
/// the time step between rows when `dt_s` is `None`.
pub fn replay(
    log: &TelemetryLog,
    est: &mut dyn Estimator,
    dt_s: Option<f64>,
    encoders: &EncoderConfig,
) -> ReplayOutput {
    let n = log.rows.len();
    let mut out = ReplayOutput {
        t_s: Vec::with_capacity(n),
        estimates: Vec::with_capacity(n),
        rms_vs_truth: None,
        rms_vs_encoder_deg: [0.0; 2],
    };
    let mut duties = MotorDuties::zero();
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
            truth: row.truth,
        };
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

/// The raw-sensor columns are a subset of what the simulator writes (checked in tests).
pub fn required_columns_are_in_sim_output() -> bool {
    REQUIRED_COLUMNS
        .iter()
        .chain(&TRUTH_COLUMNS)
        .chain(&ESTIMATE_COLUMNS)
        .all(|c| CSV_COLUMNS.contains(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> String {
        CSV_COLUMNS.join(",")
    }

    fn row(t: f64, gyro_x: &str) -> String {
        CSV_COLUMNS
            .iter()
            .map(|c| match *c {
                "t_s" => t.to_string(),
                "gyro_x_dps" => gyro_x.to_string(),
                "imu_fresh" | "armed" => "1".into(),
                "accel_z_mps2" => "9.81".into(),
                _ => "0".into(),
            })
            .collect::<Vec<_>>()
            .join(",")
    }

    #[test]
    fn sim_columns_contain_everything_replay_reads() {
        assert!(required_columns_are_in_sim_output());
    }

    #[test]
    fn a_valid_log_parses_with_fresh_imu_and_truth() {
        let text = format!(
            "{}\n{}\n{}\n",
            header(),
            row(0.0, "0.5"),
            row(0.005, "-1e-3")
        );
        let log = parse_log(&text, Path::new("x.csv")).expect("valid");
        assert_eq!(log.rows.len(), 2);
        assert_eq!(log.rows[1].imu.expect("fresh").gyro_dps[0], -1e-3);
        assert!(log.has_truth());
    }

    #[test]
    fn non_finite_values_are_refused_with_file_line_and_column() {
        let text = format!("{}\n{}\n{}\n", header(), row(0.0, "0.5"), row(0.005, "NaN"));
        let err = parse_log(&text, Path::new("x.csv")).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("x.csv:3: column `gyro_x_dps`"), "{msg}");
        let text = format!("{}\n{}\n", header(), row(0.0, "inf"));
        assert!(parse_log(&text, Path::new("x.csv")).is_err());
        let text = format!("{}\n{}\n", header(), row(0.0, "abc"));
        assert!(parse_log(&text, Path::new("x.csv"))
            .unwrap_err()
            .to_string()
            .contains("not a number"));
    }

    #[test]
    fn missing_column_and_empty_log_are_errors() {
        let text = "t_s,imu_fresh\n0,1\n";
        assert!(matches!(
            parse_log(text, Path::new("x.csv")),
            Err(ReplayError::MissingColumn { .. })
        ));
        assert!(matches!(
            parse_log(&format!("{}\n", header()), Path::new("x.csv")),
            Err(ReplayError::Empty { .. })
        ));
    }

    #[test]
    fn time_going_backwards_is_refused() {
        let text = format!("{}\n{}\n{}\n", header(), row(0.1, "0"), row(0.05, "0"));
        assert!(parse_log(&text, Path::new("x.csv"))
            .unwrap_err()
            .to_string()
            .contains("time must increase"));
    }
}
