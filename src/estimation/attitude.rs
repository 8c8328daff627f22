//! Attitude from calibrated IMU data (thesis §3.9.4, eq. 3.43–3.50), adapted to the sensor
//! axes of `crate::sensors` (FLU: x toward the main-beam end, y left, z up).
//!
//! Attitude convention: world_from_body = R_z(ψ) R_y(−θ) R_x(φ), world X = magnetic north at
//! ψ = 0, Z up. θ > 0 tips the body x axis up (SPEC §1), hence the minus sign about y. The rig
//! has no roll joint, so φ stays ≈ 0, but the pipeline keeps it as the thesis does so a
//! mounting tilt about x is handled. With this convention (derived in docs/estimation.md):
//! - gravity reaction seen by the accelerometer at rest: g (sin θ, cos θ sin φ, cos θ cos φ),
//!   so θ_a = asin(a_x/|a|), φ_a = atan2(a_y, a_z) (eq. 3.43–3.44 with |a| normalisation);
//! - body rates ω = (φ̇ + ψ̇ sin θ, −θ̇ cos φ + ψ̇ cos θ sin φ, θ̇ sin φ + ψ̇ cos θ cos φ), whose
//!   inverse replaces eq. 3.45 (θ̇ = −q cos φ + r sin φ etc.);
//! - tilt-compensated heading, replacing eq. 3.48–3.50:
//!   x_H = H_x cos θ − sin θ (H_y sin φ + H_z cos φ), y_H = H_y cos φ − H_z sin φ,
//!   ψ = atan2(−y_H, x_H).
//!
//! Must not: keep state (the integrators live in the fusion step) or allocate.

use crate::sensors::imu::SensorAxes;
use std::f64::consts::{PI, TAU};

/// Smallest |cos θ| used when dividing by it (θ = ±85° stop gives 0.087; this guards the
/// singularity of eq. 3.45 at ±90° only).
const MIN_COS_THETA: f64 = 1e-3;

/// Pitch and roll from the accelerometer [rad] (eq. 3.43–3.44): θ_a = asin(a_x/|a|),
/// φ_a = atan2(a_y, a_z). `None` when |a| is zero or not finite.
#[inline]
pub fn accel_angles(a: &SensorAxes) -> Option<(f64, f64)> {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if !(n.is_finite() && n > 0.0) {
        return None;
    }
    let theta = (a[0] / n).clamp(-1.0, 1.0).asin();
    let phi = a[1].atan2(a[2]);
    Some((theta, phi))
}

/// Euler rates (φ̇, θ̇, ψ̇) [rad/s] from body rates (p, q, r) [rad/s] at attitude (θ, φ): the
/// inverse of the kinematics in the module doc (the role of eq. 3.45 in this convention).
#[inline]
pub fn euler_rates(w: &SensorAxes, theta: f64, phi: f64) -> (f64, f64, f64) {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let ct = if ct.abs() < MIN_COS_THETA {
        MIN_COS_THETA.copysign(ct)
    } else {
        ct
    };
    let (p, q, r) = (w[0], w[1], w[2]);
    let psi_rate = (q * sp + r * cp) / ct;
    let theta_rate = -q * cp + r * sp;
    let phi_rate = p - psi_rate * st;
    (phi_rate, theta_rate, psi_rate)
}

/// Trapezoidal integration of a rate over one step (eq. 3.46–3.47):
/// Δ = dt f(t_i) + ½ dt (f(t_{i+1}) − f(t_i)).
#[inline]
pub fn trapezoid(prev_rate: f64, rate: f64, dt_s: f64) -> f64 {
    dt_s * prev_rate + 0.5 * dt_s * (rate - prev_rate)
}

/// Tilt-compensated magnetic heading ψ [rad] in (−π, π] (eq. 3.48–3.50 in this convention, see
/// the module doc). `None` when the horizontal field is zero or not finite.
#[inline]
pub fn tilt_compensated_heading(m: &SensorAxes, theta: f64, phi: f64) -> Option<f64> {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let x_h = m[0] * ct - st * (m[1] * sp + m[2] * cp);
    let y_h = m[1] * cp - m[2] * sp;
    if !(x_h.is_finite() && y_h.is_finite()) || (x_h == 0.0 && y_h == 0.0) {
        return None;
    }
    Some((-y_h).atan2(x_h))
}

/// Wrap an angle into (−π, π].
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

