//! The running session as the GUI sees it: the scenario with every live edit, the loop
//! handle, the received history, status messages, the file actions (open, save, export),
//! the recording in progress and an opened recording (replay). Panels change the session
//! only through these methods, so every change is validated here before a command goes to
//! the loop.
//!
//! Recording: the GUI only starts and stops it; the loop that produces the records (the
//! simulation loop, or the hardware loop while the rig is connected) feeds the recorder's
//! writer thread directly, so the GUI's own telemetry channel skipping records never leaves
//! a gap in the file, and neither the GUI nor the loop waits for the disk.
//!
//! Must not: step the simulation (the loop does) or draw.

use super::history::History;
use super::loop_handle::{Clock, LoopCommand, LoopEvent, LoopHandle, TELEMETRY_CAPACITY};
use super::replay::Replay;
use crate::control::{self, ControllerSection};
use crate::estimation::{self, EstimatorContext, EstimatorSection};
use crate::model::{Model, ParamSet, RigState};
use crate::record::{self, RecordingWriter, SinkHandoff, Source};
use crate::scenario::{Scenario, ScenarioFile};
use crate::sim::LoopRecord;
use crate::sim::{SimCommand, Simulation, TelemetryWriter};
use crate::trajectory::{Axis, Trajectory};
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::time::Duration;

/// Most recent files remembered.
pub const RECENT_MAX: usize = 8;

/// A status-bar message.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// Text.
    pub text: String,
    /// Whether it reports a failure.
    pub is_error: bool,
}

/// The session.
pub struct Session {
    /// The scenario with every live edit (what Reset restarts and Save writes).
    pub scenario: Scenario,
    /// The scenario as loaded (what "reset to defaults" goes back to).
    pub loaded: Scenario,
    /// Whether the parameter set differs from the loaded file's.
    pub params_edited: bool,
    /// The loop.
    pub handle: LoopHandle,
    /// What the GUI received of the current run.
    pub history: History,
    /// Last message for the status bar.
    pub status: Option<Status>,
    /// A scenario that failed to load: the error (file, line, field), shown until dismissed.
    pub scenario_error: Option<String>,
    /// Recently opened or saved scenario files, newest first.
    pub recent: Vec<PathBuf>,
    /// The real rig (or the emulated one), when the Hardware source is connected.
    #[cfg(feature = "hardware")]
    pub hardware: Option<super::hardware_link::HardwareLink>,
    /// Folder the next recording goes to (typed in the Recording tab).
    pub record_dir: String,
    /// Whether `record_dir` is the generated default (then each recording gets a fresh one).
    record_dir_is_default: bool,
    /// How the last recording ended.
    pub last_recording: Option<RecordingReport>,
    /// Whether (and where) recordings also log to rerun (the Recording tab's toggle).
    #[cfg(feature = "rerun")]
    pub rerun: RerunChoice,
    /// An opened recording: while set, the plots and the 3D view show it.
    pub replay: Option<Replay>,
    replay_loading: Option<(PathBuf, Receiver<Result<Replay, String>>)>,
    replays_opened: u64,
    /// The recording in progress. Declared after the loops on purpose: fields drop in order,
    /// so the loops end (dropping their sinks) before the writer is waited for.
    pub recording: Option<ActiveRecording>,
}

/// A recording in progress (or finishing its last rows).
pub struct ActiveRecording {
    /// The writer thread.
    pub writer: RecordingWriter,
    /// Which loop feeds it.
    pub source: Source,
    /// Stop was asked for (the writer ends once the loop has let go of it).
    pub stopping: bool,
    /// Why the loop ended it on its own, if it did.
    pub ended_by_loop: Option<String>,
}

/// The app's rerun toggle: where a recording's rows and events also go (docs/rerun.md).
#[cfg(feature = "rerun")]
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum RerunChoice {
    /// No rerun log.
    #[default]
    Off,
    /// `session.rrd` inside the session folder.
    SessionFile,
    /// Start a rerun viewer and stream to it.
    Spawn,
    /// Stream to a running viewer at this address (empty: rerun's default).
    Connect(String),
}

