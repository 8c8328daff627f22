//! The fidelity page (`docs/fidelity.md`, SPEC §11): for every thesis table and figure, the
//! thesis's number or shape beside ours and a one-word verdict — **matches**, **close** or
//! **differs** — with why. Everything on the page is computed here from the figures'
//! data, the Table 5.1/5.2 experiments and the identification, so a test can regenerate it and
//! fail when the committed page is stale.
//!
//! Must not: draw, or hold a number that is not computed (the thesis's side comes from the
//! shipped thesis tables or is a quoted shape).

use super::{Assets, Figure, FigureError, Panel, Series, Style};
use crate::control::fuzzy::{infer, RuleTable, INPUT_SETS, INPUT_STEP, OUTPUT_SETS};
use crate::control::ControllerKind;
use crate::estimation::EstimatorKind;
use crate::experiments::thesis_tables::{self, Experiment, Outcome, ThesisTable};
use crate::files::Table;
use crate::model::identification;
use crate::trajectory::Axis;
use std::fmt::Write;

/// "matches" within this ratio of the thesis's number (either way).
const MATCH_RATIO: f64 = 1.15;
/// "close" within this ratio.
const CLOSE_RATIO: f64 = 2.0;

/// The one-word verdict of a number against the thesis's.
pub fn verdict(ours: f64, thesis: f64) -> &'static str {
    if !(ours.is_finite() && thesis.is_finite()) || ours <= 0.0 || thesis <= 0.0 {
        return if (ours - thesis).abs() < 1e-9 {
            "matches"
        } else {
            "differs"
        };
    }
    let r = (ours / thesis).max(thesis / ours);
    if r <= MATCH_RATIO {
        "matches"
    } else if r <= CLOSE_RATIO {
        "close"
    } else {
        "differs"
    }
}

fn shape(ok: bool) -> &'static str {
    if ok {
        "matches"
    } else {
        "differs"
    }
}

/// "matches", or "differs (why)".
fn shape_or(ok: bool, why: &str) -> String {
    if ok {
        "matches".into()
    } else {
        format!("differs ({why})")
    }
}

/// RMS of the sample-to-sample change of y: how rough (noisy) a trace is.
fn roughness(s: &Series) -> f64 {
    let d: Vec<f64> = s.points.windows(2).map(|w| w[1][1] - w[0][1]).collect();
    (d.iter().map(|y| y * y).sum::<f64>() / d.len().max(1) as f64).sqrt()
}

fn find_panel<'a>(figs: &'a [Figure], id: &str, title: &str) -> Result<&'a Panel, FigureError> {
    figs.iter()
        .find(|f| f.id == id)
        .and_then(|f| f.panels.iter().find(|p| p.title == title))
        .ok_or_else(|| FigureError::Unknown {
            id: format!("{id} / {title}"),
        })
}

fn find_series<'a>(p: &'a Panel, name: &str) -> Result<&'a Series, FigureError> {
    p.series
        .iter()
        .find(|s| s.name == name)
        .ok_or_else(|| FigureError::Unknown {
            id: format!("{} / {name}", p.title),
        })
}

/// RMS of y over the points with x in [t0, t1].
fn rms(s: &Series, t0: f64, t1: f64) -> f64 {
    let v: Vec<f64> = s
        .points
        .iter()
        .filter(|p| p[0] >= t0 && p[0] <= t1)
        .map(|p| p[1])
        .collect();
    (v.iter().map(|y| y * y).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// RMS of a − b point by point (two series of the same run) over x in [t0, t1].
fn rms_diff(a: &Series, b: &Series, t0: f64, t1: f64) -> f64 {
    let d: Vec<f64> = a
        .points
        .iter()
        .zip(&b.points)
        .filter(|(p, _)| p[0] >= t0 && p[0] <= t1)
        .map(|(p, q)| p[1] - q[1])
        .collect();
    (d.iter().map(|y| y * y).sum::<f64>() / d.len().max(1) as f64).sqrt()
}

/// How far y moves (max − min) before x = `t`: a flat start shows as ≈ 0.
pub fn span_before(s: &Series, t: f64) -> f64 {
    let (lo, hi) = s
        .points
        .iter()
        .filter(|q| q[0] < t)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
            (lo.min(q[1]), hi.max(q[1]))
        });
    hi - lo
}

