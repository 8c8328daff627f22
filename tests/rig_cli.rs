//! `dtras rig` (issue 15, item 5): a scenario on a connected rig without the GUI, run as a
//! child process against the rig emulator on a pseudo-terminal (the emulator `dtras emulate`
//! runs, in this process so that the test sees whether the rig was ever armed) and against the
//! rig's C firmware in simavr (`firmware/hil/run`, skipped with one line when the AVR tools are
//! missing, as in tests/firmware_hil.rs).
//!
//! This machine is a virtual machine whose sleeps sometimes wake 20–120 ms late: the runs on
//! the emulator use `--spin-wait` (the firmware's do not: a spinning loop starves simavr on two
//! cores, docs/performance.md), all run one at a time, and a run that ended on a fault of the
//! link's timeouts (telemetry lost, the rig's watchdog) is retried, at most 3 times.
//! `DTRAS_BIN=PATH` runs another `dtras` binary (where worktrees share one target directory
//! and relink `target/debug/dtras` from either).
//!
//! Must not: leave a child running (children are killed on drop) or pass a run that did not
//! check what it names.

mod common;

use dtras::estimation::EstimatorKind;
use dtras::hardware::transport::pty_pair;
use dtras::hardware::{EmulatorConfig, RigEmulator, Transport};
use dtras::link::{encode_frame, FrameDecoder, Message, MAX_FRAME};
use dtras::record::{Session, Source};
use dtras::scenario::Scenario;
use dtras::sim::LoopRecord;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// One real-time run at a time (2-core VM: the loop spins on one core, the rig needs the other).
static REAL_TIME: Mutex<()> = Mutex::new(());

fn real_time_slot() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn dtras_bin() -> PathBuf {
    std::env::var_os("DTRAS_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_dtras")))
}

/// A scenario file in `dir` (parameters: the shipped default set), and the scenario loaded.
fn scenario_file(dir: &Path, name: &str, body: &str) -> (PathBuf, Scenario) {
    common::rig_scenario_file(dir, name, body)
}

/// The CFSF pitch step of tests/hardware.rs and tests/firmware_hil.rs (20° at 0.5 s after
/// arming, EKF, 500 Hz), the beam starting at rest on its stop.
fn cfsf_step(dir: &Path) -> (PathBuf, Scenario) {
    scenario_file(dir, "rig_cfsf_step", common::CFSF_PITCH_STEP)
}

// ---------------------------------------------------------------------------------------
// Rigs on a pseudo-terminal.

