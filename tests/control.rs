//! Controllers in the closed loop (issue 4): step requirements, anti-windup, the thesis
//! pattern (SPEC §9), LQR stability, allocator invariants.

use dtras::control::cfsf::CfsfController;
use dtras::control::lqr::LqrDesign;
use dtras::control::{self, ControllerKind, ControllerSection, FEEDBACK_KINDS};
use dtras::estimation::{Estimate, EstimatorKind, EstimatorSection};
use dtras::experiments;
use dtras::metrics::StepMetrics;
use dtras::model::{Model, RigState};
use dtras::scenario::Scenario;
use dtras::sim;
use dtras::sim::LoopRecord;
use dtras::trajectory::{Axis, Disturbance, Reference, Trajectory};
use std::path::{Path, PathBuf};

/// The estimator in the loop for these tests (issue 4: "with the EKF in the loop").
const LOOP_ESTIMATOR: EstimatorKind = EstimatorKind::Ekf;

/// The estimator section of [`LOOP_ESTIMATOR`] with default settings (the truth oracle, if
/// chosen, reads the angles through the encoders).
fn loop_estimator() -> EstimatorSection {
    estimator(LOOP_ESTIMATOR)
}

fn estimator(kind: EstimatorKind) -> EstimatorSection {
    let mut e = EstimatorSection {
        kind,
        ..Default::default()
    };
    e.truth.quantize_encoders = true;
    e
}

fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenarios")
        .join(name)
}

/// The shipped step scenario of a controller, with one axis stepping and the other at 0°.
fn step_scenario(kind: ControllerKind, axis: Axis, final_deg: f64) -> Scenario {
    let mut sc = Scenario::load(&scenario_path(&format!("step_{}.toml", kind.as_str())))
        .expect("step scenario loads");
    sc.file.estimator = loop_estimator();
    let step = Trajectory::Step {
        initial_deg: 0.0,
        final_deg,
        at_s: 1.0,
    };
    let hold = Trajectory::Constant { value_deg: 0.0 };
    match axis {
        Axis::Pitch => {
            sc.file.trajectory.pitch = step;
            sc.file.trajectory.yaw = hold;
        }
        Axis::Yaw => {
            sc.file.trajectory.pitch = hold;
            sc.file.trajectory.yaw = step;
        }
    }
    sc
}

fn angle_deg(r: &LoopRecord, axis: Axis) -> f64 {
    match axis {
        Axis::Pitch => r.truth.theta_rad.to_degrees(),
        Axis::Yaw => r.truth.psi_rad.to_degrees(),
    }
}

fn step_of(sc: &Scenario, recs: &[LoopRecord], axis: Axis) -> StepMetrics {
    let m = experiments::scenario_metrics(sc, recs);
    *experiments::true_axis(&m, axis)
        .and_then(|a| a.steps.first())
        .expect("step metrics")
}

#[test]
fn each_controller_brings_a_20_deg_pitch_and_30_deg_yaw_step_within_2_deg_in_5_s_fuzzy_4() {
    for kind in FEEDBACK_KINDS {
        for (axis, target) in [(Axis::Pitch, 20.0), (Axis::Yaw, 30.0)] {
            let sc = step_scenario(kind, axis, target);
            let recs = sim::run_scenario(&sc).expect("runs");
            // Step at 1 s: from 6 s to the end (10 s) the angle stays within 2°. The fuzzy
            // controller's defaults reproduce Table 5.1's fuzzy rows (SPEC §11), whose
            // steady-state errors are 2.1–2.6°: its bound is 4°.
            let bound = if kind == ControllerKind::Fuzzy {
                4.0
            } else {
                2.0
            };
            let worst = recs
                .iter()
                .filter(|r| r.t_s >= 6.0)
                .map(|r| (angle_deg(r, axis) - target).abs())
                .fold(0.0, f64::max);
            assert!(
                worst <= bound,
                "{} {:?}: |error| reaches {worst:.2}° after 5 s",
                kind.as_str(),
                axis
            );
        }
    }
}