/// Standard deviation of y over x in [t0, t1].
fn std_dev(s: &Series, t0: f64, t1: f64) -> f64 {
    let v: Vec<f64> = s
        .points
        .iter()
        .filter(|p| p[0] >= t0 && p[0] <= t1)
        .map(|p| p[1])
        .collect();
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|y| (y - m) * (y - m)).sum::<f64>() / n).sqrt()
}

/// Time after `t0` from which |y − r| stays below `band` (None: never within the window).
fn recovery_s(y: &Series, r: &Series, t0: f64, band: f64) -> Option<f64> {
    let mut last_out = None;
    for (p, q) in y.points.iter().zip(&r.points) {
        if p[0] >= t0 && (p[1] - q[1]).abs() > band {
            last_out = Some(p[0]);
        }
    }
    let end = y.points.last().map_or(t0, |p| p[0]);
    match last_out {
        Some(t) if t >= end => None,
        Some(t) => Some(t - t0),
        None => Some(0.0),
    }
}

/// Overshoot [%] and 10–90 % rise time [s] of a step from `y0` to `y1` at `t0`.
fn step_shape(y: &Series, t0: f64, y0: f64, y1: f64) -> (f64, f64) {
    let d = y1 - y0;
    let after: Vec<&[f64; 2]> = y.points.iter().filter(|p| p[0] >= t0).collect();
    let peak = after
        .iter()
        .map(|p| (p[1] - y0) / d)
        .fold(f64::NEG_INFINITY, f64::max);
    let t_at = |frac: f64| {
        after
            .iter()
            .find(|p| (p[1] - y0) / d >= frac)
            .map_or(f64::NAN, |p| p[0])
    };
    ((peak - 1.0).max(0.0) * 100.0, t_at(0.9) - t_at(0.1))
}

fn fmt_opt(v: Option<f64>, unit: &str) -> String {
    v.map_or_else(
        || "not within the window".into(),
        |x| format!("{x:.2} {unit}"),
    )
}

/// The Table 5.1 / 5.2 experiments the page reports.
struct Tables {
    t51: Vec<(Experiment, Outcome)>,
    t52: Vec<(Experiment, Outcome)>,
    thesis51: ThesisTable,
    thesis52: ThesisTable,
}

fn tables(assets: &Assets) -> Result<Tables, FigureError> {
    let dir = assets.dir.join("scenarios");
    let run = |xs: Vec<Experiment>| -> Result<Vec<(Experiment, Outcome)>, FigureError> {
        let outs = thesis_tables::run_experiments(&dir, &xs)?;
        Ok(xs.into_iter().zip(outs).collect())
    };
    Ok(Tables {
        t51: run(thesis_tables::table_5_1_experiments(&[
            EstimatorKind::Kf,
            EstimatorKind::Ekf,
        ]))?,
        t52: run(thesis_tables::noise_sweep_experiments(EstimatorKind::Ekf))?,
        thesis51: ThesisTable::read(&assets.data("table_5_1_step_metrics.csv"), 3)?,
        thesis52: ThesisTable::read(&assets.data("table_5_2_ise_vs_r.csv"), 3)?,
    })
}

