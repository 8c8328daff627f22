//! The process model of the model-based filters: Euler-forward discretisation of the rigid-body
//! equations of SPEC §2 (thesis eq. 3.76, with SPEC's signs and Coriolis term; the thesis's
//! printed form when the model is `thesis_exact`), its analytic Jacobian (eq. 3.77–3.81,
//! evaluated anywhere, not only at the equilibrium), and the net thrusts from the applied
//! duties at steady motor speed.
//!
//! Simplifications, written down in docs/estimation.md: the motors are taken at their steady
//! speed for the duties (no τ_m lag state), disturbances are unknown (zero), and the pitch stop
//! is applied to the predicted state as the plant applies it (the Jacobian is that of the
//! unconstrained model).
//!
//! Must not: allocate, or see the true state.

use super::state::{StateMatrix, StateVector, PSI, PSI_RATE, THETA, THETA_RATE};
use crate::model::dynamics::Torques;
use crate::model::{Model, RigState};
use crate::propulsion::{MotorCommand, MotorDuties, PerMotor};

/// Net thrusts driving the model [N] (SPEC §1: U_θ = T_down − T_up, U_ψ = T_left − T_right).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProcessInput {
    /// U_θ [N].
    pub u_theta_n: f64,
    /// U_ψ [N].
    pub u_psi_n: f64,
}

/// How the filter turns the applied duties into thrust.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThrustInput {
    /// Thrust at the steady motor speed of the duties (the thesis's u = f(duty)).
    SteadyState,
    /// The motor speeds follow the duties through the first-order lag τ_m of SPEC §3, run open
    /// loop inside the filter (deterministic, not a filter state); thrust from those speeds.
    MotorLag,
}

/// The discretised model x_{k+1} = f(x_k, u_k) and its Jacobian.
#[derive(Debug, Clone)]
pub struct ProcessModel {
    model: Model,
    thrust_input: ThrustInput,
    last_duties: Option<MotorDuties>,
    last_cmd: MotorCommand,
    last_input: ProcessInput,
    motor_rad_s: PerMotor<f64>,
    /// The motor lag's decay e^(−dt/τ_m) and the step it is for (the control period: the
    /// same every tick, so `exp` runs once).
    decay: (f64, f64),
}

impl ProcessModel {
    /// Wrap a model (thrust at steady motor speed).
    pub fn new(model: Model) -> Self {
        Self::with_thrust_input(model, ThrustInput::SteadyState)
    }

    /// Wrap a model, choosing how duties become thrust.
    pub fn with_thrust_input(model: Model, thrust_input: ThrustInput) -> Self {
        Self {
            model,
            thrust_input,
            last_duties: None,
            last_cmd: MotorCommand::default(),
            last_input: ProcessInput::default(),
            motor_rad_s: PerMotor::splat(0.0),
            decay: (f64::NAN, 1.0),
        }
    }

    /// How duties become thrust.
    pub fn thrust_input(&self) -> ThrustInput {
        self.thrust_input
    }

    /// Change how duties become thrust (the motor-lag model keeps its speeds).
    pub fn set_thrust_input(&mut self, thrust_input: ThrustInput) {
        self.thrust_input = thrust_input;
    }

    /// Restart the motor-lag model with the motors at `motor_rad_s` (stopped at a start).
    pub fn reset_motors(&mut self, motor_rad_s: PerMotor<f64>) {
        self.motor_rad_s = motor_rad_s;
    }

    /// Net thrusts over a step of `dt_s` under the applied duties: at steady speed, or through
    /// the motor lag (trapezoidal average of the thrust at the step's start and end speeds,
    /// with the exact first-order response for constant duties).
    pub fn input_over_step(&mut self, duties: &MotorDuties, dt_s: f64) -> ProcessInput {
        let steady = self.input_for(duties);
        if self.thrust_input == ThrustInput::SteadyState || !(dt_s.is_finite() && dt_s > 0.0) {
            return steady;
        }
        let cmd = self.last_cmd;
        if self.decay.0 != dt_s {
            self.decay = (dt_s, (-dt_s * self.model.inv_tau_m).exp());
        }
        let decay = self.decay.1;
        let w0 = self.motor_rad_s;
        let w1 = w0.zip_with(cmd.w_ss_rad_s, |w, ss| ss + (w - ss) * decay);
        let (t0, t1) = (cmd.thrusts_n(&w0), cmd.thrusts_n(&w1));
        self.motor_rad_s = w1;
        ProcessInput {
            u_theta_n: 0.5 * ((t0.down - t0.up) + (t1.down - t1.up)),
            u_psi_n: 0.5 * ((t0.left - t0.right) + (t1.left - t1.right)),
        }
    }

