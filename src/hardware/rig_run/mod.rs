//! Headless rig runs (`dtras rig`): a scenario on a connected rig through the same
//! [`HardwareLoop`] the app runs (its thread, its fixed rate, its supervisor), without a GUI.
//! Arming happens only when the caller asks, and only after the handshake has reported the
//! rig's duty ceiling; a time limit, a stop flag (Ctrl-C) or a fault ends the run, which then
//! disarms the rig, stops the loop and lets the recording's writer finish before returning.
//! The recording is the session folder of `dtras sim --record` and the app
//! (docs/telemetry-format.md), recorded from the loop's first tick, so that a replay of it
//! reproduces the loop's estimates.
//!
//! ```text
//!  open port ─▶ HardwareLoop::run (own thread) ──records──▶ this thread: count, rerun
//!  this thread: handshake (HelloAck + telemetry) ─▶ Progress::Handshake ─▶ Arm if asked
//!               ─▶ until duration / stop flag / fault ─▶ Disarm ─▶ Stop ─▶ join ─▶ writer done
//! ```
//!
//! Must not: print (progress goes to the caller's callback), arm unless asked, or return before
//! the loop has zeroed and disarmed the rig and the recording's writer has finished.

pub mod timing;

use super::hw_loop::{HardwareLoop, HwCommand, HwLoopConfig};
use super::supervisor::{ArmError, FaultReason, SupervisorState, ARM_RISK_STATEMENT};
use super::transport::{open_port, SerialTransport, TransportError};
use crate::link::{self, LinkStats};
use crate::record::{self, RecordingWriter, WriterOptions};
use crate::scenario::Scenario;
use crate::sim::{LoopRecord, SimError};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use timing::{Histogram, TickTimer, TimedPort, TimingReport};

/// How often this thread looks at the loop (records, state, the stop flag).
const POLL: Duration = Duration::from_millis(5);
/// How long an arm request may take to show in the loop's state (it is applied before the
/// loop's next tick, 2 ms at 500 Hz).
const ARM_WAIT: Duration = Duration::from_secs(1);
/// How long the disarm may take to show before the loop is stopped anyway (its stop disarms
/// and zeroes the rig too).
const DISARM_WAIT: Duration = Duration::from_millis(500);

/// What to run and how.
#[derive(Debug, Clone)]
pub struct RigRunOptions {
    /// Serial port of the rig (a device path; a pty path for `dtras emulate` or the simavr
    /// harness).
    pub port: String,
    /// Baud rate (a pseudo-terminal ignores it).
    pub baud: u32,
    /// Arm after the handshake (the caller has acknowledged [`ARM_RISK_STATEMENT`]).
    pub arm: bool,
    /// How long to run after the handshake [s] (armed: after arming, i.e. this much of the
    /// scenario's trajectory); `None`: the scenario's `duration_s`.
    pub duration_s: Option<f64>,
    /// Record into this session folder (new or empty).
    pub record: Option<PathBuf>,
    /// Also log to rerun (with `record`: by the recording's writer, events included; without:
    /// the loop's records only).
    #[cfg(feature = "rerun")]
    pub rerun: Option<crate::rerun_log::RerunTarget>,
    /// How long to wait for `HelloAck` and the first telemetry [s] (an Arduino Mega reset by
    /// the port opening answers after its bootloader, 1–2 s).
    pub handshake_timeout_s: f64,
    /// The hardware loop's settings (rate, PC-side ceiling, spin-wait).
    pub loop_cfg: HwLoopConfig,
    /// Measure the loop's timing ([`TimingReport`]).
    pub timing: bool,
}

impl RigRunOptions {
    /// Defaults for `port`: 500 000 baud, disarmed, the scenario's duration, no recording, a
    /// 5 s handshake, the app's loop settings, no timing.
    pub fn new(port: &str) -> Self {
        Self {
            port: port.to_string(),
            baud: 500_000,
            arm: false,
            duration_s: None,
            record: None,
            #[cfg(feature = "rerun")]
            rerun: None,
            handshake_timeout_s: 5.0,
            loop_cfg: HwLoopConfig::default(),
            timing: false,
        }
    }
}

