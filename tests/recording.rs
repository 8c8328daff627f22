//! Recording tests (issue 8): session folders, incremental CSV that survives a kill.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

#[test]
fn killed_recording_keeps_every_row_up_to_one_second_before_the_kill() {
    let dir = tempfile::tempdir().expect("tmp");
    let sc = dir.path().join("long.toml");
    let params = common::asset("params/default.toml");
    std::fs::write(
        &sc,
        format!(
            "name = \"long\"\nparams = \"{}\"\nduration_s = 60.0\n[controller]\nkind = \"open_loop\"\n[controller.open_loop.duties_pct]\ndown = 52.0\nup = 51.5\nleft = 0.0\nright = 0.0\n",
            params.display()
        ),
    )
    .expect("write");
    let session = dir.path().join("session");
    let mut child = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["sim"])
        .arg(&sc)
        .args(["--realtime", "--record"])
        .arg(&session)
        .spawn()
        .expect("spawn");
    let start = std::time::Instant::now();
    std::thread::sleep(Duration::from_millis(2600));
    child.kill().expect("kill");
    let killed_at = start.elapsed().as_secs_f64();
    let _ = child.wait();
    let text = std::fs::read_to_string(session.join("telemetry.csv")).expect("telemetry exists");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(header, dtras::sim::CSV_COLUMNS);
    let rows: Vec<&str> = lines.collect();
    let complete: Vec<&&str> = rows
        .iter()
        .filter(|l| l.split(',').count() == header.len())
        .collect();
    // At most the very last line can be cut by the kill.
    assert!(rows.len() - complete.len() <= 1);
    let mut last_t = -1.0;
    for l in &complete {
        let t: f64 = l.split(',').next().expect("t").parse().expect("t_s parses");
        assert!(t > last_t, "rows in order");
        last_t = t;
    }
    // Sim time tracks wall time (started a bit after spawn): lose at most ~1 s.
    assert!(
        last_t >= killed_at - 1.0 - 0.3,
        "last row at {last_t} s, killed at {killed_at:.2} s"
    );
    assert!(session.join("scenario.toml").exists());
    // The recorded scenario reloads on its own.
    let s = dtras::record::Session::open(&session).expect("session opens");
    assert_eq!(s.scenario.file.name, "long");
}

// ---------------------------------------------------------------------------------------
// Hardware-loop recording and its replay.

use dtras::estimation::EstimatorKind;
use dtras::hardware::supervisor::ARM_RISK_STATEMENT;
use dtras::hardware::{
    EmulatorConfig, HardwareLoop, HwCommand, HwLoopConfig, MemoryTransport, RigEmulator, Transport,
};
use dtras::record::{Session, SessionError, Source};
use dtras::sim::LoopRecord;

/// Emulator and hardware loop on an in-memory link, driven by one simulated clock (as in
/// tests/hardware.rs).
struct Bench {
    emu: RigEmulator,
    emu_port: MemoryTransport,
    lp: HardwareLoop<MemoryTransport>,
    t: f64,
}

impl Bench {
    fn new(sc: &dtras::scenario::Scenario) -> Self {
        let (a, b) = MemoryTransport::pair();
        let emu = RigEmulator::new(sc, EmulatorConfig::default());
        let lp = HardwareLoop::new(a, sc, HwLoopConfig::default()).expect("loop");
        Self {
            emu,
            emu_port: b,
            lp,
            t: 0.0,
        }
    }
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
    fn tick(&mut self) -> LoopRecord {
        self.t += 0.002;
        self.pump();
        self.lp.tick(self.t)
    }
}

fn hw_step_scenario(estimator: &str) -> dtras::scenario::Scenario {
    common::scenario_from(&format!(
        r#"
name = "hw step"
params = "../params/default.toml"
duration_s = 60.0
[rates]
control_hz = 500.0
[trajectory.pitch]
type = "step"
initial_deg = 0.0
final_deg = 15.0
at_s = 0.3
[controller]
kind = "cfsf"
[estimator]
kind = "{estimator}"
"#
    ))
}

/// The estimate columns of a telemetry CSV as written (degrees), row by row.
fn logged_estimates_deg(path: &Path) -> Vec<[f64; 4]> {
    let text = std::fs::read_to_string(path).expect("telemetry");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let idx: Vec<usize> = dtras::sim::replay::ESTIMATE_COLUMNS
        .iter()
        .map(|c| header.iter().position(|h| h == c).expect("estimate column"))
        .collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            [0, 1, 2, 3].map(|k| f[idx[k]].parse::<f64>().expect("number"))
        })
        .collect()
}

