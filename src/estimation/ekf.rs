//! Extended Kalman filter prediction (thesis eq. 3.71–3.72, SPEC §5.6): the state through the
//! Euler-discretised nonlinear model, the covariance through its analytic Jacobian evaluated
//! at the current estimate every step. The update (H = I) is the Joseph-form update of
//! `covariance.rs`; the estimator loop is in `kalman.rs`.
//!
//! Must not: allocate.

use super::covariance::predict_covariance;
use super::process::{ProcessInput, ProcessModel};
use super::state::{StateAndCovariance, StateMatrix};

/// EKF predict: x⁻ = f(x̂, u) (eq. 3.71), P⁻ = A_k P A_kᵀ + Q with A_k = ∂f/∂x at x̂ (eq. 3.72).
#[inline]
pub fn ekf_predict(
    pm: &ProcessModel,
    prior: &StateAndCovariance,
    u: &ProcessInput,
    dt_s: f64,
    q: &StateMatrix,
) -> StateAndCovariance {
    let a = pm.jacobian(&prior.x, u, dt_s);
    StateAndCovariance {
        x: pm.predict(&prior.x, u, dt_s),
        p: predict_covariance(&a, &prior.p, q),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::covariance::is_positive_definite;
    use crate::estimation::state::StateVector;
    use crate::model::{Model, ParamSet};

    #[test]
    fn ekf_prediction_keeps_covariance_positive_definite_and_moves_state_by_the_model() {
        let p = ParamSet::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/params/default.toml"
        )))
        .expect("params");
        let pm = ProcessModel::new(Model::from_params(&p, false));
        let mut sc = StateAndCovariance {
            x: StateVector::new(0.3, 0.0, 0.0, 0.5),
            p: StateMatrix::identity() * 1e-4,
        };
        let u = ProcessInput::default();
        let q = StateMatrix::identity() * 1e-8;
        for _ in 0..1000 {
            sc = ekf_predict(&pm, &sc, &u, 0.005, &q);
            assert!(is_positive_definite(&sc.p));
        }
        assert!(sc.is_finite());
        assert!(sc.x[0] != 0.3);
    }
}