#[test]
#[ignore = "tuning aid: prints the step metrics of every controller"]
fn print_step_metrics() {
    for (axis, target) in [(Axis::Pitch, 20.0), (Axis::Yaw, 30.0)] {
        for kind in FEEDBACK_KINDS {
            let sc = step_scenario(kind, axis, target);
            let recs = sim::run_scenario(&sc).expect("runs");
            let m = step_of(&sc, &recs, axis);
            let end = recs
                .iter()
                .filter(|r| r.t_s >= 6.0)
                .map(|r| (angle_deg(r, axis) - target).abs())
                .fold(0.0, f64::max);
            println!(
                "{:?} {:6}: OS {:6.1} %  tp {:5.2} s  ts {:?}  sse {:5.2}°  worst after 5 s {:5.2}°",
                axis,
                kind.as_str(),
                m.overshoot_pct,
                m.peak_time_s,
                m.settling_time_s,
                m.steady_state_error_deg,
                end
            );
        }
    }
}

#[test]
fn pid_anti_windup_limits_overshoot_after_5_s_held_against_saturation() {
    // Held at −30° for 5 s with the reference at +30°: the down motor saturates at the
    // ceiling and a plain integrator would wind up. Then released.
    let run = |anti_windup: bool| {
        let mut sc = step_scenario(ControllerKind::Pid, Axis::Pitch, 30.0);
        sc.file.trajectory.pitch = Trajectory::Constant { value_deg: 30.0 };
        sc.file.initial.theta_deg = -30.0;
        sc.file.disturbance = vec![Disturbance::HoldRelease {
            axis: Axis::Pitch,
            angle_deg: -30.0,
            release_s: 5.0,
        }];
        sc.file.duration_s = 15.0;
        sc.file.controller.pid.anti_windup = anti_windup;
        // Encoder-quantised truth here, not the EKF: while the beam is held, the EKF's model
        // (which knows nothing of the holding hand) drags its estimate 10–55° away from the
        // held angle, and the test would measure that instead of the integrator.
        sc.file.estimator = estimator(EstimatorKind::Truth);
        let recs = sim::run_scenario(&sc).expect("runs");
        let saturated = recs
            .iter()
            .filter(|r| r.t_s > 2.0 && r.t_s < 5.0)
            .all(|r| r.duties.down >= sc.file.controller.duty_ceiling_pct - 1e-9);
        // Without anti-windup the hold drives the down motor into the ceiling (the windup
        // condition); with it, integral separation keeps the output below.
        assert!(
            saturated || anti_windup,
            "the hold must drive the down motor into the ceiling"
        );
        let peak = recs
            .iter()
            .filter(|r| r.t_s >= 5.0)
            .map(|r| angle_deg(r, Axis::Pitch))
            .fold(f64::NEG_INFINITY, f64::max);
        (peak - 30.0).max(0.0) / 60.0 * 100.0
    };
    let with = run(true);
    eprintln!("overshoot after release: {with:.1} % with anti-windup");
    assert!(with <= 20.0, "overshoot after release {with:.1} % > 20 %");
    let without = run(false);
    assert!(
        without > with + 10.0,
        "anti-windup off should overshoot clearly more ({without:.1} % vs {with:.1} %)"
    );
}

#[test]
fn default_gains_keep_the_thesis_pattern() {
    // SPEC §9: CFSF settles fastest on pitch, PID slower, fuzzy overshoots most, yaw slower
    // than pitch.
    let m = |k, axis, target| {
        let sc = step_scenario(k, axis, target);
        let recs = sim::run_scenario(&sc).expect("runs");
        step_of(&sc, &recs, axis)
    };
    let (cp, pp, fp) = (
        m(ControllerKind::Cfsf, Axis::Pitch, 20.0),
        m(ControllerKind::Pid, Axis::Pitch, 20.0),
        m(ControllerKind::Fuzzy, Axis::Pitch, 20.0),
    );
    let (cy, py, fy) = (
        m(ControllerKind::Cfsf, Axis::Yaw, 30.0),
        m(ControllerKind::Pid, Axis::Yaw, 30.0),
        m(ControllerKind::Fuzzy, Axis::Yaw, 30.0),
    );
    let ts = |s: &StepMetrics| s.settling_time_s.unwrap_or(f64::INFINITY);
    assert!(ts(&cp) < ts(&pp), "pitch: CFSF {cp:?} vs PID {pp:?}");
    assert!(fp.overshoot_pct > cp.overshoot_pct.max(pp.overshoot_pct));
    assert!(fy.overshoot_pct > cy.overshoot_pct.max(py.overshoot_pct));
    assert!(ts(&cy) > ts(&cp), "yaw CFSF settles slower than pitch CFSF");
    assert!(ts(&py) > ts(&pp), "yaw PID settles slower than pitch PID");
    assert!(cy.peak_time_s > cp.peak_time_s && py.peak_time_s > pp.peak_time_s);
    // Magnitudes of Table 5.1: CFSF pitch ~1 s, PID ~2-3 s, fuzzy ~50 %.
    assert!(ts(&cp) < 2.0 && (1.5..4.0).contains(&ts(&pp)));
    assert!((30.0..80.0).contains(&fp.overshoot_pct));
}