#[cfg(feature = "rerun")]
impl RerunChoice {
    /// The rerun target for a recording into `dir` (None when off).
    pub fn target(&self, dir: &Path) -> Option<crate::rerun_log::RerunTarget> {
        use crate::rerun_log::RerunTarget;
        match self {
            Self::Off => None,
            Self::SessionFile => Some(RerunTarget::Save(
                dir.join(crate::rerun_log::SESSION_RRD_FILE),
            )),
            Self::Spawn => Some(RerunTarget::Spawn),
            Self::Connect(a) if a.trim().is_empty() => Some(RerunTarget::Connect(None)),
            Self::Connect(a) => Some(RerunTarget::Connect(Some(a.trim().to_string()))),
        }
    }
}

/// How a recording ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingReport {
    /// Session folder.
    pub dir: PathBuf,
    /// Telemetry rows written.
    pub rows: u64,
    /// Events written.
    pub events: u64,
    /// Time of the last row [s].
    pub last_t_s: Option<f64>,
    /// The failure, if it failed.
    pub error: Option<String>,
    /// Why the rerun log failed (the folder was still written).
    pub rerun_error: Option<String>,
}

/// Run ids of opened recordings start here (far above any live run's).
pub const REPLAY_RUN_ID_BASE: u64 = 1 << 62;

/// A fresh default recording folder, `recordings/run-YYYYMMDD-HHMMSS` (UTC), relative to the
/// working directory.
pub fn default_record_dir() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "recordings/run-{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Run id of telemetry that comes from the hardware loop (simulation runs count from 1).
pub const HARDWARE_RUN_ID: u64 = u64::MAX;

impl Session {
    /// Start a session on `scenario` (running unless `paused`).
    pub fn start(scenario: Scenario, clock: Clock, paused: bool) -> anyhow::Result<Self> {
        let handle = LoopHandle::start(&scenario, clock, paused, TELEMETRY_CAPACITY)
            .context("starting the simulation")?;
        Ok(Self {
            loaded: scenario.clone(),
            scenario,
            params_edited: false,
            handle,
            history: History::default(),
            status: None,
            scenario_error: None,
            recent: Vec::new(),
            #[cfg(feature = "hardware")]
            hardware: None,
            record_dir: default_record_dir(),
            record_dir_is_default: true,
            last_recording: None,
            #[cfg(feature = "rerun")]
            rerun: RerunChoice::Off,
            replay: None,
            replay_loading: None,
            replays_opened: 0,
            recording: None,
        })
    }

    /// Take what the loop sent: records into the history, events into the status bar; see
    /// whether the recording has finished and a replay job has arrived.
    pub fn poll(&mut self) {
        for ev in self.handle.drain_events() {
            match ev {
                LoopEvent::Restarted { run_id } => {
                    if self.history.run_id() != run_id {
                        self.history.clear(run_id);
                    }
                }
                LoopEvent::Refused { reason } => self.error(reason),
                LoopEvent::RecordingEnded { reason } => {
                    if let Some(r) = &mut self.recording {
                        r.ended_by_loop = Some(reason);
                    }
                }
            }
        }
        self.poll_recording();
        self.poll_replay();
        let history = &mut self.history;
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.hardware {
            // While the rig is connected its telemetry feeds the plots; the paused simulation
            // sends nothing.
            hw.drain(|record| {
                history.push(super::loop_handle::Telemetry {
                    run_id: HARDWARE_RUN_ID,
                    record,
                })
            });
            self.handle.drain_telemetry(|_| {});
            return;
        }
        self.handle.drain_telemetry(|t| history.push(t));
    }

    /// Connect the Hardware source (pauses the simulation; plots follow the rig).
    #[cfg(feature = "hardware")]
    pub fn connect_hardware(&mut self, port: &str, baud: u32) -> Result<(), String> {
        let link = super::hardware_link::HardwareLink::connect(port, baud, &self.scenario)
            .map_err(|e| format!("{e:#}"))?;
        // A simulation recording ends here: its loop pauses while the rig is connected.
        self.stop_recording();
        self.send(LoopCommand::SetPaused(true));
        self.history.clear(HARDWARE_RUN_ID);
        self.info(format!("connected to {} (disarmed)", link.port));
        self.hardware = Some(link);
        Ok(())
    }