/// What the handshake reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Handshake {
    /// The rig's link-protocol version.
    pub rig_version: u8,
    /// The rig's own duty ceiling [%] (`HelloAck`).
    pub rig_ceiling_pct: f64,
    /// The PC-side ceiling the loop clamps to [%].
    pub pc_ceiling_pct: f64,
    /// The rig's telemetry rate [Hz].
    pub telemetry_hz: u16,
    /// The rig's command watchdog [s]: fixed by the protocol version (docs/link-protocol.md),
    /// not sent in `HelloAck`.
    pub watchdog_s: f64,
}

/// Why a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum EndReason {
    /// The time limit [s] was reached.
    Duration(f64),
    /// The stop flag was set (Ctrl-C).
    Interrupted,
    /// The loop entered a fault (the rig was disarmed by it).
    Fault(FaultReason),
    /// `arm` was asked for and the loop refused it (the run stopped disarmed).
    ArmRefused(ArmError),
}

impl EndReason {
    /// Whether the run did what was asked (time limit or Ctrl-C).
    pub fn is_normal(&self) -> bool {
        matches!(self, Self::Duration(_) | Self::Interrupted)
    }
}

impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Duration(s) => write!(f, "the duration ({s} s) was reached"),
            Self::Interrupted => write!(f, "interrupted (Ctrl-C)"),
            Self::Fault(r) => write!(f, "fault: {r}"),
            Self::ArmRefused(e) => write!(f, "the loop refused to arm: {e}"),
        }
    }
}

/// Progress reported while the run goes on.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// The rig answered and streams telemetry.
    Handshake(Handshake),
    /// Armed: the scenario's trajectory starts now and runs for this long [s].
    Armed(f64),
    /// Running disarmed for this long [s]: telemetry, estimator and controller run, the rig
    /// gets heartbeats and no duties.
    Disarmed(f64),
    /// The run ends (disarming, stopping, flushing).
    Stopping(EndReason),
}

/// The recording at the end of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingReport {
    /// Session folder.
    pub dir: PathBuf,
    /// Telemetry rows written.
    pub rows: u64,
    /// Events written.
    pub events: u64,
    /// Why the writer stopped early, if it did.
    pub error: Option<String>,
    /// Why the rerun log failed, if it did.
    pub rerun_error: Option<String>,
}

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq)]
pub struct RigRunReport {
    /// The handshake.
    pub handshake: Handshake,
    /// Why it ended.
    pub end: EndReason,
    /// Wall time from the handshake to the end [s].
    pub run_s: f64,
    /// Loop records (one per tick).
    pub records: u64,
    /// Records with the motors armed.
    pub armed_records: u64,
    /// Link counters and the last round trips at the end.
    pub link: LinkStats,
    /// The recording, when one was asked for.
    pub recording: Option<RecordingReport>,
    /// Rows logged to rerun without a recording; the error if that log failed.
    pub rerun: Option<Result<u64, String>>,
    /// Timing, when asked for.
    pub timing: Option<TimingReport>,
}

