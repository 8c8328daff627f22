//! Bring-up (issue 15, item 6): the handshake probe, the motor test's safety rules on the
//! emulator behind a real pseudo-terminal, sign checks on the emulated rig, and the rig
//! calibration from the scenario file to the estimator's input.
#![cfg(all(unix, feature = "hardware"))]

mod common;

use dtras::hardware::hw_loop::{MOTOR_TEST_AUTO_STOP_S, MOTOR_TEST_INTERLOCK};
use dtras::hardware::probe::{probe_port, probe_transport, ProbeError};
use dtras::hardware::signs::{SignCheckRun, Verdict, SIGN_CHECKS};
use dtras::hardware::supervisor::ARM_RISK_STATEMENT;
use dtras::hardware::transport::{pty_pair, SerialTransport};
use dtras::hardware::{
    EmulatorConfig, HardwareLoop, HwCommand, HwLoopConfig, MemoryTransport, MotorTestCommand,
    MotorTestError, PtyRig, RigEmulator, SupervisorState, Transport,
};
use dtras::scenario::Scenario;
use std::time::Duration;

fn scenario() -> Scenario {
    common::scenario_from(
        r#"
name = "bring-up"
params = "../params/default.toml"
duration_s = 60.0
# The beam at rest (the identified parameters' idle rest angle): arming needs a still rig.
[initial]
theta_deg = -11.2133
[controller]
kind = "open_loop"
[controller.open_loop.duties_pct]
down = 50.0
up = 50.0
left = 50.0
right = 50.0
"#,
    )
}

/// The emulator and the loop on the two ends of a real pseudo-terminal, both driven by one
/// explicit clock (so the 3 s auto stop and the watchdogs are tested in loop time).
struct PtyBench<T: Transport> {
    emu: RigEmulator,
    emu_port: T,
    lp: HardwareLoop<T>,
    t: f64,
    /// Stop feeding the emulator (the link goes silent both ways).
    cut: bool,
}

impl PtyBench<SerialTransport> {
    fn new(sc: &Scenario, rig_ceiling_pct: f64) -> Self {
        let (master, slave, _) = pty_pair().expect("pty");
        Self::on(sc, rig_ceiling_pct, master, slave)
    }
}

impl PtyBench<MemoryTransport> {
    fn memory(sc: &Scenario) -> Self {
        let (a, b) = MemoryTransport::pair();
        Self::on(sc, 74.0, b, a)
    }
}

impl<T: Transport> PtyBench<T> {
    fn on(sc: &Scenario, rig_ceiling_pct: f64, emu_port: T, loop_port: T) -> Self {
        let emu = RigEmulator::new(
            sc,
            EmulatorConfig {
                duty_ceiling_pct: rig_ceiling_pct,
                ..Default::default()
            },
        );
        let lp = HardwareLoop::new(loop_port, sc, HwLoopConfig::default()).expect("loop");
        Self {
            emu,
            emu_port,
            lp,
            t: 0.0,
            cut: false,
        }
    }

