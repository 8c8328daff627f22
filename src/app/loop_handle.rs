//! The live loop: a [`Simulation`] stepped in (scaled) real time on its own thread, with
//! channels to and from the GUI.
//!
//! ```text
//!   GUI ──LoopCommand (unbounded, try_recv between ticks)──▶ loop thread
//!   GUI ◀──Telemetry (bounded sync_channel, try_send; full ⇒ skipped += 1)── loop thread
//!   GUI ◀──LoopEvent (restarts, refused commands)── loop thread
//!   export ◀──RunLog (Mutex, loop only try_locks; start scenario + applied commands)── loop
//!   recorder ◀──RecordSink (unbounded; every record and live change)── loop thread
//! ```
//!
//! Neither side ever waits for the other: the loop never blocks on a send or a lock (a
//! record that cannot go to the GUI is counted as skipped; a run log that cannot be
//! published yet is published on a later tick), and the GUI only drains.
//!
//! Memory stays bounded however long a run goes on: the loop keeps no records, only the
//! run's [`RunLog`] (its start scenario and the live commands it applied). The rows of the
//! run before a recording started are produced again from that log on the writer thread
//! (same scenario, seed and commands ⇒ the same records, bit for bit), and so is an export.
//!
//! Recording happens here, not on the GUI's side of the telemetry channel, because that
//! channel may skip records: the loop hands every record to the recorder's own unbounded
//! channel. Every applied live change is logged as an event at the sim time it took effect
//! (kept for the whole run, so a later recording has them too).
//!
//! The same [`LoopCore`] runs on the thread ([`Clock::RealTime`]) or in the caller
//! ([`Clock::Manual`], for tests and benches: nothing moves until [`LoopHandle::advance_wall`]).
//!
//! Must not: do physics (the [`Simulation`] does), draw, or block.

use crate::record::{self, Begin, Event, RecordSink, SessionMeta, SinkHandoff};
use crate::scenario::Scenario;
use crate::sim::{LoopRecord, RunLog, SimCommand, Simulation};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender, SyncSender, TryRecvError, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Default capacity of the telemetry channel [records] (10 s at 200 Hz and 1×).
pub const TELEMETRY_CAPACITY: usize = 2048;

/// Slowest and fastest run speed (multiples of real time).
pub const SPEED_RANGE: std::ops::RangeInclusive<f64> = 0.1..=10.0;

/// How far the loop may fall behind its wall-clock target before it gives up catching up [s].
const MAX_LAG_S: f64 = 0.25;

/// How the loop's clock advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// Own thread, paced by the wall clock.
    RealTime,
    /// No thread: the caller advances a virtual wall clock ([`LoopHandle::advance_wall`]).
    Manual,
}

/// A message from the GUI, applied between control ticks.
#[derive(Debug, Clone)]
pub enum LoopCommand {
    /// A live change of the running simulation.
    Sim(SimCommand),
    /// Start a new run from this scenario (reset, load, parameter change). A scenario that
    /// fails to build is refused and the running session continues.
    Restart(Box<Scenario>),
    /// Pause or resume.
    SetPaused(bool),
    /// Run speed (multiple of real time, clamped to [`SPEED_RANGE`]).
    SetSpeed(f64),
    /// Advance exactly one control tick (meant for when paused).
    StepOnce,
    /// Record the current run from its first tick into the sink's writer (a recording in
    /// progress is ended first). A restart ends the recording.
    StartRecording(SinkHandoff),
    /// End the recording (the writer finishes once the loop has dropped its sink).
    StopRecording,
}

/// One record and the run it belongs to.
#[derive(Debug, Clone, Copy)]
pub struct Telemetry {
    /// Run number (increases on every restart).
    pub run_id: u64,
    /// The record.
    pub record: LoopRecord,
}

/// Something the GUI should know about.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopEvent {
    /// A new run started.
    Restarted {
        /// Its number.
        run_id: u64,
    },
    /// A command was refused (nothing changed).
    Refused {
        /// Why (with the setting's name).
        reason: String,
    },
    /// The loop ended a recording on its own (the run restarted).
    RecordingEnded {
        /// Why.
        reason: String,
    },
}