#[test]
fn lqr_closed_loop_eigenvalues_lie_inside_the_unit_circle() {
    let sc = step_scenario(ControllerKind::Lqr, Axis::Pitch, 20.0);
    let model = Model::from_params(&sc.params, false);
    let dt = 1.0 / sc.file.rates.control_hz;
    for theta_op in [-40.0, 0.0, 20.0, 60.0] {
        let mut cfg = sc.file.controller.lqr.clone();
        cfg.operating_theta_deg = theta_op;
        let d = LqrDesign::new(&model, &cfg, dt).expect("design");
        for (name, ax) in [("pitch", d.pitch), ("yaw", d.yaw)] {
            for z in ax.closed_loop_eigenvalues() {
                assert!(z.norm() < 1.0, "{name} at {theta_op}°: |{z}| ≥ 1");
            }
            // The open loop with integral action has an eigenvalue at 1: the test could fail.
            let open = (ax.A).complex_eigenvalues();
            assert!(open.iter().any(|z| (z.norm() - 1.0).abs() < 1e-9));
        }
    }
}

/// A small deterministic generator for the property loops.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

fn random_inputs(g: &mut Lcg) -> (Reference, Estimate) {
    let r = Reference {
        theta_rad: g.range(-1.2, 1.2),
        theta_rate_rad_s: g.range(-1.0, 1.0),
        psi_rad: g.range(-3.0, 3.0),
        psi_rate_rad_s: g.range(-1.0, 1.0),
    };
    let e = Estimate {
        state: RigState {
            theta_rad: g.range(-1.45, 1.45),
            theta_rate_rad_s: g.range(-5.0, 5.0),
            psi_rad: g.range(-3.0, 3.0),
            psi_rate_rad_s: g.range(-5.0, 5.0),
        },
        accel_rad_s2: [g.range(-50.0, 50.0), g.range(-50.0, 50.0)],
        ..Default::default()
    };
    (r, e)
}

fn section(kind: ControllerKind) -> (ControllerSection, Scenario) {
    let sc = step_scenario(kind, Axis::Pitch, 20.0);
    (sc.file.controller.clone(), sc)
}

#[test]
fn duties_never_leave_zero_to_ceiling_and_nan_gives_zero_throttle() {
    let mut g = Lcg(7);
    for kind in FEEDBACK_KINDS {
        let (mut cfg, sc) = section(kind);
        for ceiling in [74.0, 60.0] {
            cfg.duty_ceiling_pct = ceiling;
            let mut c = control::build(&cfg, &sc.params).expect("builds");
            for _ in 0..3000 {
                let (r, e) = random_inputs(&mut g);
                let d = c.update(0.0, &r, &e, 0.005);
                for v in d.to_array() {
                    assert!((0.0..=ceiling).contains(&v), "{}: duty {v}", kind.as_str());
                }
            }
            let (r, mut e) = random_inputs(&mut g);
            e.state.theta_rate_rad_s = f64::NAN;
            assert_eq!(
                c.update(0.0, &r, &e, 0.005),
                dtras::propulsion::MotorDuties::zero()
            );
            let (mut r, e) = random_inputs(&mut g);
            r.psi_rad = f64::INFINITY;
            assert_eq!(
                c.update(0.0, &r, &e, 0.005),
                dtras::propulsion::MotorDuties::zero()
            );
        }
    }
}

