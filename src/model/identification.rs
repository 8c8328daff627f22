//! Identification (SPEC §2, §3): per-motor thrust curves from a static thrust table
//! (Table 3.2 layout) and the lumped gravity/cable coefficients from a static pitch table
//! (Table 3.4 layout), then masses consistent with the fit. `dtras identify` calls this, and the
//! shipped `assets/params/default.toml` is its output on the thesis tables.
//!
//! Decisions (see docs/decisions.md):
//! - Table 3.2 holds two sweeps: rows where one duty rises and the other stays fixed. A row
//!   whose swept duty is below 50 % (no ESC pulse above zero throttle) measures the other, idling motor: it is not a
//!   point of the swept motor's curve, which gets a zero-speed dead-zone point there instead.
//! - The force column is the net force T_down − T_up. In the down sweep the up motor idles, so
//!   its measured thrust at that duty is added back.
//! - The yaw motors were never measured: they are assumed to share the up motor's curve.
//! - Table 3.4 row 10 (55.5 %, −48.5°) repeats the duty of row 9 with another angle, and row 11
//!   (56.5 %) repeats row 10's angle. SPEC §11: both readings are fitted — (A) row 10 read as
//!   56 %, (B) row 11 dropped — and a third, row 10 dropped, for comparison; the smallest RMS
//!   is used, all are reported.
//! - The static balance is fitted jointly with a zero-throttle duty d0 per ESC (up, down;
//!   SPEC §11): the curves measured on the thrust stand are shifted by d0 − 50 on the rig
//!   (`MotorParams::curve`). The yaw ESCs keep the nominal 50 % (never measured).
//! - m_cm is not identifiable from static data: the fit pins the sin θ coefficient to its
//!   bound (m_cm ≥ 0); the file records it as assumed, with what would identify it.

use super::params::{IdentificationReport, MotorParams, Param, ParamSet, Provenance};
use crate::error::FileError;
use crate::files::Table;
use crate::propulsion::{MotorCurve, PerMotor};
use crate::units::{deg_to_rad, rad_to_deg, rpm_to_rad_s};
use nalgebra::{Matrix3, Vector3};
use std::fmt::Write as _;
use std::path::Path;

/// Air density used for C_T [kg/m³] (SPEC §3).
pub const RHO_KG_M3: f64 = 1.225;
/// Propeller radius: 5" props [m] (SPEC §3).
pub const PROP_RADIUS_M: f64 = 2.5 * 0.0254;

/// The fitted curve of one motor with its residuals.
#[derive(Debug, Clone)]
pub struct MotorFit {
    /// The curve.
    pub curve: MotorCurve,
    /// RMS thrust residual T − k_T ω² [N].
    pub rms_n: f64,
    /// Worst thrust residual [N] and its file line.
    pub worst_n: (f64, usize),
    /// Number of rows used.
    pub rows_used: usize,
}

/// Everything identify produces.
#[derive(Debug, Clone)]
pub struct Identification {
    /// The parameter set to write.
    pub params: ParamSet,
    /// Up motor fit.
    pub up: MotorFit,
    /// Down motor fit.
    pub down: MotorFit,
}

struct Sweep {
    /// true = up motor swept.
    up: bool,
    rows: Vec<usize>,
}

