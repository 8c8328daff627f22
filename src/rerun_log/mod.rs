//! Logging a run to the rerun viewer (issue 8; docs/rerun.md): every telemetry scalar on a
//! `sim_time` timeline, sent as columns in batches rather than one call per sample; the rig as
//! a transform hierarchy over simple shapes so the viewer shows it moving; the fuzzy control
//! surfaces as meshes; events (arm, disarm, E-stop, gain changes) as text logs.
//!
//! Entity layout (stable, tested in tests/recording.rs):
//! - `telemetry/{pitch,yaw,imu,encoders,motors/*,status}/<csv column>`: one scalar series per
//!   column of the telemetry CSV (same names and units, docs/telemetry-format.md).
//! - `rig/stand` (static), `rig/yaw` (rotation ψ about z), `rig/yaw/pitch` (pivot offset and
//!   rotation −θ about y) with the beams and motor units under them; `reference/yaw/pitch` the
//!   same for the reference attitude, drawn translucent.
//! - `fuzzy/{pitch,yaw}/{positive,negative}_motor`: Mesh3D of each FLC's output over (e, ė).
//! - `events`: TextLog.
//!
//! Must not: know about the UI; block the control loop (callers own the thread it runs on).

mod scene;

use crate::control::fuzzy::RuleTable;
use crate::model::RigGeometry;
use crate::record::Event;
use crate::scenario::Scenario;
use crate::sim::telemetry::{LoopRecord, CSV_COLUMNS, N_COLUMNS};
use std::path::PathBuf;
use std::str::FromStr;

/// The .rrd inside a session folder (`dtras sim --record DIR --rrd`).
pub const SESSION_RRD_FILE: &str = "session.rrd";

/// Name of the timeline every temporal row is logged on [s of run time].
pub const TIMELINE: &str = "sim_time";

/// Rows buffered before a batch of columns is sent (0.5 s at the 500 Hz default rate).
pub const BATCH_ROWS: usize = 250;

/// Default viewer address for `connect` (rerun's own default proxy endpoint).
pub const DEFAULT_CONNECT_ADDR: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Where the log goes: `spawn`, `connect[=ADDR]` or `save=FILE`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// Start a rerun viewer (the `rerun` executable on PATH) and stream to it.
    Spawn,
    /// Stream to a running viewer at this gRPC proxy address (default [`DEFAULT_CONNECT_ADDR`]).
    Connect(Option<String>),
    /// Write an .rrd file.
    Save(PathBuf),
}

impl FromStr for RerunTarget {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        let (head, arg) = match s.split_once('=') {
            Some((h, a)) => (h.trim(), Some(a.trim())),
            None => (s, None),
        };
        match (head, arg) {
            ("spawn", None) => Ok(Self::Spawn),
            ("connect", None) => Ok(Self::Connect(None)),
            ("connect", Some(a)) if !a.is_empty() => Ok(Self::Connect(Some(a.to_string()))),
            ("save", Some(f)) if !f.is_empty() => Ok(Self::Save(PathBuf::from(f))),
            ("save", _) => Err("`save` needs a file: save=run.rrd".into()),
            ("connect", Some(_)) => Err("`connect=` needs an address, e.g. \
                 connect=rerun+http://127.0.0.1:9876/proxy"
                .into()),
            _ => Err(format!(
                "`{s}` is not a rerun target: use spawn, connect[=ADDR] or save=FILE"
            )),
        }
    }
}

/// Errors of the rerun log.
#[derive(Debug, thiserror::Error)]
pub enum RerunError {
    /// The recording stream could not be created (no viewer to spawn, bad address, file).
    #[error("rerun ({target}): {message}")]
    Open {
        /// The target as given.
        target: String,
        /// What went wrong.
        message: String,
    },
    /// Data could not be serialised or sent.
    #[error("rerun: logging {entity}: {message}")]
    Log {
        /// Entity path.
        entity: String,
        /// What went wrong.
        message: String,
    },
}

/// Map any rerun error (serialising or sending) to [`RerunError::Log`] naming the entity.
fn log_err<E: std::fmt::Display>(entity: &str) -> impl Fn(E) -> RerunError + '_ {
    move |e| RerunError::Log {
        entity: entity.to_string(),
        message: e.to_string(),
    }
}

/// Entity path of one telemetry column (grouped so the viewer makes one plot per group).
pub fn column_entity(column: &str) -> String {
    let group = if column.starts_with("duty_") {
        "motors/duty"
    } else if column.starts_with("thrust_") {
        "motors/thrust"
    } else if column.starts_with("speed_") {
        "motors/speed"
    } else if column.starts_with("current_") {
        "motors/current"
    } else if column.starts_with("gyro_")
        || column.starts_with("accel_")
        || column.starts_with("mag_")
    {
        "imu"
    } else if column.starts_with("enc_") {
        "encoders"
    } else if column.contains("theta") {
        "pitch"
    } else if column.contains("psi") {
        "yaw"
    } else {
        "status"
    };
    format!("telemetry/{group}/{column}")
}

