//! Integration tests of the experiment library (issue 12): the thesis's Table 5.1 ordering
//! reproduced by our simulation, and sweeps and fuzzy surfaces refusing bad input before
//! doing any work.

mod common;

use common::asset;
use dtras::control::ControllerKind;
use dtras::estimation::EstimatorKind;
use dtras::experiments::thesis_tables::{self, Experiment, ThesisTable};
use dtras::trajectory::Axis;
use std::path::Path;
use std::process::Command;

/// Controllers of the thesis's Table 5.1 (it has no LQR rows).
const THESIS_CONTROLLERS: [ControllerKind; 3] = [
    ControllerKind::Cfsf,
    ControllerKind::Pid,
    ControllerKind::Fuzzy,
];

/// The controllers sorted by increasing value of `key`.
fn order_by(mut rows: Vec<(ControllerKind, f64)>) -> Vec<ControllerKind> {
    rows.sort_by(|a, b| a.1.total_cmp(&b.1));
    rows.into_iter().map(|(k, _)| k).collect()
}

/// Thesis claim checked (Table 5.1, docs/table_5_1.md): on each axis, with the KF and with
/// the EKF in the loop, the controllers rank the same by step overshoot — pitch:
/// PID < CFSF < fuzzy (8.2/7.7 < 14.5/12.8 < 50/46 %), yaw: CFSF < PID < fuzzy
/// (1.4/1.3 < 13.2/12.3 < 19.3/20.1 %). The ranking is read from the thesis CSV, not typed
/// in, and our simulation must reproduce it for all four (axis, estimator) pairs.
#[test]
fn table_5_1_overshoot_ranking_matches_the_thesis_on_both_axes_with_kf_and_ekf() {
    let thesis = ThesisTable::read(&asset("data/table_5_1_step_metrics.csv"), 3).expect("table");
    let dir = thesis_tables::shipped_scenarios();
    for axis in [Axis::Pitch, Axis::Yaw] {
        for est in [EstimatorKind::Kf, EstimatorKind::Ekf] {
            let axis_s = thesis_tables::axis_name(axis);
            let theirs = order_by(
                THESIS_CONTROLLERS
                    .iter()
                    .map(|k| {
                        let row = thesis
                            .row(&[axis_s, k.as_str(), est.as_str()])
                            .expect("thesis row");
                        (*k, row[0].parse::<f64>().expect("overshoot number"))
                    })
                    .collect(),
            );
            let xs: Vec<Experiment> = THESIS_CONTROLLERS
                .iter()
                .map(|k| Experiment {
                    controller: *k,
                    estimator: est,
                    axis,
                    noise_r: thesis_tables::NOMINAL_R,
                    noise_at_filter: false,
                })
                .collect();
            let outs = thesis_tables::run_experiments(&dir, &xs).expect("experiments run");
            let ours = order_by(
                xs.iter()
                    .zip(&outs)
                    .map(|(x, o)| (x.controller, o.step.expect("axis stepped").overshoot_pct))
                    .collect(),
            );
            assert_eq!(ours, theirs, "{axis_s} with {}: {outs:?}", est.as_str());
        }
    }
}

