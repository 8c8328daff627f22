//! Frequency response (issue 14 item 2): the chirp on the simulated rig, Welch H1 with
//! coherence, and the linearised loop beside it (`dtras::experiments::frf`, `dtras frf`).

mod common;

use dtras::experiments::frf::{self, FrfResult, COHERENCE_THRESHOLD, DEFAULT_OVERLAP, FRF_COLUMNS};
use dtras::scenario::Scenario;
use dtras::sim::{SimCommand, Simulation};
use dtras::trajectory::{Chirp, Injection, Motor};
use std::path::Path;

/// Least number of coherent frequencies a measurement must have (so the 1 dB / 5° check
/// cannot pass on an empty set).
const MIN_COHERENT: usize = 30;

fn frf_pitch() -> Scenario {
    Scenario::load(&common::asset("scenarios/frf_pitch.toml")).expect("frf_pitch.toml loads")
}

fn assert_matches_model(r: &FrfResult, what: &str) {
    assert!(
        r.coherent >= MIN_COHERENT,
        "{what}: only {} of {} frequencies have γ² > {COHERENCE_THRESHOLD}",
        r.coherent,
        r.rows.len()
    );
    for row in r
        .rows
        .iter()
        .filter(|row| row.coherence > COHERENCE_THRESHOLD)
    {
        let dmag = row.mag_db - row.model_mag_db;
        let dph = frf::wrap_deg(row.phase_deg - row.model_phase_deg);
        assert!(
            dmag.abs() <= 1.0 && dph.abs() <= 5.0,
            "{what}: at {} Hz measured {:.3} dB {:.2}°, model {:.3} dB {:.2}° (γ² {:.4})",
            row.freq_hz,
            row.mag_db,
            row.phase_deg,
            row.model_mag_db,
            row.model_phase_deg,
            row.coherence
        );
    }
}

#[test]
fn measured_pitch_response_matches_the_linearisation_within_1_db_and_5_deg_where_coherent() {
    let sc = frf_pitch();
    let r = frf::run(&sc, None, DEFAULT_OVERLAP).expect("frf runs");
    assert_matches_model(&r, "reference chirp");
    // The summary's worst mismatch is the same check.
    assert!(r.worst_mag_db <= 1.0 && r.worst_phase_deg <= 5.0);
    // The pitch loop has a gain crossover and a positive phase margin (stable loop).
    let pitch = &r.margins[0].margins;
    assert!(
        pitch.phase_margin_deg.is_some_and(|pm| pm > 0.0),
        "{pitch:?}"
    );
    // Every closed-loop pole is stable (|z| ≤ 1 ⇔ Re s ≤ 0; the yaw integrator sits at 0).
    assert!(
        r.closed_loop_poles.iter().all(|s| s.re <= 1e-9),
        "{:?}",
        r.closed_loop_poles
    );
}

/// The yaw loop too (frf_yaw.toml: ψ about 60°, where the left motor works inside one segment
/// of its thrust table), with the pitch loop coupled in the linearisation.
#[test]
fn measured_yaw_response_matches_the_linearisation_within_1_db_and_5_deg_where_coherent() {
    let sc = Scenario::load(&common::asset("scenarios/frf_yaw.toml")).expect("frf_yaw.toml loads");
    let r = frf::run(&sc, None, DEFAULT_OVERLAP).expect("frf runs");
    assert_eq!(r.chirp.axis, dtras::trajectory::Axis::Yaw);
    assert_matches_model(&r, "yaw reference chirp");
}

/// PID at the pitch operating point: the default gains leave the beam 20° short of 35°,
/// outside the integrator's band, so the integrator is frozen there and the linearised loop is
/// the PD one (it said so in a note; with the integrator in, the model missed by 1.7 dB and
/// 12° below 1 Hz).
#[test]
fn the_pid_loop_matches_its_linearisation_with_the_integrator_frozen_outside_its_band() {
    let mut sc = frf_pitch();
    sc.file.controller.kind = dtras::control::ControllerKind::Pid;
    let r = frf::run(&sc, None, DEFAULT_OVERLAP).expect("frf runs");
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("down integrator frozen") && n.contains("outside its band")),
        "{:?}",
        r.notes
    );
    assert_matches_model(&r, "pid reference chirp");
}

