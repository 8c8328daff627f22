//! The rerun log (issue 8): an .rrd written by a short run is read back with rerun's own
//! decoder and holds the expected entity paths and row counts.

mod common;

use common::rrd::read_rrd;
use dtras::record::Event;
use dtras::rerun_log::{column_entity, RerunLogger, RerunTarget, BATCH_ROWS};
use dtras::scenario::Scenario;
use dtras::sim::telemetry::CSV_COLUMNS;
use dtras::sim::Simulation;

fn short_default(duration_s: f64) -> Scenario {
    let mut sc = Scenario::load(&common::asset("scenarios/default.toml")).expect("default");
    sc.file.duration_s = duration_s;
    sc
}

#[test]
fn an_rrd_of_a_short_run_reads_back_with_every_column_the_rig_and_the_events() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.rrd");
    let sc = short_default(1.3);
    let mut sim = Simulation::new(&sc).unwrap();
    let mut log = RerunLogger::open(&RerunTarget::Save(path.clone()), &sc, "test run").unwrap();
    let mut n = 0usize;
    while !sim.finished() {
        let r = sim.step();
        log.record(&r).unwrap();
        n += 1;
        if n == 100 {
            log.event(&Event {
                t_s: r.t_s,
                row: n as u64,
                kind: "set_controller".into(),
                detail: serde_json::json!({"cfsf.yaw.k_p_per_s": [1.8, 2.0]}),
            })
            .unwrap();
        }
    }
    // Not a multiple of the batch: the last partial batch must be sent by finish().
    assert_ne!(
        n % BATCH_ROWS,
        0,
        "pick a duration that leaves a partial batch"
    );
    assert_eq!(log.finish().unwrap(), n as u64);

    let c = read_rrd(&path);
    for col in &CSV_COLUMNS[1..] {
        let e = format!("/{}", column_entity(col));
        assert_eq!(c.rows.get(&e), Some(&n), "rows of {e}");
        assert_eq!(c.is_static.get(&e), Some(&false), "{e} is temporal");
    }
    for e in [
        "/rig/yaw",
        "/rig/yaw/pitch",
        "/reference/yaw",
        "/reference/yaw/pitch",
    ] {
        assert_eq!(c.rows.get(e), Some(&n), "transform rows of {e}");
    }
    for e in [
        "/rig/stand/plates",
        "/rig/stand/column",
        "/rig/yaw/pitch/beams",
        "/rig/yaw/pitch/units",
        "/rig/yaw/pitch/pitch_props",
        "/rig/yaw/pitch/yaw_props",
        "/reference/yaw/pitch/beams",
        "/fuzzy/pitch/positive_motor",
        "/fuzzy/pitch/negative_motor",
        "/fuzzy/yaw/positive_motor",
        "/fuzzy/yaw/negative_motor",
    ] {
        assert_eq!(
            c.is_static.get(e),
            Some(&true),
            "{e} is logged once, static"
        );
    }
    assert_eq!(c.rows.get("/events"), Some(&1), "one text event");
    let dt_ns = (1e9 / sc.file.rates.control_hz).round() as i64;
    let (lo, hi) = c.sim_time_ns.expect("a sim_time timeline");
    assert_eq!(lo, 0, "first row at t = 0");
    assert!(
        (hi - (1.3e9 as i64)).abs() <= dt_ns && hi == (n as i64 - 1) * dt_ns,
        "last row at the end of the run: {hi} ns"
    );
}

#[test]
fn the_sim_command_writes_an_rrd_into_the_session_folder() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("short.toml");
    let text = std::fs::read_to_string(common::asset("scenarios/default.toml"))
        .unwrap()
        .replace("duration_s = 10.0", "duration_s = 0.6");
    std::fs::write(
        &scenario,
        text.replace("../", &format!("{}/", common::asset("").display())),
    )
    .unwrap();
    let session = dir.path().join("session");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["sim"])
        .arg(&scenario)
        .arg("--record")
        .arg(&session)
        .arg("--rrd")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = read_rrd(&session.join(dtras::rerun_log::SESSION_RRD_FILE));
    let csv = std::fs::read_to_string(session.join(dtras::record::TELEMETRY_FILE)).unwrap();
    let n = csv.lines().count() - 1;
    assert!(n > 0);
    assert_eq!(c.rows.get("/telemetry/pitch/theta_deg"), Some(&n));
    assert_eq!(c.rows.get("/events"), Some(&2), "run_start and run_end");
}

#[test]
fn bad_rerun_targets_are_refused_with_what_is_accepted() {
    assert_eq!("spawn".parse::<RerunTarget>(), Ok(RerunTarget::Spawn));
    assert_eq!(
        "connect".parse::<RerunTarget>(),
        Ok(RerunTarget::Connect(None))
    );
    assert_eq!(
        "connect=rerun+http://10.0.0.2:9876/proxy".parse::<RerunTarget>(),
        Ok(RerunTarget::Connect(Some(
            "rerun+http://10.0.0.2:9876/proxy".into()
        )))
    );
    assert_eq!(
        "save=a/b.rrd".parse::<RerunTarget>(),
        Ok(RerunTarget::Save("a/b.rrd".into()))
    );
    for bad in ["", "save", "save=", "connect=", "spwan", "file=x.rrd"] {
        let e = bad.parse::<RerunTarget>().unwrap_err();
        assert!(
            e.contains("save") || e.contains("connect"),
            "`{bad}` gives a useful error: {e}"
        );
    }
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["sim", "x.toml", "--rerun", "spwan"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("spawn, connect[=ADDR] or save=FILE"), "{err}");
}

#[test]
fn the_emulator_logs_its_plant_to_rerun_without_reference_or_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("rig.rrd");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args([
            "emulate",
            "--telemetry-hz",
            "100",
            "--duration-s",
            "1.0",
            "--rerun",
        ])
        .arg(format!("save={}", rrd.display()))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = read_rrd(&rrd);
    let n = c
        .rows
        .get("/telemetry/pitch/theta_deg")
        .copied()
        .unwrap_or(0);
    // One plant record per telemetry tick (100 Hz for about a second of wall time; no client
    // needed: the plant runs either way).
    assert!((80..=130).contains(&n), "{n} rows in about 1 s at 100 Hz");
    assert_eq!(c.rows.get("/telemetry/motors/duty/duty_down_pct"), Some(&n));
    assert_eq!(c.rows.get("/rig/yaw/pitch"), Some(&n));
    assert!(c
        .rows
        .keys()
        .all(|e| !e.contains("/est_") && !e.contains("/ref_")));
    assert!(
        !c.rows.contains_key("/reference/yaw"),
        "no ghost without a reference"
    );
    assert_eq!(c.rows.get("/events"), Some(&1), "emulator_start");
    let err = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["emulate", "--duration-s=-1"])
        .output()
        .unwrap();
    assert!(!err.status.success());
    assert!(String::from_utf8_lossy(&err.stderr).contains("--duration-s"));
}
