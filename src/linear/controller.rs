//! Each controller of SPEC §6 linearised at an operating point, as a sampled state-space
//! model at the control period T (the controllers run once per tick):
//!
//! ```text
//! s_{k+1} = A s_k + B v_k,   δd_k = C s_k + D v_k
//! v = [θ̂, θ̂̇, ψ̂, ψ̂̇, θ_r, θ̇_r, ψ_r, ψ̇_r]   (SI deviations)   δd = [down, up, left, right] [%]
//! ```
//!
//! - **LQR** (exact): the integrator z_{k+1} = z_k + T (y − r), U = U_trim(r) − K [y − r,
//!   ẏ − ṙ, z_{k+1}] (its anti-windup bound taken as inactive), and the allocator's inverse
//!   thrust curve on the motor that carries the thrust: δd = δU / T'(d).
//! - **PID** (exact where it applies): each motor whose duty lies strictly between its
//!   dead-zone edge and the ceiling runs K_P σe + K_D σė + I with I_{k+1} = I_k + K_I σ e T
//!   (σ = +1 for down/left, −1 for up/right; e in degrees, SPEC §1); a motor idling in its
//!   dead zone has no local effect and is left out (its integrator, which the conditional
//!   anti-windup may still move, is not modelled).
//! - **CFSF**: eq. 4.4–4.7 with the gates ½(sgn e + 1), ¼(sgn(∓e) + 1)(sgn v ∓ 1) taken at
//!   e = v = 0 (sgn 0 = 0): ½ and ¼, which is also their average over the four sign
//!   combinations. The simulator switches them every half cycle, so this is a
//!   describing-function reading, not a local derivative; expect a rough match only. Γ(θ)
//!   and the yaw cable trim (as LQR's) enter by their slopes; ÿ is the truth oracle's
//!   backward difference (ẏ_k − ẏ_{k−1})/T.
//! - **Fuzzy**: the local slope of the control surface at the operating point, by central
//!   differences of ±[`FUZZY_STEP`] universe units (the surface is piecewise smooth, with no
//!   closed-form derivative); Γ by its slope.
//! - **Open loop**: no feedback (a zero model).
//!
//! A motor at the clamp (0 or the ceiling) at the operating point has zero gain. Every
//! controller sees the estimate; the linearisation takes the estimate to be the true state
//! (`super` says so in its notes).
//!
//! Must not: run a controller, or see the true state.

use super::plant::MOTOR_SIGN_AXIS;
use super::{LinearError, OperatingPoint};
use crate::control::allocator::{Allocator, CfsfMotorGains};
use crate::control::fuzzy::{infer_pair, RuleTable};
use crate::control::gravity_comp::{thesis_down_pct, thesis_up_pct, GravityCompSource};
use crate::control::lqr::LqrDesign;
use crate::control::pid::PidMotorGains;
use crate::control::{ControllerKind, ControllerSection, YawCableComp};
use crate::model::Model;
use nalgebra::DMatrix;

/// Controller inputs v (module doc).
pub const CONTROLLER_INPUTS: usize = 8;
/// Step of the fuzzy surface's central differences [universe units].
pub const FUZZY_STEP: f64 = 0.5;

const DEG: f64 = 180.0 / std::f64::consts::PI;
const MOTORS: usize = 4;

/// A linear row over v.
type Row = [f64; CONTROLLER_INPUTS];

/// Indices into v of one axis: (y, ẏ, r, ṙ).
fn axis_idx(axis: usize) -> (usize, usize, usize, usize) {
    if axis == 0 {
        (0, 1, 4, 5)
    } else {
        (2, 3, 6, 7)
    }
}

/// e = r − y [deg] as a row.
/// The thesis controllers' error e = r − y [deg] and velocity v = ẏ − ṙ [deg/s] of `axis`
/// (0 pitch, 1 yaw) at the operating point (as `control::signals` computes them each tick).
fn op_error(op: &OperatingPoint, axis: usize) -> (f64, f64) {
    let (x, r) = (&op.state, &op.reference);
    if axis == 0 {
        (
            (r.theta_rad - x.theta_rad) * DEG,
            (x.theta_rate_rad_s - r.theta_rate_rad_s) * DEG,
        )
    } else {
        (
            (r.psi_rad - x.psi_rad) * DEG,
            (x.psi_rate_rad_s - r.psi_rate_rad_s) * DEG,
        )
    }
}

