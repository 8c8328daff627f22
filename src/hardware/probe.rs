//! Handshake probe: open a port, send `Hello`, and say what answered (protocol version, duty
//! ceiling, telemetry rate, and the rig's state from its first telemetry) or, in one line, why
//! nothing did — without connecting the hardware loop. It sends only `Hello` (which starts
//! the rig's telemetry and changes nothing else, docs/link-protocol.md), never `Arm` or duties.
//!
//! [`ProbeJob`] runs a probe on its own thread so that the GUI polls the result per frame.
//!
//! Must not: arm, command duties, or keep the port open after the probe.

use super::transport::{Transport, TransportError};
use crate::link::{self, encode_frame, faults, status, FrameDecoder, Message, MAX_FRAME};
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::time::{Duration, Instant};

/// How long a probe waits for the `HelloAck` by default [s]: an Arduino Mega resets when its
/// USB port is opened and its bootloader takes 1–2 s before the firmware answers.
pub const PROBE_TIMEOUT_S: f64 = 3.0;

/// After the `HelloAck`, how long the probe waits for a first telemetry frame [s].
pub const PROBE_TELEMETRY_WAIT_S: f64 = 0.5;

/// What the rig said.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeReport {
    /// The port probed.
    pub port: String,
    /// The rig's protocol version (from `HelloAck`).
    pub version: u8,
    /// The rig's duty ceiling [%].
    pub duty_ceiling_pct: f64,
    /// The rig's telemetry rate [Hz].
    pub telemetry_hz: u16,
    /// The rig's command watchdog [ms]: fixed by protocol v2 (the handshake does not carry it).
    pub watchdog_ms: f64,
    /// Time from the first `Hello` to the answer [s].
    pub answered_after_s: f64,
    /// From the first telemetry frame, if one came within [`PROBE_TELEMETRY_WAIT_S`].
    pub telemetry: Option<ProbeTelemetry>,
}

/// The rig's state in its first telemetry frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProbeTelemetry {
    /// Armed bit (a freshly powered rig is disarmed).
    pub armed: bool,
    /// The fault byte (docs/link-protocol.md).
    pub faults: u8,
    /// Encoder counts (pitch, yaw).
    pub encoders: (i32, i32),
}

impl ProbeTelemetry {
    /// The set fault bits in words ("none" when clear).
    pub fn faults_text(&self) -> String {
        let names = [
            (faults::WATCHDOG, "watchdog tripped"),
            (faults::BAD_FRAME, "bad frame"),
            (faults::ARM_REFUSED, "arm refused"),
            (faults::IMU_TIMEOUT, "IMU timeout"),
        ];
        let set: Vec<&str> = names
            .iter()
            .filter(|(b, _)| self.faults & b != 0)
            .map(|(_, n)| *n)
            .collect();
        if set.is_empty() {
            "none".into()
        } else {
            set.join(", ")
        }
    }
}

impl ProbeReport {
    /// One line for the port list.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "protocol v{}, ceiling {:.2} %, telemetry {} Hz, watchdog {:.0} ms",
            self.version, self.duty_ceiling_pct, self.telemetry_hz, self.watchdog_ms
        );
        match &self.telemetry {
            Some(t) => s.push_str(&format!(
                "; {}, faults: {}",
                if t.armed { "ARMED" } else { "disarmed" },
                t.faults_text()
            )),
            None => s.push_str("; no telemetry yet"),
        }
        s
    }
}

/// Why a probe found no rig.
#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    /// The port could not be opened.
    #[error("cannot open {port}: {source}")]
    Open {
        /// The port.
        port: String,
        /// Why.
        source: TransportError,
    },
    /// Nothing answered the `Hello`s.
    #[error("{port}: no HelloAck within {waited_s:.1} s ({bytes} bytes read, {bad_frames} bad frames): not a DTRAS rig, wrong baud rate, or not powered")]
    NoAnswer {
        /// The port.
        port: String,
        /// How long it waited [s].
        waited_s: f64,
        /// Bytes that arrived anyway.
        bytes: u64,
        /// CRC errors and malformed frames among them.
        bad_frames: u64,
    },
    /// The rig speaks another protocol version.
    #[error("{port}: protocol version mismatch: PC v{pc}, rig v{rig}")]
    VersionMismatch {
        /// The port.
        port: String,
        /// The PC's version.
        pc: u8,
        /// The rig's version.
        rig: u8,
    },
    /// The port failed during the probe.
    #[error("{port}: {source}")]
    Port {
        /// The port.
        port: String,
        /// The error.
        source: TransportError,
    },
}

