//! Disturbance-torque states (SPEC §11, "EKF under disturbances"; beyond the thesis). The
//! filter's model knows the duties but not a hand or a push: with Q = 1e-4 it trusts the
//! model far more than the gyro, and while the beam is held its estimate drifts away from the
//! encoder. The remedy is one random-walk state per axis, d = [d_θ, d_ψ] [rad/s²] (the
//! disturbance torque over the axis's inertia), added to the model's accelerations:
//!
//! θ̈ = f_θ(x, u) + d_θ,  ψ̈ = f_ψ(x, u) + d_ψ,  ḋ = w_d (its own Q).
//!
//! The 6-state x = [θ, θ̇, ψ, ψ̇, d_θ, d_ψ] is predicted by any of the three predict steps
//! (kf, ekf, ukf: the same Euler step as the 4-state filter, so with d = 0 and no
//! disturbance covariance it reduces to it) and updated with H = [I₄ 0] (the fused
//! measurement does not see d; the update reaches it through the covariance).
//!
//! Must not: allocate.

use super::covariance::{predict_covariance, symmetrize};
use super::kalman::KalmanVariant;
use super::process::{ProcessInput, ProcessModel};
use super::state::{StateAndCovariance, StateVector, N_STATES, PSI_RATE, THETA_RATE};
use super::ukf::{unscented_transform, UkfWeights};
use nalgebra::{SMatrix, SVector};

/// Number of states with the disturbances.
pub const N_AUGMENTED: usize = N_STATES + 2;
/// Index of d_θ [rad/s²].
pub const D_THETA: usize = 4;
/// Index of d_ψ [rad/s²].
pub const D_PSI: usize = 5;

/// The 6-state vector x = [θ, θ̇, ψ, ψ̇, d_θ, d_ψ] (SI).
pub type AugmentedVector = SVector<f64, N_AUGMENTED>;
/// 6 × 6 matrix (covariances, Jacobians).
pub type AugmentedMatrix = SMatrix<f64, N_AUGMENTED, N_AUGMENTED>;
/// The 6-state estimate and covariance.
pub type Augmented = StateAndCovariance<N_AUGMENTED>;
/// Sigma-point weights of the 6-state UKF (13 points).
pub type AugmentedUkfWeights = UkfWeights<N_AUGMENTED, { 2 * N_AUGMENTED + 1 }>;

/// The rig state `base` with disturbances `d` [rad/s²] of variance `d_var` [(rad/s²)²],
/// uncorrelated with the rest.
pub fn augment(base: &StateAndCovariance, d: [f64; 2], d_var: [f64; 2]) -> Augmented {
    let mut x = AugmentedVector::zeros();
    x.fixed_rows_mut::<N_STATES>(0).copy_from(&base.x);
    x[D_THETA] = d[0];
    x[D_PSI] = d[1];
    let mut p = AugmentedMatrix::zeros();
    p.fixed_view_mut::<N_STATES, N_STATES>(0, 0)
        .copy_from(&base.p);
    p[(D_THETA, D_THETA)] = d_var[0];
    p[(D_PSI, D_PSI)] = d_var[1];
    Augmented { x, p }
}

/// The rig-state part of a 6-state estimate (the marginal: x̂₀..₄ and its 4 × 4 block).
pub fn marginal(a: &Augmented) -> StateAndCovariance {
    StateAndCovariance {
        x: a.x.fixed_rows::<N_STATES>(0).into_owned(),
        p: a.p.fixed_view::<N_STATES, N_STATES>(0, 0).into_owned(),
    }
}

/// The disturbance estimate [d_θ, d_ψ] [rad/s²].
pub fn disturbance(a: &Augmented) -> [f64; 2] {
    [a.x[D_THETA], a.x[D_PSI]]
}

