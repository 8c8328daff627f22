//! The desktop app, driven headless with egui_kittest (accessibility labels find the
//! widgets). The loop runs on a manual clock: nothing moves until a test lets virtual wall
//! time pass with `Session::run_for`, so every test is deterministic.
#![cfg(feature = "app")]

mod common;

use dtras::app::file_dialog::FileKind;
use dtras::app::loop_handle::Clock;
use dtras::app::{AppOptions, DtrasApp, PendingDiscard};
use dtras::trajectory::Trajectory;
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use std::path::{Path, PathBuf};

fn harness(scenario: Option<PathBuf>) -> Harness<'static, DtrasApp> {
    Harness::builder()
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
            .expect("the app starts on the scenario")
        })
}

/// Let `wall_s` of wall time pass for the loop, then draw two frames.
fn advance(h: &mut Harness<'static, DtrasApp>, wall_s: f64) {
    h.state_mut().session_mut().run_for(wall_s);
    h.run_steps(2);
}

/// Draw frames until a label containing `text` shows (a worker thread's result), at most two
/// minutes; `what` names the job in the failure.
fn wait_for_label(h: &mut Harness<'static, DtrasApp>, text: &str, what: &str) {
    assert!(
        frames_until(h, 120.0, |h| h.query_by_label_contains(text).is_some()),
        "{what} did not finish"
    );
}

/// Click a number field, type `text`, press Enter.
fn type_into(h: &mut Harness<'static, DtrasApp>, label: &str, text: &str) {
    h.get_by_label(label).click();
    h.run_steps(2);
    // The field is now a focused text edit: typed text goes to it.
    h.event(egui::Event::Text(text.to_owned()));
    h.run_steps(1);
    h.key_press(egui::Key::Enter);
    h.run_steps(2);
}

/// File menu → `entry`, then in the file dialog click `file` and the dialog's `button`.
fn pick_in_dialog(h: &mut Harness<'static, DtrasApp>, entry: &str, file: &str, button: &str) {
    h.get_by_label("File").click();
    h.run_steps(2);
    h.get_by_label(entry).click();
    h.run_steps(3);
    assert!(h.state().file_dialog_open(), "{entry} opens a file dialog");
    h.get_by_label(&format!("🗋 {file}")).click();
    h.run_steps(2);
    h.get_by_label(button).click();
    h.run_steps(3);
}

fn sim_time(h: &Harness<'static, DtrasApp>) -> f64 {
    h.state().session().handle.shared().sim_time_s()
}

fn default_params_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/params/default.toml")
}

#[test]
fn changing_a_gain_in_the_panel_changes_the_running_controller() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.2);
    let gains = |h: &Harness<'static, DtrasApp>| {
        let sim = h
            .state()
            .session()
            .handle
            .simulation()
            .expect("manual clock");
        assert_eq!(sim.controller_kind(), dtras::control::ControllerKind::Cfsf);
        sim.scenario().file.controller.cfsf.clone()
    };
    assert_eq!(gains(&h).pitch_down.k_p_per_s, 4.0);
    type_into(&mut h, "cfsf.pitch_down.k_p_per_s", "5.5");
    advance(&mut h, 0.2);
    assert_eq!(
        gains(&h).pitch_down.k_p_per_s,
        5.5,
        "the running controller got the new gain"
    );
    assert_eq!(gains(&h).pitch_up.k_p_per_s, 2.5, "nothing else changed");
}

#[test]
fn a_non_finite_gain_is_refused_with_an_inline_message() {
    let mut h = harness(None);
    h.run_steps(2);
    type_into(&mut h, "cfsf.pitch_down.k_p_per_s", "inf");
    assert!(h.query_by_label("must be a finite number").is_some());
    type_into(&mut h, "duty_ceiling_pct", "150");
    assert!(h.query_by_label("must be in [50, 100] %").is_some());
    advance(&mut h, 0.1);
    let sim = h
        .state()
        .session()
        .handle
        .simulation()
        .expect("manual clock");
    assert_eq!(
        sim.scenario().file.controller.cfsf.pitch_down.k_p_per_s,
        4.0
    );
    assert_eq!(sim.scenario().file.controller.duty_ceiling_pct, 74.0);
}

#[test]
fn pause_stops_simulation_time() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.5);
    let t_running = sim_time(&h);
    assert!(t_running > 0.45, "runs in real time: t = {t_running}");
    h.key_press(egui::Key::Space);
    h.run_steps(2);
    assert!(h.state().paused());
    advance(&mut h, 2.0);
    let t_paused = sim_time(&h);
    assert!(
        (t_paused - t_running).abs() < 0.011,
        "paused: {t_running} → {t_paused}"
    );
    h.key_press(egui::Key::Space);
    h.run_steps(2);
    advance(&mut h, 1.0);
    let t_resumed = sim_time(&h);
    assert!(
        (t_resumed - t_paused - 1.0).abs() < 0.02,
        "resumed: {t_paused} → {t_resumed}"
    );
}

#[test]
fn loading_a_broken_scenario_shows_the_error_and_keeps_the_session() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("broken.toml");
    let text = format!(
        "name = \"broken\"\nparams = \"{}\"\nduration_s = 5.0\n\n[rates]\nplant_hz = -1000.0\n",
        default_params_path().display()
    );
    std::fs::write(&bad, text).expect("write scenario");

    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.3);
    let name_before = h.state().session().scenario.file.name.clone();
    let run_before = h.state().session().handle.shared().run_id();

    // The dialog starts in the folder of the most recent scenario.
    h.state_mut()
        .session_mut()
        .recent
        .push(FileKind::Scenario, &bad);
    pick_in_dialog(&mut h, "Open scenario…", "broken.toml", "Open");

    assert!(h.query_by_label("Scenario not loaded").is_some());
    let shown = h.query_all_by_label_contains("broken.toml:6: field `rates.plant_hz`");
    assert!(shown.count() >= 1, "the error names file, line and field");

    advance(&mut h, 0.3);
    let s = h.state().session();
    assert_eq!(s.scenario.file.name, name_before);
    assert_eq!(s.handle.shared().run_id(), run_before, "no restart");
    assert!(sim_time(&h) > 0.55, "the session keeps running");
}

#[test]
fn the_variable_step_rows_become_the_reference_the_simulation_follows() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("steps.toml");
    let text = format!(
        "name = \"steps\"\nparams = \"{}\"\nduration_s = 10.0\n\n\
         [trajectory.pitch]\ntype = \"variable_step\"\ninitial_deg = 0.0\n\
         times_s = [0.5]\nvalues_deg = [10.0]\n",
        default_params_path().display()
    );
    std::fs::write(&path, text).expect("write scenario");

    let mut h = harness(Some(path));
    h.run_steps(2);
    h.get_by_label("Trajectory").click();
    h.run_steps(2);
    type_into(&mut h, "pitch.values_deg[0]", "15");
    h.get_by_label("Add row").click();
    h.run_steps(2);
    type_into(&mut h, "pitch.times_s[1]", "1");
    type_into(&mut h, "pitch.values_deg[1]", "-5");

    let s = h.state().session();
    assert_eq!(
        s.scenario.file.trajectory.pitch,
        Trajectory::VariableStep {
            initial_deg: 0.0,
            times_s: vec![0.5, 1.0],
            values_deg: vec![15.0, -5.0],
        }
    );
    advance(&mut h, 1.5);
    let records = h.state().session().handle.run_records().expect("run");
    assert!(records.len() > 250);
    for r in &records {
        let want = if r.t_s < 0.5 {
            0.0
        } else if r.t_s < 1.0 {
            15.0
        } else {
            -5.0
        };
        assert!(
            (r.reference.theta_rad.to_degrees() - want).abs() < 1e-9,
            "t = {}: θ_r = {}°, want {want}°",
            r.t_s,
            r.reference.theta_rad.to_degrees()
        );
    }
}

#[test]
fn every_panel_draws_and_the_telemetry_reaches_the_plots() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 1.0);
    for tab in [
        "Source",
        "Bring-up",
        "Estimator",
        "Consistency",
        "Trajectory",
        "Disturbances",
        "Parameters",
        "Identify",
        "Metrics",
        "Steps",
        "Frequency",
        "Tune",
        "Monte-Carlo",
        "Fuzzy",
        "Recording",
        "Controller",
    ] {
        h.get_by_label(tab).click();
        h.run_steps(2);
    }
    let s = h.state().session();
    assert!(s.history.records().len() >= 190);
    assert_eq!(s.handle.shared().skipped(), 0);
}

#[test]
fn the_real_time_loop_counts_what_a_slow_gui_skips_and_records_everything() {
    use dtras::app::loop_handle::{LoopCommand, LoopHandle};
    let scenario = dtras::app::default_scenario().expect("default scenario");
    // A GUI that never drains, behind a channel of 16 records.
    let handle = LoopHandle::start(&scenario, Clock::RealTime, false, 16).expect("loop starts");
    std::thread::sleep(std::time::Duration::from_millis(600));
    handle.send(LoopCommand::SetPaused(true));
    std::thread::sleep(std::time::Duration::from_millis(100));
    let sh = handle.shared();
    let t = sh.sim_time_s();
    assert!(
        t > 0.2 && t < 1.5,
        "paced by the wall clock: t = {t} s after ~0.6 s"
    );
    let mut received = 0;
    handle.drain_telemetry(|_| received += 1);
    assert_eq!(received, 16, "the bounded channel holds 16");
    let stored = handle.run_records().expect("run").len() as u64;
    assert_eq!(stored, sh.ticks(), "the run log reproduces every record");
    assert_eq!(
        sh.skipped(),
        stored - 16,
        "every record the GUI missed is counted"
    );
    assert!(sh.paused());
}

#[test]
fn escape_is_an_emergency_stop_and_r_resets_the_run() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.3);
    h.key_press(egui::Key::Escape);
    h.run_steps(2);
    advance(&mut h, 0.2);
    {
        let s = h.state().session();
        assert!(!s.handle.shared().armed());
        let records = s.handle.run_records().expect("run");
        let last = records.last().expect("records");
        assert_eq!(last.duties, dtras::propulsion::MotorDuties::zero());
        assert!(!last.armed);
    }
    let run = h.state().session().handle.shared().run_id();
    h.key_press(egui::Key::R);
    h.run_steps(2);
    advance(&mut h, 0.1);
    let s = h.state().session();
    assert_eq!(s.handle.shared().run_id(), run + 1);
    assert!(s.handle.shared().sim_time_s() < 0.2, "restarted from t = 0");
}

#[test]
fn a_saved_scenario_loads_back_with_the_live_edits() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(None);
    h.run_steps(2);
    type_into(&mut h, "cfsf.yaw.k_v_per_s", "17");
    let out = dir.path().join("saved.toml");
    h.state_mut()
        .session_mut()
        .save_scenario(&out)
        .expect("save");
    let back = dtras::scenario::Scenario::load(&out).expect("the saved file loads");
    assert_eq!(back.file.controller.cfsf.yaw.k_v_per_s, 17.0);
    assert_eq!(back.params, h.state().session().scenario.params);
}

#[test]
fn a_covariance_entry_typed_in_the_estimator_panel_reaches_the_running_filter() {
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Estimator").click();
    h.run_steps(2);
    type_into(&mut h, "ekf.r_diag_deg2[0]", "0.25");
    advance(&mut h, 0.1);
    let sim = h
        .state()
        .session()
        .handle
        .simulation()
        .expect("manual clock");
    assert_eq!(sim.estimator_kind(), dtras::estimation::EstimatorKind::Ekf);
    assert_eq!(sim.scenario().file.estimator.ekf.r_diag_deg2[0], 0.25);
    type_into(&mut h, "ekf.r_diag_deg2[1]", "-1");
    assert!(h.query_by_label_contains("must be in [").is_some());
}

