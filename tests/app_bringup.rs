//! The app's Bring-up tab (issue 15, item 6), driven headless with egui_kittest: the probe
//! runs off the frame, the motor test goes through the interlock and the session, and a
//! calibration typed in the tab is applied and saved into the scenario file with its comments.
#![cfg(all(unix, feature = "app", feature = "hardware"))]

mod common;

use dtras::app::hardware_link::EMULATED_PORT;
use dtras::app::loop_handle::Clock;
use dtras::app::{AppOptions, DtrasApp};
use dtras::hardware::hw_loop::MOTOR_TEST_INTERLOCK;
use dtras::hardware::supervisor::{SupervisorState, ARM_RISK_STATEMENT};
use dtras::hardware::{HwCommand, MotorTestCommand};
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn harness(scenario: Option<PathBuf>) -> Harness<'static, DtrasApp> {
    let mut h = Harness::builder()
        .with_size([1600.0, 1000.0])
        .build_eframe(move |cc| {
            DtrasApp::new(
                cc,
                AppOptions {
                    scenario,
                    clock: Clock::Manual,
                    start_paused: false,
                    persist: false,
                },
            )
            .expect("the app starts")
        });
    h.run_steps(2);
    h.get_by_label("Bring-up").click();
    h.run_steps(2);
    h
}

/// Draw frames (each must be quick: nothing in the tab may block) until `cond` or `limit`.
fn frames_until(
    h: &mut Harness<'static, DtrasApp>,
    limit: Duration,
    mut cond: impl FnMut(&Harness<'static, DtrasApp>) -> bool,
) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        let f = Instant::now();
        h.run_steps(1);
        assert!(
            f.elapsed() < Duration::from_millis(500),
            "a frame took {:?}",
            f.elapsed()
        );
        if cond(h) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

fn type_text(h: &mut Harness<'static, DtrasApp>, label: &str, text: &str) {
    h.get_by_label(label).click();
    h.run_steps(2);
    h.event(egui::Event::Text(text.to_owned()));
    h.run_steps(1);
    h.key_press(egui::Key::Enter);
    h.run_steps(2);
}

#[test]
fn the_probe_runs_off_the_frame_and_shows_what_the_rig_answered_or_why_not() {
    let mut h = harness(None);
    // A terminal nobody answers on: the tab keeps drawing while the probe waits it out.
    let (_master, _slave, silent) = dtras::hardware::transport::pty_pair().expect("pty");
    type_text(&mut h, "port to probe", &silent);
    h.get_by_label("Probe").click();
    h.run_steps(2);
    assert!(h.query_by_label("probing…").is_some());
    assert!(
        frames_until(&mut h, Duration::from_secs(6), |h| h
            .query_by_label_contains("no HelloAck within 3.0 s")
            .is_some()),
        "the silent port's reason"
    );
    // An emulated rig answers with its handshake.
    let sc = dtras::app::default_scenario().expect("default scenario");
    let rig = dtras::hardware::PtyRig::new(&sc, Default::default()).expect("rig");
    let path = rig.path().display().to_string();
    // A fresh window, so the path goes into an empty field.
    let mut h = harness(None);
    type_text(&mut h, "port to probe", &path);
    assert!(h.query_by_label(&path).is_some(), "the typed path is a row");
    h.get_by_label("Probe").click();
    assert!(
        frames_until(&mut h, Duration::from_secs(6), |h| h
            .query_by_label_contains(
                "protocol v2, ceiling 74.00 %, telemetry 500 Hz, watchdog 100 ms; disarmed"
            )
            .is_some()),
        "the rig's answer"
    );
}

#[test]
fn the_motor_test_starts_only_through_the_interlock_and_its_stop_sends_zero_throttle() {
    let mut h = harness(None);
    assert!(h
        .query_by_label_contains("Connect the rig (or the emulated rig) in the Source tab")
        .is_some());
    h.state_mut()
        .session_mut()
        .connect_hardware(EMULATED_PORT, 500_000)
        .expect("the emulated rig connects");
    let snap = |h: &Harness<'static, DtrasApp>| {
        h.state()
            .session()
            .hardware
            .as_ref()
            .expect("connected")
            .snapshot()
    };
    assert!(frames_until(&mut h, Duration::from_secs(3), |h| snap(h)
        .state
        == Some(SupervisorState::Disarmed)));
    // The session checks before anything is sent.
    let s = h.state_mut().session_mut();
    assert!(s
        .motor_test(MotorTestCommand::Set {
            motor: 0,
            duty_pct: f64::NAN
        })
        .is_err());
    h.get_by_label(MOTOR_TEST_INTERLOCK).click();
    assert!(frames_until(&mut h, Duration::from_secs(2), |h| snap(h)
        .motor_test
        .is_some_and(|m| m.active)));
    h.run_steps(1);
    assert!(h
        .query_by_label_contains("arm in the Source tab to spin")
        .is_some());
    let hw = h.state().session().hardware.as_ref().expect("connected");
    hw.send(HwCommand::Arm(ARM_RISK_STATEMENT.into()));
    assert!(frames_until(&mut h, Duration::from_secs(2), |h| snap(h)
        .state
        == Some(SupervisorState::Armed)));
    h.state_mut()
        .session_mut()
        .motor_test(MotorTestCommand::Set {
            motor: 2,
            duty_pct: 58.0,
        })
        .expect("sent");
    assert!(frames_until(&mut h, Duration::from_secs(2), |h| snap(h)
        .motor_test
        .is_some_and(|m| m.duties_pct[2] == 58.0)));
    h.run_steps(1);
    assert!(h.query_by_label_contains("automatic stop in").is_some());
    h.get_by_label("STOP MOTORS").click();
    assert!(frames_until(&mut h, Duration::from_secs(2), |h| snap(h)
        .motor_test
        .is_some_and(|m| m.duties_pct == [50.0; 4])));
    // Unticking the interlock leaves the test and disarms.
    h.get_by_label(MOTOR_TEST_INTERLOCK).click();
    assert!(frames_until(&mut h, Duration::from_secs(2), |h| snap(h)
        .state
        == Some(SupervisorState::Disarmed)
        && snap(h).motor_test.is_some_and(|m| !m.active)));
    h.state_mut().session_mut().disconnect_hardware();
}