/// Run `dtras` with `args`; (success, stderr).
fn dtras(args: &[&str]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(args)
        .output()
        .expect("run dtras");
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn sweep_with_an_unknown_key_fails_before_any_run_in_one_line() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("sweep.csv");
    let sc = asset("scenarios/step_cfsf.toml");
    let (ok, stderr) = dtras(&[
        "sweep",
        sc.to_str().expect("utf-8 path"),
        "--random",
        "4",
        "--vary",
        "controller.cfsf.pitch_down.k_q_per_s=1..2",
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    assert!(!ok, "must exit non-zero");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with(
            "error: field `controller.cfsf.pitch_down.k_q_per_s`: unknown setting: \
             `controller.cfsf.pitch_down` has no `k_q_per_s` (it has: "
        ),
        "{stderr}"
    );
    assert!(!out.exists(), "no output for a sweep that never ran");
}

#[test]
fn fuzzy_surface_refuses_a_huge_grid_with_one_clear_line() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("s.csv");
    let (ok, stderr) = dtras(&[
        "fuzzy",
        "surface",
        "--axis",
        "pitch",
        "--grid",
        "100000",
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    assert!(!ok);
    assert_eq!(
        stderr,
        "error: --grid: must be 2 ..= 1001 points per input, got 100000\n"
    );
    assert!(!out.exists());
}

/// SPEC §11 (settling time): Table 5.1 beside the thesis uses the thesis's convention, the
/// band about the final value; every row for which the thesis has a settling time has one of
/// ours in that column (about r, the fuzzy rows' steady-state error keeps them unsettled).
#[test]
fn table_5_1_beside_the_thesis_settles_every_row_the_thesis_has_a_number_for() {
    let dir = thesis_tables::shipped_scenarios();
    let xs = thesis_tables::table_5_1_experiments(&[EstimatorKind::Kf, EstimatorKind::Ekf]);
    let outs = thesis_tables::run_experiments(&dir, &xs).expect("experiments run");
    let thesis = ThesisTable::read(&asset("data/table_5_1_step_metrics.csv"), 3).expect("table");
    let md =
        thesis_tables::format_table_5_1(&xs, &outs, &thesis, thesis_tables::TableFormat::Markdown);
    let mut with_number = 0;
    for (x, o) in xs.iter().zip(&outs) {
        let key = [
            thesis_tables::axis_name(x.axis),
            x.controller.as_str(),
            x.estimator.as_str(),
        ];
        let Some(row) = thesis.row(&key) else {
            continue;
        };
        if row[2].parse::<f64>().is_err() {
            continue;
        }
        with_number += 1;
        let s = o.step.expect("axis stepped");
        assert!(
            s.settling_time_final_s.is_some(),
            "{key:?}: not settled about the final value ({s:?})"
        );
        // The printed row: its settling column (the thesis convention) holds our number.
        let line = md
            .lines()
            .find(|l| l.starts_with(&format!("| {} | {} | {} |", key[0], key[1], key[2])))
            .expect("row printed");
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let ours: f64 = cells[6]
            .split(" / ")
            .next()
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("settling cell of {line}"));
        assert!(
            (ours - s.settling_time_final_s.unwrap_or(f64::NAN)).abs() < 0.006,
            "{line}"
        );
    }
    assert_eq!(with_number, 12, "thesis rows with a settling time");
}

/// SPEC §11 (fuzzy): with ė = ẏ − ṙ and the shipped defaults, the fuzzy rows of Table 5.1
/// come within 2× of the thesis's overshoot, peak time, settling time (about the final value)
/// and steady-state error, on both axes, with the KF and with the EKF in the loop.
#[test]
fn table_5_1_fuzzy_rows_are_within_twice_the_thesis_on_every_metric() {
    let thesis = ThesisTable::read(&asset("data/table_5_1_step_metrics.csv"), 3).expect("table");
    let dir = thesis_tables::shipped_scenarios();
    let xs: Vec<Experiment> =
        thesis_tables::table_5_1_experiments(&[EstimatorKind::Kf, EstimatorKind::Ekf])
            .into_iter()
            .filter(|x| x.controller == ControllerKind::Fuzzy)
            .collect();
    assert_eq!(xs.len(), 4, "pitch and yaw, KF and EKF");
    let outs = thesis_tables::run_experiments(&dir, &xs).expect("experiments run");
    for (x, o) in xs.iter().zip(&outs) {
        let key = [
            thesis_tables::axis_name(x.axis),
            x.controller.as_str(),
            x.estimator.as_str(),
        ];
        let row = thesis.row(&key).expect("thesis row");
        let s = o.step.expect("axis stepped");
        let ours = [
            s.overshoot_pct,
            s.peak_time_s,
            s.settling_time_final_s.unwrap_or(f64::INFINITY),
            s.steady_state_error_deg,
        ];
        for (i, name) in [
            "overshoot",
            "peak time",
            "settling time",
            "steady-state error",
        ]
        .iter()
        .enumerate()
        {
            let theirs: f64 = row[i].parse().expect("thesis number");
            let ratio = ours[i] / theirs;
            assert!(
                (0.5..=2.0).contains(&ratio),
                "{key:?} {name}: ours {:.3} vs thesis {theirs} (×{ratio:.2})",
                ours[i]
            );
        }
    }
}

/// SPEC §11 (Table 5.2): with R the only measurement noise, the filter's R matched to it and
/// 16 seeds per level, the post-transient ISE rises with R for every controller and axis.
/// Yaw CFSF rises only with its yaw cable compensation (docs/table_5_2.md).
#[test]
fn table_5_2_ise_rises_with_r_for_every_controller_and_axis() {
    let dir = thesis_tables::shipped_scenarios();
    let rising = [
        (Axis::Pitch, ControllerKind::Cfsf),
        (Axis::Yaw, ControllerKind::Cfsf),
        (Axis::Pitch, ControllerKind::Pid),
        (Axis::Pitch, ControllerKind::Fuzzy),
        (Axis::Pitch, ControllerKind::Lqr),
        (Axis::Yaw, ControllerKind::Pid),
        (Axis::Yaw, ControllerKind::Fuzzy),
        (Axis::Yaw, ControllerKind::Lqr),
    ];
    let xs: Vec<Experiment> = thesis_tables::noise_sweep_experiments(EstimatorKind::Ekf)
        .into_iter()
        .filter(|x| rising.contains(&(x.axis, x.controller)))
        .collect();
    assert_eq!(xs.len(), rising.len() * thesis_tables::NOISE_LEVELS.len());
    let outs = thesis_tables::run_experiments(&dir, &xs).expect("experiments run");
    for (axis, controller) in rising {
        let ise: Vec<(f64, f64)> = xs
            .iter()
            .zip(&outs)
            .filter(|(x, _)| (x.axis, x.controller) == (axis, controller))
            .map(|(x, o)| (x.noise_r, o.ise_post_transient))
            .collect();
        assert_eq!(ise.len(), thesis_tables::NOISE_LEVELS.len());
        for w in ise.windows(2) {
            assert!(
                w[1].0 > w[0].0 && w[1].1 > w[0].1,
                "{axis:?} {}: ISE {:?}",
                controller.as_str(),
                ise
            );
        }
    }
}

/// Issue 14 item 7: `--shard i/n` on `sweep`, `montecarlo` and `tune --evaluate` runs a contiguous block of the
/// runs with their global indices and seeds; the shards' CSVs concatenated in order are byte
/// for byte the unsharded CSV.
#[test]
fn sharded_sweeps_and_monte_carlo_concatenate_to_the_unsharded_csv() {
    let dir = tempfile::tempdir().expect("tmp");
    let sc = asset("scenarios/step_cfsf.toml");
    let sc = sc.to_str().expect("utf-8");
    // The tuner's check of a tuned table on fresh draws (`tune --evaluate`) shards the same way.
    let tuned = dir.path().join("tuned.toml");
    let tuned_s = tuned.to_str().expect("utf-8");
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args([
            "tune",
            sc,
            "--controller",
            "cfsf",
            "--draws",
            "2",
            "--max-iters",
            "2",
        ])
        .args(["--fresh-draws", "2", "--out", tuned_s])
        .output()
        .expect("runs");
    assert!(
        o.status.success(),
        "tune: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    for (cmd, args) in [
        (
            "tune",
            vec![
                "--controller",
                "cfsf",
                "--evaluate",
                tuned_s,
                "--fresh-draws",
                "7",
            ],
        ),
        (
            "sweep",
            vec![
                "--random",
                "7",
                "--vary",
                "params.k_p=0.5..2",
                "--seed",
                "4",
            ],
        ),
        (
            "montecarlo",
            vec!["--draws", "7", "--spread-pct", "20", "--seed", "4"],
        ),
    ] {
        let run = |shard: Option<&str>, out: &Path| {
            let mut a = vec![cmd, sc];
            a.extend(&args);
            let out_s = out.to_str().expect("utf-8").to_string();
            a.extend([if cmd == "tune" { "--csv" } else { "--out" }, &out_s]);
            if let Some(s) = shard {
                a.extend(["--shard", s]);
            }
            let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
                .args(&a)
                .output()
                .expect("runs");
            assert!(
                o.status.success(),
                "{cmd}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            std::fs::read_to_string(out).expect("written")
        };
        let all = run(None, &dir.path().join(format!("{cmd}.csv")));
        assert_eq!(all.lines().count(), 1 + 7, "{cmd}: header and 7 runs");
        if cmd == "tune" {
            assert!(
                all.starts_with("run,params.")
                    && all
                        .lines()
                        .next()
                        .is_some_and(|h| h.ends_with(",seed,cost_before,cost_after")),
                "{all}"
            );
        }
        let mut cat = String::new();
        for i in 1..=3 {
            let part = run(
                Some(&format!("{i}/3")),
                &dir.path().join(format!("{cmd}_{i}.csv")),
            );
            assert_eq!(
                part.lines().next().is_some_and(|l| l.starts_with("run,")),
                i == 1
            );
            cat.push_str(&part);
        }
        assert_eq!(cat, all, "{cmd}: shards concatenate to the whole");
    }
}

/// Issue 14 item 6: `dtras montecarlo` draws the default parameters within the spread, gives
/// every draw its own seed, and writes a histogram of every metric as SVG and PNG.
#[test]
fn monte_carlo_writes_its_draws_and_a_histogram_per_metric() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("mc.csv");
    let figs = dir.path().join("figs");
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args([
            "montecarlo",
            asset("scenarios/step_cfsf.toml").to_str().expect("utf-8"),
            "--draws",
            "6",
            "--out",
            out.to_str().expect("utf-8"),
            "--figures",
            figs.to_str().expect("utf-8"),
        ])
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).expect("csv");
    let header: Vec<&str> = text.lines().next().expect("header").split(',').collect();
    for p in [
        "params.k_p",
        "params.k_y",
        "params.k_c_theta",
        "params.k_c_psi",
        "params.tau_m",
        "seed",
    ] {
        assert!(header.contains(&p), "{p} in {header:?}");
    }
    let seed_col = header.iter().position(|h| *h == "seed").expect("seed");
    let seeds: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(seed_col).expect("cell"))
        .collect();
    assert_eq!(
        seeds,
        ["1", "2", "3", "4", "5", "6"],
        "the scenario's seed + the draw"
    );
    for l in text.lines().skip(1) {
        let k_p: f64 = l.split(',').nth(1).expect("k_p").parse().expect("number");
        assert!((0.9..=1.1).contains(&k_p), "{k_p} within ±10 %");
        assert!(l.ends_with(','), "no error: {l}");
    }
    let svg = std::fs::read_to_string(figs.join("montecarlo.svg")).expect("svg");
    let doc = roxmltree::Document::parse(&svg).expect("parses");
    let titles: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .map(str::trim)
        .collect();
    for m in [
        "pitch_overshoot_pct",
        "yaw_settling_time_s",
        "control_effort",
    ] {
        assert!(titles.contains(&m), "a histogram of {m}");
    }
    assert!(figs.join("montecarlo.png").exists());
}