#[test]
fn the_estimator_panel_labels_each_q_and_r_entry_with_its_own_unit() {
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Estimator").click();
    h.run_steps(2);
    // Angles are variances in °², rates in (°/s)² (SPEC §5.6): one row per entry.
    for m in ["Q", "R"] {
        for (entry, unit) in [
            ("θ", "°²"),
            ("dθ/dt", "(°/s)²"),
            ("ψ", "°²"),
            ("dψ/dt", "(°/s)²"),
        ] {
            let label = format!("  {m} {entry} [{unit}]");
            assert!(h.query_by_label(&label).is_some(), "`{label}` is shown");
        }
    }
    assert!(h.query_by_label("  R dθ/dt [°²]").is_none());
    assert!(h.query_by_label("α — complementary blend").is_some());
    assert!(h.query_by_label("σ_gyro — gyro rate noise [°/s]").is_some());
}

#[test]
fn the_controller_panel_labels_gains_and_explains_them_on_hover() {
    let mut h = harness(None);
    h.run_steps(2);
    // One K_P per CFSF gain set (pitch down, pitch up, yaw).
    assert_eq!(h.query_all_by_label("K_P — position gain [1/s]").count(), 3);
    assert_eq!(
        h.query_all_by_label("K_A — acceleration gain [%/(°/s²)]")
            .count(),
        3
    );
    assert!(h.query_by_label("duty ceiling [%]").is_some());
    assert!(h.query_by_label_contains("thesis eq. 4.1,").is_none());
    h.query_all_by_label("K_P — position gain [1/s]")
        .next()
        .expect("a K_P label")
        .hover();
    // egui shows a tooltip after a short delay.
    h.run_steps(10);
    assert!(
        h.query_by_label_contains("thesis eq. 4.1,").is_some(),
        "the tooltip cites the equation"
    );
    assert!(h
        .query_by_label_contains("Scenario: controller.cfsf.pitch_down.k_p_per_s")
        .is_some());
}

#[test]
fn choosing_the_gravity_compensation_in_the_panel_reaches_the_running_controller() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.1);
    h.get_by_label("cfsf.gravity").click();
    h.run_steps(2);
    h.get_by_label("thesis").click();
    h.run_steps(2);
    advance(&mut h, 0.1);
    let sim = h
        .state()
        .session()
        .handle
        .simulation()
        .expect("manual clock");
    assert_eq!(
        sim.scenario().file.controller.cfsf.gravity,
        dtras::control::GravityCompSource::Thesis
    );
}

#[test]
fn the_metrics_panel_shows_the_latest_step_and_parameters_re_identify() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 5.0);
    h.get_by_label("Metrics").click();
    h.run_steps(3);
    // The default scenario steps both axes at t = 1 s: four columns report it.
    assert_eq!(h.query_all_by_label("1.00").count(), 4);
    assert_eq!(
        h.query_all_by_label("20.00").count(),
        2,
        "pitch step size 20°, true and estimate"
    );
    assert_eq!(
        h.query_all_by_label("30.00").count(),
        2,
        "yaw step size 30°"
    );

    h.get_by_label("Parameters").click();
    h.run_steps(2);
    h.get_by_label("Re-identify").click();
    h.run_steps(3);
    assert!(h.query_by_label("Identification report").is_some());
    assert!(h.query_by_label_contains("identification failed").is_none());
}

/// Draw frames (the hardware loop or a worker thread runs on its own) until `shown` holds,
/// for at most `limit_s` of wall time; whether it came.
fn frames_until(
    h: &mut Harness<'static, DtrasApp>,
    limit_s: f64,
    shown: impl Fn(&Harness<'static, DtrasApp>) -> bool,
) -> bool {
    let t0 = std::time::Instant::now();
    while t0.elapsed().as_secs_f64() < limit_s {
        h.run_steps(1);
        if shown(h) {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    false
}

/// The Source panel's state row reads exactly `disarmed` (the status bar's "(disarmed)" after
/// connecting does not count).
#[cfg(feature = "hardware")]
fn state_disarmed(h: &Harness<'static, DtrasApp>) -> bool {
    h.query_by_label("disarmed").is_some()
}

/// Some label contains `text`.
#[cfg(feature = "hardware")]
fn shows(text: &'static str) -> impl Fn(&Harness<'static, DtrasApp>) -> bool {
    move |h| h.query_all_by_label_contains(text).count() > 0
}

#[cfg(feature = "hardware")]
#[test]
fn unplugging_the_emulated_rig_shows_the_fault_and_the_app_keeps_running() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.2);
    connect_emulated_rig(&mut h);
    assert!(h.state().session().hardware.is_some(), "connected");
    assert!(
        frames_until(&mut h, 5.0, state_disarmed),
        "the emulated rig reports"
    );
    assert!(
        frames_until(&mut h, 3.0, shows("· p99 ")),
        "round trip shown"
    );

    // Pull the (emulated) cable: the fault shows, motors are off, the GUI goes on.
    h.get_by_label("Unplug emulated rig").click();
    assert!(
        frames_until(&mut h, 3.0, shows("FAULT: port lost")),
        "the fault is shown"
    );
    assert!(h.query_by_label("disarmed").is_none());
    assert!(frames_until(&mut h, 1.0, shows("retrying every")));
    assert!(
        h.query_by_label("Clear fault").is_none(),
        "a lost port is not cleared by asking"
    );
    let hw = h
        .state()
        .session()
        .hardware
        .as_ref()
        .expect("still connected");
    assert!(!hw.armed());
    assert!(hw.snapshot().running, "the loop keeps running");
    let before = h.state().session().history.records().len();
    std::thread::sleep(std::time::Duration::from_millis(200));
    h.run_steps(3);
    assert!(
        h.state().session().history.records().len() > before,
        "frames keep running and take the loop's records"
    );

    // Plug it back in: the link comes back by itself, disarmed.
    h.get_by_label("Plug emulated rig in").click();
    assert!(
        frames_until(&mut h, 5.0, |h| h.query_by_label("reconnections").is_some()),
        "the reconnection is shown"
    );
    assert!(frames_until(&mut h, 3.0, state_disarmed), "back disarmed");
    assert!(h.query_by_label("ARMED").is_none());

    // And back to the simulation, which runs again.
    h.get_by_label("Disconnect").click();
    h.run_steps(2);
    assert!(h.state().session().hardware.is_none());
    h.get_by_label("Simulation").click();
    h.run_steps(2);
    // The GUI said "running" all along: the simulation runs again without pressing Run.
    assert!(!h.state().paused());
    advance(&mut h, 0.1);
    let t0 = sim_time(&h);
    advance(&mut h, 0.5);
    assert!(
        sim_time(&h) > t0 + 0.45,
        "the simulation runs: {t0} → {}",
        sim_time(&h)
    );
}

/// Set the Record tab's folder to `dir`.
fn set_record_folder(h: &mut Harness<'static, DtrasApp>, dir: &Path) {
    h.get_by_label("Recording").click();
    h.run_steps(2);
    h.get_by_label("recording folder").click();
    h.run_steps(1);
    // Replace the generated default with the typed path.
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::A);
    h.run_steps(1);
    h.get_by_label("recording folder")
        .type_text(&dir.display().to_string());
    h.run_steps(2);
}

#[test]
fn recording_in_the_app_writes_every_row_and_the_gain_change_with_its_sim_time() {
    let dir = tempfile::tempdir().expect("tempdir");
    let sd = dir.path().join("session");
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.3);
    set_record_folder(&mut h, &sd);
    assert_eq!(h.state().session().record_dir, sd.display().to_string());
    h.get_by_label("Record").click();
    h.run_steps(2);
    assert!(h.state().session().is_recording());
    assert!(h.query_by_label("Stop").is_some());
    advance(&mut h, 0.4);
    h.get_by_label("Controller").click();
    h.run_steps(2);
    let t_change = sim_time(&h);
    type_into(&mut h, "cfsf.pitch_down.k_p_per_s", "5.5");
    advance(&mut h, 0.4);
    h.get_by_label("Stop").click();
    h.run_steps(2);
    let report = h
        .state_mut()
        .session_mut()
        .finish_recording(std::time::Duration::from_secs(10))
        .expect("the recording finished");
    assert_eq!(report.error, None);
    assert!(!h.state().session().is_recording());

    // Every row of the run, from t = 0, one control period apart: no gaps.
    let s = dtras::record::Session::open(&sd).expect("the folder is a session");
    let data = s.read_data().expect("telemetry reads");
    let dt = 1.0 / s.scenario.file.rates.control_hz;
    assert_eq!(data.records.len() as u64, report.rows);
    assert!(report.rows >= 220, "{} rows", report.rows);
    for (k, r) in data.records.iter().enumerate() {
        assert!(
            (r.t_s - k as f64 * dt).abs() < 1e-9,
            "row {k} at t = {}",
            r.t_s
        );
    }
    let records = h.state().session().handle.run_records().expect("run");
    assert!(records.len() >= data.records.len());
    // The gain change, at the sim time it took effect, with old and new value.
    let e = s
        .events
        .iter()
        .find(|e| e.kind == "set_controller")
        .expect("the gain change is an event");
    assert_eq!(e.t_s, t_change);
    assert_eq!(data.records[e.row as usize].t_s, t_change);
    assert_eq!(
        e.detail["changes"],
        serde_json::json!([{"field": "controller.cfsf.pitch_down.k_p_per_s", "old": 4.0, "new": 5.5}])
    );
    assert!(s.events.iter().any(|e| e.kind == "recording_stopped"));
    // Recording again into the same folder is refused with the reason.
    let err = h
        .state_mut()
        .session_mut()
        .start_recording(&sd)
        .unwrap_err();
    assert!(err.contains("already holds a recording"), "{err}");
}

/// The rerun toggle: the recording also writes `session.rrd`, which rerun's decoder reads
/// back with one row per telemetry row and every event.
#[cfg(feature = "rerun")]
#[test]
fn the_rerun_toggle_logs_the_recording_to_an_rrd_in_the_session_folder() {
    let dir = tempfile::tempdir().expect("tempdir");
    let sd = dir.path().join("session");
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.2);
    set_record_folder(&mut h, &sd);
    h.get_by_label("also log to rerun").click();
    h.run_steps(2);
    assert_eq!(
        h.state().session().rerun,
        dtras::app::session::RerunChoice::SessionFile
    );
    h.get_by_label("Record").click();
    h.run_steps(2);
    advance(&mut h, 0.3);
    h.get_by_label("Controller").click();
    h.run_steps(2);
    type_into(&mut h, "cfsf.pitch_down.k_p_per_s", "5.5");
    advance(&mut h, 0.3);
    let report = h
        .state_mut()
        .session_mut()
        .finish_recording(std::time::Duration::from_secs(20))
        .expect("the recording finished");
    assert_eq!(report.error, None);
    assert_eq!(report.rerun_error, None);
    let s = dtras::record::Session::open(&sd).expect("the folder is a session");
    let c = common::rrd::read_rrd(&sd.join(dtras::rerun_log::SESSION_RRD_FILE));
    assert_eq!(
        c.rows.get("/telemetry/pitch/theta_deg").copied(),
        Some(report.rows as usize)
    );
    assert_eq!(
        c.rows.get("/rig/yaw/pitch").copied(),
        Some(report.rows as usize)
    );
    assert_eq!(c.rows.get("/events").copied(), Some(s.events.len()));
    assert!(s.events.iter().any(|e| e.kind == "set_controller"));
}