fn split_sweeps(t: &Table, path: &Path) -> Result<Vec<Sweep>, FileError> {
    let (cu, cd) = (t.col("pwm_up_pct"), t.col("pwm_down_pct"));
    let mut sweeps: Vec<Sweep> = Vec::new();
    let mut i = 0;
    let n = t.rows.len();
    while i < n {
        // A sweep starts at row i; its direction is decided by the next row.
        if i + 1 >= n {
            return Err(FileError::at(
                path,
                t.lines[i],
                None,
                "a sweep needs at least two rows",
            ));
        }
        let (u0, d0) = (t.rows[i][cu], t.rows[i][cd]);
        let (u1, d1) = (t.rows[i + 1][cu], t.rows[i + 1][cd]);
        let up = if d1 == d0 && u1 > u0 {
            true
        } else if u1 == u0 && d1 > d0 {
            false
        } else {
            return Err(FileError::at(
                path,
                t.lines[i + 1],
                None,
                "rows must form sweeps in which one duty rises and the other stays fixed",
            ));
        };
        let mut rows = vec![i, i + 1];
        let mut j = i + 2;
        while j < n {
            let (u, d) = (t.rows[j][cu], t.rows[j][cd]);
            let (pu, pd) = (t.rows[j - 1][cu], t.rows[j - 1][cd]);
            let cont = if up {
                d == pd && u > pu
            } else {
                u == pu && d > pd
            };
            if !cont {
                break;
            }
            rows.push(j);
            j += 1;
        }
        sweeps.push(Sweep { up, rows });
        i = j;
    }
    Ok(sweeps)
}

fn fit_motor(
    t: &Table,
    sweep: &Sweep,
    other_idle_thrust: impl Fn(f64) -> f64,
    path: &Path,
) -> Result<MotorFit, FileError> {
    let (cu, cd, cf, cr, ci) = (
        t.col("pwm_up_pct"),
        t.col("pwm_down_pct"),
        t.col("force_n"),
        t.col("rpm"),
        t.col("current_a"),
    );
    let (cs, co) = if sweep.up { (cu, cd) } else { (cd, cu) };
    let mut duty = Vec::new();
    let mut rpm = Vec::new();
    let mut cur = Vec::new();
    let mut thrust = Vec::new();
    let mut lines = Vec::new();
    let mut last_undriven: Option<f64> = None;
    for &r in &sweep.rows {
        let row = &t.rows[r];
        let d = row[cs];
        if d < 50.0 {
            last_undriven = Some(d);
            continue;
        }
        let net = row[cf];
        // force = T_down − T_up; the other motor idles at row[co].
        let th = if sweep.up {
            -net + other_idle_thrust(row[co])
        } else {
            net + other_idle_thrust(row[co])
        };
        duty.push(d);
        rpm.push(row[cr]);
        cur.push(row[ci]);
        thrust.push(th);
        lines.push(t.lines[r]);
    }
    if duty.len() < 2 {
        return Err(FileError::whole(
            path,
            "a motor sweep needs two driven rows (duty > 50 %)",
        ));
    }
    // Least squares through the origin: T = k ω² (eq. 3.26).
    let (mut num, mut den) = (0.0, 0.0);
    for (t_n, r) in thrust.iter().zip(&rpm) {
        let w2 = rpm_to_rad_s(*r).powi(2);
        num += t_n * w2;
        den += w2 * w2;
    }
    let k = num / den;
    let mut sq = 0.0;
    let mut worst = (0.0f64, 0usize);
    for ((t_n, r), line) in thrust.iter().zip(&rpm).zip(&lines) {
        let e = t_n - k * rpm_to_rad_s(*r).powi(2);
        sq += e * e;
        if e.abs() > worst.0.abs() {
            worst = (e, *line);
        }
    }
    // Dead-zone edge: extrapolate the first two driven points to zero speed, but never below a
    // duty at which the motor was seen not to be driven.
    let slope = (rpm[1] - rpm[0]) / (duty[1] - duty[0]);
    let mut edge = duty[0] - rpm[0] / slope;
    if let Some(u) = last_undriven {
        edge = edge.max(u);
    }
    edge = edge.min(duty[0] - 1e-3);
    let mut dz = vec![edge];
    dz.extend(&duty);
    let mut sp = vec![0.0];
    sp.extend(&rpm);
    let mut cu_a = vec![0.0];
    cu_a.extend(&cur);
    let mut th_n = vec![0.0];
    th_n.extend(thrust.iter().map(|v| v.max(0.0)));
    let curve = MotorCurve {
        duty_pct: dz,
        speed_rpm: sp,
        current_a: cu_a,
        thrust_n: th_n,
        k_thrust_n_s2: k,
    };
    curve
        .validate()
        .map_err(|e| FileError::whole(path, e.to_string()))?;
    Ok(MotorFit {
        curve,
        rms_n: (sq / thrust.len() as f64).sqrt(),
        worst_n: worst,
        rows_used: thrust.len(),
    })
}

