//! An emulated UM7 plugged in on a pseudo-terminal: the [`Um7Emulator`] run in real time on
//! its own thread, as [`super::PtyRig`] publishes the rig emulator. A client opens
//! [`Um7Pty::path`] at any baud (a pty ignores it) exactly as a UM7 on a USB–RS-232 adapter.
//! [`Um7Pty::set_silent`] cuts the sensor's output (a UM7 without power) without closing the
//! port; [`Um7Pty::view`] shows what it is doing (rates, trim, counters).
//!
//! Must not: decode or judge what the client does with the packets (the loop's side does).

use super::transport::{pty_pair, Transport, TransportError};
use crate::um7::emulator::{Um7Emulator, Um7EmulatorConfig, Um7EmulatorStats};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What the emulated UM7 is doing, as of its last pass.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Um7View {
    /// Counters.
    pub stats: Um7EmulatorStats,
    /// All-processed broadcast rate now [Hz].
    pub all_processed_rate_hz: u8,
    /// Gyro trim of the last ZERO_GYROS [°/s, rig axes].
    pub gyro_trim_dps: [f64; 3],
    /// The emulator's clock [s since it started].
    pub time_s: f64,
}

/// The emulated UM7 on a pseudo-terminal (see module doc).
pub struct Um7Pty {
    path: String,
    stop: Arc<AtomicBool>,
    silent: Arc<AtomicBool>,
    view: Arc<Mutex<Um7View>>,
    thread: Option<JoinHandle<Result<Um7EmulatorStats, TransportError>>>,
}

/// How long one pass waits for bytes from the client: a UM7 broadcasts at most 255 Hz.
const POLL: Duration = Duration::from_millis(1);

impl Um7Pty {
    /// Power up an emulated UM7 on a new pseudo-terminal.
    pub fn new(cfg: Um7EmulatorConfig) -> Result<Self, TransportError> {
        let (mut master, keep_open, path) = pty_pair()?;
        let stop = Arc::new(AtomicBool::new(false));
        let silent = Arc::new(AtomicBool::new(false));
        let view = Arc::new(Mutex::new(Um7View::default()));
        let (s2, q2, v2) = (stop.clone(), silent.clone(), view.clone());
        let thread = std::thread::Builder::new()
            .name("dtras-um7-emulator".into())
            .spawn(move || {
                // Our slave descriptor stays open: without one, the master reads a hang-up
                // until the client has opened the path.
                let _keep_open = keep_open;
                let mut emu = Um7Emulator::new(cfg);
                let start = Instant::now();
                let mut buf = [0u8; 512];
                while !s2.load(Ordering::Relaxed) {
                    let n = master.read(&mut buf, POLL)?;
                    let now = start.elapsed().as_secs_f64();
                    emu.set_silent(q2.load(Ordering::Relaxed));
                    if n > 0 {
                        emu.receive(now, &buf[..n]);
                    }
                    emu.advance(now);
                    let out = emu.take_output();
                    if !out.is_empty() {
                        match master.write_all(&out) {
                            Ok(()) => {}
                            // Nobody reads the other end: a UART just sends; the bytes are lost.
                            Err(TransportError::Io { source, .. })
                                if matches!(
                                    source.kind(),
                                    std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                                ) => {}
                            Err(e) => return Err(e),
                        }
                    }
                    if let Ok(mut v) = v2.try_lock() {
                        *v = Um7View {
                            stats: emu.stats(),
                            all_processed_rate_hz: emu.all_processed_rate_hz(),
                            gyro_trim_dps: emu.gyro_trim_dps(),
                            time_s: now,
                        };
                    }
                }
                Ok(emu.stats())
            })
            .map_err(|e| TransportError::Io {
                port: path.clone(),
                source: e,
            })?;
        Ok(Self {
            path,
            stop,
            silent,
            view,
            thread: Some(thread),
        })
    }

    /// The pseudo-terminal a client opens.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Cut (true) or restore (false) the sensor's output; the port stays open.
    pub fn set_silent(&self, silent: bool) {
        self.silent.store(silent, Ordering::Relaxed);
    }

    /// What it is doing, as of its last pass.
    pub fn view(&self) -> Um7View {
        self.view.lock().map(|v| *v).unwrap_or_default()
    }

    /// Stop the emulator; what its thread returned.
    pub fn stop(mut self) -> Result<Um7EmulatorStats, TransportError> {
        self.shutdown()
            .unwrap_or_else(|| Err(TransportError::Disconnected("already stopped".into())))
    }

    fn shutdown(&mut self) -> Option<Result<Um7EmulatorStats, TransportError>> {
        self.stop.store(true, Ordering::Relaxed);
        let t = self.thread.take()?;
        Some(t.join().unwrap_or_else(|_| {
            Err(TransportError::Disconnected(
                "the UM7 emulator thread panicked".into(),
            ))
        }))
    }
}

impl Drop for Um7Pty {
    fn drop(&mut self) {
        self.shutdown();
    }
}
