//! Dynamic identification from recordings (issue 14 item 3): synthetic sessions recorded the
//! way `dtras sim --record` records them, from parameter files perturbed away from the
//! shipped defaults, are fitted from the defaults; every fitted value must come back within
//! its reported 2σ, closer to the truth than it started, with a σ small enough to mean
//! something. The sensor noise the fit sees is the encoders' quantisation (the recording's
//! IMU noise reaches it through the closed loop's duties). The sessions are sine tracking
//! runs: a beam that keeps moving makes the quantisation error close to white, which the σ
//! assumes (docs/identification.md: on long still stretches it is not, and a level
//! parameter's σ means little there).

mod common;

use dtras::experiments::identify::{self, DynamicFitSpec};
use dtras::model::ParamSet;
use dtras::record::{fit_input, Recorder};
use dtras::scenario::Scenario;
use dtras::sim::Simulation;
use std::path::{Path, PathBuf};

/// Write `params` into `dir` and a scenario using it from `body`; load the scenario.
fn scenario_with(dir: &Path, params: &ParamSet, body: &str) -> Scenario {
    let pp = dir.join("truth.toml");
    std::fs::write(&pp, params.to_toml_string()).expect("write params");
    let text = format!(
        "name = \"synthetic\"\nparams = \"{}\"\nseed = 5\n{body}",
        pp.display()
    );
    let sp = dir.join("scenario.toml");
    std::fs::write(&sp, text).expect("write scenario");
    Scenario::load(&sp).expect("scenario loads")
}

/// Run `sc` and record it into `dir` (the library path of `dtras sim --record`).
fn record(sc: &Scenario, dir: &Path) -> PathBuf {
    let mut rec = Recorder::create(dir, sc).expect("recorder");
    let mut sim = Simulation::new(sc).expect("sim");
    while !sim.finished() {
        rec.record(&sim.step()).expect("row");
    }
    rec.finish().expect("finish");
    dir.to_path_buf()
}

/// CFSF pitch tracking a 20° sine at 4 rad/s from the idle rest angle, 3 s.
const PITCH_SINE: &str = r#"
duration_s = 3.0
[rates]
plant_hz = 1000.0
imu_hz = 110.0
control_hz = 200.0
[initial]
theta_deg = -11.2133
[trajectory.pitch]
type = "sine"
amplitude_deg = 20.0
omega_rad_s = 4.0
[controller]
kind = "cfsf"
[estimator]
kind = "ekf"
"#;

/// CFSF yaw tracking a sine of `amplitude_deg` at `omega_rad_s`, pitch held level, 3 s.
fn yaw_sine(amplitude_deg: f64, omega_rad_s: f64) -> String {
    format!(
        r#"
duration_s = 3.0
[rates]
plant_hz = 1000.0
imu_hz = 110.0
control_hz = 200.0
[trajectory.yaw]
type = "sine"
amplitude_deg = {amplitude_deg}
omega_rad_s = {omega_rad_s}
[controller]
kind = "cfsf"
[estimator]
kind = "ekf"
"#
    )
}

/// Fit `spec` to the recordings, print the report and its time, and require every parameter
/// identifiable.
fn fit_all_identifiable(
    recs: &[identify::Recording],
    start: &ParamSet,
    spec: &DynamicFitSpec,
) -> identify::DynamicFit {
    let t0 = std::time::Instant::now();
    let fit = identify::fit(recs, start, spec).expect("fit");
    eprintln!(
        "{}fit took {:?}",
        identify::outcome::report(&fit),
        t0.elapsed()
    );
    assert!(
        fit.not_identifiable.is_empty(),
        "{:?}",
        fit.not_identifiable
    );
    fit
}

/// Check each fitted value against the truth: within 2σ, closer than the start, σ below
/// `max_rel` of the value.
fn assert_recovered(fit: &identify::DynamicFit, truth: &[(&str, f64)], max_rel: f64) {
    for (name, t) in truth {
        let v = fit
            .fitted
            .iter()
            .find(|v| v.name == *name)
            .unwrap_or_else(|| panic!("{name} not fitted: {:?}", fit.not_identifiable));
        let sd = v.std.expect("σ");
        let err = (v.value - t).abs();
        assert!(
            err <= 2.0 * sd,
            "{name}: fitted {} vs truth {t}: off by {err:.3e} > 2σ = {:.3e}",
            v.value,
            2.0 * sd
        );
        assert!(
            err < (v.start - t).abs(),
            "{name}: the fit ({}) is not closer to the truth ({t}) than the start ({})",
            v.value,
            v.start
        );
        assert!(
            sd < max_rel * t.abs(),
            "{name}: σ {sd:.3e} is not below {max_rel} of {t}"
        );
    }
}

