//! Integration tests of the simulation core (issue 2): energy, statics against Table 3.4,
//! determinism, identification reproducing the shipped parameters, and bad input.

mod common;

use common::{asset, default_params, scenario_from};
use dtras::model::dynamics::Torques;
use dtras::model::identification;
use dtras::model::{Model, PlantState, RigState};
use dtras::propulsion::{MotorCommand, PerMotor};
use dtras::scenario::Scenario;
use dtras::sim::{Simulation, TelemetryWriter};
use std::process::Command;

#[test]
fn energy_is_conserved_without_friction_input_and_cables() {
    let mut p = default_params();
    p.k_p.value = 0.0;
    p.k_y.value = 0.0;
    p.k_c_theta.value = 0.0;
    p.k_c_psi.value = 0.0;
    let m = Model::from_params(&p, false);
    let mut s = PlantState {
        body: RigState {
            theta_rad: 30f64.to_radians(),
            theta_rate_rad_s: 0.0,
            psi_rad: 0.0,
            psi_rate_rad_s: 1.0,
        },
        motor_rad_s: PerMotor::splat(0.0),
    };
    let cmd = MotorCommand::default();
    let e0 = m.energy_j(&s.body);
    let mut worst: f64 = 0.0;
    let mut theta_min = f64::INFINITY;
    for _ in 0..10_000 {
        s = m.rk4_step(&s, &cmd, &Torques::default(), 1e-3);
        worst = worst.max(((m.energy_j(&s.body) - e0) / e0).abs());
        theta_min = theta_min.min(s.body.theta_rad);
    }
    assert!(worst < 1e-6, "relative energy drift {worst:e}");
    // The motion is not trivial: pitch swings and yaw rate changes with J_ψ(θ).
    assert!(
        theta_min < 25f64.to_radians(),
        "pitch did not move: min {theta_min}"
    );
}

#[test]
fn thesis_exact_form_does_not_conserve_energy() {
    // The thesis's printed equations (D constant, missing Coriolis) break conservation
    // (SPEC §2): the switch must really change the model.
    let mut p = default_params();
    p.k_p.value = 0.0;
    p.k_y.value = 0.0;
    p.k_c_theta.value = 0.0;
    p.k_c_psi.value = 0.0;
    let m = Model::from_params(&p, true);
    let mut s = PlantState {
        body: RigState {
            theta_rad: 30f64.to_radians(),
            psi_rate_rad_s: 1.0,
            ..Default::default()
        },
        motor_rad_s: PerMotor::splat(0.0),
    };
    let e0 = m.energy_j(&s.body);
    for _ in 0..2_000 {
        s = m.rk4_step(&s, &MotorCommand::default(), &Torques::default(), 1e-3);
    }
    assert!(((m.energy_j(&s.body) - e0) / e0).abs() > 1e-3);
}

#[test]
fn pitch_stop_holds_the_beam_at_85_degrees() {
    let p = default_params();
    let m = Model::from_params(&p, false);
    let mut s = PlantState {
        body: RigState {
            theta_rad: 80f64.to_radians(),
            theta_rate_rad_s: 3.0,
            ..Default::default()
        },
        motor_rad_s: PerMotor::splat(0.0),
    };
    // Full down-motor thrust pushes into the upper stop.
    let cmd = m.propulsion.command(&dtras::propulsion::MotorDuties {
        down: 74.0,
        up: 0.0,
        left: 0.0,
        right: 0.0,
    });
    s.motor_rad_s = cmd.w_ss_rad_s;
    for _ in 0..3000 {
        s = m.rk4_step(&s, &cmd, &Torques::default(), 1e-3);
        assert!(s.body.theta_rad <= p.theta_max.value + 1e-12);
    }
    assert_eq!(s.body.theta_rad, p.theta_max.value);
    assert_eq!(s.body.theta_rate_rad_s, 0.0);
    // Released (motor off), gravity pulls it away from the stop.
    let off = MotorCommand::default();
    s.motor_rad_s = PerMotor::splat(0.0);
    for _ in 0..500 {
        s = m.rk4_step(&s, &off, &Torques::default(), 1e-3);
    }
    assert!(s.body.theta_rad < p.theta_max.value - 0.01);
}

