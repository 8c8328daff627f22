//! Hardware-protocol tests that need no hardware: the UM7 decoder through `dtras um7 decode`.

use dtras::um7::command;
use std::process::Command;

fn float_batch(addr: u8, vals: &[f32]) -> Vec<u8> {
    let mut d = Vec::new();
    for v in vals {
        d.extend_from_slice(&v.to_be_bytes());
    }
    command::packet(0x80 | 0x40 | ((vals.len() as u8) << 2), addr, &d)
}

#[test]
fn um7_decode_prints_one_json_line_per_register_and_the_counts() {
    let mut s = b"\x00\xffjunk".to_vec();
    s.extend(float_batch(0x61, &[1.25, -2.5, 0.5]));
    // Euler batch 0x70..0x73: roll 10°, pitch −20°; yaw 90°; rates 1.5, −2 deg/s; yaw rate 4.
    let e = |hi: f64, lo: f64, k: f64| -> [u8; 4] {
        let h = u32::from(((hi * k).round() as i16) as u16);
        let l = u32::from(((lo * k).round() as i16) as u16);
        ((h << 16) | l).to_be_bytes()
    };
    let mut d = Vec::new();
    d.extend(e(10.0, -20.0, 91.02222));
    d.extend(e(90.0, 0.0, 91.02222));
    d.extend(e(1.5, -2.0, 16.0));
    d.extend(e(4.0, 0.0, 16.0));
    s.extend(command::packet(0x80 | 0x40 | (4 << 2), 0x70, &d));
    // A corrupted packet and a raw gyro XY packet.
    let mut bad = float_batch(0x65, &[9.81]);
    bad[6] ^= 0x40;
    s.extend(bad);
    let xy = (u32::from((-300i16) as u16) << 16) | 1200u32;
    s.extend(command::write_register(0x56, xy));
    s.extend(&command::read_firmware_revision()[..4]); // truncated at the end
    let dir = tempfile::tempdir().expect("tmp");
    let f = dir.path().join("cap.bin");
    std::fs::write(&f, &s).expect("write");
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["um7", "decode"])
        .arg(&f)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    assert_eq!(lines.len(), 3 + 4 + 1 + 1);
    assert_eq!(
        lines[0],
        serde_json::json!({"address": 97, "name": "GYRO_PROC_X", "values": [1.25]})
    );
    assert_eq!(lines[2]["name"], "GYRO_PROC_Z");
    let v = |i: usize, k: usize| lines[i]["values"][k].as_f64().expect("number");
    assert_eq!(lines[3]["name"], "EULER_PHI_THETA");
    assert!((v(3, 0) - 10.0).abs() < 0.01 && (v(3, 1) + 20.0).abs() < 0.01);
    assert!((v(4, 0) - 90.0).abs() < 0.01);
    assert_eq!((v(5, 0), v(5, 1)), (1.5, -2.0));
    assert_eq!(v(6, 0), 4.0);
    assert_eq!(lines[7]["name"], "GYRO_RAW_XY");
    assert_eq!((v(7, 0), v(7, 1)), (-300.0, 1200.0));
    assert_eq!(
        lines[8],
        serde_json::json!({"valid_packets": 3, "rejected_packets": 2})
    );
}

mod common;

use dtras::hardware::supervisor::{FaultReason, ARM_RISK_STATEMENT};
use dtras::hardware::{
    EmulatorConfig, FaultInjection, HardwareLoop, HwCommand, HwLoopConfig, MemoryTransport,
    RigEmulator, SupervisorState, Transport,
};
use dtras::scenario::Scenario;
use std::time::Duration;

fn open_loop(down: f64, up: f64) -> Scenario {
    // The beam starts at its rest angle with the identified parameters (−11.21°): from level it
    // would fall for the first second, and the loop rightly refuses to arm a moving beam.
    common::scenario_from(&format!(
        r#"
name = "hw"
params = "../params/default.toml"
duration_s = 60.0
[initial]
theta_deg = -11.2133
[controller]
kind = "open_loop"
[controller.open_loop.duties_pct]
down = {down}
up = {up}
left = 0.0
right = 0.0
"#
    ))
}

/// Emulator and loop on an in-memory link, both driven by one simulated clock.
struct Bench {
    emu: RigEmulator,
    emu_port: MemoryTransport,
    lp: HardwareLoop<MemoryTransport>,
    t: f64,
}

impl Bench {
    fn new(sc: &Scenario, faults: FaultInjection) -> Self {
        let (a, b) = MemoryTransport::pair();
        let emu = RigEmulator::new(
            sc,
            EmulatorConfig {
                faults,
                ..Default::default()
            },
        );
        let lp = HardwareLoop::new(a, sc, HwLoopConfig::default()).expect("loop");
        Self {
            emu,
            emu_port: b,
            lp,
            t: 0.0,
        }
    }
    /// Move bytes both ways and advance the emulator to `self.t`.
    fn pump(&mut self) {
        let mut buf = [0u8; 4096];
        loop {
            let n = self.emu_port.read(&mut buf, Duration::ZERO).expect("read");
            if n == 0 {
                break;
            }
            self.emu.receive(self.t, &buf[..n]);
        }
        self.emu.advance(self.t);
        let out = self.emu.take_output(self.t);
        if !out.is_empty() {
            self.emu_port.write_all(&out).expect("write");
        }
    }
    /// One 500 Hz loop tick.
    fn tick(&mut self) -> dtras::sim::LoopRecord {
        self.t += 0.002;
        self.pump();
        self.lp.tick(self.t)
    }
    fn connect_and_arm(&mut self) {
        self.lp.hello();
        for _ in 0..20 {
            self.tick();
        }
        assert!(self.lp.hello_ack.is_some(), "no HelloAck");
        assert_eq!(*self.lp.state(), SupervisorState::Disarmed);
        self.lp
            .handle(HwCommand::Arm(ARM_RISK_STATEMENT.into()), self.t)
            .expect("arm");
        for _ in 0..5 {
            self.tick();
        }
        assert!(self.emu.armed(), "emulator did not arm");
    }
}

