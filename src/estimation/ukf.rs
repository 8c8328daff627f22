//! Unscented Kalman filter prediction (beyond the thesis, SPEC §5): 2n + 1 = 9 scaled sigma
//! points (Van der Merwe; α = 1, β = 2, κ = 0, so every weight is ≥ 0 and the predicted
//! covariance is positive semi-definite by construction, plus Q) through the same
//! Euler-discretised model as the EKF. The measurement is linear (z = x + v, H = I), for which
//! the unscented update equals the Kalman update exactly, so the update is the shared
//! Joseph-form one.
//!
//! Must not: allocate (sigma points live in a fixed array).

use super::covariance::{cholesky4, symmetrize};
use super::process::{ProcessInput, ProcessModel};
use super::state::{StateAndCovariance, StateMatrix, StateVector, N_STATES};

/// Number of sigma points.
pub const N_SIGMA: usize = 2 * N_STATES + 1;

/// Sigma-point weights and spread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UkfWeights {
    /// Mean weights.
    pub wm: [f64; N_SIGMA],
    /// Covariance weights.
    pub wc: [f64; N_SIGMA],
    /// Spread γ = √(n + λ).
    pub gamma: f64,
}

impl UkfWeights {
    /// Scaled unscented transform weights for (α, β, κ).
    pub fn new(alpha: f64, beta: f64, kappa: f64) -> Self {
        let n = N_STATES as f64;
        let lambda = alpha * alpha * (n + kappa) - n;
        let mut wm = [0.5 / (n + lambda); N_SIGMA];
        let mut wc = wm;
        wm[0] = lambda / (n + lambda);
        wc[0] = wm[0] + (1.0 - alpha * alpha + beta);
        Self {
            wm,
            wc,
            gamma: (n + lambda).sqrt(),
        }
    }
}

impl Default for UkfWeights {
    fn default() -> Self {
        Self::new(1.0, 2.0, 0.0)
    }
}

/// UKF predict; `None` (and nothing changed) when P has no Cholesky factor.
pub fn ukf_predict(
    pm: &ProcessModel,
    w: &UkfWeights,
    prior: &StateAndCovariance,
    u: &ProcessInput,
    dt_s: f64,
    q: &StateMatrix,
) -> Option<StateAndCovariance> {
    let l = cholesky4(&prior.p)?;
    let mut chi = [StateVector::zeros(); N_SIGMA];
    chi[0] = pm.predict(&prior.x, u, dt_s);
    for i in 0..N_STATES {
        let d = l.column(i) * w.gamma;
        chi[1 + i] = pm.predict(&(prior.x + d), u, dt_s);
        chi[1 + N_STATES + i] = pm.predict(&(prior.x - d), u, dt_s);
    }
    let mut mean = StateVector::zeros();
    for (c, wm) in chi.iter().zip(&w.wm) {
        mean += c * *wm;
    }
    let mut p = *q;
    for (c, wc) in chi.iter().zip(&w.wc) {
        let d = c - mean;
        p += d * d.transpose() * *wc;
    }
    Some(StateAndCovariance {
        x: mean,
        p: symmetrize(&p),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::ekf::ekf_predict;
    use crate::model::{Model, ParamSet};

    #[test]
    fn weights_sum_to_one() {
        let w = UkfWeights::default();
        assert!((w.wm.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert!(w.wc.iter().all(|v| *v >= 0.0));
    }

    #[test]
    fn for_a_small_covariance_ukf_and_ekf_predictions_agree() {
        let p = ParamSet::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/params/default.toml"
        )))
        .expect("params");
        let pm = ProcessModel::new(Model::from_params(&p, false));
        let sc = StateAndCovariance {
            x: StateVector::new(0.4, 0.3, 0.2, 0.8),
            p: StateMatrix::identity() * 1e-8,
        };
        let u = ProcessInput {
            u_theta_n: 0.1,
            u_psi_n: 0.05,
        };
        let q = StateMatrix::identity() * 1e-9;
        let a = ukf_predict(&pm, &UkfWeights::default(), &sc, &u, 0.005, &q).expect("chol");
        let b = ekf_predict(&pm, &sc, &u, 0.005, &q);
        assert!((a.x - b.x).amax() < 1e-9);
        assert!((a.p - b.p).amax() < 1e-12);
    }

    #[test]
    fn non_positive_definite_covariance_is_refused() {
        let p = ParamSet::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/params/default.toml"
        )))
        .expect("params");
        let pm = ProcessModel::new(Model::from_params(&p, false));
        let sc = StateAndCovariance {
            x: StateVector::zeros(),
            p: -StateMatrix::identity(),
        };
        let r = ukf_predict(
            &pm,
            &UkfWeights::default(),
            &sc,
            &ProcessInput::default(),
            0.005,
            &StateMatrix::zeros(),
        );
        assert!(r.is_none());
    }
}