    /// Disconnect the Hardware source (the loop disarms and zeroes the motors first).
    #[cfg(feature = "hardware")]
    pub fn disconnect_hardware(&mut self) {
        if let Some(link) = self.hardware.take() {
            let port = link.port.clone();
            link.disconnect();
            self.info(format!("disconnected from {port}; back to the simulation"));
            self.restart();
        }
    }

    /// Start recording the current run into `dir` (created; it must not hold a recording
    /// already). The simulation records its run from t = 0 (earlier rows and live changes
    /// included); the hardware loop from its next tick. Err: why (nothing started).
    pub fn start_recording(&mut self, dir: &Path) -> Result<(), String> {
        if let Some(r) = &self.recording {
            return Err(format!("already recording to {}", r.writer.dir().display()));
        }
        if dir.as_os_str().is_empty() {
            return Err("type a folder for the recording".into());
        }
        if dir.join(record::TELEMETRY_FILE).exists() {
            return Err(format!(
                "{} already holds a recording; choose another folder",
                dir.display()
            ));
        }
        // Made here so a bad path is reported at once (the writer thread writes the files).
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create the folder {}: {e}", dir.display()))?;
        #[allow(unused_mut)]
        let mut options = record::WriterOptions::default();
        #[cfg(feature = "rerun")]
        {
            options.rerun = self.rerun.target(dir);
        }
        let (sink, writer) = record::start_writer_with(dir, options)
            .map_err(|e| format!("cannot start the recorder thread: {e}"))?;
        let handoff = SinkHandoff::new(sink);
        let mut source = Source::Simulation;
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.hardware {
            hw.send(crate::hardware::HwCommand::StartRecording(handoff.clone()));
            source = Source::Hardware;
        }
        if source == Source::Simulation {
            self.send(LoopCommand::StartRecording(handoff));
        }
        self.recording = Some(ActiveRecording {
            writer,
            source,
            stopping: false,
            ended_by_loop: None,
        });
        self.info(format!(
            "recording the {} run to {}",
            source.as_str(),
            dir.display()
        ));
        Ok(())
    }

    /// Stop the recording (the writer finishes its last rows on its own; [`Session::poll`]
    /// reports the result).
    pub fn stop_recording(&mut self) {
        let Some(r) = &mut self.recording else { return };
        if r.stopping {
            return;
        }
        r.stopping = true;
        match r.source {
            Source::Simulation => self.send(LoopCommand::StopRecording),
            Source::Hardware =>
            {
                #[cfg(feature = "hardware")]
                if let Some(hw) = &self.hardware {
                    hw.send(crate::hardware::HwCommand::StopRecording);
                }
            }
        }
    }

    /// Whether a recording is in progress (or finishing).
    pub fn is_recording(&self) -> bool {
        self.recording.is_some()
    }

    fn poll_recording(&mut self) {
        if !self
            .recording
            .as_ref()
            .is_some_and(|r| r.writer.is_finished())
        {
            return;
        }
        let Some(r) = self.recording.take() else {
            return;
        };
        let dir = r.writer.dir().to_path_buf();
        let st = r.writer.finish();
        let report = RecordingReport {
            dir: dir.clone(),
            rows: st.rows,
            events: st.events,
            last_t_s: st.last_t_s,
            error: st.error.clone(),
            rerun_error: st.rerun_error.clone(),
        };
        match (&st.error, &r.ended_by_loop) {
            (None, _) if st.rerun_error.is_some() => self.error(format!(
                "recorded {} rows to {}, but the rerun log failed: {}",
                st.rows,
                dir.display(),
                st.rerun_error.as_deref().unwrap_or_default()
            )),
            (Some(e), _) => self.error(format!("recording failed: {e}")),
            (None, Some(why)) => self.info(format!(
                "recording ended ({why}): {} rows in {}",
                st.rows,
                dir.display()
            )),
            (None, None) => self.info(format!(
                "recorded {} rows and {} events to {}",
                st.rows,
                st.events,
                dir.display()
            )),
        }
        self.last_recording = Some(report);
        if self.record_dir_is_default {
            let mut next = default_record_dir();
            if next == self.record_dir {
                // Same second: keep the folders apart.
                next.push_str("-2");
            }
            self.record_dir = next;
        }
    }