fn e_row(axis: usize) -> Row {
    let (y, _, r, _) = axis_idx(axis);
    let mut row = [0.0; CONTROLLER_INPUTS];
    row[r] = DEG;
    row[y] = -DEG;
    row
}

/// v = ẏ − ṙ [deg/s] as a row.
fn v_row(axis: usize) -> Row {
    let (_, yd, _, rd) = axis_idx(axis);
    let mut row = [0.0; CONTROLLER_INPUTS];
    row[yd] = DEG;
    row[rd] = -DEG;
    row
}

fn lin(terms: &[(f64, Row)]) -> Row {
    let mut out = [0.0; CONTROLLER_INPUTS];
    for (k, r) in terms {
        for (o, v) in out.iter_mut().zip(r) {
            *o += k * v;
        }
    }
    out
}

/// The sampled linear controller (module doc). Literature names A, B, C, D.
#[derive(Debug, Clone, PartialEq)]
#[allow(non_snake_case)]
pub struct LinearController {
    /// Which controller.
    pub kind: ControllerKind,
    /// State matrix (n_c × n_c).
    pub A: DMatrix<f64>,
    /// Input matrix (n_c × 8).
    pub B: DMatrix<f64>,
    /// Output matrix (4 × n_c).
    pub C: DMatrix<f64>,
    /// Feed-through (4 × 8).
    pub D: DMatrix<f64>,
    /// What was assumed (one sentence each).
    pub notes: Vec<String>,
}

/// Collects states and output rows while a controller is linearised.
struct Builder {
    a: Vec<(usize, usize, f64)>,
    b: Vec<Row>,
    c: Vec<(usize, usize, f64)>,
    d: [Row; MOTORS],
    notes: Vec<String>,
}

impl Builder {
    fn new() -> Self {
        Self {
            a: Vec::new(),
            b: Vec::new(),
            c: Vec::new(),
            d: [[0.0; CONTROLLER_INPUTS]; MOTORS],
            notes: Vec::new(),
        }
    }
    /// A new state s with s⁺ = a s + row · v; returns its index.
    fn state(&mut self, a: f64, row: Row) -> usize {
        let i = self.b.len();
        self.a.push((i, i, a));
        self.b.push(row);
        i
    }
    fn output(&mut self, motor: usize, row: Row, states: &[(usize, f64)]) {
        for (o, v) in self.d[motor].iter_mut().zip(&row) {
            *o += v;
        }
        for (s, k) in states {
            self.c.push((motor, *s, *k));
        }
    }
    fn finish(self, kind: ControllerKind, gate: [f64; MOTORS]) -> LinearController {
        let n = self.b.len();
        let mut a = DMatrix::zeros(n, n);
        for (r, c, v) in self.a {
            a[(r, c)] += v;
        }
        let mut b = DMatrix::zeros(n, CONTROLLER_INPUTS);
        for (r, row) in self.b.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                b[(r, c)] = *v;
            }
        }
        let mut cm = DMatrix::zeros(MOTORS, n);
        for (m, s, v) in self.c {
            cm[(m, s)] += v * gate[m];
        }
        let mut dm = DMatrix::zeros(MOTORS, CONTROLLER_INPUTS);
        for (m, row) in self.d.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                dm[(m, c)] = v * gate[m];
            }
        }
        LinearController {
            kind,
            A: a,
            B: b,
            C: cm,
            D: dm,
            notes: self.notes,
        }
    }
}

/// Slope of the static balance's net thrust U(θ) = −(M_g + M_cable,θ)/l_m [N/rad].
fn hover_slope(m: &Model, theta: f64) -> f64 {
    let (s, c) = theta.sin_cos();
    (m.grav_cos_nm * s + m.grav_sin_nm * c + m.k_c_theta) / m.l_m
}

