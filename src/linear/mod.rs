//! The closed loop of a scenario linearised at an operating point (issue 14 item 2): the
//! plant with analytic Jacobians ([`plant`]), the controller ([`controller`]), and from them
//! the models a frequency-response measurement is compared with:
//!
//! - the plant from one motor's duty to an axis angle, continuous (C (jωI − A)⁻¹ B + D) and
//!   sampled (zero-order hold at the control period, as the simulator applies duties);
//! - the loop transfer L of an axis, broken at one motor's duty (the others' loops closed);
//!   its gain and phase margins ([`margins`]);
//! - the closed loop from a chirp's injection point to the angle.
//!
//! The loop is sampled-data: at tick k the controller reads x_k, its duties hold until
//! k + 1. So the loop models are sampled (x_{k+1} = Φ x_k + Γ d_k), exact for the simulator
//! up to the linearisation, and evaluated at z = e^{j2πfT}. A reference chirp adds c to the
//! reference and ċ to its rate, so its model is H(f) = G_c(z) + j2πf G_ċ(z).
//!
//! Estimator: the controllers are linearised as if they saw the true state (the `truth`
//! estimator, whose estimate is the sampled state); any other estimator is noted as taken to
//! be ideal. The operating point (state, duties, reference) comes from the caller, usually the
//! simulated rig settled before the chirp.
//!
//! Must not: run the simulation, or read files.

pub mod controller;
pub mod margins;
pub mod plant;
pub mod state_space;

pub use controller::LinearController;
pub use margins::{margins, Margins};
pub use state_space::{Domain, StateSpace};

use crate::estimation::EstimatorKind;
use crate::model::{Model, RigState};
use crate::propulsion::MotorDuties;
use crate::scenario::Scenario;
use crate::trajectory::{Axis, Injection, Motor, Reference};
use nalgebra::{Complex, DMatrix};

/// Log-spaced frequencies the margins are searched on (≈ 90 per decade at 200 Hz control).
pub const MARGIN_GRID_POINTS: usize = 500;

/// Why a linearisation or a linear model failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinearError {
    /// Matrices of a state-space model do not fit together.
    #[error("state-space shapes do not fit: A {a:?}, B {b:?}, C {c:?}, D {d:?}")]
    Shape {
        /// A (rows, columns).
        a: (usize, usize),
        /// B.
        b: (usize, usize),
        /// C.
        c: (usize, usize),
        /// D.
        d: (usize, usize),
    },
    /// A matrix entry is NaN or infinite.
    #[error("matrix {what} has a non-finite entry at (column-major) index {index}")]
    NonFinite {
        /// Which matrix.
        what: &'static str,
        /// Its column-major index.
        index: usize,
    },
    /// The sample period is not a finite number > 0.
    #[error("sample period must be a finite number > 0 s, got {dt_s}")]
    BadPeriod {
        /// The period [s].
        dt_s: f64,
    },
    /// λI − A is singular at this frequency (a pole on the axis / unit circle).
    #[error("the model has a pole at {f_hz} Hz on the frequency axis")]
    SingularAt {
        /// Frequency [Hz].
        f_hz: f64,
    },
    /// An input or output index outside the model.
    #[error("no channel from input {input} to output {output} (model has {inputs} inputs, {outputs} outputs)")]
    NoSuchChannel {
        /// Input asked for.
        input: usize,
        /// Output asked for.
        output: usize,
        /// Inputs of the model.
        inputs: usize,
        /// Outputs of the model.
        outputs: usize,
    },
    /// The operating point sits at a pitch stop, where the model is not smooth.
    #[error("operating point θ = {theta_rad} rad is at the pitch stop (±{theta_max_rad} rad)")]
    AtStop {
        /// θ [rad].
        theta_rad: f64,
        /// The stop [rad].
        theta_max_rad: f64,
    },
    /// An operating-point value is non-finite or out of range.
    #[error("operating point {field} = {value} is not usable")]
    BadOperatingPoint {
        /// Which value (`duties.down`, `state.theta_rad`, …).
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// The controller could not be linearised (e.g. its design failed).
    #[error("{0}")]
    Controller(String),
}

/// Where the loop is linearised: the state, the duties that hold it and the reference.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OperatingPoint {
    /// Rigid-body state (rates usually 0).
    pub state: RigState,
    /// Duties applied there [%] (after the clamp); the motors at their steady speeds.
    pub duties: MotorDuties,
    /// The reference there (value and rate).
    pub reference: Reference,
}

impl OperatingPoint {
    /// Check every value is finite and every duty in [0, 100] %.
    pub fn validate(&self) -> Result<(), LinearError> {
        let x = &self.state;
        let r = &self.reference;
        let d = &self.duties;
        for (field, value) in [
            ("state.theta_rad", x.theta_rad),
            ("state.theta_rate_rad_s", x.theta_rate_rad_s),
            ("state.psi_rad", x.psi_rad),
            ("state.psi_rate_rad_s", x.psi_rate_rad_s),
            ("reference.theta_rad", r.theta_rad),
            ("reference.theta_rate_rad_s", r.theta_rate_rad_s),
            ("reference.psi_rad", r.psi_rad),
            ("reference.psi_rate_rad_s", r.psi_rate_rad_s),
        ] {
            if !value.is_finite() {
                return Err(LinearError::BadOperatingPoint { field, value });
            }
        }
        for (field, value) in [
            ("duties.down", d.down),
            ("duties.up", d.up),
            ("duties.left", d.left),
            ("duties.right", d.right),
        ] {
            if !(value.is_finite() && (0.0..=100.0).contains(&value)) {
                return Err(LinearError::BadOperatingPoint { field, value });
            }
        }
        Ok(())
    }
}