    /// Set the folder of the next recording (typed by the user).
    pub fn set_record_dir(&mut self, dir: String) {
        self.record_dir = dir;
        self.record_dir_is_default = false;
    }

    /// Tests and benches: stop the recording and wait (at most `timeout`) until its writer has
    /// finished; returns how it ended. On a manual clock the loop is let apply the stop first.
    pub fn finish_recording(&mut self, timeout: Duration) -> Option<RecordingReport> {
        self.stop_recording();
        self.handle.process_commands();
        if let Some(r) = &self.recording {
            r.writer.wait(timeout);
        }
        self.poll();
        self.last_recording.clone()
    }

    /// Open a recorded session folder for replay (read on a worker thread; [`Session::poll`]
    /// takes the result). A replay already open stays until the new one has loaded.
    pub fn open_replay(&mut self, dir: &Path) {
        let (tx, rx) = mpsc::channel();
        self.replays_opened += 1;
        let run_id = REPLAY_RUN_ID_BASE + self.replays_opened;
        let d2 = dir.to_path_buf();
        let spawned = std::thread::Builder::new()
            .name("dtras-open-replay".into())
            .spawn(move || {
                // The GUI may have gone meanwhile; then nobody wants the result.
                let _ = tx.send(Replay::load(&d2, run_id));
            });
        match spawned {
            Ok(_) => {
                self.replay_loading = Some((dir.to_path_buf(), rx));
                self.info(format!("opening {}…", dir.display()));
            }
            Err(e) => self.error(format!("cannot start loading: {e}")),
        }
    }

    /// The folder being opened for replay, while it loads.
    pub fn replay_loading(&self) -> Option<&Path> {
        self.replay_loading.as_ref().map(|(p, _)| p.as_path())
    }

    /// Whether a replay is loading or re-estimating.
    pub fn replay_busy(&self) -> bool {
        self.replay_loading.is_some() || self.replay.as_ref().is_some_and(|r| r.busy())
    }

    /// Back to the live run in the plots and the 3D view.
    pub fn close_replay(&mut self) {
        self.replay = None;
        self.replay_loading = None;
        self.info("back to the live run");
    }

    fn poll_replay(&mut self) {
        if let Some((dir, rx)) = &self.replay_loading {
            let res = match rx.try_recv() {
                Ok(r) => Some(r),
                Err(TryRecvError::Empty) => None,
                Err(TryRecvError::Disconnected) => {
                    Some(Err(format!("{}: the loading thread failed", dir.display())))
                }
            };
            if let Some(res) = res {
                let dir = dir.clone();
                self.replay_loading = None;
                match res {
                    Ok(r) => {
                        let n = r.history.records().len();
                        self.replay = Some(r);
                        self.info(format!("replaying {} ({n} rows)", dir.display()));
                    }
                    Err(e) => self.error(e),
                }
            }
        }
        if let Some(r) = &mut self.replay {
            r.poll();
        }
    }

    /// The record the 3D view shows: the replay's at its cursor, else the newest live one.
    pub fn display_record(&self) -> Option<&LoopRecord> {
        match &self.replay {
            Some(r) => r.record_at_cursor(),
            None => self.history.records().last(),
        }
    }

    /// Manual clock only: let `wall_s` of virtual wall time pass in 50 ms steps, taking the
    /// telemetry after each step as a GUI frame would (tests, benches). `0` applies queued
    /// commands without stepping.
    pub fn run_for(&mut self, wall_s: f64) {
        let mut left = wall_s.max(0.0);
        loop {
            let dt = left.min(0.05);
            self.handle.advance_wall(dt);
            self.poll();
            left -= dt;
            if left <= 1e-12 {
                break;
            }
        }
    }

    /// Show an informational message.
    pub fn info(&mut self, text: impl Into<String>) {
        self.status = Some(Status {
            text: text.into(),
            is_error: false,
        });
    }

    /// Show an error message.
    pub fn error(&mut self, text: impl Into<String>) {
        self.status = Some(Status {
            text: text.into(),
            is_error: true,
        });
    }

    /// Queue a command for the loop.
    pub fn send(&self, cmd: LoopCommand) {
        self.handle.send(cmd);
    }

