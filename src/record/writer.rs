//! The recording writer thread and the producer's end of it.
//!
//! A control loop (simulation or hardware) holds a [`RecordSink`] and hands it every record
//! and event; the sink only sends on an unbounded channel, so the loop never waits for the
//! disk and no record is ever dropped. The writer thread ([`start_writer`]) owns the
//! [`Recorder`] and does all file work. Rows recorded before the recording started (a
//! simulated run keeps every record of the run) arrive as a [`Backlog`] that the writer reads
//! itself, so the loop never copies them.
//!
//! ```text
//!  start_writer ─▶ (RecordSink, RecordingWriter)
//!  loop:  sink.begin(Begin{scenario, meta, events, backlog}) ─▶ writer creates the folder,
//!         sink.row(r) …, sink.event(e) …                       ─▶ appends, flushes ≤ 0.5 s
//!         drop(sink)                                           ─▶ writer flushes, finishes
//! ```
//!
//! Must not: block the producer.

use super::{Event, Recorder, SessionMeta};
use crate::scenario::Scenario;
use crate::sim::LoopRecord;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long the writer waits for a message before flushing what it has.
const IDLE_FLUSH: Duration = Duration::from_millis(250);
/// Rows copied from a backlog per lock of its store.
const BACKLOG_CHUNK: usize = 4096;

/// Rows that exist before the recording starts, read by the writer thread.
pub trait Backlog: Send {
    /// Number of rows (fixed when the recording starts).
    fn len(&self) -> usize;
    /// Whether there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Append rows `from..from + max` (fewer at the end) to `out`. Err: why they are gone.
    fn read(&mut self, from: usize, max: usize, out: &mut Vec<LoopRecord>) -> Result<(), String>;
}

/// A live run's rows, produced again from its log on the writer thread.
impl Backlog for crate::sim::RunReplay {
    fn len(&self) -> usize {
        self.rows() as usize
    }
    fn read(&mut self, from: usize, max: usize, out: &mut Vec<LoopRecord>) -> Result<(), String> {
        if from as u64 != self.produced() {
            return Err(format!(
                "rows are produced in order: asked for row {from}, next is row {}",
                self.produced()
            ));
        }
        for _ in 0..max {
            match self
                .next_record()
                .map_err(|e| format!("re-running the run: {e}"))?
            {
                Some(r) => out.push(r),
                None => break,
            }
        }
        Ok(())
    }
}

/// The start of a recording.
pub struct Begin {
    /// The scenario as run (written to `scenario.toml`).
    pub scenario: Scenario,
    /// How the estimator was stepped (`session.json`).
    pub meta: SessionMeta,
    /// Events that happened before the recording started (within the backlog's rows).
    pub events: Vec<Event>,
    /// Rows recorded before the recording started, written first.
    pub backlog: Option<Box<dyn Backlog>>,
}

enum Msg {
    Begin(Box<Begin>),
    Row(Box<LoopRecord>),
    Event(Event),
}

/// The producer's end: send rows and events to the writer (never blocks).
pub struct RecordSink {
    tx: Sender<Msg>,
    rows: u64,
    broken: bool,
}

impl std::fmt::Debug for RecordSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordSink")
            .field("rows", &self.rows)
            .field("broken", &self.broken)
            .finish()
    }
}

impl RecordSink {
    fn send(&mut self, m: Msg) {
        // The writer only hangs up after a file error; its status reports that error.
        if self.tx.send(m).is_err() {
            self.broken = true;
        }
    }

    /// Start the recording (first call; the writer creates the folder).
    pub fn begin(&mut self, b: Begin) {
        self.rows = b.backlog.as_ref().map_or(0, |b| b.len() as u64);
        self.send(Msg::Begin(Box::new(b)));
    }

    /// Append one record.
    pub fn row(&mut self, r: &LoopRecord) {
        self.rows += 1;
        self.send(Msg::Row(Box::new(*r)));
    }

    /// Append an event as it is.
    pub fn event(&mut self, e: Event) {
        self.send(Msg::Event(e));
    }

    /// Append an event at loop time `t_s`, before the next row.
    pub fn log(&mut self, t_s: f64, kind: &str, detail: serde_json::Value) {
        let row = self.rows;
        self.event(Event {
            t_s,
            row,
            kind: kind.to_string(),
            detail,
        });
    }

    /// Rows sent so far (backlog included).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Whether the writer has stopped (a file error); the sink can be dropped.
    pub fn broken(&self) -> bool {
        self.broken
    }
}