/// Record a hardware-loop run on the emulated rig (connect, arm, a pitch step, a live gain
/// change, an emergency stop) from the loop's first tick.
fn record_hw_session(dir: &Path, estimator: &str) -> Vec<LoopRecord> {
    let sc = hw_step_scenario(estimator);
    let mut b = Bench::new(&sc);
    let (sink, writer) = dtras::record::start_writer(dir).expect("writer");
    b.lp.set_recording(Some(sink), 0.0);
    b.lp.hello();
    let mut recs = Vec::new();
    for _ in 0..20 {
        recs.push(b.tick());
    }
    b.lp.handle(HwCommand::Arm(ARM_RISK_STATEMENT.into()), b.t)
        .expect("arm");
    for _ in 0..600 {
        recs.push(b.tick());
    }
    b.lp.handle(HwCommand::SetLiveApply(true), b.t)
        .expect("live");
    let mut c = sc.file.controller.clone();
    c.cfsf.pitch_down.k_p_per_s += 0.5;
    b.lp.handle(
        HwCommand::SetController(Box::new(
            dtras::stage::Valid::<dtras::control::ControllerSection>::new(c).expect("valid gains"),
        )),
        b.t,
    )
    .expect("gains");
    for _ in 0..300 {
        recs.push(b.tick());
    }
    b.lp.handle(HwCommand::EmergencyStop, b.t).expect("estop");
    for _ in 0..150 {
        recs.push(b.tick());
    }
    b.lp.set_recording(None, b.t);
    let st = writer.finish();
    assert_eq!(st.error, None);
    assert_eq!(st.rows, recs.len() as u64);
    assert!(recs.iter().any(|r| r.armed) && !recs.last().expect("rows").armed);
    recs
}

#[test]
fn a_recorded_hardware_emulator_session_replays_with_identical_estimates() {
    let dir = tempfile::tempdir().expect("tmp");
    let session_dir = dir.path().join("hw");
    let recs = record_hw_session(&session_dir, "ekf");

    let s = Session::open(&session_dir).expect("session opens");
    assert_eq!(s.meta.source, Source::Hardware);
    assert_eq!(s.meta.control_hz, 500.0);
    assert!(s.meta.from_run_start && !s.meta.feeds_truth);
    let kinds: Vec<&str> = s.events.iter().map(|e| e.kind.as_str()).collect();
    for k in [
        "recording_started",
        "arm",
        "set_controller",
        "emergency_stop",
        "recording_stopped",
    ] {
        assert!(kinds.contains(&k), "event {k} in {kinds:?}");
    }
    let estop = s
        .events
        .iter()
        .find(|e| e.kind == "emergency_stop")
        .expect("estop event");
    assert_eq!(estop.row, 920, "the stop acted from the tick after row 919");
    assert!(estop.zeroes_duties());
    let gain = s
        .events
        .iter()
        .find(|e| e.kind == "set_controller")
        .expect("gain event");
    assert_eq!(
        gain.detail["changes"][0]["field"],
        "controller.cfsf.pitch_down.k_p_per_s"
    );

    let data = s.read_data().expect("telemetry reads");
    let out = s.reestimate(&data.log, EstimatorKind::Ekf).expect("replay");
    assert_eq!(out.estimates.len(), recs.len());
    // In SI, against the records the loop produced: every field, bit for bit.
    for (k, (e, r)) in out.estimates.iter().zip(&recs).enumerate() {
        let bits = |e: &dtras::estimation::Estimate| {
            let mut v: Vec<u64> = e.state.to_array().iter().map(|x| x.to_bits()).collect();
            v.extend(e.std_dev.iter().chain(&e.accel_rad_s2).map(|x| x.to_bits()));
            v.push(e.rejected_count);
            v
        };
        assert_eq!(bits(e), bits(&r.estimate), "tick {k} at t = {}", r.t_s);
    }
    // In the file's unit: the logged degrees are exactly the replayed estimate in degrees.
    let logged = logged_estimates_deg(&s.telemetry_path());
    for (k, (e, l)) in out.estimates.iter().zip(&logged).enumerate() {
        let x = e.state.to_array().map(|v| v.to_degrees().to_bits());
        assert_eq!(x, l.map(f64::to_bits), "row {k}");
    }
    // Another estimator gives other estimates (the comparison above can fail).
    let ukf = s.reestimate(&data.log, EstimatorKind::Ukf).expect("ukf");
    assert!(ukf
        .estimates
        .iter()
        .zip(&recs)
        .any(|(a, b)| a.state != b.estimate.state));
}