/// Which telemetry a log carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Columns {
    /// A control loop's records: every column, and the reference ghost.
    Loop,
    /// A plant without a controller (the rig emulator): no reference or estimate columns, no
    /// ghost.
    Plant,
}

impl Columns {
    /// Whether the CSV column `name` is logged.
    pub fn includes(self, name: &str) -> bool {
        match self {
            Self::Loop => name != "t_s",
            Self::Plant => name != "t_s" && !name.starts_with("ref_") && !name.starts_with("est_"),
        }
    }
}

/// Streams one run to rerun.
pub struct RerunLogger {
    rec: rerun::RecordingStream,
    geometry: RigGeometry,
    columns_kind: Columns,
    times: Vec<f64>,
    /// Indices into [`LoopRecord::values`] of the logged columns.
    keep: Vec<usize>,
    /// One buffer per logged column.
    columns: Vec<Vec<f64>>,
    /// Truth and reference attitude per buffered row [rad]: (θ, ψ, θ_r, ψ_r).
    attitude: Vec<[f64; 4]>,
    entities: Vec<String>,
    rows: u64,
}

impl RerunLogger {
    /// Open `target` and log the static scene (stand, beams, fuzzy surfaces) of `scenario`.
    pub fn open(
        target: &RerunTarget,
        scenario: &Scenario,
        recording_name: &str,
    ) -> Result<Self, RerunError> {
        let builder =
            rerun::RecordingStreamBuilder::new("dtras_studio").recording_name(recording_name);
        let open_err = |message: String| RerunError::Open {
            target: format!("{target:?}"),
            message,
        };
        let rec = match target {
            RerunTarget::Spawn => builder.spawn().map_err(|e| {
                open_err(format!(
                    "{e} (is the `rerun` viewer installed? `cargo install rerun-cli --locked`)"
                ))
            })?,
            RerunTarget::Connect(addr) => builder
                .connect_grpc_opts(addr.as_deref().unwrap_or(DEFAULT_CONNECT_ADDR))
                .map_err(|e| open_err(e.to_string()))?,
            RerunTarget::Save(path) => builder
                .save(path)
                .map_err(|e| open_err(format!("{}: {e}", path.display())))?,
        };
        Self::with_stream(rec, scenario, Columns::Loop)
    }

    /// [`RerunLogger::open`] for a plant without a controller (see [`Columns::Plant`]).
    pub fn open_plant(
        target: &RerunTarget,
        scenario: &Scenario,
        recording_name: &str,
    ) -> Result<Self, RerunError> {
        let mut me = Self::open(target, scenario, recording_name)?;
        me.set_columns(Columns::Plant);
        Ok(me)
    }

    fn set_columns(&mut self, kind: Columns) {
        self.columns_kind = kind;
        self.keep = (0..N_COLUMNS)
            .filter(|&i| kind.includes(CSV_COLUMNS[i]))
            .collect();
        self.entities = self
            .keep
            .iter()
            .map(|&i| column_entity(CSV_COLUMNS[i]))
            .collect();
        self.columns = self
            .keep
            .iter()
            .map(|_| Vec::with_capacity(BATCH_ROWS))
            .collect();
    }

    /// Log into an existing stream (e.g. a memory sink in tests).
    pub fn with_stream(
        rec: rerun::RecordingStream,
        scenario: &Scenario,
        columns: Columns,
    ) -> Result<Self, RerunError> {
        // Our own timeline only: wall-clock log_time/log_tick would differ between identical runs.
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        let geometry = RigGeometry::from_params(&scenario.params);
        let mut me = Self {
            rec,
            geometry,
            columns_kind: columns,
            times: Vec::with_capacity(BATCH_ROWS),
            keep: vec![],
            columns: vec![],
            attitude: Vec::with_capacity(BATCH_ROWS),
            entities: vec![],
            rows: 0,
        };
        me.set_columns(columns);
        scene::log_static_rig(&me.rec, &me.geometry, me.roots())?;
        let fz = &scenario.file.controller.fuzzy;
        me.log_fuzzy_surfaces(&fz.pitch_rules, &fz.yaw_rules)?;
        Ok(me)
    }