    /// Validate and apply new controller settings live. Err: why (nothing changed).
    pub fn apply_controller(&mut self, c: ControllerSection) -> Result<(), String> {
        c.validate().map_err(|e| e.to_string())?;
        control::build(&c, &self.scenario.params).map_err(|e| e.to_string())?;
        self.scenario.file.controller = c.clone();
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.hardware {
            // Applied by the hardware loop only while disarmed unless live apply is on.
            hw.send(crate::hardware::HwCommand::SetController(Box::new(
                c.clone(),
            )));
        }
        self.send(LoopCommand::Sim(SimCommand::SetController(Box::new(c))));
        Ok(())
    }

    /// Validate and apply new estimator settings live. Err: why (nothing changed).
    pub fn apply_estimator(&mut self, e: EstimatorSection) -> Result<(), String> {
        e.validate().map_err(|e| e.to_string())?;
        let f = &self.scenario.file;
        let mut imu = f.sensors.imu.clone();
        imu.rate_hz = f.rates.imu_hz;
        let ctx = EstimatorContext {
            model: Model::from_params(&self.scenario.params, f.thesis_exact),
            imu,
            encoders: f.sensors.encoders.clone(),
            x0: RigState::default(),
        };
        estimation::build(&e, &ctx).map_err(|e| e.to_string())?;
        self.scenario.file.estimator = e.clone();
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.hardware {
            hw.send(crate::hardware::HwCommand::SetEstimator(Box::new(
                e.clone(),
            )));
        }
        self.send(LoopCommand::Sim(SimCommand::SetEstimator(Box::new(e))));
        Ok(())
    }

    /// Validate and apply a new reference trajectory for one axis live.
    pub fn apply_trajectory(&mut self, axis: Axis, tr: Trajectory) -> Result<(), String> {
        tr.validate().map_err(|e| e.to_string())?;
        match axis {
            Axis::Pitch => self.scenario.file.trajectory.pitch = tr.clone(),
            Axis::Yaw => self.scenario.file.trajectory.yaw = tr.clone(),
        }
        self.send(LoopCommand::Sim(SimCommand::SetTrajectory {
            axis,
            trajectory: Box::new(tr),
        }));
        Ok(())
    }

    /// Set the sensor noise scale live (≥ 0).
    pub fn apply_noise_scale(&mut self, k: f64) -> Result<(), String> {
        if !(k.is_finite() && k >= 0.0) {
            return Err(format!("noise scale must be a finite number ≥ 0, got {k}"));
        }
        self.scenario.file.sensors.imu.noise_scale = k;
        self.send(LoopCommand::Sim(SimCommand::SetNoiseScale(k)));
        Ok(())
    }

    /// Replace the parameter set and restart the run with it (a model change cannot be
    /// applied between ticks). Err: why (nothing changed).
    pub fn apply_params(&mut self, p: ParamSet) -> Result<(), String> {
        p.validate().map_err(|e| e.to_string())?;
        let mut next = self.scenario.clone();
        next.params = p;
        Simulation::new(&next).map_err(|e| e.to_string())?;
        self.scenario = next;
        self.params_edited = self.scenario.params != self.loaded.params;
        self.restart();
        Ok(())
    }

    /// Restart the run from t = 0 with the session's current settings.
    pub fn restart(&mut self) {
        self.send(LoopCommand::Restart(Box::new(self.scenario.clone())));
        self.info("run restarted");
    }

    /// Load a scenario file. On failure the error (file, line, field) is kept in
    /// `scenario_error` and the running session is left exactly as it was.
    pub fn open_scenario(&mut self, path: &Path) -> bool {
        let loaded = Scenario::load(path)
            .with_context(|| format!("loading scenario {}", path.display()))
            .and_then(|sc| {
                Simulation::new(&sc)
                    .with_context(|| format!("building scenario {}", path.display()))?;
                Ok(sc)
            });
        match loaded {
            Ok(sc) => {
                self.scenario = sc.clone();
                self.loaded = sc;
                self.params_edited = false;
                self.scenario_error = None;
                self.push_recent(path);
                self.restart();
                self.info(format!("opened {}", path.display()));
                true
            }
            Err(e) => {
                let text = format!("{e:#}");
                self.error(text.clone());
                self.scenario_error = Some(text);
                false
            }
        }
    }