#[test]
fn dtras_replay_on_a_session_folder_writes_the_recorded_estimates() {
    let dir = tempfile::tempdir().expect("tmp");
    let session_dir = dir.path().join("hw");
    record_hw_session(&session_dir, "ekf");
    let est = dir.path().join("est.csv");
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .arg("replay")
        .arg(&session_dir)
        .args(["--estimator", "ekf", "--out"])
        .arg(&est)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Both files hold the same f64 in shortest round-trip form: the same text.
    let column = |path: &Path, name: &str| -> Vec<String> {
        let text = std::fs::read_to_string(path).expect("csv");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let i = header.iter().position(|h| *h == name).expect("column");
        lines
            .map(|l| l.split(',').nth(i).expect("cell").to_string())
            .collect()
    };
    for name in ["est_theta_deg", "est_psi_rate_dps", "est_theta_std_deg"] {
        assert_eq!(
            column(&est, name),
            column(&session_dir.join("telemetry.csv"), name),
            "{name}"
        );
    }
}

#[test]
fn without_the_duties_zeroed_by_the_stop_the_replay_would_differ() {
    // Guards the reason for `duties_zeroed`: feeding the last row's duties after the
    // emergency stop (what the loop did not do) changes the model-based estimate.
    let dir = tempfile::tempdir().expect("tmp");
    let session_dir = dir.path().join("hw");
    let recs = record_hw_session(&session_dir, "ekf");
    let s = Session::open(&session_dir).expect("opens");
    let data = s.read_data().expect("reads");
    let mut setup = s.replay_setup(EstimatorKind::Ekf).expect("setup");
    setup.options.zero_duties_rows.clear();
    let out = dtras::sim::replay::reestimate(&data.log, &setup).expect("replay");
    assert!(out
        .estimates
        .iter()
        .zip(&recs)
        .skip(920)
        .any(|(a, b)| a.state != b.estimate.state));
}

#[test]
fn a_folder_that_is_not_a_session_is_refused_with_what_is_missing() {
    let dir = tempfile::tempdir().expect("tmp");
    let err = Session::open(&dir.path().join("nope")).unwrap_err();
    assert!(matches!(err, SessionError::NotAFolder { .. }), "{err}");
    std::fs::write(dir.path().join("telemetry.csv"), "t_s\n").expect("write");
    let msg = Session::open(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("is not a recorded session: it has no scenario.toml"),
        "{msg}"
    );
}

#[test]
fn broken_session_files_name_file_line_and_field() {
    let dir = tempfile::tempdir().expect("tmp");
    let session_dir = dir.path().join("s");
    record_hw_session(&session_dir, "complementary");
    // A broken telemetry row (line 6 of the file: header + 4 rows before it).
    let tp = session_dir.join("telemetry.csv");
    let text = std::fs::read_to_string(&tp).expect("read");
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = header.iter().position(|h| *h == "gyro_y_dps").expect("col");
    let mut cells: Vec<String> = lines[5].split(',').map(String::from).collect();
    cells[col] = "1.2.3".into();
    lines[5] = cells.join(",");
    std::fs::write(&tp, lines.join("\n") + "\n").expect("write");
    let s = Session::open(&session_dir).expect("opens (telemetry read later)");
    let msg = s.read_data().unwrap_err().to_string();
    assert!(
        msg.ends_with("telemetry.csv:6: column `gyro_y_dps`: not a number: `1.2.3`"),
        "{msg}"
    );
    // A broken event line.
    let ep = session_dir.join("events.jsonl");
    let mut ev = std::fs::read_to_string(&ep).expect("events");
    ev.push_str("{\"t_s\": \"soon\", \"kind\": \"x\"}\n");
    let n = ev.lines().count();
    std::fs::write(&ep, ev).expect("write");
    let msg = Session::open(&session_dir).unwrap_err().to_string();
    assert!(msg.contains(&format!("events.jsonl:{n}: ")), "{msg}");
    assert!(msg.contains("t_s") || msg.contains("invalid type"), "{msg}");
}

#[test]
fn a_last_line_cut_by_a_kill_is_left_out_and_reported() {
    let dir = tempfile::tempdir().expect("tmp");
    let session_dir = dir.path().join("s");
    let recs = record_hw_session(&session_dir, "complementary");
    let tp = session_dir.join("telemetry.csv");
    let mut text = std::fs::read_to_string(&tp).expect("read");
    text.truncate(text.len() - 9); // the middle of the last row, as a kill leaves it
    std::fs::write(&tp, &text).expect("write");
    let data = Session::open(&session_dir)
        .expect("opens")
        .read_data()
        .expect("reads");
    assert_eq!(data.records.len(), recs.len() - 1);
    assert_eq!(data.cut_line, Some(recs.len() as u64 + 1));
}

