//! Q and R from data (issue 14 item 5): the consistency statistics and the maximum-likelihood
//! fit of R on a simulated recording whose measurement noise is known.
//!
//! The recording: `estimators_sine` (open loop, so the sensors do not depend on the
//! estimator) for 12 s with a noiseless IMU, and white noise of known variance R_true added to
//! the fused measurement z = [θ, θ̇, ψ, ψ̇] at the filter's input (`[sensors]
//! fused_noise_r_diag_deg2`, SPEC §11: that variance is what R means). The replay re-adds the
//! same noise stream (the scenario's seed), so the filter sees white measurement noise of
//! variance R_true on top of the small error of the IMU pipeline itself.

use dtras::estimation::consistency::{self, ConsistencyConfig, Verdict};
use dtras::estimation::EstimatorKind;
use dtras::experiments::qr_fit::{self, NoiseEntry, QrFitError, QrFitSpec};
use dtras::scenario::Scenario;
use dtras::sim::replay::{
    context_from_scenario, parse_log, ReplayOptions, ReplaySetup, TelemetryLog,
};
use dtras::sim::{Simulation, TelemetryWriter};
use std::path::{Path, PathBuf};

/// The measurement noise of the recording [deg², (deg/s)², deg², (deg/s)²].
const R_TRUE: [f64; 4] = [0.1, 2.5, 0.15, 3.0];

fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenarios")
        .join(name)
}

/// `estimators_sine` shortened to `duration_s`, with absolute paths (so the text can be
/// written anywhere), a noiseless IMU and fused-measurement noise `R_TRUE`.
fn scenario_text(duration_s: f64) -> String {
    let text = std::fs::read_to_string(scenario_path("estimators_sine.toml")).expect("read");
    let noise = R_TRUE.map(|v| v.to_string()).join(", ");
    format!(
        "{}\n[sensors]\nfused_noise_r_diag_deg2 = [{noise}]\n\n[sensors.imu]\nnoise_scale = 0.0\n",
        text.replace("duration_s = 30.0", &format!("duration_s = {duration_s}"))
            .replace(
                "../params/",
                &format!("{}/", scenario_path("../params").display())
            )
            .replace(
                "csv = \"estimators_sine_duties.csv\"",
                &format!(
                    "csv = \"{}\"",
                    scenario_path("estimators_sine_duties.csv").display()
                ),
            )
    )
}

fn scenario(duration_s: f64) -> Scenario {
    Scenario::from_toml_str(&scenario_text(duration_s), &scenario_path("qr_fit.toml"))
        .expect("valid scenario")
}

/// The telemetry CSV of a run of `sc`, as `dtras sim --out` writes it.
fn recording_csv(sc: &Scenario) -> String {
    let recs = Simulation::new(sc).expect("builds").run_collect();
    let mut w = TelemetryWriter::new(Vec::new()).expect("header");
    for r in &recs {
        w.write(r).expect("row");
    }
    String::from_utf8(w.into_inner().expect("flush")).expect("utf8")
}

fn recording(sc: &Scenario) -> TelemetryLog {
    parse_log(&recording_csv(sc), Path::new("run.csv")).expect("parses")
}

/// A replay of the recording with the EKF and filter R `r`, set up as `dtras replay
/// --scenario` does.
fn setup(sc: &Scenario, r: [f64; 4]) -> ReplaySetup {
    let mut section = sc.file.estimator.clone();
    section.kind = EstimatorKind::Ekf;
    section.ekf.r_diag_deg2 = r;
    ReplaySetup {
        section,
        ctx: context_from_scenario(sc),
        options: ReplayOptions {
            dt_s: Some(1.0 / sc.file.rates.control_hz),
            ..Default::default()
        },
        pre_roll: None,
    }
}

#[test]
fn with_matched_noise_the_nis_is_consistent_and_its_mean_near_the_measurement_dimension() {
    let sc = scenario(12.0);
    let log = recording(&sc);
    let (_, r) =
        qr_fit::replay_consistency(&log, &setup(&sc, R_TRUE), &ConsistencyConfig::default())
            .expect("judged");
    eprintln!(
        "matched: mean NIS {:.3} bounds {:?}, outside {:.3}, channels {:?}",
        r.mean_nis,
        r.mean_bounds,
        r.outside_fraction,
        r.channels.map(|c| (
            c.mean_normalised_sq,
            c.outside_two_sigma,
            c.lag1_autocorrelation
        ))
    );
    assert_eq!(r.dim, 4);
    assert!(r.updates > 1000, "{} updates", r.updates);
    assert_eq!(r.verdict, Verdict::Consistent, "mean NIS {}", r.mean_nis);
    assert!((r.mean_nis - 4.0).abs() < 0.3, "mean NIS {}", r.mean_nis);
    for c in &r.channels {
        assert_eq!(c.verdict, Verdict::Consistent, "{c:?}");
        assert!((c.outside_two_sigma - 0.0455).abs() < 0.02, "{c:?}");
    }
    assert!(
        (r.outside_fraction - 0.05).abs() < 0.02,
        "{}",
        r.outside_fraction
    );
}

