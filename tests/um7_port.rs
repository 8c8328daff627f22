//! The UM7 on its own port (issue 15, item 4): the hardware loop on the emulated rig (a pty)
//! with its IMU from an emulated UM7 on a second pty. Real time, real pseudo-terminals.
#![cfg(all(unix, feature = "hardware"))]

mod common;

use dtras::hardware::hw_loop::UM7_STALE_S;
use dtras::hardware::supervisor::{FaultReason, SupervisorState};
use dtras::hardware::{
    EmulatorConfig, HardwareLoop, HwCommand, HwLoopConfig, MemoryTransport, PtyRig, Um7Command,
    Um7CommandError, Um7Pty, Um7Status,
};
use dtras::scenario::Scenario;
use dtras::sensors::ImuSample;
use dtras::sim::LoopRecord;
use dtras::um7::command::Reply;
use dtras::um7::emulator::{CommandReplies, Um7EmulatorConfig, Um7Motion};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The real-time tests run one at a time (2 cores; the rig emulator and the loop want one each).
static REAL_TIME: Mutex<()> = Mutex::new(());

fn real_time_slot() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The rig at rest, motors off (the loop stays disarmed: these tests are about the IMU).
fn resting_rig() -> Scenario {
    common::scenario_from(
        r#"
name = "um7 port"
params = "../params/default.toml"
duration_s = 60.0
[controller]
kind = "open_loop"
[estimator]
kind = "ekf"
"#,
    )
}

/// What the UM7 feels in these tests: values no rig at rest reports (accel x 0.5 m/s²).
fn um7_sample() -> ImuSample {
    ImuSample {
        gyro_dps: [0.0; 3],
        accel_mps2: [0.5, -0.25, 9.7],
        mag_ut: [20.0, 5.0, -40.0],
    }
}

/// The injected gyro bias [°/s, rig axes].
const BIAS_DPS: [f64; 3] = [2.0, -3.0, 1.5];

fn um7_config() -> Um7EmulatorConfig {
    Um7EmulatorConfig {
        motion: Um7Motion::Fixed(um7_sample()),
        gyro_bias_dps: BIAS_DPS,
        ..Default::default()
    }
}

/// What the loop thread reports, sampled by its `on_tick`.
#[derive(Debug, Clone, Default)]
struct Seen {
    state: Option<SupervisorState>,
    frames_ok: u64,
    um7: Option<Um7Status>,
}

/// The emulated rig and UM7 on two pseudo-terminals and the loop on both, in real time.
struct Setup {
    rig: PtyRig,
    um7: Um7Pty,
    commands: Sender<HwCommand>,
    records: Receiver<LoopRecord>,
    seen: Arc<Mutex<Seen>>,
    thread: Option<JoinHandle<()>>,
}

impl Setup {
    fn start(um7_cfg: Um7EmulatorConfig) -> Self {
        let sc = resting_rig();
        let rig = PtyRig::new(&sc, EmulatorConfig::default()).expect("pty rig");
        let um7 = Um7Pty::new(um7_cfg).expect("pty um7");
        let port =
            dtras::hardware::transport::open_port(&rig.path().display().to_string(), 500_000)
                .expect("open the rig");
        let choice = dtras::hardware::ImuSourceChoice::Um7Port {
            path: um7.path().to_string(),
            baud_bd: 115_200,
        };
        let mut lp = HardwareLoop::new(port, &sc, HwLoopConfig::default()).expect("loop");
        lp.use_um7(choice.open().expect("open the UM7").expect("a UM7 port"));
        let (commands, cmd_rx) = std::sync::mpsc::channel();
        let (rec_tx, records) = std::sync::mpsc::sync_channel(100_000);
        let seen = Arc::new(Mutex::new(Seen::default()));
        let s2 = seen.clone();
        let thread = std::thread::spawn(move || {
            let mut n = 0u64;
            lp.run(cmd_rx, rec_tx, move |_, l| {
                n += 1;
                // Every 5th tick (100 Hz) is plenty; the status clones strings.
                if n % 5 != 0 {
                    return;
                }
                if let Ok(mut s) = s2.lock() {
                    s.state = Some(l.state().clone());
                    s.frames_ok = l.link_stats().frames_ok;
                    s.um7 = l.um7_status();
                }
            })
            .expect("the loop ran");
        });
        Self {
            rig,
            um7,
            commands,
            records,
            seen,
            thread: Some(thread),
        }
    }

