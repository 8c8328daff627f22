//! A recorded session opened in the app: its records (shown in the plots and the 3D view
//! instead of the live run), a cursor time to scrub, and estimators re-run over its raw
//! sensor data as overlays. The re-estimation is the core's
//! [`record::Session::reestimate`](crate::record::Session::reestimate), run on a worker
//! thread so a long recording never stalls a frame.
//!
//! Must not: touch the live loop, or draw.

use super::history::History;
use super::loop_handle::Telemetry;
use crate::estimation::EstimatorKind;
use crate::record;
use crate::sim::replay::{ReplayOutput, TelemetryLog};
use crate::sim::LoopRecord;
use std::path::Path;
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::sync::Arc;

/// One line of a re-estimation drawn in a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct OverlayLine {
    /// Id of the plot it belongs to (`plot_pitch`, …; see `panels::plots::PLOTS`).
    pub plot_id: &'static str,
    /// Legend name (`θ replay (ukf)`).
    pub name: String,
    /// Times [s].
    pub t: Vec<f64>,
    /// Values in display units (f32 is plenty for drawing).
    pub v: Vec<f32>,
}

/// One estimator re-run over the recording.
#[derive(Debug, Clone)]
pub struct Overlay {
    /// Which estimator.
    pub kind: EstimatorKind,
    /// What the core replay produced (every tick).
    pub output: ReplayOutput,
    /// Its lines for the plots.
    pub lines: Vec<OverlayLine>,
}

impl Overlay {
    fn new(kind: EstimatorKind, output: ReplayOutput) -> Self {
        let k = kind.as_str();
        let line =
            |plot_id, name: String, f: fn(&crate::estimation::Estimate) -> f64| OverlayLine {
                plot_id,
                name,
                t: output.t_s.clone(),
                v: output.estimates.iter().map(|e| f(e) as f32).collect(),
            };
        let lines = vec![
            line("plot_pitch", format!("θ replay ({k})"), |e| {
                e.state.theta_rad.to_degrees()
            }),
            line("plot_yaw", format!("ψ replay ({k})"), |e| {
                e.state.psi_rad.to_degrees()
            }),
            line("plot_rates", format!("dθ/dt replay ({k})"), |e| {
                e.state.theta_rate_rad_s.to_degrees()
            }),
            line("plot_rates", format!("dψ/dt replay ({k})"), |e| {
                e.state.psi_rate_rad_s.to_degrees()
            }),
        ];
        Self {
            kind,
            output,
            lines,
        }
    }
}

/// A re-estimation in progress.
struct Job {
    kind: EstimatorKind,
    rx: Receiver<Result<ReplayOutput, String>>,
}

/// An opened recording.
pub struct Replay {
    /// The session (scenario as run, meta, events).
    pub session: record::Session,
    /// Its raw-sensor log (what re-estimation reads), shared with worker threads.
    pub log: Arc<TelemetryLog>,
    /// Its records, as a history the plots draw.
    pub history: History,
    /// The time the plots' cursor and the 3D view show [s].
    pub cursor_s: f64,
    /// Advance the cursor in real time.
    pub playing: bool,
    /// Re-estimations, one per estimator kind (a new run of a kind replaces the old).
    pub overlays: Vec<Overlay>,
    /// Notes about the file (a cut last line, a recording started mid-run).
    pub notes: Vec<String>,
    /// Why the last re-estimation failed.
    pub error: Option<String>,
    job: Option<Job>,
}

impl Replay {
    /// Open the session folder `dir` (blocking: run it off the GUI thread). The records go
    /// into a history under `run_id`, which must differ from every live run's.
    pub fn load(dir: &Path, run_id: u64) -> Result<Self, String> {
        let session = record::Session::open(dir).map_err(|e| e.to_string())?;
        let data = session.read_data().map_err(|e| e.to_string())?;
        let mut notes = Vec::new();
        if let Some(line) = data.cut_line {
            notes.push(format!(
                "{}:{line}: last line cut off (the recording was interrupted); left out",
                session.telemetry_path().display()
            ));
        }
        if !session.meta.from_run_start {
            notes.push(
                "recorded from a running hardware loop: a replay starts its filter at the \
                 recording's start, so it matches the recorded estimate once converged"
                    .into(),
            );
        }
        let mut history = History::unbounded();
        history.clear(run_id);
        for record in &data.records {
            history.push(Telemetry {
                run_id,
                record: *record,
            });
        }
        let cursor_s = data.records.first().map_or(0.0, |r| r.t_s);
        Ok(Self {
            session,
            log: Arc::new(data.log),
            history,
            cursor_s,
            playing: false,
            overlays: Vec::new(),
            notes,
            error: None,
            job: None,
        })
    }

    /// Time of the first record [s].
    pub fn start_s(&self) -> f64 {
        self.history.records().first().map_or(0.0, |r| r.t_s)
    }

    /// Time of the last record [s].
    pub fn end_s(&self) -> f64 {
        self.history.end_s()
    }

    /// Move the cursor (clamped to the recording).
    pub fn set_cursor(&mut self, t_s: f64) {
        if t_s.is_finite() {
            self.cursor_s = t_s.clamp(self.start_s(), self.end_s().max(self.start_s()));
        }
    }

    /// The record shown at the cursor: the last one at or before it.
    pub fn record_at_cursor(&self) -> Option<&LoopRecord> {
        let recs = self.history.records();
        let i = recs.partition_point(|r| r.t_s <= self.cursor_s);
        recs.get(i.saturating_sub(1))
    }

    /// Re-run estimator `kind` over the recording on a worker thread (see [`Replay::poll`]).
    pub fn reestimate(&mut self, kind: EstimatorKind) {
        let (tx, rx) = mpsc::channel();
        let session = self.session.clone();
        let log = self.log.clone();
        let spawned = std::thread::Builder::new()
            .name("dtras-reestimate".into())
            .spawn(move || {
                let out = session.reestimate(&log, kind).map_err(|e| e.to_string());
                // The app may have closed the replay meanwhile; then nobody wants it.
                let _ = tx.send(out);
            });
        match spawned {
            Ok(_) => {
                self.error = None;
                self.job = Some(Job { kind, rx });
            }
            Err(e) => self.error = Some(format!("cannot start the re-estimation: {e}")),
        }
    }

    /// Take a finished re-estimation. Returns true when one arrived.
    pub fn poll(&mut self) -> bool {
        let Some(job) = &self.job else { return false };
        let res = match job.rx.try_recv() {
            Ok(r) => r,
            Err(TryRecvError::Empty) => return false,
            Err(TryRecvError::Disconnected) => Err("the re-estimation thread failed".into()),
        };
        let kind = job.kind;
        self.job = None;
        match res {
            Ok(output) => {
                self.overlays.retain(|o| o.kind != kind);
                self.overlays.push(Overlay::new(kind, output));
            }
            Err(e) => self.error = Some(e),
        }
        true
    }

    /// Whether a re-estimation is running.
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// Every overlay line, in overlay order.
    pub fn overlay_lines(&self) -> impl Iterator<Item = &OverlayLine> {
        self.overlays.iter().flat_map(|o| o.lines.iter())
    }
}