/// A sink in transit inside a command (commands are `Clone`; whoever takes it first owns it).
#[derive(Clone)]
pub struct SinkHandoff(Arc<Mutex<Option<RecordSink>>>);

impl SinkHandoff {
    /// Wrap a sink.
    pub fn new(sink: RecordSink) -> Self {
        Self(Arc::new(Mutex::new(Some(sink))))
    }
    /// Take the sink (None when already taken).
    pub fn take(&self) -> Option<RecordSink> {
        self.0.lock().ok().and_then(|mut s| s.take())
    }
}

impl PartialEq for SinkHandoff {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

impl std::fmt::Debug for SinkHandoff {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SinkHandoff")
    }
}

/// What the writer has done so far.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WriterStatus {
    /// The folder exists and holds the scenario.
    pub started: bool,
    /// Telemetry rows written.
    pub rows: u64,
    /// Events written.
    pub events: u64,
    /// Time of the last row written [s].
    pub last_t_s: Option<f64>,
    /// The writer has ended (the sink was dropped, or an error).
    pub finished: bool,
    /// Why it ended early (file, reason).
    pub error: Option<String>,
    /// Why the rerun log (if one was asked for) stopped or never started; the session folder
    /// is written regardless.
    pub rerun_error: Option<String>,
}

/// The writer thread.
pub struct RecordingWriter {
    dir: PathBuf,
    status: Arc<Mutex<WriterStatus>>,
    thread: Option<JoinHandle<()>>,
}

impl RecordingWriter {
    /// The session folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
    /// Progress (the writer holds the lock only to update it).
    pub fn status(&self) -> WriterStatus {
        self.status.lock().map(|s| s.clone()).unwrap_or_default()
    }
    /// Whether the writer has ended.
    pub fn is_finished(&self) -> bool {
        self.status().finished
    }
    /// Wait until the writer has ended (the producer must have dropped its sink, or this
    /// waits for it) and return the final status.
    pub fn finish(mut self) -> WriterStatus {
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.status()
    }
    /// Wait at most `timeout` for the writer to end; true when it has.
    pub fn wait(&self, timeout: Duration) -> bool {
        let until = Instant::now() + timeout;
        while !self.is_finished() {
            if Instant::now() >= until {
                return false;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        true
    }
}

impl Drop for RecordingWriter {
    fn drop(&mut self) {
        // Give the last rows a moment to reach the file (the app may be exiting), but never
        // hang on a producer that still holds its sink.
        self.wait(Duration::from_secs(2));
    }
}

/// Start a writer for the session folder `dir` (created when the producer calls
/// [`RecordSink::begin`]).
pub fn start_writer(dir: &Path) -> std::io::Result<(RecordSink, RecordingWriter)> {
    start_writer_with(dir, WriterOptions::default())
}

/// What the writer produces besides the session folder.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WriterOptions {
    /// Also log every row and event to rerun (docs/rerun.md).
    #[cfg(feature = "rerun")]
    pub rerun: Option<crate::rerun_log::RerunTarget>,
}

/// [`start_writer`] with options (e.g. a rerun log fed by the same thread).
pub fn start_writer_with(
    dir: &Path,
    options: WriterOptions,
) -> std::io::Result<(RecordSink, RecordingWriter)> {
    let (tx, rx) = mpsc::channel();
    let status = Arc::new(Mutex::new(WriterStatus::default()));
    let (d2, s2) = (dir.to_path_buf(), status.clone());
    let thread = std::thread::Builder::new()
        .name("dtras-recorder".into())
        .spawn(move || {
            let res = write_session(&d2, &rx, &s2, options);
            drop(rx);
            if let Ok(mut s) = s2.lock() {
                s.finished = true;
                s.error = res.err();
            }
        })?;
    Ok((
        RecordSink {
            tx,
            rows: 0,
            broken: false,
        },
        RecordingWriter {
            dir: dir.to_path_buf(),
            status,
            thread: Some(thread),
        },
    ))
}

/// The optional rerun side of a writer: a failure there is reported in the status and ends
/// only the rerun log, never the session folder.
struct RerunSide {
    #[cfg(feature = "rerun")]
    log: Option<crate::rerun_log::RerunLogger>,
}

impl RerunSide {
    #[cfg_attr(not(feature = "rerun"), allow(unused_variables))]
    fn open(
        options: &WriterOptions,
        scenario: &Scenario,
        dir: &Path,
        status: &Mutex<WriterStatus>,
    ) -> Self {
        #[cfg(feature = "rerun")]
        {
            let log = options.rerun.as_ref().and_then(|t| {
                let name = dir.file_name().map_or_else(
                    || scenario.file.name.clone(),
                    |n| n.to_string_lossy().into_owned(),
                );
                match crate::rerun_log::RerunLogger::open(t, scenario, &name) {
                    Ok(l) => Some(l),
                    Err(e) => {
                        Self::fail(status, e.to_string());
                        None
                    }
                }
            });
            Self { log }
        }
        #[cfg(not(feature = "rerun"))]
        Self {}
    }