/// A session recorded by the simulation (`Recorder`, as `dtras sim --record` writes it).
fn fixture_session(dir: &Path) -> PathBuf {
    let sd = dir.join("fixture");
    let mut sc = dtras::app::default_scenario().expect("default scenario");
    sc.file.duration_s = 3.0;
    let mut rec = dtras::record::Recorder::create(&sd, &sc).expect("recorder");
    let mut sim = dtras::sim::Simulation::new(&sc).expect("sim");
    sim.run(|r| rec.record(r).expect("row"));
    rec.finish().expect("finish");
    sd
}

#[test]
fn a_recorded_session_replays_in_the_app_with_a_cursor_and_a_re_estimated_overlay() {
    let dir = tempfile::tempdir().expect("tempdir");
    let sd = fixture_session(dir.path());
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Recording").click();
    h.run_steps(2);
    h.get_by_label("session folder").click();
    h.run_steps(1);
    h.get_by_label("session folder")
        .type_text(&sd.display().to_string());
    h.run_steps(1);
    h.get_by_label("Open session").click();
    h.run_steps(1);
    let wait = |h: &mut Harness<'static, DtrasApp>| {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(20);
        while h.state().session().replay_busy() {
            assert!(std::time::Instant::now() < until, "replay job finishes");
            std::thread::sleep(std::time::Duration::from_millis(5));
            h.run_steps(1);
        }
        h.run_steps(2);
    };
    wait(&mut h);
    {
        let s = h.state().session();
        let rp = s
            .replay
            .as_ref()
            .unwrap_or_else(|| panic!("not open: {:?}", s.status));
        assert_eq!(rp.history.records().len(), 601);
    }
    assert!(h.query_by_label_contains("REPLAY").is_some());

    // Scrub: the 3D view's record follows the cursor.
    type_into(&mut h, "replay_time_s", "1.5");
    {
        let s = h.state().session();
        assert_eq!(s.replay.as_ref().map(|r| r.cursor_s), Some(1.5));
        let shown = s.display_record().expect("a record at the cursor");
        assert!(
            (shown.t_s - 1.5).abs() < 1e-9,
            "3D view at t = {}",
            shown.t_s
        );
    }

    // Re-estimate with another estimator chosen in the UI.
    h.get_by_label("replay estimator").click();
    h.run_steps(2);
    h.get_by_label("kf").click();
    h.run_steps(2);
    h.get_by_label("Re-estimate").click();
    h.run_steps(1);
    wait(&mut h);
    assert!(
        h.query_by_label("θ replay (kf)").is_some(),
        "the overlay is in the pitch plot's legend"
    );
    let s = h.state().session();
    let rp = s.replay.as_ref().expect("replay");
    assert_eq!(rp.overlays.len(), 1);
    let o = &rp.overlays[0];
    assert_eq!(o.kind, dtras::estimation::EstimatorKind::Kf);
    // The overlay is exactly the core replay of the recording.
    let core = dtras::record::Session::open(&sd).expect("opens");
    let data = core.read_data().expect("reads");
    let want = core
        .reestimate(&data.log, dtras::estimation::EstimatorKind::Kf)
        .expect("core replay");
    assert_eq!(o.output, want);
    let theta = o
        .lines
        .iter()
        .find(|l| l.name == "θ replay (kf)")
        .expect("θ line");
    assert_eq!(theta.t, want.t_s);
    for (v, e) in theta.v.iter().zip(&want.estimates) {
        assert_eq!(*v, e.state.theta_rad.to_degrees() as f32);
    }
}

#[test]
fn opening_a_folder_that_is_not_a_session_shows_why() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Recording").click();
    h.run_steps(2);
    h.state_mut().session_mut().open_replay(dir.path());
    let until = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while h.state().session().replay_busy() {
        assert!(std::time::Instant::now() < until);
        std::thread::sleep(std::time::Duration::from_millis(5));
        h.run_steps(1);
    }
    h.run_steps(2);
    assert!(h.state().session().replay.is_none());
    assert!(h
        .query_by_label_contains("is not a recorded session: it has no scenario.toml")
        .is_some());
}

#[cfg(all(unix, feature = "hardware"))]
#[test]
fn recording_with_the_emulated_rig_connected_goes_through_the_hardware_loop() {
    use dtras::app::hardware_link::EMULATED_PORT;
    use std::time::Duration;
    let dir = tempfile::tempdir().expect("tempdir");
    let sd = dir.path().join("rig");
    let scenario = dtras::app::default_scenario().expect("default scenario");
    let mut s = dtras::app::session::Session::start(scenario, Clock::Manual, false)
        .expect("session starts");
    s.connect_hardware(EMULATED_PORT, 500_000)
        .expect("the emulated rig connects");
    std::thread::sleep(Duration::from_millis(300));
    s.start_recording(&sd).expect("recording starts");
    std::thread::sleep(Duration::from_millis(400));
    s.hardware.as_ref().expect("connected").emergency_stop();
    std::thread::sleep(Duration::from_millis(100));
    let report = s
        .finish_recording(Duration::from_secs(10))
        .expect("the recording finished");
    assert_eq!(report.error, None);
    assert!(report.rows > 50, "{} rows from the rig", report.rows);
    s.disconnect_hardware();

    let rec = dtras::record::Session::open(&sd).expect("a session");
    assert_eq!(rec.meta.source, dtras::record::Source::Hardware);
    assert!(!rec.meta.from_run_start, "started on a running loop");
    let kinds: Vec<&str> = rec.events.iter().map(|e| e.kind.as_str()).collect();
    for k in [
        "recording_started",
        "emergency_stop",
        "supervisor",
        "recording_stopped",
    ] {
        assert!(kinds.contains(&k), "{k} in {kinds:?}");
    }
    let data = rec.read_data().expect("telemetry reads");
    assert_eq!(data.records.len() as u64, report.rows);
}

/// Issue 12: a live run goes on past the scenario's duration and the status bar says so
/// (and not before); the GUI's history stays within its bound.
#[test]
fn the_status_bar_says_when_the_live_run_is_past_the_scenarios_end() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 9.0);
    assert!(h
        .query_by_label_contains("past the scenario's end")
        .is_none());
    advance(&mut h, 2.0);
    assert!(
        sim_time(&h) > 10.5,
        "the live run goes on: t = {}",
        sim_time(&h)
    );
    assert!(h
        .query_by_label_contains("past the scenario's end (10 s): running on")
        .is_some());
    let s = h.state().session();
    assert!(
        s.history.records().len()
            <= dtras::app::history::FULL_CAP + dtras::app::history::FULL_SLACK
    );
}

/// Issue 15 item 4: the Source panel takes the IMU from an (emulated) UM7 on its own port,
/// shows its samples, and "Zero gyros" removes the emulated UM7's gyro bias, with the UM7's
/// answer shown.
#[cfg(all(unix, feature = "hardware"))]
#[test]
fn the_source_panel_takes_the_imu_from_a_um7_on_its_own_port_and_zeroes_its_gyros() {
    use dtras::app::hardware_link::{EMULATED_UM7_GYRO_BIAS_DPS, EMULATED_UM7_PORT};
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Source").click();
    h.run_steps(2);
    h.get_by_label("Hardware").click();
    h.run_steps(2);
    h.get_by_label("UM7 on port").click();
    h.run_steps(2);
    h.get_by_label("UM7 port").click();
    h.run_steps(2);
    h.get_by_label(EMULATED_UM7_PORT).click();
    h.run_steps(2);
    assert_eq!(
        h.state().session().imu_source.choice(),
        dtras::hardware::ImuSourceChoice::Um7Port {
            path: EMULATED_UM7_PORT.into(),
            baud_bd: 115_200
        },
        "the panel wrote the choice through the session"
    );
    h.get_by_label("Connect").click();
    h.run_steps(2);
    assert!(h.state().session().hardware.is_some(), "connected");
    assert!(
        frames_until(&mut h, 5.0, shows("UM7 on /dev/")),
        "the IMU row names the UM7's port"
    );
    assert!(
        frames_until(&mut h, 5.0, |h| h
            .state()
            .session()
            .history
            .records()
            .iter()
            .filter(|r| r.imu_fresh)
            .count()
            > 20),
        "UM7 samples reach the loop"
    );
    let biased = |h: &Harness<'static, DtrasApp>| {
        h.state()
            .session()
            .history
            .records()
            .iter()
            .rev()
            .find(|r| r.imu_fresh)
            .map(|r| r.imu.gyro_dps)
    };
    let g = biased(&h).expect("a sample");
    for (a, b) in g.iter().zip(EMULATED_UM7_GYRO_BIAS_DPS) {
        assert!((a - b).abs() < 1e-5, "{g:?}: the emulated UM7's bias");
    }
    h.get_by_label("Zero gyros").click();
    assert!(
        frames_until(&mut h, 5.0, shows("UM7 zero gyros: done in")),
        "the UM7's answer is shown"
    );
    std::thread::sleep(std::time::Duration::from_millis(200));
    h.run_steps(2);
    let g = biased(&h).expect("a sample");
    assert!(g.iter().all(|v| v.abs() < 1e-5), "{g:?} after zeroing");
    h.get_by_label("Disconnect").click();
    h.run_steps(2);
    assert!(h.state().session().hardware.is_none());
}

/// Issue 16: Esc is the emergency stop whatever has keyboard focus — here a gain field the
/// user is typing into.
#[test]
fn escape_stops_the_run_while_a_text_field_has_focus() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.3);
    assert!(h.state().session().handle.shared().armed());
    h.get_by_label("cfsf.pitch_down.k_p_per_s").click();
    h.run_steps(2);
    h.event(egui::Event::Text("7".to_owned()));
    h.run_steps(1);
    assert!(
        h.ctx.egui_wants_keyboard_input(),
        "the gain field has keyboard focus"
    );
    h.key_press(egui::Key::Escape);
    h.run_steps(2);
    advance(&mut h, 0.2);
    let s = h.state().session();
    assert!(!s.handle.shared().armed(), "the E-stop disarmed the run");
    let records = s.handle.run_records().expect("run");
    let last = records.last().expect("records");
    assert_eq!(last.duties, dtras::propulsion::MotorDuties::zero());
    assert!(
        h.query_by_label("DISARMED").is_some(),
        "the status bar says so"
    );
    // Space and R still type into the field instead (only Esc is taken from a focused field).
    assert!(!h.state().paused());
}

/// Issue 16: the side bar keeps its width whatever the tab shows (wide content scrolls).
#[test]
fn the_side_bar_keeps_its_width_on_every_tab() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.2);
    let w0 = h.state().regions().side.width();
    assert!(
        (w0 - dtras::app::SIDE_WIDTH_DEFAULT).abs() < 1.0,
        "default width: {w0}"
    );
    for tab in [
        "Source",
        "Estimator",
        "Consistency",
        "Trajectory",
        "Disturbances",
        "Parameters",
        "Metrics",
        "Steps",
        "Tune",
        "Monte-Carlo",
        "Fuzzy",
        "Recording",
        "Identify",
        "Frequency",
        "Controller",
    ] {
        h.get_by_label(tab).click();
        h.run_steps(3);
        let w = h.state().regions().side.width();
        assert_eq!(w, w0, "the {tab} tab changed the side bar's width");
    }
}