fn open_loop_scenario(up: f64, down: f64, theta0_deg: f64, seed: u64, duration_s: f64) -> Scenario {
    scenario_from(&format!(
        r#"
name = "static row"
params = "../params/default.toml"
duration_s = {duration_s}
seed = {seed}
[initial]
theta_deg = {theta0_deg}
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

#[test]
fn every_table_3_4_row_settles_within_its_fit_residual() {
    let p = default_params();
    let rep = p
        .identification
        .clone()
        .expect("default params carry the identification report");
    let t = dtras::files::Table::read(
        &asset("data/table_3_4_pitch_vs_pwm.csv"),
        &["pwm_up_pct", "pwm_down_pct", "pitch_deg"],
    )
    .expect("table");
    let (cu, cd, cp) = (
        t.col("pwm_up_pct"),
        t.col("pwm_down_pct"),
        t.col("pitch_deg"),
    );
    // SPEC §11: reading B (row 11, whose angle repeats row 10's, dropped) fits best.
    assert_eq!(rep.excluded_rows, vec![11], "reading used: {}", rep.reading);
    assert!(
        rep.angle_residual_rms_deg <= 1.5,
        "Table 3.4 angle RMS {} > 1.5°",
        rep.angle_residual_rms_deg
    );
    assert_eq!(
        rep.readings.len(),
        3,
        "both readings of SPEC §11 and the old one"
    );
    for (i, row) in t.rows.iter().enumerate() {
        if rep.excluded_rows.contains(&(i + 1)) {
            continue;
        }
        // A reading may read a row with another up duty.
        let up = rep
            .reread_rows
            .iter()
            .position(|r| *r == i + 1)
            .map_or(row[cu], |k| rep.reread_pwm_up_pct[k]);
        let sc = open_loop_scenario(up, row[cd], row[cp], 1, 60.0);
        let mut sim = Simulation::new(&sc).expect("sim");
        let recs = sim.run_collect();
        let tail = &recs[recs.len() - 200..];
        let theta_deg = tail
            .iter()
            .map(|r| r.truth.theta_rad.to_degrees())
            .sum::<f64>()
            / tail.len() as f64;
        let moving = tail
            .iter()
            .map(|r| r.truth.theta_rate_rad_s.abs())
            .fold(0.0, f64::max);
        assert!(moving < 1e-3, "row {} still moving ({moving} rad/s)", i + 1);
        let err = theta_deg - row[cp];
        let allowed = rep.angle_residual_deg[i].abs() + 0.05;
        assert!(
            (err - rep.angle_residual_deg[i]).abs() < 0.05 && err.abs() <= allowed,
            "row {}: simulated {theta_deg:.3}°, measured {}°, fit residual {:.3}°",
            i + 1,
            row[cp],
            rep.angle_residual_deg[i]
        );
    }
}

#[test]
fn identify_on_the_thesis_tables_reproduces_the_shipped_default_parameters() {
    let id = identification::identify(
        &asset("data/table_3_2_static_thrust.csv"),
        &asset("data/table_3_4_pitch_vs_pwm.csv"),
    )
    .expect("identify");
    let shipped = std::fs::read_to_string(asset("params/default.toml")).expect("read default");
    assert_eq!(
        id.params.to_toml_string(),
        shipped,
        "assets/params/default.toml is stale: rerun `dtras identify` (README)"
    );
    // Every parameter records provenance and unit.
    for (name, q) in id.params.scalars() {
        assert!(
            !q.unit.is_empty() && !q.source.is_empty(),
            "{name} lacks unit or source"
        );
    }
}

fn csv_bytes(sc: &Scenario) -> Vec<u8> {
    let mut sim = Simulation::new(sc).expect("sim");
    let mut w = TelemetryWriter::new(Vec::new()).expect("writer");
    sim.run(|r| w.write(r).expect("write"));
    w.into_inner().expect("bytes")
}

#[test]
fn same_seed_gives_identical_bytes_and_another_seed_other_noise() {
    let a = csv_bytes(&open_loop_scenario(51.5, 52.0, 0.0, 7, 3.0));
    let b = csv_bytes(&open_loop_scenario(51.5, 52.0, 0.0, 7, 3.0));
    assert_eq!(a, b);
    let c = csv_bytes(&open_loop_scenario(51.5, 52.0, 0.0, 8, 3.0));
    assert_ne!(a, c);
    // The difference is sensor noise, not the plant: true-state columns agree.
    let col = |bytes: &[u8], name: &str| -> Vec<String> {
        let text = std::str::from_utf8(bytes).expect("utf8");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let i = header.iter().position(|h| *h == name).expect("column");
        lines
            .map(|l| l.split(',').nth(i).expect("field").to_string())
            .collect()
    };
    assert_eq!(col(&a, "theta_deg"), col(&c, "theta_deg"));
    assert_ne!(col(&a, "gyro_y_dps"), col(&c, "gyro_y_dps"));
}

#[test]
fn csv_header_names_every_column_with_a_unit() {
    let units = [
        "_s", "_deg", "_dps", "_dps2", "_mps2", "_ut", "_counts", "_pct", "_n", "_rpm", "_a",
        "_count", "_fresh", "armed", "_sigma", "_sigma2", "_code",
    ];
    for c in dtras::sim::CSV_COLUMNS {
        assert!(
            units.iter().any(|u| c.ends_with(u)),
            "column {c} has no unit suffix"
        );
    }
}

const GOOD: &str = r#"name = "ok"
params = "../params/default.toml"
duration_s = 1.0
[rates]
plant_hz = 1000.0
"#;

fn err_of(text: &str) -> String {
    Scenario::from_toml_str(text, &asset("scenarios/broken.toml"))
        .expect_err("must be rejected")
        .to_string()
}

#[test]
fn good_scenario_parses() {
    scenario_from(GOOD);
}

#[test]
fn unknown_field_is_rejected_with_file_line_and_field() {
    let e = err_of(&GOOD.replace("plant_hz = 1000.0", "plant_hz = 1000.0\nplnt_hz = 5.0"));
    assert!(e.contains("broken.toml:6"), "{e}");
    assert!(e.contains("plnt_hz"), "{e}");
}

#[test]
fn wrong_type_is_rejected_with_file_line_and_field() {
    let e = err_of(&GOOD.replace("duration_s = 1.0", "duration_s = \"long\""));
    assert!(
        e.contains("broken.toml:3") && e.contains("duration_s"),
        "{e}"
    );
}

#[test]
fn negative_rate_is_rejected_with_file_line_and_field() {
    let e = err_of(&GOOD.replace("plant_hz = 1000.0", "plant_hz = -1000.0"));
    assert!(
        e.contains("broken.toml:5") && e.contains("rates.plant_hz"),
        "{e}"
    );
}

#[test]
fn non_finite_number_is_rejected_with_file_line_and_field() {
    let e = err_of(&GOOD.replace(
        "duration_s = 1.0",
        "duration_s = 1.0\n[initial]\ntheta_deg = nan",
    ));
    assert!(
        e.contains("broken.toml:5") && e.contains("initial.theta_deg"),
        "{e}"
    );
}

#[test]
fn missing_parameter_file_is_rejected_naming_it() {
    let e = err_of(&GOOD.replace("../params/default.toml", "../params/nope.toml"));
    assert!(
        e.contains("broken.toml:2") && e.contains("params") && e.contains("nope.toml"),
        "{e}"
    );
}

#[test]
fn cli_rejects_a_broken_scenario_and_writes_no_output() {
    let dir = tempfile::tempdir().expect("tmp");
    let sc = dir.path().join("bad.toml");
    std::fs::write(
        &sc,
        GOOD.replace(
            "../params/default.toml",
            &asset("params/default.toml").display().to_string(),
        )
        .replace("plant_hz = 1000.0", "plant_hz = inf"),
    )
    .expect("write");
    let out = dir.path().join("run.csv");
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["sim"])
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run dtras");
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("bad.toml:5") && stderr.contains("rates.plant_hz"),
        "{stderr}"
    );
    assert!(!out.exists(), "partial output left behind");
    assert_eq!(
        std::fs::read_dir(dir.path()).expect("ls").count(),
        1,
        "stray files"
    );
}

#[test]
fn cli_sim_writes_csv_and_metrics_json() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("run.csv");
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["sim"])
        .arg(asset("scenarios/open_loop_level.toml"))
        .arg("--out")
        .arg(&out)
        .arg("--metrics")
        .output()
        .expect("run dtras");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_slice(&o.stdout).expect("metrics JSON on stdout");
    assert!(json["metrics"]["axes"]
        .as_array()
        .is_some_and(|a| a.len() == 4));
    let text = std::fs::read_to_string(&out).expect("csv");
    assert_eq!(text.lines().count(), 1 + 2001);
}