#[test]
fn emulator_watchdog_cuts_the_motors_within_100_ms_of_the_last_command() {
    let mut b = Bench::new(&open_loop(56.0, 51.5), FaultInjection::default());
    b.connect_and_arm();
    for _ in 0..200 {
        b.tick();
    }
    assert!(
        b.emu.plant().duties().down > 50.0,
        "motors should run while commanded"
    );
    // The client stops sending; only the emulator's clock moves on.
    for _ in 0..100 {
        b.t += 0.002;
        b.pump();
    }
    let last_cmd = b.emu.last_command_s();
    let cut = b.emu.last_watchdog_cut_s.expect("watchdog tripped");
    assert!(
        cut - last_cmd <= 0.100 + 1e-9,
        "cut {:.4} s after the last command",
        cut - last_cmd
    );
    assert!(
        cut - last_cmd >= 0.098,
        "cut too early: {:.4} s",
        cut - last_cmd
    );
    assert_eq!(
        b.emu.plant().duties(),
        dtras::propulsion::MotorDuties::zero()
    );
    assert!(!b.emu.armed());
}

#[test]
fn emergency_stop_reaches_the_motors_within_one_tick() {
    let mut b = Bench::new(&open_loop(56.0, 51.5), FaultInjection::default());
    b.connect_and_arm();
    for _ in 0..100 {
        b.tick();
    }
    assert!(b.emu.plant().duties().down > 50.0);
    b.lp.handle(HwCommand::EmergencyStop, b.t).expect("estop");
    // The stop frames are already on the wire: the next pump (one tick) applies them.
    b.t += 0.002;
    b.pump();
    assert_eq!(
        b.emu.plant().duties(),
        dtras::propulsion::MotorDuties::zero()
    );
    assert!(!b.emu.armed());
    let r = b.tick();
    assert!(!r.armed);
    assert_eq!(r.duties, dtras::propulsion::MotorDuties::zero());
    assert_eq!(
        *b.lp.state(),
        SupervisorState::Fault(FaultReason::EmergencyStop)
    );
}

#[test]
fn injected_drops_and_corruption_are_counted_exactly_and_tracking_continues() {
    let faults: FaultInjection = "drop=0.05,corrupt=0.01".parse().expect("faults");
    let mut b = Bench::new(&open_loop(53.0, 51.5), faults);
    b.connect_and_arm();
    let mut last = None;
    for _ in 0..2500 {
        last = Some(b.tick());
    }
    let es = b.emu.stats();
    let ls = b.lp.link_stats();
    assert!(
        es.dropped_injected > 50 && es.corrupted_injected > 5,
        "{es:?}"
    );
    assert_eq!(
        ls.crc_errors + ls.malformed,
        es.corrupted_injected,
        "{ls:?} vs {es:?}"
    );
    assert_eq!(
        ls.dropped,
        es.dropped_injected + es.corrupted_injected,
        "{ls:?} vs {es:?}"
    );
    // Still connected and armed: 5 % loss never leaves 200 ms without telemetry.
    assert_eq!(*b.lp.state(), SupervisorState::Armed);
    let r = last.expect("ticks");
    let truth = b.emu.plant().state().theta_rad;
    assert!(
        (r.truth.theta_rad - truth).abs() < 0.02,
        "encoder state follows the rig"
    );
}

#[test]
fn disconnect_faults_the_loop_after_200_ms_and_it_keeps_running() {
    let faults: FaultInjection = "disconnect_after_s=1".parse().expect("faults");
    let mut b = Bench::new(&open_loop(53.0, 51.5), faults);
    b.connect_and_arm();
    let mut fault_at = None;
    for _ in 0..1000 {
        let r = b.tick();
        if fault_at.is_none() && *b.lp.state() == SupervisorState::Fault(FaultReason::TelemetryLost)
        {
            fault_at = Some(b.t);
            assert!(!r.armed);
            assert_eq!(r.duties, dtras::propulsion::MotorDuties::zero());
        }
    }
    let t = fault_at.expect("fault raised");
    // The emulator goes silent at 1.0 s; the fault follows the 200 ms timeout (one 2 ms tick of slack).
    assert!(t - 1.0 > 0.19 && t - 1.0 <= 0.203, "fault at {t}");
}

#[test]
fn fault_string_errors_name_the_bad_part() {
    assert!("drop=2"
        .parse::<FaultInjection>()
        .unwrap_err()
        .contains("drop"));
    assert!("lag=1"
        .parse::<FaultInjection>()
        .unwrap_err()
        .contains("lag"));
    assert!("drop=nan"
        .parse::<FaultInjection>()
        .unwrap_err()
        .contains("drop"));
}

#[cfg(feature = "hardware")]
fn cfsf_step() -> Scenario {
    common::scenario_from(
        r#"
name = "hw step"
params = "../params/default.toml"
duration_s = 60.0
[rates]
control_hz = 500.0
[initial]
theta_deg = -11.2133
[trajectory.pitch]
type = "step"
initial_deg = 0.0
final_deg = 20.0
at_s = 0.5
[controller]
kind = "cfsf"
[estimator]
kind = "ekf"
"#,
    )
}

/// The real-time pty tests spin threads (the rig's MCU does not sleep): run one at a time, so
/// that on a 2-core machine they do not take each other's cores and trip the watchdogs.
#[cfg(all(unix, feature = "hardware"))]
static REAL_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Hold while a real-time test runs (a panicking test poisons the lock; the next one goes on).
#[cfg(all(unix, feature = "hardware"))]
fn real_time_slot() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[cfg(all(unix, feature = "hardware"))]
#[test]
fn end_to_end_through_a_real_pseudo_terminal_a_cfsf_pitch_step_reaches_the_reference() {
    let _slot = real_time_slot();
    // This machine is a virtual machine whose threads are sometimes descheduled for ~100 ms;
    // then the rig's watchdog (correctly) cuts the motors and the run proves only the safety
    // path. Such a run is retried (up to 3 attempts); a run without a fault must track.
    let mut last = String::new();
    for attempt in 1..=3 {
        match pty_cfsf_step_run() {
            Ok(()) => return,
            Err(e) => {
                eprintln!("attempt {attempt}: {e}");
                last = e;
            }
        }
    }
    panic!("no fault-free end-to-end run in 3 attempts; last: {last}");
}