/// What the measured output of a loop model is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Output {
    /// The axis angle (θ or ψ) [rad].
    Angle(Axis),
    /// Minus the controller's duty on one motor [%] (the return ratio of a broken loop).
    NegatedCommand(Motor),
}

/// The scenario's loop linearised at one operating point (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Linearisation {
    /// Where it was linearised.
    pub operating_point: OperatingPoint,
    /// The continuous plant: 8 states, 4 duties in, [θ, θ̇, ψ, ψ̇] out.
    pub plant: StateSpace,
    /// The plant sampled with a zero-order hold at the control period.
    pub plant_sampled: StateSpace,
    /// The controller, sampled at the control period.
    pub controller: LinearController,
    /// Control period T [s].
    pub dt_s: f64,
    /// What was assumed (estimator, controller approximations), one sentence each.
    pub notes: Vec<String>,
}

fn axis_index(axis: Axis) -> usize {
    match axis {
        Axis::Pitch => 0,
        Axis::Yaw => 2,
    }
}

impl Linearisation {
    /// Linearise `scenario`'s plant and controller at `op` (module doc).
    pub fn new(scenario: &Scenario, op: &OperatingPoint) -> Result<Self, LinearError> {
        op.validate()?;
        let f = &scenario.file;
        let dt_s = 1.0 / f.rates.control_hz;
        let plant_model = Model::from_params(&scenario.params, f.thesis_exact);
        let plant = plant::continuous(&plant_model, op)?;
        let plant_sampled = plant.zoh(dt_s)?;
        // The controllers' own model is always the SPEC §2 form (control::build).
        let ctrl_model = Model::from_params(&scenario.params, false);
        let controller = controller::linearise(&f.controller, &ctrl_model, op, dt_s)?;
        let mut notes = Vec::new();
        match f.estimator.kind {
            EstimatorKind::Truth => {
                if f.estimator.truth.quantize_encoders {
                    notes.push("estimator: encoder quantisation ignored".to_string());
                }
            }
            k => notes.push(format!(
                "estimator `{}` taken as ideal: the controller is linearised on the true sampled state",
                k.as_str()
            )),
        }
        notes.extend(controller.notes.iter().cloned());
        Ok(Self {
            operating_point: *op,
            plant,
            plant_sampled,
            controller,
            dt_s,
            notes,
        })
    }

    /// The motor of `axis` with the most local thrust authority (the one working at the
    /// operating point); the positive motor when neither works.
    pub fn active_motor(&self, axis: Axis) -> Motor {
        let row = axis_index(axis) + 1;
        let (pos, neg) = (Motor::positive(axis), Motor::negative(axis));
        let auth = |m: Motor| self.plant.A[(row, 4 + m.index())].abs();
        if auth(neg) > auth(pos) {
            neg
        } else {
            pos
        }
    }

    /// The continuous plant from `motor`'s duty [%] to `axis`'s angle [rad].
    pub fn plant_siso(&self, axis: Axis, motor: Motor) -> Result<StateSpace, LinearError> {
        self.plant.siso(motor.index(), axis_index(axis))
    }

    /// The sampled (zero-order hold) plant from `motor`'s duty to `axis`'s angle.
    pub fn plant_sampled_siso(&self, axis: Axis, motor: Motor) -> Result<StateSpace, LinearError> {
        self.plant_sampled.siso(motor.index(), axis_index(axis))
    }

    /// The closed loop from a chirp at `inject` to `axis`'s angle. Reference injection: two
    /// inputs (c into the reference [rad], ċ into its rate [rad/s]); output injection: one
    /// input, c [%] added to `motor`'s duty.
    pub fn closed_loop(
        &self,
        axis: Axis,
        inject: Injection,
        motor: Motor,
    ) -> Result<StateSpace, LinearError> {
        match inject {
            Injection::Reference => {
                let r = 4 + axis_index(axis);
                let mut e_r = DMatrix::zeros(4, 2);
                e_r[(r - 4, 0)] = 1.0;
                e_r[(r - 3, 1)] = 1.0;
                self.assemble([true; 4], &e_r, &DMatrix::zeros(4, 2), Output::Angle(axis))
            }
            Injection::Output => {
                let mut g = DMatrix::zeros(4, 1);
                g[(motor.index(), 0)] = 1.0;
                self.assemble([true; 4], &DMatrix::zeros(4, 1), &g, Output::Angle(axis))
            }
        }
    }