/// Issue 16: the Help overlay (F1, ?, the top-bar button) lists every shortcut; ? typed into a
/// field stays in the field; the theme toggle switches egui's theme and is remembered.
#[test]
fn help_lists_the_shortcuts_and_the_theme_toggle_is_remembered() {
    let mut h = Harness::builder()
        .with_size([1600.0, 1000.0])
        .build_eframe(|cc| {
            DtrasApp::new(
                cc,
                AppOptions {
                    scenario: None,
                    clock: Clock::Manual,
                    start_paused: false,
                    persist: true,
                },
            )
            .expect("the app starts")
        });
    h.run_steps(2);
    assert!(h.query_by_label("Keyboard shortcuts").is_none());
    h.key_press(egui::Key::F1);
    // An anchored window is measured on its first frame and placed on the next ones.
    h.run_steps(4);
    assert!(h.state().help_open());
    assert!(h.query_by_label("Keyboard shortcuts").is_some());
    for (key, what) in dtras::app::SHORTCUTS {
        assert!(h.query_by_label(key).is_some(), "{key} listed");
        assert!(h.query_by_label(what).is_some(), "{what} listed");
    }
    h.get_by_label("Close").click();
    h.run_steps(2);
    assert!(!h.state().help_open());
    h.key_press(egui::Key::Questionmark);
    h.run_steps(2);
    assert!(h.state().help_open(), "? opens it");
    h.get_by_label("Help").click();
    h.run_steps(2);
    assert!(!h.state().help_open(), "the top-bar button closes it");
    // "?" typed into a field is text, not the help.
    h.get_by_label("cfsf.pitch_down.k_p_per_s").click();
    h.run_steps(2);
    h.key_press(egui::Key::Questionmark);
    h.run_steps(2);
    assert!(!h.state().help_open());
    h.key_press(egui::Key::Enter);
    h.run_steps(1);

    assert!(h.state().dark());
    assert_eq!(h.ctx.theme(), egui::Theme::Dark);
    h.get_by_label("Light").click();
    h.run_steps(2);
    assert!(!h.state().dark());
    assert_eq!(h.ctx.theme(), egui::Theme::Light);
    assert!(
        h.query_by_label("Dark").is_some(),
        "the toggle now offers dark"
    );
    let mut store = MemoryStorage::default();
    eframe::App::save(h.state_mut(), &mut store);
    let saved = store.0.get(eframe::APP_KEY).expect("the layout is saved");
    // eframe writes RON: `(tab:"Controller",…,side_width:540.0,dark:false)`.
    let flat: String = saved.chars().filter(|c| !c.is_whitespace()).collect();
    assert!(flat.contains("dark:false"), "{saved}");
    assert!(
        flat.contains(&format!("side_width:{:.1}", dtras::app::SIDE_WIDTH_DEFAULT)),
        "{saved}"
    );
}

/// An in-memory `eframe::Storage`.
#[derive(Default)]
struct MemoryStorage(std::collections::HashMap<String, String>);

impl eframe::Storage for MemoryStorage {
    fn get_string(&self, key: &str) -> Option<String> {
        self.0.get(key).cloned()
    }
    fn set_string(&mut self, key: &str, value: String) {
        self.0.insert(key.to_owned(), value);
    }
    fn remove_string(&mut self, key: &str) {
        self.0.remove(key);
    }
    fn flush(&mut self) {}
}

/// Source tab → Hardware → Connect (the emulated rig, the default port).
#[cfg(feature = "hardware")]
fn connect_emulated_rig(h: &mut Harness<'static, DtrasApp>) {
    h.get_by_label("Source").click();
    h.run_steps(2);
    h.get_by_label("Hardware").click();
    h.run_steps(2);
    h.get_by_label("Connect").click();
    h.run_steps(2);
}

/// With the Source tab open on a still rig: acknowledge the risk, Arm, and wait (5 s at most)
/// for the status bar to show the rig armed.
#[cfg(feature = "hardware")]
fn arm_the_rig_in_the_source_tab(h: &mut Harness<'static, DtrasApp>) {
    h.get_by_label(dtras::hardware::supervisor::ARM_RISK_STATEMENT)
        .click();
    h.run_steps(2);
    h.get_by_label("Arm").click();
    assert!(
        frames_until(h, 5.0, |h| h.query_by_label("rig ARMED").is_some()),
        "the status bar shows the rig armed: {:?}",
        h.state().source_status()
    );
}

/// Issue 16: connected to the emulated rig, the status bar follows the rig — its time, its
/// link, and its arm state: disarmed, ARMED, then after Esc the E-stop fault (not "armed",
/// which is what the simulation behind it would say). The plots name the encoder lines.
#[cfg(feature = "hardware")]
#[test]
fn the_status_bar_follows_the_emulated_rig_through_arm_and_emergency_stop() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 0.2);
    connect_emulated_rig(&mut h);
    assert!(h.state().session().hardware.is_some(), "connected");
    assert!(
        frames_until(&mut h, 5.0, |h| h.query_by_label("rig disarmed").is_some()),
        "the status bar shows the rig disarmed"
    );
    assert!(
        h.query_by_label("armed").is_none(),
        "not the simulation's arm state"
    );
    assert!(frames_until(&mut h, 3.0, shows("rig link ")));
    // The time is the rig loop's (the simulation is paused at 0.2 s).
    assert!(frames_until(&mut h, 3.0, |h| h.state().source_status().t_s > 0.5));
    let st = h.state().source_status();
    let newest = h.state().session().history.records().last().map(|r| r.t_s);
    assert_eq!(Some(st.t_s), newest);
    assert!(h.query_by_label(&format!("t = {:.2} s", st.t_s)).is_some());
    // The default scenario starts level; the beam falls to its rest angle (−11.21°) and the
    // loop arms only a still beam (encoder rates under 0.05 rad/s): wait for that.
    let still = |h: &Harness<'static, DtrasApp>| {
        let recs = h.state().session().history.records();
        recs.len() > 200
            && recs[recs.len() - 200..].iter().all(|r| {
                r.truth.theta_rate_rad_s.abs() < 0.04 && r.truth.psi_rate_rad_s.abs() < 0.04
            })
    };
    assert!(frames_until(&mut h, 20.0, still), "the beam comes to rest");
    // No "Arm" in the top bar while the rig is connected: the Source tab's, with the risk.
    arm_the_rig_in_the_source_tab(&mut h);
    h.key_press(egui::Key::Escape);
    assert!(
        frames_until(&mut h, 3.0, |h| h
            .query_by_label("rig FAULT: emergency stop")
            .is_some()),
        "the status bar shows the E-stop fault"
    );
    h.run_steps(2);
    assert!(h.query_by_label("rig ARMED").is_none());
    assert!(h.query_by_label("armed").is_none());
    // The rig's "true" lines are its encoders (no true acceleration on the rig).
    for name in ["θ encoder", "θ̇ encoder (filtered)", "ψ̇ encoder (filtered)"] {
        assert!(h.query_by_label(name).is_some(), "{name} in a legend");
    }
    for name in ["θ true", "dθ/dt true", "d²θ/dt² true"] {
        assert!(h.query_by_label(name).is_none(), "{name} on the rig");
    }
    h.get_by_label("Disconnect").click();
    h.run_steps(2);
    advance(&mut h, 0.2);
    assert!(h.query_by_label("armed").is_some() || h.query_by_label("DISARMED").is_some());
    assert!(
        h.query_by_label("θ true").is_some(),
        "back to the simulation's names"
    );
}

/// The real open dialog: it lists the folder's scenarios only, opens the one clicked, and the
/// scenario joins the recent files. With a live edit, opening asks first: Cancel keeps the
/// edit and the run, Save writes it back to the file, Discard opens without it.
#[test]
fn the_open_dialog_opens_a_scenario_and_unsaved_edits_are_asked_about_first() {
    let dir = tempfile::tempdir().expect("tempdir");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/default.toml");
    let text = std::fs::read_to_string(&src)
        .expect("default scenario")
        .replace(
            "../params/default.toml",
            &default_params_path().display().to_string(),
        );
    let mine = dir.path().join("mine.toml");
    std::fs::write(&mine, text).expect("write");
    std::fs::write(dir.path().join("notes.csv"), "t_s,value_deg\n").expect("write");

    let mut h = harness(None);
    h.run_steps(2);
    h.state_mut()
        .session_mut()
        .recent
        .push(FileKind::Scenario, &mine);
    assert!(!h.state().session().unsaved_changes());
    h.get_by_label("File").click();
    h.run_steps(2);
    h.get_by_label("Open scenario…").click();
    h.run_steps(3);
    assert!(
        h.query_by_label("🗋 mine.toml").is_some(),
        "the scenario is listed"
    );
    assert!(h.query_by_label("🗋 notes.csv").is_none(), "a CSV is not");
    h.get_by_label("🗋 mine.toml").click();
    h.run_steps(2);
    h.get_by_label("Open").click();
    h.run_steps(3);
    assert!(!h.state().file_dialog_open());
    assert_eq!(
        h.state().session().scenario.path.as_deref(),
        Some(mine.as_path())
    );
    assert_eq!(h.state().session().recent.of(FileKind::Scenario)[0], mine);

    // A live edit: opening again asks; Cancel keeps it.
    type_into(&mut h, "cfsf.yaw.k_v_per_s", "17");
    assert!(h.state().session().unsaved_changes());
    assert_eq!(
        h.state().session().unsaved_sections(),
        vec!["controller".to_string()]
    );
    h.get_by_label("File").click();
    h.run_steps(2);
    h.get_by_label("Open scenario…").click();
    h.run_steps(3);
    assert_eq!(
        h.state().pending_discard(),
        Some(&PendingDiscard::PickScenario)
    );
    assert!(h.query_by_label("Unsaved changes").is_some());
    assert!(
        h.query_by_label_contains("(controller)").is_some(),
        "it says what differs"
    );
    assert!(!h.state().file_dialog_open(), "no dialog before the answer");
    h.get_by_label("Cancel").click();
    h.run_steps(3);
    assert_eq!(h.state().pending_discard(), None);
    assert!(!h.state().file_dialog_open());
    assert_eq!(
        h.state()
            .session()
            .scenario
            .file
            .controller
            .cfsf
            .yaw
            .k_v_per_s,
        17.0
    );

    // Save writes the edit into the scenario's file, then the dialog opens.
    h.state_mut().ask_discard_then(PendingDiscard::PickScenario);
    h.run_steps(2);
    h.get_by_label("Save").click();
    h.run_steps(3);
    let back = dtras::scenario::Scenario::load(&mine).expect("saved file loads");
    assert_eq!(back.file.controller.cfsf.yaw.k_v_per_s, 17.0);
    assert!(!h.state().session().unsaved_changes());
    assert!(h.state().file_dialog_open(), "then the open dialog");
    h.get_by_label("Cancel").click();
    h.run_steps(2);

    // Discard: the recent scenario opens without the (new) edit.
    type_into(&mut h, "cfsf.yaw.k_v_per_s", "23");
    std::fs::write(
        &mine,
        std::fs::read_to_string(&mine)
            .unwrap()
            .replace("k_v_per_s = 17.0", "k_v_per_s = 19.0"),
    )
    .expect("rewrite");
    h.state_mut()
        .ask_discard_then(PendingDiscard::Open(mine.clone()));
    h.run_steps(2);
    h.get_by_label("Discard changes").click();
    h.run_steps(3);
    assert_eq!(
        h.state()
            .session()
            .scenario
            .file
            .controller
            .cfsf
            .yaw
            .k_v_per_s,
        19.0
    );
    assert!(!h.state().session().unsaved_changes());
}

