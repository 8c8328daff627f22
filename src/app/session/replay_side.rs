//! Opening a recording for replay in the app: loaded on a worker thread, then shown instead
//! of the live run until closed.
//!
//! Must not: block the GUI thread on the file.

use super::{Session, REPLAY_RUN_ID_BASE};
use crate::app::replay::Replay;
use std::path::Path;
use std::sync::mpsc::{self, TryRecvError};

impl Session {
    /// Open a recorded session folder for replay (read on a worker thread; [`Session::poll`]
    /// takes the result). A replay already open stays until the new one has loaded.
    pub fn open_replay(&mut self, dir: &Path) {
        let (tx, rx) = mpsc::channel();
        self.replays_opened += 1;
        let run_id = REPLAY_RUN_ID_BASE + self.replays_opened;
        let d2 = dir.to_path_buf();
        let spawned = std::thread::Builder::new()
            .name("dtras-open-replay".into())
            .spawn(move || {
                // The GUI may have gone meanwhile; then nobody wants the result.
                let _ = tx.send(Replay::load(&d2, run_id));
            });
        match spawned {
            Ok(_) => {
                self.replay_loading = Some((dir.to_path_buf(), rx));
                self.info(format!("opening {}…", dir.display()));
            }
            Err(e) => self.error(format!("cannot start loading: {e}")),
        }
    }

    /// The folder being opened for replay, while it loads.
    pub fn replay_loading(&self) -> Option<&Path> {
        self.replay_loading.as_ref().map(|(p, _)| p.as_path())
    }

    /// Whether a replay is loading or re-estimating.
    pub fn replay_busy(&self) -> bool {
        self.replay_loading.is_some()
            || self
                .replay
                .as_ref()
                .is_some_and(super::super::replay::Replay::busy)
    }

    /// Back to the live run in the plots and the 3D view.
    pub fn close_replay(&mut self) {
        self.replay = None;
        self.replay_loading = None;
        self.info("back to the live run");
    }

    pub(super) fn poll_replay(&mut self) {
        if let Some((dir, rx)) = &self.replay_loading {
            let res = match rx.try_recv() {
                Ok(r) => Some(r),
                Err(TryRecvError::Empty) => None,
                Err(TryRecvError::Disconnected) => {
                    Some(Err(format!("{}: the loading thread failed", dir.display())))
                }
            };
            if let Some(res) = res {
                let dir = dir.clone();
                self.replay_loading = None;
                match res {
                    Ok(r) => {
                        let n = r.history.records().len();
                        self.replay = Some(r);
                        self.info(format!("replaying {} ({n} rows)", dir.display()));
                    }
                    Err(e) => self.error(e),
                }
            }
        }
        if let Some(r) = &mut self.replay {
            r.poll();
        }
    }
}
