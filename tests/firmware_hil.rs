//! Firmware in the loop: the rig's C firmware running in simavr (`firmware/hil/run`), its plant
//! the project's own `PlantSim` through `dtras plant`, driven over the harness's pty by DTRAS
//! Studio's own `HardwareLoop` in real time (docs/hardware.md, "Firmware in the loop").
//!
//! Without avr-gcc/simavr (and no firmware built) the simavr tests print one line saying what to
//! install and pass; CI installs them and builds the firmware first (.ci/run), so there they run.
//! This machine is a virtual machine that sometimes oversleeps by 20–120 ms: the loop spin-waits,
//! the tests run one at a time, and a run the firmware's watchdog cut because this process
//! stalled (proved from the gaps in what it sent) is retried, at most 3 times.
//! `DTRAS_PLANT_BIN=PATH` runs another `dtras` binary as the plant (needed where worktrees share
//! one target directory and relink `target/debug/dtras` from either tree).
//!
//! Must not: leave a harness running (a `Hil` kills its process group on drop), or pass a run
//! that did not check what it names.

mod common;

use dtras::hardware::supervisor::{FaultReason, ARM_RISK_STATEMENT};
use dtras::hardware::transport::{open_port, SerialTransport};
use dtras::hardware::{HardwareLoop, HwCommand, HwLoopConfig, SupervisorState, Transport};
use dtras::link::{self, faults, status, FrameDecoder, LinkStats, Message, Telemetry};
use dtras::scenario::Scenario;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// One simavr run at a time: the harness needs a core, the spinning loop another (2-core VM).
static REAL_TIME: Mutex<()> = Mutex::new(());

/// Hold while a simavr test runs (a panicking test poisons the lock; the next one goes on).
fn real_time_slot() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Attempts for a run that this process's stalls may spoil.
const ATTEMPTS: usize = 3;

fn firmware_dir() -> PathBuf {
    common::root().join("firmware")
}

/// Whether the firmware in the loop can run here (see `common::firmware_ready`).
fn firmware_ready() -> bool {
    common::firmware_ready()
}

/// A scenario file in `dir` (parameters: the shipped default set), and the scenario loaded.
fn scenario_file(dir: &Path, name: &str, body: &str) -> (PathBuf, Scenario) {
    common::rig_scenario_file(dir, name, body)
}

/// Open loop at fixed duties, the beam starting at rest at its rest angle (rig_still.toml).
fn open_loop(dir: &Path, down: f64, up: f64) -> (PathBuf, Scenario) {
    scenario_file(
        dir,
        "hil_open_loop",
        &format!(
            r#"
[rates]
plant_hz = 1000.0
imu_hz = 110.0
control_hz = 500.0
[initial]
theta_deg = -11.2133
[controller]
kind = "open_loop"
[controller.open_loop.duties_pct]
down = {down}
up = {up}
left = 0.0
right = 0.0
[estimator]
kind = "ekf"
"#
        ),
    )
}

/// The CFSF pitch step of tests/hardware.rs (20° at 0.5 s after arming, EKF, 500 Hz).
fn cfsf_step(dir: &Path) -> (PathBuf, Scenario) {
    scenario_file(dir, "hil_cfsf_step", common::CFSF_PITCH_STEP)
}

/// The `dtras` binary that serves as the plant: `DTRAS_PLANT_BIN` if set (a target directory
/// shared by two worktrees relinks `target/debug/dtras` from either), else cargo's.
fn dtras_bin() -> PathBuf {
    std::env::var_os("DTRAS_PLANT_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_dtras")))
}

/// The harness (`firmware/hil/run MCU --plant "dtras plant --scenario S"`) while it runs.
struct Hil {
    child: Child,
    path: String,
    stderr: Arc<Mutex<String>>,
}

impl Hil {
    fn start(mcu: &str, scenario: &Path) -> Self {
        let plant = format!(
            "'{}' plant --scenario '{}'",
            dtras_bin().display(),
            scenario.display()
        );
        let mut child = Command::new(firmware_dir().join("hil/run"))
            .args([mcu, "--duration-s", "120", "--plant", &plant])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start firmware/hil/run");
        let stderr = Arc::new(Mutex::new(String::new()));
        let mut err = child.stderr.take().expect("stderr piped");
        let e2 = stderr.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n @ 1..) = err.read(&mut buf) {
                if let Ok(mut s) = e2.lock() {
                    s.push_str(&String::from_utf8_lossy(&buf[..n]));
                }
            }
        });
        let mut line = String::new();
        BufReader::new(child.stdout.take().expect("stdout piped"))
            .read_line(&mut line)
            .expect("read the pty path");
        let path = line.trim().to_string();
        let hil = Self {
            child,
            path,
            stderr,
        };
        assert!(
            hil.path.starts_with("/dev/"),
            "first stdout line of hil/run is not a pty path: {:?}; stderr: {}",
            hil.path,
            hil.stderr()
        );
        hil
    }
    fn stderr(&self) -> String {
        std::thread::sleep(Duration::from_millis(50));
        self.stderr.lock().map(|s| s.clone()).unwrap_or_default()
    }
}