#[cfg(all(unix, feature = "hardware"))]
fn pty_cfsf_step_run() -> Result<(), String> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{Arc, Mutex};
    let sc = cfsf_step();
    let (master, slave, path) = dtras::hardware::transport::pty_pair().expect("pty");
    assert!(path.starts_with("/dev/"), "{path}");
    let stop = Arc::new(AtomicBool::new(false));
    let emu = RigEmulator::new(
        &sc,
        EmulatorConfig {
            spin_wait: true,
            ..Default::default()
        },
    );
    let s2 = stop.clone();
    let emu_thread = std::thread::spawn(move || emu.run(master, &s2));
    let (cmd_tx, cmd_rx) = std::sync::mpsc::channel();
    let (rec_tx, rec_rx) = std::sync::mpsc::sync_channel(100_000);
    let lp = HardwareLoop::new(
        slave,
        &sc,
        HwLoopConfig {
            spin_wait: true,
            ..Default::default()
        },
    )
    .expect("loop");
    let fault: Arc<Mutex<Option<SupervisorState>>> = Arc::new(Mutex::new(None));
    let f2 = fault.clone();
    let loop_thread = std::thread::spawn(move || {
        lp.run(cmd_rx, rec_tx, move |_, l| {
            if matches!(l.state(), SupervisorState::Fault(_)) {
                if let Ok(mut f) = f2.lock() {
                    f.get_or_insert_with(|| l.state().clone());
                }
            }
        })
    });
    std::thread::sleep(Duration::from_millis(400));
    cmd_tx
        .send(HwCommand::Arm(ARM_RISK_STATEMENT.into()))
        .expect("send");
    std::thread::sleep(Duration::from_millis(4500));
    cmd_tx.send(HwCommand::Stop).expect("send");
    let skipped = loop_thread.join().expect("join").expect("loop ok");
    stop.store(true, Ordering::Relaxed);
    let _ = emu_thread.join();
    let recs: Vec<_> = rec_rx.try_iter().collect();
    assert_eq!(skipped, 0);
    if let Some(f) = fault.lock().expect("lock").clone() {
        // The safety path worked: after the fault the motors are off.
        let after: Vec<_> = recs.iter().skip_while(|r| r.armed || r.t_s < 0.5).collect();
        assert!(after
            .iter()
            .all(|r| !r.armed && r.duties == dtras::propulsion::MotorDuties::zero()));
        return Err(format!("{f:?}"));
    }
    let armed: Vec<_> = recs.iter().filter(|r| r.armed).collect();
    assert!(armed.len() > 1000, "armed for {} ticks", armed.len());
    assert!(
        armed.iter().any(|r| r.imu_fresh),
        "IMU samples arrive through the link"
    );
    // The last second armed: within 2° of the 20° reference (the simulation's tolerance in
    // tests/control.rs), on the encoder state the rig reports.
    let t_end = armed.last().expect("armed").t_s;
    for r in armed.iter().filter(|r| r.t_s > t_end - 1.0) {
        assert!(
            (r.truth.theta_rad.to_degrees() - 20.0).abs() < 2.0,
            "θ = {:.2}° at {:.2} s",
            r.truth.theta_rad.to_degrees(),
            r.t_s
        );
    }
    Ok(())
}

#[test]
fn round_trip_latency_through_the_emulator_is_the_injected_delay_plus_at_most_two_periods() {
    let faults: FaultInjection = "latency_ms=10".parse().expect("faults");
    let mut b = Bench::new(&open_loop(53.0, 51.5), faults);
    b.connect_and_arm();
    for _ in 0..500 {
        b.tick();
    }
    let r = b.lp.link_stats().rtt;
    assert!(r.samples > 400, "{r:?}");
    // On this simulated clock a command reaches the rig at the next 2 ms pump, the rig's
    // telemetry slot comes with it, leaves 10 ms later, and the loop reads it on that tick:
    // 12 ms. Never less than the injected 10 ms; at most one telemetry period and one loop
    // period more.
    assert!(r.min_us >= 10_000, "{r:?}");
    assert!(r.max_us <= 14_000, "{r:?}");
    assert!((11_500..=12_500).contains(&r.mean_us), "{r:?}");
    // Without the injected delay the same path is the two periods alone.
    let mut b = Bench::new(&open_loop(53.0, 51.5), FaultInjection::default());
    b.connect_and_arm();
    for _ in 0..200 {
        b.tick();
    }
    let r0 = b.lp.link_stats().rtt;
    assert!(r0.min_us >= 1_000 && r0.max_us <= 4_000, "{r0:?}");
    assert!(r.mean_us - r0.mean_us >= 9_500, "{r:?} vs {r0:?}");
}

/// A memory pipe that can be unplugged and plugged back in: `reopen` takes the end that the
/// test put into `next`.
struct Replug {
    cur: Option<MemoryTransport>,
    next: std::sync::Arc<std::sync::Mutex<Option<MemoryTransport>>>,
}

impl Transport for Replug {
    fn name(&self) -> String {
        "replug".into()
    }
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), dtras::hardware::TransportError> {
        match self.cur.as_mut() {
            Some(p) => p.write_all(bytes),
            None => Err(dtras::hardware::TransportError::Disconnected(
                "closed".into(),
            )),
        }
    }
    fn read(
        &mut self,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, dtras::hardware::TransportError> {
        let r = match self.cur.as_mut() {
            Some(p) => p.read(buf, timeout),
            None => Err(dtras::hardware::TransportError::Disconnected(
                "closed".into(),
            )),
        };
        if r.is_err() {
            self.cur = None;
        }
        r
    }
    fn reopen(&mut self) -> Result<(), dtras::hardware::TransportError> {
        let p = self.next.lock().expect("lock").take().ok_or_else(|| {
            dtras::hardware::TransportError::Disconnected("replug: not plugged in".into())
        })?;
        self.cur = Some(p);
        Ok(())
    }
}