#[test]
fn pitch_friction_motor_lag_inertia_and_esc_offset_are_recovered_within_two_sigma() {
    let tmp = tempfile::tempdir().expect("tmp");
    let start = common::default_params();
    let mut truth = start.clone();
    truth.k_p.value *= 1.5;
    truth.tau_m.value = 0.07;
    truth
        .scalar_mut("inertia_scale_theta")
        .expect("scale")
        .value = 1.2;
    truth.motors.down.esc_zero_duty_pct = 49.2;
    let sc = scenario_with(tmp.path(), &truth, PITCH_SINE);
    let dir = record(&sc, &tmp.path().join("pitch_sine"));
    let rec = fit_input::recording(&dir).expect("session reads");
    let spec = DynamicFitSpec {
        fit: vec![
            "k_p".into(),
            "tau_m".into(),
            "inertia_scale_theta".into(),
            "motors.down.esc_zero_duty_pct".into(),
        ],
        ..DynamicFitSpec::default()
    };
    let fit = fit_all_identifiable(std::slice::from_ref(&rec), &start, &spec);
    assert_recovered(
        &fit,
        &[
            ("k_p", truth.k_p.value),
            ("tau_m", 0.07),
            ("inertia_scale_theta", 1.2),
            ("motors.down.esc_zero_duty_pct", 49.2),
        ],
        0.05,
    );
    assert!(fit.warnings.is_empty(), "{:?}", fit.warnings);
    // The yaw axis did not move: it stays out of the residual.
    assert_eq!(fit.residuals.len(), 1);
    assert_eq!(fit.residuals[0].axis, "pitch");
    assert!(fit.residuals[0].rms_deg < fit.residuals[0].start_rms_deg);
}

#[test]
fn yaw_friction_inertia_and_cable_spring_are_recovered_from_two_sessions() {
    let tmp = tempfile::tempdir().expect("tmp");
    let start = common::default_params();
    let mut truth = start.clone();
    truth.k_y.value *= 0.6;
    truth.scalar_mut("inertia_scale_psi").expect("scale").value = 0.85;
    truth.k_c_psi.value = 0.004;
    let mut recs = Vec::new();
    for (name, amplitude, omega) in [("yaw_fast", 30.0, 3.0), ("yaw_slow", 20.0, 2.0)] {
        let d = tmp.path().join(name);
        std::fs::create_dir_all(&d).expect("dir");
        let sc = scenario_with(&d, &truth, &yaw_sine(amplitude, omega));
        recs.push(fit_input::recording(&record(&sc, &d.join(name))).expect("reads"));
    }
    let spec = DynamicFitSpec {
        fit: vec!["k_y".into(), "inertia_scale_psi".into(), "k_c_psi".into()],
        ..DynamicFitSpec::default()
    };
    let fit = fit_all_identifiable(&recs, &start, &spec);
    assert!(fit.warnings.is_empty(), "{:?}", fit.warnings);
    assert_recovered(
        &fit,
        &[
            ("k_y", truth.k_y.value),
            ("inertia_scale_psi", 0.85),
            ("k_c_psi", 0.004),
        ],
        0.05,
    );
    // Both sessions' yaw axes are in the fit.
    assert_eq!(fit.residuals.iter().filter(|r| r.axis == "yaw").count(), 2);
}

#[test]
fn a_yaw_parameter_is_not_identifiable_from_a_pitch_session_and_says_so() {
    let tmp = tempfile::tempdir().expect("tmp");
    let start = common::default_params();
    let sc = scenario_with(tmp.path(), &start, &PITCH_SINE.replace("3.0", "1.5"));
    let rec = fit_input::recording(&record(&sc, &tmp.path().join("p"))).expect("reads");
    let spec = DynamicFitSpec {
        fit: vec!["k_p".into(), "k_y".into()],
        ..DynamicFitSpec::default()
    };
    let fit = identify::fit(std::slice::from_ref(&rec), &start, &spec).expect("fit");
    assert_eq!(fit.fitted.len(), 1);
    assert_eq!(fit.fitted[0].name, "k_p");
    assert_eq!(fit.not_identifiable.len(), 1);
    assert_eq!(fit.not_identifiable[0].0, "k_y");
    let report = identify::outcome::report(&fit);
    let warning: Vec<&str> = report
        .lines()
        .filter(|l| l.starts_with("warning:"))
        .collect();
    assert_eq!(warning.len(), 1, "{report}");
    assert!(
        warning[0].contains("`k_y` is not identifiable from these sessions"),
        "{report}"
    );
    // Kept at the start value, listed in the file.
    assert_eq!(fit.params.k_y, start.k_y);
    let d = fit.params.dynamic_identification.as_ref().expect("report");
    assert_eq!(d.not_identifiable, ["k_y"]);
    // A session with nothing the fit can use is refused.
    let only_yaw = DynamicFitSpec {
        fit: vec!["k_y".into()],
        ..DynamicFitSpec::default()
    };
    let e = identify::fit(std::slice::from_ref(&rec), &start, &only_yaw).expect_err("nothing");
    assert!(e.to_string().starts_with("nothing to fit"), "{e}");
}