#[test]
fn identify_cli_rejects_a_bad_table_naming_file_line_and_column() {
    let dir = tempfile::tempdir().expect("tmp");
    let bad = dir.path().join("thrust.csv");
    let mut text =
        std::fs::read_to_string(asset("data/table_3_2_static_thrust.csv")).expect("read");
    text = text.replacen("-0.1726", "oops", 1);
    std::fs::write(&bad, text).expect("write");
    let out = dir.path().join("p.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["identify", "--thrust"])
        .arg(&bad)
        .arg("--static")
        .arg(asset("data/table_3_4_pitch_vs_pwm.csv"))
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run");
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("thrust.csv:4") && stderr.contains("force_n"),
        "{stderr}"
    );
    assert!(!out.exists());
}

// Whole messages, pinned (issue 12): each names file, line and field where known and says
// its cause once.

/// `dtras sim FILE`'s stderr.
fn sim_stderr(scenario: &std::path::Path) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .arg("sim")
        .arg(scenario)
        .output()
        .expect("run dtras");
    assert!(!o.status.success());
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn issue_12_missing_scenario_file_is_one_line_with_its_cause_once() {
    let dir = tempfile::tempdir().expect("tmp");
    let sc = dir.path().join("missing.toml");
    let p = sc.display();
    assert_eq!(
        sim_stderr(&sc),
        format!(
            "error: loading scenario {p}: {p}: cannot read: No such file or directory (os error 2)\n"
        )
    );
}

