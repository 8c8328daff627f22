//! Reading a recorded session folder back: the scenario as run, how the estimator was stepped,
//! the events and the telemetry, and re-running an estimator over it the way the loop did.
//!
//! Every failure names the file, and for file contents the line and the field. Must not:
//! write to the folder.

use super::{Event, SessionMeta, EVENTS_FILE, META_FILE, SCENARIO_FILE, TELEMETRY_FILE};
use crate::error::FileError;
use crate::estimation::EstimatorKind;
use crate::model::RigState;
use crate::scenario::Scenario;
use crate::sim::replay::{
    self, context_from_scenario, ReplayError, ReplayOptions, ReplayOutput, ReplaySetup,
    TelemetryLog,
};
use crate::sim::LoopRecord;
use std::path::{Path, PathBuf};

/// Errors opening or replaying a session.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The folder does not exist or is not a folder.
    #[error("{dir}: not a folder (a recorded session is a folder with {SCENARIO_FILE} and {TELEMETRY_FILE})")]
    NotAFolder {
        /// Path given.
        dir: PathBuf,
    },
    /// A file every session has is missing.
    #[error("{dir} is not a recorded session: it has no {missing}")]
    NotASession {
        /// Folder.
        dir: PathBuf,
        /// The missing file's name.
        missing: &'static str,
    },
    /// A file of the session could not be read, or a line of it (the scenario as run,
    /// `session.json`, `events.jsonl`) is not what it should be.
    #[error(transparent)]
    File(#[from] FileError),
    /// The telemetry does not parse (file, line and column in the message).
    #[error(transparent)]
    Telemetry(#[from] ReplayError),
    /// The estimator cannot be built from the recorded settings.
    #[error("{path}: field `estimator`: {reason}")]
    Estimator {
        /// The scenario file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// A recorded session read back.
#[derive(Debug, Clone)]
pub struct Session {
    /// Folder.
    pub dir: PathBuf,
    /// The scenario as run.
    pub scenario: Scenario,
    /// How the estimator was stepped (for sessions written before `session.json` existed:
    /// a simulation run from its first tick).
    pub meta: SessionMeta,
    /// Events in order.
    pub events: Vec<Event>,
}

/// The telemetry of a session: the raw-sensor log a replay reads and every record as the
/// loop produced it (as far as the CSV holds it), for plots.
#[derive(Debug, Clone)]
pub struct SessionData {
    /// Per-tick measurements and duties.
    pub log: TelemetryLog,
    /// Per-tick records (the estimate's fused measurement is not in the file: None).
    pub records: Vec<LoopRecord>,
    /// A last line that was cut off (the recording was killed) and left out, if any.
    pub cut_line: Option<u64>,
}

impl Session {
    /// Open a session folder: scenario, `session.json` (optional), events. The telemetry is
    /// read by [`Session::read_data`].
    pub fn open(dir: &Path) -> Result<Self, SessionError> {
        if !dir.is_dir() {
            return Err(SessionError::NotAFolder { dir: dir.into() });
        }
        for missing in [SCENARIO_FILE, TELEMETRY_FILE] {
            if !dir.join(missing).is_file() {
                return Err(SessionError::NotASession {
                    dir: dir.into(),
                    missing,
                });
            }
        }
        let scenario = Scenario::load(&dir.join(SCENARIO_FILE))?;
        let mp = dir.join(META_FILE);
        let meta = if mp.is_file() {
            let text = read(&mp)?;
            serde_json::from_str(&text)
                .map_err(|e| FileError::at(&mp, e.line(), None, e.to_string()))?
        } else {
            SessionMeta::simulation(&scenario)
        };
        check_meta(&meta, &mp)?;
        let ep = dir.join(EVENTS_FILE);
        let mut events = Vec::new();
        if ep.is_file() {
            for (i, line) in read(&ep)?.lines().enumerate() {
                if line.trim().is_empty() {
                    continue;
                }
                let e: Event = serde_json::from_str(line)
                    .map_err(|e| FileError::at(&ep, i + 1, None, e.to_string()))?;
                events.push(e);
            }
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            scenario,
            meta,
            events,
        })
    }

    /// Path of the telemetry CSV.
    pub fn telemetry_path(&self) -> PathBuf {
        self.dir.join(TELEMETRY_FILE)
    }

    /// Read the telemetry. A last line without its newline is the row a killed recording was
    /// writing: it is left out (and reported in [`SessionData::cut_line`]); any other bad row
    /// is an error naming file, line and column.
    pub fn read_data(&self) -> Result<SessionData, SessionError> {
        let path = self.telemetry_path();
        let mut text = read(&path)?;
        let mut cut_line = None;
        if !text.is_empty() && !text.ends_with('\n') {
            // The recorder ends every row with a newline, so this one was cut by a kill.
            let keep = text.rfind('\n').map_or(0, |i| i + 1);
            cut_line = Some(text[..keep].lines().count() as u64 + 1);
            text.truncate(keep);
        }
        let log = replay::parse_log(&text, &path)?;
        let records = replay::parse_records(&text, &path)?;
        Ok(SessionData {
            log,
            records,
            cut_line,
        })
    }

    /// How to re-run `kind` the way the loop ran its estimator: the recorded scenario's
    /// estimator settings with `kind` chosen, its model and sensors, the recorded rate and
    /// start state, zero duties after the events that zeroed them.
    pub fn replay_setup(&self, kind: EstimatorKind) -> Result<ReplaySetup, SessionError> {
        let mut section = self.scenario.file.estimator.clone();
        section.kind = kind;
        let path = self.dir.join(SCENARIO_FILE);
        section.validate().map_err(|e| SessionError::Estimator {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        let mut ctx = context_from_scenario(&self.scenario);
        ctx.x0 = RigState::from_array(self.meta.estimator_x0_si);
        let mut zero: Vec<usize> = self
            .events
            .iter()
            .filter(|e| e.zeroes_duties())
            .map(|e| e.row as usize)
            .collect();
        zero.sort_unstable();
        zero.dedup();
        let pre_roll = (self.meta.source == super::Source::Simulation
            && self.meta.from_run_start
            && self.scenario.file.initial.settle_s > 0.0)
            .then(|| {
                let mut sc = self.scenario.clone();
                sc.file.estimator = section.clone();
                Box::new(sc)
            });
        Ok(ReplaySetup {
            pre_roll,
            section,
            ctx,
            options: ReplayOptions {
                dt_s: Some(1.0 / self.meta.control_hz),
                feed_truth: self.meta.feeds_truth,
                zero_duties_rows: zero,
                ..Default::default()
            },
        })
    }

    /// Re-run estimator `kind` over `log` (this session's telemetry) as the loop ran it.
    pub fn reestimate(
        &self,
        log: &TelemetryLog,
        kind: EstimatorKind,
    ) -> Result<ReplayOutput, SessionError> {
        let setup = self.replay_setup(kind)?;
        replay::reestimate(log, &setup).map_err(|e| SessionError::Estimator {
            path: self.dir.join(SCENARIO_FILE),
            reason: e.to_string(),
        })
    }
}

fn read(path: &Path) -> Result<String, SessionError> {
    std::fs::read_to_string(path).map_err(|e| FileError::io(path, &e).into())
}

fn check_meta(m: &SessionMeta, path: &Path) -> Result<(), SessionError> {
    let bad = |reason: String| SessionError::File(FileError::at(path, 1, None, reason));
    if m.format > super::SESSION_FORMAT {
        return Err(bad(format!(
            "field `format`: {} is newer than this program reads ({})",
            m.format,
            super::SESSION_FORMAT
        )));
    }
    if !(m.control_hz.is_finite() && m.control_hz > 0.0) {
        return Err(bad(format!(
            "field `control_hz`: must be a positive number, got {}",
            m.control_hz
        )));
    }
    if m.estimator_x0_si.iter().any(|v| !v.is_finite()) {
        return Err(bad("field `estimator_x0_si`: must be finite numbers".into()));
    }
    Ok(())
}