/// Write the page from the built figures (every id of [`FIGURES`], in order).
pub fn page(assets: &Assets, figs: &[Figure]) -> Result<String, FigureError> {
    let t = tables(assets)?;
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(
        w,
        "# Fidelity: the thesis beside DTRAS Studio\n\n\
         Written by `dtras figures` (into the output folder, and with `--fidelity FILE` to FILE:\n\
         `dtras figures --out figures --fidelity docs/fidelity.md`). Do not edit by hand: the test\n\
         `the_committed_fidelity_page_is_what_the_program_computes` fails when this page differs\n\
         from what the program computes. Default parameters and scenarios, EKF in the loop unless\n\
         a row says otherwise.\n\n\
         Verdicts: **matches** — within {MATCH_RATIO}× of the thesis's number, or the thesis's\n\
         shape holds; **close** — within {CLOSE_RATIO}×; **differs** — beyond, or the shape does\n\
         not hold, with why.\n"
    );
    identification_rows(w, assets)?;
    fuzzy_rows(w)?;
    table_5_1(w, &t);
    table_5_2(w, &t);
    figure_rows(w, figs)?;
    Ok(out)
}

fn identification_rows(w: &mut String, assets: &Assets) -> Result<(), FigureError> {
    let thrust_path = assets.data("table_3_2_static_thrust.csv");
    let id = identification::identify(&thrust_path, &assets.data("table_3_4_pitch_vs_pwm.csv"))?;
    let thrust = Table::read(
        &thrust_path,
        &["pwm_up_pct", "pwm_down_pct", "force_n", "rpm", "current_a"],
    )?;
    let fmax = thrust
        .rows
        .iter()
        .map(|r| r[thrust.col("force_n")].abs())
        .fold(0.0, f64::max);
    let worst = id.up.rms_n.max(id.down.rms_n);
    let _ = writeln!(
        w,
        "## Identification (chapter 3)\n\n\
         | thesis | thesis | ours | verdict |\n|---|---|---|---|"
    );
    let _ = writeln!(
        w,
        "| Table 3.2, Fig. 3.12–3.13 (static thrust) | measured thrust up to {fmax:.2} N | \
         thrust-curve fit RMS {:.3} N (up), {:.3} N (down), {:.1} % of the largest | {} |",
        id.up.rms_n,
        id.down.rms_n,
        100.0 * worst / fmax,
        if worst < 0.03 * fmax {
            "matches"
        } else if worst < 0.1 * fmax {
            "close"
        } else {
            "differs"
        }
    );
    if let Some(r) = &id.params.identification {
        let v = if r.angle_residual_rms_deg <= 1.5 {
            "matches (SPEC §11's target is ≤ 1.5°)"
        } else if r.angle_residual_rms_deg <= 3.0 {
            "close (target ≤ 1.5°)"
        } else {
            "differs (target ≤ 1.5°)"
        };
        let _ = writeln!(
            w,
            "| Table 3.4, Fig. 3.14 (pitch vs PWM) | {} static angles | model equilibrium RMS \
             {:.2}° (reading {}), worst {:.2}° | {v} |",
            r.angle_residual_deg.len(),
            r.angle_residual_rms_deg,
            r.reading,
            r.angle_residual_worst_deg,
        );
    }
    let _ = writeln!(w);
    Ok(())
}

