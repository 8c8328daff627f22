//! The session's recording: start it (the loop that produces the records feeds the writer
//! thread), stop it, and report how it ended.
//!
//! Must not: write files itself (the writer thread does).

use super::{default_record_dir, ActiveRecording, RecordingReport, Session};
use crate::app::loop_handle::LoopCommand;
use crate::record::{self, SinkHandoff, Source};
use std::path::Path;
use std::time::Duration;

impl Session {
    /// Start recording the current run into `dir` (created; it must not hold a recording
    /// already). The simulation records its run from t = 0 (earlier rows and live changes
    /// included); the hardware loop from its next tick. Err: why (nothing started).
    pub fn start_recording(&mut self, dir: &Path) -> Result<(), String> {
        if let Some(r) = &self.recording {
            return Err(format!("already recording to {}", r.writer.dir().display()));
        }
        if dir.as_os_str().is_empty() {
            return Err("type a folder for the recording".into());
        }
        if dir.join(record::TELEMETRY_FILE).exists() {
            return Err(format!(
                "{} already holds a recording; choose another folder",
                dir.display()
            ));
        }
        // Made here so a bad path is reported at once (the writer thread writes the files).
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create the folder {}: {e}", dir.display()))?;
        #[allow(unused_mut)]
        let mut options = record::WriterOptions::default();
        #[cfg(feature = "rerun")]
        {
            options.rerun = self.rerun.target(dir);
        }
        let (sink, writer) = record::start_writer_with(dir, options)
            .map_err(|e| format!("cannot start the recorder thread: {e}"))?;
        let handoff = SinkHandoff::new(sink);
        let mut source = Source::Simulation;
        #[cfg(feature = "hardware")]
        if let Some(hw) = &self.hardware {
            hw.send(crate::hardware::HwCommand::StartRecording(handoff.clone()));
            source = Source::Hardware;
        }
        if source == Source::Simulation {
            self.send(LoopCommand::StartRecording(handoff));
        }
        self.recording = Some(ActiveRecording {
            writer,
            source,
            stopping: false,
            ended_by_loop: None,
        });
        self.info(format!(
            "recording the {} run to {}",
            source.as_str(),
            dir.display()
        ));
        Ok(())
    }

    /// Stop the recording (the writer finishes its last rows on its own; [`Session::poll`]
    /// reports the result).
    pub fn stop_recording(&mut self) {
        let Some(r) = &mut self.recording else { return };
        if r.stopping {
            return;
        }
        r.stopping = true;
        match r.source {
            Source::Simulation => self.send(LoopCommand::StopRecording),
            Source::Hardware =>
            {
                #[cfg(feature = "hardware")]
                if let Some(hw) = &self.hardware {
                    hw.send(crate::hardware::HwCommand::StopRecording);
                }
            }
        }
    }

    /// Whether a recording is in progress (or finishing).
    pub fn is_recording(&self) -> bool {
        self.recording.is_some()
    }

    pub(super) fn poll_recording(&mut self) {
        if !self
            .recording
            .as_ref()
            .is_some_and(|r| r.writer.is_finished())
        {
            return;
        }
        let Some(r) = self.recording.take() else {
            return;
        };
        let dir = r.writer.dir().to_path_buf();
        let st = r.writer.finish();
        let report = RecordingReport {
            dir: dir.clone(),
            rows: st.rows,
            events: st.events,
            last_t_s: st.last_t_s,
            error: st.error.clone(),
            rerun_error: st.rerun_error.clone(),
        };
        match (&st.error, &r.ended_by_loop) {
            (None, _) if st.rerun_error.is_some() => self.error(format!(
                "recorded {} rows to {}, but the rerun log failed: {}",
                st.rows,
                dir.display(),
                st.rerun_error.as_deref().unwrap_or_default()
            )),
            (Some(e), _) => self.error(format!("recording failed: {e}")),
            (None, Some(why)) => self.info(format!(
                "recording ended ({why}): {} rows in {}",
                st.rows,
                dir.display()
            )),
            (None, None) => self.info(format!(
                "recorded {} rows and {} events to {}",
                st.rows,
                st.events,
                dir.display()
            )),
        }
        self.last_recording = Some(report);
        if self.record_dir_is_default {
            let mut next = default_record_dir();
            if next == self.record_dir {
                // Same second: keep the folders apart.
                next.push_str("-2");
            }
            self.record_dir = next;
        }
    }

    /// Set the folder of the next recording (typed by the user).
    pub fn set_record_dir(&mut self, dir: String) {
        self.record_dir = dir;
        self.record_dir_is_default = false;
    }

    /// Tests and benches: stop the recording and wait (at most `timeout`) until its writer has
    /// finished; returns how it ended. On a manual clock the loop is let apply the stop first.
    pub fn finish_recording(&mut self, timeout: Duration) -> Option<RecordingReport> {
        self.stop_recording();
        self.handle.process_commands();
        if let Some(r) = &self.recording {
            r.writer.wait(timeout);
        }
        self.poll();
        self.last_recording.clone()
    }
}