#[test]
fn output_chirp_response_matches_the_linearisation_too() {
    let base = frf_pitch();
    let mut chirp = base.file.chirp.clone().expect("scenario chirp");
    chirp.inject = Injection::Output;
    chirp.amplitude_deg = None;
    chirp.amplitude_pct = Some(0.1);
    chirp.motor = Some(Motor::Down);
    let sc = frf::with_chirp(&base, chirp).expect("valid chirp");
    let r = frf::run(&sc, None, DEFAULT_OVERLAP).expect("frf runs");
    assert_matches_model(&r, "output chirp");
}

#[test]
fn same_scenario_gives_the_same_rows_bit_for_bit() {
    let sc = frf_pitch();
    let a = frf::run(&sc, None, DEFAULT_OVERLAP).expect("first");
    let b = frf::run(&sc, None, DEFAULT_OVERLAP).expect("second");
    assert_eq!(a.rows, b.rows);
}

#[test]
fn csv_has_exactly_the_issue_columns_and_finite_numbers() {
    let r = frf::run(&frf_pitch(), None, DEFAULT_OVERLAP).expect("frf runs");
    let mut out = Vec::new();
    frf::write_csv(&mut out, &r.rows).expect("csv");
    let text = String::from_utf8(out).expect("utf8");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("freq_hz,mag_db,phase_deg,coherence,model_mag_db,model_phase_deg")
    );
    assert_eq!(
        FRF_COLUMNS.join(","),
        "freq_hz,mag_db,phase_deg,coherence,model_mag_db,model_phase_deg"
    );
    let mut n = 0;
    for line in lines {
        let cells: Vec<f64> = line
            .split(',')
            .map(|c| c.parse::<f64>().expect("number"))
            .collect();
        assert_eq!(cells.len(), 6, "{line}");
        assert!(cells.iter().all(|v| v.is_finite()), "{line}");
        assert!((0.0..=1.0).contains(&cells[3]), "coherence {line}");
        n += 1;
    }
    assert_eq!(n, r.rows.len());
}

fn with_chirp_text(chirp: &str) -> String {
    let text = std::fs::read_to_string(common::asset("scenarios/frf_pitch.toml")).expect("read");
    let head = &text[..text.find("[chirp]").expect("has a chirp")];
    format!("{head}[chirp]\n{chirp}")
}

#[test]
fn a_bad_chirp_is_refused_with_one_line_naming_the_field() {
    for (chirp, field) in [
        (
            "axis = \"pitch\"\nf0_hz = 5.0\nf1_hz = 1.0\namplitude_deg = 1.0\nduration_s = 10.0",
            "chirp.f1_hz",
        ),
        (
            "axis = \"pitch\"\nf0_hz = nan\nf1_hz = 1.0\namplitude_deg = 1.0\nduration_s = 10.0",
            "chirp.f0_hz",
        ),
        (
            "axis = \"pitch\"\nf0_hz = 0.1\nf1_hz = 150.0\namplitude_deg = 1.0\nduration_s = 10.0",
            "chirp.f1_hz",
        ),
        (
            "axis = \"pitch\"\nf0_hz = 0.1\nf1_hz = 1.0\namplitude_deg = 1.0\nduration_s = -2.0",
            "chirp.duration_s",
        ),
        (
            "axis = \"pitch\"\ninject = \"output\"\nf0_hz = 0.1\nf1_hz = 1.0\namplitude_deg = 1.0\nduration_s = 10.0",
            "chirp.amplitude_deg",
        ),
        (
            "axis = \"yaw\"\ninject = \"output\"\nmotor = \"down\"\nf0_hz = 0.1\nf1_hz = 1.0\namplitude_pct = 1.0\nduration_s = 10.0",
            "chirp.motor",
        ),
    ] {
        let text = with_chirp_text(chirp);
        let e = Scenario::from_toml_str(&text, &common::asset("scenarios/bad_chirp.toml"))
            .expect_err(field);
        let msg = format!("{e:#}");
        assert!(msg.contains(field), "{field}: {msg}");
        assert_eq!(msg.lines().count(), 1, "{msg}");
    }
}