/// Tables 4.3/4.4 against the inference: at every pair of set centres exactly one rule fires
/// fully, so the DC must be that output set's lone-set centroid.
fn fuzzy_rows(w: &mut String) -> Result<(), FigureError> {
    let lone = |k: usize| match k {
        0 => 20.0 / 3.0,
        5 => 100.0 - 20.0 / 3.0,
        _ => 20.0 * k as f64,
    };
    let _ = writeln!(
        w,
        "## Fuzzy rules and sets (chapter 4)\n\n\
         | thesis | thesis | ours | verdict |\n|---|---|---|---|"
    );
    for (name, table) in [
        (
            "Table 4.3 (pitch rules), Fig. 4.11–4.12",
            RuleTable::thesis_pitch(),
        ),
        ("Table 4.4 (yaw rules)", RuleTable::thesis_yaw()),
    ] {
        let mut same = 0;
        for i in 0..INPUT_SETS.len() {
            for j in 0..INPUT_SETS.len() {
                let c = |k: usize| -90.0 + INPUT_STEP * k as f64;
                let dc = infer(&table, c(i), c(j));
                let k = OUTPUT_SETS
                    .iter()
                    .position(|s| *s == table.cell(i, j))
                    .unwrap_or(usize::MAX);
                if k < OUTPUT_SETS.len() && (dc - lone(k)).abs() < 1e-9 {
                    same += 1;
                }
            }
        }
        let n = INPUT_SETS.len() * INPUT_SETS.len();
        let _ = writeln!(
            w,
            "| {name} | 81 rules | the inference gives the table's set at {same} of {n} set \
             centres; the surfaces are computed from the same tables | {} |",
            shape(same == n)
        );
    }
    let _ = writeln!(
        w,
        "| Fig. 4.8–4.10 (partitions) | 9 input sets, 6 output sets | {} input and {} output \
         triangular sets, drawn from the controller's own membership functions | {} |\n",
        INPUT_SETS.len(),
        OUTPUT_SETS.len(),
        shape(INPUT_SETS.len() == 9 && OUTPUT_SETS.len() == 6)
    );
    Ok(())
}

/// Why a Table 5.1 cell differs, when it does.
fn why_5_1(controller: ControllerKind, metric: usize) -> &'static str {
    match (controller, metric) {
        (ControllerKind::Fuzzy, _) => "",
        (_, 3) => {
            "the simulated loop holds r; the rig's friction and cable offsets are not modelled"
        }
        (_, 1) => "gains tuned on the model (docs/control.md)",
        _ => "",
    }
}

fn table_5_1(w: &mut String, t: &Tables) {
    let _ = writeln!(
        w,
        "## Table 5.1 — step metrics (ours / thesis, verdict)\n\n\
         Settling time about the final value (the thesis's convention, SPEC §11). LQR is beyond\n\
         the thesis and has no thesis row.\n\n\
         | axis | controller | estimator | overshoot % | peak time s | settling time s | \
         steady-state error ° | why it differs |\n|---|---|---|---|---|---|---|---|"
    );
    for (x, o) in &t.t51 {
        let key = [
            thesis_tables::axis_name(x.axis),
            x.controller.as_str(),
            x.estimator.as_str(),
        ];
        let Some(row) = t.thesis51.row(&key) else {
            continue;
        };
        let Some(s) = o.step else { continue };
        let ours = [
            s.overshoot_pct,
            s.peak_time_s,
            s.settling_time_final_s.unwrap_or(f64::INFINITY),
            s.steady_state_error_deg,
        ];
        let mut cells = Vec::new();
        let mut why = Vec::new();
        for (i, v) in ours.iter().enumerate() {
            let theirs: f64 = row[i].parse().unwrap_or(f64::NAN);
            let vd = verdict(*v, theirs);
            cells.push(format!("{v:.2} / {theirs} {vd}"));
            let reason = why_5_1(x.controller, i);
            if vd == "differs" && !reason.is_empty() && !why.contains(&reason) {
                why.push(reason);
            }
        }
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} |",
            key[0],
            key[1],
            key[2],
            cells.join(" | "),
            why.join("; ")
        );
    }
    let _ = writeln!(w);
}