    fn pump(&mut self) {
        if self.cut {
            return;
        }
        let mut buf = [0u8; 4096];
        // A pseudo-terminal hands bytes over shortly after the write: wait up to 1 ms.
        while let Ok(n) = self.emu_port.read(&mut buf, Duration::from_millis(1)) {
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

    fn tick(&mut self) -> dtras::sim::LoopRecord {
        self.t += 0.002;
        self.pump();
        self.lp.tick(self.t)
    }

    fn ticks(&mut self, n: usize) -> dtras::sim::LoopRecord {
        let mut last = self.tick();
        for _ in 1..n {
            last = self.tick();
        }
        last
    }

    fn cmd(&mut self, c: MotorTestCommand) {
        self.lp
            .handle(HwCommand::MotorTest(c), self.t)
            .expect("handled");
    }

    fn connect(&mut self) {
        self.lp.hello();
        self.ticks(30);
        assert!(self.lp.hello_ack.is_some(), "no HelloAck");
        assert_eq!(*self.lp.state(), SupervisorState::Disarmed);
    }

    fn arm(&mut self) {
        self.lp
            .handle(HwCommand::Arm(ARM_RISK_STATEMENT.into()), self.t)
            .expect("arm");
        self.ticks(10);
        assert!(self.emu.armed(), "the emulator did not arm");
    }

    fn enter(&mut self) {
        self.cmd(MotorTestCommand::Enter {
            interlock: MOTOR_TEST_INTERLOCK.into(),
        });
        assert!(self.lp.motor_test_status().active);
    }

    /// The duties the emulated ESCs carry now.
    fn rig_duties(&self) -> [f64; 4] {
        self.emu.plant().duties().to_array()
    }
}

#[test]
fn the_motor_test_refuses_without_the_interlock_and_while_disarmed() {
    let mut b = PtyBench::new(&scenario(), 74.0);
    b.connect();
    b.cmd(MotorTestCommand::Enter {
        interlock: "yes".into(),
    });
    let st = b.lp.motor_test_status();
    assert!(!st.active);
    assert_eq!(st.refused, Some(MotorTestError::NotConfirmed));
    b.cmd(MotorTestCommand::Set {
        motor: 0,
        duty_pct: 60.0,
    });
    assert_eq!(
        b.lp.motor_test_status().refused,
        Some(MotorTestError::NotActive)
    );
    b.enter();
    b.cmd(MotorTestCommand::Set {
        motor: 0,
        duty_pct: 60.0,
    });
    assert!(matches!(
        b.lp.motor_test_status().refused,
        Some(MotorTestError::NotArmed(SupervisorState::Disarmed))
    ));
    b.ticks(20);
    assert_eq!(b.rig_duties(), [0.0; 4], "nothing reaches a disarmed rig");
    // Arming afterwards does not pick up the refused duty: every motor at zero throttle.
    b.arm();
    b.ticks(10);
    assert_eq!(b.rig_duties(), [50.0; 4]);
    b.cmd(MotorTestCommand::Set {
        motor: 4,
        duty_pct: 55.0,
    });
    assert_eq!(
        b.lp.motor_test_status().refused,
        Some(MotorTestError::NoSuchMotor(4))
    );
    b.cmd(MotorTestCommand::Set {
        motor: 1,
        duty_pct: f64::NAN,
    });
    assert!(matches!(
        b.lp.motor_test_status().refused,
        Some(MotorTestError::NotFinite { motor: "up", .. })
    ));
    b.ticks(10);
    assert_eq!(b.rig_duties(), [50.0; 4]);
}

#[test]
fn test_duties_reach_the_escs_capped_at_the_ceiling_the_rig_reported() {
    // The rig's ceiling (65 %) is below the PC's (74 %): the handshake's wins.
    let mut b = PtyBench::new(&scenario(), 65.0);
    b.connect();
    b.arm();
    b.enter();
    assert!((b.lp.motor_test_status().ceiling_pct - 65.0).abs() < 1e-9);
    b.cmd(MotorTestCommand::Set {
        motor: 0,
        duty_pct: 90.0,
    });
    b.cmd(MotorTestCommand::Set {
        motor: 2,
        duty_pct: 55.5,
    });
    let st = b.lp.motor_test_status();
    assert_eq!(st.duties_pct, [65.0, 50.0, 55.5, 50.0]);
    assert_eq!(st.capped, [true, false, false, false]);
    let r = b.ticks(10);
    assert_eq!(r.duties.to_array(), [65.0, 50.0, 55.5, 50.0]);
    assert_eq!(b.rig_duties(), [65.0, 50.0, 55.5, 50.0]);
    // Not even the rig had to clamp: no duty above its ceiling was sent.
    assert!(b.emu.armed());
}

#[test]
fn releasing_a_slider_sends_zero_throttle_for_that_motor() {
    let mut b = PtyBench::new(&scenario(), 74.0);
    b.connect();
    b.arm();
    b.enter();
    b.cmd(MotorTestCommand::Set {
        motor: 1,
        duty_pct: 60.0,
    });
    b.cmd(MotorTestCommand::Set {
        motor: 3,
        duty_pct: 57.0,
    });
    b.ticks(10);
    assert_eq!(b.rig_duties(), [50.0, 60.0, 50.0, 57.0]);
    b.cmd(MotorTestCommand::Release { motor: 1 });
    b.ticks(5);
    assert_eq!(
        b.rig_duties(),
        [50.0, 50.0, 50.0, 57.0],
        "released = 50 % = zero throttle"
    );
    b.cmd(MotorTestCommand::StopAll);
    b.ticks(5);
    assert_eq!(b.rig_duties(), [50.0; 4]);
    assert!(b.emu.armed(), "stop keeps the rig armed at zero throttle");
}

#[test]
fn the_motor_test_stops_by_itself_3_s_after_the_last_change_on_the_loops_clock() {
    let mut b = PtyBench::new(&scenario(), 74.0);
    b.connect();
    b.arm();
    b.enter();
    b.cmd(MotorTestCommand::Set {
        motor: 0,
        duty_pct: 58.0,
    });
    let t_set = b.t;
    // A change at 2 s restarts the 3 s.
    while b.t < t_set + 2.0 {
        b.tick();
    }
    b.cmd(MotorTestCommand::Set {
        motor: 0,
        duty_pct: 59.0,
    });
    let t_change = b.t;
    while b.t < t_change + MOTOR_TEST_AUTO_STOP_S - 0.01 {
        b.tick();
        assert_eq!(
            b.lp.motor_test_status().duties_pct[0],
            59.0,
            "t = {:.3}",
            b.t - t_change
        );
    }
    assert_eq!(b.rig_duties()[0], 59.0);
    let left =
        b.lp.motor_test_status()
            .auto_stop_in_s
            .expect("counting down");
    assert!(left < 0.02, "{left}");
    b.ticks(10);
    let st = b.lp.motor_test_status();
    assert_eq!(st.duties_pct, [50.0; 4]);
    assert!(st.active, "the mode stays on; only the duties stop");
    assert!(
        st.stopped_because
            .as_deref()
            .is_some_and(|w| w.contains("automatic stop")),
        "{st:?}"
    );
    assert_eq!(b.rig_duties(), [50.0; 4]);
    assert!(b.emu.armed());
}

#[test]
fn an_emergency_stop_during_the_motor_test_zeroes_disarms_and_ends_the_mode() {
    let mut b = PtyBench::new(&scenario(), 74.0);
    b.connect();
    b.arm();
    b.enter();
    b.cmd(MotorTestCommand::Set {
        motor: 0,
        duty_pct: 62.0,
    });
    b.ticks(10);
    assert_eq!(b.rig_duties()[0], 62.0);
    b.lp.handle(HwCommand::EmergencyStop, b.t).expect("e-stop");
    b.ticks(2);
    assert!(!b.emu.armed(), "the rig disarmed within the tick");
    assert_eq!(b.rig_duties(), [0.0; 4]);
    let st = b.lp.motor_test_status();
    assert!(!st.active, "{st:?}");
    assert!(st
        .stopped_because
        .as_deref()
        .is_some_and(|w| w.contains("emergency stop")));
    // Cleared and armed again, nothing spins until the interlock is confirmed again.
    b.lp.handle(HwCommand::ClearFault, b.t).expect("clear");
    b.ticks(5);
    b.arm();
    b.cmd(MotorTestCommand::Set {
        motor: 0,
        duty_pct: 62.0,
    });
    assert_eq!(
        b.lp.motor_test_status().refused,
        Some(MotorTestError::NotActive)
    );
    b.ticks(5);
    assert!(b.rig_duties()[0] <= 50.0, "{:?}", b.rig_duties());
}

#[test]
fn losing_the_link_during_the_motor_test_ends_it_and_the_rig_cuts_its_motors() {
    let mut b = PtyBench::new(&scenario(), 74.0);
    b.connect();
    b.arm();
    b.enter();
    b.cmd(MotorTestCommand::Set {
        motor: 2,
        duty_pct: 60.0,
    });
    b.ticks(10);
    assert_eq!(b.rig_duties()[2], 60.0);
    // The cable goes: the loop hears nothing for > 200 ms; the rig's watchdog cuts at 100 ms.
    b.cut = true;
    b.ticks(120);
    assert!(
        matches!(b.lp.state(), SupervisorState::Fault(_)),
        "{:?}",
        b.lp.state()
    );
    let st = b.lp.motor_test_status();
    assert!(!st.active && st.duties_pct == [50.0; 4], "{st:?}");
    // The rig (advanced without the PC) cut its outputs by itself.
    b.cut = false;
    b.emu.advance(b.t);
    assert_eq!(b.rig_duties(), [0.0; 4]);
    assert!(!b.emu.armed());
}

#[test]
fn leaving_the_motor_test_disarms_so_the_controller_never_takes_over() {
    let mut b = PtyBench::new(&scenario(), 74.0);
    b.connect();
    b.arm();
    b.enter();
    b.cmd(MotorTestCommand::Set {
        motor: 0,
        duty_pct: 56.0,
    });
    b.ticks(5);
    b.cmd(MotorTestCommand::Leave);
    b.ticks(5);
    assert_eq!(*b.lp.state(), SupervisorState::Disarmed);
    assert!(!b.emu.armed());
    assert_eq!(b.rig_duties(), [0.0; 4]);
}

#[test]
fn spinning_the_down_motor_passes_its_sign_check_and_the_right_one_its_own() {
    let mut b = PtyBench::memory(&scenario());
    b.connect();
    b.arm();
    b.enter();
    let mut down = SignCheckRun::new(SIGN_CHECKS[4]);
    down.feed(&b.tick());
    b.cmd(MotorTestCommand::Set {
        motor: 0,
        duty_pct: 62.0,
    });
    for _ in 0..1000 {
        if down.feed(&b.tick()) != Verdict::Waiting {
            break;
        }
    }
    assert!(matches!(down.verdict, Verdict::Pass { .. }), "{down:?}");
    // Spinning the down motor is no pass for the up motor's check (θ rose, it wants a fall).
    let mut up = SignCheckRun::new(SIGN_CHECKS[5]);
    b.cmd(MotorTestCommand::StopAll);
    up.feed(&b.tick());
    b.cmd(MotorTestCommand::Set {
        motor: 0,
        duty_pct: 66.0,
    });
    for _ in 0..1000 {
        if up.feed(&b.tick()) != Verdict::Waiting {
            break;
        }
    }
    assert!(matches!(up.verdict, Verdict::Fail { .. }), "{up:?}");
    let mut right = SignCheckRun::new(SIGN_CHECKS[7]);
    b.cmd(MotorTestCommand::StopAll);
    right.feed(&b.tick());
    b.cmd(MotorTestCommand::Set {
        motor: 3,
        duty_pct: 62.0,
    });
    for _ in 0..1400 {
        if right.feed(&b.tick()) != Verdict::Waiting {
            break;
        }
    }
    assert!(matches!(right.verdict, Verdict::Pass { .. }), "{right:?}");
}

fn with_calibration(cal: &str) -> Result<Scenario, dtras::error::FileError> {
    Scenario::from_toml_str(
        &format!(
            "name = \"cal\"\nparams = \"../params/default.toml\"\nduration_s = 10.0\n\n[calibration]\n{cal}\n"
        ),
        &common::asset("scenarios/test.toml"),
    )
}

#[test]
fn a_calibration_section_loads_and_a_non_finite_value_is_refused_with_file_line_and_field() {
    let sc =
        with_calibration("gyro_bias_deg_per_s = [0.5, -1.0, 2.0]\naccel_scale = [1.0, 1.01, 0.99]")
            .expect("loads");
    assert_eq!(sc.file.calibration.gyro_bias_deg_per_s, [0.5, -1.0, 2.0]);
    assert_eq!(sc.file.calibration.esc_zero_duty_pct, [50.0; 4], "default");
    let e = with_calibration(
        "accel_offset_m_per_s2 = [0.0, 0.0, 0.0]\ngyro_bias_deg_per_s = [0.0, nan, 0.0]",
    )
    .expect_err("nan");
    let text = e.to_string();
    assert!(text.contains("test.toml:7"), "{text}");
    assert!(
        text.contains("calibration.gyro_bias_deg_per_s[1]"),
        "{text}"
    );
    assert!(text.contains("NaN"), "{text}");
    let e = with_calibration("esc_zero_duty_pct = [50.0, 50.0, 50.0, inf]").expect_err("inf");
    assert!(
        e.to_string().contains("calibration.esc_zero_duty_pct[3]"),
        "{e}"
    );
    let e = with_calibration("gyro_bias = [0.0, 0.0, 0.0]").expect_err("unknown key");
    assert!(e.to_string().contains("gyro_bias"), "{e}");
}

#[test]
fn the_rig_calibration_corrects_every_imu_sample_before_the_estimator_and_applies_live() {
    // Two identical runs on the deterministic in-memory link: one with a calibration.
    let plain = scenario();
    let mut cal = plain.clone();
    cal.file.calibration.gyro_bias_deg_per_s = [0.5, -1.0, 2.0];
    cal.file.calibration.accel_offset_m_per_s2 = [0.1, 0.2, -0.3];
    cal.file.calibration.accel_scale = [1.0, 1.0, 1.02];
    let mut a = PtyBench::memory(&plain);
    let mut b = PtyBench::memory(&cal);
    a.lp.hello();
    b.lp.hello();
    let mut fresh = 0;
    for _ in 0..300 {
        let (ra, rb) = (a.tick(), b.tick());
        assert_eq!(ra.imu_fresh, rb.imu_fresh);
        if rb.imu_fresh {
            fresh += 1;
            assert_eq!(rb.imu, cal.file.calibration.correct(&ra.imu));
            assert!((rb.imu.gyro_dps[1] - (ra.imu.gyro_dps[1] + 1.0)).abs() < 1e-12);
            assert!((rb.imu.accel_mps2[2] - (ra.imu.accel_mps2[2] + 0.3) * 1.02).abs() < 1e-12);
        }
    }
    assert!(fresh > 50, "{fresh} IMU samples");
    // A calibration sent live takes effect from the next sample, and is in the scenario the
    // loop publishes.
    let new = dtras::stage::Valid::<dtras::sensors::RigCalibration>::new(Default::default())
        .expect("identity is valid");
    let rev = b.lp.scenario_revision();
    b.lp.handle(HwCommand::SetCalibration(Box::new(new)), b.t)
        .expect("handled");
    assert!(b.lp.scenario_revision() > rev);
    assert!(b.lp.scenario().file.calibration.is_identity());
    for _ in 0..100 {
        let (ra, rb) = (a.tick(), b.tick());
        assert_eq!(ra.imu, rb.imu);
    }
}

#[test]
fn probing_an_emulated_rig_reports_its_handshake_without_connecting() {
    let cfg = EmulatorConfig {
        duty_ceiling_pct: 70.0,
        ..EmulatorConfig::default()
    };
    let rig = PtyRig::new(&scenario(), cfg).expect("rig");
    let path = rig.path().display().to_string();
    let ports = dtras::hardware::probe::candidate_ports();
    assert!(ports.contains(&path), "{path} not in {ports:?}");
    let r = probe_port(&path, 500_000, Duration::from_secs(3)).expect("probe");
    assert_eq!(r.version, 2);
    assert!((r.duty_ceiling_pct - 70.0).abs() < 1e-9);
    assert_eq!(r.telemetry_hz, 500);
    assert_eq!(r.watchdog_ms, 100.0);
    let t = r.telemetry.expect("first telemetry");
    assert!(!t.armed, "a probe never arms");
    assert!(r.summary().contains("ceiling 70.00 %"), "{}", r.summary());
    // A second probe of the same port works as well (the first closed it).
    assert!(probe_port(&path, 500_000, Duration::from_secs(3)).is_ok());
}

#[test]
fn a_probe_says_in_one_line_why_nothing_answered() {
    let e = probe_port("/dev/does-not-exist", 500_000, Duration::from_millis(300))
        .expect_err("no port");
    assert!(matches!(e, ProbeError::Open { .. }), "{e}");
    assert!(
        e.to_string().starts_with("cannot open /dev/does-not-exist"),
        "{e}"
    );
    // A terminal with nobody behind it.
    let (_master, mut slave, _) = pty_pair().expect("pty");
    let t0 = std::time::Instant::now();
    let e = probe_transport(&mut slave, Duration::from_millis(400)).expect_err("silent");
    assert!(matches!(e, ProbeError::NoAnswer { .. }), "{e}");
    assert!(t0.elapsed() < Duration::from_secs(2));
    assert!(!e.to_string().contains('\n'));
    // A rig of another protocol version.
    let (mut pc, mut fake) = MemoryTransport::pair();
    let th = std::thread::spawn(move || {
        let mut buf = [0u8; 256];
        let _ = fake.read(&mut buf, Duration::from_secs(2));
        let mut f = [0u8; dtras::link::MAX_FRAME];
        let n = dtras::link::encode_frame(
            &dtras::link::Message::HelloAck {
                version: 1,
                duty_ceiling: 7400,
                telemetry_hz: 500,
            },
            0,
            &mut f,
        );
        fake.write_all(&f[..n]).expect("write");
        std::thread::sleep(Duration::from_millis(700));
    });
    let e = probe_transport(&mut pc, Duration::from_secs(2)).expect_err("v1");
    assert_eq!(
        e.to_string(),
        "memory:a: protocol version mismatch: PC v2, rig v1"
    );
    th.join().expect("join");
}