/// Loop state the GUI can read at any time without locking.
#[derive(Debug, Default)]
pub struct LoopShared {
    sim_time_bits: AtomicU64,
    speed_bits: AtomicU64,
    paused: AtomicBool,
    armed: AtomicBool,
    skipped: AtomicU64,
    lag_events: AtomicU64,
    ticks: AtomicU64,
    run_id: AtomicU64,
    stop: AtomicBool,
    /// The scenario as the loop runs it (its accepted settings), and when it last changed.
    scenario: Mutex<Option<Arc<Scenario>>>,
    scenario_rev: AtomicU64,
}

impl LoopShared {
    /// Simulation time of the next tick [s].
    pub fn sim_time_s(&self) -> f64 {
        f64::from_bits(self.sim_time_bits.load(Ordering::Relaxed))
    }
    /// Run speed (× real time).
    pub fn speed(&self) -> f64 {
        f64::from_bits(self.speed_bits.load(Ordering::Relaxed))
    }
    /// Whether the loop is paused.
    pub fn paused(&self) -> bool {
        self.paused.load(Ordering::Relaxed)
    }
    /// Whether the motors are armed.
    pub fn armed(&self) -> bool {
        self.armed.load(Ordering::Relaxed)
    }
    /// Records the GUI channel could not take (GUI fell behind), over all runs.
    pub fn skipped(&self) -> u64 {
        self.skipped.load(Ordering::Relaxed)
    }
    /// How often the loop could not keep real time and dropped its backlog.
    pub fn lag_events(&self) -> u64 {
        self.lag_events.load(Ordering::Relaxed)
    }
    /// Control ticks of the current run.
    pub fn ticks(&self) -> u64 {
        self.ticks.load(Ordering::Relaxed)
    }
    /// Current run number.
    pub fn run_id(&self) -> u64 {
        self.run_id.load(Ordering::Relaxed)
    }
    /// Changes whenever the loop publishes its scenario (an accepted or refused setting, a
    /// restart).
    pub fn scenario_revision(&self) -> u64 {
        self.scenario_rev.load(Ordering::Acquire)
    }
    /// The scenario as the loop runs it: what the panels show (None before the first
    /// publication).
    pub fn scenario(&self) -> Option<Arc<Scenario>> {
        self.scenario.lock().ok().and_then(|s| s.clone())
    }
}

/// The loop itself: owns the simulation, applies commands, steps to a target time.
pub struct LoopCore {
    sim: Simulation,
    run_id: u64,
    /// Simulation time the loop should have reached [s].
    target_s: f64,
    paused: bool,
    speed: f64,
    commands: Receiver<LoopCommand>,
    telemetry: SyncSender<Telemetry>,
    events: Sender<LoopEvent>,
    shared: Arc<LoopShared>,
    /// The current run: its start scenario (what a recording writes as run), every applied
    /// command and its rows so far.
    run_log: RunLog,
    /// The run log as the GUI last got it (updated with `try_lock` every tick).
    published: Arc<Mutex<RunLog>>,
    /// Commands in `published` (to copy only what is new).
    published_commands: usize,
    /// Every live change of the current run.
    run_events: Vec<Event>,
    /// The scenario changed (or a setting was refused) since it was last published.
    scenario_dirty: bool,
    /// The recording in progress.
    recording: Option<RecordSink>,
}