    fn seen(&self) -> Seen {
        self.seen.lock().expect("lock").clone()
    }

    fn um7_status(&self) -> Um7Status {
        self.seen().um7.expect("the loop has a UM7 port")
    }

    /// Wait up to `limit` for `cond`; false on time-out.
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

    /// Wait until the UM7 has fed `n` samples and the rig's telemetry flows.
    fn wait_streaming(&self, n: u64) {
        assert!(
            self.wait_for(Duration::from_secs(5), |s| s.frames_ok > 100
                && s.um7.as_ref().is_some_and(|u| u.samples_fed >= n)),
            "rig telemetry and UM7 samples: {:?}",
            self.seen()
        );
    }

    /// Send a UM7 command and wait for its report (the report id goes up by one).
    fn um7_command(&self, c: Um7Command, limit: Duration) -> Result<f64, Um7CommandError> {
        let id = |s: &Seen| {
            s.um7
                .as_ref()
                .and_then(|u| u.last_command.as_ref())
                .map_or(0, |r| r.id)
        };
        let before = id(&self.seen());
        self.commands.send(HwCommand::Um7(c)).expect("send");
        assert!(
            self.wait_for(limit, |s| id(s) > before),
            "no report for {c}: {:?}",
            self.seen()
        );
        let r = self.um7_status().last_command.expect("a report");
        assert_eq!(r.command, c);
        r.result
    }

    /// Records that arrived so far.
    fn take_records(&self) -> Vec<LoopRecord> {
        self.records.try_iter().collect()
    }