/// Why a run could not start or go on. Every variant that follows an opened port was raised
/// after the loop had stopped (the rig disarmed and zeroed).
#[derive(Debug, thiserror::Error)]
pub enum RigRunError {
    /// `duration_s` is not a positive number.
    #[error("--duration-s must be a positive number of seconds, got {0}")]
    BadDuration(f64),
    /// `handshake_timeout_s` is not a positive number.
    #[error("--handshake-timeout-s must be a positive number of seconds, got {0}")]
    BadHandshakeTimeout(f64),
    /// The session folder exists and holds files.
    #[error("{}: the folder is not empty; record each rig run into a new folder", dir.display())]
    RecordDirNotEmpty {
        /// Folder.
        dir: PathBuf,
    },
    /// The port could not be opened.
    #[error("opening the rig's port: {0}")]
    Open(TransportError),
    /// The scenario's estimator or controller cannot be built.
    #[error("building the hardware loop: {0}")]
    Loop(SimError),
    /// A thread (loop or recording writer) could not be started.
    #[error("starting the {what} thread: {source}")]
    Thread {
        /// Which thread.
        what: &'static str,
        /// OS error.
        source: std::io::Error,
    },
    /// The rerun log could not be opened.
    #[error("{0}")]
    Rerun(String),
    /// No `HelloAck` and telemetry in time.
    #[error(
        "no handshake with {port} within {waited_s} s ({seen}): is a DTRAS rig (link protocol v{}) \
         connected there, powered, and at {baud} baud?",
        link::PROTOCOL_VERSION
    )]
    HandshakeTimeout {
        /// Port.
        port: String,
        /// How long it waited [s].
        waited_s: f64,
        /// Baud rate used.
        baud: u32,
        /// What did come back.
        seen: String,
    },
    /// The rig speaks another protocol version.
    #[error(
        "{port} speaks link protocol v{rig}, this program v{pc}: flash the firmware of this \
         version (docs/hardware.md)"
    )]
    VersionMismatch {
        /// Port.
        port: String,
        /// The PC's version.
        pc: u8,
        /// The rig's version.
        rig: u8,
    },
    /// The port failed before the handshake completed.
    #[error("{port} failed during the handshake: {why}")]
    PortLost {
        /// Port.
        port: String,
        /// The transport's error.
        why: String,
    },
    /// The stop flag was set before the handshake completed.
    #[error("interrupted before the rig answered the handshake")]
    InterruptedBeforeHandshake,
    /// The hardware loop's thread panicked (the rig's watchdog cuts its motors within
    /// [`link::WATCHDOG_S`]).
    #[error("the hardware loop thread panicked")]
    LoopPanicked,
}

/// What the loop thread shares with this one (updated by its `on_tick` with `try_lock`, so the
/// loop never waits for this thread).
#[derive(Debug, Clone)]
struct Shared {
    state: SupervisorState,
    hello_ack: Option<(u8, u16, u16)>,
    arm_error: Option<ArmError>,
    stats: LinkStats,
    port_error: Option<String>,
    ticks: u64,
}

/// What the loop thread returns.
struct ThreadEnd {
    timer: Option<TickTimer>,
}

/// The loop running on its thread, and this thread's view of it.
struct Running {
    commands: Sender<HwCommand>,
    records: Receiver<LoopRecord>,
    shared: Arc<Mutex<Shared>>,
    /// Set while stopping: the loop refreshes its link statistics every tick.
    exact_stats: Arc<AtomicBool>,
    thread: Option<JoinHandle<ThreadEnd>>,
    n_records: u64,
    n_armed: u64,
    #[cfg(feature = "rerun")]
    rerun: Option<crate::rerun_log::RerunLogger>,
    #[cfg(feature = "rerun")]
    rerun_error: Option<String>,
}

impl Running {
    fn snapshot(&self) -> Shared {
        // The loop holds the lock only to update it.
        match self.shared.lock() {
            Ok(s) => s.clone(),
            Err(e) => e.into_inner().clone(),
        }
    }

    /// Take the loop's records (count them, log them to rerun).
    fn pump(&mut self) {
        while let Ok(r) = self.records.try_recv() {
            self.n_records += 1;
            self.n_armed += u64::from(r.armed);
            #[cfg(feature = "rerun")]
            if let Some(l) = &mut self.rerun {
                if let Err(e) = l.record(&r) {
                    self.rerun_error = Some(e.to_string());
                    self.rerun = None;
                }
            }
        }
    }

    /// Pump until `done` holds for a snapshot, or `limit` passed; the last snapshot and
    /// whether `done` held.
    fn wait(&mut self, limit: Duration, mut done: impl FnMut(&Shared) -> bool) -> (Shared, bool) {
        let t0 = Instant::now();
        loop {
            self.pump();
            let s = self.snapshot();
            if done(&s) {
                return (s, true);
            }
            if t0.elapsed() >= limit {
                return (s, false);
            }
            std::thread::sleep(POLL);
        }
    }

    fn send(&self, c: HwCommand) {
        // A loop that has ended (it panicked) is reported by `stop`.
        let _ = self.commands.send(c);
    }

