//! Unscented Kalman filter prediction (beyond the thesis, SPEC §5): 2n + 1 = 9 scaled sigma
//! points (Van der Merwe; α = 1, β = 2, κ = 0, so every weight is ≥ 0 and the predicted
//! covariance is positive semi-definite by construction, plus Q) through the same
//! Euler-discretised model as the EKF. The measurement is linear (z = x + v, H = I), for which
//! the unscented update equals the Kalman update exactly, so the update is the shared
//! Joseph-form one.
//!
//! Must not: allocate (sigma points live in a fixed array).

use super::covariance::{cholesky, symmetrize};
use super::process::{ProcessInput, ProcessModel};
use super::state::{StateAndCovariance, StateMatrix, N_STATES};
use nalgebra::{SMatrix, SVector};

/// Number of sigma points of the 4-state filter.
pub const N_SIGMA: usize = 2 * N_STATES + 1;

/// Sigma-point weights and spread for an `N`-state filter with `S` = 2N + 1 points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UkfWeights<const N: usize = N_STATES, const S: usize = N_SIGMA> {
    /// Mean weights.
    pub wm: [f64; S],
    /// Covariance weights.
    pub wc: [f64; S],
    /// Spread γ = √(n + λ).
    pub gamma: f64,
}

impl<const N: usize, const S: usize> UkfWeights<N, S> {
    /// Scaled unscented transform weights for (α, β, κ).
    pub fn new(alpha: f64, beta: f64, kappa: f64) -> Self {
        assert_eq!(S, 2 * N + 1, "a UKF of N states has 2N + 1 sigma points");
        let n = N as f64;
        let lambda = alpha * alpha * (n + kappa) - n;
        let mut wm = [0.5 / (n + lambda); S];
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

impl<const N: usize, const S: usize> Default for UkfWeights<N, S> {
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
    unscented_transform(|x| pm.predict(x, u, dt_s), w, prior, q)
}

/// The unscented transform of `prior` through `f` plus `q`: the sigma points, their weighted
/// mean and covariance. `None` when P has no Cholesky factor.
pub fn unscented_transform<const N: usize, const S: usize>(
    f: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
    w: &UkfWeights<N, S>,
    prior: &StateAndCovariance<N>,
    q: &SMatrix<f64, N, N>,
) -> Option<StateAndCovariance<N>> {
    let l = cholesky(&prior.p)?;
    let mut chi = [SVector::<f64, N>::zeros(); S];
    chi[0] = f(&prior.x);
    for i in 0..N {
        let d = l.column(i) * w.gamma;
        chi[1 + i] = f(&(prior.x + d));
        chi[1 + N + i] = f(&(prior.x - d));
    }
    let mut mean = SVector::<f64, N>::zeros();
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
    use crate::estimation::state::StateVector;
    use crate::model::{Model, ParamSet};

    #[test]
    fn weights_sum_to_one() {
        let w: UkfWeights = UkfWeights::default();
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