/// Measured masses and lengths of SPEC §2 (Tables 2.1, 2.3, 2.6).
fn measured(name: &str) -> Param {
    let m = Provenance::Measured;
    match name {
        "l_m" => Param::new(0.266, "m", m, "Table 2.1"),
        "l_t" => Param::new(0.242, "m", m, "Table 2.1"),
        "l_c" => Param::new(0.203, "m", m, "Table 2.1"),
        "m_mb" => Param::new(0.155, "kg", m, "Table 2.1"),
        "m_tb" => Param::new(0.145, "kg", m, "Table 2.1"),
        "m_cb" => Param::new(0.080, "kg", m, "Table 2.1"),
        _ => Param::new(
            0.0731,
            "kg",
            m,
            "Tables 2.3, 2.6: two motors (31.7 g) + two props (4.85 g)",
        ),
    }
}

/// Assumed pitch-unit holder mass [kg]: not weighed in the thesis; one of m_ms/m_ts must be
/// assumed because the static data fix only A l_t − B l_m.
pub const ASSUMED_M_MS_KG: f64 = 0.010;

/// Run the identification on a thrust table and a static pitch table.
pub fn identify(thrust_path: &Path, static_path: &Path) -> Result<Identification, FileError> {
    let thrust = Table::read(
        thrust_path,
        &["pwm_up_pct", "pwm_down_pct", "force_n", "rpm", "current_a"],
    )?;
    let stat = Table::read(static_path, &["pwm_up_pct", "pwm_down_pct", "pitch_deg"])?;
    identify_tables(&thrust, thrust_path, &stat, static_path)
}