    /// The wrapped model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Net thrusts for the applied duties at steady motor speed (one table lookup, cached
    /// while the duties do not change). Non-finite duties count as motors off.
    pub fn input_for(&mut self, duties: &MotorDuties) -> ProcessInput {
        if self.last_duties.as_ref() == Some(duties) {
            return self.last_input;
        }
        let d = if duties.is_finite() {
            *duties
        } else {
            MotorDuties::zero()
        };
        let cmd = self.model.propulsion.command(&d);
        let t = cmd.thrusts_n(&cmd.w_ss_rad_s);
        let u = ProcessInput {
            u_theta_n: t.down - t.up,
            u_psi_n: t.left - t.right,
        };
        self.last_duties = Some(*duties);
        self.last_cmd = cmd;
        self.last_input = u;
        u
    }

    /// Continuous accelerations [θ̈, ψ̈] at x (SPEC §2, no disturbance).
    #[inline]
    pub fn accelerations(&self, x: &StateVector, u: &ProcessInput) -> [f64; 2] {
        let s = RigState::from_array([x[THETA], x[THETA_RATE], x[PSI], x[PSI_RATE]]);
        self.model
            .accelerations(&s, u.u_theta_n, u.u_psi_n, &Torques::default())
    }

    /// Euler-forward step (eq. 3.76): x⁺ = x + dt ẋ, then the pitch stop (SPEC §2).
    #[inline]
    pub fn predict(&self, x: &StateVector, u: &ProcessInput, dt_s: f64) -> StateVector {
        let mut n = self.predict_unconstrained(x, u, dt_s);
        self.apply_stops(&mut n);
        n
    }

    /// The pitch stops on a predicted state: θ held at ±θ_max, the rate into the stop zeroed.
    #[inline]
    pub fn apply_stops(&self, n: &mut StateVector) {
        let lim = self.model.theta_max;
        if n[THETA] >= lim {
            n[THETA] = lim;
            n[THETA_RATE] = n[THETA_RATE].min(0.0);
        } else if n[THETA] <= -lim {
            n[THETA] = -lim;
            n[THETA_RATE] = n[THETA_RATE].max(0.0);
        }
    }

    /// Euler-forward step without the pitch stop (what the Jacobian differentiates).
    #[inline]
    pub fn predict_unconstrained(
        &self,
        x: &StateVector,
        u: &ProcessInput,
        dt_s: f64,
    ) -> StateVector {
        let [thdd, psdd] = self.accelerations(x, u);
        StateVector::new(
            x[THETA] + dt_s * x[THETA_RATE],
            x[THETA_RATE] + dt_s * thdd,
            x[PSI] + dt_s * x[PSI_RATE],
            x[PSI_RATE] + dt_s * psdd,
        )
    }

    /// Analytic Jacobian ∂f/∂x of the Euler step at (x, u) (eq. 3.77 with every entry of the
    /// SPEC §2 model, eq. 3.78–3.81 being its values at the equilibrium): I + dt ∂ẋ/∂x, the
    /// continuous part from [`Model::body_jacobian`] (shared with `crate::linear`).
    pub fn jacobian(&self, x: &StateVector, u: &ProcessInput, dt_s: f64) -> StateMatrix {
        let s = RigState::from_array([x[THETA], x[THETA_RATE], x[PSI], x[PSI_RATE]]);
        let j = self.model.body_jacobian(&s, u.u_theta_n, u.u_psi_n);
        let (a_th, a_w, a_om) = (j.theta_dd[0], j.theta_dd[1], j.theta_dd[3]);
        let (b_th, b_w, b_ps, b_om) = (j.psi_dd[0], j.psi_dd[1], j.psi_dd[2], j.psi_dd[3]);
        let h = dt_s;
        StateMatrix::new(
            1.0,
            h,
            0.0,
            0.0,
            h * a_th,
            1.0 + h * a_w,
            0.0,
            h * a_om,
            0.0,
            0.0,
            1.0,
            h,
            h * b_th,
            h * b_w,
            h * b_ps,
            1.0 + h * b_om,
        )
    }

    /// Central finite-difference Jacobian (for tests and checks), step `h` per component.
    pub fn jacobian_fd(&self, x: &StateVector, u: &ProcessInput, dt_s: f64, h: f64) -> StateMatrix {
        let mut j = StateMatrix::zeros();
        for k in 0..4 {
            let mut xp = *x;
            let mut xm = *x;
            xp[k] += h;
            xm[k] -= h;
            let d = (self.predict_unconstrained(&xp, u, dt_s)
                - self.predict_unconstrained(&xm, u, dt_s))
                / (2.0 * h);
            j.set_column(k, &d);
        }
        j
    }