#[test]
fn cfsf_reactive_acts_only_opposite_the_active_motor_and_rest_leaves_gravity_compensation() {
    let (cfg, sc) = section(ControllerKind::Cfsf);
    let model = Model::from_params(&sc.params, false);
    let c = CfsfController::new(cfg.cfsf.clone(), &model, cfg.duty_ceiling_pct);
    let mut g = Lcg(11);
    for _ in 0..5000 {
        let (r, e) = random_inputs(&mut g);
        let (_, p, y) = c.raw_duties(&r, &e).expect("finite");
        let ep = r.theta_rad - e.state.theta_rad;
        let ey = r.psi_rad - e.state.psi_rad;
        for (err, pair) in [(ep, p), (ey, y)] {
            if err > 0.0 {
                assert_eq!(pair.positive_reactive, 0.0);
                assert_eq!(pair.negative_active, 0.0);
            } else if err < 0.0 {
                assert_eq!(pair.negative_reactive, 0.0);
                assert_eq!(pair.positive_active, 0.0);
            }
        }
    }
    // Zero error, zero rates, zero acceleration: only Γ(θ) on pitch; on yaw the cable's
    // balance (the default), or both motors idle with the compensation off (thesis eq. 4.9).
    let gc = control::GravityComp::new(cfg.cfsf.gravity, &model);
    let idle = control::allocator::Allocator::new(&model.propulsion).idle_pct();
    let mut off = cfg.cfsf.clone();
    off.yaw_cable = control::YawCableComp::Off;
    let c_off = CfsfController::new(off, &model, cfg.duty_ceiling_pct);
    let curves = &model.propulsion.curves;
    for deg in [-30.0f64, 0.0, 15.0, 40.0] {
        let th = deg.to_radians();
        let r = Reference {
            theta_rad: th,
            psi_rad: 0.3,
            ..Default::default()
        };
        let e = Estimate {
            state: RigState {
                theta_rad: th,
                psi_rad: 0.3,
                ..Default::default()
            },
            ..Default::default()
        };
        let (d, _, _) = c.raw_duties(&r, &e).expect("finite");
        let gd = gc.pitch_duties(th);
        assert_eq!((d.down, d.up), (gd.down_pct, gd.up_pct));
        // ψ = 0.3 rad: the left motor pulls against the cable, the right one idles.
        let u_psi = curves.left.steady_thrust_n(d.left) - curves.right.steady_thrust_n(d.right);
        let net = model.l_t * th.cos() * u_psi - model.k_c_psi * 0.3;
        assert!(net.abs() < 1e-12, "{deg}°: yaw residual {net} N·m");
        assert!(d.left > idle.left, "{deg}°: left {}", d.left);
        assert_eq!(d.right, idle.right);
        let (d, _, _) = c_off.raw_duties(&r, &e).expect("finite");
        assert_eq!((d.left, d.right), (idle.left, idle.right));
    }
}

#[test]
fn every_shipped_scenario_loads_and_runs_deterministically() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .expect("scenario folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 13);
    for p in names {
        let mut sc = Scenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        // Hardware sessions run for an hour: the first 20 s are enough here.
        sc.file.duration_s = sc.file.duration_s.min(20.0);
        let a = sim::run_scenario(&sc).expect("runs");
        let b = sim::run_scenario(&sc).expect("runs");
        assert_eq!(a.len(), b.len());
        assert!(a.iter().zip(&b).all(|(x, y)| x == y), "{}", p.display());
        assert!(a.iter().all(|r| r.truth.is_finite()), "{}", p.display());
    }
}

#[test]
fn controller_settings_round_trip_through_toml_and_refuse_bad_gains() {
    let (cfg, _) = section(ControllerKind::Fuzzy);
    let text = toml::to_string(&cfg).expect("serialises");
    let back: ControllerSection = toml::from_str(&text).expect("parses");
    assert_eq!(back, cfg);
    let mut bad = cfg.clone();
    bad.cfsf.pitch_up.k_v_per_s = f64::NAN;
    assert_eq!(bad.validate().unwrap_err().field, "cfsf.pitch_up.k_v_per_s");
    let mut bad = cfg;
    bad.pid.yaw.k_i_pct_per_deg_s = -1.0;
    assert_eq!(
        bad.validate().unwrap_err().field,
        "pid.yaw.k_i_pct_per_deg_s"
    );
}

/// Run the `dtras` binary; returns (success, stdout, stderr).
fn dtras(args: &[&str]) -> (bool, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dtras"))
        .args(args)
        .output()
        .expect("dtras runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn cli_fuzzy_eval_and_surface_print_the_spec_check_and_the_exact_columns() {
    let (ok, out, err) = dtras(&["fuzzy", "eval", "--axis", "pitch", "-67.5", "67.5"]);
    assert!(ok, "{err}");
    assert_eq!(out, "down_dc = 40.0000\nup_dc = 80.0000\n");
    let dir = tempfile::tempdir().expect("tempdir");
    let f = dir.path().join("s.csv");
    let fs = f.to_string_lossy().into_owned();
    let (ok, _, err) = dtras(&[
        "fuzzy", "surface", "--axis", "yaw", "--grid", "5", "--out", &fs,
    ]);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&f).expect("surface written");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "e_deg,edot_deg_s,positive_motor_dc,negative_motor_dc"
    );
    assert_eq!(lines.len(), 26);
    assert!(lines[1].starts_with("-90,-90,"));
    assert!(lines[25].starts_with("90,90,"));
    let (ok, _, err) = dtras(&[
        "fuzzy", "surface", "--axis", "yaw", "--grid", "1", "--out", &fs,
    ]);
    assert!(!ok && err.contains("--grid"));
}

