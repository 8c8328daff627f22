//! Byte pipes: `write` sends all bytes or fails, `read` returns what arrived within a
//! timeout (maybe nothing), `reopen` opens the same port again after it was lost (a replugged
//! cable). No protocol or safety state here.

use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::Duration;

/// Transport errors.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The other end went away (cable unplugged, port closed).
    #[error("disconnected: {0}")]
    Disconnected(String),
    /// Any other I/O error.
    #[error("i/o error on {port}: {source}")]
    Io {
        /// Port name.
        port: String,
        /// Cause.
        source: std::io::Error,
    },
}

/// A byte pipe to the rig.
pub trait Transport: Send {
    /// Port name (for the UI and errors).
    fn name(&self) -> String;
    /// Send all of `bytes`.
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError>;
    /// Read what arrives within `timeout` into `buf`; 0 means nothing arrived. A zero
    /// `timeout` never waits.
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError>;
    /// Open the same port again after an error (unplugged and plugged back in); an error
    /// while it is still absent. Transports that cannot be reopened keep this default.
    fn reopen(&mut self) -> Result<(), TransportError> {
        Err(TransportError::Disconnected(format!(
            "{} cannot be reopened",
            self.name()
        )))
    }
}

/// One end of an in-memory pipe pair (tests, in-process emulator).
pub struct MemoryTransport {
    tx: Sender<Vec<u8>>,
    rx: Receiver<Vec<u8>>,
    pending: Vec<u8>,
    name: String,
}

impl MemoryTransport {
    /// Two connected ends.
    pub fn pair() -> (Self, Self) {
        let (a_tx, b_rx) = mpsc::channel();
        let (b_tx, a_rx) = mpsc::channel();
        (
            Self {
                tx: a_tx,
                rx: a_rx,
                pending: Vec::new(),
                name: "memory:a".into(),
            },
            Self {
                tx: b_tx,
                rx: b_rx,
                pending: Vec::new(),
                name: "memory:b".into(),
            },
        )
    }
}

impl Transport for MemoryTransport {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.tx
            .send(bytes.to_vec())
            .map_err(|_| TransportError::Disconnected(self.name.clone()))
    }
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
        if self.pending.is_empty() {
            match self.rx.recv_timeout(timeout) {
                Ok(v) => self.pending = v,
                Err(RecvTimeoutError::Timeout) => return Ok(0),
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(TransportError::Disconnected(self.name.clone()))
                }
            }
        }
        while let Ok(more) = self.rx.try_recv() {
            self.pending.extend(more);
        }
        let n = buf.len().min(self.pending.len());
        buf[..n].copy_from_slice(&self.pending[..n]);
        self.pending.drain(..n);
        Ok(n)
    }
}

#[cfg(feature = "hardware")]
pub use serial::{list_ports, open_port, pty_pair, SerialTransport};

#[cfg(feature = "hardware")]
mod serial {
    use super::{Transport, TransportError};
    use std::io::{ErrorKind, Read, Write};
    use std::time::Duration;

    /// How long a write may wait for room in the output buffer.
    const WRITE_TIMEOUT: Duration = Duration::from_millis(5);

    /// A serial port (real, USB adapter, or pseudo-terminal).
    pub struct SerialTransport {
        /// `None` after the port was lost: the descriptor is closed at once, so that a device
        /// plugged back in gets its old name again (Linux gives a new name while the old one is
        /// still open).
        port: Option<Box<dyn serialport::SerialPort>>,
        name: String,
        /// Path and baud rate to reopen; `None` for a pty end made by [`pty_pair`].
        reopen: Option<(String, u32)>,
    }

    /// Serial ports the OS lists (pseudo-terminals are not listed).
    pub fn list_ports() -> Vec<String> {
        serialport::available_ports()
            .map(|v| v.into_iter().map(|p| p.port_name).collect())
            .unwrap_or_default()
    }

    fn open_raw(path: &str, baud: u32) -> Result<Box<dyn serialport::SerialPort>, TransportError> {
        serialport::new(path, baud)
            .timeout(WRITE_TIMEOUT)
            .open()
            .map_err(|e| TransportError::Io {
                port: path.into(),
                source: std::io::Error::other(e.to_string()),
            })
    }

    /// Open a port at a baud rate (it can be reopened by the same path after it is lost).
    pub fn open_port(path: &str, baud: u32) -> Result<SerialTransport, TransportError> {
        Ok(SerialTransport {
            port: Some(open_raw(path, baud)?),
            name: path.into(),
            reopen: Some((path.into(), baud)),
        })
    }

    /// A connected pseudo-terminal pair: (master end, slave end, slave device path).
    #[cfg(unix)]
    pub fn pty_pair() -> Result<(SerialTransport, SerialTransport, String), TransportError> {
        let (master, slave) = serialport::TTYPort::pair().map_err(|e| TransportError::Io {
            port: "pty".into(),
            source: std::io::Error::other(e.to_string()),
        })?;
        let path = serialport::SerialPort::name(&slave).unwrap_or_else(|| "pty".into());
        let m = SerialTransport {
            port: Some(Box::new(master)),
            name: format!("{path} (master)"),
            reopen: None,
        };
        let s = SerialTransport {
            port: Some(Box::new(slave)),
            name: path.clone(),
            reopen: None,
        };
        Ok((m, s, path))
    }

    impl SerialTransport {
        /// Close the descriptor and report the port as lost.
        fn lost(&mut self, why: &std::io::Error) -> TransportError {
            self.port = None;
            TransportError::Disconnected(format!("{}: {why}", self.name))
        }
    }

    impl Transport for SerialTransport {
        fn name(&self) -> String {
            self.name.clone()
        }
        fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
            let Some(port) = self.port.as_mut() else {
                return Err(TransportError::Disconnected(format!(
                    "{}: closed",
                    self.name
                )));
            };
            // Reads set their own timeout on the same descriptor.
            let _ = port.set_timeout(WRITE_TIMEOUT);
            match port.write_all(bytes) {
                Ok(()) => Ok(()),
                // A full output buffer: the other end is not reading, the port is still there.
                Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::WouldBlock => {
                    Err(TransportError::Io {
                        port: self.name.clone(),
                        source: e,
                    })
                }
                Err(e) => Err(self.lost(&e)),
            }
        }
        fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
            let Some(port) = self.port.as_mut() else {
                return Err(TransportError::Disconnected(format!(
                    "{}: closed",
                    self.name
                )));
            };
            // A zero timeout polls without sleeping: the control loop reads every tick and a
            // sleep, however short, is where a busy virtual machine wakes the thread late.
            let _ = port.set_timeout(timeout);
            match port.read(buf) {
                // End of file: the other end closed.
                Ok(0) => Err(self.lost(&std::io::Error::from(ErrorKind::UnexpectedEof))),
                Ok(n) => Ok(n),
                Err(e)
                    if e.kind() == ErrorKind::TimedOut
                        || e.kind() == ErrorKind::WouldBlock
                        || e.kind() == ErrorKind::Interrupted =>
                {
                    Ok(0)
                }
                // Hang-up (pty master closed, USB adapter unplugged: BrokenPipe from poll) or
                // EIO and the like from read: the device is gone.
                Err(e) => Err(self.lost(&e)),
            }
        }
        fn reopen(&mut self) -> Result<(), TransportError> {
            let Some((path, baud)) = self.reopen.clone() else {
                return Err(TransportError::Disconnected(format!(
                    "{} cannot be reopened (no path)",
                    self.name
                )));
            };
            self.port = None;
            self.port = Some(open_raw(&path, baud)?);
            Ok(())
        }
    }
}
