//! Recording tests (issue 8): session folders, incremental CSV that survives a kill.

mod common;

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