    /// The closed-loop response at `f_hz` from the chirp to the angle (for a reference chirp
    /// G_c + j2πf G_ċ, module doc) [rad/rad or rad/%].
    pub fn closed_loop_response(
        &self,
        model: &StateSpace,
        inject: Injection,
        f_hz: f64,
    ) -> Result<Complex<f64>, LinearError> {
        let h = model.response(f_hz)?;
        Ok(match inject {
            Injection::Reference => {
                h[(0, 0)] + h[(0, 1)] * Complex::new(0.0, std::f64::consts::TAU * f_hz)
            }
            Injection::Output => h[(0, 0)],
        })
    }

    /// The loop transfer L broken at `motor`'s duty: L = −(controller duty on `motor`) per
    /// unit duty injected there, every other motor's loop closed (sampled).
    pub fn loop_transfer(&self, motor: Motor) -> Result<StateSpace, LinearError> {
        let mut mask = [true; 4];
        mask[motor.index()] = false;
        let mut g = DMatrix::zeros(4, 1);
        g[(motor.index(), 0)] = 1.0;
        self.assemble(
            mask,
            &DMatrix::zeros(4, 1),
            &g,
            Output::NegatedCommand(motor),
        )
    }

    /// Gain and phase margins of the loop broken at `motor` (0.001 Hz up to just below the
    /// Nyquist frequency, [`MARGIN_GRID_POINTS`] log-spaced points, crossovers refined by
    /// bisection).
    pub fn margins(&self, motor: Motor) -> Result<Margins, LinearError> {
        let l = self.loop_transfer(motor)?;
        let nyquist = 0.5 / self.dt_s;
        Ok(margins(&l, 1e-3, 0.999 * nyquist, MARGIN_GRID_POINTS))
    }

    /// Eigenvalues of the whole closed loop (z-plane), every loop closed.
    pub fn closed_loop_poles(&self) -> Result<Vec<Complex<f64>>, LinearError> {
        let m = self.assemble(
            [true; 4],
            &DMatrix::zeros(4, 1),
            &DMatrix::zeros(4, 1),
            Output::Angle(Axis::Pitch),
        )?;
        Ok(m.poles())
    }

    /// The sampled loop with the controller's duty channels in `feedback` closed, external
    /// inputs w entering the reference through `e_r` (4 × n_w, rows θ_r, θ̇_r, ψ_r, ψ̇_r) and
    /// the duties through `g_in` (4 × n_w):
    ///
    /// ```text
    /// v = [C_p x; E_r w],  u_c = C_c s + D_c v,  d = F u_c + G w
    /// x⁺ = Φ x + Γ d,      s⁺ = A_c s + B_c v
    /// ```
    #[allow(non_snake_case)]
    fn assemble(
        &self,
        feedback: [bool; 4],
        e_r: &DMatrix<f64>,
        g_in: &DMatrix<f64>,
        output: Output,
    ) -> Result<StateSpace, LinearError> {
        let (phi, gam) = (&self.plant_sampled.A, &self.plant_sampled.B);
        let c = &self.controller;
        let (np, nc, nw) = (phi.nrows(), c.A.nrows(), e_r.ncols());
        // v = Mx x + Mw w.
        let mut mx = DMatrix::zeros(8, np);
        mx.view_mut((0, 0), (4, np))
            .copy_from(&self.plant_sampled.C);
        let mut mw = DMatrix::zeros(8, nw);
        mw.view_mut((4, 0), (4, nw)).copy_from(e_r);
        let mut f = DMatrix::zeros(4, 4);
        for (i, on) in feedback.iter().enumerate() {
            if *on {
                f[(i, i)] = 1.0;
            }
        }
        let n = np + nc;
        let mut A = DMatrix::zeros(n, n);
        A.view_mut((0, 0), (np, np))
            .copy_from(&(phi + gam * &f * &c.D * &mx));
        A.view_mut((0, np), (np, nc)).copy_from(&(gam * &f * &c.C));
        A.view_mut((np, 0), (nc, np)).copy_from(&(&c.B * &mx));
        A.view_mut((np, np), (nc, nc)).copy_from(&c.A);
        let mut B = DMatrix::zeros(n, nw);
        B.view_mut((0, 0), (np, nw))
            .copy_from(&(gam * (&f * &c.D * &mw + g_in)));
        B.view_mut((np, 0), (nc, nw)).copy_from(&(&c.B * &mw));
        let (C, D) = match output {
            Output::Angle(axis) => {
                let mut cm = DMatrix::zeros(1, n);
                cm[(0, axis_index(axis))] = 1.0;
                (cm, DMatrix::zeros(1, nw))
            }
            Output::NegatedCommand(m) => {
                let i = m.index();
                let mut cm = DMatrix::zeros(1, n);
                let dx = c.D.rows(i, 1) * &mx;
                cm.view_mut((0, 0), (1, np)).copy_from(&(-dx));
                cm.view_mut((0, np), (1, nc)).copy_from(&(-c.C.rows(i, 1)));
                (cm, -(c.D.rows(i, 1) * &mw))
            }
        };
        StateSpace::new(A, B, C, D, self.plant_sampled.domain)
    }
}
