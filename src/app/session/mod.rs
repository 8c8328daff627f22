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
//! Files: this one holds the session, its polling and the live settings; `recording.rs`
//! starting and ending a recording; `replay_side.rs` opening a recording for replay;
//! `files.rs` opening, saving and exporting.
//!
//! Must not: step the simulation (the loop does) or draw.

use super::file_dialog::RecentFiles;
use super::history::History;
use super::loop_handle::{Clock, LoopCommand, LoopEvent, LoopHandle, TELEMETRY_CAPACITY};
use super::replay::Replay;
use crate::control::ControllerSection;
use crate::estimation::EstimatorSection;
use crate::model::ParamSet;
use crate::record::{RecordingWriter, Source};
use crate::scenario::Scenario;
use crate::sim::LoopRecord;
use crate::sim::{SimCommand, Simulation};
use crate::stage::Valid;
use crate::trajectory::{Axis, Trajectory};
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;

mod bringup;
mod files;
mod recording;
mod replay_side;
mod um7;

pub use files::{default_scenario, embedded_default_scenario};
pub use um7::ImuSourceSettings;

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
    /// The scenario as the running loop accepted it (what the panels show, Reset restarts
    /// and Save writes): an edit is written here at once so the panel stays responsive, then
    /// replaced by what the loop publishes (a refused edit goes back).
    pub scenario: Scenario,
    /// Revision of the loop's published scenario last copied into `scenario`.
    seen_scenario_rev: u64,
    /// Revision of the hardware loop's published scenario last copied into `scenario`.
    seen_hw_scenario_rev: Option<u64>,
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
    /// Recently opened or saved files of each kind, newest first.
    pub recent: RecentFiles,
    /// The scenario file as last opened or saved (what "unsaved changes" compares with).
    saved_file: crate::scenario::ScenarioFile,
    /// The parameter set as last opened or saved.
    saved_params: ParamSet,
    /// The real rig (or the emulated one), when the Hardware source is connected.
    #[cfg(feature = "hardware")]
    pub hardware: Option<super::hardware_link::HardwareLink>,
    /// Where the next connection takes its IMU from (set with [`Session::set_imu_source`]).
    pub imu_source: ImuSourceSettings,
    /// Folder the next recording goes to (typed in the Recording tab).
    pub record_dir: String,
    /// Whether `record_dir` is the generated default (then each recording gets a fresh one).
    record_dir_is_default: bool,
    /// How the last recording ended.
    pub last_recording: Option<RecordingReport>,
    /// Whether (and where) recordings also log to rerun (the Recording tab's toggle).
    #[cfg(feature = "rerun")]
    pub rerun: RerunChoice,
    /// Every completed reference step with its metrics and gains (the Steps tab).
    pub steps: super::step_capture::StepCapture,
    /// The chirp running on the live loop, or the last one (the Frequency tab's "Run live").
    pub live_chirp: Option<super::chirp_capture::LiveChirp>,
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
        let (saved_file, saved_params) = (scenario.file.clone(), scenario.params.clone());
        let handle = LoopHandle::start(&scenario, clock, paused, TELEMETRY_CAPACITY)
            .context("starting the simulation")?;
        Ok(Self {
            loaded: scenario.clone(),
            scenario,
            seen_scenario_rev: 0,
            seen_hw_scenario_rev: None,
            params_edited: false,
            handle,
            history: History::default(),
            status: None,
            scenario_error: None,
            recent: RecentFiles::default(),
            steps: Default::default(),
            live_chirp: None,
            saved_file,
            saved_params,
            #[cfg(feature = "hardware")]
            hardware: None,
            imu_source: ImuSourceSettings::default(),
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
        self.poll_scenario();
        let history = &mut self.history;
        // While the rig is connected its telemetry feeds the plots; the paused simulation
        // sends nothing.
        #[cfg(feature = "hardware")]
        let from_rig = match &self.hardware {
            Some(hw) => {
                hw.drain(|record| {
                    history.push(super::loop_handle::Telemetry {
                        run_id: HARDWARE_RUN_ID,
                        record,
                    });
                });
                self.handle.drain_telemetry(|_| {});
                true
            }
            None => false,
        };
        #[cfg(not(feature = "hardware"))]
        let from_rig = false;
        if !from_rig {
            self.handle.drain_telemetry(|t| history.push(t));
        }
        self.steps.update(&self.history, &self.scenario.file);
        if let Some(c) = &mut self.live_chirp {
            let was_running = c.running();
            c.check_settings(&self.scenario);
            c.update(&self.history);
            if was_running && !c.running() {
                if let super::chirp_capture::LiveState::Aborted(why) = &c.state {
                    let why = format!("chirp aborted: {why}");
                    // The loop may still be sweeping (a lost record, a restart): stop it.
                    self.send_live_chirp(None);
                    self.error(why);
                } else {
                    self.info("chirp complete: measuring");
                }
            }
        }
    }

    /// Lead between starting a live chirp and its sweep [s]: the command reaches the loop
    /// well before, and the operating point is the tick just before the sweep.
    pub const LIVE_CHIRP_LEAD_S: f64 = 0.5;

    /// Run `chirp` (its `start_s` ignored) on the live loop, LIVE_CHIRP_LEAD_S from the
    /// newest record: on the simulated rig, or on the connected rig while it is armed; inside
    /// the duty ceiling; aborted by [`Session::abort_live_chirp`], an E-stop or a disarm.
    /// Err: why it was not started (nothing was sent).
    pub fn start_live_chirp(&mut self, chirp: crate::trajectory::Chirp) -> Result<(), String> {
        if self
            .live_chirp
            .as_ref()
            .is_some_and(super::chirp_capture::LiveChirp::running)
        {
            return Err("a chirp is already running: abort it first".into());
        }
        if self.replay.is_some() {
            return Err("a recording is open: close the replay to run a chirp live".into());
        }
        #[cfg(feature = "hardware")]
        let on_rig = match &self.hardware {
            Some(hw) if !hw.armed() => {
                return Err("a chirp on the rig runs only armed: arm it first".into())
            }
            Some(_) => true,
            None => false,
        };
        #[cfg(not(feature = "hardware"))]
        let on_rig = false;
        let mut chirp = chirp;
        chirp.start_s = self.history.end_s() + Self::LIVE_CHIRP_LEAD_S;
        let control_hz = self.scenario.file.rates.control_hz;
        let valid = Valid::<crate::trajectory::Chirp>::new(chirp.clone(), control_hz)
            .map_err(|e| e.to_string())?;
        self.live_chirp = Some(super::chirp_capture::LiveChirp::new(
            chirp,
            self.scenario.clone(),
            &self.history,
            on_rig,
        ));
        self.send_live_chirp(Some(valid));
        self.info("chirp started");
        Ok(())
    }

    /// Abort the live chirp, if one runs (the loop drops it at its next tick).
    pub fn abort_live_chirp(&mut self) {
        if let Some(c) = &mut self.live_chirp {
            if c.running() {
                c.abort("aborted");
                self.send_live_chirp(None);
                self.info("chirp aborted");
            }
        }
    }

    /// Send a live chirp (or its abort) to the loop that runs: the rig's while connected.
    fn send_live_chirp(&self, c: Option<Valid<crate::trajectory::Chirp>>) {
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.hardware {
            hw.send(crate::hardware::HwCommand::SetLiveChirp(c.map(Box::new)));
            return;
        }
        self.send(LoopCommand::Sim(SimCommand::SetLiveChirp(c.map(Box::new))));
    }

    /// Copy the scenario the running loop published (the rig's while it is connected).
    fn poll_scenario(&mut self) {
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.hardware {
            let snap = hw.snapshot();
            if let Some((rev, sc)) = snap.scenario {
                if self.seen_hw_scenario_rev != Some(rev) {
                    self.seen_hw_scenario_rev = Some(rev);
                    self.scenario = (*sc).clone();
                }
            }
            return;
        }
        let sh = self.handle.shared();
        let rev = sh.scenario_revision();
        if rev != self.seen_scenario_rev {
            if let Some(sc) = sh.scenario() {
                self.seen_scenario_rev = rev;
                // The simulation never changes the rig calibration: keep the session's.
                let cal = std::mem::take(&mut self.scenario.file.calibration);
                self.scenario = (*sc).clone();
                self.scenario.file.calibration = cal;
            }
        }
    }

    /// Connect the Hardware source (pauses the simulation; plots follow the rig).
    #[cfg(feature = "hardware")]
    pub fn connect_hardware(&mut self, port: &str, baud: u32) -> Result<(), String> {
        self.imu_source.validate()?;
        let imu = self.imu_source.choice();
        let link =
            super::hardware_link::HardwareLink::connect_with_imu(port, baud, &self.scenario, &imu)
                .map_err(|e| format!("{e:#}"))?;
        // A simulation recording ends here: its loop pauses while the rig is connected.
        self.stop_recording();
        self.send(LoopCommand::SetPaused(true));
        self.history.clear(HARDWARE_RUN_ID);
        self.seen_hw_scenario_rev = None;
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
        // Checked once here; the loops apply the checked value as it is.
        let c = Valid::<ControllerSection>::new(c).map_err(|e| e.to_string())?;
        self.scenario.file.controller = c.get().clone();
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
        let e = Valid::<EstimatorSection>::new(e).map_err(|e| e.to_string())?;
        self.scenario.file.estimator = e.get().clone();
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
        let tr = Valid::<Trajectory>::new(axis, tr).map_err(|e| e.to_string())?;
        match axis {
            Axis::Pitch => self.scenario.file.trajectory.pitch = tr.get().clone(),
            Axis::Yaw => self.scenario.file.trajectory.yaw = tr.get().clone(),
        }
        // The rig follows the same reference (the Steps tab's "Step now" on the rig).
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.hardware {
            hw.send(crate::hardware::HwCommand::SetTrajectory {
                axis,
                trajectory: Box::new(tr.clone()),
            });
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
}