    /// Net thrusts that hold the model still at θ⁰ with U_ψ = 0 (the thesis's equilibrium).
    pub fn equilibrium_input(&self, theta0_rad: f64) -> ProcessInput {
        ProcessInput {
            u_theta_n: self.model.hover_thrust_n(theta0_rad),
            u_psi_n: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ParamSet;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn model(thesis_exact: bool) -> Model {
        let p = ParamSet::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/params/default.toml"
        )))
        .expect("default params");
        let mut m = Model::from_params(&p, thesis_exact);
        // Exercise every term of the Jacobian.
        m.yaw_reaction = 0.01;
        m.k_c_psi = m.k_c_psi.max(0.002);
        m
    }

    #[test]
    fn analytic_jacobian_equals_central_differences_at_random_states() {
        for exact in [false, true] {
            let pm = ProcessModel::new(model(exact));
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            for _ in 0..200 {
                let x = StateVector::new(
                    rng.random_range(-1.4..1.4),
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                );
                let u = ProcessInput {
                    u_theta_n: rng.random_range(-1.0..1.0),
                    u_psi_n: rng.random_range(-1.0..1.0),
                };
                let dt = 1.0 / 110.0;
                let a = pm.jacobian(&x, &u, dt);
                let n = pm.jacobian_fd(&x, &u, dt, 1e-5);
                for i in 0..4 {
                    for j in 0..4 {
                        let err = (a[(i, j)] - n[(i, j)]).abs();
                        let scale = a[(i, j)].abs().max(n[(i, j)].abs()).max(1e-3);
                        assert!(
                            err <= 1e-6 * scale,
                            "exact={exact} ({i},{j}): {} vs {} at {x:?}",
                            a[(i, j)],
                            n[(i, j)]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn jacobian_at_the_equilibrium_has_the_structure_of_eq_3_77() {
        let mut m = model(false);
        // Reaction torque (optional, default off) would turn the hover thrust into yaw torque.
        m.yaw_reaction = 0.0;
        let pm = ProcessModel::new(m);
        let u = pm.equilibrium_input(0.0);
        let dt = 0.01;
        let a = pm.jacobian(&StateVector::zeros(), &u, dt);
        let m = pm.model();
        assert_eq!(a[(0, 1)], dt);
        assert_eq!(a[(1, 2)], 0.0);
        assert_eq!(a[(1, 3)], 0.0);
        // Eq. 3.79 and 3.81.
        assert!((a[(1, 1)] - (1.0 - m.k_p / m.j_theta * dt)).abs() < 1e-15);
        assert!((a[(3, 3)] - (1.0 - m.k_y / m.j_psi(0.0) * dt)).abs() < 1e-15);
        // The equilibrium input holds the model still.
        let n = pm.predict(&StateVector::zeros(), &u, dt);
        assert!(n.amax() < 1e-12, "{n:?}");
    }

    #[test]
    fn motor_lag_input_approaches_the_steady_thrust_with_time_constant_tau_m() {
        let m = model(false);
        let tau = 1.0 / m.inv_tau_m;
        let mut lag = ProcessModel::with_thrust_input(m.clone(), ThrustInput::MotorLag);
        let mut steady = ProcessModel::new(m);
        let d = MotorDuties {
            down: 60.0,
            up: 0.0,
            left: 56.0,
            right: 0.0,
        };
        let u_ss = steady.input_over_step(&d, 0.005);
        assert!(u_ss.u_theta_n > 0.0 && u_ss.u_psi_n > 0.0);
        let first = lag.input_over_step(&d, 0.005);
        assert!(
            first.u_theta_n < 0.1 * u_ss.u_theta_n,
            "motors start stopped"
        );
        // After one τ the speed is at 1 − 1/e of its final value, thrust ∝ ω².
        let n = (tau / 0.005).round() as usize;
        let mut u = first;
        for _ in 1..n {
            u = lag.input_over_step(&d, 0.005);
        }
        let frac = (u.u_theta_n / u_ss.u_theta_n).sqrt();
        assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 0.03, "{frac}");
        for _ in 0..(20 * n) {
            u = lag.input_over_step(&d, 0.005);
        }
        assert!((u.u_theta_n / u_ss.u_theta_n - 1.0).abs() < 1e-6);
        lag.set_thrust_input(ThrustInput::SteadyState);
        assert_eq!(lag.input_over_step(&d, 0.005), u_ss);
    }

    #[test]
    fn prediction_respects_the_pitch_stop() {
        let pm = ProcessModel::new(model(false));
        let lim = pm.model().theta_max;
        let x = StateVector::new(lim - 1e-4, 1.0, 0.0, 0.0);
        let n = pm.predict(&x, &ProcessInput::default(), 0.01);
        assert_eq!(n[THETA], lim);
        assert!(n[THETA_RATE] <= 0.0);
    }
}
