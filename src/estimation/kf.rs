//! Linear Kalman filter prediction, "Jacobian at the equilibrium" as the thesis does (eq.
//! 3.77–3.81 evaluated at x⁰, u⁰): the model linearised once about θ = θ⁰, θ̇ = ψ = ψ̇ = 0 with
//! the hover thrust, x⁺ = f(x⁰, u) + A⁰ (x − x⁰). The thrusts still enter through f(x⁰, u),
//! which is affine in u, so the filter is linear in x and u. This is the comparison variant of
//! SPEC §5.6 (Table 5.1 KF vs EKF); on a linear plant it equals the EKF.
//!
//! Must not: allocate.

use super::covariance::predict_covariance;
use super::process::{ProcessInput, ProcessModel};
use super::state::{StateAndCovariance, StateMatrix, StateVector};

/// The fixed linearisation: point x⁰ and the continuous-time Jacobian J⁰ (A⁰ = I + dt J⁰).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearization {
    /// x⁰ (SI).
    pub x0: StateVector,
    /// ∂ẋ/∂x at (x⁰, u⁰).
    pub jc: StateMatrix,
}

impl Linearization {
    /// Linearise about θ⁰ [rad] with the equilibrium (hover) thrust.
    pub fn at_theta(pm: &ProcessModel, theta0_rad: f64) -> Self {
        let x0 = StateVector::new(theta0_rad, 0.0, 0.0, 0.0);
        let u0 = pm.equilibrium_input(theta0_rad);
        // jacobian(dt = 1) = I + J⁰.
        let jc = pm.jacobian(&x0, &u0, 1.0) - StateMatrix::identity();
        Self { x0, jc }
    }
}

/// The linearised step without the stops: f(x⁰, u) + A⁰ (x − x⁰) and A⁰ = I + dt J⁰ (the
/// 6-state filter of `disturbance.rs` adds its disturbances before the stops).
#[inline]
pub fn linear_step(
    pm: &ProcessModel,
    lin: &Linearization,
    x: &StateVector,
    u: &ProcessInput,
    dt_s: f64,
) -> (StateVector, StateMatrix) {
    let a = StateMatrix::identity() + lin.jc * dt_s;
    (
        pm.predict_unconstrained(&lin.x0, u, dt_s) + a * (x - lin.x0),
        a,
    )
}

/// Linear KF predict: x⁻ = f(x⁰, u) + A⁰ (x̂ − x⁰) with the pitch stop, P⁻ = A⁰ P A⁰ᵀ + Q.
#[inline]
pub fn kf_predict(
    pm: &ProcessModel,
    lin: &Linearization,
    prior: &StateAndCovariance,
    u: &ProcessInput,
    dt_s: f64,
    q: &StateMatrix,
) -> StateAndCovariance {
    let (mut x, a) = linear_step(pm, lin, &prior.x, u, dt_s);
    pm.apply_stops(&mut x);
    StateAndCovariance {
        x,
        p: predict_covariance(&a, &prior.p, q),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::ekf::ekf_predict;
    use crate::model::{Model, ParamSet};

    fn pm() -> ProcessModel {
        let p = ParamSet::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/params/default.toml"
        )))
        .expect("params");
        ProcessModel::new(Model::from_params(&p, false))
    }

    #[test]
    fn at_the_linearisation_point_kf_and_ekf_predict_the_same() {
        let pm = pm();
        let lin = Linearization::at_theta(&pm, 0.0);
        let u = pm.equilibrium_input(0.0);
        let sc = StateAndCovariance {
            x: StateVector::zeros(),
            p: StateMatrix::identity() * 1e-3,
        };
        let q = StateMatrix::identity() * 1e-8;
        let a = kf_predict(&pm, &lin, &sc, &u, 0.01, &q);
        let b = ekf_predict(&pm, &sc, &u, 0.01, &q);
        assert!((a.x - b.x).amax() < 1e-15);
        assert!((a.p - b.p).amax() < 1e-15);
    }

    #[test]
    fn far_from_the_equilibrium_the_linear_model_differs_from_the_nonlinear_one() {
        let pm = pm();
        let lin = Linearization::at_theta(&pm, 0.0);
        let u = pm.equilibrium_input(0.0);
        let sc = StateAndCovariance {
            x: StateVector::new(1.0, 0.0, 0.0, 2.0),
            p: StateMatrix::identity() * 1e-3,
        };
        let q = StateMatrix::zeros();
        let a = kf_predict(&pm, &lin, &sc, &u, 0.01, &q);
        let b = ekf_predict(&pm, &sc, &u, 0.01, &q);
        assert!((a.x - b.x).amax() > 1e-6);
    }
}
