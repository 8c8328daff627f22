//! The plant of SPEC §2–3 linearised at an operating point with analytic Jacobians: rigid
//! body ([`Model::body_jacobian`], the same derivatives the EKF uses) plus the four motor
//! lags and the duty → speed and thrust curves, as a continuous model
//!
//! ```text
//! states  x = [θ, θ̇, ψ, ψ̇, ω_down, ω_up, ω_left, ω_right]
//! inputs  u = [d_down, d_up, d_left, d_right]   [% duty]
//! outputs y = [θ, θ̇, ψ, ψ̇]
//! ω̇_i = (ω_ss(d_i) − ω_i)/τ_m                    (SPEC §3, first-order lag)
//! T_i = k(d_i) ω_i²                               (eq. 3.26 with the tick's local k)
//! U_θ = T_down − T_up,  U_ψ = T_left − T_right     (SPEC §1)
//! ```
//!
//! so δT_i = 2 k ω δω_i + k'(d) ω² δd_i: the simulator holds k(d) for the tick, so a duty
//! step changes thrust at once by k'(d)ω² δd and then through the lag (their sum is the
//! slope of the static thrust curve). The curve slopes are those of the table segment the
//! operating duty lies in: a motor at or below its dead-zone edge, or at saturation, has no
//! local authority.
//!
//! Must not: simulate, or linearise at a pitch stop (refused: the stop is not smooth).

use super::state_space::{Domain, StateSpace};
use super::{LinearError, OperatingPoint};
use crate::model::Model;
use crate::propulsion::MotorCurve;
use nalgebra::DMatrix;

/// Plant states (module doc).
pub const PLANT_STATES: usize = 8;
/// Plant inputs: the four duties.
pub const PLANT_INPUTS: usize = 4;
/// Plant outputs: θ, θ̇, ψ, ψ̇.
pub const PLANT_OUTPUTS: usize = 4;
/// Closest an operating point may come to a pitch stop [rad] (1°).
pub const STOP_MARGIN_RAD: f64 = 0.017_453_292_519_943_295;

/// Torque sign of each motor on its axis (SPEC §1) and the axis index (0 pitch, 1 yaw).
pub const MOTOR_SIGN_AXIS: [(f64, usize); 4] = [(1.0, 0), (-1.0, 0), (1.0, 1), (-1.0, 1)];

/// The curve of motor `i` in the order down, up, left, right.
pub(crate) fn motor_curve(model: &Model, i: usize) -> &MotorCurve {
    let c = &model.propulsion.curves;
    match i {
        0 => &c.down,
        1 => &c.up,
        2 => &c.left,
        _ => &c.right,
    }
}

