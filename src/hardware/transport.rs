//! Byte pipes: `write` sends all bytes or fails, `read` returns what arrived within a
//! timeout (maybe nothing). No protocol or safety state here.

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
    /// Read what arrives within `timeout` into `buf`; 0 means nothing arrived.
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError>;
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

    /// A serial port (real, USB adapter, or pseudo-terminal).
    pub struct SerialTransport {
        port: Box<dyn serialport::SerialPort>,
        name: String,
    }

    /// Serial ports the OS lists (pseudo-terminals are not listed).
    pub fn list_ports() -> Vec<String> {
        serialport::available_ports()
            .map(|v| v.into_iter().map(|p| p.port_name).collect())
            .unwrap_or_default()
    }

    /// Open a port at a baud rate.
    pub fn open_port(path: &str, baud: u32) -> Result<SerialTransport, TransportError> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(5))
            .open()
            .map_err(|e| TransportError::Io {
                port: path.into(),
                source: std::io::Error::other(e.to_string()),
            })?;
        Ok(SerialTransport {
            port,
            name: path.into(),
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
            port: Box::new(master),
            name: format!("{path} (master)"),
        };
        let s = SerialTransport {
            port: Box::new(slave),
            name: path.clone(),
        };
        Ok((m, s, path))
    }

    impl Transport for SerialTransport {
        fn name(&self) -> String {
            self.name.clone()
        }
        fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
            self.port.write_all(bytes).map_err(|e| match e.kind() {
                ErrorKind::BrokenPipe | ErrorKind::NotConnected | ErrorKind::UnexpectedEof => {
                    TransportError::Disconnected(self.name.clone())
                }
                _ => TransportError::Io {
                    port: self.name.clone(),
                    source: e,
                },
            })
        }
        fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, TransportError> {
            let _ = self
                .port
                .set_timeout(timeout.max(Duration::from_micros(100)));
            match self.port.read(buf) {
                Ok(0) => Err(TransportError::Disconnected(self.name.clone())),
                Ok(n) => Ok(n),
                Err(e)
                    if e.kind() == ErrorKind::TimedOut
                        || e.kind() == ErrorKind::WouldBlock
                        || e.kind() == ErrorKind::Interrupted =>
                {
                    Ok(0)
                }
                Err(e) if e.kind() == ErrorKind::BrokenPipe => {
                    Err(TransportError::Disconnected(self.name.clone()))
                }
                Err(e) => Err(TransportError::Io {
                    port: self.name.clone(),
                    source: e,
                }),
            }
        }
    }
}