/// Closing the window with unsaved edits is held back with the question; "Discard changes"
/// then closes it. Without edits it closes at once.
#[test]
fn closing_the_window_with_unsaved_edits_asks_first() {
    let mut h = harness(None);
    h.run_steps(2);
    type_into(&mut h, "cfsf.yaw.k_v_per_s", "17");
    // The window's close button, as the platform reports it.
    h.input_mut()
        .viewports
        .entry(egui::ViewportId::ROOT)
        .or_default()
        .events
        .push(egui::ViewportEvent::Close);
    h.run_steps(2);
    assert_eq!(h.state().pending_discard(), Some(&PendingDiscard::Quit));
    assert!(!h.state().closing());
    assert!(h
        .query_by_label_contains("Closing the window discards")
        .is_some());
    h.get_by_label("Discard changes").click();
    h.run_steps(2);
    assert_eq!(h.state().pending_discard(), None);
    assert!(h.state().closing(), "the window is told to close");

    let mut h = harness(None);
    h.run_steps(2);
    h.state_mut().ask_discard_then(PendingDiscard::Quit);
    assert_eq!(
        h.state().pending_discard(),
        None,
        "nothing unsaved: no question"
    );
    assert!(h.state().closing());
}

/// The parameter dialogs: Save file… writes the panel's fields as a parameter file; an
/// edited value, Open file… brings the file's values back into the fields; the menu's
/// "Open parameter file…" runs with a file at once.
#[test]
fn parameter_files_save_and_open_through_their_dialogs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Parameters").click();
    h.run_steps(2);
    let target = dir.path().join("mine.params.toml");
    h.state_mut()
        .session_mut()
        .recent
        .push(FileKind::Params, &target);
    h.get_by_label("Save file…").click();
    h.run_steps(3);
    assert!(h.state().session().recent.of(FileKind::Params).len() == 1);
    h.get_by_label("Save").click();
    h.run_steps(3);
    let saved = dtras::model::ParamSet::load(&target).expect("the saved file loads");
    assert_eq!(saved, h.state().session().scenario.params);

    // Another file with one value changed, opened from the menu: the run uses it.
    let mut changed = saved.clone();
    let name = changed.scalars()[0].0;
    let v = changed.scalar_mut(name).expect("scalar").value * 1.01;
    changed.scalar_mut(name).expect("scalar").value = v;
    let other = dir.path().join("other.toml");
    std::fs::write(&other, changed.to_toml_string()).expect("write");
    pick_in_dialog(&mut h, "Open parameter file…", "other.toml", "Open");
    let now = h
        .state()
        .session()
        .scenario
        .params
        .scalars()
        .into_iter()
        .find(|(n, _)| *n == name)
        .map(|(_, p)| p.value);
    assert_eq!(now, Some(v), "the run uses the opened file's {name}");
    assert!(
        h.state().session().unsaved_changes(),
        "parameters differ from the scenario's"
    );
    assert!(h
        .state()
        .session()
        .unsaved_sections()
        .contains(&"parameters".to_string()));
}

/// Cursors: A and B at two times give Δt in the controls row and, beside each legend entry,
/// the line's change between them — the 20° pitch reference step of the default scenario.
/// A click on a plot places cursor A at the time under the pointer.
#[test]
fn two_cursors_read_delta_t_and_each_lines_delta_y() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 4.0);
    h.state_mut().set_paused(true);
    h.run_steps(2);
    {
        let c = &mut h.state_mut().plots_mut().cursors;
        c.set(dtras::app::panels::plots::cursors::Which::A, 0.5);
        c.set(dtras::app::panels::plots::cursors::Which::B, 3.0);
    }
    h.run_steps(2);
    assert!(h
        .query_by_label("A 0.500 s · B 3.000 s · Δt 2.500 s (0.400 Hz)")
        .is_some());
    // θ_r steps 0 → 20° at 1 s, ψ_r 0 → 30°.
    assert!(
        h.query_by_label("Δ+20.00").is_some(),
        "the pitch reference's Δy"
    );
    assert!(
        h.query_by_label("Δ+30.00").is_some(),
        "the yaw reference's Δy"
    );
    h.get_by_label("clear cursors").click();
    h.run_steps(2);
    assert!(!h.state_mut().plots_mut().cursors.any());

    // A click in the middle of the pitch plot.
    let r = h.state().regions().plots;
    let (t0, t1) = h
        .state_mut()
        .plots_mut()
        .shown_range()
        .expect("a shown range");
    let at = egui::pos2(r.left() + r.width() * 0.27, r.top() + r.height() * 0.2);
    h.hover_at(at);
    h.run_steps(1);
    h.drag_at(at);
    h.run_steps(1);
    h.drop_at(at);
    h.run_steps(2);
    let a = h
        .state_mut()
        .plots_mut()
        .cursors
        .a_s
        .expect("cursor A placed by the click");
    assert!(a > t0 && a < t1, "A = {a} inside the shown {t0}..{t1}");
    assert_eq!(h.state_mut().plots_mut().cursors.b_s, None);
}

/// Export of the view: the CSV holds the visible range of the visible lines with units (a
/// hidden line is left out), through the real save dialog; the image export writes a PNG
/// of the plots and an SVG with one panel per plot.
#[test]
fn the_visible_range_exports_as_csv_png_and_svg() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 6.0);
    h.state_mut().set_paused(true);
    h.run_steps(2);
    h.get_by_label("dθ/dt estimate").click();
    h.run_steps(2);
    let (t0, t1) = h.state_mut().plots_mut().shown_range().expect("shown");
    let csv_path = dir.path().join("view.csv");
    h.state_mut()
        .session_mut()
        .recent
        .push(FileKind::ExportCsv, &csv_path);
    h.get_by_label("CSV…").click();
    h.run_steps(3);
    h.get_by_label("Save").click();
    h.run_steps(3);
    let text = std::fs::read_to_string(&csv_path).expect("the view CSV was written");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(header[0], "t [s]");
    assert!(header.contains(&"θ true [°]"));
    assert!(header.contains(&"dθ/dt true [°/s]"));
    assert!(
        !header.contains(&"dθ/dt estimate [°/s]"),
        "the hidden line is not exported"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert!(rows.len() > 100);
    assert!(rows
        .iter()
        .all(|r| r.len() == header.len() && r[0] >= t0 && r[0] <= t1));
    // The run began at 0 and has reached 6 s: the view (0 to 20 s) holds all of it.
    assert!(rows.first().unwrap()[0] < 0.05, "{t0}..{t1}");
    assert!(rows.last().unwrap()[0] > 5.9, "{t0}..{t1}");

    let png = dir.path().join("view.png");
    let msg = h
        .state_mut()
        .plots_mut()
        .export_view(false, &png, false, false)
        .expect("png");
    assert!(msg.contains("6 panels"), "{msg}");
    let img = image::open(&png).expect("a PNG").to_rgb8();
    assert!(img.width() > 900 && img.height() > 900);
    let svg = dir.path().join("view.svg");
    h.state_mut()
        .plots_mut()
        .export_view(false, &svg, false, false)
        .expect("svg");
    let text = std::fs::read_to_string(&svg).expect("svg");
    let doc = roxmltree::Document::parse(&text).expect("the SVG parses");
    let texts: Vec<&str> = doc.descendants().filter_map(|n| n.text()).collect();
    assert!(texts.iter().any(|t| t.contains("pitch θ [°]")));
    assert!(!texts.iter().any(|t| t.contains("dθ/dt estimate")));
}

/// After the step transient the following y range fits what is visible (not the whole run),
/// contains the reference, and is never narrower than the plot's smallest span.
#[test]
fn the_y_range_stays_readable_after_the_transient() {
    let mut h = harness(None);
    h.run_steps(2);
    h.state_mut().plots_mut().settings.window_s = 5.0;
    advance(&mut h, 9.5);
    h.run_steps(3);
    let (lo, hi) = h
        .state_mut()
        .plots_mut()
        .y_range("plot_pitch")
        .expect("pitch range");
    assert!(
        lo < 20.0 && hi > 20.0,
        "the reference (20°) is inside {lo}..{hi}"
    );
    assert!(
        hi - lo >= 4.0 - 1e-9,
        "at least the smallest span: {lo}..{hi}"
    );
    assert!(
        lo > 10.0,
        "the step's start (0°) has scrolled out: {lo}..{hi}"
    );
    let (lo, hi) = h
        .state_mut()
        .plots_mut()
        .y_range("plot_errors")
        .expect("errors range");
    assert!(
        hi - lo < 8.0,
        "settled errors are not stretched by the transient: {lo}..{hi}"
    );
}

/// The step-tuning loop: a square-wave reference steps by itself; each completed step is
/// captured (on another tab too) with its metrics and the gains in force; a gain changed
/// between steps shows in the next step's label; "Step now" steps the reference from where
/// it is.
#[test]
fn the_steps_tab_captures_each_step_with_its_gains_and_step_now_steps() {
    let mut h = harness(None);
    h.run_steps(2);
    let square = Trajectory::Square {
        amplitude_deg: 10.0,
        period_s: 4.0,
        offset_deg: 10.0,
        start_s: 0.5,
    };
    h.state_mut()
        .session_mut()
        .apply_trajectory(dtras::trajectory::Axis::Pitch, square)
        .expect("square wave");
    h.run_steps(2);
    // Edges at 0.5, 2.5, 4.5 s; measured up to the next edge. The Controller tab is open.
    for _ in 0..30 {
        advance(&mut h, 0.1);
    }
    type_into(&mut h, "cfsf.pitch_down.k_p_per_s", "5.5");
    for _ in 0..30 {
        advance(&mut h, 0.1);
    }
    h.get_by_label("Steps").click();
    h.run_steps(2);
    let panel_steps = |h: &Harness<'static, DtrasApp>| h.state().steps_captured();
    let steps = panel_steps(&h);
    let pitch: Vec<_> = steps.iter().filter(|s| s.0 == "pitch").collect();
    assert!(pitch.len() >= 2, "captured: {steps:?}");
    assert!((pitch[0].1 - 0.5).abs() < 1e-9 && (pitch[1].1 - 2.5).abs() < 1e-9);
    assert!(pitch[0].2.contains("pitch_down.k_p 4 "), "{}", pitch[0].2);
    assert!(
        pitch[1].2.contains("pitch_down.k_p 4 "),
        "gains at 2.5 s: {}",
        pitch[1].2
    );
    if let Some(third) = pitch.get(2) {
        assert!(
            third.2.contains("pitch_down.k_p 5.5"),
            "after the change: {}",
            third.2
        );
    }
    assert!(
        h.query_by_label_contains("t = 0.5 s · cfsf:").is_some(),
        "overlay legend"
    );

    // Step now: +10° from the reference where it is.
    let before = sim_time(&h);
    h.get_by_label("Step now +").click();
    h.run_steps(2);
    let tr = h.state().session().scenario.file.trajectory.pitch.clone();
    match tr {
        Trajectory::Step {
            initial_deg,
            final_deg,
            at_s,
        } => {
            assert!((final_deg - initial_deg - 10.0).abs() < 1e-9);
            assert!(
                at_s > before && at_s < before + 0.2,
                "at {at_s}, now {before}"
            );
        }
        other => panic!("expected a step, got {other:?}"),
    }
    for _ in 0..50 {
        advance(&mut h, 0.1);
    }
    let steps = panel_steps(&h);
    let last = steps
        .iter()
        .rfind(|s| s.0 == "pitch")
        .expect("a pitch step");
    assert!(
        last.1 > before,
        "the step made here was captured: {steps:?}"
    );
    assert!((last.3 - 10.0).abs() < 1e-6, "Δr = {}", last.3);
}