/// The app's progress and Cancel: reports count every evaluation once and the best Σr² falls
/// below the start's; watching changes nothing in the result; a cancel stops the fit within
/// the evaluations already under way and says so.
#[test]
fn a_watched_fit_reports_progress_gives_the_same_fit_and_stops_when_cancelled() {
    use dtras::experiments::identify::{FitProgress, IdentifyError};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Mutex;
    let tmp = tempfile::tempdir().expect("tmp");
    let start = common::default_params();
    let rec = fit_input::recording(&common::pitch_sine_session(tmp.path())).expect("reads");
    let recs = std::slice::from_ref(&rec);
    let spec = DynamicFitSpec {
        fit: vec!["k_p".into(), "tau_m".into()],
        ..DynamicFitSpec::default()
    };
    let plain = identify::fit(recs, &start, &spec).expect("fit");
    let seen: Mutex<Vec<FitProgress>> = Mutex::new(Vec::new());
    let record_it = |p: &FitProgress| seen.lock().expect("lock").push(p.clone());
    let never = AtomicBool::new(false);
    let watched =
        identify::fit_with_progress(recs, &start, &spec, &record_it, &never).expect("fit");
    assert_eq!(watched, plain, "watching must not change the fit");
    let mut seen = seen.into_inner().expect("lock");
    assert!(seen.len() >= plain.evaluations, "{} reports", seen.len());
    // Jacobian columns report from parallel threads: order by count, then check.
    seen.sort_by_key(|p| p.evaluations);
    for (k, p) in seen.iter().enumerate() {
        assert_eq!(p.evaluations, k + 1, "every evaluation is counted once");
        assert!(p.best_ssr.is_finite() && p.best_ssr >= 0.0, "{p:?}");
        assert!(p.parameters >= 1 && p.parameters <= 2, "{p:?}");
    }
    let best_last = seen
        .iter()
        .map(|p| p.best_ssr)
        .fold(f64::INFINITY, f64::min);
    assert!(
        best_last < seen[0].best_ssr,
        "the fit improved on its start"
    );

    // Cancelled in the first identifiability check (evaluation 3 of its 4) and inside
    // Nelder–Mead (evaluation 30), where argmin would panic on an error from the cost.
    for at in [3, 30] {
        let cancel = AtomicBool::new(false);
        let count = std::sync::atomic::AtomicUsize::new(0);
        let stop = |p: &FitProgress| {
            count.fetch_max(p.evaluations, Ordering::Relaxed);
            if p.evaluations >= at {
                cancel.store(true, Ordering::Relaxed);
            }
        };
        let e = identify::fit_with_progress(recs, &start, &spec, &stop, &cancel)
            .expect_err("cancelled");
        assert!(matches!(e, IdentifyError::Cancelled), "at {at}: {e}");
        assert_eq!(e.to_string(), identify::CANCELLED);
        // At most the evaluations already running in parallel (one per Jacobian column) end.
        let n = count.load(Ordering::Relaxed);
        assert!(
            (at..at + 2 * spec.fit.len()).contains(&n),
            "at {at}: {n} evaluations ran"
        );
    }
}