#[test]
fn cli_compare_prints_table_5_1_in_the_thesis_columns() {
    let (ok, out, err) = dtras(&["compare", "--estimator", "truth", "--format", "csv"]);
    assert!(ok, "{err}");
    let mut lines = out.lines();
    let thesis = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/data/table_5_1_step_metrics.csv"),
    )
    .expect("thesis table");
    // The thesis's columns (settling in its convention, about the final value), then the
    // settling time about r (SPEC §8, §11).
    let header = lines.next().expect("header");
    let thesis_header = thesis.lines().next().expect("thesis header");
    assert_eq!(header, format!("{thesis_header},settling_time_about_r_s"));
    assert_eq!(lines.count(), 8, "2 axes × 4 controllers");
    // An estimator that is not built yet is a clear error, not a panic.
    let (ok, _, err) = dtras(&["compare", "--estimator", "ukf"]);
    if !ok {
        assert!(err.contains("ukf"), "{err}");
    }
    let (ok, out, err) = dtras(&[
        "compare",
        "--estimator",
        "truth",
        "--noise-sweep",
        "--format",
        "csv",
    ]);
    assert!(ok, "{err}");
    assert!(out.starts_with("axis,controller,r,ise,ise_ratio,thesis_ise,thesis_ise_ratio,"));
    assert_eq!(
        out.lines().count(),
        1 + 2 * 4 * 5,
        "2 axes × 4 controllers × 5 levels"
    );
}

#[test]
fn cli_sweep_runs_a_grid_and_reports_bad_runs_per_row() {
    let dir = tempfile::tempdir().expect("tempdir");
    let f = dir.path().join("sweep.csv");
    let fs = f.to_string_lossy().into_owned();
    let sc = scenario_path("step_cfsf.toml");
    let (ok, _, err) = dtras(&[
        "sweep",
        &sc.to_string_lossy(),
        "--grid",
        "controller.cfsf.pitch_down.k_p_per_s=2,-1",
        "--grid",
        "params.k_p=1,2",
        "--out",
        &fs,
    ]);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&f).expect("written");
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows.len(), 5);
    assert!(rows[0]
        .starts_with("run,controller.cfsf.pitch_down.k_p_per_s,params.k_p,pitch_overshoot_pct"));
    assert!(
        rows[1].starts_with("0,2,1,") && rows[1].ends_with(','),
        "{}",
        rows[1]
    );
    assert!(
        rows[3].contains("k_p_per_s") && rows[3].contains("≥ 0"),
        "{}",
        rows[3]
    );
    let (ok, _, err) = dtras(&["sweep", &sc.to_string_lossy(), "--out", &fs]);
    assert!(!ok && err.contains("nothing to vary"));
}

/// Issue 14 item 1 (its core): a square-wave reference is a repeating step, and the metrics
/// capture every completed step with its own overshoot and settling time.
#[test]
fn every_step_of_a_square_wave_gets_its_metrics() {
    let mut sc = step_scenario(ControllerKind::Cfsf, Axis::Pitch, 20.0);
    sc.file.duration_s = 17.0;
    sc.file.trajectory.pitch = Trajectory::Square {
        amplitude_deg: 10.0,
        period_s: 8.0,
        offset_deg: 10.0,
        start_s: 1.0,
    };
    let recs = sim::run_scenario(&sc).expect("runs");
    let m = experiments::scenario_metrics(&sc, &recs);
    let steps = &experiments::true_axis(&m, Axis::Pitch)
        .expect("pitch metrics")
        .steps;
    let times: Vec<f64> = steps.iter().map(|s| s.step_time_s).collect();
    // The step at the window's very end (17 s) has no response to measure and is left out.
    assert_eq!(times, [1.0, 5.0, 9.0, 13.0], "{steps:?}");
    for s in steps {
        assert!(s.settling_time_final_s.is_some(), "{s:?}");
        assert!(s.overshoot_pct.is_finite() && s.peak_time_s > 0.0, "{s:?}");
    }
}