/// The loop on a [`Replug`] pipe and a rig that can be unplugged (`emu_port = None`) and
/// replaced by a freshly powered-up one, on one simulated clock.
struct ReplugBench {
    lp: HardwareLoop<Replug>,
    next: std::sync::Arc<std::sync::Mutex<Option<MemoryTransport>>>,
    sc: Scenario,
    emu: RigEmulator,
    emu_port: Option<MemoryTransport>,
    /// Loop time of the rig's power-up (the emulator's clock starts there).
    emu_t0: f64,
    t: f64,
}

impl ReplugBench {
    fn new(sc: &Scenario) -> Self {
        let (a, b) = MemoryTransport::pair();
        let next = std::sync::Arc::new(std::sync::Mutex::new(None));
        let lp = HardwareLoop::new(
            Replug {
                cur: Some(a),
                next: next.clone(),
            },
            sc,
            HwLoopConfig::default(),
        )
        .expect("loop");
        Self {
            lp,
            next,
            sc: sc.clone(),
            emu: RigEmulator::new(sc, EmulatorConfig::default()),
            emu_port: Some(b),
            emu_t0: 0.0,
            t: 0.0,
        }
    }
    /// One 2 ms tick: the rig (if plugged in) answers, then the loop ticks.
    fn tick(&mut self) -> dtras::sim::LoopRecord {
        self.t += 0.002;
        let te = self.t - self.emu_t0;
        if let Some(p) = self.emu_port.as_mut() {
            let mut buf = [0u8; 4096];
            while let Ok(n @ 1..) = p.read(&mut buf, Duration::ZERO) {
                self.emu.receive(te, &buf[..n]);
            }
            self.emu.advance(te);
            let out = self.emu.take_output(te);
            if !out.is_empty() {
                let _ = p.write_all(&out);
            }
        }
        self.lp.tick(self.t)
    }
    fn unplug(&mut self) {
        self.emu_port = None;
    }
    fn plug_new_rig(&mut self) {
        let (a, b) = MemoryTransport::pair();
        *self.next.lock().expect("lock") = Some(a);
        self.emu = RigEmulator::new(&self.sc, EmulatorConfig::default());
        self.emu_port = Some(b);
        self.emu_t0 = self.t;
    }
}

#[test]
fn unplugging_faults_at_once_and_the_reopened_port_comes_back_disarmed_never_armed() {
    let mut b = ReplugBench::new(&open_loop(56.0, 51.5));
    for _ in 0..50 {
        b.tick();
    }
    assert_eq!(*b.lp.state(), SupervisorState::Disarmed);
    b.lp.handle(HwCommand::Arm(ARM_RISK_STATEMENT.into()), b.t)
        .expect("arm");
    for _ in 0..100 {
        assert!(b.tick().armed);
    }
    assert!(b.emu.armed() && b.emu.plant().duties().down > 50.0);

    // Unplug: the rig's end goes away. The very next tick faults, commands zero, disarms.
    b.unplug();
    let r = b.tick();
    assert!(
        matches!(
            b.lp.state(),
            SupervisorState::Fault(FaultReason::Disconnected(_))
        ),
        "{:?}",
        b.lp.state()
    );
    assert!(b.lp.port_lost());
    assert!(!r.armed);
    assert_eq!(r.duties, dtras::propulsion::MotorDuties::zero());
    // Clearing the fault does not pretend the port is back; arming is refused.
    b.lp.handle(HwCommand::ClearFault, b.t).expect("clear");
    assert!(b.lp.port_lost());
    assert!(b
        .lp
        .handle(HwCommand::Arm(ARM_RISK_STATEMENT.into()), b.t)
        .is_err());
    // Unplugged for 1.2 s: reopen attempts (every 0.5 s) fail, the loop keeps ticking.
    for _ in 0..600 {
        let r = b.tick();
        assert!(!r.armed && r.duties == dtras::propulsion::MotorDuties::zero());
    }
    assert!(b.lp.port_lost());
    assert!(
        b.lp.reopen_error
            .as_deref()
            .is_some_and(|e| e.contains("not plugged in")),
        "{:?}",
        b.lp.reopen_error
    );
    assert_eq!(b.lp.reconnects(), 0);

    // Plug a freshly powered-up rig in.
    b.plug_new_rig();
    let mut back_at = None;
    for _ in 0..400 {
        let r = b.tick();
        assert!(!r.armed, "never re-armed by itself");
        assert!(!b.emu.armed());
        if back_at.is_none() && *b.lp.state() == SupervisorState::Disarmed {
            back_at = Some(b.t);
        }
    }
    let back = back_at.expect("came back disarmed");
    assert_eq!(b.lp.reconnects(), 1);
    assert!(!b.lp.port_lost() && b.lp.port_error.is_none());
    assert!(b.lp.last_disconnect.is_some());
    assert!(b.lp.hello_ack.is_some(), "handshake again");
    // The first reopen attempt falls at most 0.5 s after the plug, plus the handshake.
    assert!(
        back - b.emu_t0 <= 0.5 + 0.02,
        "back {:.3} s after the plug",
        back - b.emu_t0
    );
    assert_eq!(*b.lp.state(), SupervisorState::Disarmed);
    assert!(
        b.emu.stats().commands_ok > 100,
        "the new rig hears the loop"
    );
    // And it can be armed again, by the user.
    b.lp.handle(HwCommand::Arm(ARM_RISK_STATEMENT.into()), b.t)
        .expect("arm again");
    for _ in 0..5 {
        b.tick();
    }
    assert!(b.emu.armed());
}

#[test]
fn an_emergency_stop_stays_latched_through_an_unplug_and_replug() {
    let mut b = ReplugBench::new(&open_loop(0.0, 0.0));
    for _ in 0..50 {
        b.tick();
    }
    b.lp.handle(HwCommand::EmergencyStop, b.t).expect("estop");
    b.unplug();
    for _ in 0..10 {
        b.tick();
    }
    b.plug_new_rig();
    for _ in 0..400 {
        b.tick();
    }
    assert_eq!(b.lp.reconnects(), 1);
    assert_eq!(
        *b.lp.state(),
        SupervisorState::Fault(FaultReason::EmergencyStop)
    );
    b.lp.handle(HwCommand::ClearFault, b.t).expect("clear");
    assert_eq!(*b.lp.state(), SupervisorState::Disarmed);
}