/// The angle `a + 2πk` nearest to `reference` (yaw is continuous on the rig, the magnetometer
/// heading is not).
#[inline]
pub fn unwrap_near(a: f64, reference: f64) -> f64 {
    reference + wrap_pi(a - reference)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RigState;
    use crate::sensors::imu::{ideal_readings, ImuConfig};

    fn attitudes() -> Vec<(f64, f64)> {
        let mut v = Vec::new();
        for i in -8..=8 {
            for j in -17..=17 {
                v.push((
                    (f64::from(i) * 10.0).to_radians(),
                    (f64::from(j) * 10.3).to_radians(),
                ));
            }
        }
        v
    }

    #[test]
    fn accel_angles_recover_pitch_from_the_imu_model_at_many_attitudes() {
        let cfg = ImuConfig {
            mount_offset_m: [0.0; 3],
            ..Default::default()
        };
        for (th, ps) in attitudes() {
            let x = RigState {
                theta_rad: th,
                psi_rad: ps,
                ..Default::default()
            };
            let (_, f, _) = ideal_readings(&cfg, &x, [0.0; 2], 9.81);
            let (t, p) = accel_angles(&f).expect("non-zero");
            assert!((t - th).abs() < 1e-12, "θ {th}: {t}");
            assert!(p.abs() < 1e-12);
        }
    }

    #[test]
    fn heading_matches_yaw_of_the_imu_model_at_many_attitudes() {
        let cfg = ImuConfig::default();
        for (th, ps) in attitudes() {
            let x = RigState {
                theta_rad: th,
                psi_rad: ps,
                ..Default::default()
            };
            let (_, _, m) = ideal_readings(&cfg, &x, [0.0; 2], 9.81);
            let h = tilt_compensated_heading(&m, th, 0.0).expect("field");
            assert!(wrap_pi(h - ps).abs() < 1e-12, "θ {th} ψ {ps}: {h}");
        }
    }

    #[test]
    fn uncompensated_heading_is_wrong_when_pitched_so_the_compensation_matters() {
        let cfg = ImuConfig::default();
        let x = RigState {
            theta_rad: 0.5,
            psi_rad: 1.0,
            ..Default::default()
        };
        let (_, _, m) = ideal_readings(&cfg, &x, [0.0; 2], 9.81);
        let h = tilt_compensated_heading(&m, 0.0, 0.0).expect("field");
        assert!(wrap_pi(h - 1.0).abs() > 0.05);
    }

    #[test]
    fn euler_rates_invert_the_imu_body_rates() {
        let cfg = ImuConfig::default();
        for (th, ps) in attitudes() {
            let x = RigState {
                theta_rad: th,
                theta_rate_rad_s: 0.7,
                psi_rad: ps,
                psi_rate_rad_s: -1.3,
            };
            let (w, _, _) = ideal_readings(&cfg, &x, [0.0; 2], 9.81);
            let (pd, td, sd) = euler_rates(&w, th, 0.0);
            assert!(pd.abs() < 1e-12 && (td - 0.7).abs() < 1e-12 && (sd + 1.3).abs() < 1e-12);
        }
    }

    /// Body axes with roll: world_from_body = R_z(ψ) R_y(−θ) R_x(φ).
    fn rot(th: f64, ph: f64, ps: f64) -> nalgebra::Matrix3<f64> {
        use nalgebra::{Rotation3, Vector3};
        (Rotation3::from_axis_angle(&Vector3::z_axis(), ps)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), -th)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), ph))
        .into_inner()
    }

    #[test]
    fn with_roll_the_accel_angles_and_heading_still_invert_the_rotation() {
        use nalgebra::Vector3;
        let up = Vector3::new(0.0, 0.0, 9.81);
        let (si, ci) = 56f64.to_radians().sin_cos();
        let field = Vector3::new(48.0 * ci, 0.0, -48.0 * si);
        for &(th, ph, ps) in &[(0.3, 0.2, 1.0), (-0.7, -0.4, -2.5), (1.2, 0.6, 3.0)] {
            let r = rot(th, ph, ps);
            let a = r.transpose() * up;
            let m = r.transpose() * field;
            let (t, p) = accel_angles(&[a[0], a[1], a[2]]).expect("g");
            assert!((t - th).abs() < 1e-12 && (p - ph).abs() < 1e-12);
            let h = tilt_compensated_heading(&[m[0], m[1], m[2]], th, ph).expect("field");
            assert!(wrap_pi(h - ps).abs() < 1e-12);
        }
    }

    #[test]
    fn euler_rates_with_roll_match_finite_differences_of_the_rotation() {
        let (th, ph, ps) = (0.4, 0.3, -0.8);
        let (thd, phd, psd) = (0.5, -0.2, 1.1);
        let h = 1e-6;
        let r0 = rot(th - thd * h, ph - phd * h, ps - psd * h);
        let r1 = rot(th + thd * h, ph + phd * h, ps + psd * h);
        let r = rot(th, ph, ps);
        // Ω_body = Rᵀ Ṙ (skew); ω = (Ω_32, Ω_13, Ω_21).
        let om = r.transpose() * (r1 - r0) / (2.0 * h);
        let w = [om[(2, 1)], om[(0, 2)], om[(1, 0)]];
        let (p, t, s) = euler_rates(&w, th, ph);
        assert!((p - phd).abs() < 1e-8 && (t - thd).abs() < 1e-8 && (s - psd).abs() < 1e-8);
    }

    #[test]
    fn trapezoid_integrates_a_linear_rate_exactly() {
        // f(t) = 2 + 3t on [1, 1.5]: ∫ = 0.5·2 + 1.5·(1.5² − 1²) = 1 + 1.875.
        let d = trapezoid(2.0 + 3.0, 2.0 + 4.5, 0.5);
        assert!((d - (2.0 * 0.5 + 1.5 * (2.25 - 1.0))).abs() < 1e-12);
    }

    #[test]
    fn unwrap_keeps_yaw_continuous_across_pi() {
        assert!((unwrap_near(-3.1, 3.1) - (TAU - 3.1)).abs() < 1e-12);
        assert!((unwrap_near(0.2, 0.0) - 0.2).abs() < 1e-12);
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
    }
}