/// The yaw cable trim U_ψ = k_cψ ψ_r / (l_t max(cos θ̂, 0.1)) ([`Model::yaw_cable_thrust_n`],
/// used by LQR and CFSF) differentiated over v [N per SI unit].
fn yaw_cable_row(m: &Model, op: &OperatingPoint) -> Row {
    let mut row = [0.0; CONTROLLER_INPUTS];
    let cos_hat = op.state.theta_rad.cos();
    row[6] = m.k_c_psi / (m.l_t * cos_hat.max(0.1));
    if cos_hat > 0.1 {
        let s = op.state.theta_rad.sin();
        row[0] = m.k_c_psi * op.reference.psi_rad * s / (m.l_t * cos_hat * cos_hat);
    }
    row
}

/// 1 / T'(d) of a motor [% per N] (0 where the curve is flat).
fn inverse_slope(m: &Model, motor: usize, duty: f64) -> f64 {
    let c = super::plant::motor_curve(m, motor);
    let t = c.steady_thrust_slope_n_per_pct(duty);
    if t > 0.0 {
        1.0 / t
    } else {
        0.0
    }
}

/// dΓ/dθ [% per rad] of the down and up motors (gravity_comp.rs).
fn gravity_slopes(source: GravityCompSource, m: &Model, theta: f64) -> (f64, f64) {
    match source {
        GravityCompSource::Off => (0.0, 0.0),
        GravityCompSource::Thesis => {
            let h = 1e-4;
            let deg = theta * DEG;
            let slope = |f: fn(f64) -> f64| (f(deg + h) - f(deg - h)) / (2.0 * h) * DEG;
            (slope(thesis_down_pct), slope(thesis_up_pct))
        }
        GravityCompSource::Model => {
            let u = m.hover_thrust_n(theta);
            let alloc = Allocator::new(&m.propulsion);
            let du = hover_slope(m, theta);
            if u > 0.0 {
                let d = alloc.inverse.down.duty_pct(u);
                (du * inverse_slope(m, 0, d), 0.0)
            } else if u < 0.0 {
                let d = alloc.inverse.up.duty_pct(-u);
                (0.0, -du * inverse_slope(m, 1, d))
            } else {
                (0.0, 0.0)
            }
        }
    }
}

/// Linearise the configured controller at `op` for control period `dt_s`; `model` is the
/// controller's own model (SPEC §2 form, as `control::build` makes it).
pub fn linearise(
    section: &ControllerSection,
    model: &Model,
    op: &OperatingPoint,
    dt_s: f64,
) -> Result<LinearController, LinearError> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(LinearError::BadPeriod { dt_s });
    }
    let ceiling = section.duty_ceiling_pct.clamp(0.0, 100.0);
    let duties = op.duties.to_array();
    let idle = Allocator::new(&model.propulsion).idle_pct().to_array();
    let eps = 1e-9;
    // The clamp of allocator::finish: a motor at 0 or at the ceiling has no local gain.
    let mut gate = [1.0; MOTORS];
    let mut b = Builder::new();
    for (i, g) in gate.iter_mut().enumerate() {
        if duties[i] <= eps || duties[i] >= ceiling - eps {
            *g = 0.0;
            b.notes.push(format!(
                "{} motor at the duty clamp ({:.2} %): no local gain",
                crate::propulsion::MOTOR_NAMES[i],
                duties[i]
            ));
        }
    }
    let above_idle = |i: usize| duties[i] > idle[i] + 1e-6;
    match section.kind {
        ControllerKind::OpenLoop => {
            b.notes.push("open loop: no feedback".into());
        }
        ControllerKind::Lqr => lqr(section, model, op, dt_s, &duties, &above_idle, &mut b)?,
        ControllerKind::Pid => pid(&section.pid, op, &idle, dt_s, &above_idle, &mut b),
        ControllerKind::Cfsf => cfsf(section, model, op, dt_s, &mut b),
        ControllerKind::Fuzzy => fuzzy(section, model, op, &mut b),
    }
    Ok(b.finish(section.kind, gate))
}