#[test]
fn hello_repeats_until_answered_and_a_rig_of_another_version_is_refused() {
    let sc = open_loop(0.0, 0.0);
    let (a, mut mcu) = MemoryTransport::pair();
    let mut lp = HardwareLoop::new(a, &sc, HwLoopConfig::default()).expect("loop");
    let mut dec = dtras::link::FrameDecoder::new();
    let mut buf = [0u8; 4096];
    let mut hellos = 0;
    for i in 1..=500 {
        lp.tick(f64::from(i) * 0.002);
        let n = mcu.read(&mut buf, Duration::ZERO).expect("read");
        dec.feed(&buf[..n], |_, m| {
            if matches!(m, dtras::link::Message::Hello { .. }) {
                hellos += 1;
            }
        });
    }
    // 1 s unanswered: a Hello every 200 ms.
    assert!((5..=6).contains(&hellos), "{hellos} hellos");
    // A version-1 rig answers.
    let mut f = [0u8; dtras::link::MAX_FRAME];
    let k = dtras::link::encode_frame(
        &dtras::link::Message::HelloAck {
            version: 1,
            duty_ceiling: 7400,
            telemetry_hz: 500,
        },
        0,
        &mut f,
    );
    mcu.write_all(&f[..k]).expect("write");
    lp.tick(1.002);
    assert_eq!(
        *lp.state(),
        SupervisorState::Fault(FaultReason::VersionMismatch {
            pc: dtras::link::PROTOCOL_VERSION,
            rig: 1
        })
    );
    lp.handle(HwCommand::ClearFault, 1.004).expect("clear");
    assert!(matches!(
        lp.state(),
        SupervisorState::Fault(FaultReason::VersionMismatch { .. })
    ));
    assert!(lp
        .handle(HwCommand::Arm(ARM_RISK_STATEMENT.into()), 1.004)
        .is_err());
    for i in 0..200 {
        lp.tick(1.006 + f64::from(i) * 0.002);
    }
    hellos = 0;
    let n = mcu.read(&mut buf, Duration::ZERO).expect("read");
    dec.feed(&buf[..n], |_, m| {
        if matches!(m, dtras::link::Message::Hello { .. }) {
            hellos += 1;
        }
    });
    assert_eq!(hellos, 0, "no more handshakes once answered");
}

/// What a loop thread on a real port reports, sampled by its `on_tick`.
#[cfg(all(unix, feature = "hardware"))]
#[derive(Debug, Clone, Default)]
struct Seen {
    state: Option<SupervisorState>,
    stats: dtras::link::LinkStats,
    port_lost: bool,
    reconnects: u64,
    hello_ack: bool,
    /// First fault seen, with its tick time.
    first_fault: Option<(f64, SupervisorState)>,
}

/// A [`HardwareLoop`] running in real time on `port` in its own thread.
#[cfg(all(unix, feature = "hardware"))]
struct LiveLoop {
    commands: std::sync::mpsc::Sender<HwCommand>,
    records: std::sync::mpsc::Receiver<dtras::sim::LoopRecord>,
    seen: std::sync::Arc<std::sync::Mutex<Seen>>,
    thread: Option<std::thread::JoinHandle<u64>>,
}