#[test]
fn issue_12_missing_parameter_file_names_it_and_the_scenario_key_once() {
    let dir = tempfile::tempdir().expect("tmp");
    let sc = dir.path().join("s.toml");
    std::fs::write(&sc, GOOD.replace("../params/default.toml", "nope.toml")).expect("write");
    let (s, p) = (sc.display(), dir.path().join("nope.toml"));
    let p = p.display();
    assert_eq!(
        sim_stderr(&sc),
        format!(
            "error: loading scenario {s}: {p}: cannot read: No such file or directory \
             (os error 2) (named by `params` in {s}:2)\n"
        )
    );
}

#[test]
fn issue_12_bad_field_message_names_file_line_field_and_value() {
    let e = err_of(&GOOD.replace("plant_hz = 1000.0", "plant_hz = -1000.0"));
    let p = asset("scenarios/broken.toml");
    assert_eq!(
        e,
        format!(
            "{}:5: field `rates.plant_hz`: must be a rate > 0 Hz, got -1000",
            p.display()
        )
    );
}

#[test]
fn issue_12_truncated_toml_reports_its_line_and_end_of_file_without_a_field() {
    let e = err_of("name = \"ok\"\nparams = \"../params/default.toml\"\nduration_s =");
    let p = asset("scenarios/broken.toml");
    assert_eq!(
        e,
        format!(
            "{}:3: not valid TOML: unexpected end of file (string values must be quoted, expected literal string)",
            p.display()
        )
    );
}

/// Issue 12: the log and session readers say a missing file's cause once (they used to carry
/// the OS error both in their message and as its source, so `{:#}` printed it twice).
#[test]
fn issue_12_a_missing_log_or_session_file_says_its_cause_once() {
    let dir = tempfile::tempdir().expect("tmp");
    let log = dir.path().join("nope.csv");
    let e = dtras::sim::replay::read_log(&log).expect_err("missing");
    let whole = format!("{:#}", anyhow::Error::from(e));
    assert_eq!(
        whole,
        format!(
            "{}: cannot read: No such file or directory (os error 2)",
            log.display()
        )
    );
    // A session folder whose session.json is unreadable JSON: file, line, why, once.
    let s = dir.path().join("s");
    std::fs::create_dir(&s).expect("dir");
    let sc = std::fs::read_to_string(common::asset("scenarios/default.toml")).expect("scenario");
    let params = common::asset("params/default.toml");
    let sc = sc.replace("../params/default.toml", &params.display().to_string());
    std::fs::write(s.join("scenario.toml"), sc).expect("write");
    std::fs::write(s.join("telemetry.csv"), dtras::sim::CSV_COLUMNS.join(",")).expect("write");
    std::fs::write(s.join("session.json"), "{\n  \"format\": oops\n}\n").expect("write");
    let e = dtras::record::Session::open(&s).expect_err("bad json");
    let whole = format!("{:#}", anyhow::Error::from(e));
    let want = format!("{}:2: ", s.join("session.json").display());
    assert!(whole.starts_with(&want), "{whole}");
    assert_eq!(whole.matches("expected").count(), 1, "{whole}");
}

/// The rest angle the rig tests start from (`common::REST_THETA_DEG`, also `rig_still.toml`'s
/// `[initial]`) is the model's: with the motors idle the beam stays there. A regenerated
/// parameter file that moves it fails here, naming the new angle.
#[test]
fn the_rig_tests_rest_angle_is_the_models_idle_equilibrium() {
    let sc = open_loop_scenario(0.0, 0.0, common::REST_THETA_DEG, 1, 20.0);
    let recs = Simulation::new(&sc).expect("sim").run_collect();
    let last = recs.last().expect("records").truth.theta_rad.to_degrees();
    let span = recs
        .iter()
        .map(|r| r.truth.theta_rad.to_degrees())
        .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    assert!(
        (last - common::REST_THETA_DEG).abs() < 0.01 && span.1 - span.0 < 0.02,
        "the idle beam settles at {last:.4}°, not {}° (span {span:?}): update REST_THETA_DEG and the scenarios that start at rest",
        common::REST_THETA_DEG
    );
    let still = Scenario::load(&asset("scenarios/rig_still.toml")).expect("rig_still");
    assert_eq!(still.file.initial.theta_deg, common::REST_THETA_DEG);
}