/// Identification on tables already read.
pub fn identify_tables(
    thrust: &Table,
    thrust_path: &Path,
    stat: &Table,
    static_path: &Path,
) -> Result<Identification, FileError> {
    let sweeps = split_sweeps(thrust, thrust_path)?;
    let up_sweep = sweeps.iter().find(|s| s.up).ok_or_else(|| {
        FileError::whole(
            thrust_path,
            "no up-motor sweep (rows with pwm_up_pct rising, pwm_down_pct fixed)",
        )
    })?;
    let down_sweep = sweeps.iter().find(|s| !s.up).ok_or_else(|| {
        FileError::whole(
            thrust_path,
            "no down-motor sweep (rows with pwm_down_pct rising, pwm_up_pct fixed)",
        )
    })?;
    // The down motor is off during the up sweep (its duty is ≤ 50 %); fit the up motor first,
    // then use its measured idle thrust to correct the down sweep.
    let up = fit_motor(thrust, up_sweep, |_| 0.0, thrust_path)?;
    let (cu, cf) = (thrust.col("pwm_up_pct"), thrust.col("force_n"));
    let up_measured: Vec<(f64, f64)> = up_sweep
        .rows
        .iter()
        .map(|&r| (thrust.rows[r][cu], -thrust.rows[r][cf]))
        .collect();
    let up_idle = |d: f64| -> f64 {
        up_measured
            .iter()
            .find(|(u, _)| (*u - d).abs() < 1e-9)
            .map(|(_, t)| *t)
            .unwrap_or_else(|| up.curve.steady_thrust_n(d))
    };
    let down = fit_motor(thrust, down_sweep, up_idle, thrust_path)?;

    // Static moment balance per row of Table 3.4: l_m U + a cos θ + b sin θ + c θ = 0, with
    // U from the ESC-offset curves (SPEC §11): fitted for both readings of the doubtful rows.
    let readings = readings_of(stat, static_path)?;
    let fits: Vec<BalanceFit> = readings
        .iter()
        .map(|r| fit_balance(stat, static_path, r, &up.curve, &down.curve))
        .collect::<Result<_, _>>()?;
    let Some(chosen) = (0..fits.len()).min_by(|&i, &j| fits[i].rms_deg.total_cmp(&fits[j].rms_deg))
    else {
        return Err(FileError::whole(static_path, "no static rows to fit"));
    };
    let fit = &fits[chosen];
    let reading = &readings[chosen];
    let [a, b, c, shift_up, shift_down] = fit.x;
    let l_m = measured("l_m").value;
    let g = 9.81;
    let l_t = measured("l_t").value;
    let l_c = measured("l_c").value;
    // a = g(A l_t − B l_m), −b = g C l_c (SPEC §2).
    let c_lump = -b / (g * l_c);
    // The fit pins b to its bound (m_cm ≥ 0, SPEC §11): rounding must not make it negative.
    let m_cm = (c_lump - measured("m_cb").value / 2.0).max(0.0);
    let b_lump = measured("m_mb").value / 2.0 + measured("m_mm").value + ASSUMED_M_MS_KG;
    let a_lump = (a / g + b_lump * l_m) / l_t;
    let m_ts = a_lump - measured("m_tb").value / 2.0 - measured("m_tm").value;
    if m_cm < 0.0 || m_ts < 0.0 {
        return Err(FileError::whole(static_path, format!("fitted coefficients imply a negative mass (m_cm = {m_cm:.4} kg, m_ts = {m_ts:.4} kg)")));
    }
    let fitted = Provenance::Fitted;
    let assumed = Provenance::Assumed;
    let mp = |fit: &MotorFit, prov: Provenance, src: String, esc_zero: f64| MotorParams {
        provenance: prov,
        source: src,
        esc_zero_duty_pct: esc_zero,
        duty_pct: fit.curve.duty_pct.clone(),
        speed_rpm: fit.curve.speed_rpm.clone(),
        current_a: fit.curve.current_a.clone(),
        thrust_n: fit.curve.thrust_n.clone(),
        k_thrust_n_s2: fit.curve.k_thrust_n_s2,
        c_t: fit.curve.c_t(RHO_KG_M3, PROP_RADIUS_M),
    };
    let tname = file_name(thrust_path);
    let sname = file_name(static_path);
    let params = ParamSet {
        name: format!("identified from {tname} and {sname}"),
        l_m: measured("l_m"),
        l_t: measured("l_t"),
        l_c: measured("l_c"),
        m_mb: measured("m_mb"),
        m_tb: measured("m_tb"),
        m_cb: measured("m_cb"),
        m_mm: measured("m_mm"),
        m_tm: measured("m_tm"),
        m_ms: Param::new(
            ASSUMED_M_MS_KG,
            "kg",
            assumed,
            "not weighed; one holder mass must be assumed (static data fix only A l_t − B l_m)",
        ),
        m_ts: Param::new(
            m_ts,
            "kg",
            fitted,
            "from the fitted cos θ coefficient g(A l_t − B l_m) with m_ms assumed",
        ),
        m_cm: Param::new(
            m_cm,
            "kg",
            assumed,
            "not identifiable from static data: the fit of the sin θ coefficient g C l_c pins it to its bound m_cm ≥ 0 (SPEC §11); a free-oscillation test (inertia against stiffness) would identify it",
        ),
        g: Param::new(g, "m/s^2", Provenance::Measured, "SPEC §2"),
        k_p: Param::new(
            0.012,
            "N*m*s/rad",
            assumed,
            "chosen so step responses keep the thesis pattern (SPEC §9); docs/decisions.md",
        ),
        k_y: Param::new(
            0.010,
            "N*m*s/rad",
            assumed,
            "chosen so yaw is slower than pitch (SPEC §9); docs/decisions.md",
        ),
        k_c_theta: Param::new(-c, "N*m/rad", fitted, "linear cable term of the static fit"),
        theta_c0: Param::new(0.0, "rad", assumed, "cable rest angle: level beam"),
        k_c_psi: Param::new(
            0.002,
            "N*m/rad",
            assumed,
            "soft yaw cable spring (SPEC §2 default ±180° soft range)",
        ),
        theta_max: Param::new(
            deg_to_rad(85.0),
            "rad",
            Provenance::Measured,
            "pitch stops at ±85° (SPEC §2)",
        ),
        tau_m: Param::new(
            0.05,
            "s",
            assumed,
            "thesis identified it but printed no number (SPEC §2)",
        ),
        yaw_reaction: Param::new(
            0.0,
            "N*m/N",
            assumed,
            "rotor reaction coupling, off by default (SPEC §3)",
        ),
        rho: Param::new(RHO_KG_M3, "kg/m^3", assumed, "SPEC §3"),
        prop_radius: Param::new(
            PROP_RADIUS_M,
            "m",
            Provenance::Measured,
            "5 inch propellers (SPEC §3)",
        ),
        motors: PerMotor {
            down: mp(
                &down,
                fitted,
                format!("{tname}: down-motor sweep, idle up-motor thrust added back; ESC zero-throttle duty fitted on {sname}"),
                50.0 + shift_down,
            ),
            up: mp(
                &up,
                fitted,
                format!("{tname}: up-motor sweep; ESC zero-throttle duty fitted on {sname}"),
                50.0 + shift_up,
            ),
            left: mp(
                &up,
                assumed,
                "never measured: assumed equal to the up motor, nominal ESC zero throttle".into(),
                50.0,
            ),
            right: mp(
                &up,
                assumed,
                "never measured: assumed equal to the up motor, nominal ESC zero throttle".into(),
                50.0,
            ),
        },
        identification: Some(IdentificationReport {
            thrust_table: tname,
            static_table: sname,
            gravity_cos_nm: a,
            gravity_sin_nm: b,
            cable_linear_nm_per_rad: c,
            angle_residual_rms_deg: fit.rms_deg,
            angle_residual_worst_deg: fit.worst_deg,
            angle_residual_worst_row: fit.worst_row,
            angle_residual_deg: fit.resid_deg.clone(),
            excluded_rows: reading.excluded.clone(),
            excluded_reason: reading.reasons.clone(),
            reread_rows: reading.reread.iter().map(|r| r.0).collect(),
            reread_pwm_up_pct: reading.reread.iter().map(|r| r.1).collect(),
            reading: reading.name.clone(),
            readings: readings.iter().map(|r| r.name.clone()).collect(),
            readings_rms_deg: fits.iter().map(|f| f.rms_deg).collect(),
            readings_worst_deg: fits.iter().map(|f| f.worst_deg).collect(),
            esc_zero_duty_up_pct: 50.0 + shift_up,
            esc_zero_duty_down_pct: 50.0 + shift_down,
        }),
    };
    Ok(Identification { params, up, down })
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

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
struct Reading {
    /// What this reading does, for the report.
    name: String,
    /// Rows (1-based) left out.
    excluded: Vec<usize>,
    /// Why each excluded row was left out.
    reasons: Vec<String>,
    /// Rows (1-based) read with another up-motor duty [%].
    reread: Vec<(usize, f64)>,
}

/// The readings of the static table to try: as it is when no row is doubtful; else, for the
/// doubtful row i (it repeats row i−1's duties with another angle), (A) row i read at the
/// midpoint of its neighbours' swept duties, (B) row i kept and row i+1 dropped when its angle
/// repeats row i's (SPEC §11: row 10 as 56 %, or row 11 dropped).
fn readings_of(stat: &Table, path: &Path) -> Result<Vec<Reading>, FileError> {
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
        return Ok(vec![Reading {
            name: "every row as printed".into(),
            excluded: Vec::new(),
            reasons: Vec::new(),
            reread: Vec::new(),
        }]);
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
    if out.is_empty() {
        return Err(FileError::whole(path, "no reading of the static table"));
    }
    Ok(out)
}

/// The static balance fitted on one reading.
#[derive(Debug, Clone)]
struct BalanceFit {
    /// a [N·m], b [N·m], c [N·m/rad], up and down ESC duty shifts d0 − 50 [%].
    x: [f64; 5],
    /// Per-row angle residual, model − measured [deg] (0 for excluded rows).
    resid_deg: Vec<f64>,
    /// RMS over the rows used [deg].
    rms_deg: f64,
    /// Worst residual [deg] and its row (1-based).
    worst_deg: f64,
    /// Row of the worst residual.
    worst_row: usize,
}

/// Fit l_m U + a cos θ + b sin θ + c θ = 0 with U = T_down(d − δ_down) − T_up(d − δ_up)
/// (SPEC §2 balance, §11 ESC offsets τ = clamp((d − d0)/50, 0, 1), δ = d0 − 50) to the rows
/// of `reading`: a linear least-squares start for (a, b, c), then Nelder–Mead on the angle
/// residuals (what a user compares) from a few starting offsets. Each row's model angle is
/// the stable equilibrium nearest the measurement, or the stop when none exists.
fn fit_balance(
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

/// Human-readable report of a fit (what `dtras identify` prints).
pub fn report(id: &Identification) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Thrust curves (T = k_T ω², eq. 3.26):");
    for (name, f) in [("up", &id.up), ("down", &id.down)] {
        let _ = writeln!(
            s,
            "  {name:>4}: k_T = {:.6e} N/(rad/s)^2, C_T = {:.5}, dead zone {:.2} %, rows {}, RMS {:.4} N, worst {:+.4} N (line {})",
            f.curve.k_thrust_n_s2,
            f.curve.c_t(RHO_KG_M3, PROP_RADIUS_M),
            f.curve.dead_zone_pct(),
            f.rows_used,
            f.rms_n,
            f.worst_n.0,
            f.worst_n.1
        );
    }
    if let Some(r) = &id.params.identification {
        let _ = writeln!(s, "Static balance l_m U + a cos θ + b sin θ + c θ = 0:");
        let _ = writeln!(
            s,
            "  a = {:+.6} N*m, b = {:+.6} N*m, c = {:+.6} N*m/rad",
            r.gravity_cos_nm, r.gravity_sin_nm, r.cable_linear_nm_per_rad
        );
        let _ = writeln!(
            s,
            "  ESC zero-throttle duty d0 (τ = clamp((d − d0)/50, 0, 1)): up {:.3} %, down {:.3} %",
            r.esc_zero_duty_up_pct, r.esc_zero_duty_down_pct
        );
        for ((name, rms), worst) in r
            .readings
            .iter()
            .zip(&r.readings_rms_deg)
            .zip(&r.readings_worst_deg)
        {
            let mark = if *name == r.reading { "used" } else { "    " };
            let _ = writeln!(
                s,
                "  {mark} {name}: angle RMS {rms:.3} deg, worst {worst:+.3} deg"
            );
        }
        let _ = writeln!(
            s,
            "  angle residual (used, the smaller RMS): RMS {:.3} deg, worst {:+.3} deg (row {})",
            r.angle_residual_rms_deg, r.angle_residual_worst_deg, r.angle_residual_worst_row
        );
        for why in &r.excluded_reason {
            let _ = writeln!(s, "  excluded: {why}");
        }
    }
    let p = &id.params;
    let _ = writeln!(s, "Masses consistent with the fit: m_ts = {:.4} kg (fitted), m_ms = {:.4} kg (assumed); m_cm = {:.4} kg is not identifiable from static data (pinned to its bound; a free-oscillation test would identify it)", p.m_ts.value, p.m_ms.value, p.m_cm.value);
    s
}
