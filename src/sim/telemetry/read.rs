//! Reading the telemetry CSV back (docs/telemetry-format.md): the raw-sensor log a replay
//! re-estimates ([`parse_log`]) and whole records for the app's replay ([`parse_records`]).
//! The columns are those [`super::CSV_COLUMNS`] names, the table the writer uses too.
//!
//! Must not: accept a non-finite number from the file, or run anything.

use super::{LoopRecord, CSV_COLUMNS};
use crate::error::FileError;
use crate::estimation::{Estimate, UpdateReport};
use crate::model::RigState;
use crate::propulsion::{MotorDuties, PerMotor};
use crate::sensors::{EncoderReading, ImuSample};
use crate::trajectory::Reference;
use crate::units::deg_to_rad;
use std::path::{Path, PathBuf};

/// Errors reading a log.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file could not be read.
    #[error(transparent)]
    File(#[from] FileError),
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

/// The name of column `k` of [`CSV_COLUMNS`] (the one column table the writer uses too).
const fn col(k: usize) -> &'static str {
    CSV_COLUMNS[k]
}

/// Columns a log must have (the raw-sensor part of [`CSV_COLUMNS`]).
pub const REQUIRED_COLUMNS: &[&str] = &[
    col(at::T),
    col(at::IMU_FRESH),
    col(at::GYRO),
    col(at::GYRO + 1),
    col(at::GYRO + 2),
    col(at::ACCEL),
    col(at::ACCEL + 1),
    col(at::ACCEL + 2),
    col(at::MAG),
    col(at::MAG + 1),
    col(at::MAG + 2),
    col(at::ENC),
    col(at::ENC + 1),
    col(at::DUTY),
    col(at::DUTY + 1),
    col(at::DUTY + 2),
    col(at::DUTY + 3),
];

/// True-state columns (present in simulation logs only).
pub const TRUTH_COLUMNS: [&str; 4] = [
    col(at::TRUTH),
    col(at::TRUTH + 1),
    col(at::TRUTH + 2),
    col(at::TRUTH + 3),
];

/// In-loop estimate columns (optional).
pub const ESTIMATE_COLUMNS: [&str; 4] = [
    col(at::EST),
    col(at::EST + 1),
    col(at::EST + 2),
    col(at::EST + 3),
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
    let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, &e))?;
    parse_log(&text, path)
}

/// One data row of a CSV with the header it belongs to: typed cell access whose errors name
/// file, line and column.
struct Cells<'a> {
    rec: &'a csv::StringRecord,
    headers: &'a csv::StringRecord,
    path: &'a Path,
    line: u64,
}

impl Cells<'_> {
    fn bad(&self, col: usize, reason: String) -> ReplayError {
        ReplayError::Invalid {
            path: self.path.into(),
            line: self.line,
            column: self.headers.get(col).unwrap_or("").to_string(),
            reason,
        }
    }
    fn text(&self, col: usize) -> Result<&str, ReplayError> {
        self.rec
            .get(col)
            .ok_or_else(|| self.bad(col, "missing value".into()))
    }
    fn num(&self, col: usize) -> Result<f64, ReplayError> {
        let s = self.text(col)?;
        let v: f64 = s
            .parse()
            .map_err(|_| self.bad(col, format!("not a number: `{s}`")))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.bad(col, format!("not a finite number: `{s}`")))
        }
    }
    fn int(&self, col: usize) -> Result<i64, ReplayError> {
        let s = self.text(col)?;
        s.parse()
            .map_err(|_| self.bad(col, format!("not an integer: `{s}`")))
    }
    fn flag(&self, col: usize) -> Result<bool, ReplayError> {
        match self.int(col)? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(self.bad(col, format!("must be 0 or 1, got {v}"))),
        }
    }
}

