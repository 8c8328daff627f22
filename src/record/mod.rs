//! Session recording: a folder per run with the scenario as run (`scenario.toml`), every live
//! change as a timestamped event (`events.jsonl`), and the telemetry CSV written incrementally
//! (`telemetry.csv`, flushed at least once per second of wall time, so a killed process loses at
//! most the last second). Reading a session back is [`Session::open`].
//!
//! Must not: know about the UI.

use crate::scenario::Scenario;
use crate::sim::{LoopRecord, TelemetryWriter};
use serde::Serialize;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// File names inside a session folder.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// Telemetry CSV (format: docs/telemetry-format.md).
pub const TELEMETRY_FILE: &str = "telemetry.csv";
/// One JSON object per line: `{"t_s": …, "kind": …, "detail": …}`.
pub const EVENTS_FILE: &str = "events.jsonl";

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
}

/// A timestamped event in a session.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    /// Run time [s].
    pub t_s: f64,
    /// What happened (`set_controller`, `set_estimator`, `arm`, `disarm`, `emergency_stop`, …).
    pub kind: String,
    /// Details (new settings, reason).
    pub detail: serde_json::Value,
}

/// Writes one session folder.
pub struct Recorder {
    dir: PathBuf,
    telemetry: TelemetryWriter<BufWriter<File>>,
    events: BufWriter<File>,
    last_flush: Instant,
    rows: u64,
}

impl Recorder {
    /// Create the folder (and parents) and write the scenario as run.
    pub fn create(dir: &Path, scenario: &Scenario) -> Result<Self, RecordError> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| RecordError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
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
        text.push_str(&toml::to_string(&file).unwrap_or_default());
        std::fs::write(&sp, text).map_err(io(&sp))?;
        let tp = dir.join(TELEMETRY_FILE);
        let tf = File::create(&tp).map_err(io(&tp))?;
        let telemetry = TelemetryWriter::new(BufWriter::new(tf)).map_err(io(&tp))?;
        let ep = dir.join(EVENTS_FILE);
        let events = BufWriter::new(File::create(&ep).map_err(io(&ep))?);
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

    /// Append one telemetry row (flushes when a second has passed since the last flush).
    pub fn record(&mut self, r: &LoopRecord) -> Result<(), RecordError> {
        let tp = self.dir.join(TELEMETRY_FILE);
        self.telemetry
            .write(r)
            .map_err(|source| RecordError::Io { path: tp, source })?;
        self.rows += 1;
        if self.last_flush.elapsed() >= MAX_UNFLUSHED / 2 {
            self.flush()?;
        }
        Ok(())
    }

    /// Append an event (flushed at once: events are rare and precious).
    pub fn event(&mut self, e: &Event) -> Result<(), RecordError> {
        let ep = self.dir.join(EVENTS_FILE);
        let line = serde_json::to_string(e).unwrap_or_default();
        writeln!(self.events, "{line}")
            .and_then(|_| self.events.flush())
            .map_err(|source| RecordError::Io { path: ep, source })
    }

    /// Flush everything to the files.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let tp = self.dir.join(TELEMETRY_FILE);
        self.telemetry
            .flush()
            .map_err(|source| RecordError::Io { path: tp, source })?;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Flush and close.
    pub fn finish(mut self) -> Result<u64, RecordError> {
        self.flush()?;
        Ok(self.rows)
    }
}

/// A recorded session read back.
#[derive(Debug, Clone)]
pub struct Session {
    /// Folder.
    pub dir: PathBuf,
    /// The scenario as run.
    pub scenario: Scenario,
    /// Events in order.
    pub events: Vec<serde_json::Value>,
}

impl Session {
    /// Open a session folder (the telemetry is read with [`crate::sim::telemetry`]'s reader).
    pub fn open(dir: &Path) -> Result<Self, crate::scenario::ScenarioError> {
        let scenario = Scenario::load(&dir.join(SCENARIO_FILE))?;
        let events = std::fs::read_to_string(dir.join(EVENTS_FILE))
            .map(|t| {
                t.lines()
                    .filter_map(|l| serde_json::from_str(l).ok())
                    .collect()
            })
            .unwrap_or_default();
        Ok(Self {
            dir: dir.to_path_buf(),
            scenario,
            events,
        })
    }
    /// Path of the telemetry CSV.
    pub fn telemetry_path(&self) -> PathBuf {
        self.dir.join(TELEMETRY_FILE)
    }
}