/// The 6-state process model: the rig's Euler step with d added to the accelerations (the
/// rates gain dt · d), then the pitch stops; d carries over.
fn step(pm: &ProcessModel, x: &AugmentedVector, u: &ProcessInput, dt_s: f64) -> AugmentedVector {
    let x4: StateVector = x.fixed_rows::<N_STATES>(0).into_owned();
    let mut n = pm.predict_unconstrained(&x4, u, dt_s);
    n[THETA_RATE] += dt_s * x[D_THETA];
    n[PSI_RATE] += dt_s * x[D_PSI];
    pm.apply_stops(&mut n);
    let mut out = *x;
    out.fixed_rows_mut::<N_STATES>(0).copy_from(&n);
    out
}

/// Predict the 6-state estimate with the variant's model: kf (Jacobian at the equilibrium),
/// ekf (at the estimate), ukf (13 sigma points through [`step`]). F = [[A, G], [0, I]] with
/// G the dt entries that carry d into the rates. `None` when the UKF's P has no Cholesky
/// factor.
pub fn predict(
    variant: &KalmanVariant,
    weights: &AugmentedUkfWeights,
    pm: &ProcessModel,
    prior: &Augmented,
    u: &ProcessInput,
    dt_s: f64,
    q: &AugmentedMatrix,
) -> Option<Augmented> {
    let x4: StateVector = prior.x.fixed_rows::<N_STATES>(0).into_owned();
    let (mut n, a) = match variant {
        KalmanVariant::Unscented(_) => {
            return unscented_transform(|x| step(pm, x, u, dt_s), weights, prior, q)
        }
        KalmanVariant::Extended => (
            pm.predict_unconstrained(&x4, u, dt_s),
            pm.jacobian(&x4, u, dt_s),
        ),
        KalmanVariant::Linear(lin) => super::kf::linear_step(pm, lin, &x4, u, dt_s),
    };
    n[THETA_RATE] += dt_s * prior.x[D_THETA];
    n[PSI_RATE] += dt_s * prior.x[D_PSI];
    pm.apply_stops(&mut n);
    let mut x = prior.x;
    x.fixed_rows_mut::<N_STATES>(0).copy_from(&n);
    let mut f = AugmentedMatrix::identity();
    f.fixed_view_mut::<N_STATES, N_STATES>(0, 0).copy_from(&a);
    f[(THETA_RATE, D_THETA)] = dt_s;
    f[(PSI_RATE, D_PSI)] = dt_s;
    Some(Augmented {
        x,
        p: symmetrize(&predict_covariance(&f, &prior.p, q)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::covariance::{is_positive_definite, joseph_update_identity};
    use crate::estimation::ekf::ekf_predict;
    use crate::estimation::kf::Linearization;
    use crate::estimation::state::StateMatrix;
    use crate::estimation::ukf::ukf_predict;
    use crate::model::{Model, ParamSet};

    fn pm() -> ProcessModel {
        let p = ParamSet::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/params/default.toml"
        )))
        .expect("params");
        ProcessModel::new(Model::from_params(&p, false))
    }

    fn base() -> StateAndCovariance {
        StateAndCovariance {
            x: StateVector::new(0.3, 0.2, -0.1, 0.4),
            p: StateMatrix::identity() * 1e-6,
        }
    }

    const U: ProcessInput = ProcessInput {
        u_theta_n: 0.08,
        u_psi_n: 0.03,
    };

    #[test]
    fn with_no_disturbance_the_six_state_prediction_is_the_four_state_one() {
        let pm = pm();
        let q4 = StateMatrix::identity() * 1e-9;
        let mut q6 = AugmentedMatrix::zeros();
        q6.fixed_view_mut::<4, 4>(0, 0).copy_from(&q4);
        let prior = augment(&base(), [0.0; 2], [0.0; 2]);
        let w6 = AugmentedUkfWeights::default();
        let lin = Linearization::at_theta(&pm, 0.2);
        let cases = [
            (
                KalmanVariant::Extended,
                ekf_predict(&pm, &base(), &U, 0.005, &q4),
            ),
            (
                KalmanVariant::Linear(lin),
                crate::estimation::kf::kf_predict(&pm, &lin, &base(), &U, 0.005, &q4),
            ),
        ];
        for (variant, want) in cases {
            let got = predict(&variant, &w6, &pm, &prior, &U, 0.005, &q6).expect("predict");
            let m = marginal(&got);
            assert!((m.x - want.x).amax() < 1e-15, "{variant:?}");
            assert!((m.p - want.p).amax() < 1e-18, "{variant:?}");
            assert_eq!(disturbance(&got), [0.0; 2]);
        }
        // The UKF needs a positive definite P: a tiny disturbance variance, then compare.
        let prior = augment(&base(), [0.0; 2], [1e-30; 2]);
        let got = predict(
            &KalmanVariant::Unscented(UkfWeights::default()),
            &w6,
            &pm,
            &prior,
            &U,
            0.005,
            &q6,
        )
        .expect("ukf");
        let want = ukf_predict(&pm, &UkfWeights::default(), &base(), &U, 0.005, &q4).expect("4");
        assert!((marginal(&got).x - want.x).amax() < 1e-12);
        assert!((marginal(&got).p - want.p).amax() < 1e-12);
    }

    #[test]
    fn a_disturbance_accelerates_the_rates_and_its_covariance_reaches_them() {
        let pm = pm();
        let q6 = AugmentedMatrix::identity() * 1e-12;
        let prior = augment(&base(), [2.0, -1.0], [1.0, 1.0]);
        let clean = augment(&base(), [0.0; 2], [1.0, 1.0]);
        let w6 = AugmentedUkfWeights::default();
        for variant in [
            KalmanVariant::Extended,
            KalmanVariant::Unscented(UkfWeights::default()),
        ] {
            let a = predict(&variant, &w6, &pm, &prior, &U, 0.01, &q6).expect("a");
            let b = predict(&variant, &w6, &pm, &clean, &U, 0.01, &q6).expect("b");
            // θ̇ gains dt · d_θ = 0.02, ψ̇ loses 0.01.
            assert!((a.x[THETA_RATE] - b.x[THETA_RATE] - 0.02).abs() < 1e-9);
            assert!((a.x[PSI_RATE] - b.x[PSI_RATE] + 0.01).abs() < 1e-9);
            assert!(a.p[(THETA_RATE, D_THETA)] > 0.009, "{variant:?}");
            assert!(is_positive_definite(&marginal(&a).p));
        }
    }

    /// A constant unknown torque on the model the filter uses: the 6-state EKF learns it from
    /// the fused measurement alone (H = [I 0]) and its rig state follows the truth, where a
    /// 4-state filter could not.
    #[test]
    fn the_filter_learns_a_constant_disturbance_from_the_measurement() {
        let pm = pm();
        let dt = 1.0 / 110.0;
        let d_true = [1.5, -0.7];
        let mut truth = augment(&base(), d_true, [0.0; 2]).x;
        let mut est = augment(&base(), [0.0; 2], [10.0, 10.0]);
        let mut q = AugmentedMatrix::from_diagonal_element(1e-10);
        q[(D_THETA, D_THETA)] = 1e-4;
        q[(D_PSI, D_PSI)] = 1e-4;
        let r = StateVector::new(1e-6, 1e-4, 1e-6, 1e-4);
        let w6 = AugmentedUkfWeights::default();
        for _ in 0..400 {
            truth = step(&pm, &truth, &U, dt);
            est = predict(&KalmanVariant::Extended, &w6, &pm, &est, &U, dt, &q).expect("p");
            let z: StateVector = truth.fixed_rows::<4>(0).into_owned();
            let (post, rep, fault) = joseph_update_identity(&est, &z, &r, 0.0);
            assert!(fault.is_none() && rep.accepted);
            est = post;
        }
        let d = disturbance(&est);
        assert!((d[0] - d_true[0]).abs() < 0.05, "{d:?}");
        assert!((d[1] - d_true[1]).abs() < 0.05, "{d:?}");
        assert!((est.x[0] - truth[0]).abs() < 1e-3);
        assert!(is_positive_definite(
            &est.p.fixed_view::<4, 4>(0, 0).into_owned()
        ));
    }
}