#[test]
fn a_calibration_typed_in_the_tab_is_applied_and_saved_into_the_scenario_with_its_comments() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("rig.toml");
    let params = common::asset("params/default.toml");
    let text = format!(
        "# The lab's rig: keep this comment.\nname = \"lab\"\nparams = {:?}\nduration_s = 10.0\n\n[rates]\n# control at 200 Hz\ncontrol_hz = 200.0\n",
        params.display().to_string()
    );
    std::fs::write(&path, &text).expect("write");
    let mut h = harness(Some(path.clone()));
    type_text(&mut h, "calibration.esc_zero_duty_pct[0]", "51.25");
    h.get_by_label("Apply").click();
    h.run_steps(2);
    assert_eq!(
        h.state()
            .session()
            .scenario
            .file
            .calibration
            .esc_zero_duty_pct,
        [51.25, 50.0, 50.0, 50.0]
    );
    h.get_by_label("Save to scenario file").click();
    h.run_steps(2);
    let saved = std::fs::read_to_string(&path).expect("read");
    assert!(
        saved.starts_with(&text),
        "everything before stays:\n{saved}"
    );
    assert!(
        saved.contains("esc_zero_duty_pct = [51.25, 50.0, 50.0, 50.0]"),
        "{saved}"
    );
    let back = dtras::scenario::Scenario::load(&path).expect("loads again");
    assert_eq!(back.file.calibration.esc_zero_duty_pct[0], 51.25);
    // A value that does not validate changes nothing.
    let s = h.state_mut().session_mut();
    let mut bad = s.scenario.file.calibration.clone();
    bad.accel_scale[1] = f64::INFINITY;
    let e = s.apply_calibration(bad).expect_err("refused");
    assert!(e.contains("calibration.accel_scale[1]"), "{e}");
    assert_eq!(s.scenario.file.calibration.accel_scale, [1.0; 3]);
}