/// The continuous linear plant at `op` (module doc).
#[allow(non_snake_case)]
pub fn continuous(model: &Model, op: &OperatingPoint) -> Result<StateSpace, LinearError> {
    op.validate()?;
    let x = &op.state;
    if x.theta_rad.abs() > model.theta_max - STOP_MARGIN_RAD {
        return Err(LinearError::AtStop {
            theta_rad: x.theta_rad,
            theta_max_rad: model.theta_max,
        });
    }
    let duties = op.duties.to_array();
    let tau_inv = model.inv_tau_m;
    // Steady speeds, local thrust coefficients and their duty slopes at the operating duties.
    let mut w = [0.0; 4];
    let mut k = [0.0; 4];
    let mut dk = [0.0; 4];
    let mut dw = [0.0; 4];
    for i in 0..4 {
        let (c, d) = (motor_curve(model, i), duties[i]);
        w[i] = c.steady_speed_rad_s(d);
        k[i] = c.local_k_thrust(d);
        dk[i] = c.local_k_thrust_slope(d);
        dw[i] = c.steady_speed_slope_rad_s_per_pct(d);
    }
    let thrust = |i: usize| k[i] * w[i] * w[i];
    let u_theta = thrust(0) - thrust(1);
    let u_psi = thrust(2) - thrust(3);
    let j = model.body_jacobian(x, u_theta, u_psi);
    let mut A = DMatrix::zeros(PLANT_STATES, PLANT_STATES);
    let mut B = DMatrix::zeros(PLANT_STATES, PLANT_INPUTS);
    A[(0, 1)] = 1.0;
    A[(2, 3)] = 1.0;
    for c in 0..4 {
        A[(1, c)] = j.theta_dd[c];
        A[(3, c)] = j.psi_dd[c];
    }
    for (i, (sign, axis)) in MOTOR_SIGN_AXIS.iter().enumerate() {
        // ∂U_axis/∂ω_i and ∂U_axis/∂d_i (direct, through k(d)).
        let du_dw = sign * 2.0 * k[i] * w[i];
        let du_dd = sign * dk[i] * w[i] * w[i];
        A[(1, 4 + i)] = j.theta_dd_du[*axis] * du_dw;
        A[(3, 4 + i)] = j.psi_dd_du[*axis] * du_dw;
        A[(4 + i, 4 + i)] = -tau_inv;
        B[(1, i)] = j.theta_dd_du[*axis] * du_dd;
        B[(3, i)] = j.psi_dd_du[*axis] * du_dd;
        B[(4 + i, i)] = dw[i] * tau_inv;
    }
    let mut C = DMatrix::zeros(PLANT_OUTPUTS, PLANT_STATES);
    for r in 0..PLANT_OUTPUTS {
        C[(r, r)] = 1.0;
    }
    StateSpace::new(
        A,
        B,
        C,
        DMatrix::zeros(PLANT_OUTPUTS, PLANT_INPUTS),
        Domain::Continuous,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::dynamics::Torques;
    use crate::model::{PlantState, RigState};
    use crate::propulsion::{MotorDuties, PerMotor};
    use crate::trajectory::Reference;

    fn model() -> Model {
        let p = crate::control::test_params();
        let mut m = Model::from_params(&p, false);
        m.yaw_reaction = 0.01; // every coupling term in play
        m
    }

    /// The simulator's own derivative, from the public RK4 step over a tiny interval.
    fn sim_derivative(m: &Model, s: &PlantState, d: &MotorDuties) -> [f64; 8] {
        let h = 1e-6;
        let cmd = m.propulsion.command(d);
        let n = m.rk4_step(s, &cmd, &Torques::default(), h);
        let (a, b) = (pack(s), pack(&n));
        std::array::from_fn(|i| (b[i] - a[i]) / h)
    }

    fn pack(s: &PlantState) -> [f64; 8] {
        let w = s.motor_rad_s;
        let b = s.body;
        [
            b.theta_rad,
            b.theta_rate_rad_s,
            b.psi_rad,
            b.psi_rate_rad_s,
            w.down,
            w.up,
            w.left,
            w.right,
        ]
    }

    #[test]
    fn linear_plant_matches_finite_differences_of_the_simulated_plant() {
        let m = model();
        let duties = MotorDuties {
            down: 57.0,
            up: 53.0,
            left: 61.0,
            right: 55.0,
        };
        let body = RigState {
            theta_rad: 0.3,
            theta_rate_rad_s: 0.0,
            psi_rad: 0.4,
            psi_rate_rad_s: 0.0,
        };
        let op = OperatingPoint {
            state: body,
            duties,
            reference: Reference::default(),
        };
        let g = continuous(&m, &op).expect("plant");
        let w0 = m.propulsion.steady_speeds_rad_s(&duties);
        let s0 = PlantState {
            body,
            motor_rad_s: w0,
        };
        let shifted = |c: usize, eps: f64| {
            let mut a = pack(&s0);
            a[c] += eps;
            PlantState {
                body: RigState::from_array([a[0], a[1], a[2], a[3]]),
                motor_rad_s: PerMotor::from_array([a[4], a[5], a[6], a[7]]),
            }
        };
        // State columns, central differences.
        for c in 0..8 {
            let eps = if c < 4 { 1e-3 } else { 1.0 };
            let fp = sim_derivative(&m, &shifted(c, eps), &duties);
            let fm = sim_derivative(&m, &shifted(c, -eps), &duties);
            for r in 0..8 {
                let fd = (fp[r] - fm[r]) / (2.0 * eps);
                let an = g.A[(r, c)];
                assert!(
                    (fd - an).abs() < 2e-3 * an.abs().max(1.0),
                    "A[{r},{c}]: {an} vs {fd}"
                );
            }
        }
        // Input columns (duty steps inside the table segment).
        for c in 0..4 {
            let eps = 0.01;
            let step = |e: f64| {
                let mut d = duties.to_array();
                d[c] += e;
                sim_derivative(&m, &s0, &MotorDuties::from_array(d))
            };
            let (fp, fm) = (step(eps), step(-eps));
            for r in 0..8 {
                let fd = (fp[r] - fm[r]) / (2.0 * eps);
                let an = g.B[(r, c)];
                assert!(
                    (fd - an).abs() < 2e-3 * an.abs().max(1e-3),
                    "B[{r},{c}]: {an} vs {fd}"
                );
            }
        }
    }

    #[test]
    fn an_operating_point_at_the_pitch_stop_is_refused() {
        let m = model();
        let op = OperatingPoint {
            state: RigState {
                theta_rad: m.theta_max,
                ..RigState::default()
            },
            duties: MotorDuties::splat(55.0),
            reference: Reference::default(),
        };
        assert!(matches!(
            continuous(&m, &op),
            Err(LinearError::AtStop { .. })
        ));
    }
}
