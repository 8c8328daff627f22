//! The app's side of the real rig: a [`HardwareLoop`] on its own thread on a serial port (or
//! on an in-process rig emulator behind a pseudo-terminal, for trying the hardware path without
//! a rig), with channels both ways and a shared snapshot of link statistics. The emulated rig
//! can be unplugged and plugged back in to try the loop's fault and reconnection path.
//!
//! Must not: block the GUI (every call here returns at once, except unplugging or plugging in
//! the emulated rig, which joins or starts its thread).
//!
//! The IMU can come from a UM7 on its own port ([`ImuSourceChoice`]), a real one or an emulated
//! one on a second pseudo-terminal ([`EMULATED_UM7_PORT`]).

use crate::hardware::supervisor::SupervisorState;
use crate::hardware::{
    EmulatorConfig, HardwareLoop, HwCommand, HwLoopConfig, ImuSourceChoice, PtyRig, Transport,
    Um7Pty, Um7Status,
};
use crate::link::LinkStats;
use crate::scenario::Scenario;
use crate::sim::LoopRecord;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The port choice meaning "start an emulated rig on a pseudo-terminal".
pub const EMULATED_PORT: &str = "emulated rig (pseudo-terminal)";

/// The UM7 port choice meaning "start an emulated UM7 on a pseudo-terminal".
pub const EMULATED_UM7_PORT: &str = "emulated UM7 (pseudo-terminal)";

/// The emulated UM7's gyro bias [°/s], so that "Zero gyros" visibly removes something.
pub const EMULATED_UM7_GYRO_BIAS_DPS: [f64; 3] = [0.8, -0.5, 0.3];

/// How often the loop thread refreshes the link statistics of the snapshot (the round-trip
/// percentiles sort a window; the state is refreshed every tick).
const STATS_REFRESH: Duration = Duration::from_millis(50);

/// What the GUI shows about the link.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinkSnapshot {
    /// Supervisor state.
    pub state: Option<SupervisorState>,
    /// Telemetry-direction counters and the round-trip latency.
    pub stats: LinkStats,
    /// Telemetry frames per second over the last second.
    pub rx_rate_hz: f64,
    /// The error that lost the port, while it is lost.
    pub port_error: Option<String>,
    /// Whether the port is lost (the loop is reopening it).
    pub port_lost: bool,
    /// Why the last reopen attempt failed, while the port is lost.
    pub reopen_error: Option<String>,
    /// Times the port was lost and reopened.
    pub reconnects: u64,
    /// What lost the port the last time, once it is back.
    pub last_disconnect: Option<String>,
    /// MCU handshake (version, ceiling [0.01 %], telemetry rate [Hz]).
    pub hello_ack: Option<(u8, u16, u16)>,
    /// Whether the loop thread is still running.
    pub running: bool,
    /// The scenario as the hardware loop runs it (its accepted settings), with its revision.
    pub scenario: Option<(u64, Arc<Scenario>)>,
    /// Why the hardware loop refused the last setting (nothing changed then).
    pub setting_error: Option<String>,
    /// The UM7 on its own port, when the IMU comes from there.
    pub um7: Option<Um7Status>,
}

/// A connected rig.
pub struct HardwareLink {
    /// Port name shown in the UI.
    pub port: String,
    commands: Sender<HwCommand>,
    records: Receiver<LoopRecord>,
    snapshot: Arc<Mutex<LinkSnapshot>>,
    thread: Option<JoinHandle<()>>,
    /// The emulated rig, when the port is [`EMULATED_PORT`].
    rig: Option<PtyRig>,
    /// The UM7's port shown in the UI, when the IMU comes from a UM7 on its own port.
    pub um7_port: Option<String>,
    /// The UM7 port's baud rate, when the IMU comes from a UM7 on its own port.
    pub um7_baud_bd: Option<u32>,
    /// The emulated UM7, when its port is [`EMULATED_UM7_PORT`]. After the loop in drop order.
    um7_emulator: Option<Um7Pty>,
}