fn table_5_2(w: &mut String, t: &Tables) {
    let _ = writeln!(
        w,
        "## Table 5.2 — ISE against R (ratio ISE(R)/ISE(0.1), ours / thesis)\n\n\
         R on the fused measurement with the filter's R matched, 16 seeds per level, ISE from\n\
         3 s after the step (docs/table_5_2.md has the method and the reasons).\n\n\
         | axis | controller | R = 0.3 | R = 0.5 | ours at R = 1, 2 | rises with R (SPEC §11 target) |\n\
         |---|---|---|---|---|---|"
    );
    for axis in [Axis::Pitch, Axis::Yaw] {
        for c in thesis_tables::CONTROLLERS {
            let rows: Vec<&(Experiment, Outcome)> = t
                .t52
                .iter()
                .filter(|(x, _)| x.axis == axis && x.controller == c)
                .collect();
            let Some(base) = rows.first().map(|(_, o)| o.ise_post_transient) else {
                continue;
            };
            let ratio = |r: f64| {
                rows.iter()
                    .find(|(x, _)| (x.noise_r - r).abs() < 1e-9)
                    .map_or(f64::NAN, |(_, o)| o.ise_post_transient / base)
            };
            let theirs = |r: f64| -> Option<f64> {
                let key = [thesis_tables::axis_name(axis), c.as_str(), &format!("{r}")];
                let k0 = [thesis_tables::axis_name(axis), c.as_str(), "0.1"];
                let v = t.thesis52.row(&key)?.first()?.parse::<f64>().ok()?;
                let v0 = t.thesis52.row(&k0)?.first()?.parse::<f64>().ok()?;
                Some(v / v0)
            };
            let cell = |r: f64| match theirs(r) {
                Some(th) => format!("{:.2} / {th:.2} {}", ratio(r), verdict(ratio(r), th)),
                None => format!("{:.2} / —", ratio(r)),
            };
            let rises = rows
                .windows(2)
                .all(|p| p[1].1.ise_post_transient > p[0].1.ise_post_transient);
            let _ = writeln!(
                w,
                "| {} | {} | {} | {} | {:.2}, {:.2} | {} |",
                thesis_tables::axis_name(axis),
                c.as_str(),
                cell(0.3),
                cell(0.5),
                ratio(1.0),
                ratio(2.0),
                if rises {
                    "yes"
                } else {
                    "no (docs/table_5_2.md)"
                }
            );
        }
    }
    let _ = writeln!(w);
}