fn lqr(
    section: &ControllerSection,
    model: &Model,
    op: &OperatingPoint,
    dt: f64,
    duties: &[f64; 4],
    above_idle: &dyn Fn(usize) -> bool,
    b: &mut Builder,
) -> Result<(), LinearError> {
    let design = LqrDesign::new(model, &section.lqr, dt)
        .map_err(|e| LinearError::Controller(format!("lqr design: {e}")))?;
    for (axis, d) in [(0, &design.pitch), (1, &design.yaw)] {
        let (y, yd, r, rd) = axis_idx(axis);
        let (k0, k1, k2) = (d.K[0], d.K[1], d.K[2]);
        let mut z_in = [0.0; CONTROLLER_INPUTS];
        z_in[y] = dt;
        z_in[r] = -dt;
        let z = b.state(1.0, z_in);
        // U = trim − K0 (y − r) − K1 (ẏ − ṙ) − K2 (z + T (y − r)).
        let mut u = [0.0; CONTROLLER_INPUTS];
        u[y] = -(k0 + k2 * dt);
        u[r] = k0 + k2 * dt;
        u[yd] = -k1;
        u[rd] = k1;
        let th = op.reference.theta_rad;
        if axis == 0 {
            u[r] += hover_slope(model, th);
        } else {
            u = lin(&[(1.0, u), (1.0, yaw_cable_row(model, op))]);
        }
        // The allocator: the motor that carries the thrust turns δU into duty.
        let (pos, neg) = (2 * axis, 2 * axis + 1);
        let (motor, slope) = if above_idle(pos) {
            (pos, inverse_slope(model, pos, duties[pos]))
        } else if above_idle(neg) {
            (neg, -inverse_slope(model, neg, duties[neg]))
        } else {
            b.notes.push(format!(
                "lqr: both {} motors idle at the operating point: no local authority",
                if axis == 0 { "pitch" } else { "yaw" }
            ));
            continue;
        };
        b.output(motor, lin(&[(slope, u)]), &[(z, -k2 * slope)]);
    }
    b.notes
        .push("lqr: integral anti-windup bound taken as inactive".into());
    Ok(())
}

/// The PID pair (eq. 4.16/4.17). With anti-windup the integrator is frozen where the
/// operating point holds it still — |e| outside `integral_band_deg` (integral separation) or
/// the integral at ±`integral_limit_pct` (read back from the duty: I = d − idle − K_P σe −
/// K_D σė) — and then the loop is a PD one there.
fn pid(
    g: &crate::control::PidGains,
    op: &OperatingPoint,
    idle: &[f64; MOTORS],
    dt: f64,
    above_idle: &dyn Fn(usize) -> bool,
    b: &mut Builder,
) {
    let sets: [&PidMotorGains; 4] = [&g.pitch_down, &g.pitch_up, &g.yaw, &g.yaw];
    let duties = op.duties.to_array();
    for (i, (sign, axis)) in MOTOR_SIGN_AXIS.iter().enumerate() {
        if !above_idle(i) {
            b.notes.push(format!(
                "pid: {} motor idles in its dead zone: left out",
                crate::propulsion::MOTOR_NAMES[i]
            ));
            continue;
        }
        let m = sets[i];
        let e = e_row(*axis);
        let v = v_row(*axis);
        let (e_deg, v_dps) = op_error(op, *axis);
        let pd = sign * (m.k_p_pct_per_deg * e_deg - m.k_d_pct_per_dps * v_dps);
        let integral = duties[i] - idle[i] - pd;
        let outside_band = e_deg.abs() > m.integral_band_deg;
        let at_limit = integral.abs() >= m.integral_limit_pct - 1e-6;
        if g.anti_windup && (outside_band || at_limit) {
            b.notes.push(format!(
                "pid: {} integrator frozen at the operating point ({})",
                crate::propulsion::MOTOR_NAMES[i],
                if outside_band {
                    format!(
                        "|e| {:.2}° outside its band {}°",
                        e_deg.abs(),
                        m.integral_band_deg
                    )
                } else {
                    format!("at its limit {} %", m.integral_limit_pct)
                }
            ));
            // duty = K_P σe + K_D σė + I, I constant.
            let row = lin(&[
                (m.k_p_pct_per_deg * sign, e),
                (-m.k_d_pct_per_dps * sign, v),
            ]);
            b.output(i, row, &[]);
            continue;
        }
        let s = b.state(1.0, lin(&[(m.k_i_pct_per_deg_s * sign * dt, e)]));
        // duty = K_P σe + K_D σė + I_{k+1}, ė = −v (eq. 4.16/4.17).
        let row = lin(&[
            ((m.k_p_pct_per_deg + m.k_i_pct_per_deg_s * dt) * sign, e),
            (-m.k_d_pct_per_dps * sign, v),
        ]);
        b.output(i, row, &[(s, 1.0)]);
    }
}