/// A running loop: commands in, records out, the shared snapshot, its thread.
type LoopParts = (
    Sender<HwCommand>,
    Receiver<LoopRecord>,
    Arc<Mutex<LinkSnapshot>>,
    JoinHandle<()>,
);

fn spawn_loop<T: Transport + 'static>(
    port: T,
    scenario: &Scenario,
    um7: Option<Box<dyn Transport>>,
) -> anyhow::Result<LoopParts> {
    let mut lp = HardwareLoop::new(port, scenario, HwLoopConfig::default())?;
    if let Some(u) = um7 {
        lp.use_um7(u);
    }
    let (cmd_tx, cmd_rx) = mpsc::channel();
    let (rec_tx, rec_rx) = mpsc::sync_channel(8192);
    let snap = Arc::new(Mutex::new(LinkSnapshot {
        running: true,
        ..Default::default()
    }));
    let s2 = snap.clone();
    let thread = std::thread::Builder::new()
        .name("dtras-hardware-loop".into())
        .spawn(move || {
            let mut window_start = Instant::now();
            let mut frames_at_start = 0u64;
            let mut stats_at: Option<Instant> = None;
            let s3 = s2.clone();
            let res = lp.run(cmd_rx, rec_tx, move |_, lp| {
                // try_lock: the loop never waits for the GUI.
                if let Ok(mut s) = s3.try_lock() {
                    if stats_at.is_none_or(|t| t.elapsed() >= STATS_REFRESH) {
                        stats_at = Some(Instant::now());
                        s.stats = lp.link_stats();
                        s.um7 = lp.um7_status();
                    }
                    let el = window_start.elapsed().as_secs_f64();
                    if el >= 1.0 {
                        let ok = lp.link_stats().frames_ok;
                        s.rx_rate_hz = (ok - frames_at_start) as f64 / el;
                        frames_at_start = ok;
                        window_start = Instant::now();
                    }
                    if s.state.as_ref() != Some(lp.state()) {
                        s.state = Some(lp.state().clone());
                    }
                    s.port_lost = lp.port_lost();
                    s.reconnects = lp.reconnects();
                    if s.port_error != lp.port_error {
                        s.port_error.clone_from(&lp.port_error);
                    }
                    if s.reopen_error != lp.reopen_error {
                        s.reopen_error.clone_from(&lp.reopen_error);
                    }
                    if s.last_disconnect != lp.last_disconnect {
                        s.last_disconnect.clone_from(&lp.last_disconnect);
                    }
                    s.hello_ack = lp.hello_ack;
                    let rev = lp.scenario_revision();
                    if s.scenario.as_ref().is_none_or(|(r, _)| *r != rev) {
                        s.scenario = Some((rev, Arc::new(lp.scenario().clone())));
                    }
                    if s.setting_error != lp.setting_error {
                        s.setting_error.clone_from(&lp.setting_error);
                    }
                }
            });
            if let Ok(mut s) = s2.lock() {
                s.running = false;
                if let Err(e) = res {
                    s.port_error = Some(e.to_string());
                }
            }
        })?;
    Ok((cmd_tx, rec_rx, snap, thread))
}

impl HardwareLink {
    /// Connect to `port` at `baud` (or start an emulated rig for [`EMULATED_PORT`]) and run the
    /// scenario's estimator and controller on it. Starts disarmed.
    pub fn connect(port: &str, baud: u32, scenario: &Scenario) -> anyhow::Result<Self> {
        Self::connect_with_imu(port, baud, scenario, &ImuSourceChoice::RigLink)
    }