#[test]
fn an_output_chirp_stays_inside_the_duty_ceiling_and_stops_on_an_emergency_stop() {
    let mut sc = frf_pitch();
    let ceiling = 53.5;
    sc.file.controller.duty_ceiling_pct = ceiling;
    let chirp = Chirp {
        axis: dtras::trajectory::Axis::Pitch,
        inject: Injection::Output,
        motor: Some(Motor::Down),
        f0_hz: 0.5,
        f1_hz: 2.0,
        amplitude_deg: None,
        amplitude_pct: Some(5.0),
        duration_s: 6.0,
        start_s: 1.0,
    };
    let sc = frf::with_chirp(&sc, chirp).expect("valid");
    let mut sim = Simulation::new(&sc).expect("sim");
    let mut at_ceiling = 0;
    let mut stopped = false;
    while !sim.finished() {
        if !stopped && sim.time_s() >= 4.0 {
            sim.apply(SimCommand::EmergencyStop).expect("e-stop");
            stopped = true;
        }
        let r = sim.step();
        for d in r.duties.to_array() {
            assert!(
                d <= ceiling + 1e-12,
                "duty {d} above the ceiling at {} s",
                r.t_s
            );
        }
        if r.t_s < 4.0 && (r.duties.down - ceiling).abs() < 1e-12 {
            at_ceiling += 1;
        }
        if stopped {
            assert_eq!(
                r.duties.to_array(),
                [0.0; 4],
                "after the E-stop at {} s",
                r.t_s
            );
        }
    }
    assert!(
        at_ceiling > 10,
        "the chirp should reach the ceiling ({at_ceiling} ticks)"
    );
}