/// The Tune tab: a small search runs on a worker thread while the GUI keeps drawing, shows
/// its result (cost before → after, the fresh-draw share, both gain sets), "Apply tuned
/// gains" puts the tuned gains in the running controller and "Restore previous gains"
/// brings the old ones back.
#[test]
fn the_tune_tab_tunes_applies_and_restores_the_gains() {
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Tune").click();
    h.run_steps(2);
    type_into(&mut h, "tune draws", "2");
    type_into(&mut h, "tune iterations", "3");
    let before = h.state().session().scenario.file.controller.cfsf.clone();
    h.get_by_label("Start tuning").click();
    h.run_steps(2);
    wait_for_label(&mut h, "Apply tuned gains", "the search");
    assert!(h.query_by_label_contains("fresh draws").is_some());
    assert!(
        h.query_by_label("cfsf.pitch_down.k_p_per_s").is_some(),
        "the gains table"
    );
    h.get_by_label("Apply tuned gains").click();
    h.run_steps(2);
    let applied = h.state().session().scenario.file.controller.cfsf.clone();
    assert_ne!(applied, before, "the tuned gains are in force");
    h.get_by_label("Restore previous gains").click();
    h.run_steps(2);
    assert_eq!(h.state().session().scenario.file.controller.cfsf, before);
}

/// The Monte-Carlo tab: a batch of draws runs on a worker thread with a progress bar, then
/// every metric has a histogram with its median.
#[test]
fn the_monte_carlo_tab_runs_draws_and_shows_a_histogram_per_metric() {
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Monte-Carlo").click();
    h.run_steps(2);
    type_into(&mut h, "monte-carlo draws", "6");
    h.get_by_label("Run draws").click();
    h.run_steps(2);
    wait_for_label(&mut h, "draws, 0 failed", "the batch");
    assert!(h.query_by_label_contains("6 draws, 0 failed").is_some());
    assert!(h
        .query_by_label_contains("pitch_overshoot_pct · median")
        .is_some());
    assert!(h.query_by_label_contains("yaw_ise · median").is_some());
}

/// The spectrum view: the Welch PSD of a plotted line over the visible range, with its
/// sample rate, resolution and strongest peak.
#[test]
fn the_spectrum_view_shows_the_psd_of_a_plotted_line() {
    let mut h = harness(None);
    h.run_steps(2);
    advance(&mut h, 6.0);
    h.state_mut().set_paused(true);
    h.run_steps(2);
    h.get_by_label("Spectrum").click();
    h.run_steps(3);
    let spectrum = &h.state_mut().plots_mut().spectrum;
    assert!(spectrum.open);
    let r = spectrum
        .result()
        .expect("computed")
        .clone()
        .expect("a spectrum");
    assert!(r.records > 1000, "{} records", r.records);
    assert!(r.fs_hz > 100.0, "{} Hz", r.fs_hz);
    assert!(r.peak.is_some());
    assert!(h
        .query_by_label_contains("Welch PSD of the visible range")
        .is_some());
    assert!(h.query_by_label_contains("· peak").is_some());
}

/// The Frequency tab (issue 14 item 2): its settings start from the scenario's `[chirp]`;
/// "Measure on the simulated rig" runs on a worker thread and shows what `experiments::frf`
/// measures for the same scenario and chirp (coherent bins, worst deviation from the model),
/// the Bode plots and the margins of both loops.
#[test]
fn the_frequency_tab_measures_the_chirp_and_shows_the_bode_plot_and_margins() {
    let path = common::asset("scenarios/frf_pitch.toml");
    let mut h = harness(Some(path));
    h.run_steps(2);
    h.get_by_label("Frequency").click();
    h.run_steps(2);
    // A shorter sweep keeps the test quick; the rest comes from the scenario's [chirp].
    type_into(&mut h, "frf duration", "20");
    h.get_by_label("Measure on the simulated rig").click();
    h.run_steps(2);
    wait_for_label(&mut h, "bins with γ²", "the measurement");
    let sc = h.state().session().scenario.clone();
    let mut chirp = sc.file.chirp.clone().expect("the scenario has a chirp");
    chirp.duration_s = 20.0;
    assert_tab_shows_the_offline_run(&h, &sc, chirp);
    assert!(
        h.query_by_label_contains("pitch (down motor)").is_some(),
        "pitch loop margins"
    );
    assert!(
        h.query_by_label_contains("yaw (").is_some(),
        "yaw loop margins"
    );
    assert!(h.query_by_label("Save figure…").is_some());
}

/// The Frequency tab shows exactly the verdict of the off-line run of `sc` with `chirp`
/// (`experiments::frf::run`), which has at least 5 coherent bins.
fn assert_tab_shows_the_offline_run(
    h: &Harness<'static, DtrasApp>,
    sc: &dtras::scenario::Scenario,
    chirp: dtras::trajectory::Chirp,
) {
    use dtras::experiments::frf;
    let expected = frf::run(
        &frf::with_chirp(sc, chirp).expect("valid"),
        None,
        frf::DEFAULT_OVERLAP,
    )
    .expect("measures");
    let shown = dtras::app::panels::frf::summary(&expected);
    assert!(
        h.query_by_label(&shown).is_some(),
        "the tab shows `{shown}`"
    );
    assert!(
        expected.coherent >= 5,
        "{} coherent bins",
        expected.coherent
    );
}

/// Type a session folder into the Identify tab and add it.
fn add_identify_session(h: &mut Harness<'static, DtrasApp>, dir: &Path) {
    h.get_by_label("identify session folder").click();
    h.run_steps(1);
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::A);
    h.run_steps(1);
    h.get_by_label("identify session folder")
        .type_text(&dir.display().to_string());
    h.run_steps(1);
    h.get_by_label("Add session").click();
    h.run_steps(1);
}

/// The app on its Identify tab with the synthetic pitch-sine session (written under `dir`)
/// added and listed; returns the harness and the session folder.
fn identify_tab_with_a_pitch_session(
    dir: &std::path::Path,
) -> (Harness<'static, DtrasApp>, std::path::PathBuf) {
    let sd = common::pitch_sine_session(dir);
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Identify").click();
    h.run_steps(2);
    add_identify_session(&mut h, &sd);
    assert!(
        frames_until(&mut h, 20.0, |h| h.query_by_label("k_p").is_some()),
        "the session is listed"
    );
    (h, sd)
}

/// The Identify tab's Cancel: a running fit shows its progress, stops when cancelled, says so,
/// and leaves Fit ready again with no result.
#[test]
fn the_identify_tab_shows_a_fits_progress_and_cancels_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut h, _) = identify_tab_with_a_pitch_session(dir.path());
    h.get_by_label("Fit").click();
    h.run_steps(1);
    assert!(
        frames_until(&mut h, 30.0, |h| h
            .query_by_label_contains("evaluations · best Σr²")
            .is_some()),
        "the fit reports its progress"
    );
    h.get_by_label("Cancel").click();
    h.run_steps(1);
    assert!(
        frames_until(&mut h, 30.0, |h| h
            .query_by_label(dtras::experiments::identify::CANCELLED)
            .is_some()),
        "the fit says it was cancelled"
    );
    assert!(h.query_by_label("Use in session").is_none(), "no result");
    assert!(h.query_by_label("Cancel").is_none());
    assert!(h.query_by_label("Fit").is_some(), "Fit is offered again");
}

/// The Identify tab: a recorded session is added by its folder, two parameters are fitted on a
/// worker thread, the table shows exactly the values `identify::fit` gives for the same input,
/// and "Use in session" puts the fitted set (provenance naming the session) into the running
/// simulation.
#[test]
fn the_identify_tab_fits_a_recorded_session_and_uses_the_fit_in_the_session() {
    use dtras::app::panels::identify::{start_name, value_text};
    use dtras::experiments::identify::{self, DynamicFitSpec};
    let dir = tempfile::tempdir().expect("tempdir");
    // Read on a worker thread; then the pitch defaults are offered, ticked.
    let (mut h, sd) = identify_tab_with_a_pitch_session(dir.path());
    assert!(h.query_by_label_contains("pitch_sine").is_some());
    assert!(h.query_by_label("tau_m").is_some());
    // Fit two of them: k_p and tau_m.
    h.get_by_label("inertia_scale_theta").click();
    h.run_steps(2);
    h.get_by_label("Fit").click();
    h.run_steps(1);
    assert!(
        frames_until(&mut h, 60.0, |h| h
            .query_by_label("Use in session")
            .is_some()),
        "the fit finished"
    );
    assert!(h.query_by_label_contains("fit failed").is_none());

    let start = h.state().session().scenario.params.clone();
    let rec = dtras::record::fit_input::recording(&sd).expect("reads");
    let spec = DynamicFitSpec {
        fit: vec!["k_p".into(), "tau_m".into()],
        start_name: start_name(h.state().session()),
        ..DynamicFitSpec::default()
    };
    let want = identify::fit(std::slice::from_ref(&rec), &start, &spec).expect("library fit");
    assert_eq!(want.fitted.len(), 2, "{:?}", want.not_identifiable);
    for v in &want.fitted {
        assert!(
            h.query_by_label(&value_text(v.value)).is_some(),
            "{} = {} is shown",
            v.name,
            value_text(v.value)
        );
    }
    // The fit moved k_p towards the truth (× 1.3).
    let kp = &want.fitted[0];
    assert!(kp.value > 1.1 * kp.start, "{kp:?}");
    let r = &want.residuals[0];
    assert!(h.query_by_label(&format!("{:.4}", r.rms_deg)).is_some());
    assert!(h
        .query_by_label(&format!("{:.4}", r.start_rms_deg))
        .is_some());

    h.get_by_label("Use in session").click();
    h.run_steps(2);
    let s = h.state().session();
    assert_eq!(
        s.scenario.params, want.params,
        "the fitted set is in the session"
    );
    assert_ne!(s.scenario.params.k_p, start.k_p);
    assert!(s.scenario.params.k_p.source.contains("pitch_sine"));
    advance(&mut h, 0.1);
    let sim = h
        .state()
        .session()
        .handle
        .simulation()
        .expect("manual clock");
    assert_eq!(
        sim.scenario().params,
        want.params,
        "the run restarted with it"
    );
    assert!(h.query_by_label("the session runs with this fit").is_some());
}

/// Bad input in the Identify tab is one line in the panel: a folder that is not a session, and
/// a fit of nothing these sessions identify.
#[test]
fn the_identify_tab_says_why_a_folder_or_a_fit_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).expect("dir");
    let sd = common::pitch_sine_session(dir.path());
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Identify").click();
    h.run_steps(2);
    add_identify_session(&mut h, &empty);
    assert!(
        frames_until(&mut h, 20.0, |h| h
            .query_by_label_contains("not added: ")
            .is_some()),
        "the refusal is shown"
    );
    assert!(h
        .query_by_label_contains("is not a recorded session: it has no scenario.toml")
        .is_some());
    add_identify_session(&mut h, &sd);
    assert!(frames_until(&mut h, 20.0, |h| h
        .query_by_label("k_p")
        .is_some()));
    // Only a yaw parameter from a pitch session: nothing the fit can identify.
    h.get_by_label("add a parameter to fit").click();
    h.run_steps(2);
    h.get_by_label("k_y").click();
    h.run_steps(2);
    for n in ["k_p", "inertia_scale_theta", "tau_m"] {
        h.get_by_label(n).click();
        h.run_steps(1);
    }
    h.get_by_label("Fit").click();
    h.run_steps(1);
    assert!(
        frames_until(&mut h, 60.0, |h| h
            .query_by_label_contains("fit failed: nothing to fit")
            .is_some()),
        "the refusal is shown"
    );
    assert!(h.query_by_label("Use in session").is_none());
}