fn figure_rows(w: &mut String, figs: &[Figure]) -> Result<(), FigureError> {
    let _ = writeln!(
        w,
        "## Figures\n\n| figure | the thesis shows | ours | verdict |\n|---|---|---|---|"
    );
    // 3.7: thrust proportional to ρA(ωR)²: R² of the proportional fit to the measured points.
    let p = find_panel(
        figs,
        "fig_3_07_thrust_vs_rho_a_omega_r2",
        "Thrust coefficient fit",
    )?;
    let mut r2 = f64::INFINITY;
    for s in p.series.iter().filter(|s| s.style == Style::Points) {
        let sxy: f64 = s.points.iter().map(|q| q[0] * q[1]).sum();
        let sxx: f64 = s.points.iter().map(|q| q[0] * q[0]).sum();
        let k = sxy / sxx;
        let mean = s.points.iter().map(|q| q[1]).sum::<f64>() / s.points.len() as f64;
        let ss_res: f64 = s.points.iter().map(|q| (q[1] - k * q[0]).powi(2)).sum();
        let ss_tot: f64 = s.points.iter().map(|q| (q[1] - mean).powi(2)).sum();
        r2 = r2.min(1.0 - ss_res / ss_tot);
    }
    row(
        w,
        "3.7",
        "thrust ∝ ρA(ωR)² (a line)",
        &format!("proportional fit R² ≥ {r2:.3} on both motors"),
        shape(r2 > 0.98),
    );
    row(
        w,
        "3.12–3.13, 3.14",
        "thrust and speed vs throttle; pitch vs PWM",
        "see Identification above",
        "see above",
    );
    // 3.15–3.17: vibration raises the accelerometer noise.
    let p = find_panel(
        figs,
        "fig_3_15_17_imu",
        "Fig. 3.17: vibration, accelerometer",
    )?;
    let off = std_dev(find_series(p, "x (motors off)")?, 0.0, f64::INFINITY);
    let on = std_dev(find_series(p, "x (motors 55 %)")?, 0.0, f64::INFINITY);
    row(
        w,
        "3.15–3.17",
        "raw and calibrated IMU data at home; vibration from the running motors",
        &format!(
            "accelerometer x noise {off:.3} m/s² with the motors off, {on:.3} m/s² at 55 % \
             (×{:.1})",
            on / off
        ),
        shape(on > 1.5 * off),
    );
    // 3.19–3.20: the Kalman filters beat the complementary filter.
    let p = find_panel(figs, "fig_3_19_20_estimators", "Estimation error")?;
    let e =
        |n: &str| -> Result<f64, FigureError> { Ok(rms(find_series(p, n)?, 0.0, f64::INFINITY)) };
    let (cf, kf, ekf) = (e("complementary")?, e("kf")?, e("ekf")?);
    row(
        w,
        "3.19–3.20",
        "EKF and KF estimate the pitch better than the complementary filter",
        &format!("RMS error: complementary {cf:.3}°, KF {kf:.3}°, EKF {ekf:.3}°"),
        shape_or(
            ekf < cf && kf < cf,
            "the EKF does; the KF, linearised once at level, carries the gravity terms' \
             nonlinearity over the sine's swing",
        ),
    );
    // 3.21–3.22: the EKF follows the encoder.
    let p = find_panel(figs, "fig_3_21_22_ekf_vs_encoder", "Pitch angle")?;
    let d = rms_diff(
        find_series(p, "EKF")?,
        find_series(p, "encoder")?,
        0.0,
        f64::INFINITY,
    );
    let p = find_panel(figs, "fig_3_21_22_ekf_vs_encoder", "Pitch rate")?;
    let dr = rms_diff(
        find_series(p, "EKF")?,
        find_series(p, "true")?,
        0.0,
        f64::INFINITY,
    );
    row(
        w,
        "3.21–3.22",
        "the EKF's pitch angle and rate follow the encoder",
        &format!("RMS EKF − encoder {d:.3}°, rate RMS error {dr:.2} °/s"),
        shape(d < 1.0),
    );
    // 3.23: the IIR low-pass is far less noisy than the raw difference.
    let p = find_panel(figs, "fig_3_23_acceleration_iir", "Pitch acceleration")?;
    let raw = roughness(find_series(p, "raw difference")?);
    let iir = roughness(find_series(p, "IIR low-pass")?);
    row(
        w,
        "3.23",
        "the IIR filter removes the raw difference's noise",
        &format!("sample-to-sample RMS change: raw difference {raw:.1} °/s², IIR {iir:.1} °/s²"),
        shape(iir < 0.5 * raw),
    );
    row(
        w,
        "4.8–4.10",
        "input and output partitions",
        "see Fuzzy rules and sets above",
        "see above",
    );
    step_rows(w, figs)?;
    Ok(())
}

fn row(w: &mut String, fig: &str, thesis: &str, ours: &str, verdict: impl std::fmt::Display) {
    let _ = writeln!(w, "| {fig} | {thesis} | {ours} | {verdict} |");
}