    /// Log (or replace) the fuzzy control surfaces of both axes, e.g. after a rule edit.
    pub fn log_fuzzy_surfaces(&self, pitch: &RuleTable, yaw: &RuleTable) -> Result<(), RerunError> {
        scene::log_fuzzy_surface(&self.rec, "fuzzy/pitch", pitch)?;
        scene::log_fuzzy_surface(&self.rec, "fuzzy/yaw", yaw)
    }

    /// Buffer one telemetry record; a full batch is sent as columns.
    pub fn record(&mut self, r: &LoopRecord) -> Result<(), RerunError> {
        let v = r.values();
        self.times.push(v[0]);
        for (buf, &i) in self.columns.iter_mut().zip(&self.keep) {
            buf.push(v[i]);
        }
        self.attitude.push([
            r.truth.theta_rad,
            r.truth.psi_rad,
            r.reference.theta_rad,
            r.reference.psi_rad,
        ]);
        self.rows += 1;
        if self.times.len() >= BATCH_ROWS {
            self.flush_batch()?;
        }
        Ok(())
    }

    /// Log an event as a text line at its run time (pending rows are sent first).
    pub fn event(&mut self, e: &Event) -> Result<(), RerunError> {
        self.flush_batch()?;
        let level = match e.kind.as_str() {
            "emergency_stop" | "fault" => rerun::TextLogLevel::ERROR,
            "arm" | "disarm" | "link_lost" => rerun::TextLogLevel::WARN,
            _ => rerun::TextLogLevel::INFO,
        };
        let text = if e.detail.is_null() {
            e.kind.clone()
        } else {
            format!("{}: {}", e.kind, e.detail)
        };
        self.rec.set_duration_secs(TIMELINE, e.t_s);
        self.rec
            .log("events", &rerun::TextLog::new(text).with_level(level))
            .map_err(log_err("events"))
    }

    /// Rig hierarchies drawn: the rig, and the reference ghost for a control loop.
    fn roots(&self) -> &'static [&'static str] {
        match self.columns_kind {
            Columns::Loop => &scene::RIG_ROOTS,
            Columns::Plant => &scene::RIG_ROOTS[..1],
        }
    }

    /// Rows recorded so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Send buffered rows as one chunk per entity.
    pub fn flush_batch(&mut self) -> Result<(), RerunError> {
        if self.times.is_empty() {
            return Ok(());
        }
        let time = || rerun::TimeColumn::new_duration_secs(TIMELINE, self.times.iter().copied());
        for (entity, buf) in self.entities.iter().zip(&self.columns) {
            let cols = rerun::Scalars::new(buf.iter().copied())
                .columns_of_unit_batches()
                .map_err(log_err(entity))?;
            self.rec
                .send_columns(entity.as_str(), [time()], cols)
                .map_err(log_err(entity))?;
        }
        scene::send_attitudes(
            &self.rec,
            &self.geometry,
            self.roots(),
            &self.times,
            &self.attitude,
        )?;
        self.times.clear();
        self.columns.iter_mut().for_each(Vec::clear);
        self.attitude.clear();
        Ok(())
    }

    /// Send what is buffered and wait until the sink has it (the .rrd is complete after this).
    pub fn finish(mut self) -> Result<u64, RerunError> {
        self.flush_batch()?;
        self.rec.flush_blocking().map_err(log_err("(flush)"))?;
        Ok(self.rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_are_grouped_by_axis_sensor_and_motor_quantity() {
        for (col, entity) in [
            ("ref_theta_deg", "telemetry/pitch/ref_theta_deg"),
            ("est_psi_std_deg", "telemetry/yaw/est_psi_std_deg"),
            ("gyro_x_dps", "telemetry/imu/gyro_x_dps"),
            ("mag_z_ut", "telemetry/imu/mag_z_ut"),
            ("enc_yaw_counts", "telemetry/encoders/enc_yaw_counts"),
            ("duty_up_pct", "telemetry/motors/duty/duty_up_pct"),
            ("speed_left_rpm", "telemetry/motors/speed/speed_left_rpm"),
            ("armed", "telemetry/status/armed"),
        ] {
            assert_eq!(column_entity(col), entity);
        }
    }

    #[test]
    fn a_plant_log_leaves_out_reference_and_estimate() {
        let plant: Vec<_> = CSV_COLUMNS
            .iter()
            .filter(|c| Columns::Plant.includes(c))
            .collect();
        assert!(plant.contains(&&"theta_deg") && plant.contains(&&"duty_down_pct"));
        assert!(!plant
            .iter()
            .any(|c| c.starts_with("ref_") || c.starts_with("est_")));
        assert!(!Columns::Loop.includes("t_s"));
        assert_eq!(
            CSV_COLUMNS
                .iter()
                .filter(|c| Columns::Loop.includes(c))
                .count(),
            N_COLUMNS - 1
        );
    }
}
