//! A session folder as dynamic identification reads it (`experiments::identify::Recording`):
//! times, the applied duties, the encoder angles (plus the power-up pose on the rig,
//! docs/telemetry-format.md), the start state (the true-state columns of the first row when
//! the file has them — the plant's in a simulation, encoder-derived on the rig — otherwise the
//! encoder angles at rest), whether the motors started stopped, and for a simulation the live
//! pushes and holds of `events.jsonl`.
//!
//! Only the columns the fit needs are required; any missing one, a non-finite value or a
//! malformed row is one error naming the file, the line and the column. Must not: write to
//! the folder.

use super::session::{Session, SessionError};
use super::Source;
use crate::error::FileError;
use crate::experiments::identify::{LiveEvent, Recording, RecordingSource};
use crate::files::Table;
use crate::model::RigState;
use crate::propulsion::MotorDuties;
use crate::sensors::EncoderReading;
use crate::trajectory::Axis;
use crate::units::deg_to_rad;
use std::path::Path;

/// Columns a session must have to be fitted.
pub const FIT_COLUMNS: [&str; 7] = [
    "t_s",
    "enc_pitch_counts",
    "enc_yaw_counts",
    "duty_down_pct",
    "duty_up_pct",
    "duty_left_pct",
    "duty_right_pct",
];

/// True-state columns used for the start state when present.
const START_COLUMNS: [&str; 4] = ["theta_deg", "theta_rate_dps", "psi_deg", "psi_rate_dps"];

/// Open the session folder `dir` and read it as a recording to fit.
pub fn recording(dir: &Path) -> Result<Recording, SessionError> {
    let session = Session::open(dir)?;
    recording_of(&session)
}

/// The recording of an opened session.
pub fn recording_of(session: &Session) -> Result<Recording, SessionError> {
    let path = session.telemetry_path();
    let mut text = std::fs::read_to_string(&path).map_err(|e| FileError::io(&path, &e))?;
    if !text.is_empty() && !text.ends_with('\n') {
        // The last row of a killed recording: left out, as `Session::read_data` does.
        let keep = text.rfind('\n').map_or(0, |i| i + 1);
        text.truncate(keep);
    }
    let table = Table::parse(&text, &path, &FIT_COLUMNS)?;
    let col = |name: &str| table.col(name);
    let [ct, cep, cey, cd, cu, cl, cr] = FIT_COLUMNS.map(col);
    let truth: Option<[usize; 4]> = START_COLUMNS
        .iter()
        .all(|c| table.columns.iter().any(|h| h == c))
        .then(|| START_COLUMNS.map(col));
    let sc = &session.scenario;
    let enc = &sc.file.sensors.encoders;
    let hardware = session.meta.source == Source::Hardware;
    // The rig counts from its power-up pose, the scenario's initial angles.
    let offset = if hardware {
        let x = sc.initial_state();
        [x.theta_rad, x.psi_rad]
    } else {
        [0.0, 0.0]
    };
    let mut t_s = Vec::with_capacity(table.rows.len());
    let mut duties = Vec::with_capacity(table.rows.len());
    let mut measured = Vec::with_capacity(table.rows.len());
    for (row, line) in table.rows.iter().zip(&table.lines) {
        let count = |c: usize| -> Result<i64, FileError> {
            let v = row[c];
            if v.fract() == 0.0 && v.abs() < 9.0e15 {
                Ok(v as i64)
            } else {
                Err(FileError::at(
                    &path,
                    *line,
                    Some(&table.columns[c]),
                    format!("`{v}` is not an encoder count (an integer)"),
                ))
            }
        };
        let (th, ps) = enc.angles_rad(&EncoderReading {
            pitch_counts: count(cep)?,
            yaw_counts: count(cey)?,
        });
        t_s.push(row[ct]);
        duties.push(MotorDuties {
            down: row[cd],
            up: row[cu],
            left: row[cl],
            right: row[cr],
        });
        measured.push([th + offset[0], ps + offset[1]]);
    }
    let first = &table.rows[0];
    let x0 = match truth {
        Some(c) => RigState {
            theta_rad: deg_to_rad(first[c[0]]),
            theta_rate_rad_s: deg_to_rad(first[c[1]]),
            psi_rad: deg_to_rad(first[c[2]]),
            psi_rate_rad_s: deg_to_rad(first[c[3]]),
        },
        None => RigState {
            theta_rad: measured[0][0],
            psi_rad: measured[0][1],
            ..RigState::default()
        },
    };
    let motors_at_rest =
        session.meta.from_run_start && (hardware || session.scenario.file.initial.settle_s == 0.0);
    let live = if hardware {
        Vec::new()
    } else {
        live_events(session)?
    };
    Ok(Recording {
        name: session.dir.file_name().map_or_else(
            || session.dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        scenario: session.scenario.clone(),
        source: if hardware {
            RecordingSource::Hardware
        } else {
            RecordingSource::Simulation
        },
        t_s,
        duties,
        measured_rad: measured,
        count_rad: [enc.pitch_rad_per_count(), enc.yaw_rad_per_count()],
        x0,
        motors_at_rest,
        live,
    })
}

/// The pushes, holds and releases of a simulation session's events.
fn live_events(session: &Session) -> Result<Vec<LiveEvent>, SessionError> {
    let path = session.dir.join(super::EVENTS_FILE);
    let mut out = Vec::new();
    for (i, e) in session.events.iter().enumerate() {
        let bad = |field: &str| {
            SessionError::File(FileError::at(
                &path,
                i + 1,
                Some(field),
                format!("a `{}` event needs a number or axis here", e.kind),
            ))
        };
        let num = |key: &str| -> Result<f64, SessionError> {
            e.detail
                .get(key)
                .and_then(serde_json::Value::as_f64)
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(key))
        };
        let axis = || -> Result<Axis, SessionError> {
            match e.detail.get("axis").and_then(serde_json::Value::as_str) {
                Some("pitch") => Ok(Axis::Pitch),
                Some("yaw") => Ok(Axis::Yaw),
                _ => Err(bad("axis")),
            }
        };
        let row = e.row as usize;
        match e.kind.as_str() {
            "push" => out.push(LiveEvent::Push {
                row,
                axis: axis()?,
                torque_nm: num("torque_nm")?,
                duration_s: num("duration_s")?,
            }),
            "hold" => out.push(LiveEvent::Hold {
                row,
                axis: axis()?,
                angle_rad: deg_to_rad(num("angle_deg")?),
            }),
            "release" => out.push(LiveEvent::Release { row }),
            _ => {}
        }
    }
    out.sort_by_key(LiveEvent::row);
    Ok(out)
}