impl LoopCore {
    /// Apply every queued command.
    fn drain_commands(&mut self) {
        loop {
            match self.commands.try_recv() {
                Ok(cmd) => self.apply(cmd),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    self.shared.stop.store(true, Ordering::Relaxed);
                    break;
                }
            }
        }
    }

    fn refuse(&self, reason: String) {
        // The GUI may be gone; then nobody needs the event.
        let _ = self.events.send(LoopEvent::Refused { reason });
    }

    /// Log an event of the current run (and to the recording, if any).
    fn log_event(&mut self, e: Event) {
        if let Some(s) = &mut self.recording {
            s.event(e.clone());
        }
        self.run_events.push(e);
    }

    fn start_recording(&mut self, mut sink: RecordSink) {
        self.stop_recording("a new recording started");
        // The rows so far are produced again from the run log by the writer thread; the
        // live rows follow from the next tick on.
        sink.begin(Begin {
            scenario: self.run_log.scenario.clone(),
            meta: SessionMeta::simulation(&self.run_log.scenario),
            events: self.run_events.clone(),
            backlog: Some(Box::new(self.run_log.replay())),
        });
        sink.log(
            self.sim.time_s(),
            "recording_started",
            serde_json::json!({"source": "simulation"}),
        );
        self.recording = Some(sink);
    }

    fn stop_recording(&mut self, reason: &str) {
        if let Some(mut s) = self.recording.take() {
            s.log(
                self.sim.time_s(),
                "recording_stopped",
                serde_json::json!({ "reason": reason }),
            );
        }
    }

    fn apply(&mut self, cmd: LoopCommand) {
        match cmd {
            LoopCommand::Sim(c) => {
                let pending = record::events::before_sim_command(&c, self.sim.scenario());
                // Refused or not, the panels should show what runs now.
                self.scenario_dirty = true;
                match self.sim.apply(c.clone()) {
                    Ok(()) => {
                        self.run_log.applied(c);
                        let t = self.sim.time_s();
                        if let Some(e) = pending.after(self.sim.scenario(), t, self.run_log.rows) {
                            self.log_event(e);
                        }
                    }
                    Err(e) => self.refuse(e.to_string()),
                }
            }
            LoopCommand::StartRecording(h) => {
                if let Some(sink) = h.take() {
                    self.start_recording(sink);
                }
            }
            LoopCommand::StopRecording => self.stop_recording("stopped"),
            LoopCommand::Restart(sc) => match Simulation::new(&sc) {
                Ok(sim) => {
                    if self.recording.is_some() {
                        let reason = "the run restarted (reset, scenario or parameters)";
                        self.stop_recording(reason);
                        let _ = self.events.send(LoopEvent::RecordingEnded {
                            reason: reason.into(),
                        });
                    }
                    self.sim = sim;
                    self.run_events.clear();
                    self.run_id += 1;
                    self.run_log = RunLog::new(self.run_id, *sc);
                    self.scenario_dirty = true;
                    self.target_s = self.sim.time_s();
                    self.shared.run_id.store(self.run_id, Ordering::Relaxed);
                    let _ = self.events.send(LoopEvent::Restarted {
                        run_id: self.run_id,
                    });
                    self.publish_log();
                }
                Err(e) => self.refuse(format!("restart refused: {e}")),
            },
            LoopCommand::SetPaused(p) => {
                if self.paused && !p {
                    self.target_s = self.sim.time_s();
                }
                self.paused = p;
            }
            LoopCommand::SetSpeed(s) => {
                if s.is_finite() {
                    self.speed = s.clamp(*SPEED_RANGE.start(), *SPEED_RANGE.end());
                }
            }
            LoopCommand::StepOnce => {
                self.step_once();
                self.target_s = self.sim.time_s();
            }
        }
        self.publish_log();
        self.publish_state();
    }

    fn step_once(&mut self) {
        let record = self.sim.step();
        match self.telemetry.try_send(Telemetry {
            run_id: self.run_id,
            record,
        }) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                self.shared.skipped.fetch_add(1, Ordering::Relaxed);
            }
            Err(TrySendError::Disconnected(_)) => self.shared.stop.store(true, Ordering::Relaxed),
        }
        self.run_log.rows += 1;
        if let Some(s) = &mut self.recording {
            s.row(&record);
            if s.broken() {
                // The writer stopped on a file error (its status says which); stop sending.
                self.recording = None;
            }
        }
    }

    /// Bring the GUI's copy of the run log up to date if its lock is free (never waits;
    /// copies only the commands it does not have yet).
    fn publish_log(&mut self) {
        let Ok(mut p) = self.published.try_lock() else {
            return;
        };
        if p.run_id != self.run_log.run_id || self.published_commands > self.run_log.commands.len()
        {
            *p = self.run_log.clone();
        } else {
            let new = &self.run_log.commands[self.published_commands..];
            p.commands.extend(new.iter().cloned());
            p.rows = self.run_log.rows;
        }
        self.published_commands = p.commands.len();
    }

    fn publish_state(&mut self) {
        if self.scenario_dirty {
            if let Ok(mut p) = self.shared.scenario.try_lock() {
                *p = Some(Arc::new(self.sim.scenario().clone()));
                self.shared.scenario_rev.fetch_add(1, Ordering::Release);
                self.scenario_dirty = false;
            }
        }
        let s = &self.shared;
        s.sim_time_bits
            .store(self.sim.time_s().to_bits(), Ordering::Relaxed);
        s.speed_bits.store(self.speed.to_bits(), Ordering::Relaxed);
        s.paused.store(self.paused, Ordering::Relaxed);
        s.armed.store(self.sim.armed(), Ordering::Relaxed);
        let rate = self.sim.scenario().file.rates.control_hz;
        s.ticks
            .store((self.sim.time_s() * rate).round() as u64, Ordering::Relaxed);
    }

    /// Let `dt_wall_s` of wall-clock time pass: apply commands and step every tick that falls
    /// due (commands are applied between ticks). Returns the wall time until the next tick
    /// is due [s] (None while paused).
    pub fn advance_wall(&mut self, dt_wall_s: f64) -> Option<f64> {
        self.drain_commands();
        if !self.paused && dt_wall_s.is_finite() && dt_wall_s > 0.0 {
            self.target_s += dt_wall_s * self.speed;
        }
        if self.sim.time_s() + MAX_LAG_S < self.target_s {
            // Cannot keep up (or the thread was descheduled): drop the backlog, count it.
            self.shared.lag_events.fetch_add(1, Ordering::Relaxed);
            self.target_s = self.sim.time_s() + MAX_LAG_S;
        }
        while !self.paused && self.sim.time_s() <= self.target_s {
            self.step_once();
            self.drain_commands();
        }
        self.publish_log();
        self.publish_state();
        if self.paused {
            None
        } else {
            Some((self.sim.time_s() - self.target_s).max(0.0) / self.speed)
        }
    }

    /// The running simulation (for tests and inspection).
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }
}