    fn stop(mut self) -> Vec<LoopRecord> {
        let _ = self.commands.send(HwCommand::Stop);
        if let Some(t) = self.thread.take() {
            t.join().expect("join");
        }
        let recs = self.take_records();
        drop(self.um7);
        drop(self.rig);
        recs
    }
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn the_imu_comes_from_the_um7_on_its_own_port_and_the_rigs_telemetry_imu_is_ignored() {
    let _slot = real_time_slot();
    let s = Setup::start(um7_config());
    s.wait_streaming(100);
    let fed = s.um7_status().samples_fed;
    let recs = s.stop();
    let fresh: Vec<&LoopRecord> = recs.iter().filter(|r| r.imu_fresh).collect();
    assert!(
        fresh.len() as u64 >= fed && fed >= 100,
        "{} fresh IMU ticks, {fed} fed",
        fresh.len()
    );
    // Every IMU sample the estimator got is the UM7's (f32 on the wire): the rig's telemetry
    // IMU (at rest: accel ≈ (0, 0, 9.81) with noise) never reached it.
    let want = um7_sample();
    for r in &fresh {
        assert!(close(r.imu.gyro_dps, BIAS_DPS, 1e-5), "{:?}", r.imu);
        assert!(
            close(r.imu.accel_mps2, want.accel_mps2, 1e-5),
            "{:?}",
            r.imu
        );
        assert!(close(r.imu.mag_ut, want.mag_ut, 1e-4), "{:?}", r.imu);
    }
    // The record's IMU is the measurement the loop stage got (`PlantReadout::imu`).
}

#[test]
fn setting_the_um7_rate_changes_the_sample_rate_the_loop_sees() {
    let _slot = real_time_slot();
    let s = Setup::start(um7_config());
    s.wait_streaming(50);
    std::thread::sleep(Duration::from_millis(1200));
    let before = s.um7_status().sample_rate_hz;
    assert!(
        (90.0..=110.0).contains(&before),
        "at power-up 100 Hz: {before}"
    );
    let took = s
        .um7_command(
            Um7Command::SetBroadcastRate { rate_hz: 25 },
            Duration::from_secs(2),
        )
        .expect("the UM7 took the rate");
    assert!(took < 0.5, "{took} s");
    assert_eq!(s.um7.view().all_processed_rate_hz, 25);
    // Two whole measuring windows at the new rate.
    s.take_records();
    std::thread::sleep(Duration::from_millis(2200));
    let after = s.um7_status().sample_rate_hz;
    let recs = s.stop();
    assert!(
        (22.0..=28.0).contains(&after),
        "after the change: {after} Hz"
    );
    let t_end = recs.last().expect("records").t_s;
    let last_second = recs
        .iter()
        .filter(|r| r.imu_fresh && r.t_s > t_end - 1.0)
        .count();
    assert!(
        (21..=29).contains(&last_second),
        "{last_second} IMU samples in the last second"
    );
}

#[test]
fn zero_gyros_removes_an_injected_gyro_bias() {
    let _slot = real_time_slot();
    let s = Setup::start(um7_config());
    s.wait_streaming(20);
    let biased: Vec<LoopRecord> = s
        .take_records()
        .into_iter()
        .filter(|r| r.imu_fresh)
        .collect();
    assert!(biased.iter().all(|r| close(r.imu.gyro_dps, BIAS_DPS, 1e-5)));
    let took = s
        .um7_command(Um7Command::ZeroGyros, Duration::from_secs(4))
        .expect("the UM7 zeroed its gyros");
    // The emulated UM7 averages for 0.5 s before it answers.
    assert!((0.5..2.0).contains(&took), "took {took} s");
    let trim = s.um7.view().gyro_trim_dps;
    assert!(close(trim, BIAS_DPS.map(|b| -b), 1e-9), "{trim:?}");
    s.take_records();
    std::thread::sleep(Duration::from_millis(300));
    let recs = s.stop();
    let zeroed: Vec<&LoopRecord> = recs.iter().filter(|r| r.imu_fresh).collect();
    assert!(zeroed.len() > 10, "{} samples after zeroing", zeroed.len());
    for r in zeroed {
        assert!(
            close(r.imu.gyro_dps, [0.0; 3], 1e-5),
            "{:?}",
            r.imu.gyro_dps
        );
    }
}

#[test]
fn a_silent_um7_is_reported_stale_and_the_loop_runs_on_without_imu_updates() {
    let _slot = real_time_slot();
    let s = Setup::start(um7_config());
    s.wait_streaming(20);
    assert!(!s.um7_status().stale);
    s.um7.set_silent(true);
    let t_silent = Instant::now();
    assert!(
        s.wait_for(Duration::from_secs(2), |x| x
            .um7
            .as_ref()
            .is_some_and(|u| u.stale)),
        "{:?}",
        s.um7_status()
    );
    let noticed = t_silent.elapsed().as_secs_f64();
    // Counted from the last sample, which may have arrived up to one 10 ms period before the
    // silence began.
    assert!(
        noticed >= UM7_STALE_S - 0.011,
        "stale after {noticed} s (threshold {UM7_STALE_S} s)"
    );
    let frames = s.seen().frames_ok;
    s.take_records();
    std::thread::sleep(Duration::from_millis(300));
    let st = s.um7_status();
    assert!(
        st.stale && st.last_sample_age_s.is_some_and(|a| a > UM7_STALE_S),
        "{st:?}"
    );
    let quiet = s.take_records();
    assert!(quiet.len() > 100, "the loop runs on: {} ticks", quiet.len());
    assert!(
        quiet.iter().all(|r| !r.imu_fresh),
        "no IMU updates while silent"
    );
    let seen = s.seen();
    assert!(seen.frames_ok > frames, "the rig link carries on");
    // A silent UM7 is not a supervisor fault (the rig link alone can fault the loop).
    assert!(
        matches!(
            seen.state,
            Some(SupervisorState::Disarmed)
                | Some(SupervisorState::Fault(FaultReason::TelemetryLost))
        ),
        "{:?}",
        seen.state
    );
    s.um7.set_silent(false);
    assert!(
        s.wait_for(Duration::from_secs(2), |x| x.um7.as_ref().is_some_and(
            |u| !u.stale && u.last_sample_age_s.is_some_and(|a| a < 0.1)
        )),
        "back: {:?}",
        s.um7_status()
    );
    let recs = s.stop();
    assert!(recs.iter().any(|r| r.imu_fresh), "samples again");
}

#[test]
fn a_corrupted_um7_stream_is_counted_and_never_fed() {
    let _slot = real_time_slot();
    let s = Setup::start(Um7EmulatorConfig {
        corrupt: 0.15,
        non_finite: 0.1,
        ..um7_config()
    });
    s.wait_streaming(150);
    // Stop the stream (the port stays open) and let the loop read what is on the way.
    s.um7.set_silent(true);
    std::thread::sleep(Duration::from_millis(300));
    let st = s.um7_status();
    let emu = s.um7.view().stats;
    let recs = s.stop();
    assert!(
        emu.corrupted_injected > 10 && emu.non_finite_injected > 5,
        "{emu:?}"
    );
    // Each corrupted packet is one rejected packet; each NaN one refused sample; only the
    // rest reached the estimator.
    assert_eq!(st.bad_packets, emu.corrupted_injected, "{st:?} vs {emu:?}");
    assert_eq!(
        st.non_finite_refused, emu.non_finite_injected,
        "{st:?} vs {emu:?}"
    );
    assert_eq!(
        st.samples_fed + st.samples_superseded,
        emu.broadcasts_sent - emu.corrupted_injected - emu.non_finite_injected,
        "{st:?} vs {emu:?}"
    );
    let fresh = recs.iter().filter(|r| r.imu_fresh).count() as u64;
    assert_eq!(fresh, st.samples_fed, "one fed sample a fresh tick");
    for r in recs.iter().filter(|r| r.imu_fresh) {
        assert!(r.imu.is_finite(), "{:?}", r.imu);
        assert!(close(r.imu.gyro_dps, BIAS_DPS, 1e-5), "{:?}", r.imu);
        assert!(
            close(r.imu.accel_mps2, um7_sample().accel_mps2, 1e-5),
            "{:?}",
            r.imu
        );
    }
    assert!(r_estimate_finite(&recs));
}

fn r_estimate_finite(recs: &[LoopRecord]) -> bool {
    recs.iter()
        .all(|r| r.estimate.state.to_array().iter().all(|v| v.is_finite()))
}

#[test]
fn a_um7_that_refuses_or_does_not_answer_reports_a_typed_failure() {
    let _slot = real_time_slot();
    let s = Setup::start(Um7EmulatorConfig {
        replies: CommandReplies::Fail,
        ..um7_config()
    });
    s.wait_streaming(10);
    let e = s
        .um7_command(
            Um7Command::SetBroadcastRate { rate_hz: 50 },
            Duration::from_secs(2),
        )
        .expect_err("the UM7 refused");
    assert_eq!(
        e,
        Um7CommandError::Refused {
            command: Um7Command::SetBroadcastRate { rate_hz: 50 },
            register: 0x03,
            reply: Reply::Failed,
        }
    );
    assert!(e.to_string().contains("0x03"), "{e}");
    assert_eq!(s.um7.view().all_processed_rate_hz, 100, "nothing changed");
    s.stop();

    let s = Setup::start(Um7EmulatorConfig {
        replies: CommandReplies::Ignore,
        ..um7_config()
    });
    s.wait_streaming(10);
    let e = s
        .um7_command(Um7Command::ZeroGyros, Duration::from_secs(5))
        .expect_err("no answer");
    match &e {
        Um7CommandError::Timeout {
            command: Um7Command::ZeroGyros,
            register: 0xAD,
            waited_s,
        } => assert!((3.0..3.5).contains(waited_s), "{e}"),
        other => panic!("{other:?}"),
    }
    // A second command while one waits is refused, the first goes on.
    s.commands
        .send(HwCommand::Um7(Um7Command::ZeroGyros))
        .expect("send");
    let e = s
        .um7_command(
            Um7Command::SetBroadcastRate { rate_hz: 10 },
            Duration::from_secs(1),
        )
        .expect_err("busy");
    assert!(matches!(e, Um7CommandError::Busy { .. }), "{e:?}");
    assert_eq!(s.um7_status().pending, Some(Um7Command::ZeroGyros));
    s.stop();
}

#[test]
fn without_a_um7_port_a_um7_command_is_refused_and_the_link_imu_is_used() {
    let sc = resting_rig();
    let (a, _mcu) = MemoryTransport::pair();
    let mut lp = HardwareLoop::new(a, &sc, HwLoopConfig::default()).expect("loop");
    assert!(lp.um7_status().is_none());
    lp.handle(HwCommand::Um7(Um7Command::ZeroGyros), 0.0)
        .expect("not an arm command");
    let e = lp.setting_error.clone().expect("refused");
    assert_eq!(
        e,
        Um7CommandError::NoUm7Port {
            command: Um7Command::ZeroGyros
        }
        .to_string()
    );
}

#[test]
fn dtras_um7_emulate_prints_its_pty_and_broadcasts_the_given_bias() {
    use std::io::BufRead;
    let _slot = real_time_slot();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args([
            "um7",
            "emulate",
            "--rate-hz",
            "50",
            "--gyro-bias-dps",
            "1.5,-2.25,3",
            "--duration-s",
            "3",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("dtras runs");
    let mut first = String::new();
    std::io::BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("a line");
    let path = first.trim();
    assert!(path.starts_with("/dev/"), "{first:?}");
    let mut port = dtras::hardware::transport::open_port(path, 115_200).expect("open its pty");
    let mut dec = dtras::um7::Decoder::new();
    let mut src = dtras::um7::Um7ImuSource::default();
    let mut got = Vec::new();
    let mut buf = [0u8; 512];
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(700) {
        let n = dtras::hardware::Transport::read(&mut port, &mut buf, Duration::from_millis(20))
            .expect("read");
        dec.feed(&buf[..n], |p| got.extend(src.push(&p)));
    }
    let _ = child.kill();
    let _ = child.wait();
    // 50 Hz for ~0.7 s, plus what the pty held from before the open.
    assert!((20..=60).contains(&got.len()), "{} samples", got.len());
    assert!(got.iter().all(
        |s| close(s.gyro_dps, [1.5, -2.25, 3.0], 1e-6) && (s.accel_mps2[2] - 9.81).abs() < 1e-5
    ));
}

/// A memory pipe that can be unplugged and plugged back in: `reopen` takes the end that the
/// test put into `next`.
struct Replug {
    cur: Option<MemoryTransport>,
    next: Arc<Mutex<Option<MemoryTransport>>>,
}

impl dtras::hardware::Transport for Replug {
    fn name(&self) -> String {
        "memory:um7".into()
    }
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), dtras::hardware::TransportError> {
        match &mut self.cur {
            Some(t) => t.write_all(bytes),
            None => Err(dtras::hardware::TransportError::Disconnected(
                "unplugged".into(),
            )),
        }
    }
    fn read(
        &mut self,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, dtras::hardware::TransportError> {
        let r = match &mut self.cur {
            Some(t) => t.read(buf, timeout),
            None => Err(dtras::hardware::TransportError::Disconnected(
                "unplugged".into(),
            )),
        };
        if r.is_err() {
            self.cur = None;
        }
        r
    }
    fn reopen(&mut self) -> Result<(), dtras::hardware::TransportError> {
        self.cur = self.next.lock().expect("lock").take();
        match self.cur {
            Some(_) => Ok(()),
            None => Err(dtras::hardware::TransportError::Disconnected(
                "still unplugged".into(),
            )),
        }
    }
}

#[test]
fn a_lost_um7_port_fails_its_command_is_reopened_and_feeds_samples_again() {
    use dtras::hardware::Transport;
    use dtras::um7::Um7Emulator;
    let sc = resting_rig();
    let (rig_end, _mcu) = MemoryTransport::pair();
    let mut lp = HardwareLoop::new(rig_end, &sc, HwLoopConfig::default()).expect("loop");
    let (loop_end, emu_end) = MemoryTransport::pair();
    let next = Arc::new(Mutex::new(None));
    lp.use_um7(Box::new(Replug {
        cur: Some(loop_end),
        next: next.clone(),
    }));
    let mut emu = Um7Emulator::new(um7_config());
    let mut emu_end = Some(emu_end);
    let t = std::cell::Cell::new(0.0);
    let run = |lp: &mut HardwareLoop<MemoryTransport>,
               emu: &mut Um7Emulator,
               emu_end: &mut Option<MemoryTransport>,
               ticks: usize| {
        let mut buf = [0u8; 512];
        for _ in 0..ticks {
            t.set(t.get() + 0.002);
            let t = t.get();
            if let Some(e) = emu_end.as_mut() {
                while let Ok(n @ 1..) = e.read(&mut buf, Duration::ZERO) {
                    emu.receive(t, &buf[..n]);
                }
                emu.advance(t);
                let out = emu.take_output();
                if !out.is_empty() {
                    e.write_all(&out).expect("write");
                }
            }
            lp.tick(t);
        }
    };
    run(&mut lp, &mut emu, &mut emu_end, 250);
    let st = lp.um7_status().expect("a UM7 port");
    assert!(st.samples_fed >= 45 && !st.port_lost, "{st:?}");
    // Zero the gyros, and pull the cable while the UM7 averages.
    lp.handle(HwCommand::Um7(Um7Command::ZeroGyros), t.get())
        .expect("not an arm command");
    run(&mut lp, &mut emu, &mut emu_end, 10);
    emu_end = None;
    run(&mut lp, &mut emu, &mut emu_end, 50);
    let st = lp.um7_status().expect("a UM7 port");
    assert!(st.port_lost && st.port_error.is_some(), "{st:?}");
    match st.last_command.map(|r| r.result) {
        Some(Err(Um7CommandError::Port { command, .. })) => {
            assert_eq!(command, Um7Command::ZeroGyros);
        }
        other => panic!("{other:?}"),
    }
    // A command while the port is lost fails at once, naming the port.
    lp.handle(
        HwCommand::Um7(Um7Command::SetBroadcastRate { rate_hz: 20 }),
        t.get(),
    )
    .expect("not an arm command");
    let st = lp.um7_status().expect("a UM7 port");
    let e = st.last_command.expect("report").result.expect_err("lost");
    assert!(e.to_string().contains("memory:um7"), "{e}");
    // Plugged in again (a powered-up UM7): reopened within the 0.5 s interval, samples again.
    let fed = st.samples_fed;
    let (loop_end, new_emu_end) = MemoryTransport::pair();
    *next.lock().expect("lock") = Some(loop_end);
    emu_end = Some(new_emu_end);
    let mut emu = Um7Emulator::new(um7_config());
    run(&mut lp, &mut emu, &mut emu_end, 500);
    let st = lp.um7_status().expect("a UM7 port");
    assert!(!st.port_lost && !st.stale, "{st:?}");
    assert!(st.samples_fed >= fed + 40, "{st:?}");
}
