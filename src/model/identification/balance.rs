//! The static balance of Table 3.4 (SPEC §2, §11): the readings of its doubtful rows, the
//! joint fit of the gravity and cable terms with a zero-throttle duty per ESC, and the stable
//! equilibrium of a balance.
//!
//! Must not: read files (it gets the table).

use super::measured;
use crate::error::FileError;
use crate::files::Table;
use crate::propulsion::MotorCurve;
use crate::units::{deg_to_rad, rad_to_deg};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// Minimise `f` over N parameters by Nelder–Mead (deterministic, fixed iteration count).
fn nelder_mead<const N: usize>(
    f: impl Fn(&[f64; N]) -> f64,
    x0: [f64; N],
    step: [f64; N],
    iters: usize,
) -> ([f64; N], f64) {
    let mut simplex: Vec<([f64; N], f64)> = Vec::with_capacity(N + 1);
    simplex.push((x0, f(&x0)));
    for i in 0..N {
        let mut x = x0;
        x[i] += step[i];
        simplex.push((x, f(&x)));
    }
    let lerp = |a: &[f64; N], b: &[f64; N], t: f64| -> [f64; N] {
        std::array::from_fn(|k| a[k] + t * (b[k] - a[k]))
    };
    for _ in 0..iters {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let mut c = [0.0; N];
        for (x, _) in &simplex[..N] {
            for k in 0..N {
                c[k] += x[k] / N as f64;
            }
        }
        let worst = simplex[N];
        let xr = lerp(&c, &worst.0, -1.0);
        let fr = f(&xr);
        if fr < simplex[0].1 {
            let xe = lerp(&c, &worst.0, -2.0);
            let fe = f(&xe);
            simplex[N] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[N - 1].1 {
            simplex[N] = (xr, fr);
        } else {
            let xc = lerp(&c, &worst.0, 0.5);
            let fc = f(&xc);
            if fc < worst.1 {
                simplex[N] = (xc, fc);
            } else {
                let b = simplex[0].0;
                for s in simplex.iter_mut().skip(1) {
                    s.0 = lerp(&b, &s.0, 0.5);
                    s.1 = f(&s.0);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    simplex[0]
}

/// One reading of Table 3.4 (SPEC §11): which rows are left out and which are read with
/// another up-motor duty.
#[derive(Debug, Clone)]
pub(super) struct Reading {
    /// What this reading does, for the report.
    pub(super) name: String,
    /// Rows (1-based) left out.
    pub(super) excluded: Vec<usize>,
    /// Why each excluded row was left out.
    pub(super) reasons: Vec<String>,
    /// Rows (1-based) read with another up-motor duty [%].
    pub(super) reread: Vec<(usize, f64)>,
}

/// The readings of the static table to try: as it is when no row is doubtful; else, for the
/// doubtful row i (it repeats row i−1's duties with another angle), (A) row i read at the
/// midpoint of its neighbours' swept duties, (B) row i kept and row i+1 dropped when its angle
/// repeats row i's (SPEC §11: row 10 as 56 %, or row 11 dropped).
pub(super) fn readings_of(stat: &Table) -> Vec<Reading> {
    let (su, sd, sp) = (
        stat.col("pwm_up_pct"),
        stat.col("pwm_down_pct"),
        stat.col("pitch_deg"),
    );
    let rows = &stat.rows;
    let doubtful = (1..rows.len()).find(|&i| {
        rows[i][su] == rows[i - 1][su]
            && rows[i][sd] == rows[i - 1][sd]
            && (rows[i][sp] - rows[i - 1][sp]).abs() > 1.0
    });
    let Some(i) = doubtful else {
        return vec![Reading {
            name: "every row as printed".into(),
            excluded: Vec::new(),
            reasons: Vec::new(),
            reread: Vec::new(),
        }];
    };
    let (r, p) = (&rows[i], &rows[i - 1]);
    let mut out = Vec::new();
    if let Some(next) = rows.get(i + 1) {
        if next[sd] == r[sd] && next[su] > r[su] {
            let mid = 0.5 * (p[su] + next[su]);
            out.push(Reading {
                name: format!(
                    "A: row {} read as {mid} % (its printed {} % repeats row {})",
                    i + 1,
                    r[su],
                    i
                ),
                excluded: Vec::new(),
                reasons: Vec::new(),
                reread: vec![(i + 1, mid)],
            });
        }
        if (next[sp] - r[sp]).abs() < 1e-6 {
            out.push(Reading {
                name: format!(
                    "B: row {} dropped (its angle {}° repeats row {})",
                    i + 2,
                    next[sp],
                    i + 1
                ),
                excluded: vec![i + 2],
                reasons: vec![format!(
                    "row {} (line {}) repeats the angle of the row before ({}°) at another duty ({} % vs {} %): a copied angle",
                    i + 2,
                    stat.lines[i + 1],
                    next[sp],
                    next[su],
                    r[su]
                )],
                reread: Vec::new(),
            });
        }
    }
    out.push(Reading {
        name: format!("row {} dropped (its true duty is unknown)", i + 1),
        excluded: vec![i + 1],
        reasons: vec![format!(
            "row {} (line {}) repeats the duties of the row before ({} %, {} %) with another angle ({}° vs {}°): its true duty is unknown",
            i + 1,
            stat.lines[i],
            r[su],
            r[sd],
            r[sp],
            p[sp]
        )],
        reread: Vec::new(),
    });
    out
}

/// The static balance fitted on one reading.
#[derive(Debug, Clone)]
pub(super) struct BalanceFit {
    /// a [N·m], b [N·m], c [N·m/rad], up and down ESC duty shifts d0 − 50 [%].
    pub(super) x: [f64; 5],
    /// Per-row angle residual, model − measured [deg] (0 for excluded rows).
    pub(super) resid_deg: Vec<f64>,
    /// RMS over the rows used [deg].
    pub(super) rms_deg: f64,
    /// Worst residual [deg] and its row (1-based).
    pub(super) worst_deg: f64,
    /// Row of the worst residual.
    pub(super) worst_row: usize,
}

/// Fit l_m U + a cos θ + b sin θ + c θ = 0 with U = T_down(d − δ_down) − T_up(d − δ_up)
/// (SPEC §2 balance, §11 ESC offsets τ = clamp((d − d0)/50, 0, 1), δ = d0 − 50) to the rows
/// of `reading`: a linear least-squares start for (a, b, c), then Nelder–Mead on the angle
/// residuals (what a user compares) from a few starting offsets. Each row's model angle is
/// the stable equilibrium nearest the measurement, or the stop when none exists.
pub(super) fn fit_balance(
    stat: &Table,
    path: &Path,
    reading: &Reading,
    up: &MotorCurve,
    down: &MotorCurve,
) -> Result<BalanceFit, FileError> {
    let l_m = measured("l_m").value;
    let (su, sd, sp) = (
        stat.col("pwm_up_pct"),
        stat.col("pwm_down_pct"),
        stat.col("pitch_deg"),
    );
    let duty_up = |i: usize| {
        reading
            .reread
            .iter()
            .find(|r| r.0 == i + 1)
            .map_or(stat.rows[i][su], |r| r.1)
    };
    let used: Vec<usize> = (0..stat.rows.len())
        .filter(|i| !reading.excluded.contains(&(i + 1)))
        .collect();
    let net_u = |i: usize, du: f64, dd: f64| {
        down.steady_thrust_n(stat.rows[i][sd] - dd) - up.steady_thrust_n(duty_up(i) - du)
    };
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for &i in &used {
        let th = deg_to_rad(stat.rows[i][sp]);
        let phi = Vector3::new(th.cos(), th.sin(), th);
        ata += phi * phi.transpose();
        atb += phi * (-l_m * net_u(i, 0.0, 0.0));
    }
    let coef0 = ata.lu().solve(&atb).ok_or_else(|| {
        FileError::whole(
            path,
            "static rows do not determine the gravity/cable coefficients (singular normal equations)",
        )
    })?;
    let stop = deg_to_rad(85.0);
    // Physical bound: the counterweight mass m_cm ≥ 0, so the restoring sin θ term is at least
    // the counterweight beam's own, g (m_cb/2) l_c.
    let b_max = -9.81 * measured("m_cb").value / 2.0 * measured("l_c").value;
    let model_angle = |x: &[f64; 5], i: usize| {
        let u = net_u(i, x[3], x[4]);
        solve_balance(
            |t| l_m * u + x[0] * t.cos() + x[1] * t.sin() + x[2] * t,
            deg_to_rad(stat.rows[i][sp]),
            stop,
        )
    };
    let cost = |x: &[f64; 5]| -> f64 {
        let penalty = if x[1] > b_max {
            1e3 * (x[1] - b_max)
        } else {
            0.0
        };
        penalty
            + used
                .iter()
                .map(|&i| (model_angle(x, i) - deg_to_rad(stat.rows[i][sp])).powi(2))
                .sum::<f64>()
    };
    let mut best: Option<([f64; 5], f64)> = None;
    // Starting offsets [%]: none, and the down ESC early (SPEC §11: it lifts at 48.5–49 %).
    for (du, dd) in [(0.0, 0.0), (0.0, -1.5), (0.5, -1.0), (-0.5, -1.0)] {
        let r = nelder_mead(
            cost,
            [coef0[0], coef0[1].min(b_max), coef0[2], du, dd],
            [0.01, 0.02, 0.02, 0.5, 0.5],
            800,
        );
        if best.is_none_or(|b| r.1 < b.1) {
            best = Some(r);
        }
    }
    let Some((mut x, _)) = best else {
        return Err(FileError::whole(path, "no static fit"));
    };
    // On the bound, exactly (the penalty lets it sit a hair above).
    x[1] = x[1].min(b_max);
    let mut resid_deg = vec![0.0; stat.rows.len()];
    let (mut sq, mut worst_deg, mut worst_row) = (0.0, 0.0f64, 0usize);
    for &i in &used {
        let e = rad_to_deg(model_angle(&x, i) - deg_to_rad(stat.rows[i][sp]));
        resid_deg[i] = e;
        sq += e * e;
        if e.abs() > worst_deg.abs() {
            worst_deg = e;
            worst_row = i + 1;
        }
    }
    Ok(BalanceFit {
        x,
        resid_deg,
        rms_deg: (sq / used.len().max(1) as f64).sqrt(),
        worst_deg,
        worst_row,
    })
}

/// Stable root of a static balance h(θ) = 0 (h is the net moment; an equilibrium is stable
/// where h falls through zero) nearest to `guess` within ±`stop` (bracketing scan, then
/// bisection). With no stable root the beam rests on the stop the moment pushes it to.
pub fn solve_balance(h: impl Fn(f64) -> f64, guess: f64, stop: f64) -> f64 {
    let step = deg_to_rad(0.25);
    let mut best: Option<f64> = None;
    let mut t = -stop;
    let mut ht = h(t);
    while t < stop {
        let t2 = (t + step).min(stop);
        let h2 = h(t2);
        if ht >= 0.0 && h2 < 0.0 {
            let (mut lo, mut hi) = (t, t2);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if h(mid) >= 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let root = 0.5 * (lo + hi);
            if best.is_none_or(|b| (root - guess).abs() < (b - guess).abs()) {
                best = Some(root);
            }
        }
        t = t2;
        ht = h2;
    }
    match best {
        Some(b) => b,
        None if h(guess) > 0.0 => stop,
        None => -stop,
    }
}
