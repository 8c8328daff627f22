//! Session recording: a folder per run with the scenario as run (`scenario.toml`), how the
//! estimator was stepped (`session.json`), every live change as a timestamped event
//! (`events.jsonl`), and the telemetry CSV written incrementally (`telemetry.csv`, flushed at
//! least once per second of wall time, so a killed process loses at most the last second).
//! Reading a session back is [`Session::open`]; the format is docs/telemetry-format.md.
//!
//! ```text
//!  producer (sim loop / hardware loop)          writer thread (writer.rs)
//!    RecordSink::row / event ──unbounded channel──▶ Recorder ──▶ session folder
//! ```
//!
//! The producer never waits: rows go into an unbounded channel, so nothing is dropped when
//! the disk is slow (memory grows instead), and the writer thread does every file operation.
//!
//! Must not: know about the UI.

pub mod events;
pub mod fit_input;
pub mod session;
pub mod writer;

pub use events::{changes, Change};
pub use session::{Session, SessionError};
pub use writer::{
    start_writer, start_writer_with, Backlog, Begin, RecordSink, RecordingWriter, SinkHandoff,
    WriterOptions,
};

use crate::scenario::Scenario;
use crate::sim::{LoopRecord, TelemetryWriter};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The scenario as run, inside a session folder.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// Telemetry CSV (format: docs/telemetry-format.md).
pub const TELEMETRY_FILE: &str = "telemetry.csv";
/// One JSON object per line: `{"t_s": …, "row": …, "kind": …, "detail": …}`.
pub const EVENTS_FILE: &str = "events.jsonl";
/// How the loop stepped its estimator ([`SessionMeta`], JSON).
pub const META_FILE: &str = "session.json";

/// Version of the session layout written into [`SessionMeta::format`].
pub const SESSION_FORMAT: u32 = 1;

/// Longest time rows stay in memory before reaching the file.
pub const MAX_UNFLUSHED: Duration = Duration::from_secs(1);

/// Recording errors.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file of the session could not be written.
    #[error("recording to {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// Something could not be encoded for its file.
    #[error("recording to {path}: {reason}")]
    Encode {
        /// File.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
}

/// A timestamped event in a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Loop time [s] when it happened (the `t_s` of the next telemetry row for the simulation;
    /// the hardware loop's clock on the rig).
    pub t_s: f64,
    /// Index (0-based, data rows only) of the first telemetry row recorded after the event:
    /// the change acted from that row's tick on.
    #[serde(default)]
    pub row: u64,
    /// What happened (`set_controller`, `set_estimator`, `set_trajectory`, `arm`, `disarm`,
    /// `emergency_stop`, …; docs/telemetry-format.md lists them).
    pub kind: String,
    /// Details: `{"changes": [{"field", "old", "new"}, …]}` for setting changes, the
    /// arguments otherwise. `"duties_zeroed": true` marks events that set the motor duties to
    /// zero before the next tick (replay feeds zero duties to that tick's estimator step).
    #[serde(default)]
    pub detail: serde_json::Value,
}

impl Event {
    /// Whether this event zeroed the duties before tick `row` (see [`Event::detail`]).
    pub fn zeroes_duties(&self) -> bool {
        self.detail.get("duties_zeroed") == Some(&serde_json::Value::Bool(true))
    }
}

/// Where a session's telemetry came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The simulation (the true state is the plant's).
    Simulation,
    /// The rig or the rig emulator through the hardware loop (the "true" state is
    /// encoder-derived and the estimator never saw it).
    Hardware,
}

impl Source {
    /// Lower-case name as in the file.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Simulation => "simulation",
            Self::Hardware => "hardware",
        }
    }
}

/// How the loop stepped its estimator: what a replay needs beyond the scenario and the rows
/// to reproduce the in-loop estimates (`session.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionMeta {
    /// Layout version ([`SESSION_FORMAT`]).
    pub format: u32,
    /// Simulation or hardware.
    pub source: Source,
    /// Rate the estimator was stepped at [Hz] (the hardware loop's rate on the rig, not the
    /// scenario's `control_hz`).
    pub control_hz: f64,
    /// State the estimator was reset to before its first step, SI (θ rad, θ̇ rad/s, ψ rad,
    /// ψ̇ rad/s; written as shortest round-trip numbers, so it reads back exactly).
    pub estimator_x0_si: [f64; 4],
    /// Whether the first row is the estimator's first step. False for a hardware recording
    /// started on a running loop: a replay then starts from `estimator_x0_si` at a later point
    /// and matches the recorded estimate only once the filter has converged.
    pub from_run_start: bool,
    /// Whether the loop gave the estimator the true state (the simulation does; the rig has
    /// none, so a replay must not either).
    pub feeds_truth: bool,
}