    /// [`HardwareLink::connect`] with the IMU from `imu` (a UM7 port path, or
    /// [`EMULATED_UM7_PORT`] for an emulated UM7 on a pseudo-terminal).
    pub fn connect_with_imu(
        port: &str,
        baud: u32,
        scenario: &Scenario,
        imu: &ImuSourceChoice,
    ) -> anyhow::Result<Self> {
        let (um7_emulator, imu) = match imu {
            ImuSourceChoice::Um7Port { path, baud_bd } if path == EMULATED_UM7_PORT => {
                let emu = Um7Pty::new(crate::um7::Um7EmulatorConfig {
                    gyro_bias_dps: EMULATED_UM7_GYRO_BIAS_DPS,
                    seed: scenario.file.seed,
                    ..Default::default()
                })?;
                let choice = ImuSourceChoice::Um7Port {
                    path: emu.path().to_string(),
                    baud_bd: *baud_bd,
                };
                (Some(emu), choice)
            }
            other => (None, other.clone()),
        };
        let um7_port = imu.open()?;
        let (rig, path) = if port == EMULATED_PORT {
            let rig = PtyRig::new(
                scenario,
                EmulatorConfig {
                    seed: scenario.file.seed,
                    ..Default::default()
                },
            )?;
            let path = rig.path().display().to_string();
            (Some(rig), path)
        } else {
            (None, port.to_string())
        };
        // The emulated rig too is opened by path, so that the loop reopens it as a real port.
        let t = crate::hardware::transport::open_port(&path, baud)?;
        let (commands, records, snapshot, thread) = spawn_loop(t, scenario, um7_port)?;
        let (um7_port, um7_baud_bd) = match &imu {
            ImuSourceChoice::RigLink => (None, None),
            ImuSourceChoice::Um7Port { path, baud_bd } => (
                Some(if um7_emulator.is_some() {
                    format!("{path} (emulated)")
                } else {
                    path.clone()
                }),
                Some(*baud_bd),
            ),
        };
        Ok(Self {
            port: if rig.is_some() {
                format!("{path} (emulated)")
            } else {
                path
            },
            commands,
            records,
            snapshot,
            thread: Some(thread),
            rig,
            um7_port,
            um7_baud_bd,
            um7_emulator,
        })
    }

    /// Whether the port is the emulated rig.
    pub fn is_emulated(&self) -> bool {
        self.rig.is_some()
    }

    /// Whether the emulated rig is plugged in (`false` for a real port).
    pub fn emulator_plugged(&self) -> bool {
        self.rig.as_ref().is_some_and(PtyRig::plugged)
    }

    /// Emulated rig only: pull its cable (the loop sees the port vanish). False for a real port.
    pub fn unplug_emulator(&mut self) -> bool {
        self.rig.as_mut().is_some_and(|r| r.unplug().is_some())
    }

    /// Emulated rig only: plug a freshly powered-up rig in at the same path (the loop reopens
    /// it within its reconnect interval). An error for a real port.
    pub fn plug_emulator(&mut self) -> anyhow::Result<()> {
        let Some(rig) = self.rig.as_mut() else {
            anyhow::bail!("{} is not the emulated rig", self.port);
        };
        rig.plug()?;
        Ok(())
    }

    /// Send a command to the loop (applied before its next tick).
    pub fn send(&self, c: HwCommand) {
        let _ = self.commands.send(c);
    }

    /// Emergency stop: zero duties and disarm within one loop tick.
    pub fn emergency_stop(&self) {
        self.send(HwCommand::EmergencyStop);
    }

    /// Take every record that has arrived.
    pub fn drain(&self, mut sink: impl FnMut(LoopRecord)) {
        while let Ok(r) = self.records.try_recv() {
            sink(r);
        }
    }

