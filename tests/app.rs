#![cfg(feature = "app")]
//! The desktop app, driven headless with egui_kittest (accessibility labels find the
//! widgets). The loop runs on a manual clock: nothing moves until a test lets virtual wall
//! time pass with `Session::run_for`, so every test is deterministic.

use dtras::app::loop_handle::Clock;
use dtras::app::{AppOptions, DtrasApp};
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
        assert_eq!(sim.controller_name(), "cfsf");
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

    h.get_by_label("File").click();
    h.run_steps(2);
    h.get_by_label("Open scenario…").click();
    h.run_steps(2);
    h.get_by_label("path to the file").click();
    h.run_steps(1);
    h.get_by_label("path to the file")
        .type_text(&bad.display().to_string());
    h.run_steps(1);
    h.get_by_label("OK").click();
    h.run_steps(3);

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
    let store = h.state().session().handle.store().lock().expect("store");
    assert!(store.records.len() > 250);
    for r in &store.records {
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
        "Estimator",
        "Trajectory",
        "Disturbances",
        "Parameters",
        "Metrics",
        "Fuzzy",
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
    let stored = handle.store().lock().expect("store").records.len() as u64;
    assert_eq!(stored, sh.ticks(), "the run store has every record");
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
        let store = s.handle.store().lock().expect("store");
        let last = store.records.last().expect("records");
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
    assert_eq!(sim.estimator_name(), "ekf");
    assert_eq!(sim.scenario().file.estimator.ekf.r_diag_deg2[0], 0.25);
    type_into(&mut h, "ekf.r_diag_deg2[1]", "-1");
    assert!(h.query_by_label_contains("must be in [").is_some());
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