/// Whether some label reads exactly `text`.
fn shows_label(h: &Harness<'static, DtrasApp>, text: &str) -> bool {
    h.query_all_by_label(text).next().is_some()
}

/// Whether some label contains `text`.
fn shows_text(h: &Harness<'static, DtrasApp>, text: &str) -> bool {
    h.query_all_by_label_contains(text).next().is_some()
}

/// The updates the Consistency tab judges live: those with a NIS among the history's records
/// after `after_s`, the last `LIVE_UPDATES` of them.
fn live_updates(
    h: &Harness<'static, DtrasApp>,
    after_s: f64,
) -> Vec<(f64, dtras::estimation::UpdateReport)> {
    use dtras::app::panels::consistency::LIVE_UPDATES;
    let ups: Vec<_> = h
        .state()
        .session()
        .history
        .records()
        .iter()
        .filter(|r| r.t_s > after_s)
        .filter_map(|r| r.estimate.update.map(|u| (r.t_s, u)))
        .filter(|(_, u)| u.nis.is_some())
        .collect();
    ups[ups.len().saturating_sub(LIVE_UPDATES)..].to_vec()
}

/// The library's report of `ups` (the reference the tab must match).
fn library_report(
    ups: &[(f64, dtras::estimation::UpdateReport)],
) -> dtras::estimation::consistency::ConsistencyReport {
    use dtras::estimation::consistency::{analyse, ConsistencyConfig};
    analyse(
        ups.iter().map(|(t, u)| (*t, u)),
        &ConsistencyConfig::default(),
    )
    .expect("updates to judge")
}

/// The tab shows `r`'s verdict and numbers, formatted as it formats them.
fn assert_shows_report(
    h: &Harness<'static, DtrasApp>,
    r: &dtras::estimation::consistency::ConsistencyReport,
) {
    assert!(
        shows_label(h, r.verdict.describe()),
        "verdict `{}` shown",
        r.verdict
    );
    let overall = format!(
        "mean NIS {:.2} (a {}-update mean's bounds [{:.2}, {:.2}]; consistent: 4)",
        r.mean_nis, r.judged_over, r.mean_bounds.lo, r.mean_bounds.hi,
    );
    assert!(shows_label(h, &overall), "`{overall}` shown");
    let outside = format!(
        "NIS outside [{:.2}, {:.2}] (one update's bounds): {:.1} %",
        r.nis_bounds.lo,
        r.nis_bounds.hi,
        100.0 * r.outside_fraction
    );
    assert!(shows_text(h, &outside), "`{outside}` shown");
    for c in &r.channels {
        for cell in [
            format!("{:.3}", c.mean_normalised_sq),
            format!("[{:.2}, {:.2}]", c.bounds.lo, c.bounds.hi),
            format!("{:.1} %", 100.0 * c.outside_two_sigma),
            format!("{:+.2}", c.lag1_autocorrelation),
            c.verdict.as_str().replace('_', " "),
        ] {
            assert!(shows_label(h, &cell), "cell `{cell}` shown");
        }
    }
}

/// Issue 14 item 5: the Consistency tab judges the running filter's innovations live with the
/// library's statistics over its last updates (verdict, mean NIS and bounds, per-channel
/// numbers); an estimator without updates is said to have none.
#[test]
fn the_consistency_tab_judges_the_live_filter_as_the_library_does() {
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Consistency").click();
    h.run_steps(2);
    assert_eq!(h.state().tab(), "Consistency");
    advance(&mut h, 4.0);
    let ups = live_updates(&h, f64::NEG_INFINITY);
    assert!(ups.len() > 400, "{} updates in 4 s at 110 Hz", ups.len());
    let r = library_report(&ups);
    assert_eq!(r.updates, ups.len());
    eprintln!(
        "default scenario, first 4 s: {} mean NIS {:.3}, channels {:?}",
        r.verdict,
        r.mean_nis,
        r.channels
            .iter()
            .map(|c| (c.mean_normalised_sq, c.lag1_autocorrelation))
            .collect::<Vec<_>>()
    );
    assert_shows_report(&h, &r);
    assert!(shows_text(&h, &format!("{} updates over", r.updates)));
    // On past the live window: still the library's numbers over the last updates alone.
    advance(&mut h, 7.0);
    let ups = live_updates(&h, f64::NEG_INFINITY);
    assert_eq!(ups.len(), dtras::app::panels::consistency::LIVE_UPDATES);
    assert_shows_report(&h, &library_report(&ups));

    let mut est = h.state().session().scenario.file.estimator.clone();
    est.kind = dtras::estimation::EstimatorKind::Complementary;
    h.state_mut()
        .session_mut()
        .apply_estimator(est)
        .expect("valid settings");
    advance(&mut h, 0.5);
    assert!(shows_text(
        &h,
        "`complementary` makes no measurement updates"
    ));
}

/// The fused-measurement noise of the matched scenario [°², (°/s)², °², (°/s)²] (as
/// tests/qr_fit.rs).
const R_TRUE: [f64; 4] = [0.1, 2.5, 0.15, 3.0];

/// `estimators_sine` with a noiseless IMU, white noise of variance `R_TRUE` added to the
/// filter's measurement (`fused_noise_r_diag_deg2`) and the EKF's R set to it: a filter whose
/// R is right (docs/consistency.md, "Tested").
fn matched_noise_scenario(dir: &Path) -> PathBuf {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios");
    let text = std::fs::read_to_string(assets.join("estimators_sine.toml")).expect("read");
    let r = R_TRUE.map(|v| v.to_string()).join(", ");
    let text = text
        .replace(
            "../params/",
            &format!("{}/", assets.join("../params").display()),
        )
        .replace(
            "csv = \"estimators_sine_duties.csv\"",
            &format!(
                "csv = \"{}\"",
                assets.join("estimators_sine_duties.csv").display()
            ),
        )
        .replace(
            "r_diag_deg2 = [0.02, 0.5, 0.03, 0.6]",
            &format!("r_diag_deg2 = [{r}]"),
        );
    let text = format!(
        "{text}\n[sensors]\nfused_noise_r_diag_deg2 = [{r}]\n\n[sensors.imu]\nnoise_scale = 0.0\n"
    );
    let path = dir.join("matched.toml");
    std::fs::write(&path, text).expect("write scenario");
    path
}

/// R ten times too small (set through the session's validating setter, as the Estimator tab
/// does) on a filter whose R matched the measurement noise: the tab restarts its statistics at
/// the change and calls the filter too tight, with the library's numbers for the updates
/// after the change.
#[test]
fn r_ten_times_too_small_is_too_tight_in_the_consistency_tab() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = harness(Some(matched_noise_scenario(dir.path())));
    h.run_steps(2);
    h.get_by_label("Consistency").click();
    h.run_steps(2);
    advance(&mut h, 4.0);
    let before = library_report(&live_updates(&h, f64::NEG_INFINITY));
    assert_eq!(
        before.verdict,
        dtras::estimation::consistency::Verdict::Consistent,
        "matched R: mean NIS {}",
        before.mean_nis
    );
    assert_shows_report(&h, &before);
    let mut est = h.state().session().scenario.file.estimator.clone();
    assert_eq!(est.kind, dtras::estimation::EstimatorKind::Ekf);
    assert_eq!(est.ekf.r_diag_deg2, R_TRUE);
    for r in &mut est.ekf.r_diag_deg2 {
        *r /= 10.0;
    }
    let t_change = h.state().session().history.end_s();
    h.state_mut()
        .session_mut()
        .apply_estimator(est)
        .expect("valid settings");
    h.run_steps(2);
    advance(&mut h, 3.0);
    let after = library_report(&live_updates(&h, t_change));
    eprintln!(
        "matched R: mean NIS {:.3}; R/10: {} mean NIS {:.3} over {} updates",
        before.mean_nis, after.verdict, after.mean_nis, after.updates
    );
    assert_eq!(
        after.verdict,
        dtras::estimation::consistency::Verdict::TooTight,
        "mean NIS {} (before {})",
        after.mean_nis,
        before.mean_nis
    );
    assert_shows_report(&h, &after);
    assert!(shows_label(&h, "Q/R too tight (NIS too high)"));
    assert!(shows_text(&h, "Raise R (or Q)."));
    assert!(shows_text(
        &h,
        &format!("since t = {t_change:.1} s (estimator settings changed)")
    ));
}

/// A recording opened for replay is judged as a whole with `consistency::analyse` from its
/// NIS columns (the filter as recorded), and a re-estimation of it gets its own verdict.
#[test]
fn the_consistency_tab_judges_an_opened_recording_and_its_re_estimation() {
    use dtras::estimation::consistency::{analyse, ConsistencyConfig};
    let dir = tempfile::tempdir().expect("tempdir");
    let sd = fixture_session(dir.path());
    let mut h = harness(None);
    h.run_steps(2);
    h.get_by_label("Consistency").click();
    h.run_steps(2);
    h.state_mut().session_mut().open_replay(&sd);
    let wait_for = |h: &mut Harness<'static, DtrasApp>, what: &str| {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(30);
        while !shows_text(h, what) || h.state().session().replay_busy() {
            assert!(std::time::Instant::now() < until, "`{what}` never shown");
            std::thread::sleep(std::time::Duration::from_millis(5));
            h.run_steps(1);
        }
        h.run_steps(2);
    };
    wait_for(&mut h, "every update of the recording");
    wait_for(&mut h, "mean NIS");
    let data = dtras::record::Session::open(&sd)
        .expect("opens")
        .read_data()
        .expect("reads");
    let recorded = analyse(
        data.records
            .iter()
            .filter_map(|r| r.estimate.update.as_ref().map(|u| (r.t_s, u))),
        &ConsistencyConfig::default(),
    )
    .expect("the file carries the NIS");
    assert!(recorded.updates > 300, "{} updates", recorded.updates);
    assert!(shows_text(
        &h,
        &format!(
            "recorded (ekf): {}",
            recorded.verdict.as_str().replace('_', " ")
        )
    ));
    assert_shows_report(&h, &recorded);
    assert!(shows_text(
        &h,
        &format!(
            "strict bounds of the mean over all {} updates",
            recorded.updates
        )
    ));

    h.state_mut()
        .session_mut()
        .replay
        .as_mut()
        .expect("open")
        .reestimate(dtras::estimation::EstimatorKind::Kf);
    wait_for(&mut h, "re-estimated (kf): ");
    let until = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while shows_text(&h, "re-estimated (kf): …") {
        assert!(
            std::time::Instant::now() < until,
            "the kf statistics finish"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
        h.run_steps(1);
    }
    h.get_all_by_label_contains("re-estimated (kf): ")
        .next()
        .expect("the kf source")
        .click();
    h.run_steps(2);
    assert!(shows_text(&h, "Recording "));
    assert!(shows_text(&h, "re-estimated (kf): every update"));
    let s = h.state().session();
    let o = &s.replay.as_ref().expect("open").overlays[0];
    let kf = analyse(o.output.updates(), &ConsistencyConfig::default()).expect("kf updates");
    assert_ne!(
        kf.mean_nis, recorded.mean_nis,
        "the kf re-estimation is another filter's statistics"
    );
    assert_shows_report(&h, &kf);
}