/// The rig emulator on a pty, run as `dtras emulate` runs it, watching its arming and timing,
/// on the rig's side of the pty, each telemetry frame to the first command after it.
struct EmuRig {
    path: String,
    armed_ever: Arc<AtomicBool>,
    armed_now: Arc<AtomicBool>,
    /// Telemetry → command [µs] while armed, one per telemetry frame.
    latency_us: Arc<Mutex<Vec<u32>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl EmuRig {
    fn start(sc: &Scenario) -> Self {
        let (master, slave, path) = pty_pair().expect("pty");
        let emu = RigEmulator::new(
            sc,
            EmulatorConfig {
                seed: sc.file.seed,
                ..Default::default()
            },
        );
        let armed_ever = Arc::new(AtomicBool::new(false));
        let armed_now = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let latency_us = Arc::new(Mutex::new(Vec::new()));
        let (e2, n2, s2) = (armed_ever.clone(), armed_now.clone(), stop.clone());
        let l2 = latency_us.clone();
        let thread = std::thread::spawn(move || {
            // Our slave descriptor stays open: clients may come and go (as in PtyRig).
            let _keep_open = slave;
            let (mut sent, mut cmds) = (0u64, 0u64);
            let mut pending: Vec<Instant> = Vec::new();
            let _ = emu.run_observed(master, &s2, |e| {
                let now = Instant::now();
                e2.fetch_or(e.armed(), Ordering::Relaxed);
                n2.store(e.armed(), Ordering::Relaxed);
                let st = e.stats();
                // A pass reads commands before it sends telemetry: a command counted now
                // answers the frames sent in earlier passes.
                if st.commands_ok > cmds {
                    cmds = st.commands_ok;
                    if e.armed() {
                        let mut l = l2.lock().expect("lock");
                        l.extend(pending.iter().map(|t| (now - *t).as_micros() as u32));
                    }
                    pending.clear();
                }
                if st.telemetry_sent > sent {
                    sent = st.telemetry_sent;
                    pending.push(now);
                }
            });
        });
        Self {
            path,
            armed_ever,
            armed_now,
            latency_us,
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for EmuRig {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A pty whose other end answers every frame with `answer` (or stays silent), counting the
/// `Hello`s it received.
struct FakeRig {
    path: String,
    hellos: Arc<Mutex<u32>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl FakeRig {
    fn start(answer: impl Fn(&Message) -> Vec<u8> + Send + 'static) -> Self {
        let (mut master, slave, path) = pty_pair().expect("pty");
        let hellos = Arc::new(Mutex::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let (h2, s2) = (hellos.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let _keep_open = slave;
            let mut dec = FrameDecoder::new();
            let mut buf = [0u8; 1024];
            while !s2.load(Ordering::Relaxed) {
                let n = master.read(&mut buf, Duration::from_millis(5)).unwrap_or(0);
                let mut out = Vec::new();
                dec.feed(&buf[..n], |_, m| {
                    if matches!(m, Message::Hello { .. }) {
                        *h2.lock().expect("lock") += 1;
                    }
                    out.extend(answer(&m));
                });
                if !out.is_empty() {
                    let _ = master.write_all(&out);
                }
            }
        });
        Self {
            path,
            hellos,
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for FakeRig {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

// ---------------------------------------------------------------------------------------
// `dtras rig` as a child.

/// A running `dtras rig` with its output collected by threads.
struct RigChild {
    child: Child,
    stdout: Arc<Mutex<String>>,
    stderr: Arc<Mutex<String>>,
}

/// What a finished `dtras rig` left.
struct RigOut {
    status: ExitStatus,
    stdout: String,
    stderr: String,
}

fn collect(mut r: impl Read + Send + 'static) -> Arc<Mutex<String>> {
    let s = Arc::new(Mutex::new(String::new()));
    let s2 = s.clone();
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n @ 1..) = r.read(&mut buf) {
            s2.lock()
                .expect("lock")
                .push_str(&String::from_utf8_lossy(&buf[..n]));
        }
    });
    s
}

impl RigChild {
    fn spawn(scenario: &Path, args: &[&str]) -> Self {
        let mut child = Command::new(dtras_bin())
            .arg("rig")
            .arg(scenario)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn dtras rig");
        let stdout = collect(child.stdout.take().expect("stdout"));
        let stderr = collect(child.stderr.take().expect("stderr"));
        Self {
            child,
            stdout,
            stderr,
        }
    }
    fn stderr(&self) -> String {
        self.stderr.lock().expect("lock").clone()
    }
    fn wait_stderr(&self, needle: &str, limit: Duration) -> bool {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if self.stderr().contains(needle) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }
    fn interrupt(&self) {
        // SAFETY: kill(2) on our own child's pid; no memory is involved.
        let r = unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGINT) };
        assert_eq!(r, 0, "SIGINT to the child");
    }
    /// Wait for the exit (a child still running after `limit` is killed and the test fails).
    fn finish(mut self, limit: Duration) -> RigOut {
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().expect("wait") {
                break s;
            }
            assert!(
                t0.elapsed() < limit,
                "dtras rig still running after {limit:?}; stderr: {}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(10));
        };
        // The reader threads end at the pipes' end of file.
        std::thread::sleep(Duration::from_millis(50));
        RigOut {
            status,
            stdout: self.stdout.lock().expect("lock").clone(),
            stderr: self.stderr(),
        }
    }
}

impl Drop for RigChild {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn run_rig(scenario: &Path, args: &[&str], limit: Duration) -> RigOut {
    RigChild::spawn(scenario, args).finish(limit)
}

/// Whether a failed run ended on a link timeout this VM's stalls cause (then it is retried).
fn stalled(o: &RigOut) -> bool {
    !o.status.success()
        && (o.stderr.contains("telemetry lost") || o.stderr.contains("watchdog cut the motors"))
}

/// Run `attempt` (which returns the run's output) until it did not stall, at most 3 times.
fn with_retries(what: &str, mut attempt: impl FnMut(u32) -> RigOut) -> RigOut {
    for k in 1..=3 {
        let o = attempt(k);
        if !stalled(&o) {
            return o;
        }
        eprintln!("{what}: attempt {k} stalled: {}", o.stderr.trim());
    }
    panic!("{what}: no run without a stall of this VM in 3 attempts");
}

// ---------------------------------------------------------------------------------------
// Checks of a session folder.

fn records(dir: &Path) -> (Session, Vec<LoopRecord>) {
    let s = Session::open(dir).expect("the session opens");
    let data = s.read_data().expect("the telemetry reads");
    assert_eq!(data.cut_line, None, "no half-written last row");
    (s, data.records)
}

fn kinds(s: &Session) -> Vec<&str> {
    s.events.iter().map(|e| e.kind.as_str()).collect()
}

/// `recorded N rows` of the summary line.
fn recorded_rows(stdout: &str) -> u64 {
    let i = stdout
        .find("recorded ")
        .expect("the summary names the recording")
        + 9;
    stdout[i..]
        .split(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .expect("a row count")
}

/// The session replays: `dtras replay DIR --estimator ekf` writes the recorded estimates
/// (recorded from the loop's first tick, so exactly), and a UKF replay runs over it too.
fn assert_replays(dir: &Path) {
    let (s, recs) = records(dir);
    assert_eq!(s.meta.source, Source::Hardware);
    assert!(s.meta.from_run_start, "recorded from the loop's first tick");
    let est = dir.parent().expect("parent").join("est.csv");
    let o = Command::new(dtras_bin())
        .arg("replay")
        .arg(dir)
        .args(["--estimator", "ekf", "--out"])
        .arg(&est)
        .output()
        .expect("run dtras replay");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let column = |path: &Path, name: &str| -> Vec<String> {
        let text = std::fs::read_to_string(path).expect("csv");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let i = header.iter().position(|h| *h == name).expect("column");
        lines
            .map(|l| l.split(',').nth(i).expect("cell").to_string())
            .collect()
    };
    for name in ["est_theta_deg", "est_theta_rate_dps", "est_psi_deg"] {
        let replayed = column(&est, name);
        assert_eq!(replayed.len(), recs.len());
        assert_eq!(replayed, column(&s.telemetry_path(), name), "{name}");
    }
    let data = s.read_data().expect("reads");
    let ukf = s.reestimate(&data.log, EstimatorKind::Ukf).expect("ukf");
    assert_eq!(ukf.estimates.len(), recs.len());
}

/// Armed for the step and within 2° of 20° over the last armed second (the tolerance of the
/// simulation and of tests/hardware.rs); every row after the disarm is disarmed and zero.
fn assert_step_closed(s: &Session, recs: &[LoopRecord]) -> f64 {
    let armed: Vec<&LoopRecord> = recs.iter().filter(|r| r.armed).collect();
    assert!(armed.len() > 1500, "armed for {} ticks", armed.len());
    assert!(
        armed.iter().any(|r| r.imu_fresh),
        "IMU samples reach the loop"
    );
    let t_end = armed.last().expect("armed").t_s;
    let last: Vec<&&LoopRecord> = armed.iter().filter(|r| r.t_s > t_end - 1.0).collect();
    for r in &last {
        let th = r.truth.theta_rad.to_degrees();
        assert!((th - 20.0).abs() < 2.0, "θ = {th:.2}° at {:.2} s", r.t_s);
    }
    let k = kinds(s);
    let (arm, disarm, stop) = (
        k.iter().position(|k| *k == "arm").expect("arm event"),
        k.iter().position(|k| *k == "disarm").expect("disarm event"),
        k.iter().position(|k| *k == "stop").expect("stop event"),
    );
    assert!(arm < disarm && disarm < stop, "{k:?}");
    let d = &s.events[disarm];
    assert!(d.zeroes_duties(), "{d:?}");
    let after = &recs[d.row as usize..];
    assert!(
        !after.is_empty(),
        "telemetry after the disarm reached the file"
    );
    assert!(after
        .iter()
        .all(|r| !r.armed && r.duties.to_array() == [0.0; 4]));
    last.iter()
        .map(|r| r.truth.theta_rad.to_degrees())
        .sum::<f64>()
        / last.len() as f64
}

/// The handshake lines come before the arming, with the ceiling and the watchdog.
fn assert_handshake_reported_before_arming(stderr: &str) {
    let hs = stderr
        .find("duty ceiling 74.00 %")
        .unwrap_or_else(|| panic!("no ceiling in {stderr}"));
    assert!(stderr.contains("watchdog 100 ms"), "{stderr}");
    let armed = stderr
        .find("ARMED")
        .unwrap_or_else(|| panic!("not armed: {stderr}"));
    assert!(hs < armed, "{stderr}");
}

// ---------------------------------------------------------------------------------------
// Against the emulator.

#[test]
fn an_armed_cfsf_step_on_the_emulated_rig_closes_the_loop_and_its_recording_replays() {
    let _slot = real_time_slot();
    let dir = tempfile::tempdir().expect("tmp");
    let (path, sc) = cfsf_step(dir.path());
    let mut session = PathBuf::new();
    let mut ever = false;
    let mut latency = Vec::new();
    let o = with_retries("emulator CFSF step", |k| {
        let rig = EmuRig::start(&sc);
        session = dir.path().join(format!("step{k}"));
        let s = session.display().to_string();
        let o = run_rig(
            &path,
            &[
                "--port",
                &rig.path,
                "--arm",
                "--duration-s",
                "4",
                "--record",
                &s,
                "--spin-wait",
                "--timing",
            ],
            Duration::from_secs(30),
        );
        ever = rig.armed_ever.load(Ordering::Relaxed);
        latency = rig.latency_us.lock().expect("lock").clone();
        assert!(
            !rig.armed_now.load(Ordering::Relaxed),
            "the rig is disarmed at the end"
        );
        o
    });
    assert!(o.status.success(), "{}", o.stderr);
    assert!(ever, "the emulated rig was armed");
    assert_handshake_reported_before_arming(&o.stderr);
    assert!(
        o.stdout.contains("ended: the duration (4 s) was reached"),
        "{}",
        o.stdout
    );
    let lines: Vec<&str> = o.stdout.lines().collect();
    assert_eq!(
        lines.len(),
        2,
        "the summary and the timing line: {}",
        o.stdout
    );
    assert!(lines[0].starts_with("rig run: ") && lines[1].starts_with("timing: "));
    let (s, recs) = records(&session);
    assert_eq!(recorded_rows(&o.stdout), recs.len() as u64);
    let mean = assert_step_closed(&s, &recs);
    // Telemetry → command on the rig's side of the pty, through the loop's fixed 2 ms period:
    // the loop polls once per tick, so a frame waits for the next tick, by a phase that the two
    // 500 Hz schedules keep for the whole run (0–2 ms). Most frames are answered within one
    // period (plus slack for this VM), or the loop is not answering telemetry.
    latency.sort_unstable();
    assert!(
        latency.len() > 1500,
        "{} armed telemetry frames",
        latency.len()
    );
    let pct =
        |p: f64| latency[((latency.len() as f64 * p).ceil() as usize).clamp(1, latency.len()) - 1];
    assert!(
        pct(0.5) <= 2_500,
        "median telemetry → command {} µs",
        pct(0.5)
    );
    eprintln!(
        "emulated rig: θ over the last second {mean:.2}°; telemetry → command at the rig \
         (pty, {} frames): p50 {} µs, p99 {} µs, max {} µs\n{}",
        latency.len(),
        pct(0.5),
        pct(0.99),
        pct(1.0),
        o.stdout.trim()
    );
    assert_replays(&session);
}

#[test]
fn without_arm_the_emulated_rig_is_never_armed_and_every_duty_stays_zero() {
    let _slot = real_time_slot();
    let dir = tempfile::tempdir().expect("tmp");
    let (path, sc) = cfsf_step(dir.path());
    let mut session = PathBuf::new();
    let mut ever = true;
    let o = with_retries("emulator disarmed", |k| {
        let rig = EmuRig::start(&sc);
        session = dir.path().join(format!("disarmed{k}"));
        let o = run_rig(
            &path,
            &[
                "--port",
                &rig.path,
                "--duration-s",
                "1.5",
                "--record",
                &session.display().to_string(),
            ],
            Duration::from_secs(30),
        );
        ever = rig.armed_ever.load(Ordering::Relaxed);
        o
    });
    assert!(o.status.success(), "{}", o.stderr);
    assert!(
        o.stderr.contains("running DISARMED (no --arm)"),
        "{}",
        o.stderr
    );
    assert!(o.stdout.contains("(0 armed)"), "{}", o.stdout);
    assert!(!ever, "the rig was armed");
    let (s, recs) = records(&session);
    assert!(recs.len() > 500, "{} rows in 1.5 s", recs.len());
    assert!(recs
        .iter()
        .all(|r| !r.armed && r.duties.to_array() == [0.0; 4]));
    // The loop ran all the same: telemetry and IMU samples reached the estimator.
    assert!(recs.iter().filter(|r| r.imu_fresh).count() > 100);
    assert!(recs
        .iter()
        .any(|r| r.estimate.std_dev[0] != recs[0].estimate.std_dev[0]));
    let k = kinds(&s);
    assert!(!k.contains(&"arm"), "{k:?}");
    assert!(k.contains(&"stop"), "{k:?}");
}

#[test]
fn sigint_mid_run_disarms_the_emulated_rig_and_leaves_a_complete_recording() {
    let _slot = real_time_slot();
    let dir = tempfile::tempdir().expect("tmp");
    let (path, sc) = cfsf_step(dir.path());
    let mut session = PathBuf::new();
    let mut rig_after = (false, true);
    let o = with_retries("emulator SIGINT", |k| {
        let rig = EmuRig::start(&sc);
        session = dir.path().join(format!("interrupted{k}"));
        let child = RigChild::spawn(
            &path,
            &[
                "--port",
                &rig.path,
                "--arm",
                "--duration-s",
                "60",
                "--record",
                &session.display().to_string(),
                "--spin-wait",
            ],
        );
        assert!(
            child.wait_stderr("ARMED", Duration::from_secs(10)),
            "not armed: {}",
            child.stderr()
        );
        std::thread::sleep(Duration::from_millis(1500));
        child.interrupt();
        let o = child.finish(Duration::from_secs(10));
        rig_after = (
            rig.armed_ever.load(Ordering::Relaxed),
            rig.armed_now.load(Ordering::Relaxed),
        );
        o
    });
    assert!(o.status.success(), "Ctrl-C is a normal end: {}", o.stderr);
    assert!(
        o.stdout.contains("ended: interrupted (Ctrl-C)"),
        "{}",
        o.stdout
    );
    assert_eq!(
        rig_after,
        (true, false),
        "armed, then disarmed by the interrupt"
    );
    let (s, recs) = records(&session);
    assert_eq!(
        recorded_rows(&o.stdout),
        recs.len() as u64,
        "every row reached the file"
    );
    let armed = recs.iter().filter(|r| r.armed).count();
    assert!(armed > 600, "armed for {armed} ticks (1.5 s at 500 Hz)");
    let k = kinds(&s);
    let disarm = s
        .events
        .iter()
        .find(|e| e.kind == "disarm")
        .unwrap_or_else(|| panic!("no disarm in {k:?}"));
    assert!(disarm.zeroes_duties());
    assert!(k.iter().position(|k| *k == "disarm") < k.iter().position(|k| *k == "stop"));
    let after = &recs[disarm.row as usize..];
    assert!(
        !after.is_empty(),
        "telemetry after the disarm reached the file"
    );
    assert!(after
        .iter()
        .all(|r| !r.armed && r.duties.to_array() == [0.0; 4]));
    assert_replays(&session);
}

// ---------------------------------------------------------------------------------------
// Bad input.

/// One line on stderr, `error: …`, a non-zero exit, no panic.
fn assert_one_error_line(o: &RigOut, starts: &str) {
    assert!(!o.status.success(), "exit status {:?}", o.status);
    assert_eq!(
        o.status.code(),
        Some(1),
        "an error, not a crash: {}",
        o.stderr
    );
    assert_eq!(o.stderr.lines().count(), 1, "one line: {}", o.stderr);
    assert!(o.stderr.starts_with(starts), "{}", o.stderr);
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
}

#[test]
fn a_silent_or_babbling_port_fails_the_handshake_with_one_clear_line_and_records_nothing() {
    let dir = tempfile::tempdir().expect("tmp");
    let (path, _) = cfsf_step(dir.path());
    let session = dir.path().join("never");
    let s = session.display().to_string();
    let silent = FakeRig::start(|_| Vec::new());
    let o = run_rig(
        &path,
        &[
            "--port",
            &silent.path,
            "--handshake-timeout-s",
            "1",
            "--record",
            &s,
            "--arm",
        ],
        Duration::from_secs(20),
    );
    assert_one_error_line(
        &o,
        &format!(
            "error: no handshake with {} within 1 s (nothing came back)",
            silent.path
        ),
    );
    assert!(o.stderr.contains("link protocol v2"), "{}", o.stderr);
    // The loop did try: `Hello` every 200 ms.
    let hellos = *silent.hellos.lock().expect("lock");
    assert!(hellos >= 3, "{hellos} Hello in 1 s");
    assert!(
        !session.exists(),
        "no session folder is left from a failed handshake"
    );

    // A port that sends bytes, but no frames of this protocol.
    let babbling = FakeRig::start(|_| b"\x13\x37garbage\x00\xde\xad\x00".to_vec());
    let o = run_rig(
        &path,
        &["--port", &babbling.path, "--handshake-timeout-s", "1"],
        Duration::from_secs(20),
    );
    assert_one_error_line(&o, "error: no handshake with");
    assert!(
        o.stderr.contains("no HelloAck; 0 valid frames"),
        "{}",
        o.stderr
    );
}

#[test]
fn a_rig_of_another_protocol_version_is_refused_with_one_line() {
    let dir = tempfile::tempdir().expect("tmp");
    let (path, _) = cfsf_step(dir.path());
    let old = FakeRig::start(|m| {
        let mut f = [0u8; MAX_FRAME];
        match m {
            Message::Hello { .. } => {
                let ack = Message::HelloAck {
                    version: 1,
                    duty_ceiling: 7400,
                    telemetry_hz: 500,
                };
                let n = encode_frame(&ack, 0, &mut f);
                f[..n].to_vec()
            }
            _ => Vec::new(),
        }
    });
    let o = run_rig(
        &path,
        &["--port", &old.path, "--arm"],
        Duration::from_secs(20),
    );
    assert_one_error_line(
        &o,
        &format!(
            "error: {} speaks link protocol v1, this program v2",
            old.path
        ),
    );
}

#[test]
fn an_unknown_port_a_file_and_a_missing_scenario_are_one_error_line_each() {
    let dir = tempfile::tempdir().expect("tmp");
    let (path, _) = cfsf_step(dir.path());
    let o = run_rig(
        &path,
        &["--port", "/dev/no-such-rig"],
        Duration::from_secs(10),
    );
    assert_one_error_line(&o, "error: opening the rig's port: ");
    assert!(o.stderr.contains("/dev/no-such-rig"), "{}", o.stderr);
    let file = dir.path().join("not-a-port");
    std::fs::write(&file, "x").expect("write");
    let o = run_rig(
        &path,
        &["--port", &file.display().to_string()],
        Duration::from_secs(10),
    );
    assert_one_error_line(&o, "error: opening the rig's port: ");
    let o = run_rig(
        &dir.path().join("missing.toml"),
        &["--port", "/dev/no-such-rig"],
        Duration::from_secs(10),
    );
    assert_one_error_line(&o, "error: loading scenario ");
    // A session folder that holds an earlier run is never overwritten.
    let full = dir.path().join("full");
    std::fs::create_dir(&full).expect("mkdir");
    std::fs::write(full.join("telemetry.csv"), "earlier run").expect("write");
    let o = run_rig(
        &path,
        &[
            "--port",
            "/dev/no-such-rig",
            "--record",
            &full.display().to_string(),
        ],
        Duration::from_secs(10),
    );
    assert_one_error_line(&o, "error: ");
    assert!(o.stderr.contains("the folder is not empty"), "{}", o.stderr);
    assert_eq!(
        std::fs::read_to_string(full.join("telemetry.csv")).expect("read"),
        "earlier run"
    );
}

// ---------------------------------------------------------------------------------------
// Against the firmware in simavr.

/// Whether the firmware in the loop can run here (see `common::firmware_ready`).
fn firmware_ready() -> bool {
    common::firmware_ready()
}

/// `firmware/hil/run atmega2560 --plant "dtras plant --scenario S" --trace-pins F` while it runs.
struct Hil {
    child: Child,
    path: String,
    trace: PathBuf,
}

impl Hil {
    fn start(scenario: &Path, trace: &Path) -> Self {
        let plant = format!(
            "'{}' plant --scenario '{}'",
            dtras_bin().display(),
            scenario.display()
        );
        let mut child = Command::new(common::root().join("firmware/hil/run"))
            .args(["atmega2560", "--duration-s", "120", "--plant", &plant])
            .arg("--trace-pins")
            .arg(trace)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start firmware/hil/run");
        let mut line = String::new();
        BufReader::new(child.stdout.take().expect("stdout"))
            .read_line(&mut line)
            .expect("read the pty path");
        let path = line.trim().to_string();
        assert!(path.starts_with("/dev/"), "not a pty path: {path:?}");
        Self {
            child,
            path,
            trace: trace.to_path_buf(),
        }
    }
    /// The duties measured at the ESC pins, one line per change (`t_us d_down d_up d_left
    /// d_right …`).
    fn pin_duties(&self) -> Vec<[u32; 4]> {
        std::fs::read_to_string(&self.trace)
            .expect("the harness writes its pin trace")
            .lines()
            .map(|l| {
                let f: Vec<u32> = l
                    .split(' ')
                    .skip(1)
                    .take(4)
                    .map(|x| x.parse().expect("a duty"))
                    .collect();
                [f[0], f[1], f[2], f[3]]
            })
            .collect()
    }
}

impl Drop for Hil {
    fn drop(&mut self) {
        // SIGTERM lets the harness close the plant's stdin (the plant then exits on EOF).
        // SAFETY: kill(2) on our own child's pid; no memory is involved.
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
        }
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(3) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn firmware_in_simavr_an_armed_cfsf_step_closes_the_loop_and_its_recording_replays() {
    if !firmware_ready() {
        return;
    }
    let _slot = real_time_slot();
    let dir = tempfile::tempdir().expect("tmp");
    let (path, _) = cfsf_step(dir.path());
    let mut session = PathBuf::new();
    let mut pins = Vec::new();
    let o = with_retries("simavr CFSF step", |k| {
        let hil = Hil::start(&path, &dir.path().join(format!("pins{k}.txt")));
        session = dir.path().join(format!("step{k}"));
        let s = session.display().to_string();
        let o = run_rig(
            &path,
            &[
                "--port",
                &hil.path,
                "--arm",
                "--duration-s",
                "4",
                "--record",
                &s,
                "--timing",
            ],
            Duration::from_secs(40),
        );
        pins = hil.pin_duties();
        o
    });
    assert!(o.status.success(), "{}", o.stderr);
    assert_handshake_reported_before_arming(&o.stderr);
    assert!(
        o.stdout.contains("timing: loop period 2000 µs"),
        "{}",
        o.stdout
    );
    // The controller's duties reached the ESC pins, and the pins are quiet at the end.
    assert!(
        pins.iter().any(|d| d[0] > 5000),
        "no throttle at the pins: {pins:?}"
    );
    assert_eq!(pins.last(), Some(&[0; 4]), "the disarm cut the pins");
    let (s, recs) = records(&session);
    assert_eq!(recorded_rows(&o.stdout), recs.len() as u64);
    let mean = assert_step_closed(&s, &recs);
    eprintln!(
        "firmware in simavr: θ over the last second {mean:.2}°\n{}",
        o.stdout.trim()
    );
    assert_replays(&session);
}

#[test]
fn firmware_in_simavr_without_arm_no_pulse_reaches_the_esc_pins() {
    if !firmware_ready() {
        return;
    }
    let _slot = real_time_slot();
    let dir = tempfile::tempdir().expect("tmp");
    let (path, _) = cfsf_step(dir.path());
    let mut session = PathBuf::new();
    let mut pins = Vec::new();
    let o = with_retries("simavr disarmed", |k| {
        let hil = Hil::start(&path, &dir.path().join(format!("pins{k}.txt")));
        session = dir.path().join(format!("disarmed{k}"));
        let o = run_rig(
            &path,
            &[
                "--port",
                &hil.path,
                "--duration-s",
                "1.5",
                "--record",
                &session.display().to_string(),
            ],
            Duration::from_secs(30),
        );
        pins = hil.pin_duties();
        o
    });
    assert!(o.status.success(), "{}", o.stderr);
    assert!(
        o.stderr.contains("running DISARMED (no --arm)"),
        "{}",
        o.stderr
    );
    // The harness traces the pins from its first step (one line at least, all zero here).
    assert!(!pins.is_empty(), "no pin trace");
    assert!(
        pins.iter().all(|d| *d == [0; 4]),
        "a pulse reached the pins: {pins:?}"
    );
    let (s, recs) = records(&session);
    assert!(recs.len() > 500, "{} rows", recs.len());
    assert!(recs
        .iter()
        .all(|r| !r.armed && r.duties.to_array() == [0.0; 4]));
    assert!(
        recs.iter().filter(|r| r.imu_fresh).count() > 100,
        "the firmware's IMU data"
    );
    assert!(!kinds(&s).contains(&"arm"));
}

#[test]
fn firmware_in_simavr_sigint_mid_run_disarms_and_leaves_a_complete_recording() {
    if !firmware_ready() {
        return;
    }
    let _slot = real_time_slot();
    let dir = tempfile::tempdir().expect("tmp");
    let (path, _) = cfsf_step(dir.path());
    let mut session = PathBuf::new();
    let mut pins = Vec::new();
    let o = with_retries("simavr SIGINT", |k| {
        let hil = Hil::start(&path, &dir.path().join(format!("pins{k}.txt")));
        session = dir.path().join(format!("interrupted{k}"));
        let child = RigChild::spawn(
            &path,
            &[
                "--port",
                &hil.path,
                "--arm",
                "--duration-s",
                "60",
                "--record",
                &session.display().to_string(),
            ],
        );
        assert!(
            child.wait_stderr("ARMED", Duration::from_secs(10)),
            "not armed: {}",
            child.stderr()
        );
        std::thread::sleep(Duration::from_millis(1500));
        child.interrupt();
        let o = child.finish(Duration::from_secs(10));
        // Let the harness measure a few quiet milliseconds after the exit.
        std::thread::sleep(Duration::from_millis(100));
        pins = hil.pin_duties();
        o
    });
    assert!(o.status.success(), "{}", o.stderr);
    assert!(
        o.stdout.contains("ended: interrupted (Ctrl-C)"),
        "{}",
        o.stdout
    );
    assert!(
        pins.iter().any(|d| d[0] > 5000),
        "armed: throttle at the pins"
    );
    assert_eq!(pins.last(), Some(&[0; 4]), "the interrupt cut the pins");
    let (s, recs) = records(&session);
    assert_eq!(recorded_rows(&o.stdout), recs.len() as u64);
    let disarm = s
        .events
        .iter()
        .find(|e| e.kind == "disarm")
        .expect("a disarm event");
    assert!(disarm.zeroes_duties());
    assert!(recs[disarm.row as usize..]
        .iter()
        .all(|r| !r.armed && r.duties.to_array() == [0.0; 4]));
    assert!(recs.len() > disarm.row as usize, "rows after the disarm");
}
