//! An emulated rig plugged in at a stable path: the [`RigEmulator`] on a pseudo-terminal whose
//! slave device is published as a symbolic link (as udev's `/dev/serial/by-id/…` links name a
//! real adapter), with [`PtyRig::unplug`] and [`PtyRig::plug`]. A pseudo-terminal gets a new
//! name every time; the link does not, so a client that reopens the same path (what
//! [`crate::hardware::HardwareLoop`] does after losing its port) finds the rig again.
//!
//! Unplugging closes the emulator's end, which the client sees as a hang-up, and removes the
//! link first, so that the client can never reopen a freed terminal number another program may
//! get next. Plugging in starts a fresh emulator (a power-up: disarmed, plant at rest).

use super::emulator::{EmulatorConfig, EmulatorStats, RigEmulator};
use super::transport::{pty_pair, TransportError};
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// What a stopped emulator thread returns.
pub type EmulatorResult = Result<EmulatorStats, TransportError>;

struct Running {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<EmulatorResult>,
    device: String,
}

/// The emulated rig behind a stable path (see module doc).
pub struct PtyRig {
    dir: PathBuf,
    link: PathBuf,
    scenario: Scenario,
    cfg: EmulatorConfig,
    running: Option<Running>,
}

fn io_err(port: &Path, e: std::io::Error) -> TransportError {
    TransportError::Io {
        port: port.display().to_string(),
        source: e,
    }
}

/// Remove `link` if it still points at `device` (a newer plug owns it otherwise).
fn unpublish(link: &Path, device: &str) {
    if std::fs::read_link(link).is_ok_and(|p| p == Path::new(device)) {
        let _ = std::fs::remove_file(link);
    }
}

impl PtyRig {
    /// A rig on `scenario`'s plant, plugged in at a new path under the temporary directory.
    pub fn new(scenario: &Scenario, cfg: EmulatorConfig) -> Result<Self, TransportError> {
        static NEXT: AtomicU32 = AtomicU32::new(0);
        let dir = std::env::temp_dir().join(format!(
            "dtras-rig-{}-{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        // A directory of an earlier process that had this pid (and crashed) is stale.
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir(&dir).map_err(|e| io_err(&dir, e))?;
        let mut rig = Self {
            link: dir.join("rig"),
            dir,
            scenario: scenario.clone(),
            cfg,
            running: None,
        };
        rig.plug()?;
        Ok(rig)
    }

    /// The stable path a client opens.
    pub fn path(&self) -> &Path {
        &self.link
    }

    /// Settings of the emulator the next [`PtyRig::plug`] starts (the running one keeps its own).
    pub fn config_mut(&mut self) -> &mut EmulatorConfig {
        &mut self.cfg
    }

    /// The pseudo-terminal the path points at now, while plugged in.
    pub fn device(&self) -> Option<&str> {
        self.running.as_ref().map(|r| r.device.as_str())
    }

    /// Whether an emulator is running (an injected `disconnect_after_s` ends it by itself).
    pub fn plugged(&self) -> bool {
        self.running
            .as_ref()
            .is_some_and(|r| !r.thread.is_finished())
    }

    /// Pull the cable: remove the path, stop the emulator, close its end. Returns what the
    /// emulator thread returned, `None` if it was not plugged in.
    pub fn unplug(&mut self) -> Option<EmulatorResult> {
        let r = self.running.take()?;
        unpublish(&self.link, &r.device);
        r.stop.store(true, Ordering::Relaxed);
        Some(r.thread.join().unwrap_or_else(|_| {
            Err(TransportError::Disconnected(
                "the emulator thread panicked".into(),
            ))
        }))
    }

    /// Plug a freshly powered-up rig in at the same path (unplugging the old one first).
    pub fn plug(&mut self) -> Result<(), TransportError> {
        self.unplug();
        let (master, keep_open, device) = pty_pair()?;
        // Publish atomically: a client never sees the path half made.
        let tmp = self.dir.join("rig.new");
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(&device, &tmp).map_err(|e| io_err(&tmp, e))?;
        std::fs::rename(&tmp, &self.link).map_err(|e| io_err(&self.link, e))?;
        let emu = RigEmulator::new(&self.scenario, self.cfg.clone());
        let stop = Arc::new(AtomicBool::new(false));
        let s2 = stop.clone();
        let link = self.link.clone();
        let dev2 = device.clone();
        let thread = std::thread::Builder::new()
            .name("dtras-rig-emulator".into())
            .spawn(move || {
                // Our own slave descriptor stays open while the emulator runs: without one,
                // the master reads a hang-up until the client has opened the path.
                let _keep_open = keep_open;
                let r = emu.run(master, &s2);
                // Ended by itself (injected disconnect): the device is gone, so is its path.
                unpublish(&link, &dev2);
                r
            })
            .map_err(|e| io_err(&self.link, e))?;
        self.running = Some(Running {
            stop,
            thread,
            device,
        });
        Ok(())
    }
}

impl Drop for PtyRig {
    fn drop(&mut self) {
        self.unplug();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