/// Probe on an open transport (see the module doc), waiting at most `timeout` for the answer.
pub fn probe_transport<T: Transport>(
    port: &mut T,
    timeout: Duration,
) -> Result<ProbeReport, ProbeError> {
    let name = port.name();
    let port_err = |source| ProbeError::Port {
        port: name.clone(),
        source,
    };
    let start = Instant::now();
    let mut dec = FrameDecoder::new();
    let mut seq = 0u8;
    let mut last_hello: Option<Instant> = None;
    let mut bytes = 0u64;
    let mut ack: Option<(u8, u16, u16, f64)> = None;
    let mut ack_at: Option<Instant> = None;
    let mut telemetry = None;
    let mut buf = [0u8; 512];
    let (version, ceiling, hz, after) = loop {
        if let Some(a) = ack {
            if telemetry.is_some()
                || ack_at.is_some_and(|t| t.elapsed().as_secs_f64() >= PROBE_TELEMETRY_WAIT_S)
            {
                break a;
            }
        } else {
            if start.elapsed() >= timeout {
                let st = dec.stats();
                return Err(ProbeError::NoAnswer {
                    port: name,
                    waited_s: timeout.as_secs_f64(),
                    bytes,
                    bad_frames: st.crc_errors + st.malformed,
                });
            }
            if last_hello.is_none_or(|t| t.elapsed().as_secs_f64() >= super::hw_loop::HELLO_RETRY_S)
            {
                // A leading delimiter flushes a half-received frame in the rig's decoder.
                let mut f = [0u8; MAX_FRAME];
                let n = encode_frame(
                    &Message::Hello {
                        version: link::PROTOCOL_VERSION,
                    },
                    seq,
                    &mut f,
                );
                seq = seq.wrapping_add(1);
                let mut out = Vec::with_capacity(n + 1);
                out.push(0);
                out.extend_from_slice(&f[..n]);
                port.write_all(&out).map_err(port_err)?;
                last_hello = Some(Instant::now());
            }
        }
        let n = port
            .read(&mut buf, Duration::from_millis(20))
            .map_err(port_err)?;
        bytes += n as u64;
        dec.feed(&buf[..n], |_, m| match m {
            Message::HelloAck {
                version,
                duty_ceiling,
                telemetry_hz,
            } if ack.is_none() => {
                ack = Some((
                    version,
                    duty_ceiling,
                    telemetry_hz,
                    start.elapsed().as_secs_f64(),
                ));
                ack_at = Some(Instant::now());
            }
            Message::Telemetry(t) if ack.is_some() && telemetry.is_none() => {
                telemetry = Some(ProbeTelemetry {
                    armed: t.status & status::ARMED != 0,
                    faults: t.faults,
                    encoders: (t.enc_pitch, t.enc_yaw),
                });
            }
            _ => {}
        });
    };
    if version != link::PROTOCOL_VERSION {
        return Err(ProbeError::VersionMismatch {
            port: name,
            pc: link::PROTOCOL_VERSION,
            rig: version,
        });
    }
    Ok(ProbeReport {
        port: name,
        version,
        duty_ceiling_pct: link::duty_from_wire(ceiling),
        telemetry_hz: hz,
        watchdog_ms: link::WATCHDOG_S * 1000.0,
        answered_after_s: after,
        telemetry,
    })
}

/// Open `path` at `baud`, probe it, close it.
#[cfg(feature = "hardware")]
pub fn probe_port(path: &str, baud: u32, timeout: Duration) -> Result<ProbeReport, ProbeError> {
    let mut t = super::transport::open_port(path, baud).map_err(|source| ProbeError::Open {
        port: path.into(),
        source,
    })?;
    probe_transport(&mut t, timeout)
}

/// Ports worth probing: what the OS lists, then every emulated rig's published path
/// ([`super::PtyRig`] links under the temporary directory whose terminal still exists; the OS
/// lists no pseudo-terminals).
#[cfg(feature = "hardware")]
pub fn candidate_ports() -> Vec<String> {
    let mut v = super::transport::list_ports();
    if let Ok(dir) = std::fs::read_dir(std::env::temp_dir()) {
        let mut rigs: Vec<String> = dir
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with("dtras-rig-"))
            .map(|e| e.path().join("rig"))
            .filter(|p| std::fs::metadata(p).is_ok())
            .map(|p| p.display().to_string())
            .collect();
        rigs.sort();
        v.extend(rigs);
    }
    v
}

/// A probe running on its own thread; [`ProbeJob::poll`] it once per frame.
#[derive(Debug)]
pub struct ProbeJob {
    /// The port being probed.
    pub port: String,
    rx: Receiver<Result<ProbeReport, String>>,
}

impl ProbeJob {
    /// Start probing `path` at `baud` (returns at once).
    #[cfg(feature = "hardware")]
    pub fn start(path: &str, baud: u32, timeout: Duration) -> Self {
        let (tx, rx) = mpsc::channel();
        let p = path.to_string();
        let spawned = std::thread::Builder::new()
            .name("dtras-probe".into())
            .spawn(move || {
                let _ = tx.send(probe_port(&p, baud, timeout).map_err(|e| e.to_string()));
            });
        let job = Self {
            port: path.into(),
            rx,
        };
        if let Err(e) = spawned {
            // The receiver reports the closed channel as this failure.
            let (tx, rx) = mpsc::channel();
            let _ = tx.send(Err(format!("{path}: cannot start the probe thread: {e}")));
            return Self { rx, ..job };
        }
        job
    }

    /// The result once it has come (`None` while probing).
    pub fn poll(&self) -> Option<Result<ProbeReport, String>> {
        match self.rx.try_recv() {
            Ok(r) => Some(r),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => Some(Err(format!(
                "{}: the probe thread ended without a result",
                self.port
            ))),
        }
    }
}
