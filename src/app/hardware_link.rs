//! The app's side of the real rig: a [`HardwareLoop`] on its own thread on a serial port (or
//! on an in-process rig emulator behind a pseudo-terminal, for trying the hardware path without
//! a rig), with channels both ways and a shared snapshot of link statistics.
//!
//! Must not: block the GUI (every call here returns at once).

use crate::hardware::supervisor::SupervisorState;
use crate::hardware::{
    EmulatorConfig, HardwareLoop, HwCommand, HwLoopConfig, RigEmulator, Transport,
};
use crate::link::LinkStats;
use crate::scenario::Scenario;
use crate::sim::LoopRecord;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

/// The port choice meaning "start an emulated rig on a pseudo-terminal".
pub const EMULATED_PORT: &str = "emulated rig (pseudo-terminal)";

/// What the GUI shows about the link.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinkSnapshot {
    /// Supervisor state.
    pub state: Option<SupervisorState>,
    /// Telemetry-direction counters.
    pub stats: LinkStats,
    /// Telemetry frames per second over the last second.
    pub rx_rate_hz: f64,
    /// Last port error, if any.
    pub port_error: Option<String>,
    /// MCU handshake (version, ceiling [0.01 %], telemetry rate [Hz]).
    pub hello_ack: Option<(u8, u16, u16)>,
    /// Whether the loop thread is still running.
    pub running: bool,
}

/// A connected rig.
pub struct HardwareLink {
    /// Port name shown in the UI.
    pub port: String,
    commands: Sender<HwCommand>,
    records: Receiver<LoopRecord>,
    snapshot: Arc<Mutex<LinkSnapshot>>,
    thread: Option<JoinHandle<()>>,
    emulator_stop: Option<Arc<AtomicBool>>,
    emulator_thread: Option<JoinHandle<()>>,
}

fn spawn_loop<T: Transport + 'static>(
    port: T,
    scenario: &Scenario,
) -> anyhow::Result<(
    Sender<HwCommand>,
    Receiver<LoopRecord>,
    Arc<Mutex<LinkSnapshot>>,
    JoinHandle<()>,
)> {
    let lp = HardwareLoop::new(port, scenario, HwLoopConfig::default())?;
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
            let s3 = s2.clone();
            let res = lp.run(cmd_rx, rec_tx, move |_, lp| {
                // try_lock: the loop never waits for the GUI.
                if let Ok(mut s) = s3.try_lock() {
                    let st = lp.link_stats();
                    let el = window_start.elapsed().as_secs_f64();
                    if el >= 1.0 {
                        s.rx_rate_hz = (st.frames_ok - frames_at_start) as f64 / el;
                        frames_at_start = st.frames_ok;
                        window_start = Instant::now();
                    }
                    s.stats = st;
                    s.state = Some(lp.state().clone());
                    s.port_error.clone_from(&lp.port_error);
                    s.hello_ack = lp.hello_ack;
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
        if port == EMULATED_PORT {
            let (master, slave, path) = crate::hardware::transport::pty_pair()?;
            let stop = Arc::new(AtomicBool::new(false));
            let s2 = stop.clone();
            let emu = RigEmulator::new(
                scenario,
                EmulatorConfig {
                    seed: scenario.file.seed,
                    ..Default::default()
                },
            );
            let et = std::thread::Builder::new()
                .name("dtras-rig-emulator".into())
                .spawn(move || {
                    let _ = emu.run(master, &s2);
                })?;
            let (commands, records, snapshot, thread) = spawn_loop(slave, scenario)?;
            return Ok(Self {
                port: format!("{path} (emulated)"),
                commands,
                records,
                snapshot,
                thread: Some(thread),
                emulator_stop: Some(stop),
                emulator_thread: Some(et),
            });
        }
        let t = crate::hardware::transport::open_port(port, baud)?;
        let (commands, records, snapshot, thread) = spawn_loop(t, scenario)?;
        Ok(Self {
            port: port.to_string(),
            commands,
            records,
            snapshot,
            thread: Some(thread),
            emulator_stop: None,
            emulator_thread: None,
        })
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
        if let Some(s) = &self.emulator_stop {
            s.store(true, Ordering::Relaxed);
        }
        if let Some(t) = self.emulator_thread.take() {
            let _ = t.join();
        }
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
}