enum Runner {
    Thread(Option<std::thread::JoinHandle<()>>),
    Manual(Box<LoopCore>),
}

/// The GUI's end of the loop.
pub struct LoopHandle {
    commands: Sender<LoopCommand>,
    telemetry: Receiver<Telemetry>,
    events: Receiver<LoopEvent>,
    shared: Arc<LoopShared>,
    published: Arc<Mutex<RunLog>>,
    runner: Runner,
}

impl LoopHandle {
    /// Start a loop on `scenario` (paused or running), with a telemetry channel of
    /// `capacity` records.
    pub fn start(
        scenario: &Scenario,
        clock: Clock,
        paused: bool,
        capacity: usize,
    ) -> Result<Self, crate::sim::SimError> {
        let sim = Simulation::new(scenario)?;
        let (cmd_tx, cmd_rx) = mpsc::channel();
        let (tel_tx, tel_rx) = mpsc::sync_channel(capacity.max(1));
        let (ev_tx, ev_rx) = mpsc::channel();
        let shared = Arc::new(LoopShared::default());
        let published = Arc::new(Mutex::new(RunLog::new(0, scenario.clone())));
        let core = LoopCore {
            run_log: RunLog::new(0, scenario.clone()),
            published: published.clone(),
            published_commands: 0,
            run_events: Vec::new(),
            scenario_dirty: true,
            recording: None,
            target_s: sim.time_s(),
            sim,
            run_id: 0,
            paused,
            speed: 1.0,
            commands: cmd_rx,
            telemetry: tel_tx,
            events: ev_tx,
            shared: shared.clone(),
        };
        let mut core = core;
        core.publish_state();
        let runner = match clock {
            Clock::Manual => Runner::Manual(Box::new(core)),
            Clock::RealTime => {
                let handle = std::thread::Builder::new()
                    .name("dtras-loop".into())
                    .spawn(move || run_thread(core));
                match handle {
                    Ok(h) => Runner::Thread(Some(h)),
                    Err(e) => {
                        return Err(crate::sim::SimError::InvalidCommand {
                            field: "loop thread".into(),
                            reason: e.to_string(),
                        })
                    }
                }
            }
        };
        Ok(Self {
            commands: cmd_tx,
            telemetry: tel_rx,
            events: ev_rx,
            shared,
            published,
            runner,
        })
    }