/// The CFSF pair at e = v = 0 gates (module doc): (positive motor, negative motor) rows over
/// (e, v, a) as coefficient triples.
fn cfsf_coefficients(
    pos: &CfsfMotorGains,
    neg: &CfsfMotorGains,
    printed: bool,
) -> ([f64; 3], [f64; 3]) {
    // positive: (½ K_A K_V + ¼ K_V K_R)(K_P e − v) − ½ K_A a
    let kp =
        0.5 * pos.k_a_pct_per_dps2 * pos.k_v_per_s + 0.25 * pos.k_v_per_s * pos.k_r_pct_per_dps2;
    let p = [kp * pos.k_p_per_s, -kp, -0.5 * pos.k_a_pct_per_dps2];
    // negative: ½ K_A (K_V (−K_P e + v) + a) + ¼ K_V K_R (∓K_P e + v)
    let ka = 0.5 * neg.k_a_pct_per_dps2 * neg.k_v_per_s;
    let kr = 0.25 * neg.k_v_per_s * neg.k_r_pct_per_dps2;
    let reactive_e = if printed {
        neg.k_p_per_s
    } else {
        -neg.k_p_per_s
    };
    let n = [
        -ka * neg.k_p_per_s + kr * reactive_e,
        ka + kr,
        0.5 * neg.k_a_pct_per_dps2,
    ];
    (p, n)
}

fn cfsf(section: &ControllerSection, model: &Model, op: &OperatingPoint, dt: f64, b: &mut Builder) {
    let g = &section.cfsf;
    let (gd, gu) = gravity_slopes(g.gravity, model, op.state.theta_rad);
    // The yaw cable trim enters through the inverse curve of the motor that carries it (the
    // left one for U_ψ ≥ 0, as the allocator splits it): [left, right] duty per N.
    let cable_row = yaw_cable_row(model, op);
    let cable = match g.yaw_cable {
        YawCableComp::Off => [0.0, 0.0],
        YawCableComp::Model => {
            let u = model.yaw_cable_thrust_n(op.state.theta_rad, op.reference.psi_rad);
            let inv = &Allocator::new(&model.propulsion).inverse;
            if u >= 0.0 {
                [inverse_slope(model, 2, inv.left.duty_pct(u)), 0.0]
            } else {
                [0.0, -inverse_slope(model, 3, inv.right.duty_pct(-u))]
            }
        }
    };
    for axis in 0..2 {
        let (_, yd, _, _) = axis_idx(axis);
        // ÿ = (ẏ_k − ẏ_{k−1}) / T: a state holding the last rate.
        let mut q_in = [0.0; CONTROLLER_INPUTS];
        q_in[yd] = 1.0;
        let q = b.state(0.0, q_in);
        let mut a_row = [0.0; CONTROLLER_INPUTS];
        a_row[yd] = DEG / dt;
        let a_state = -DEG / dt;
        let (pos_g, neg_g) = if axis == 0 {
            (&g.pitch_down, &g.pitch_up)
        } else {
            (&g.yaw, &g.yaw)
        };
        let (p, n) = cfsf_coefficients(pos_g, neg_g, g.printed_reactive);
        let (e, v) = (e_row(axis), v_row(axis));
        for (motor, c, grav) in [(2 * axis, p, gd), (2 * axis + 1, n, gu)] {
            let mut row = lin(&[(c[0], e), (c[1], v), (c[2], a_row)]);
            if axis == 0 {
                row[0] += grav;
            } else if let Some(k) = cable.get(motor - 2) {
                row = lin(&[(1.0, row), (*k, cable_row)]);
            }
            b.output(motor, row, &[(q, c[2] * a_state)]);
        }
    }
    b.notes.push(
        "cfsf: sign gates averaged (½, ¼ at e = v = 0): a describing-function reading of a switching law; rough".into(),
    );
    b.notes
        .push("cfsf: ÿ from the truth oracle's backward difference of the rate".into());
}