#[test]
fn dtras_frf_writes_the_csv_and_refuses_a_bad_band() {
    let dir = std::env::temp_dir().join(format!("dtras-frf-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let out = dir.join("frf.csv");
    let scenario = common::asset("scenarios/frf_pitch.toml");
    let ok = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .arg("frf")
        .arg(&scenario)
        .args(["--axis", "pitch", "--out"])
        .arg(&out)
        .output()
        .expect("dtras runs");
    let stdout = String::from_utf8_lossy(&ok.stdout);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(stdout.contains("phase margin"), "{stdout}");
    assert!(stdout.contains("coherence > 0.9"), "{stdout}");
    let csv = std::fs::read_to_string(&out).expect("csv written");
    assert_eq!(
        csv.lines().next(),
        Some("freq_hz,mag_db,phase_deg,coherence,model_mag_db,model_phase_deg")
    );
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .arg("frf")
        .arg(&scenario)
        .args(["--f0-hz", "3", "--f1-hz", "1", "--out"])
        .arg(dir.join("bad.csv"))
        .output()
        .expect("dtras runs");
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("chirp.f1_hz"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!dir.join("bad.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `dtras frf --recording DIR` measures a recorded session that ran the chirp (as a rig
/// session is measured): recorded with `dtras sim --record`, it gives the simulated
/// measurement's rows to the telemetry file's precision; `--figures` writes the Bode figure
/// (magnitude, phase, coherence) as an SVG holding those series, and a PNG.
#[test]
fn a_recorded_chirp_session_measures_like_the_simulation_and_the_bode_figure_is_written() {
    let dir = tempfile::tempdir().expect("tmp");
    let scenario = common::asset("scenarios/frf_pitch.toml");
    let dtras = |args: &[&std::ffi::OsStr]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
            .args(args)
            .output()
            .expect("dtras runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        o
    };
    let p = |x: &Path| x.as_os_str().to_owned();
    let s = |x: &str| std::ffi::OsString::from(x);
    let session = dir.path().join("session");
    dtras(&[&s("sim"), &p(&scenario), &s("--record"), &p(&session)]);
    let (sim_csv, rec_csv, figs) = (
        dir.path().join("sim.csv"),
        dir.path().join("rec.csv"),
        dir.path().join("figs"),
    );
    dtras(&[&s("frf"), &p(&scenario), &s("--out"), &p(&sim_csv)]);
    dtras(&[
        &s("frf"),
        &s("--recording"),
        &p(&session),
        &s("--out"),
        &p(&rec_csv),
        &s("--figures"),
        &p(&figs),
    ]);
    let rows = |f: &Path| -> Vec<Vec<f64>> {
        std::fs::read_to_string(f)
            .expect("csv")
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
            .collect()
    };
    let (a, b) = (rows(&sim_csv), rows(&rec_csv));
    assert_eq!(a.len(), b.len(), "the same bins");
    let mut coherent = 0;
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x[0], y[0], "frequency");
        if x[3] > 0.9 {
            coherent += 1;
            assert!(
                (x[1] - y[1]).abs() < 0.05,
                "{} Hz: {} vs {} dB",
                x[0],
                x[1],
                y[1]
            );
            assert!(
                (x[2] - y[2]).abs() < 0.5,
                "{} Hz: {} vs {}°",
                x[0],
                x[2],
                y[2]
            );
            assert!(
                (x[4] - y[4]).abs() < 0.05,
                "model {} Hz: {} vs {} dB",
                x[0],
                x[4],
                y[4]
            );
        }
    }
    assert!(coherent > 20, "{coherent} coherent bins");
    let svg = std::fs::read_to_string(figs.join("frf.svg")).expect("svg written");
    let doc = roxmltree::Document::parse(&svg).expect("the SVG parses");
    let text: String = doc
        .descendants()
        .filter(roxmltree::Node::is_text)
        .filter_map(|n| n.text())
        .collect::<Vec<_>>()
        .join(" ");
    for label in [
        "|H|",
        "phase of H",
        "coherence γ²",
        "linearised model",
        "frequency [Hz]",
    ] {
        assert!(text.contains(label), "`{label}` in the figure's text");
    }
    assert!(
        std::fs::metadata(figs.join("frf.png"))
            .expect("png written")
            .len()
            > 10_000,
        "a 300-dpi PNG"
    );
    // A session without a chirp is refused with one line saying so.
    let plain = dir.path().join("plain");
    dtras(&[
        &s("sim"),
        &p(&common::asset("scenarios/step_cfsf.toml")),
        &s("--record"),
        &p(&plain),
    ]);
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args([
            s("frf"),
            s("--recording"),
            p(&plain),
            s("--out"),
            p(&dir.path().join("x.csv")),
        ])
        .output()
        .expect("dtras runs");
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("no [chirp]"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

/// A live chirp on the simulation (the Frequency tab's Run live): refused while the motors are
/// stopped, applied on the simulation clock once armed (the reference moves from its start,
/// not before), ended by the E-stop for good, and gone by itself after its sweep.
#[test]
fn a_live_chirp_on_the_simulation_is_refused_stopped_runs_on_its_clock_and_ends() {
    use dtras::stage::Valid;
    let sc = frf_pitch();
    let hz = sc.file.rates.control_hz;
    let live = |start_s: f64| {
        let mut c = sc.file.chirp.clone().expect("scenario chirp");
        c.amplitude_deg = Some(1.0);
        c.duration_s = 2.0;
        c.start_s = start_s;
        Some(Box::new(Valid::<Chirp>::new(c, hz).expect("valid")))
    };
    // Without the scenario's own chirp, so only the live one moves the reference.
    let mut sc_plain = sc.clone();
    sc_plain.file.chirp = None;
    let mut sim = Simulation::new(&sc_plain).expect("sim");
    let level = 35f64.to_radians();
    sim.apply(SimCommand::EmergencyStop).expect("e-stop");
    let err = sim
        .apply(SimCommand::SetLiveChirp(live(0.5)))
        .expect_err("refused while stopped");
    assert!(err.to_string().contains("arm before a chirp"), "{err}");
    assert!(sim.live_chirp().is_none());
    sim.apply(SimCommand::Arm).expect("arm");
    sim.apply(SimCommand::SetLiveChirp(live(0.5)))
        .expect("runs");
    let mut moved = false;
    while sim.time_s() < 1.0 {
        let r = sim.step();
        let off = (r.reference.theta_rad - level).abs() > 1e-12;
        assert!(
            r.t_s >= 0.5 || !off,
            "nothing before its start (t = {})",
            r.t_s
        );
        moved |= off;
    }
    assert!(moved, "the reference swept");
    sim.apply(SimCommand::EmergencyStop).expect("e-stop");
    assert!(sim.live_chirp().is_none(), "the E-stop ended it");
    sim.apply(SimCommand::Arm).expect("arm");
    assert!(
        (sim.step().reference.theta_rad - level).abs() < 1e-12,
        "it does not resume on arming"
    );
    // Another runs to its end and is dropped there.
    let t = sim.time_s();
    sim.apply(SimCommand::SetLiveChirp(live(t + 0.1)))
        .expect("runs");
    while sim.time_s() < t + 2.2 {
        sim.step();
    }
    assert!(sim.live_chirp().is_none(), "gone after its sweep");
}