    /// Queue a command (applied before the next tick).
    pub fn send(&self, cmd: LoopCommand) {
        // Fails only when the loop has ended; then there is nothing to change.
        let _ = self.commands.send(cmd);
    }

    /// Take every record that has arrived.
    pub fn drain_telemetry(&self, mut sink: impl FnMut(Telemetry)) {
        while let Ok(t) = self.telemetry.try_recv() {
            sink(t);
        }
    }

    /// Take every event that has arrived.
    pub fn drain_events(&self) -> Vec<LoopEvent> {
        self.events.try_iter().collect()
    }

    /// Lock-free loop state.
    pub fn shared(&self) -> &LoopShared {
        &self.shared
    }

    /// The current run's log as the loop last published it: run it again
    /// ([`RunLog::replay`], [`RunLog::records`]) for every record from t = 0.
    pub fn run_log(&self) -> Result<RunLog, crate::sim::SimError> {
        self.published
            .lock()
            .map(|l| l.clone())
            .map_err(|_| crate::sim::SimError::InvalidCommand {
                field: "run log".into(),
                reason: "unavailable (the loop thread failed)".into(),
            })
    }

    /// Every record of the current run so far, produced again from its log (tests, short
    /// runs; an export streams [`RunLog::replay`] instead).
    pub fn run_records(&self) -> Result<Vec<LoopRecord>, crate::sim::SimError> {
        self.run_log()?.records()
    }

    /// Manual clock only: let `dt_wall_s` of virtual wall time pass (steps the loop here).
    /// Does nothing on a real-time loop.
    pub fn advance_wall(&mut self, dt_wall_s: f64) {
        if let Runner::Manual(core) = &mut self.runner {
            core.advance_wall(dt_wall_s);
        }
    }

    /// Manual clock only: apply queued commands without advancing time.
    pub fn process_commands(&mut self) {
        self.advance_wall(0.0);
    }

    /// Manual clock only: the running simulation.
    pub fn simulation(&self) -> Option<&Simulation> {
        match &self.runner {
            Runner::Manual(core) => Some(core.simulation()),
            Runner::Thread(_) => None,
        }
    }

    /// Which clock drives the loop.
    pub fn clock(&self) -> Clock {
        match self.runner {
            Runner::Manual(_) => Clock::Manual,
            Runner::Thread(_) => Clock::RealTime,
        }
    }
}

impl Drop for LoopHandle {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Runner::Thread(h) = &mut self.runner {
            if let Some(h) = h.take() {
                // The loop checks `stop` at least every few milliseconds.
                let _ = h.join();
            }
        }
    }
}

/// The loop thread: advance by the measured wall time, sleep until the next tick is due.
fn run_thread(mut core: LoopCore) {
    let mut last = Instant::now();
    while !core.shared.stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        let dt = now.duration_since(last).as_secs_f64();
        last = now;
        let wait_s = core.advance_wall(dt).unwrap_or(0.005);
        // Short sleeps keep commands prompt and the stop flag checked.
        let wait = Duration::from_secs_f64(wait_s.clamp(0.000_5, 0.005));
        std::thread::sleep(wait);
    }
}