/// Issue 14 item 4 (command line): `dtras tune` lowers the robust cost, reports the fresh-draw
/// comparison and writes a `[controller]` table that a scenario accepts; a wrong controller is
/// one line.
#[test]
fn tune_writes_a_controller_table_the_scenario_accepts() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("tuned.toml");
    let sc = asset("scenarios/step_cfsf.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args([
            "tune",
            sc.to_str().expect("utf-8"),
            "--controller",
            "cfsf",
            "--draws",
            "2",
            "--max-iters",
            "4",
            "--fresh-draws",
            "2",
            "--out",
            out.to_str().expect("utf-8"),
        ])
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = String::from_utf8_lossy(&o.stdout);
    assert!(
        report.contains("| controller.cfsf.yaw.k_v_per_s |"),
        "{report}"
    );
    assert!(report.contains("fresh draws"), "{report}");
    // The table replaces the scenario's [controller] and the scenario still loads.
    let table = std::fs::read_to_string(&out).expect("written");
    let text = std::fs::read_to_string(&sc).expect("scenario");
    let head = &text[..text.find("[controller]").expect("a controller table")];
    let tail = text[text.find("[estimator]").expect("an estimator table")..].to_string();
    let merged = dir.path().join("merged.toml");
    let head = head.replace("../params/", &format!("{}/", asset("params").display()));
    std::fs::write(&merged, format!("{head}{table}\n{tail}")).expect("write");
    let s = dtras::scenario::Scenario::load(&merged).expect("the tuned scenario loads");
    assert_eq!(s.file.controller.kind, ControllerKind::Cfsf);
    let o = Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(["tune", sc.to_str().expect("utf-8"), "--controller", "nope"])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.trim().lines().count() == 1,
        "{err}"
    );
}