/// Read the header and hand each data row to `row` (in file order) as typed cells.
fn for_each_row(
    text: &str,
    path: &Path,
    mut row: impl FnMut(&csv::StringRecord, &Cells<'_>) -> Result<(), ReplayError>,
) -> Result<(), ReplayError> {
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
    for rec in rdr.records() {
        let rec = rec.map_err(|e| ReplayError::Invalid {
            path: path.into(),
            line: e.position().map(csv::Position::line).unwrap_or(0),
            column: String::new(),
            reason: e.to_string(),
        })?;
        let cells = Cells {
            rec: &rec,
            headers: &headers,
            path,
            line: rec.position().map(csv::Position::line).unwrap_or(0),
        };
        row(&headers, &cells)?;
    }
    Ok(())
}

/// The header's column indices for `names`; a missing one is an error.
fn required_columns<const N: usize>(
    headers: &csv::StringRecord,
    names: &[&str],
    path: &Path,
) -> Result<[usize; N], ReplayError> {
    let mut out = [0usize; N];
    for (slot, name) in out.iter_mut().zip(names) {
        *slot =
            headers
                .iter()
                .position(|h| h == *name)
                .ok_or_else(|| ReplayError::MissingColumn {
                    path: path.into(),
                    column: (*name).into(),
                })?;
    }
    Ok(out)
}

fn check_time(
    cells: &Cells<'_>,
    col: usize,
    t_s: f64,
    prev: Option<f64>,
) -> Result<(), ReplayError> {
    match prev {
        Some(p) if t_s <= p => Err(cells.bad(col, format!("time must increase, {t_s} after {p}"))),
        _ => Ok(()),
    }
}

/// Column indices of a log: the required ones, the true state's, the in-loop estimate's.
type LogColumns = ([usize; 17], Option<[usize; 4]>, Option<[usize; 4]>);

/// Parse log text (`path` names it in errors). Columns are found by name, so extra columns
/// and any order are accepted.
pub fn parse_log(text: &str, path: &Path) -> Result<TelemetryLog, ReplayError> {
    let mut rows: Vec<LogRow> = Vec::new();
    let mut cols: Option<LogColumns> = None;
    for_each_row(text, path, |headers, c| {
        let (req, truth_idx, est_idx) = match cols {
            Some(v) => v,
            None => {
                let find = |name: &str| headers.iter().position(|h| h == name);
                let opt4 = |names: [&str; 4]| -> Option<[usize; 4]> {
                    let v: Vec<usize> = names.iter().filter_map(|n| find(n)).collect();
                    (v.len() == 4).then(|| [v[0], v[1], v[2], v[3]])
                };
                let v = (
                    required_columns::<17>(headers, REQUIRED_COLUMNS, path)?,
                    opt4(TRUTH_COLUMNS),
                    opt4(ESTIMATE_COLUMNS),
                );
                cols = Some(v);
                v
            }
        };
        let t_s = c.num(req[0])?;
        let fresh = c.flag(req[1])?;
        let tri = |k: usize| -> Result<[f64; 3], ReplayError> {
            Ok([c.num(req[k])?, c.num(req[k + 1])?, c.num(req[k + 2])?])
        };
        let imu = ImuSample {
            gyro_dps: tri(2)?,
            accel_mps2: tri(5)?,
            mag_ut: tri(8)?,
        };
        let encoders = EncoderReading {
            pitch_counts: c.int(req[11])?,
            yaw_counts: c.int(req[12])?,
        };
        let duties = MotorDuties {
            down: c.num(req[13])?,
            up: c.num(req[14])?,
            left: c.num(req[15])?,
            right: c.num(req[16])?,
        };
        let state_of = |idx: Option<[usize; 4]>| -> Result<Option<RigState>, ReplayError> {
            let Some(i) = idx else { return Ok(None) };
            Ok(Some(RigState {
                theta_rad: deg_to_rad(c.num(i[0])?),
                theta_rate_rad_s: deg_to_rad(c.num(i[1])?),
                psi_rad: deg_to_rad(c.num(i[2])?),
                psi_rate_rad_s: deg_to_rad(c.num(i[3])?),
            }))
        };
        check_time(c, req[0], t_s, rows.last().map(|r| r.t_s))?;
        rows.push(LogRow {
            t_s,
            imu: fresh.then_some(imu),
            encoders,
            duties,
            truth: state_of(truth_idx)?,
            logged_estimate: state_of(est_idx)?,
        });
        Ok(())
    })?;
    if rows.is_empty() {
        if cols.is_none() {
            // No data row: still report a missing column before "empty".
            let mut rdr = csv::ReaderBuilder::new()
                .trim(csv::Trim::All)
                .from_reader(text.as_bytes());
            if let Ok(h) = rdr.headers() {
                required_columns::<17>(h, REQUIRED_COLUMNS, path)?;
            }
        }
        return Err(ReplayError::Empty { path: path.into() });
    }
    Ok(TelemetryLog { rows })
}

/// Positions in [`CSV_COLUMNS`] (the order [`LoopRecord::write_csv`] writes), checked by a
/// test against the names.
mod at {
    pub const T: usize = 0;
    pub const REF: usize = 1;
    pub const TRUTH: usize = 5;
    pub const TRUTH_ACCEL: usize = 9;
    pub const IMU_FRESH: usize = 11;
    pub const GYRO: usize = 12;
    pub const ACCEL: usize = 15;
    pub const MAG: usize = 18;
    pub const ENC: usize = 21;
    pub const EST: usize = 23;
    pub const EST_STD: usize = 27;
    pub const EST_ACCEL: usize = 31;
    pub const REJECTED: usize = 33;
    pub const DUTY: usize = 34;
    pub const THRUST: usize = 38;
    pub const SPEED: usize = 42;
    pub const CURRENT: usize = 46;
    pub const ARMED: usize = 50;
    pub const INNOV: usize = 51;
    pub const INNOV_STD: usize = 55;
    pub const GATE: usize = 59;
    pub const UPDATE: usize = 60;
    pub const NIS: usize = 61;
    pub const N: usize = 62;
    /// Columns holding integers (kept exact, not read through f64).
    pub const INTEGER: [usize; 6] = [IMU_FRESH, ENC, ENC + 1, REJECTED, ARMED, UPDATE];
}

/// Parse every column of a telemetry CSV back into [`LoopRecord`]s (for plotting a recorded
/// run). The raw-sensor columns ([`REQUIRED_COLUMNS`]) must be there; any other column of
/// [`CSV_COLUMNS`] that is missing reads as zero. The estimate's fused measurement is not in
/// the file and comes back as None.
pub fn parse_records(text: &str, path: &Path) -> Result<Vec<LoopRecord>, ReplayError> {
    let mut out: Vec<LoopRecord> = Vec::new();
    let mut idx: Option<[Option<usize>; at::N]> = None;
    for_each_row(text, path, |headers, c| {
        let cols = match idx {
            Some(v) => v,
            None => {
                required_columns::<17>(headers, REQUIRED_COLUMNS, path)?;
                let v: [Option<usize>; at::N] =
                    std::array::from_fn(|k| headers.iter().position(|h| h == CSV_COLUMNS[k]));
                idx = Some(v);
                v
            }
        };
        let mut f = [0.0f64; at::N];
        let mut i = [0i64; at::N];
        for (k, col) in cols.iter().enumerate() {
            let Some(col) = *col else { continue };
            if at::INTEGER.contains(&k) {
                i[k] = if k == at::IMU_FRESH || k == at::ARMED {
                    i64::from(c.flag(col)?)
                } else {
                    c.int(col)?
                };
            } else {
                f[k] = c.num(col)?;
            }
        }
        let rad = |k: usize| deg_to_rad(f[k]);
        let state = |k: usize| RigState {
            theta_rad: rad(k),
            theta_rate_rad_s: rad(k + 1),
            psi_rad: rad(k + 2),
            psi_rate_rad_s: rad(k + 3),
        };
        let per = |k: usize| PerMotor::from_array([f[k], f[k + 1], f[k + 2], f[k + 3]]);
        let tri = |k: usize| [f[k], f[k + 1], f[k + 2]];
        let rec = LoopRecord {
            t_s: f[at::T],
            reference: Reference {
                theta_rad: rad(at::REF),
                theta_rate_rad_s: rad(at::REF + 1),
                psi_rad: rad(at::REF + 2),
                psi_rate_rad_s: rad(at::REF + 3),
            },
            truth: state(at::TRUTH),
            truth_accel_rad_s2: [rad(at::TRUTH_ACCEL), rad(at::TRUTH_ACCEL + 1)],
            imu: ImuSample {
                gyro_dps: tri(at::GYRO),
                accel_mps2: tri(at::ACCEL),
                mag_ut: tri(at::MAG),
            },
            imu_fresh: i[at::IMU_FRESH] != 0,
            encoders: EncoderReading {
                pitch_counts: i[at::ENC],
                yaw_counts: i[at::ENC + 1],
            },
            estimate: Estimate {
                state: state(at::EST),
                std_dev: [
                    rad(at::EST_STD),
                    rad(at::EST_STD + 1),
                    rad(at::EST_STD + 2),
                    rad(at::EST_STD + 3),
                ],
                accel_rad_s2: [rad(at::EST_ACCEL), rad(at::EST_ACCEL + 1)],
                fused_measurement: None,
                rejected_count: i[at::REJECTED].max(0) as u64,
                // An older file without the update columns reads as "no update".
                update: (i[at::UPDATE] != 0).then(|| {
                    let var = |k: usize| rad(at::INNOV_STD + k).powi(2);
                    UpdateReport {
                        innovation: [
                            rad(at::INNOV),
                            rad(at::INNOV + 1),
                            rad(at::INNOV + 2),
                            rad(at::INNOV + 3),
                        ],
                        innovation_var: [var(0), var(1), var(2), var(3)],
                        gate_ratio: f[at::GATE],
                        accepted: i[at::UPDATE] == 1,
                        // An older file without the column has no NIS (not a zero one).
                        nis: cols[at::NIS].map(|_| f[at::NIS]),
                        sqrt_det_s: None,
                    }
                }),
            },
            duties: per(at::DUTY),
            thrust_n: per(at::THRUST),
            motor_rpm: per(at::SPEED),
            current_a: per(at::CURRENT),
            armed: i[at::ARMED] != 0,
        };
        let t_col = cols[at::T].unwrap_or(0);
        check_time(c, t_col, rec.t_s, out.last().map(|r| r.t_s))?;
        out.push(rec);
        Ok(())
    })?;
    if out.is_empty() {
        return Err(ReplayError::Empty { path: path.into() });
    }
    Ok(out)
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

    #[test]
    fn column_positions_match_the_written_order() {
        assert_eq!(CSV_COLUMNS.len(), at::N);
        for (k, name) in [
            (at::T, "t_s"),
            (at::REF, "ref_theta_deg"),
            (at::TRUTH, "theta_deg"),
            (at::TRUTH_ACCEL, "theta_accel_dps2"),
            (at::IMU_FRESH, "imu_fresh"),
            (at::GYRO, "gyro_x_dps"),
            (at::ACCEL, "accel_x_mps2"),
            (at::MAG, "mag_x_ut"),
            (at::ENC, "enc_pitch_counts"),
            (at::EST, "est_theta_deg"),
            (at::EST_STD, "est_theta_std_deg"),
            (at::EST_ACCEL, "est_theta_accel_dps2"),
            (at::REJECTED, "est_rejected_count"),
            (at::DUTY, "duty_down_pct"),
            (at::THRUST, "thrust_down_n"),
            (at::SPEED, "speed_down_rpm"),
            (at::CURRENT, "current_down_a"),
            (at::ARMED, "armed"),
            (at::INNOV, "est_innov_theta_deg"),
            (at::INNOV_STD, "est_innov_theta_std_deg"),
            (at::GATE, "est_gate_sigma"),
            (at::UPDATE, "est_update_code"),
            (at::NIS, "est_nis_sigma2"),
        ] {
            assert_eq!(CSV_COLUMNS[k], name);
        }
    }

    #[test]
    fn records_read_back_what_was_written() {
        let r = LoopRecord {
            t_s: 0.125,
            truth: RigState {
                theta_rad: 0.3,
                theta_rate_rad_s: -0.2,
                psi_rad: 1.1,
                psi_rate_rad_s: 0.05,
            },
            imu: ImuSample {
                gyro_dps: [0.1, -2.5, 3.0],
                accel_mps2: [0.0, 0.2, 9.81],
                mag_ut: [20.0, -3.0, 40.0],
            },
            imu_fresh: true,
            encoders: EncoderReading {
                pitch_counts: -123,
                yaw_counts: 4567,
            },
            duties: MotorDuties {
                down: 55.5,
                up: 51.0,
                left: 3.0,
                right: 0.0,
            },
            armed: true,
            estimate: Estimate {
                rejected_count: 7,
                std_dev: [0.01, 0.02, 0.03, 0.04],
                update: Some(UpdateReport {
                    innovation: [0.001, -0.02, 0.003, 0.04],
                    innovation_var: [1e-4, 4e-4, 9e-4, 1.6e-3],
                    gate_ratio: 2.5,
                    accepted: false,
                    nis: Some(3.25),
                    sqrt_det_s: Some(1e-6),
                }),
                ..Default::default()
            },
            ..Default::default()
        };
        let mut text = header().into_bytes();
        text.push(b'\n');
        r.write_csv(&mut text).expect("write");
        let back = parse_records(
            std::str::from_utf8(&text).expect("utf8"),
            Path::new("x.csv"),
        )
        .expect("parses");
        let b = back[0];
        assert_eq!(
            (b.t_s, b.imu, b.imu_fresh, b.encoders),
            (r.t_s, r.imu, true, r.encoders)
        );
        assert_eq!(
            (b.duties, b.armed, b.estimate.rejected_count),
            (r.duties, true, 7)
        );
        assert!((b.truth.psi_rad - 1.1).abs() < 1e-15);
        assert!((b.estimate.std_dev[3] - 0.04).abs() < 1e-15);
        let (u, w) = (
            r.estimate.update.expect("set"),
            b.estimate.update.expect("read back"),
        );
        assert_eq!(
            (w.gate_ratio, w.accepted),
            (2.5, false),
            "a refused update stays refused"
        );
        assert_eq!(
            (w.nis, w.sqrt_det_s),
            (Some(3.25), None),
            "NIS is in the file, √det S is not"
        );
        for k in 0..4 {
            assert!((w.innovation[k] - u.innovation[k]).abs() < 1e-15);
            assert!((w.innovation_var[k] - u.innovation_var[k]).abs() < 1e-15);
        }
    }

    #[test]
    fn a_broken_record_row_names_file_line_and_column() {
        let mut bad = row(0.005, "0");
        bad = bad.replacen(",0,", ",x,", 1);
        let text = format!("{}\n{}\n{}\n", header(), row(0.0, "0"), bad);
        let msg = parse_records(&text, Path::new("s/telemetry.csv"))
            .unwrap_err()
            .to_string();
        assert!(msg.starts_with("s/telemetry.csv:3: column `"), "{msg}");
        assert!(msg.contains("`x`"), "{msg}");
    }
}