#[test]
fn the_written_file_records_the_sessions_and_sigmas_and_the_same_input_gives_the_same_fit() {
    let tmp = tempfile::tempdir().expect("tmp");
    let start = common::default_params();
    let mut truth = start.clone();
    truth.k_p.value *= 1.3;
    let sc = scenario_with(tmp.path(), &truth, &PITCH_SINE.replace("3.0", "2.0"));
    let dir = record(&sc, &tmp.path().join("short_step"));
    let rec = fit_input::recording(&dir).expect("reads");
    let spec = DynamicFitSpec {
        fit: vec!["k_p".into()],
        ..DynamicFitSpec::default()
    };
    let a = identify::fit(std::slice::from_ref(&rec), &start, &spec).expect("fit");
    let b = identify::fit(std::slice::from_ref(&rec), &start, &spec).expect("fit");
    assert_eq!(a, b, "the same input must give the same fit");
    let text = a.params.to_toml_string();
    assert_eq!(text, b.params.to_toml_string());
    // The file loads, names the session and carries σ where the Monte-Carlo reads it.
    let path = tmp.path().join("fitted.toml");
    std::fs::write(&path, &text).expect("write");
    let p = ParamSet::load(&path).expect("the written file loads");
    assert_eq!(p.k_p.provenance, dtras::model::Provenance::Fitted);
    assert!(p.k_p.source.contains("short_step"), "{}", p.k_p.source);
    let sd = p.k_p.std.expect("σ in the file");
    assert_eq!(Some(sd), a.fitted[0].std);
    let d = p.dynamic_identification.expect("report section");
    assert_eq!(d.sessions, ["short_step"]);
    assert_eq!(d.fitted, ["k_p"]);
    assert_eq!(d.std, [sd]);
    // Not fitted: unchanged, no σ.
    assert_eq!(p.k_y, start.k_y);
    assert!(p.inertia_scale_theta.is_none());
    // The overlay CSV has a row per tick and the recorded and fitted columns.
    let mut csv = Vec::new();
    identify::overlay::write_overlay_csv(&mut csv, &a.overlay).expect("csv");
    let csv = String::from_utf8(csv).expect("utf8");
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("session,t_s,theta_recorded_deg,theta_start_deg,theta_fitted_deg,psi_recorded_deg,psi_start_deg,psi_fitted_deg")
    );
    assert_eq!(lines.count(), rec.len());
}

fn dtras(args: &[&str]) -> (bool, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(args)
        .output()
        .expect("run dtras");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_bad_fit_name_or_session_is_one_error_line_naming_it() {
    let tmp = tempfile::tempdir().expect("tmp");
    let sc = scenario_with(
        tmp.path(),
        &common::default_params(),
        &PITCH_SINE.replace("3.0", "0.5"),
    );
    let dir = record(&sc, &tmp.path().join("s"));
    let d = dir.to_str().expect("utf8");
    let one_line = |stderr: &str, what: &str| {
        let lines: Vec<&str> = stderr.lines().collect();
        assert_eq!(lines.len(), 1, "{stderr}");
        assert!(
            lines[0].starts_with("error: ") && lines[0].contains(what),
            "{stderr}"
        );
    };
    let (ok, _, err) = dtras(&["identify", "--dynamic", d, "--fit", "k_p,k_pp"]);
    assert!(!ok);
    one_line(&err, "unknown parameter `k_pp` in --fit (known: ");
    let (ok, _, err) = dtras(&["identify", "--dynamic", d, "--fit", "k_p,k_p"]);
    assert!(!ok);
    one_line(&err, "`k_p` appears twice");
    let missing = tmp.path().join("nope");
    let (ok, _, err) = dtras(&["identify", "--dynamic", missing.to_str().expect("utf8")]);
    assert!(!ok);
    one_line(&err, "nope: not a folder");

    // A telemetry file without an encoder column, and one with a non-finite duty.
    let tp = dir.join("telemetry.csv");
    let text = std::fs::read_to_string(&tp).expect("read");
    let broken = text.replacen("enc_pitch_counts", "enc_pitch", 1);
    std::fs::write(&tp, &broken).expect("write");
    let e = fit_input::recording(&dir)
        .expect_err("no column")
        .to_string();
    assert!(
        e.contains("telemetry.csv:1: field `enc_pitch_counts`: missing column"),
        "{e}"
    );
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let c = header
        .iter()
        .position(|h| *h == "duty_down_pct")
        .expect("duty");
    let mut cells: Vec<String> = lines[3].split(',').map(str::to_string).collect();
    cells[c] = "NaN".into();
    lines[3] = cells.join(",");
    std::fs::write(&tp, lines.join("\n") + "\n").expect("write");
    let (ok, _, err) = dtras(&["identify", "--dynamic", d]);
    assert!(!ok);
    one_line(
        &err,
        "telemetry.csv:4: field `duty_down_pct`: non-finite value `NaN`",
    );
}