// ---------------------------------------------------------------------------------------
// The app's simulation loop feeding the recorder.

#[cfg(feature = "app")]
mod sim_loop {
    use super::*;
    use dtras::app::loop_handle::{Clock, LoopCommand, LoopHandle};
    use dtras::record::{start_writer, SinkHandoff};
    use dtras::sim::{SimCommand, TelemetryWriter};

    /// Let `wall_s` of virtual wall time pass in 50 ms steps (one big step would count as
    /// the loop lagging and drop the backlog).
    fn run(h: &mut LoopHandle, wall_s: f64) {
        for _ in 0..(wall_s / 0.05).round() as usize {
            h.advance_wall(0.05);
        }
    }

    fn csv_of(records: &[LoopRecord]) -> String {
        let mut w = TelemetryWriter::new(Vec::new()).expect("header");
        for r in records {
            w.write(r).expect("row");
        }
        String::from_utf8(w.into_inner().expect("flush")).expect("utf8")
    }

    /// The live loop keeps no records (bounded memory): its run log — start scenario and
    /// every applied command — reproduces every record the loop produced, bit for bit.
    #[test]
    fn the_run_log_reproduces_every_record_of_a_run_with_live_changes() {
        let sc = dtras::app::default_scenario().expect("default scenario");
        let mut h = LoopHandle::start(&sc, Clock::Manual, false, 1 << 16).expect("loop");
        let mut seen = Vec::new();
        let mut take = |h: &LoopHandle| h.drain_telemetry(|t| seen.push(t.record));
        run(&mut h, 0.4);
        let mut c = sc.file.controller.clone();
        c.cfsf.pitch_down.k_p_per_s *= 1.5;
        let c = dtras::stage::Valid::<dtras::control::ControllerSection>::new(c).expect("valid");
        h.send(LoopCommand::Sim(SimCommand::SetController(Box::new(c))));
        h.send(LoopCommand::Sim(SimCommand::Push {
            axis: dtras::trajectory::Axis::Yaw,
            torque_nm: 0.05,
            duration_s: 0.2,
        }));
        run(&mut h, 0.3);
        h.send(LoopCommand::Sim(SimCommand::SetNoiseScale(3.0)));
        h.send(LoopCommand::Sim(SimCommand::EmergencyStop));
        run(&mut h, 0.2);
        h.send(LoopCommand::Sim(SimCommand::Arm));
        h.send(LoopCommand::StepOnce);
        run(&mut h, 0.3);
        take(&h);
        let log = h.run_log().expect("log");
        assert_eq!(log.commands.len(), 5, "every applied command is in the log");
        assert_eq!(log.rows, seen.len() as u64);
        let again = log.records().expect("the log runs again");
        assert_eq!(again.len(), seen.len());
        for (a, b) in again.iter().zip(&seen) {
            assert_eq!(a, b, "t = {} s", b.t_s);
        }
        // The changes made a difference (or this would prove nothing).
        let plain = dtras::sim::run_scenario(&sc).expect("runs");
        let k = seen.len() - 1;
        assert_ne!(plain[k].duties, seen[k].duties);
    }