fn fuzzy(section: &ControllerSection, model: &Model, op: &OperatingPoint, b: &mut Builder) {
    let f = &section.fuzzy;
    let x = &op.state;
    let r = &op.reference;
    let theta_for_gravity = if f.gravity_at_reference {
        r.theta_rad
    } else {
        x.theta_rad
    };
    let (gd, gu) = gravity_slopes(f.gravity, model, theta_for_gravity);
    for axis in 0..2 {
        let (cfg, table): (_, &RuleTable) = if axis == 0 {
            (&f.pitch, &f.pitch_rules)
        } else {
            (&f.yaw, &f.yaw_rules)
        };
        let (e0, v0) = op_error(op, axis);
        let ein = e0 * cfg.e_scale_per_deg;
        let din = (v0 - cfg.rate_demand_per_s * e0) * cfg.edot_scale_per_dps;
        let h = FUZZY_STEP;
        let de = |k: usize| {
            let p = infer_pair(table, ein + h, din);
            let m = infer_pair(table, ein - h, din);
            (pick(p, k) - pick(m, k)) / (2.0 * h)
        };
        let dd = |k: usize| {
            let p = infer_pair(table, ein, din + h);
            let m = infer_pair(table, ein, din - h);
            (pick(p, k) - pick(m, k)) / (2.0 * h)
        };
        let (e, v) = (e_row(axis), v_row(axis));
        // δe_in = s_e δe; δė_in = s_ė (δv − λ δe).
        let ein_row = lin(&[(cfg.e_scale_per_deg, e)]);
        let din_row = lin(&[
            (cfg.edot_scale_per_dps, v),
            (-cfg.edot_scale_per_dps * cfg.rate_demand_per_s, e),
        ]);
        // infer_pair gives (down, up) for pitch and (right, left) for yaw (fuzzy/mod.rs).
        let motors: [(usize, usize); 2] = if axis == 0 {
            [(0, 0), (1, 1)]
        } else {
            [(3, 0), (2, 1)]
        };
        for (motor, k) in motors {
            let out = cfg.k_out_pct / 100.0;
            let mut row = lin(&[(out * de(k), ein_row), (out * dd(k), din_row)]);
            if axis == 0 {
                let grav = if motor == 0 { gd } else { gu };
                let at = if f.gravity_at_reference { 4 } else { 0 };
                row[at] += grav;
            }
            b.output(motor, row, &[]);
        }
    }
    b.notes.push(format!(
        "fuzzy: local slope of the control surface by central differences (±{FUZZY_STEP} universe units)"
    ));
}