    /// Save the session's scenario (with its live edits) as TOML. Relative file references
    /// are rewritten so they still resolve from the new folder; an edited parameter set is
    /// written beside it as `<name>.params.toml`.
    pub fn save_scenario(&mut self, path: &Path) -> anyhow::Result<()> {
        let new_base = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf();
        let mut file = self.scenario.file.clone();
        rebase_paths(&mut file, &self.scenario.base_dir(), &new_base);
        if self.params_edited {
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".into());
            let pname = format!("{stem}.params.toml");
            let ppath = new_base.join(&pname);
            std::fs::write(&ppath, self.scenario.params.to_toml_string())
                .with_context(|| format!("writing parameter set {}", ppath.display()))?;
            file.params = PathBuf::from(pname);
        }
        let sc = Scenario {
            file,
            params: self.scenario.params.clone(),
            path: Some(path.to_path_buf()),
        };
        std::fs::write(path, sc.to_toml_string())
            .with_context(|| format!("writing scenario {}", path.display()))?;
        self.scenario.path = Some(path.to_path_buf());
        self.scenario.file = sc.file;
        self.push_recent(path);
        self.info(format!("saved {}", path.display()));
        Ok(())
    }

    /// Write every record of the current run (the loop's full-run store, not the GUI's
    /// copy) as telemetry CSV. Returns the number of records written.
    pub fn export_csv(&mut self, path: &Path) -> anyhow::Result<usize> {
        let store =
            self.handle.store().lock().map_err(|_| {
                anyhow::anyhow!("the run store is unavailable (loop thread failed)")
            })?;
        let f =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut w = TelemetryWriter::new(std::io::BufWriter::new(f))
            .with_context(|| format!("writing {}", path.display()))?;
        for r in &store.records {
            w.write(r)
                .with_context(|| format!("writing {}", path.display()))?;
        }
        w.flush()
            .with_context(|| format!("writing {}", path.display()))?;
        let n = store.records.len();
        drop(store);
        self.info(format!("exported {n} records to {}", path.display()));
        Ok(n)
    }

    fn push_recent(&mut self, path: &Path) {
        let p = path.to_path_buf();
        self.recent.retain(|q| q != &p);
        self.recent.insert(0, p);
        self.recent.truncate(RECENT_MAX);
    }
}

/// Make relative file references of `file` resolve from `new_base` instead of `old_base`.
fn rebase_paths(file: &mut ScenarioFile, old_base: &Path, new_base: &Path) {
    if old_base == new_base {
        return;
    }
    let fix = |p: &mut PathBuf| {
        if p.is_relative() {
            let abs = old_base.join(&*p);
            *p = std::fs::canonicalize(&abs).unwrap_or(abs);
        }
    };
    fix(&mut file.params);
    for tr in [&mut file.trajectory.pitch, &mut file.trajectory.yaw] {
        if let Trajectory::Csv { file: f, .. } = tr {
            fix(f);
        }
    }
    if let Some(c) = &mut file.controller.open_loop.csv {
        fix(c);
    }
}

/// The default scenario: `assets/scenarios/default.toml` of the source tree when present,
/// else the copy compiled into the program (with the default parameter set).
pub fn default_scenario() -> anyhow::Result<Scenario> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/default.toml");
    if path.is_file() {
        return Scenario::load(&path)
            .with_context(|| format!("loading the default scenario {}", path.display()));
    }
    embedded_default_scenario()
}

/// The default scenario compiled into the program.
pub fn embedded_default_scenario() -> anyhow::Result<Scenario> {
    let text = include_str!("../../assets/scenarios/default.toml");
    let ptext = include_str!("../../assets/params/default.toml");
    let params = ParamSet::from_toml_str(ptext, Path::new("(built-in) params/default.toml"))
        .context("built-in parameter set")?;
    let file: ScenarioFile = toml::from_str(text).context("built-in default scenario")?;
    file.validate()
        .map_err(|e| anyhow::anyhow!("built-in default scenario: {e}"))?;
    Ok(Scenario {
        file,
        params,
        path: None,
    })
}