    #[test]
    fn a_recording_started_mid_run_holds_the_whole_run_with_its_changes_and_replays_exactly() {
        let dir = tempfile::tempdir().expect("tmp");
        let sd = dir.path().join("sim");
        let sc = dtras::app::default_scenario().expect("default scenario");
        // A GUI that never drains, behind 64 records: most records are skipped for it.
        let mut h = LoopHandle::start(&sc, Clock::Manual, false, 64).expect("loop");
        run(&mut h, 0.5);
        let mut c = sc.file.controller.clone();
        c.cfsf.yaw.k_v_per_s = 12.0;
        let change_t = h.shared().sim_time_s();
        h.send(LoopCommand::Sim(SimCommand::SetController(Box::new(
            dtras::stage::Valid::<dtras::control::ControllerSection>::new(c).expect("valid gains"),
        ))));
        run(&mut h, 0.7);
        let (sink, writer) = start_writer(&sd).expect("writer");
        h.send(LoopCommand::StartRecording(SinkHandoff::new(sink)));
        run(&mut h, 0.6);
        let stop_t = h.shared().sim_time_s();
        h.send(LoopCommand::Sim(SimCommand::EmergencyStop));
        run(&mut h, 0.3);
        h.send(LoopCommand::Sim(SimCommand::Arm));
        run(&mut h, 0.3);
        h.send(LoopCommand::StopRecording);
        h.process_commands();
        let st = writer.finish();
        assert_eq!(st.error, None);
        assert!(
            h.shared().skipped() > 300,
            "the GUI channel skipped records"
        );
        let store = h.run_records().expect("run");
        assert_eq!(st.rows, store.len() as u64);
        // The file is the run store, row for row, from t = 0.
        let text = std::fs::read_to_string(sd.join("telemetry.csv")).expect("telemetry");
        assert_eq!(text, csv_of(&store));

        let s = Session::open(&sd).expect("opens");
        let set = s
            .events
            .iter()
            .find(|e| e.kind == "set_controller")
            .expect("the change before the recording is in it");
        assert_eq!(set.t_s, change_t);
        assert_eq!(store[set.row as usize].t_s, change_t, "row and time agree");
        assert_eq!(
            set.detail["changes"],
            serde_json::json!([{"field": "controller.cfsf.yaw.k_v_per_s",
                "old": sc.file.controller.cfsf.yaw.k_v_per_s, "new": 12.0}])
        );
        let estop = s
            .events
            .iter()
            .find(|e| e.kind == "emergency_stop")
            .expect("estop");
        assert_eq!((estop.t_s, estop.zeroes_duties()), (stop_t, true));
        assert!(s.events.iter().any(|e| e.kind == "arm"));
        // The scenario as run is the one the run started from (the change is an event).
        assert_eq!(s.scenario.file.controller, sc.file.controller);

        let data = s.read_data().expect("reads");
        let out = s.reestimate(&data.log, EstimatorKind::Ekf).expect("replay");
        assert_eq!(out.estimates.len(), store.len());
        for (e, r) in out.estimates.iter().zip(&store) {
            assert_eq!(e.state, r.estimate.state, "t = {}", r.t_s);
            assert_eq!(e.std_dev, r.estimate.std_dev, "t = {}", r.t_s);
        }
    }

    #[test]
    fn the_real_time_loop_records_every_record_while_the_gui_channel_skips() {
        let dir = tempfile::tempdir().expect("tmp");
        let sd = dir.path().join("rt");
        let sc = dtras::app::default_scenario().expect("default scenario");
        let h = LoopHandle::start(&sc, Clock::RealTime, false, 16).expect("loop");
        let (sink, writer) = start_writer(&sd).expect("writer");
        h.send(LoopCommand::StartRecording(SinkHandoff::new(sink)));
        std::thread::sleep(Duration::from_millis(700));
        h.send(LoopCommand::SetPaused(true));
        std::thread::sleep(Duration::from_millis(60));
        h.send(LoopCommand::StopRecording);
        assert!(writer.wait(Duration::from_secs(10)), "the writer finishes");
        let st = writer.finish();
        assert_eq!(st.error, None);
        assert!(h.shared().skipped() > 0, "the GUI channel skipped");
        let store = h.run_records().expect("run");
        assert!(store.len() > 40, "{} records", store.len());
        let text = std::fs::read_to_string(sd.join("telemetry.csv")).expect("telemetry");
        assert_eq!(text, csv_of(&store), "every record, none skipped");
    }

    #[test]
    fn a_restart_ends_the_recording_and_says_so() {
        let dir = tempfile::tempdir().expect("tmp");
        let sd = dir.path().join("r");
        let sc = dtras::app::default_scenario().expect("default scenario");
        let mut h = LoopHandle::start(&sc, Clock::Manual, false, 4096).expect("loop");
        let (sink, writer) = start_writer(&sd).expect("writer");
        h.send(LoopCommand::StartRecording(SinkHandoff::new(sink)));
        run(&mut h, 0.2);
        let rows_before = h.shared().ticks();
        h.send(LoopCommand::Restart(Box::new(sc.clone())));
        run(&mut h, 0.2);
        let st = writer.finish();
        assert_eq!(st.rows, rows_before, "only the first run's rows");
        assert!(h
            .drain_events()
            .iter()
            .any(|e| matches!(e, dtras::app::loop_handle::LoopEvent::RecordingEnded { .. })));
        let s = Session::open(&sd).expect("opens");
        let last = s.events.last().expect("events");
        assert_eq!(last.kind, "recording_stopped");
    }
}