// Sharded runs through a real scheduler (item 7): `deploy/slurm/single-node.sh` brings up a
// one-node Slurm (munged, slurmctld, slurmd started by hand under a work folder), runs
// `dtras montecarlo` as a 4-task array job plus its afterok merge job, and compares the merged
// CSV with an unsharded run byte for byte (docs/scaling.md). It needs root and Debian's
// `slurm-wlm` and `munge`; CI installs them (.ci/run), so there it runs. Elsewhere it prints
// one line saying what is missing and passes: the script itself would install the packages,
// which a test must not do behind one's back. The script stops the daemons it started, on
// success and on failure.
/// Why the single-node Slurm cannot run here, if it cannot.
fn slurm_missing() -> Option<String> {
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !root {
        return Some(
            "the single-node Slurm test skipped: it needs root (it starts daemons)".into(),
        );
    }
    let absent: Vec<&str> = ["slurmctld", "slurmd", "munged", "sbatch", "munge"]
        .into_iter()
        .filter(|tool| {
            !Command::new("sh")
                .args(["-c", &format!("command -v {tool}")])
                .stdout(std::process::Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        })
        .collect();
    (!absent.is_empty()).then(|| {
        format!(
            "the single-node Slurm test skipped: {} not installed \
             (`apt-get install --no-install-recommends slurm-wlm munge`)",
            absent.join(", ")
        )
    })
}

#[test]
fn a_four_task_slurm_array_merges_to_the_unsharded_monte_carlo_csv() {
    if let Some(why) = slurm_missing() {
        eprintln!("{why}");
        return;
    }
    let work = tempfile::tempdir().expect("work folder");
    let out = Command::new("bash")
        .arg(common::root().join("deploy/slurm/single-node.sh"))
        .env("DTRAS_BIN", env!("CARGO_BIN_EXE_dtras"))
        .env("DTRAS_SCENARIO", common::asset("scenarios/step_cfsf.toml"))
        .env("DTRAS_DRAWS", "8")
        .env("DTRAS_SHARDS", "4")
        .env("WORK", work.path())
        .env("TIMEOUT_S", "300")
        .output()
        .expect("run single-node.sh");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && stdout.contains("PASS: 4 Slurm array tasks merged = unsharded run"),
        "single-node.sh failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    // The merged CSV is really there: a header and one row per draw.
    let merged = std::fs::read_to_string(work.path().join("out/montecarlo.csv")).expect("merged");
    assert_eq!(merged.lines().count(), 1 + 8, "{merged}");
    let unsharded = std::fs::read_to_string(work.path().join("unsharded.csv")).expect("unsharded");
    assert_eq!(merged, unsharded);
}