    #[cfg(feature = "rerun")]
    fn fail(status: &Mutex<WriterStatus>, why: String) {
        if let Ok(mut s) = status.lock() {
            s.rerun_error = Some(why);
        }
    }

    #[cfg_attr(not(feature = "rerun"), allow(unused_variables))]
    fn row(&mut self, r: &LoopRecord, status: &Mutex<WriterStatus>) {
        #[cfg(feature = "rerun")]
        if let Some(l) = &mut self.log {
            if let Err(e) = l.record(r) {
                Self::fail(status, e.to_string());
                self.log = None;
            }
        }
    }

    #[cfg_attr(not(feature = "rerun"), allow(unused_variables))]
    fn event(&mut self, e: &Event, status: &Mutex<WriterStatus>) {
        #[cfg(feature = "rerun")]
        if let Some(l) = &mut self.log {
            if let Err(err) = l.event(e) {
                Self::fail(status, err.to_string());
                self.log = None;
            }
        }
    }

    #[cfg_attr(not(feature = "rerun"), allow(unused_variables))]
    fn finish(self, status: &Mutex<WriterStatus>) {
        #[cfg(feature = "rerun")]
        if let Some(l) = self.log {
            if let Err(e) = l.finish() {
                Self::fail(status, e.to_string());
            }
        }
    }
}

fn write_session(
    dir: &Path,
    rx: &Receiver<Msg>,
    status: &Mutex<WriterStatus>,
    options: WriterOptions,
) -> Result<(), String> {
    let update = |f: &mut dyn FnMut(&mut WriterStatus)| {
        if let Ok(mut s) = status.lock() {
            f(&mut s);
        }
    };
    let begin = match rx.recv() {
        Ok(Msg::Begin(b)) => b,
        Ok(_) => return Err("the loop sent records before starting the recording".into()),
        Err(_) => return Err("the recording ended before it started (loop stopped)".into()),
    };
    let Begin {
        scenario,
        meta,
        events,
        backlog,
    } = *begin;
    let mut rec = Recorder::create_with_meta(dir, &scenario, &meta).map_err(|e| e.to_string())?;
    let mut rerun = RerunSide::open(&options, &scenario, dir, status);
    update(&mut |s| s.started = true);
    for e in &events {
        rec.event(e).map_err(|e| e.to_string())?;
        rerun.event(e, status);
    }
    update(&mut |s| s.events += events.len() as u64);
    if let Some(mut b) = backlog {
        let n = b.len();
        let mut buf = Vec::with_capacity(BACKLOG_CHUNK.min(n));
        let mut from = 0;
        while from < n {
            buf.clear();
            b.read(from, BACKLOG_CHUNK.min(n - from), &mut buf)
                .map_err(|e| format!("{}: {e}", dir.display()))?;
            if buf.is_empty() {
                return Err(format!(
                    "{}: the run's rows before the start of the recording are gone (row {from} of {n})",
                    dir.display()
                ));
            }
            for r in &buf {
                rec.record(r).map_err(|e| e.to_string())?;
                rerun.row(r, status);
            }
            from += buf.len();
            let last = buf.last().map(|r| r.t_s);
            update(&mut |s| {
                s.rows = from as u64;
                s.last_t_s = last;
            });
        }
    }
    loop {
        match rx.recv_timeout(IDLE_FLUSH) {
            Ok(Msg::Row(r)) => {
                rec.record(&r).map_err(|e| e.to_string())?;
                rerun.row(&r, status);
                let n = rec.rows();
                update(&mut |s| {
                    s.rows = n;
                    s.last_t_s = Some(r.t_s);
                });
            }
            Ok(Msg::Event(e)) => {
                rec.event(&e).map_err(|e| e.to_string())?;
                rerun.event(&e, status);
                update(&mut |s| s.events += 1);
            }
            Ok(Msg::Begin(_)) => {
                return Err("the loop started the same recording twice".into());
            }
            Err(RecvTimeoutError::Timeout) => rec.flush().map_err(|e| e.to_string())?,
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    rerun.finish(status);
    rec.finish().map_err(|e| e.to_string())?;
    Ok(())
}