/// `frf_pitch.toml` without its own `[chirp]` (so only the live one runs), in `dir`.
fn frf_scenario_without_chirp(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(common::asset("scenarios/frf_pitch.toml")).expect("read");
    let body = &text[..text.find("[chirp]").expect("the scenario has a [chirp]")];
    let params = common::asset("params/default.toml");
    let body = body.replace(
        "params = \"../params/default.toml\"",
        &format!("params = \"{}\"", params.display()),
    );
    let path = dir.join("frf_live.toml");
    std::fs::write(&path, body).expect("write");
    path
}

/// The app on `frf_pitch.toml` without its chirp, 1 s into the live run, on the Frequency
/// tab set to a 20 s sweep of 0.1–5 Hz at 0.02° (the scenario's band).
fn frequency_tab_on_the_live_simulation(dir: &Path) -> Harness<'static, DtrasApp> {
    let mut h = harness(Some(frf_scenario_without_chirp(dir)));
    h.run_steps(2);
    advance(&mut h, 1.0);
    h.get_by_label("Frequency").click();
    h.run_steps(2);
    type_into(&mut h, "frf duration", "20");
    type_into(&mut h, "frf end frequency", "5");
    type_into(&mut h, "frf amplitude", "0.02");
    h
}

/// "Run live" on the simulated rig: the chirp is added to the running loop on its own clock,
/// captured from the telemetry, and measured — exactly as the off-line run of the same
/// scenario with that chirp at that time measures (the live loop is the same deterministic
/// simulation).
#[test]
fn the_frequency_tab_runs_a_chirp_on_the_live_loop_and_measures_it_like_the_offline_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = frequency_tab_on_the_live_simulation(dir.path());
    h.get_by_label("Run live").click();
    h.run_steps(2);
    let live = h
        .state()
        .session()
        .live_chirp
        .clone()
        .expect("a live chirp started");
    assert!(live.running(), "{:?}", live.state);
    assert_eq!(live.chirp.duration_s, 20.0);
    assert_eq!(live.chirp.f1_hz, 5.0);
    assert!(
        live.chirp.start_s >= 1.0,
        "it starts after the newest record, at t = {} s",
        live.chirp.start_s
    );
    // Halfway: the progress bar shows the share swept.
    advance(&mut h, 0.5 + 10.0);
    assert!(
        h.query_by_label_contains("chirp 4").is_some()
            || h.query_by_label_contains("chirp 5").is_some(),
        "the progress bar shows about half"
    );
    advance(&mut h, 11.0);
    wait_for_label(&mut h, "bins with γ²", "the live measurement");
    assert!(h
        .query_by_label_contains("live, on the running simulation")
        .is_some());
    assert_tab_shows_the_offline_run(&h, &live.scenario, live.chirp.clone());
    let c = h.state().session().live_chirp.as_ref().expect("kept");
    assert!(
        c.heap_bytes() <= 2 * 8 * (20 * 200 + 1),
        "{} bytes",
        c.heap_bytes()
    );
}

/// Abort and the E-stop end a live chirp: the capture says why, and the reference the loop
/// runs is the trajectory alone again.
#[test]
fn a_live_chirp_is_aborted_by_its_button_and_by_the_emergency_stop() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut h = frequency_tab_on_the_live_simulation(dir.path());
    // A large amplitude, so the chirp shows in the reference beyond doubt.
    type_into(&mut h, "frf amplitude", "2");
    let level = 35f64.to_radians();
    let swinging = |h: &Harness<'static, DtrasApp>, from: f64| {
        h.state()
            .session()
            .history
            .records()
            .iter()
            .filter(|r| r.t_s >= from)
            .any(|r| (r.reference.theta_rad - level).abs() > 1e-9)
    };

    h.get_by_label("Run live").click();
    h.run_steps(2);
    advance(&mut h, 2.0);
    assert!(swinging(&h, 0.0), "the chirp is in the reference");
    h.get_by_label("Abort").click();
    h.run_steps(2);
    advance(&mut h, 0.2);
    let t_abort = h.state().session().history.end_s();
    advance(&mut h, 1.0);
    assert!(
        !swinging(&h, t_abort),
        "aborted: the reference is the trajectory again"
    );
    let state = &h.state().session().live_chirp.as_ref().expect("kept").state;
    assert_eq!(
        *state,
        dtras::app::chirp_capture::LiveState::Aborted("aborted".into())
    );
    assert!(
        h.query_all_by_label_contains("chirp aborted").count() >= 1,
        "the tab and the status bar say so"
    );

    // Again, then the E-stop (Esc).
    h.get_by_label("Run live").click();
    h.run_steps(2);
    advance(&mut h, 2.0);
    h.key_press(egui::Key::Escape);
    h.run_steps(2);
    advance(&mut h, 0.5);
    let state = h
        .state()
        .session()
        .live_chirp
        .as_ref()
        .expect("kept")
        .state
        .clone();
    match state {
        dtras::app::chirp_capture::LiveState::Aborted(why) => {
            assert!(why.contains("motors stopped"), "{why}");
        }
        other => panic!("the E-stop left the chirp {other:?}"),
    }
    // Arming again does not bring the chirp back.
    h.state_mut()
        .session_mut()
        .send(dtras::app::loop_handle::LoopCommand::Sim(
            dtras::sim::SimCommand::Arm,
        ));
    advance(&mut h, 0.2);
    let t_armed = h.state().session().history.end_s();
    advance(&mut h, 1.0);
    assert!(!swinging(&h, t_armed), "no chirp after arming again");
}

/// "Run live" on the (emulated) rig: refused while disarmed (one line in the tab, nothing
/// sent), armed it runs, and the E-stop aborts it — the capture says why and the hardware loop
/// has dropped it.
#[cfg(feature = "hardware")]
#[test]
fn run_live_on_the_rig_is_refused_disarmed_and_the_e_stop_aborts_it() {
    use dtras::app::chirp_capture::LiveState;
    let dir = tempfile::tempdir().expect("tempdir");
    // The beam starts at its rest angle, so the loop may arm at once.
    let (path, _) = common::rig_scenario_file(dir.path(), "rig_live", common::CFSF_PITCH_STEP);
    let mut h = harness(Some(path));
    h.run_steps(2);
    connect_emulated_rig(&mut h);
    assert!(
        frames_until(&mut h, 5.0, |h| h.query_by_label("rig disarmed").is_some()),
        "connected, disarmed"
    );
    h.get_by_label("Frequency").click();
    h.run_steps(2);
    type_into(&mut h, "frf duration", "5");
    h.get_by_label("Run live").click();
    h.run_steps(2);
    assert!(
        h.query_by_label_contains("runs only armed").is_some(),
        "the tab says why"
    );
    assert!(h.state().session().live_chirp.is_none(), "nothing started");

    h.get_by_label("Source").click();
    h.run_steps(2);
    arm_the_rig_in_the_source_tab(&mut h);
    h.get_by_label("Frequency").click();
    h.run_steps(2);
    let sweeping = |h: &Harness<'static, DtrasApp>| {
        h.state()
            .session()
            .live_chirp
            .as_ref()
            .is_some_and(|c| c.state == LiveState::Sweeping && c.progress() > 0.05)
    };
    let settled = |h: &Harness<'static, DtrasApp>| {
        sweeping(h)
            || h.state()
                .session()
                .live_chirp
                .as_ref()
                .is_some_and(|c| matches!(c.state, LiveState::Aborted(_)))
    };
    // This VM's real-time loop sometimes oversleeps by 20-120 ms: a sweep with such a hole is
    // rightly aborted ("ticks were lost"), and then it is tried again, at most 3 times.
    for attempt in 1..=3 {
        h.get_by_label("Run live").click();
        h.run_steps(2);
        assert!(frames_until(&mut h, 5.0, settled), "the sweep starts");
        let state = h
            .state()
            .session()
            .live_chirp
            .as_ref()
            .map(|c| c.state.clone());
        match state {
            Some(LiveState::Aborted(why)) if why.contains("ticks were lost") && attempt < 3 => {
                eprintln!("attempt {attempt}: {why}");
            }
            _ => break,
        }
    }
    assert!(
        sweeping(&h),
        "the sweep runs on the rig: {:?}, {:?}",
        h.state()
            .session()
            .live_chirp
            .as_ref()
            .map(|c| (&c.state, c.progress())),
        h.state().session().status
    );
    assert!(
        h.state()
            .session()
            .live_chirp
            .as_ref()
            .expect("started")
            .on_rig
    );
    h.key_press(egui::Key::Escape);
    assert!(
        frames_until(&mut h, 3.0, |h| h
            .state()
            .session()
            .live_chirp
            .as_ref()
            .is_some_and(
                |c| matches!(&c.state, LiveState::Aborted(why) if why.contains("motors stopped"))
            )),
        "the E-stop aborted the chirp: {:?}",
        h.state().session().live_chirp.as_ref().map(|c| &c.state)
    );
    assert!(h.query_all_by_label_contains("chirp aborted").count() >= 1);
    h.get_by_label("Source").click();
    h.run_steps(2);
    h.get_by_label("Disconnect").click();
    h.run_steps(2);
}

/// A session recorded while a live chirp ran carries the chirp as a `live_chirp` event (its
/// scenario has none), and measuring the recording gives the live measurement, up to the
/// telemetry file's rounding.
#[test]
fn a_recording_of_a_live_chirp_measures_from_its_event_like_the_live_sweep() {
    use dtras::experiments::frf;
    let dir = tempfile::tempdir().expect("tempdir");
    let sd = dir.path().join("session");
    let mut h = frequency_tab_on_the_live_simulation(dir.path());
    h.state_mut()
        .session_mut()
        .start_recording(&sd)
        .expect("recording starts");
    h.get_by_label("Run live").click();
    h.run_steps(2);
    advance(&mut h, 21.0);
    wait_for_label(&mut h, "bins with γ²", "the live measurement");
    let live = h.state().session().live_chirp.clone().expect("kept");
    let report = h
        .state_mut()
        .session_mut()
        .finish_recording(std::time::Duration::from_secs(10))
        .expect("the recording finished");
    assert_eq!(report.error, None);
    let rec = dtras::record::Session::open(&sd).expect("a session");
    assert!(
        rec.scenario.file.chirp.is_none(),
        "the chirp is not in the scenario"
    );
    assert!(
        rec.events.iter().any(|e| e.kind == "live_chirp"),
        "{:?}",
        rec.events
    );
    let from_file = frf::measure_session(&sd, None, frf::DEFAULT_OVERLAP).expect("measures");
    let from_live = live.measure().expect("measures");
    assert_eq!(
        from_file.chirp, live.chirp,
        "the event's chirp, on the records' clock"
    );
    assert_eq!(from_file.rows.len(), from_live.rows.len());
    assert!(from_live.coherent >= 5);
    for (a, b) in from_file.rows.iter().zip(&from_live.rows) {
        assert_eq!(a.freq_hz, b.freq_hz);
        if b.coherence > frf::COHERENCE_THRESHOLD {
            assert!(
                (a.mag_db - b.mag_db).abs() < 0.05
                    && frf::wrap_deg(a.phase_deg - b.phase_deg).abs() < 0.5,
                "at {} Hz: file {:.3} dB {:.2}°, live {:.3} dB {:.2}°",
                a.freq_hz,
                a.mag_db,
                a.phase_deg,
                b.mag_db,
                b.phase_deg
            );
        }
    }
}