#[test]
fn with_r_ten_times_too_small_the_verdict_is_too_tight() {
    let sc = scenario(12.0);
    let log = recording(&sc);
    let (_, r) = qr_fit::replay_consistency(
        &log,
        &setup(&sc, R_TRUE.map(|v| v / 10.0)),
        &ConsistencyConfig::default(),
    )
    .expect("judged");
    eprintln!("R/10: mean NIS {:.3}", r.mean_nis);
    assert_eq!(r.verdict, Verdict::TooTight);
    assert!(r.mean_nis > 20.0, "{}", r.mean_nis);
    assert!(r.channels.iter().all(|c| c.verdict == Verdict::TooTight));
    let (_, loose) = qr_fit::replay_consistency(
        &log,
        &setup(&sc, R_TRUE.map(|v| v * 10.0)),
        &ConsistencyConfig::default(),
    )
    .expect("judged");
    assert_eq!(loose.verdict, Verdict::TooLoose, "{}", loose.mean_nis);
}

#[test]
fn issue_14_fitted_r_comes_within_20_percent_of_the_recordings_noise() {
    let sc = scenario(12.0);
    let log = recording(&sc);
    // Wrong by a factor of 10 both ways: the angles' R too small, the rates' too large.
    let start = [
        R_TRUE[0] / 10.0,
        R_TRUE[1] * 10.0,
        R_TRUE[2] / 10.0,
        R_TRUE[3] * 10.0,
    ];
    let t0 = std::time::Instant::now();
    let fit = qr_fit::fit_qr(&log, &setup(&sc, start), &QrFitSpec::default()).expect("fits");
    eprintln!(
        "fit in {:.2} s, {} evaluations: {:?}; NLL {} → {}; NIS {} → {}",
        t0.elapsed().as_secs_f64(),
        fit.evaluations,
        fit.entries,
        fit.nll_initial,
        fit.nll_fitted,
        fit.before.mean_nis,
        fit.after.mean_nis
    );
    assert_eq!(fit.entries.len(), 4);
    for (e, truth) in fit.entries.iter().zip(R_TRUE) {
        let rel = e.fitted / truth - 1.0;
        assert!(
            rel.abs() < 0.2,
            "{}: fitted {} vs {truth} ({:+.1} %)",
            e.entry,
            e.fitted,
            100.0 * rel
        );
        assert!(e.identified(), "{e:?}");
    }
    assert_eq!(
        fit.fitted.q_diag_deg2, fit.initial.q_diag_deg2,
        "Q is not fitted by default"
    );
    assert!(fit.nll_fitted < fit.nll_initial);
    assert_ne!(fit.before.verdict, Verdict::Consistent);
    assert_eq!(
        fit.after.verdict,
        Verdict::Consistent,
        "{}",
        fit.after.mean_nis
    );
}

#[test]
fn the_same_log_gives_the_same_fit_bit_for_bit() {
    let sc = scenario(4.0);
    let log = recording(&sc);
    let spec = QrFitSpec {
        entries: vec![NoiseEntry::R_ALL[0], NoiseEntry::R_ALL[3]],
        max_iters: 40,
        ..Default::default()
    };
    let s = setup(&sc, [0.02, 0.5, 0.03, 0.6]);
    let a = qr_fit::fit_qr(&log, &s, &spec).expect("fits");
    let b = qr_fit::fit_qr(&log, &s, &spec).expect("fits again");
    assert_eq!(a, b);
    assert_eq!(
        a.fitted.r_diag_deg2[1], 0.5,
        "entries not chosen keep their value"
    );
}