    /// The latest link statistics.
    pub fn snapshot(&self) -> LinkSnapshot {
        self.snapshot.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Whether the motors are armed (as of the last tick).
    pub fn armed(&self) -> bool {
        matches!(self.snapshot().state, Some(SupervisorState::Armed))
    }

    /// Stop the loop (it disarms and zeroes the motors first) and the emulator, if any.
    pub fn disconnect(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        let _ = self.commands.send(HwCommand::Stop);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        // After the loop, so that its last frames (zero, disarm) reach the rig.
        if let Some(r) = self.rig.as_mut() {
            r.unplug();
        }
        self.um7_emulator = None;
    }
}

impl Drop for HardwareLink {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Ports to offer: the emulated rig first, then what the OS lists.
pub fn available_ports() -> Vec<String> {
    let mut v = vec![EMULATED_PORT.to_string()];
    v.extend(crate::hardware::transport::list_ports());
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_emulated_rig_connects_streams_telemetry_and_honours_the_emergency_stop() {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("assets/scenarios/default.toml");
        let sc = Scenario::load(&path).expect("default scenario");
        let link = HardwareLink::connect(EMULATED_PORT, 500_000, &sc).expect("connect");
        assert!(link.port.contains("emulated"));
        std::thread::sleep(Duration::from_millis(600));
        let mut n = 0;
        link.drain(|_| n += 1);
        let snap = link.snapshot();
        assert!(n > 100, "{n} records in 0.6 s");
        assert!(snap.stats.frames_ok > 100, "{snap:?}");
        assert!(snap.hello_ack.is_some(), "handshake answered");
        assert_eq!(
            snap.state,
            Some(SupervisorState::Disarmed),
            "starts disarmed"
        );
        link.emergency_stop();
        std::thread::sleep(Duration::from_millis(100));
        assert!(matches!(
            link.snapshot().state,
            Some(SupervisorState::Fault(_))
        ));
        assert!(!link.armed());
        link.disconnect();
    }

    /// Poll `link`'s snapshot every 10 ms for up to `limit` until `cond` holds.
    fn wait_for(
        link: &HardwareLink,
        limit: Duration,
        cond: impl Fn(&LinkSnapshot) -> bool,
    ) -> bool {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if cond(&link.snapshot()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    #[test]
    fn unplugging_the_emulated_rig_shows_the_fault_and_plugging_it_in_reconnects_disarmed() {
        use crate::hardware::supervisor::FaultReason;
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("assets/scenarios/default.toml");
        let sc = Scenario::load(&path).expect("default scenario");
        let mut link = HardwareLink::connect(EMULATED_PORT, 500_000, &sc).expect("connect");
        assert!(link.is_emulated() && link.emulator_plugged());
        assert!(wait_for(&link, Duration::from_secs(3), |s| s.state
            == Some(SupervisorState::Disarmed)
            && s.stats.rtt.window > 20));
        let rtt = link.snapshot().stats.rtt;
        // The emulated rig answers within a few telemetry periods (2 ms each).
        assert!(rtt.min_us > 0 && rtt.min_us < 20_000, "{rtt:?}");
        assert!(link.unplug_emulator());
        assert!(!link.emulator_plugged());
        assert!(
            wait_for(&link, Duration::from_secs(2), |s| s.port_lost
                && matches!(
                    s.state,
                    Some(SupervisorState::Fault(FaultReason::Disconnected(_)))
                )),
            "{:?}",
            link.snapshot()
        );
        // While unplugged the reopen attempts fail (the path went with the device).
        assert!(
            wait_for(&link, Duration::from_secs(2), |s| s.reopen_error.is_some()),
            "{:?}",
            link.snapshot()
        );
        assert!(link.snapshot().running, "the loop keeps running");
        link.plug_emulator().expect("plug");
        assert!(
            wait_for(&link, Duration::from_secs(3), |s| s.reconnects == 1
                && !s.port_lost
                && s.state == Some(SupervisorState::Disarmed)),
            "{:?}",
            link.snapshot()
        );
        let s = link.snapshot();
        assert!(
            s.last_disconnect.is_some() && s.port_error.is_none(),
            "{s:?}"
        );
        assert!(!link.armed());
        link.disconnect();
    }
}