impl SessionMeta {
    /// A simulation run of `sc` recorded from its first tick.
    pub fn simulation(sc: &Scenario) -> Self {
        let ctx = crate::sim::replay::context_from_scenario(sc);
        Self {
            format: SESSION_FORMAT,
            source: Source::Simulation,
            control_hz: sc.file.rates.control_hz,
            estimator_x0_si: ctx.x0.to_array(),
            from_run_start: true,
            feeds_truth: true,
        }
    }
}

/// Writes one session folder.
pub struct Recorder {
    dir: PathBuf,
    telemetry: TelemetryWriter<BufWriter<File>>,
    events: BufWriter<File>,
    last_flush: Instant,
    rows: u64,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RecordError {
    let path = path.to_path_buf();
    move |source| RecordError::Io { path, source }
}

impl Recorder {
    /// Create the folder (and parents) and write the scenario as run, for a simulation run
    /// recorded from its first tick.
    pub fn create(dir: &Path, scenario: &Scenario) -> Result<Self, RecordError> {
        Self::create_with_meta(dir, scenario, &SessionMeta::simulation(scenario))
    }

    /// Create the folder (and parents), write the scenario as run and `meta`.
    pub fn create_with_meta(
        dir: &Path,
        scenario: &Scenario,
        meta: &SessionMeta,
    ) -> Result<Self, RecordError> {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let sp = dir.join(SCENARIO_FILE);
        let mut text = format!(
            "# Scenario as run, recorded by DTRAS Studio.\n# Parameter file: {}\n",
            scenario.params.name
        );
        // The parameter path is made absolute so the session reloads from anywhere.
        let mut file = scenario.file.clone();
        let base = scenario.base_dir();
        file.params = std::fs::canonicalize(base.join(&file.params))
            .unwrap_or_else(|_| base.join(&file.params));
        let body = toml::to_string(&file).map_err(|e| RecordError::Encode {
            path: sp.clone(),
            reason: e.to_string(),
        })?;
        text.push_str(&body);
        std::fs::write(&sp, text).map_err(io_err(&sp))?;
        let mp = dir.join(META_FILE);
        let meta_text = serde_json::to_string_pretty(meta).map_err(|e| RecordError::Encode {
            path: mp.clone(),
            reason: e.to_string(),
        })?;
        std::fs::write(&mp, meta_text + "\n").map_err(io_err(&mp))?;
        let tp = dir.join(TELEMETRY_FILE);
        let tf = File::create(&tp).map_err(io_err(&tp))?;
        let telemetry = TelemetryWriter::new(BufWriter::new(tf)).map_err(io_err(&tp))?;
        let ep = dir.join(EVENTS_FILE);
        let events = BufWriter::new(File::create(&ep).map_err(io_err(&ep))?);
        Ok(Self {
            dir: dir.to_path_buf(),
            telemetry,
            events,
            last_flush: Instant::now(),
            rows: 0,
        })
    }

    /// The session folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Append one telemetry row (flushes when half of [`MAX_UNFLUSHED`] has passed since the
    /// last flush).
    pub fn record(&mut self, r: &LoopRecord) -> Result<(), RecordError> {
        self.telemetry
            .write(r)
            .map_err(io_err(&self.dir.join(TELEMETRY_FILE)))?;
        self.rows += 1;
        if self.last_flush.elapsed() >= MAX_UNFLUSHED / 2 {
            self.flush()?;
        }
        Ok(())
    }

    /// Append an event (flushed at once: events are rare and precious).
    pub fn event(&mut self, e: &Event) -> Result<(), RecordError> {
        let ep = self.dir.join(EVENTS_FILE);
        let line = serde_json::to_string(e).map_err(|err| RecordError::Encode {
            path: ep.clone(),
            reason: err.to_string(),
        })?;
        writeln!(self.events, "{line}")
            .and_then(|_| self.events.flush())
            .map_err(io_err(&ep))
    }

    /// Flush everything to the files.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.telemetry
            .flush()
            .map_err(io_err(&self.dir.join(TELEMETRY_FILE)))?;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Flush and close; returns the number of rows written.
    pub fn finish(mut self) -> Result<u64, RecordError> {
        self.flush()?;
        Ok(self.rows)
    }
}