#[test]
fn an_estimator_without_updates_or_a_log_without_imu_samples_is_refused_clearly() {
    let sc = scenario(1.0);
    let mut log = recording(&sc);
    let mut s = setup(&sc, R_TRUE);
    s.section.kind = EstimatorKind::Complementary;
    let e = qr_fit::fit_qr(&log, &s, &QrFitSpec::default()).unwrap_err();
    assert!(
        matches!(
            e,
            QrFitError::NotKalman {
                kind: "complementary"
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("kf, ekf or ukf"), "{e}");
    for row in &mut log.rows {
        row.imu = None;
    }
    let e = qr_fit::replay_consistency(&log, &setup(&sc, R_TRUE), &ConsistencyConfig::default())
        .unwrap_err();
    assert!(matches!(e, QrFitError::NoImuSamples), "{e}");
    let e = qr_fit::fit_qr(
        &recording(&sc),
        &setup(&sc, R_TRUE),
        &QrFitSpec {
            entries: Vec::new(),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, QrFitError::NothingToFit), "{e}");
}

#[test]
fn the_telemetry_carries_the_nis_and_it_reads_back_for_the_consistency_view() {
    let sc = scenario(2.0);
    let text = recording_csv(&sc);
    let recs = dtras::sim::replay::parse_records(&text, Path::new("run.csv")).expect("records");
    let updates: Vec<_> = recs
        .iter()
        .filter_map(|r| r.estimate.update.as_ref().map(|u| (r.t_s, u)))
        .collect();
    assert!(updates.len() > 150);
    assert!(updates.iter().all(|(_, u)| u.nis.is_some_and(|v| v > 0.0)));
    let r = consistency::analyse(updates, &ConsistencyConfig::default()).expect("judged");
    // The in-loop EKF runs the scenario's R (thesis eq. 3.83), far below the noise added.
    assert_eq!(r.verdict, Verdict::TooTight, "{}", r.mean_nis);
    assert_eq!(r.nll, None, "√det S is not in the file");
}

#[test]
fn dtras_replay_prints_consistency_writes_its_csv_and_fits_r() {
    let dir = tempfile::tempdir().expect("tempdir");
    let sc_path = dir.path().join("noisy.toml");
    std::fs::write(&sc_path, scenario_text(4.0)).expect("write scenario");
    let log = dir.path().join("run.csv");
    std::fs::write(&log, recording_csv(&scenario(4.0))).expect("write log");
    let bin = env!("CARGO_BIN_EXE_dtras");
    let path = |p: &Path| p.to_str().expect("utf8").to_string();
    // `dtras replay LOG --estimator ekf --scenario S` with `extra` flags.
    let replay = |extra: &[&str]| {
        std::process::Command::new(bin)
            .args([
                "replay",
                &path(&log),
                "--estimator",
                "ekf",
                "--scenario",
                &path(&sc_path),
            ])
            .args(extra)
            .output()
            .expect("runs")
    };
    let cons = dir.path().join("cons.csv");
    let out = replay(&["--consistency", "--consistency-out", &path(&cons)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("Q/R too tight (NIS too high)"), "{err}");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(json["consistency"]["verdict"], "too_tight");
    let csv = std::fs::read_to_string(&cons).expect("csv");
    let header = csv.lines().next().expect("header");
    assert!(header.starts_with("t_s,nis,nis_lo,nis_hi,"), "{header}");
    assert!(header.contains("two_sigma_psi_rate_dps"), "{header}");
    assert_eq!(
        csv.lines().count() - 1,
        json["consistency"]["updates"].as_u64().expect("count") as usize
    );

    let fitted = dir.path().join("fitted.toml");
    let out = replay(&[
        "--fit-qr",
        "--max-iters",
        "150",
        "--fit-out",
        &path(&fitted),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("| R dθ/dt | (°/s)² |"), "{err}");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(
        json["consistency"]["after"]["verdict"], "consistent",
        "{json}"
    );
    let table: toml::Value =
        toml::from_str(&std::fs::read_to_string(&fitted).expect("toml")).expect("valid TOML");
    let section: dtras::estimation::EstimatorSection = table["estimator"]
        .clone()
        .try_into()
        .expect("an [estimator] table");
    assert_eq!(section.kind, EstimatorKind::Ekf);
    for (v, t) in section.ekf.r_diag_deg2.iter().zip(R_TRUE) {
        assert!((v / t - 1.0).abs() < 0.3, "{v} vs {t}");
    }

    // Bad input: one line naming what is wrong.
    for (args, expect) in [
        (
            vec!["--estimator", "complementary", "--consistency"],
            "estimator `complementary` makes no measurement updates",
        ),
        (
            vec!["--estimator", "ekf", "--consistency", "--window", "0"],
            "window must be 1 to",
        ),
        (
            vec!["--estimator", "ekf", "--fit-qr", "--fit-entries", "r_phi"],
            "`r_phi` is not a Q/R entry",
        ),
    ] {
        let out = std::process::Command::new(bin)
            .args(["replay", &path(&log)])
            .args(&args)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
    let no_imu = dir.path().join("no_imu.csv");
    let text = std::fs::read_to_string(&log).expect("log");
    let cut: Vec<String> = text
        .lines()
        .map(|l| {
            l.split(',')
                .filter(|c| !c.starts_with("gyro_"))
                .collect::<Vec<_>>()
                .join(",")
        })
        .take(1)
        .collect();
    std::fs::write(&no_imu, format!("{}\n", cut[0])).expect("write");
    let out = std::process::Command::new(bin)
        .args([
            "replay",
            &path(&no_imu),
            "--estimator",
            "ekf",
            "--consistency",
        ])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("no_imu.csv:1: missing column `gyro_x_dps`"),
        "{err}"
    );
}