    /// Disarm (if armed), stop the loop and join it: the rig is zeroed and disarmed after this.
    fn stop(&mut self) -> Result<ThreadEnd, RigRunError> {
        if self.snapshot().state == SupervisorState::Armed {
            self.send(HwCommand::Disarm);
            self.wait(DISARM_WAIT, |s| s.state != SupervisorState::Armed);
        }
        // Two more ticks with exact statistics, so the report has the link as it ended.
        self.exact_stats.store(true, Ordering::Relaxed);
        let t = self.snapshot().ticks;
        self.wait(Duration::from_millis(100), |s| s.ticks >= t + 2);
        self.send(HwCommand::Stop);
        let end = match self.thread.take() {
            Some(h) => h.join().map_err(|_| RigRunError::LoopPanicked),
            None => Err(RigRunError::LoopPanicked),
        };
        self.pump();
        end
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        // Every path out of a run stops the loop (Stop zeroes and disarms the rig).
        if let Some(h) = self.thread.take() {
            let _ = self.commands.send(HwCommand::Stop);
            let _ = h.join();
        }
    }
}

/// The session folder must be new or empty: a rig run cannot be repeated bit for bit, so an
/// earlier one is never overwritten. Returns whether the folder has to be created.
fn check_record_dir(dir: &Path) -> Result<bool, RigRunError> {
    match std::fs::read_dir(dir) {
        Ok(mut it) => match it.next() {
            Some(_) => Err(RigRunError::RecordDirNotEmpty {
                dir: dir.to_path_buf(),
            }),
            None => Ok(false),
        },
        // Not there (or not a folder: the writer reports that with the path).
        Err(_) => Ok(true),
    }
}

/// Remove what a recording wrote for a run that never shook hands (only its own files, and
/// the folder if this run created it and it is empty then).
fn remove_failed_recording(dir: &Path, created: bool) {
    for f in [
        record::SCENARIO_FILE,
        record::META_FILE,
        record::TELEMETRY_FILE,
        record::EVENTS_FILE,
    ] {
        let _ = std::fs::remove_file(dir.join(f));
    }
    #[cfg(feature = "rerun")]
    let _ = std::fs::remove_file(dir.join(crate::rerun_log::SESSION_RRD_FILE));
    if created {
        let _ = std::fs::remove_dir(dir);
    }
}