fn step_rows(w: &mut String, figs: &[Figure]) -> Result<(), FigureError> {
    // 5.1–5.4: from rest, every controller to the reference; numbers in Table 5.1.
    let p = find_panel(figs, "fig_5_01_04_steps", "Step response: pitch")?;
    let moved = p.series[1..]
        .iter()
        .map(|s| span_before(s, 1.0))
        .fold(0.0, f64::max);
    row(
        w,
        "5.1–5.4",
        "CFSF, PID and fuzzy step responses, Fig. 5.3 with the error",
        &format!(
            "every controller steps from rest (largest movement before the step {moved:.3}°); \
             the error panels are drawn; numbers in Table 5.1 above"
        ),
        shape(moved < 0.1),
    );
    // 5.5–5.6: CFSF rejects the push faster than PID.
    let p = find_panel(figs, "fig_5_05_06_push", "Push: pitch")?;
    let r = find_series(p, "reference")?;
    let (tc, tp) = (
        recovery_s(find_series(p, "cfsf")?, r, 3.0, 0.5),
        recovery_s(find_series(p, "pid")?, r, 3.0, 0.5),
    );
    row(
        w,
        "5.5–5.6",
        "PID takes longer than CFSF to reject a push",
        &format!(
            "back within 0.5° after the 3 s push: CFSF {}, PID {}",
            fmt_opt(tc, "s"),
            fmt_opt(tp, "s")
        ),
        shape(matches!((tc, tp), (Some(c), Some(p)) if c < p) || (tc.is_some() && tp.is_none())),
    );
    // 5.7: from the hold, CFSF returns to the reference.
    let p = find_panel(figs, "fig_5_07_hold_release", "Hold and release: pitch")?;
    let r = find_series(p, "reference")?;
    let tc = recovery_s(find_series(p, "cfsf")?, r, 3.0, 2.0);
    row(
        w,
        "5.7",
        "CFSF brings the beam from the hold back to the reference",
        &format!(
            "within 2° of the reference {} after the release (6-state EKF in the loop)",
            fmt_opt(tc, "s")
        ),
        shape(tc.is_some()),
    );
    // 5.8–5.9: a higher K_P rises faster and overshoots more.
    let p = find_panel(figs, "fig_5_08_09_high_gain", "High position gain: pitch")?;
    let (os1, tr1) = step_shape(find_series(p, "CFSF K_P ×1")?, 1.0, 0.0, 20.0);
    let (os4, tr4) = step_shape(find_series(p, "CFSF K_P ×4")?, 1.0, 0.0, 20.0);
    row(
        w,
        "5.8–5.9",
        "a high position gain: less rise time, more oscillation",
        &format!(
            "K_P ×1: rise {tr1:.2} s, overshoot {os1:.1} %; ×4: rise {tr4:.2} s, overshoot \
             {os4:.1} %"
        ),
        shape(tr4 < tr1 && os4 > os1),
    );
    // 5.10–5.12: CFSF with little overshoot, fuzzy with the most.
    let p = find_panel(figs, "fig_5_10_12_variable_steps", "Variable steps: pitch")?;
    let r = find_series(p, "reference")?;
    let y0 = r.points.first().map_or(0.0, |q| q[1]);
    let y1 = r
        .points
        .iter()
        .find(|q| q[0] >= 1.0 + 0.5)
        .map_or(y0, |q| q[1]);
    let seg = |n: &str| -> Result<f64, FigureError> {
        let s = find_series(p, n)?;
        let first = Series {
            name: String::new(),
            points: s.points.iter().copied().filter(|q| q[0] < 5.0).collect(),
            style: Style::Line,
        };
        Ok(step_shape(&first, 1.0, y0, y1).0)
    };
    let (oc, op, of) = (seg("cfsf")?, seg("pid")?, seg("fuzzy")?);
    row(
        w,
        "5.10–5.12",
        "CFSF reaches each set point with almost no overshoot, PID oscillates, fuzzy overshoots",
        &format!("first step's overshoot: CFSF {oc:.1} %, PID {op:.1} %, fuzzy {of:.1} %"),
        shape_or(
            of > oc.max(op) && oc < op,
            "the gains were tuned to Table 5.1's steps (docs/control.md)",
        ),
    );
    // 5.13: CFSF spends more effort than PID.
    let p = find_panel(figs, "fig_5_13_error_effort", "Control effort")?;
    let (ec, ep) = (
        rms(find_series(p, "cfsf")?, 0.0, f64::INFINITY),
        rms(find_series(p, "pid")?, 0.0, f64::INFINITY),
    );
    row(
        w,
        "5.13",
        "CFSF's control effort is higher than PID's",
        &format!("RMS effort Σ max(duty − 50, 0): CFSF {ec:.2} %, PID {ep:.2} %"),
        shape(ec > ep),
    );
    // 5.14–5.16: CFSF tracks the slower sine better.
    let err = |title: &str| -> Result<f64, FigureError> {
        let p = find_panel(figs, "fig_5_14_16_sine_tracking", title)?;
        Ok(rms_diff(
            find_series(p, "cfsf")?,
            find_series(p, "reference")?,
            2.0,
            f64::INFINITY,
        ))
    };
    let (fast, slow) = (
        err("Sine 2π/5 rad/s: pitch")?,
        err("Sine π/4 rad/s: pitch")?,
    );
    row(
        w,
        "5.14–5.16",
        "CFSF tracks sines; the error is larger at 2π/5 than at π/4 rad/s",
        &format!("CFSF pitch RMS error after 2 s: {fast:.2}° at 2π/5, {slow:.2}° at π/4 rad/s"),
        shape(fast > slow),
    );
    // 5.17–5.18: the 2-D references: the step's error just before each reference change
    // (and at the end), the sine's RMS error after 2 s.
    let mut step_worst: f64 = 0.0;
    for title in ["2-D step: pitch", "2-D step: yaw"] {
        let p = find_panel(figs, "fig_5_17_18_2d", title)?;
        let (y, r) = (find_series(p, "cfsf")?, find_series(p, "reference")?);
        let n = r.points.len().min(y.points.len());
        for k in 1..n {
            let change = (r.points[k][1] - r.points[k - 1][1]).abs() > 1e-9;
            if (change || k == n - 1) && k > 20 {
                // 20 samples (0.1 s) before the change: the previous segment's end.
                let j = k - 20;
                step_worst = step_worst.max((y.points[j][1] - r.points[j][1]).abs());
            }
        }
    }
    let mut sine_worst: f64 = 0.0;
    for title in ["2-D sine: pitch", "2-D sine: yaw"] {
        let p = find_panel(figs, "fig_5_17_18_2d", title)?;
        sine_worst = sine_worst.max(rms_diff(
            find_series(p, "cfsf")?,
            find_series(p, "reference")?,
            2.0,
            f64::INFINITY,
        ));
    }
    row(
        w,
        "5.17–5.18",
        "CFSF follows a 2-D step and a 2-D sine on both axes",
        &format!(
            "2-D step: worst error at the end of a segment {step_worst:.2}°; 2-D sine: worst \
             RMS error after 2 s {sine_worst:.2}°"
        ),
        shape(step_worst < 2.0 && sine_worst < 3.0),
    );
    let _ = writeln!(w);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdicts_follow_the_ratio_either_way() {
        assert_eq!(verdict(1.1, 1.0), "matches");
        assert_eq!(verdict(1.0, 1.1), "matches");
        assert_eq!(verdict(1.9, 1.0), "close");
        assert_eq!(verdict(0.4, 1.0), "differs");
        assert_eq!(verdict(0.0, 3.0), "differs");
        assert_eq!(verdict(f64::INFINITY, 3.0), "differs");
    }

    /// SPEC §11 / issue 13 item 7: `docs/fidelity.md` is what `dtras figures` writes today.
    #[test]
    fn the_committed_fidelity_page_is_what_the_program_computes() {
        let assets = Assets::shipped();
        let figs: Vec<Figure> = super::super::build_all(&assets, |_| {})
            .into_iter()
            .collect::<Result<_, _>>()
            .expect("every figure builds");
        let page = page(&assets, &figs).expect("page");
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/fidelity.md");
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        if committed != page {
            let first = committed
                .lines()
                .zip(page.lines())
                .position(|(a, b)| a != b)
                .map_or(committed.lines().count().min(page.lines().count()), |i| i);
            panic!(
                "docs/fidelity.md is stale from line {}: regenerate it with \
                 `dtras figures --out figures --fidelity docs/fidelity.md`\n  committed: {:?}\n  computed:  {:?}",
                first + 1,
                committed.lines().nth(first),
                page.lines().nth(first)
            );
        }
    }
}
