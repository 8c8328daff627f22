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
//!
//! Files: `thrust.rs` (Table 3.2's sweeps and curves), `balance.rs` (Table 3.4's readings, the
//! static fit with the ESC offsets, the balance's equilibrium), this file (the parameter set
//! and the report).

mod balance;
mod thrust;

pub use balance::solve_balance;
use balance::{fit_balance, readings_of, BalanceFit};
use thrust::{fit_motor, split_sweeps};

use super::params::{IdentificationReport, MotorParams, Param, ParamSet, Provenance};
use crate::error::FileError;
use crate::files::Table;
use crate::propulsion::{MotorCurve, PerMotor};
use crate::units::deg_to_rad;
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

/// Measured masses and lengths of SPEC §2 (Tables 2.1, 2.3, 2.6).
pub(super) fn measured(name: &str) -> Param {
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
    let readings = readings_of(stat);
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
        esc_zero_duty_std_pct: None,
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
        inertia_scale_theta: None,
        inertia_scale_psi: None,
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
        dynamic_identification: None,
    };
    Ok(Identification { params, up, down })
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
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