#[cfg(all(unix, feature = "hardware"))]
impl LiveLoop {
    fn start<T: Transport + 'static>(port: T, sc: &Scenario, cfg: HwLoopConfig) -> Self {
        let lp = HardwareLoop::new(port, sc, cfg).expect("loop");
        let (commands, cmd_rx) = std::sync::mpsc::channel();
        let (rec_tx, records) = std::sync::mpsc::sync_channel(100_000);
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Seen::default()));
        let s2 = seen.clone();
        let mut n = 0u64;
        let thread = std::thread::spawn(move || {
            lp.run(cmd_rx, rec_tx, move |r, l| {
                n += 1;
                if let Ok(mut s) = s2.lock() {
                    s.state = Some(l.state().clone());
                    // The statistics sort a window: every 25th tick is plenty.
                    if n % 25 == 0 {
                        s.stats = l.link_stats();
                    }
                    s.port_lost = l.port_lost();
                    s.reconnects = l.reconnects();
                    s.hello_ack = l.hello_ack.is_some();
                    if s.first_fault.is_none() && matches!(l.state(), SupervisorState::Fault(_)) {
                        s.first_fault = Some((r.t_s, l.state().clone()));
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
        }
    }
    fn seen(&self) -> Seen {
        self.seen.lock().expect("lock").clone()
    }
    /// Wait up to `limit` for `cond`; false on time-out.
    fn wait_for(&self, limit: Duration, cond: impl Fn(&Seen) -> bool) -> bool {
        let t0 = std::time::Instant::now();
        while t0.elapsed() < limit {
            if cond(&self.seen()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }
    fn stop(mut self) -> Vec<dtras::sim::LoopRecord> {
        let _ = self.commands.send(HwCommand::Stop);
        if let Some(t) = self.thread.take() {
            t.join().expect("join");
        }
        self.records.try_iter().collect()
    }
}

#[cfg(all(unix, feature = "hardware"))]
#[test]
fn round_trip_latency_through_a_real_pty_is_never_below_the_injected_delay() {
    let _slot = real_time_slot();
    // Latency 20 ms on every frame the rig sends. The round trip is causal (stamped before the
    // write, read after the delayed frame left), so no sample may be shorter than 20 ms; the
    // mean should add little to it (the rig's next 2 ms telemetry slot, the loop's 2 ms poll).
    // A late-waking virtual machine can inflate the mean: retried up to 3 times.
    let sc = open_loop(0.0, 0.0);
    let mut last = String::new();
    for attempt in 1..=3 {
        let rig = dtras::hardware::PtyRig::new(
            &sc,
            EmulatorConfig {
                faults: "latency_ms=20".parse().expect("faults"),
                ..Default::default()
            },
        )
        .expect("pty rig");
        let port =
            dtras::hardware::transport::open_port(&rig.path().display().to_string(), 500_000)
                .expect("open the rig's path");
        let lp = LiveLoop::start(port, &sc, HwLoopConfig::default());
        let enough = lp.wait_for(Duration::from_secs(6), |s| s.stats.rtt.window >= 300);
        let r = lp.seen().stats.rtt;
        lp.stop();
        drop(rig);
        assert!(enough, "only {} round trips in 6 s: {r:?}", r.window);
        assert!(
            r.min_us >= 20_000,
            "a round trip shorter than the injected delay: {r:?}"
        );
        if r.mean_us <= 20_000 + 8_000 {
            eprintln!("attempt {attempt}: {r:?}");
            return;
        }
        last = format!("{r:?}");
        eprintln!("attempt {attempt}: mean too long: {last}");
    }
    panic!("round trips through the pty far above the injected 20 ms in 3 attempts: {last}");
}

#[cfg(all(unix, feature = "hardware"))]
#[test]
fn a_pty_rig_that_goes_away_faults_the_loop_and_a_replugged_one_comes_back_disarmed() {
    let _slot = real_time_slot();
    // The rig disconnects by itself 1.5 s after power-up (it closes its end of the pty); a new
    // one is plugged in at the same symlink; the loop reopens the path. A spurious fault before
    // the disconnect (a thread of this virtual machine descheduled past a watchdog) proves only
    // the safety path: retried up to 3 times.
    let mut last = String::new();
    for attempt in 1..=3 {
        match pty_replug_run() {
            Ok(()) => return,
            Err(e) => {
                eprintln!("attempt {attempt}: {e}");
                last = e;
            }
        }
    }
    panic!("no clean unplug/replug run in 3 attempts; last: {last}");
}

#[cfg(all(unix, feature = "hardware"))]
fn pty_replug_run() -> Result<(), String> {
    let sc = open_loop(0.0, 0.0);
    let mut rig = dtras::hardware::PtyRig::new(
        &sc,
        EmulatorConfig {
            faults: "disconnect_after_s=1.5".parse().expect("faults"),
            spin_wait: true,
            ..Default::default()
        },
    )
    .expect("pty rig");
    let path = rig.path().display().to_string();
    let port = dtras::hardware::transport::open_port(&path, 500_000).expect("open");
    let lp = LiveLoop::start(
        port,
        &sc,
        HwLoopConfig {
            spin_wait: true,
            ..Default::default()
        },
    );
    let disarmed = |s: &Seen| s.state == Some(SupervisorState::Disarmed);
    assert!(
        lp.wait_for(Duration::from_secs(2), disarmed),
        "no telemetry: {:?}",
        lp.seen()
    );
    lp.commands
        .send(HwCommand::Arm(ARM_RISK_STATEMENT.into()))
        .expect("send");
    assert!(
        lp.wait_for(Duration::from_secs(1), |s| s.state
            == Some(SupervisorState::Armed)
            || s.first_fault.is_some()),
        "did not arm: {:?}",
        lp.seen()
    );
    // The rig goes away at 1.5 s of its clock.
    let lost = lp.wait_for(Duration::from_secs(4), |s| s.port_lost);
    let seen = lp.seen();
    if !lost {
        lp.stop();
        panic!("the loop did not notice the rig going away: {seen:?}");
    }
    match &seen.first_fault {
        Some((_, SupervisorState::Fault(FaultReason::Disconnected(_)))) => {}
        other => {
            lp.stop();
            return Err(format!("a fault before the disconnect: {other:?}"));
        }
    }
    // The loop can see the port close a moment before the emulator's thread has returned.
    let t0 = std::time::Instant::now();
    while rig.plugged() && t0.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(!rig.plugged(), "the emulator ended by itself");
    assert!(
        std::fs::symlink_metadata(&path).is_err(),
        "the path went with the device"
    );
    // Plug a rig in (a new pty, so a new device name, at the same path).
    rig.config_mut().faults = FaultInjection::default();
    rig.plug().expect("plug");
    let back = lp.wait_for(Duration::from_secs(4), |s| {
        s.reconnects == 1 && s.hello_ack && disarmed(s)
    });
    let seen = lp.seen();
    let frames_back = seen.stats.frames_ok;
    std::thread::sleep(Duration::from_millis(300));
    let later = lp.seen();
    let recs = lp.stop();
    drop(rig);
    if !back {
        return Err(format!("not back disarmed within 4 s: {seen:?}"));
    }
    if later.state != Some(SupervisorState::Disarmed) {
        return Err(format!("a fault after the reconnection: {later:?}"));
    }
    assert!(later.stats.frames_ok > frames_back, "telemetry flows again");
    // From the fault on, no record is armed and every duty is zero.
    let (t_fault, _) = seen.first_fault.clone().expect("fault");
    assert!(
        recs.iter().any(|r| r.armed && r.t_s < t_fault),
        "was armed before"
    );
    for r in recs.iter().filter(|r| r.t_s >= t_fault) {
        assert!(!r.armed, "armed at {:.3} s after the fault", r.t_s);
        assert_eq!(r.duties, dtras::propulsion::MotorDuties::zero());
    }
    Ok(())
}

#[test]
fn a_burst_of_small_frames_in_one_read_is_handled_to_the_last_frame() {
    let sc = open_loop(0.0, 0.0);
    let (a, mut mcu) = MemoryTransport::pair();
    let mut lp = HardwareLoop::new(a, &sc, HwLoopConfig::default()).expect("loop");
    lp.tick(0.002);
    // 200 status frames (9 bytes each on the wire) and one telemetry frame: one 1.8 kB read.
    let mut burst = Vec::new();
    let mut f = [0u8; dtras::link::MAX_FRAME];
    for i in 0..200u32 {
        let m = dtras::link::Message::Status {
            status: 0,
            faults: 0,
            echo_type: 0x05,
        };
        let k = dtras::link::encode_frame(&m, i as u8, &mut f);
        burst.extend_from_slice(&f[..k]);
    }
    let t = dtras::link::Message::Telemetry(dtras::link::Telemetry::default());
    let k = dtras::link::encode_frame(&t, 200, &mut f);
    burst.extend_from_slice(&f[..k]);
    assert!(burst.len() < 2048, "one read");
    mcu.write_all(&burst).expect("write");
    lp.tick(0.004);
    assert_eq!(lp.link_stats().frames_ok, 201);
    assert_eq!(
        *lp.state(),
        SupervisorState::Disarmed,
        "the last frame, telemetry, was handled"
    );
}

#[test]
fn a_recording_through_an_unplug_and_replug_logs_the_port_events_and_replays_to_the_reconnection() {
    let dir = tempfile::tempdir().expect("tmp");
    let session_dir = dir.path().join("replug");
    let sc = open_loop(56.0, 51.5);
    let mut b = ReplugBench::new(&sc);
    let (sink, writer) = dtras::record::start_writer(&session_dir).expect("writer");
    b.lp.set_recording(Some(sink), 0.0);
    let mut recs = Vec::new();
    for _ in 0..50 {
        recs.push(b.tick());
    }
    b.lp.handle(HwCommand::Arm(ARM_RISK_STATEMENT.into()), b.t)
        .expect("arm");
    for _ in 0..100 {
        recs.push(b.tick());
    }
    b.unplug();
    let unplug_row = recs.len();
    for _ in 0..300 {
        recs.push(b.tick());
    }
    b.plug_new_rig();
    for _ in 0..400 {
        recs.push(b.tick());
    }
    assert_eq!(b.lp.reconnects(), 1);
    b.lp.set_recording(None, b.t);
    let st = writer.finish();
    assert_eq!(st.error, None);
    assert_eq!(st.rows, recs.len() as u64);

    let s = dtras::record::Session::open(&session_dir).expect("session opens");
    let find = |k: &str| {
        s.events
            .iter()
            .find(|e| e.kind == k)
            .unwrap_or_else(|| panic!("no {k} event in {:?}", s.events))
    };
    let lost = find("port_lost");
    assert_eq!(lost.row as usize, unplug_row, "acted on the unplug tick");
    assert!(
        lost.zeroes_duties(),
        "the replay must zero that tick's duties"
    );
    let back = find("port_reopened");
    let reset = find("reset_estimator");
    assert!(back.row > lost.row && reset.row >= back.row);
    // Bit for bit up to the estimator's reset on the new connection (the replay does not
    // apply mid-run resets): the zeroed duties of the unplug tick included.
    let data = s.read_data().expect("telemetry reads");
    let out = s
        .reestimate(&data.log, sc.file.estimator.kind)
        .expect("replay");
    let n = reset.row as usize;
    assert!(
        out.estimates.len() >= n && recs.len() >= n,
        "rows up to the reset"
    );
    for (k, (e, r)) in out.estimates.iter().zip(&recs).take(n).enumerate() {
        assert_eq!(
            e.state.to_array().map(f64::to_bits),
            r.estimate.state.to_array().map(f64::to_bits),
            "row {k} (unplugged at {unplug_row})"
        );
    }
}

/// Issue 12 regression: an estimator changed while the rig is connected is built from the
/// scenario's context — the IMU rate of `[rates] imu_hz` — so it estimates exactly as the same
/// estimator configured from the start. (It used to be rebuilt with the sensor section's
/// 110 Hz: wrong Q scaling and fusion rate.)
#[test]
fn an_estimator_changed_on_the_rig_is_built_with_the_scenarios_imu_rate() {
    use dtras::estimation::EstimatorKind;
    use dtras::stage::Valid;
    let with = |kind: &str| {
        common::scenario_from(&format!(
            r#"
name = "hw imu rate"
params = "../params/default.toml"
duration_s = 60.0
[rates]
imu_hz = 50.0
[controller]
kind = "open_loop"
[estimator]
kind = "{kind}"
"#
        ))
    };
    let (sc_kf, sc_ekf) = (with("kf"), with("ekf"));
    let mut from_start = Bench::new(&sc_ekf, FaultInjection::default());
    let mut switched = Bench::new(&sc_kf, FaultInjection::default());
    let mut e = sc_kf.file.estimator.clone();
    e.kind = EstimatorKind::Ekf;
    let e = Valid::<dtras::estimation::EstimatorSection>::new(e).expect("valid estimator");
    switched
        .lp
        .handle(HwCommand::SetEstimator(Box::new(e)), 0.0)
        .expect("accepted");
    assert_eq!(switched.lp.setting_error, None);
    assert_eq!(
        switched.lp.scenario().file.estimator.kind,
        EstimatorKind::Ekf
    );
    from_start.lp.hello();
    switched.lp.hello();
    let mut fresh = 0;
    let mut estimates = Vec::new();
    for _ in 0..1000 {
        let (a, b) = (from_start.tick(), switched.tick());
        assert_eq!(a.estimate, b.estimate, "at t = {} s", a.t_s);
        fresh += usize::from(a.imu_fresh);
        estimates.push(a.estimate);
    }
    assert!(fresh > 50, "the IMU must have delivered samples ({fresh})");
    let (first, last) = (estimates[0], estimates[estimates.len() - 1]);
    assert_ne!(first.std_dev, last.std_dev, "the filter must have run");
}

/// The rig's encoders count from its power-up pose (docs/link-protocol.md); the hardware loop
/// takes that pose from the scenario's `[initial]` angles, so its encoder-derived angle is the
/// rig's true angle even when the beam powered up resting at −5°.
#[test]
fn encoder_angles_start_from_the_scenarios_power_up_pose() {
    let sc = common::scenario_from(
        r#"
name = "hw power-up pose"
params = "../params/default.toml"
duration_s = 60.0
[initial]
theta_deg = -5.0
psi_deg = 10.0
[controller]
kind = "open_loop"
"#,
    );
    let mut b = Bench::new(&sc, FaultInjection::default());
    b.lp.hello();
    let count_rad = sc.file.sensors.encoders.pitch_rad_per_count();
    let mut compared = 0;
    for _ in 0..100 {
        let r = b.tick();
        if b.lp.link_stats().frames_ok < 2 {
            continue; // no telemetry yet: the loop knows no angle
        }
        let x = b.emu.plant().state();
        // One tick of motion (2 ms) plus the encoder's quantisation.
        let tol = 2.0 * count_rad + x.theta_rate_rad_s.abs() * 0.004;
        assert!(
            (r.truth.theta_rad - x.theta_rad).abs() <= tol,
            "θ from the encoders {:.3}°, true {:.3}° at t = {} s",
            r.truth.theta_rad.to_degrees(),
            x.theta_rad.to_degrees(),
            r.t_s
        );
        assert!((r.truth.psi_rad - x.psi_rad).abs() <= 2.0 * count_rad + 0.01);
        compared += 1;
    }
    assert!(
        compared > 50,
        "telemetry arrived ({compared} ticks compared)"
    );
}

/// The Steps tab's "Step now" on the rig: a trajectory sent to the hardware loop becomes the
/// reference from the next tick, on that axis only.
#[test]
fn a_trajectory_sent_to_the_rig_loop_is_its_reference_from_the_next_tick() {
    use dtras::stage::Valid;
    use dtras::trajectory::{Axis, Trajectory};
    let sc = open_loop(50.0, 50.0);
    let mut b = Bench::new(&sc, FaultInjection::default());
    b.lp.hello();
    for _ in 0..20 {
        b.tick();
    }
    let step = Trajectory::Step {
        initial_deg: 0.0,
        final_deg: 12.0,
        at_s: 0.0,
    };
    let step = Valid::<Trajectory>::new(Axis::Pitch, step).expect("a valid step");
    b.lp.handle(
        HwCommand::SetTrajectory {
            axis: Axis::Pitch,
            trajectory: Box::new(step),
        },
        0.1,
    )
    .expect("accepted");
    let r = b.tick();
    assert!(
        (r.reference.theta_rad.to_degrees() - 12.0).abs() < 1e-9,
        "θ_r = {}°",
        r.reference.theta_rad.to_degrees()
    );
    assert_eq!(
        r.reference.psi_rad, 0.0,
        "the other axis keeps its reference"
    );
    match &b.lp.scenario().file.trajectory.pitch {
        Trajectory::Step { final_deg, .. } => assert_eq!(*final_deg, 12.0),
        other => panic!("the loop's scenario has {other:?}"),
    }
}

/// The Frequency tab's "Run live" on the rig: a live chirp is refused while disarmed; armed,
/// it reaches the motors on the loop's own clock, never past the duty ceiling; an E-stop
/// ends it (and it does not come back).
#[test]
fn a_live_chirp_on_the_rig_runs_only_armed_inside_the_duty_ceiling_and_the_e_stop_ends_it() {
    use dtras::stage::Valid;
    use dtras::trajectory::{Axis, Chirp, Injection};
    let sc = open_loop(60.0, 40.0);
    let ceiling = sc.file.controller.duty_ceiling_pct;
    let hz = HwLoopConfig::default().rate_hz;
    let chirp = |start_s: f64| {
        let c = Chirp {
            axis: Axis::Pitch,
            inject: Injection::Output,
            motor: None,
            f0_hz: 1.0,
            f1_hz: 5.0,
            amplitude_deg: None,
            amplitude_pct: Some(20.0),
            duration_s: 2.0,
            start_s,
        };
        Box::new(Valid::<Chirp>::new(c, hz).expect("a valid chirp"))
    };
    let mut b = Bench::new(&sc, FaultInjection::default());
    b.lp.hello();
    for _ in 0..20 {
        b.tick();
    }
    b.lp.handle(HwCommand::SetLiveChirp(Some(chirp(b.t + 0.1))), b.t)
        .expect("handled");
    assert!(b.lp.live_chirp().is_none(), "disarmed: no chirp");
    let why = b.lp.setting_error.clone().unwrap_or_default();
    assert!(why.contains("only armed"), "refusal: {why}");
    for _ in 0..100 {
        assert_eq!(
            b.tick().duties.to_array(),
            [0.0; 4],
            "disarmed, nothing moves"
        );
    }

    b.connect_and_arm();
    let start = b.t + 0.1;
    b.lp.handle(HwCommand::SetLiveChirp(Some(chirp(start))), b.t)
        .expect("handled");
    assert!(b.lp.live_chirp().is_some(), "armed: the chirp runs");
    let (mut before, mut swept, mut at_ceiling, mut lowest) = (0, 0, 0, f64::INFINITY);
    while b.t < start + 1.0 {
        let r = b.tick();
        let down = r.duties.to_array()[0];
        assert!(
            down <= ceiling + 1e-9,
            "down duty {down} % past the ceiling {ceiling} %"
        );
        if r.t_s < start {
            assert_eq!(down, 60.0, "no chirp before its start (t = {})", r.t_s);
            before += 1;
        } else {
            // 60 % + 20 % sin(…): clamped at the ceiling on the top half of each cycle.
            swept += 1;
            at_ceiling += usize::from(down == ceiling);
            lowest = lowest.min(down);
        }
        if r.t_s >= start + 0.5 {
            b.lp.handle(HwCommand::EmergencyStop, b.t).expect("E-stop");
            break;
        }
    }
    assert!(
        before > 0 && swept > 100,
        "{before} ticks before, {swept} swept"
    );
    assert!(
        at_ceiling > 10,
        "the chirp reached the ceiling ({at_ceiling} ticks)"
    );
    assert!(lowest < 50.0, "the chirp lowered the duty to {lowest} %");
    // Ended in the next tick, before the stage steps (the one place the loop drops it).
    assert_eq!(b.tick().duties.to_array(), [0.0; 4], "stopped");
    assert!(b.lp.live_chirp().is_none(), "the E-stop ended the chirp");
    for _ in 0..50 {
        assert_eq!(b.tick().duties.to_array(), [0.0; 4], "stopped");
    }
}
