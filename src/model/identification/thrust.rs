//! Thrust curves from a static thrust table (Table 3.2 layout): its sweeps, and each motor's
//! curve with its dead zone and thrust coefficient (SPEC §3, eq. 3.26).
//!
//! Must not: know about the static pitch table.

use super::MotorFit;
use crate::error::FileError;
use crate::files::Table;
use crate::propulsion::MotorCurve;
use crate::units::rpm_to_rad_s;
use std::path::Path;

pub(super) struct Sweep {
    /// true = up motor swept.
    pub(super) up: bool,
    /// Data rows of the sweep (0-based).
    pub(super) rows: Vec<usize>,
}

pub(super) fn split_sweeps(t: &Table, path: &Path) -> Result<Vec<Sweep>, FileError> {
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

pub(super) fn fit_motor(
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