/// What came back from a port that did not shake hands, for the error line.
fn seen_text(s: &Shared) -> String {
    let st = s.stats;
    let bad = st.crc_errors + st.malformed;
    match s.hello_ack {
        Some(_) => format!(
            "HelloAck received but no telemetry; {} valid frames",
            st.frames_ok
        ),
        None if st.frames_ok + bad == 0 => "nothing came back".into(),
        None => format!(
            "no HelloAck; {} valid frames, {bad} bad ({} CRC, {} malformed)",
            st.frames_ok, st.crc_errors, st.malformed
        ),
    }
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// Run `scenario` on the rig at `opts.port` (see the module doc). `stop` ends the run early
/// (Ctrl-C); `progress` hears the handshake, the arming and the stop. A run that started
/// returns its report also when it ended on a fault or a refused arm ([`EndReason`]).
pub fn run(
    scenario: &Scenario,
    opts: &RigRunOptions,
    stop: &AtomicBool,
    mut progress: impl FnMut(&Progress),
) -> Result<RigRunReport, RigRunError> {
    let duration_s = opts.duration_s.unwrap_or(scenario.file.duration_s);
    if !positive(duration_s) {
        return Err(RigRunError::BadDuration(duration_s));
    }
    if !positive(opts.handshake_timeout_s) {
        return Err(RigRunError::BadHandshakeTimeout(opts.handshake_timeout_s));
    }
    let create_dir = match &opts.record {
        Some(d) => check_record_dir(d)?,
        None => false,
    };
    let port = open_port(&opts.port, opts.baud).map_err(RigRunError::Open)?;
    let latency = opts.timing.then(|| Arc::new(Mutex::new(Histogram::new())));
    let port: TimedPort<SerialTransport> = TimedPort::new(port, latency.clone());
    let mut lp =
        HardwareLoop::new(port, scenario, opts.loop_cfg.clone()).map_err(RigRunError::Loop)?;

    // The recording starts at the loop's first tick (a replay then reproduces its estimates).
    let writer: Option<RecordingWriter> = match &opts.record {
        Some(dir) => {
            let wopts = WriterOptions {
                #[cfg(feature = "rerun")]
                rerun: opts.rerun.clone(),
            };
            let (sink, w) =
                record::start_writer_with(dir, wopts).map_err(|source| RigRunError::Thread {
                    what: "recording writer",
                    source,
                })?;
            lp.set_recording(Some(sink), 0.0);
            Some(w)
        }
        None => None,
    };
    #[cfg(feature = "rerun")]
    let rerun = match (&opts.rerun, &opts.record) {
        (Some(t), None) => Some(
            crate::rerun_log::RerunLogger::open(
                t,
                scenario,
                &format!("rig: {}", scenario.file.name),
            )
            .map_err(|e| RigRunError::Rerun(e.to_string()))?,
        ),
        _ => None,
    };

    let mut running = start_loop(lp, &opts.loop_cfg, opts.timing)?;
    #[cfg(feature = "rerun")]
    {
        running.rerun = rerun;
    }
    let finish_recording = |w: Option<RecordingWriter>| {
        w.map(|w| {
            let st = w.finish();
            RecordingReport {
                dir: opts.record.clone().unwrap_or_default(),
                rows: st.rows,
                events: st.events,
                error: st.error,
                rerun_error: st.rerun_error,
            }
        })
    };

    // Handshake: HelloAck of our version, then telemetry (the supervisor leaves Disconnected).
    let limit = Duration::from_secs_f64(opts.handshake_timeout_s);
    let (s, _) = running.wait(limit, |s| {
        stop.load(Ordering::Relaxed)
            || s.port_error.is_some()
            || s.hello_ack
                .is_some_and(|(v, _, _)| v != link::PROTOCOL_VERSION)
            || (s.hello_ack.is_some() && s.state == SupervisorState::Disarmed)
    });
    let failure = match s.hello_ack {
        Some((v, _, _)) if v != link::PROTOCOL_VERSION => Some(RigRunError::VersionMismatch {
            port: opts.port.clone(),
            pc: link::PROTOCOL_VERSION,
            rig: v,
        }),
        _ if s.port_error.is_some() => Some(RigRunError::PortLost {
            port: opts.port.clone(),
            why: s.port_error.clone().unwrap_or_default(),
        }),
        Some(_) if s.state == SupervisorState::Disarmed => None,
        _ if stop.load(Ordering::Relaxed) => Some(RigRunError::InterruptedBeforeHandshake),
        _ => Some(RigRunError::HandshakeTimeout {
            port: opts.port.clone(),
            waited_s: opts.handshake_timeout_s,
            baud: opts.baud,
            seen: seen_text(&s),
        }),
    };
    if let Some(f) = failure {
        running.stop()?;
        drop(running);
        finish_recording(writer);
        if let Some(dir) = &opts.record {
            remove_failed_recording(dir, create_dir);
        }
        return Err(f);
    }
    let (version, ceiling, telemetry_hz) = s.hello_ack.unwrap_or_default();
    let handshake = Handshake {
        rig_version: version,
        rig_ceiling_pct: f64::from(ceiling) / 100.0,
        pc_ceiling_pct: opts.loop_cfg.duty_ceiling_pct,
        telemetry_hz,
        watchdog_s: link::WATCHDOG_S,
    };
    progress(&Progress::Handshake(handshake));

    let mut end = None;
    if opts.arm {
        running.send(HwCommand::Arm(ARM_RISK_STATEMENT.into()));
        let (s, _) = running.wait(ARM_WAIT, |s| {
            s.state == SupervisorState::Armed || s.arm_error.is_some()
        });
        match (&s.state, s.arm_error) {
            (SupervisorState::Armed, _) => progress(&Progress::Armed(duration_s)),
            (_, Some(e)) => end = Some(EndReason::ArmRefused(e)),
            (state, None) => {
                end = Some(EndReason::ArmRefused(ArmError::WrongState(state.clone())));
            }
        }
    } else {
        progress(&Progress::Disarmed(duration_s));
    }
    let started = Instant::now();
    let end = match end {
        Some(e) => e,
        None => {
            let limit = Duration::from_secs_f64(duration_s);
            let (s, _) = running.wait(limit, |s| {
                stop.load(Ordering::Relaxed) || matches!(s.state, SupervisorState::Fault(_))
            });
            match s.state {
                SupervisorState::Fault(r) => EndReason::Fault(r),
                _ if stop.load(Ordering::Relaxed) => EndReason::Interrupted,
                _ => EndReason::Duration(duration_s),
            }
        }
    };
    progress(&Progress::Stopping(end.clone()));
    let thread_end = running.stop()?;
    let run_s = started.elapsed().as_secs_f64();
    let link_stats = running.snapshot().stats;
    let (records, armed_records) = (running.n_records, running.n_armed);
    #[cfg(feature = "rerun")]
    let rerun = match (running.rerun.take(), running.rerun_error.take()) {
        (_, Some(e)) => Some(Err(e)),
        (Some(l), None) => Some(l.finish().map_err(|e| e.to_string())),
        (None, None) => None,
    };
    #[cfg(not(feature = "rerun"))]
    let rerun = None;
    drop(running);
    // The loop (and with it the recording's sink) is gone: the writer flushes and ends.
    let recording = finish_recording(writer);
    let period = Duration::from_secs_f64(1.0 / opts.loop_cfg.rate_hz);
    let timing = match (thread_end.timer, latency) {
        (Some(t), Some(l)) => {
            let l = match l.lock() {
                Ok(h) => h.clone(),
                Err(e) => e.into_inner().clone(),
            };
            Some(t.report(period, &l))
        }
        _ => None,
    };
    Ok(RigRunReport {
        handshake,
        end,
        run_s,
        records,
        armed_records,
        link: link_stats,
        recording,
        rerun,
        timing,
    })
}

/// Start the loop's thread with the shared snapshot (and the tick timer when `timing`).
fn start_loop(
    lp: HardwareLoop<TimedPort<SerialTransport>>,
    cfg: &HwLoopConfig,
    timing: bool,
) -> Result<Running, RigRunError> {
    let (commands, cmd_rx) = mpsc::channel();
    // 16 s of records at 500 Hz: this thread drains them every few ms.
    let (rec_tx, records) = mpsc::sync_channel(8192);
    let shared = Arc::new(Mutex::new(Shared {
        state: SupervisorState::Disconnected,
        hello_ack: None,
        arm_error: None,
        stats: LinkStats::default(),
        port_error: None,
        ticks: 0,
    }));
    let exact_stats = Arc::new(AtomicBool::new(false));
    let (s2, e2) = (shared.clone(), exact_stats.clone());
    let period = Duration::from_secs_f64(1.0 / cfg.rate_hz);
    let thread = std::thread::Builder::new()
        .name("dtras-hardware-loop".into())
        .spawn(move || {
            let mut timer = timing.then(TickTimer::default);
            let mut n = 0u64;
            // The loop's `run` never fails (a lost port is a fault it reports and retries).
            let _ = lp.run(cmd_rx, rec_tx, |_, l| {
                let now = Instant::now();
                n += 1;
                let exact = e2.load(Ordering::Relaxed);
                if let Some(t) = &mut timer {
                    t.tick(now, period, l.rtt());
                }
                // The statistics sort a window: every tick only while stopping.
                let stats = (exact || n % 25 == 0).then(|| l.link_stats());
                if let Ok(mut s) = s2.try_lock() {
                    if s.state != *l.state() {
                        s.state = l.state().clone();
                    }
                    s.hello_ack = l.hello_ack;
                    if s.arm_error != l.arm_error {
                        s.arm_error.clone_from(&l.arm_error);
                    }
                    if let Some(st) = stats {
                        s.stats = st;
                    }
                    if s.port_error != l.port_error {
                        s.port_error.clone_from(&l.port_error);
                    }
                    s.ticks = n;
                }
            });
            ThreadEnd { timer }
        })
        .map_err(|source| RigRunError::Thread {
            what: "hardware loop",
            source,
        })?;
    Ok(Running {
        commands,
        records,
        shared,
        exact_stats,
        thread: Some(thread),
        n_records: 0,
        n_armed: 0,
        #[cfg(feature = "rerun")]
        rerun: None,
        #[cfg(feature = "rerun")]
        rerun_error: None,
    })
}