fn pick(p: (f64, f64), k: usize) -> f64 {
    if k == 0 {
        p.0
    } else {
        p.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RigState;
    use crate::trajectory::Reference;

    #[test]
    fn cfsf_yaw_cable_trim_enters_the_linearisation_by_its_slope() {
        // The trim is the only difference between yaw_cable = model and off, so the two
        // linearisations must differ by its derivative, taken here from the controller.
        use crate::control::{CfsfController, YawCableComp};
        use crate::estimation::Estimate;
        let model = Model::from_params(&crate::control::test_params(), false);
        let on = ControllerSection {
            kind: ControllerKind::Cfsf,
            ..ControllerSection::default()
        };
        let mut off = on.clone();
        off.cfsf.yaw_cable = YawCableComp::Off;
        let ceiling = on.duty_ceiling_pct;
        let c_on = CfsfController::new(on.cfsf.clone(), &model, ceiling);
        let c_off = CfsfController::new(off.cfsf.clone(), &model, ceiling);
        let x0 = RigState {
            theta_rad: 0.2,
            psi_rad: 0.4,
            ..RigState::default()
        };
        let r0 = Reference {
            theta_rad: 0.2,
            psi_rad: 0.4,
            ..Reference::default()
        };
        let duties = |c: &CfsfController, r: &Reference, x: RigState| {
            let e = Estimate {
                state: x,
                ..Estimate::default()
            };
            c.raw_duties(r, &e).expect("finite").0
        };
        let left = |c: &CfsfController, r: &Reference, x: RigState| duties(c, r, x).left;
        let trim = |r: &Reference, x: RigState| left(&c_on, r, x) - left(&c_off, r, x);
        let h = 1e-6;
        let (r_up, x_up) = (
            Reference {
                psi_rad: 0.4 + h,
                ..r0
            },
            RigState {
                theta_rad: 0.2 + h,
                ..x0
            },
        );
        let by_ref = (trim(&r_up, x0) - trim(&r0, x0)) / h;
        let by_theta = (trim(&r0, x_up) - trim(&r0, x0)) / h;
        assert!(by_ref > 0.0 && by_theta > 0.0, "{by_ref} {by_theta}");
        let op = |c: &CfsfController| OperatingPoint {
            state: x0,
            duties: duties(c, &r0, x0),
            reference: r0,
        };
        let l_on = linearise(&on, &model, &op(&c_on), 0.005).expect("linear");
        let l_off = linearise(&off, &model, &op(&c_off), 0.005).expect("linear");
        for (col, want) in [(6, by_ref), (0, by_theta)] {
            let got = l_on.D[(2, col)] - l_off.D[(2, col)];
            assert!(
                (got - want).abs() < 1e-4 * want.abs(),
                "column {col}: {got} vs {want}"
            );
            assert_eq!(
                l_on.D[(3, col)],
                l_off.D[(3, col)],
                "right motor, column {col}"
            );
        }
    }

    #[test]
    fn pid_linearisation_reproduces_the_controller_on_a_small_step() {
        // One tick of the real PID against its linear model from rest at the operating point.
        use crate::control::{Controller, PidController};
        use crate::estimation::Estimate;
        let p = crate::control::test_params();
        let model = Model::from_params(&p, false);
        let section = ControllerSection {
            kind: ControllerKind::Pid,
            ..ControllerSection::default()
        };
        let dt = 0.005;
        let mut c = PidController::new(section.pid.clone(), &model, section.duty_ceiling_pct);
        let th = 0.2;
        let est = |x: RigState| Estimate {
            state: x,
            ..Estimate::default()
        };
        let x0 = RigState {
            theta_rad: th,
            ..RigState::default()
        };
        let r0 = Reference {
            theta_rad: th + 0.02,
            ..Reference::default()
        };
        let d = c.update(0.0, &r0, &est(x0), dt);
        let op = OperatingPoint {
            state: x0,
            duties: d,
            reference: r0,
        };
        let l = linearise(&section, &model, &op, dt).expect("linear");
        // A second tick with the reference moved by δ: duty change = D δv + C s (s = I − I0
        // = K_I σ e T from the first tick's integration, deviations taken from zero).
        let delta = 1e-4;
        let r1 = Reference {
            theta_rad: r0.theta_rad + delta,
            ..r0
        };
        let mut c2 = c.clone();
        let d1 = c2.update(0.0, &r1, &est(x0), dt);
        let d0 = c.update(0.0, &r0, &est(x0), dt);
        let got = d1.down - d0.down;
        let want = l.D[(0, 4)] * delta;
        assert!(
            (got - want).abs() < 1e-6 * want.abs().max(1e-9),
            "{got} vs {want}"
        );
    }
}