impl Drop for Hil {
    fn drop(&mut self) {
        // SIGTERM lets the harness close the plant's stdin (the plant then exits 0 on EOF).
        let pid = self.child.id() as libc::pid_t;
        // SAFETY: kill(2) on our own child's pid; no memory is involved.
        unsafe {
            libc::kill(pid, libc::SIGTERM);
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

/// What crossed the port, with the wall time this process read or wrote it.
#[derive(Default)]
struct TapLog {
    /// Messages from the MCU.
    rx: Vec<(Instant, Message)>,
    /// Frames the loop sent and the tap forwarded: (time, seq, message).
    tx: Vec<(Instant, u8, Message)>,
}

/// The test's handles on a [`Tap`].
#[derive(Clone, Default)]
struct TapCtl {
    log: Arc<Mutex<TapLog>>,
    /// While set, the loop's writes are swallowed: the PC has gone silent.
    mute: Arc<AtomicBool>,
    /// Bytes to put on the wire before the loop's next frame.
    inject: Arc<Mutex<Vec<u8>>>,
}

impl TapCtl {
    fn telemetry(&self) -> Vec<(Instant, Telemetry)> {
        let log = self.log.lock().expect("lock");
        log.rx
            .iter()
            .filter_map(|(t, m)| match m {
                Message::Telemetry(tl) => Some((*t, *tl)),
                _ => None,
            })
            .collect()
    }
    fn sent(&self) -> Vec<(Instant, u8, Message)> {
        self.log.lock().expect("lock").tx.clone()
    }
    fn mcu_now_us(&self) -> Option<u32> {
        self.telemetry().last().map(|(_, t)| t.mcu_time_us)
    }
    /// Wait until `dt_us` of MCU time has passed (telemetry `mcu_time_us`): the harness slips
    /// when the host starves it, so wall time is not the rig's time. False after `wall`.
    fn wait_mcu(&self, dt_us: u32, wall: Duration) -> bool {
        let t0 = Instant::now();
        let mut start = None;
        while t0.elapsed() < wall {
            if let Some(now) = self.mcu_now_us() {
                let s = *start.get_or_insert(now);
                if now.wrapping_sub(s) >= dt_us {
                    return true;
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }
    /// The largest gap between two frames this process sent at or after `since` [s].
    fn largest_send_gap_s(&self, since: Instant, until: Instant) -> f64 {
        let times: Vec<Instant> = self
            .sent()
            .iter()
            .map(|(t, _, _)| *t)
            .filter(|t| *t >= since && *t <= until)
            .collect();
        times
            .windows(2)
            .map(|w| (w[1] - w[0]).as_secs_f64())
            .fold(0.0, f64::max)
    }
}

/// The project's serial transport with both directions decoded into a [`TapLog`].
struct Tap {
    inner: SerialTransport,
    ctl: TapCtl,
    rx_dec: FrameDecoder,
    tx_dec: FrameDecoder,
}

impl Transport for Tap {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), dtras::hardware::TransportError> {
        if self.ctl.mute.load(Ordering::Relaxed) {
            return Ok(());
        }
        let junk = std::mem::take(&mut *self.ctl.inject.lock().expect("lock"));
        if !junk.is_empty() {
            self.inner.write_all(&junk)?;
        }
        self.inner.write_all(bytes)?;
        let t = Instant::now();
        let mut log = self.ctl.log.lock().expect("lock");
        self.tx_dec.feed(bytes, |seq, m| log.tx.push((t, seq, m)));
        Ok(())
    }
    fn read(
        &mut self,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, dtras::hardware::TransportError> {
        let n = self.inner.read(buf, timeout)?;
        if n > 0 {
            let t = Instant::now();
            let mut log = self.ctl.log.lock().expect("lock");
            self.rx_dec.feed(&buf[..n], |_, m| log.rx.push((t, m)));
        }
        Ok(n)
    }
}

/// What the loop thread reports, sampled by its `on_tick`.
#[derive(Debug, Clone, Default)]
struct Seen {
    state: Option<SupervisorState>,
    stats: LinkStats,
    hello_ack: Option<(u8, u16, u16)>,
    first_fault: Option<(Instant, SupervisorState)>,
}

/// A `HardwareLoop` on the harness's pty, in real time on its own thread.
struct LiveLoop {
    commands: std::sync::mpsc::Sender<HwCommand>,
    records: std::sync::mpsc::Receiver<dtras::sim::LoopRecord>,
    seen: Arc<Mutex<Seen>>,
    thread: Option<std::thread::JoinHandle<u64>>,
    tap: TapCtl,
}

impl LiveLoop {
    fn start(hil: &Hil, sc: &Scenario) -> Self {
        let inner = open_port(&hil.path, 500_000).expect("open the harness's pty");
        let tap = TapCtl::default();
        let port = Tap {
            inner,
            ctl: tap.clone(),
            rx_dec: FrameDecoder::new(),
            tx_dec: FrameDecoder::new(),
        };
        let cfg = HwLoopConfig {
            spin_wait: true,
            ..Default::default()
        };
        let lp = HardwareLoop::new(port, sc, cfg).expect("loop");
        let (commands, cmd_rx) = std::sync::mpsc::channel();
        let (rec_tx, records) = std::sync::mpsc::sync_channel(100_000);
        let seen = Arc::new(Mutex::new(Seen::default()));
        let s2 = seen.clone();
        let mut n = 0u64;
        let thread = std::thread::spawn(move || {
            lp.run(cmd_rx, rec_tx, move |_, l| {
                n += 1;
                if let Ok(mut s) = s2.lock() {
                    s.state = Some(l.state().clone());
                    // The statistics sort a window: every 25th tick is plenty.
                    if n % 25 == 0 {
                        s.stats = l.link_stats();
                    }
                    s.hello_ack = l.hello_ack;
                    if s.first_fault.is_none() && matches!(l.state(), SupervisorState::Fault(_)) {
                        s.first_fault = Some((Instant::now(), l.state().clone()));
                    }
                }
            })
            .expect("loop ran")
        });
        Self {
            commands,
            records,
            seen,
            thread: Some(thread),
            tap,
        }
    }
    fn seen(&self) -> Seen {
        self.seen.lock().expect("lock").clone()
    }
    fn wait_for(&self, limit: Duration, cond: impl Fn(&Seen) -> bool) -> bool {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if cond(&self.seen()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }
    fn send(&self, c: HwCommand) {
        self.commands.send(c).expect("loop thread alive");
    }
    /// Handshake, then arm and wait for the armed telemetry. `Err` if a fault came first.
    fn connect_and_arm(&self, hil: &Hil) -> Result<(), String> {
        assert!(
            self.wait_for(Duration::from_secs(5), |s| s.hello_ack.is_some()
                && s.state == Some(SupervisorState::Disarmed)),
            "no HelloAck and telemetry within 5 s: {:?}; harness stderr: {}",
            self.seen(),
            hil.stderr()
        );
        self.send(HwCommand::Arm(ARM_RISK_STATEMENT.into()));
        let armed = self.wait_for(Duration::from_secs(2), |s| {
            s.state == Some(SupervisorState::Armed) || s.first_fault.is_some()
        });
        assert!(armed, "did not arm within 2 s: {:?}", self.seen());
        if let Some((_, f)) = self.seen().first_fault {
            return Err(format!("fault while arming: {f:?}"));
        }
        let t = self.tap.clone();
        assert!(
            wait_until(Duration::from_secs(2), || t
                .telemetry()
                .last()
                .is_some_and(|(_, tl)| tl.status & status::ARMED != 0)),
            "the firmware never reported armed"
        );
        Ok(())
    }
    fn stop(mut self) -> Vec<dtras::sim::LoopRecord> {
        let _ = self.commands.send(HwCommand::Stop);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.records.try_iter().collect()
    }
}

fn wait_until(limit: Duration, cond: impl Fn() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

/// Run `attempt` up to [`ATTEMPTS`] times while it returns `Err` (a stall of this process
/// proved by a gap in what it sent), saying so; panic with the last reason.
fn with_retries(what: &str, mut attempt: impl FnMut() -> Result<(), String>) {
    let mut last = String::new();
    for k in 1..=ATTEMPTS {
        match attempt() {
            Ok(()) => return,
            Err(e) => {
                eprintln!("{what}: attempt {k}: {e}");
                last = e;
            }
        }
    }
    panic!("{what}: no run without a stall of this process in {ATTEMPTS} attempts; last: {last}");
}

/// A watchdog trip (or other fault) while commanding is excused only by a real gap > 90 ms in
/// what this process sent; otherwise the firmware (or the loop) is wrong and the test fails.
fn stall_or_fail(tap: &TapCtl, since: Instant, what: &str) -> String {
    let gap = tap.largest_send_gap_s(since, Instant::now());
    assert!(
        gap > 0.090,
        "{what} although this process never paused sending > 90 ms (largest gap {:.0} ms)",
        gap * 1e3
    );
    format!(
        "{what}: this process stalled {:.0} ms between two frames (the watchdog was right)",
        gap * 1e3
    )
}

/// Run `body` on an armed rig: the firmware for `mcu` in simavr, with the plant of the
/// scenario `make` writes into a temporary folder, and DTRAS Studio's hardware loop connected
/// and armed on its pty (`since`: when the loop started). Skips without the firmware tools,
/// runs one at a time, and retries a run a stall of this process cut ([`with_retries`]).
fn on_armed_rig(
    mcu: &str,
    what: &str,
    make: impl Fn(&Path) -> (PathBuf, Scenario),
    mut body: impl FnMut(LiveLoop, Instant) -> Result<(), String>,
) {
    if !firmware_ready() {
        return;
    }
    let _slot = real_time_slot();
    let dir = tempfile::tempdir().expect("tmp");
    let (path, sc) = make(dir.path());
    with_retries(what, || {
        let hil = Hil::start(mcu, &path);
        let lp = LiveLoop::start(&hil, &sc);
        let since = Instant::now();
        if let Err(e) = lp.connect_and_arm(&hil) {
            return Err(stall_or_fail(&lp.tap, since, &e));
        }
        body(lp, since)
    });
}

/// Telemetry every 2 ms of MCU time (500 Hz): the median gap between consecutive stamps, and at
/// least 80 % of the frames. The harness drops link bytes nobody reads (a full pty, as a UART
/// would), so a stall of this process under load loses frames without the firmware being late.
fn assert_telemetry_every_2_ms(tl: &[Telemetry]) {
    let mut gaps: Vec<u32> = tl
        .windows(2)
        .map(|w| w[1].mcu_time_us.wrapping_sub(w[0].mcu_time_us))
        .collect();
    gaps.sort_unstable();
    let median = gaps.get(gaps.len() / 2).copied().unwrap_or(0);
    assert!(
        (1_900..=2_100).contains(&median),
        "median telemetry gap {median} µs of MCU time (500 Hz: 2000 µs)"
    );
    let span_us: u64 = gaps.iter().map(|g| u64::from(*g)).sum();
    let expected = span_us as f64 / 2_000.0;
    assert!(
        gaps.len() as f64 >= 0.8 * expected,
        "only {} of {expected:.0} telemetry frames arrived",
        gaps.len()
    );
    if (gaps.len() as f64) < expected - 1.0 {
        eprintln!(
            "({} of {expected:.0} telemetry frames read: this process fell behind the pty)",
            gaps.len()
        );
    }
}

fn wire(d: f64) -> u16 {
    link::duty_to_wire(d)
}

#[test]
fn dtras_plant_speaks_the_plant_channel_and_exits_2_with_one_line_on_a_bad_step() {
    let sc = common::asset("scenarios/rig_still.toml");
    let mut child = Command::new(dtras_bin())
        .args(["plant", "--scenario"])
        .arg(&sc)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start dtras plant");
    let mut stdin = child.stdin.take().expect("stdin");
    let mut out = BufReader::new(child.stdout.take().expect("stdout"));
    let mut line = String::new();
    out.read_line(&mut line).expect("greeting");
    assert_eq!(line, "DTRAS-PLANT 1\n", "greeting before any input");
    // Each answer arrives before the next STEP is written: flushed per line.
    let mut fresh = 0;
    for k in 0..50u64 {
        writeln!(stdin, "STEP {} 0 0 0 0", k * 1000).expect("write");
        stdin.flush().expect("flush");
        line.clear();
        out.read_line(&mut line).expect("state");
        let f: Vec<&str> = line.trim_end().split(' ').collect();
        assert_eq!((f[0], f.len()), ("STATE", 14), "{line}");
        assert_eq!(f[1], (k * 1000).to_string());
        fresh += usize::from(f[4] == "1");
        if f[4] == "1" {
            let az: f64 = f[10].parse().expect("az");
            assert!((az - 9.81).abs() < 0.6, "accel z at rest {az}");
        }
    }
    assert!((4..=7).contains(&fresh), "110 Hz IMU over 50 ms: {fresh}");
    writeln!(stdin, "STEP 50000 0 0 nan 0").expect("write");
    drop(stdin);
    let o = child.wait_with_output().expect("wait");
    assert_eq!(o.status.code(), Some(2), "a bad line exits with status 2");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "one line on stderr: {err}");
    assert!(
        err.contains("line 51") && err.contains("duty left"),
        "{err}"
    );
    assert!(o.stdout.is_empty(), "no answer to the bad line");

    // End of file: status 0.
    let o = Command::new(dtras_bin())
        .args(["plant", "--scenario"])
        .arg(&sc)
        .stdin(Stdio::null())
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(String::from_utf8_lossy(&o.stdout), "DTRAS-PLANT 1\n");
}

#[test]
fn atmega2560_handshake_imu_at_rest_and_duties_at_the_pins_moving_the_plants_beam() {
    if !firmware_ready() {
        return;
    }
    let _slot = real_time_slot();
    let dir = tempfile::tempdir().expect("tmp");
    let (down, up) = (58.0, 50.0);
    let (path, sc) = open_loop(dir.path(), down, up);
    with_retries("atmega2560 duties", || {
        let hil = Hil::start("atmega2560", &path);
        let lp = LiveLoop::start(&hil, &sc);
        assert!(
            lp.wait_for(Duration::from_secs(5), |s| s.hello_ack.is_some()),
            "no HelloAck within 5 s; harness stderr: {}",
            hil.stderr()
        );
        assert_eq!(
            lp.seen().hello_ack,
            Some((2, 7400, 500)),
            "HelloAck: version 2, ceiling 74 %, 500 Hz"
        );
        // Disarmed, 0.5 s of MCU time: the beam at rest, outputs off, the plant's IMU arriving.
        let n0 = lp.tap.telemetry().len();
        assert!(
            lp.tap.wait_mcu(500_000, Duration::from_secs(5)),
            "telemetry stalls"
        );
        let rest: Vec<Telemetry> = lp.tap.telemetry()[n0..].iter().map(|x| x.1).collect();
        assert_telemetry_every_2_ms(&rest);
        assert!(rest
            .iter()
            .all(|t| t.status & status::ARMED == 0 && t.duty_echo == [0; 4]));
        let fresh: Vec<&Telemetry> = rest
            .iter()
            .filter(|t| t.status & status::IMU_FRESH != 0)
            .collect();
        let share = fresh.len() as f64 / rest.len() as f64;
        assert!(
            (share - 110.0 / 500.0).abs() < 0.04,
            "IMU fresh in {share:.3} of frames (110 Hz over 500 Hz)"
        );
        // Accel z at rest: g cos(−11.21°) with the scenario's noise and invented calibration
        // errors (a few %): 9.81 ± 0.5 m/s², averaged over ~110 samples.
        let az = fresh
            .iter()
            .map(|t| f64::from(t.accel[2]) / 100.0)
            .sum::<f64>()
            / fresh.len() as f64;
        assert!((az - 9.81).abs() < 0.5, "accel z at rest {az:.3} m/s²");
        let p0 = rest[0].enc_pitch;
        assert!(
            rest.iter()
                .all(|t| (t.enc_pitch - p0).abs() <= 1 && t.enc_yaw.abs() <= 1),
            "encoders still at rest: pitch {:?}",
            rest.iter().map(|t| t.enc_pitch).collect::<Vec<_>>()
        );
        // Armed: the open-loop duties go out, the firmware echoes them (0.01 % resolution,
        // exact), the pins carry them to the plant, and the beam moves.
        if let Err(e) = lp.connect_and_arm(&hil) {
            let since = lp.tap.sent().first().map_or_else(Instant::now, |x| x.0);
            return Err(stall_or_fail(&lp.tap, since, &e));
        }
        let armed_at = Instant::now();
        let n1 = lp.tap.telemetry().len();
        assert!(
            lp.tap.wait_mcu(1_000_000, Duration::from_secs(5)),
            "telemetry stalls"
        );
        let seen = lp.seen();
        let tl: Vec<Telemetry> = lp.tap.telemetry()[n1..].iter().map(|x| x.1).collect();
        let stats = seen.stats;
        let tap = lp.tap.clone();
        lp.stop();
        if seen.first_fault.is_some() {
            return Err(stall_or_fail(&tap, armed_at, "a fault while armed"));
        }
        let want = [wire(down), wire(up), 0, 0];
        let last = tl.last().expect("telemetry");
        assert_eq!(last.duty_echo, want, "duty_echo of the commanded duties");
        assert!(last.status & status::ARMED != 0 && last.faults & faults::WATCHDOG == 0);
        let moved = last.enc_pitch - p0;
        assert!(
            moved.abs() > 100,
            "1 s at {down}/{up} % moved the pitch encoder only {moved} counts: the duties did \
             not reach the plant"
        );
        // Every command's seq comes back in the firmware's cmd_echo (link protocol v2).
        assert!(
            stats.rtt.samples > 100,
            "round trips closed: {:?}",
            stats.rtt
        );
        eprintln!(
            "atmega2560 open loop {down}/{up} %: pitch moved {moved} counts in 1 s; round trip \
             (telemetry → command, simavr) {:?}",
            stats.rtt
        );
        Ok(())
    });
}

#[test]
fn atmega2560_watchdog_cuts_the_outputs_100_ms_of_mcu_time_after_the_pc_goes_silent() {
    on_armed_rig(
        "atmega2560",
        "atmega2560 watchdog",
        |d| open_loop(d, 56.0, 51.5),
        |lp, since| {
            assert!(
                lp.tap.wait_mcu(300_000, Duration::from_secs(4)),
                "telemetry stalls"
            );
            // The PC goes silent: the loop keeps ticking, nothing reaches the wire.
            lp.tap.mute.store(true, Ordering::Relaxed);
            let muted_at = Instant::now();
            let n_mute = lp.tap.telemetry().len();
            assert!(
                lp.tap.wait_mcu(300_000, Duration::from_secs(4)),
                "telemetry stalls"
            );
            let tap = lp.tap.clone();
            let seen = lp.seen();
            lp.stop();
            // A fault before the silence: a stall of ours tripped it (proved by a gap) or a bug.
            if let Some((t, f)) = &seen.first_fault {
                if *t < muted_at {
                    return Err(stall_or_fail(
                        &tap,
                        since,
                        &format!("{f:?} before the silence"),
                    ));
                }
            }
            let sent = tap.sent();
            let (_, last_seq, _) = *sent.last().expect("frames sent");
            let tl: Vec<Telemetry> = tap.telemetry().iter().map(|x| x.1).collect();
            assert!(
                tl[..n_mute]
                    .iter()
                    .all(|t| t.faults & faults::WATCHDOG == 0),
                "watchdog bit while commanding"
            );
            // The first telemetry echoing the last frame came ≤ 2 ms after it arrived; the first
            // disarmed one ≤ 2 ms after the cut: 100 ms ± one telemetry period on the MCU's clock.
            let i_cmd = (0..tl.len())
                .rev()
                .take_while(|&i| tl[i].cmd_echo == last_seq)
                .last()
                .expect("telemetry echoes the last frame");
            let i_cut = (i_cmd..tl.len())
                .find(|&i| tl[i].status & status::ARMED == 0)
                .expect("the watchdog disarmed the rig");
            // The bound needs the frames just before both edges: a frame lost there (this
            // process fell behind the pty) moves an edge by 2 ms; such a run is retried.
            let gap_before = |i: usize| tl[i].mcu_time_us.wrapping_sub(tl[i - 1].mcu_time_us);
            if i_cmd == 0 || gap_before(i_cmd) > 2_500 || gap_before(i_cut) > 2_500 {
                return Err("a telemetry frame at the last command or the cut was not read".into());
            }
            let (t_cmd, cut) = (tl[i_cmd].mcu_time_us, tl[i_cut]);
            let dt_us = cut.mcu_time_us.wrapping_sub(t_cmd);
            assert!(
                (96_000..=104_000).contains(&dt_us),
                "cut {dt_us} µs of MCU time after the last command (100 ms ± 2 ms)"
            );
            assert!(cut.faults & faults::WATCHDOG != 0, "fault bit 0: {cut:?}");
            assert_eq!(cut.duty_echo, [0; 4], "outputs cut: {cut:?}");
            assert!(
                tl[i_cmd..i_cut]
                    .iter()
                    .all(|t| t.duty_echo == [wire(56.0), wire(51.5), 0, 0]),
                "the outputs ran until the cut"
            );
            assert!(tl[i_cut..]
                .iter()
                .all(|t| t.duty_echo == [0; 4] && t.status & status::ARMED == 0));
            assert_eq!(
                seen.first_fault.map(|f| f.1),
                Some(SupervisorState::Fault(FaultReason::RigWatchdog)),
                "the loop reports the rig's watchdog"
            );
            eprintln!("atmega2560 watchdog: cut {dt_us} µs of MCU time after the last command");
            Ok(())
        },
    );
}

#[test]
fn atmega2560_garbage_is_counted_as_bad_frames_and_an_emergency_stop_zeroes_the_duties_at_once() {
    on_armed_rig(
        "atmega2560",
        "atmega2560 bad frames and E-stop",
        |d| open_loop(d, 56.0, 51.5),
        |lp, since| {
            assert!(
                lp.tap.wait_mcu(100_000, Duration::from_secs(4)),
                "telemetry stalls"
            );
            let clean = lp.tap.telemetry().len();
            // Garbage: a frame with a flipped payload byte (CRC fails), then noise between zero
            // delimiters (COBS/length fails).
            let mut f = [0u8; link::MAX_FRAME];
            let k = link::encode_frame(&Message::Heartbeat { pc_time_ms: 1234 }, 99, &mut f);
            let mut junk = f[..k].to_vec();
            junk[2] ^= 0x01;
            junk.extend_from_slice(&[0x00, 0x13, 0x37, 0xde, 0xad, 0xbe, 0xef, 0x00]);
            *lp.tap.inject.lock().expect("lock") = junk;
            assert!(
                wait_until(Duration::from_secs(1), || lp
                    .tap
                    .inject
                    .lock()
                    .expect("lock")
                    .is_empty()),
                "the garbage was never written"
            );
            assert!(
                lp.tap.wait_mcu(50_000, Duration::from_secs(4)),
                "telemetry stalls"
            );
            let tl: Vec<Telemetry> = lp.tap.telemetry().iter().map(|x| x.1).collect();
            assert!(
                tl[..clean]
                    .iter()
                    .all(|t| t.faults & faults::BAD_FRAME == 0),
                "bad-frame bit before the garbage"
            );
            assert!(
                tl[clean..]
                    .iter()
                    .any(|t| t.faults & faults::BAD_FRAME != 0),
                "garbage on the link never set fault bit 1 (BAD_FRAME)"
            );
            // The link survives it: still armed, still driven.
            let last = tl.last().expect("telemetry");
            assert!(
                last.status & status::ARMED != 0,
                "garbage disarmed the rig: {last:?}"
            );
            assert_eq!(last.duty_echo, [wire(56.0), wire(51.5), 0, 0]);
            // E-stop: the loop sends zero duties and Disarm at once; the very first telemetry that
            // acknowledges either frame already shows the outputs at zero.
            let stop_at = Instant::now();
            lp.send(HwCommand::EmergencyStop);
            assert!(lp.wait_for(Duration::from_secs(1), |s| s.state
                == Some(SupervisorState::Fault(FaultReason::EmergencyStop))));
            assert!(
                lp.tap.wait_mcu(20_000, Duration::from_secs(4)),
                "telemetry stalls"
            );
            let tap = lp.tap.clone();
            let seen = lp.seen();
            lp.stop();
            if let Some((t, f)) = &seen.first_fault {
                if *t < stop_at {
                    return Err(stall_or_fail(
                        &tap,
                        since,
                        &format!("{f:?} before the E-stop"),
                    ));
                }
            }
            let sent = tap.sent();
            let zero = sent
                .iter()
                .find(|(t, _, m)| *t >= stop_at && *m == Message::SetDuties { duties: [0; 4] })
                .expect("the E-stop sent zero duties");
            let disarm = sent
                .iter()
                .find(|(t, _, m)| *t >= stop_at && *m == Message::Disarm)
                .expect("the E-stop sent Disarm");
            let zero_to_disarm = disarm.0.duration_since(zero.0);
            assert!(
                zero_to_disarm < Duration::from_millis(5),
                "{zero_to_disarm:?}"
            );
            let after: Vec<(Instant, Telemetry)> = tap
                .telemetry()
                .into_iter()
                .filter(|(t, _)| *t >= zero.0)
                .collect();
            // The loop's heartbeat of the same tick follows the two stop frames, so the echo may
            // name any frame sent from the zero duties on (the firmware handles frames in order;
            // these are a few dozen frames, far from the 256-frame seq wrap).
            let stop_seqs: Vec<u8> = sent
                .iter()
                .filter(|(t, _, _)| *t >= zero.0)
                .map(|x| x.1)
                .collect();
            assert!(stop_seqs.len() < 200 && stop_seqs.contains(&disarm.1));
            let ack = after
                .iter()
                .position(|(_, t)| stop_seqs.contains(&t.cmd_echo))
                .expect("telemetry acknowledges the E-stop");
            let (_, first) = after[ack];
            assert_eq!(
                first.duty_echo, [0; 4],
                "first telemetry after the E-stop: {first:?}"
            );
            assert!(
                after[ack..].iter().all(|(_, t)| t.duty_echo == [0; 4]),
                "duties came back after the E-stop"
            );
            // Every telemetry acknowledging the Disarm (or a later frame) is disarmed: exact,
            // even when a busy host loses a telemetry frame on the pty.
            let from_disarm: Vec<u8> = sent
                .iter()
                .filter(|(t, _, _)| *t >= disarm.0)
                .map(|x| x.1)
                .collect();
            let acks: Vec<&Telemetry> = after
                .iter()
                .map(|(_, t)| t)
                .filter(|t| from_disarm.contains(&t.cmd_echo))
                .collect();
            assert!(!acks.is_empty(), "no telemetry acknowledges the Disarm");
            assert!(
                acks.iter().all(|t| t.status & status::ARMED == 0),
                "armed after the Disarm was handled: {acks:?}"
            );
            Ok(())
        },
    );
}

#[test]
fn atmega2560_cfsf_pitch_step_closes_the_loop_through_the_simulated_mcu() {
    on_armed_rig(
        "atmega2560",
        "atmega2560 CFSF step",
        cfsf_step,
        |lp, since| {
            // 0.5 s to the step, then 3.5 s to settle (CFSF settles in ~2 s in tests/control.rs).
            assert!(
                lp.tap.wait_mcu(4_000_000, Duration::from_secs(12)),
                "telemetry stalls"
            );
            let tap = lp.tap.clone();
            let seen = lp.seen();
            let recs = lp.stop();
            if let Some((_, f)) = &seen.first_fault {
                return Err(stall_or_fail(
                    &tap,
                    since,
                    &format!("{f:?} during the step"),
                ));
            }
            let armed: Vec<_> = recs.iter().filter(|r| r.armed).collect();
            assert!(armed.len() > 1000, "armed for {} ticks", armed.len());
            assert!(
                armed.iter().any(|r| r.imu_fresh),
                "IMU samples reach the estimator"
            );
            // The last second: within 2° of the 20° reference on the encoder angle the firmware
            // reports — the tolerance of the simulation (tests/control.rs) and of the emulator run
            // in tests/hardware.rs; the firmware adds only 0.01 % duty quantisation, 0.5 µs PWM
            // ticks and ≤ 2 ms of telemetry delay, far inside it.
            let t_end = armed.last().expect("armed").t_s;
            let last_s: Vec<_> = armed.iter().filter(|r| r.t_s > t_end - 1.0).collect();
            for r in &last_s {
                let th = r.truth.theta_rad.to_degrees();
                assert!((th - 20.0).abs() < 2.0, "θ = {th:.2}° at {:.2} s", r.t_s);
            }
            let mean = last_s
                .iter()
                .map(|r| r.truth.theta_rad.to_degrees())
                .sum::<f64>()
                / last_s.len() as f64;
            eprintln!(
                "atmega2560 CFSF step: θ over the last second {mean:.2}° (reference 20°); round \
             trip telemetry → command through simavr: {:?}",
                seen.stats.rtt
            );
            Ok(())
        },
    );
}

#[test]
fn atmega128_shakes_hands_arms_and_streams_telemetry_with_the_plants_imu() {
    let (down, up) = (56.0, 51.5);
    on_armed_rig(
        "atmega128",
        "atmega128",
        |d| open_loop(d, down, up),
        |lp, since| {
            assert_eq!(lp.seen().hello_ack, Some((2, 7400, 500)));
            let n0 = lp.tap.telemetry().len();
            assert!(
                lp.tap.wait_mcu(500_000, Duration::from_secs(5)),
                "telemetry stalls"
            );
            let tap = lp.tap.clone();
            let seen = lp.seen();
            lp.stop();
            if let Some((_, f)) = &seen.first_fault {
                return Err(stall_or_fail(&tap, since, &format!("{f:?} while armed")));
            }
            let tl: Vec<Telemetry> = tap.telemetry()[n0..].iter().map(|x| x.1).collect();
            assert_telemetry_every_2_ms(&tl);
            assert!(
                tl.iter().all(|t| t.status & status::ARMED != 0),
                "armed throughout"
            );
            // The ATmega128's duties come from its timer registers (docs/hardware.md): exact.
            assert!(tl
                .iter()
                .skip(2)
                .all(|t| t.duty_echo == [wire(down), wire(up), 0, 0]));
            let fresh: Vec<&Telemetry> = tl
                .iter()
                .filter(|t| t.status & status::IMU_FRESH != 0)
                .collect();
            assert!(fresh.len() > 40, "IMU samples: {} in 0.5 s", fresh.len());
            let az = fresh
                .iter()
                .map(|t| f64::from(t.accel[2]) / 100.0)
                .sum::<f64>()
                / fresh.len() as f64;
            // The motors run: the accelerometer sees the beam accelerate and the vibration, so a
            // looser bound than at rest.
            assert!(az > 8.0 && az < 11.6, "accel z {az:.3} m/s²");
            let moved = tl.last().expect("telemetry").enc_pitch - tl[0].enc_pitch;
            assert!(
                moved.abs() > 20,
                "the plant's beam moves under the duties: {moved} counts"
            );
            Ok(())
        },
    );
}
