//! Discrete LQR with integral action (beyond the thesis; SPEC §6), the modern baseline.
//!
//! Per axis the model of SPEC §2 is linearised at the operating point θ_op (ψ̇ = 0, so the
//! Coriolis terms vanish):
//!
//! ```text
//! pitch: J_θ δθ̈ = l_m δU_θ − k_g δθ − k_p δθ̇,   k_g = −∂(M_g + M_cable,θ)/∂θ at θ_op
//! yaw:   J_ψ(θ_op) δψ̈ = l_t cos θ_op δU_ψ − k_cψ δψ − k_y δψ̇
//! ```
//!
//! augmented with the integral of the angle error, x = [y − r, ẏ − ṙ, ∫(y − r) dt], and
//! discretised with a zero-order hold at the control period (exact matrix exponential by
//! series). The gain K solves the discrete algebraic Riccati equation (fixed-point
//! iteration). Weights follow Bryson's rule: Q = diag(1/Δθ², 1/Δθ̇², 1/Δz²), R = 1/ΔU², from
//! the "largest acceptable" values in the configuration. The net thrust is
//! U = U_trim(r) − K x, where U_trim is the model's static balance at the reference
//! (feed-forward; the integrator removes the model error); the same allocator as the other
//! controllers turns U into duties through the inverse thrust curves.
//!
//! Must not: see the true state; allocate in `update` (the design uses fixed-size matrices).

use super::allocator::{self, Allocator};
use super::{ControlError, Controller, ControllerKind, ControllerSection};
use crate::error::SettingError;
use crate::estimation::Estimate;
use crate::model::Model;
use crate::propulsion::MotorDuties;
use crate::trajectory::Reference;
use nalgebra::{Complex, Matrix3, Matrix4, RowVector3, Vector3};
use serde::{Deserialize, Serialize};

/// Bryson weights of one axis: the largest acceptable excursion of each state and input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrAxisWeights {
    /// Acceptable angle error [deg].
    pub angle_deg: f64,
    /// Acceptable rate error [deg/s].
    pub rate_dps: f64,
    /// Acceptable integral of the angle error [deg·s].
    pub integral_deg_s: f64,
    /// Acceptable net thrust deviation [N].
    pub thrust_n: f64,
    /// Bound on the integral term's thrust |K_z z| [N] (anti-windup).
    pub integral_limit_n: f64,
}

impl LqrAxisWeights {
    fn validate(&self) -> Result<(), SettingError> {
        for (n, v) in [
            ("angle_deg", self.angle_deg),
            ("rate_dps", self.rate_dps),
            ("integral_deg_s", self.integral_deg_s),
            ("thrust_n", self.thrust_n),
            ("integral_limit_n", self.integral_limit_n),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SettingError::new(
                    n,
                    format!("must be a finite number > 0, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// LQR settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqrConfig {
    /// Pitch operating point θ_op of the linearisation [deg].
    pub operating_theta_deg: f64,
    /// Pitch weights.
    pub pitch: LqrAxisWeights,
    /// Yaw weights.
    pub yaw: LqrAxisWeights,
}

impl Default for LqrConfig {
    fn default() -> Self {
        // Tuned on the default model (docs/control.md).
        Self {
            operating_theta_deg: 0.0,
            pitch: LqrAxisWeights {
                angle_deg: 2.0,
                rate_dps: 40.0,
                integral_deg_s: 2.0,
                thrust_n: 0.5,
                integral_limit_n: 0.5,
            },
            yaw: LqrAxisWeights {
                angle_deg: 3.0,
                rate_dps: 40.0,
                integral_deg_s: 4.0,
                thrust_n: 0.3,
                integral_limit_n: 0.3,
            },
        }
    }
}

impl LqrConfig {
    /// Validate; the error's field is relative to this value.
    pub fn validate(&self) -> Result<(), SettingError> {
        if !(self.operating_theta_deg.is_finite() && self.operating_theta_deg.abs() < 85.0) {
            return Err(SettingError::new(
                "operating_theta_deg",
                format!(
                    "must be inside the pitch stops (|θ| < 85°), got {}",
                    self.operating_theta_deg
                ),
            ));
        }
        self.pitch.validate().map_err(|e| e.within("pitch"))?;
        self.yaw.validate().map_err(|e| e.within("yaw"))
    }
}

/// One axis's discrete design.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_snake_case)]
pub struct AxisDesign {
    /// Discrete state matrix A_d.
    pub A: Matrix3<f64>,
    /// Discrete input matrix B_d [per N].
    pub B: Vector3<f64>,
    /// Gain K [N per (rad, rad/s, rad·s)].
    pub K: RowVector3<f64>,
}

impl AxisDesign {
    /// Eigenvalues of the closed loop A_d − B_d K.
    pub fn closed_loop_eigenvalues(&self) -> [Complex<f64>; 3] {
        let m = self.A - self.B * self.K;
        let ev = m.complex_eigenvalues();
        [ev[0], ev[1], ev[2]]
    }
}

/// Zero-order-hold discretisation of ẋ = A x + B u over `dt` (series of the augmented
/// exponential; ‖A dt‖ ≪ 1 at control rates, 30 terms are exact to rounding).
#[allow(non_snake_case)]
fn zoh(A: &Matrix3<f64>, B: &Vector3<f64>, dt: f64) -> (Matrix3<f64>, Vector3<f64>) {
    let mut m = Matrix4::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(A * dt));
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&(B * dt));
    // Scaling and squaring keeps the series short even for large dt.
    let norm = m.abs().max();
    let mut s = 0;
    while norm / f64::from(1u32 << s) > 0.5 && s < 30 {
        s += 1;
    }
    let ms = m / f64::from(1u32 << s);
    let mut term = Matrix4::identity();
    let mut e = Matrix4::identity();
    for k in 1..30 {
        term = term * ms / f64::from(k);
        e += term;
    }
    for _ in 0..s {
        e = e * e;
    }
    (
        e.fixed_view::<3, 3>(0, 0).into_owned(),
        e.fixed_view::<3, 1>(0, 3).into_owned(),
    )
}

/// Solve the DARE by fixed-point iteration and return K; `None` if it does not converge.
#[allow(non_snake_case)]
fn dlqr(A: &Matrix3<f64>, B: &Vector3<f64>, Q: &Matrix3<f64>, R: f64) -> Option<RowVector3<f64>> {
    let mut P = *Q;
    for _ in 0..200_000 {
        let bp = B.transpose() * P; // 1×3
        let s = R + (bp * B)[0];
        if !(s.is_finite() && s > 0.0) {
            return None;
        }
        let K = (bp * A) / s;
        let Pn = Q + A.transpose() * P * A - A.transpose() * P * B * K;
        let Pn = (Pn + Pn.transpose()) * 0.5;
        let diff = (Pn - P).abs().max();
        P = Pn;
        if diff <= 1e-12 * P.abs().max().max(1e-300) {
            let bp = B.transpose() * P;
            return Some((bp * A) / (R + (bp * B)[0]));
        }
    }
    None
}

/// Both axes' designs for a model, configuration and control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrDesign {
    /// Pitch.
    pub pitch: AxisDesign,
    /// Yaw.
    pub yaw: AxisDesign,
    /// Control period the design is for [s].
    pub dt_s: f64,
}

#[allow(non_snake_case)]
fn axis_design(
    j: f64,
    b: f64,
    stiffness: f64,
    friction: f64,
    w: &LqrAxisWeights,
    dt: f64,
) -> Option<AxisDesign> {
    let A = Matrix3::new(
        0.0,
        1.0,
        0.0,
        -stiffness / j,
        -friction / j,
        0.0,
        1.0,
        0.0,
        0.0,
    );
    let Bc = Vector3::new(0.0, b / j, 0.0);
    let (Ad, Bd) = zoh(&A, &Bc, dt);
    let (a, r, z) = (
        w.angle_deg.to_radians(),
        w.rate_dps.to_radians(),
        w.integral_deg_s.to_radians(),
    );
    let Q = Matrix3::from_diagonal(&Vector3::new(1.0 / (a * a), 1.0 / (r * r), 1.0 / (z * z)));
    let R = 1.0 / (w.thrust_n * w.thrust_n);
    let K = dlqr(&Ad, &Bd, &Q, R)?;
    Some(AxisDesign { A: Ad, B: Bd, K })
}

impl LqrDesign {
    /// Linearise the model at the configured operating point and solve both DAREs.
    pub fn new(model: &Model, cfg: &LqrConfig, dt_s: f64) -> Result<Self, ControlError> {
        let bad = |reason: String| ControlError::from(SettingError::new("lqr", reason));
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(bad(format!("control period must be > 0 s, got {dt_s}")));
        }
        let th = cfg.operating_theta_deg.to_radians();
        let (s, c) = th.sin_cos();
        // k_g = −∂(M_g + M_cable)/∂θ (SPEC §2 M_g = g_c cos θ − g_s sin θ).
        let k_g = model.grav_cos_nm * s + model.grav_sin_nm * c + model.k_c_theta;
        let pitch = axis_design(model.j_theta, model.l_m, k_g, model.k_p, &cfg.pitch, dt_s)
            .ok_or_else(|| bad("pitch Riccati iteration did not converge".into()))?;
        let yaw = axis_design(
            model.j_psi(th),
            model.l_t * c,
            model.k_c_psi,
            model.k_y,
            &cfg.yaw,
            dt_s,
        )
        .ok_or_else(|| bad("yaw Riccati iteration did not converge".into()))?;
        Ok(Self { pitch, yaw, dt_s })
    }
}

/// The LQR controller.
#[derive(Debug, Clone)]
pub struct LqrController {
    cfg: LqrConfig,
    model: Model,
    allocator: Allocator,
    design: Option<LqrDesign>,
    integral: [f64; 2],
    ceiling_pct: f64,
}

impl LqrController {
    /// New controller; the gains are designed on the first update (when the control period
    /// is known) and again whenever it changes.
    pub fn new(cfg: LqrConfig, model: &Model, ceiling_pct: f64) -> Self {
        Self {
            cfg,
            model: model.clone(),
            allocator: Allocator::new(&model.propulsion),
            design: None,
            integral: [0.0; 2],
            ceiling_pct,
        }
    }

    /// The current design (None before the first update).
    pub fn design(&self) -> Option<&LqrDesign> {
        self.design.as_ref()
    }

    fn ensure_design(&mut self, dt_s: f64) -> Option<LqrDesign> {
        match self.design {
            Some(d) if (d.dt_s - dt_s).abs() <= 1e-12 * dt_s => Some(d),
            _ => {
                self.design = LqrDesign::new(&self.model, &self.cfg, dt_s).ok();
                self.design
            }
        }
    }
}

/// One axis: U = U_trim − K x with the integral bounded by `limit_n` / |K_z|.
fn axis_law(d: &AxisDesign, err: f64, rate_err: f64, z: &mut f64, dt: f64, limit_n: f64) -> f64 {
    *z += err * dt;
    let kz = d.K[2].abs();
    if kz > 0.0 {
        let zmax = limit_n / kz;
        *z = z.clamp(-zmax, zmax);
    }
    -(d.K[0] * err + d.K[1] * rate_err + d.K[2] * *z)
}

impl Controller for LqrController {
    fn kind(&self) -> super::ControllerKind {
        super::ControllerKind::Lqr
    }

    fn update(&mut self, _t_s: f64, r: &Reference, e: &Estimate, dt_s: f64) -> MotorDuties {
        let x = &e.state;
        let ok = [
            r.theta_rad,
            r.theta_rate_rad_s,
            r.psi_rad,
            r.psi_rate_rad_s,
            x.theta_rad,
            x.theta_rate_rad_s,
            x.psi_rad,
            x.psi_rate_rad_s,
            dt_s,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !ok || dt_s <= 0.0 {
            return MotorDuties::zero();
        }
        let Some(d) = self.ensure_design(dt_s) else {
            return MotorDuties::zero();
        };
        let m = &self.model;
        let u_theta = m.hover_thrust_n(r.theta_rad)
            + axis_law(
                &d.pitch,
                x.theta_rad - r.theta_rad,
                x.theta_rate_rad_s - r.theta_rate_rad_s,
                &mut self.integral[0],
                dt_s,
                self.cfg.pitch.integral_limit_n,
            );
        let u_psi = m.yaw_cable_thrust_n(x.theta_rad, r.psi_rad)
            + axis_law(
                &d.yaw,
                x.psi_rad - r.psi_rad,
                x.psi_rate_rad_s - r.psi_rate_rad_s,
                &mut self.integral[1],
                dt_s,
                self.cfg.yaw.integral_limit_n,
            );
        let duties = self.allocator.net_thrust_to_duties(u_theta, u_psi);
        allocator::finish(duties, self.ceiling_pct)
    }

    fn reset(&mut self) {
        self.integral = [0.0; 2];
    }

    fn set_config(&mut self, cfg: &ControllerSection) -> Result<(), ControlError> {
        if cfg.kind != ControllerKind::Lqr {
            return Err(SettingError::new("kind", "not an lqr configuration").into());
        }
        cfg.validate()?;
        if cfg.lqr != self.cfg {
            self.cfg = cfg.lqr.clone();
            self.design = None;
        }
        self.ceiling_pct = cfg.duty_ceiling_pct;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zoh_of_a_double_integrator_is_exact() {
        let a = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let b = Vector3::new(0.0, 2.0, 0.0);
        let (ad, bd) = zoh(&a, &b, 0.1);
        assert!((ad[(0, 1)] - 0.1).abs() < 1e-15);
        assert!((bd[0] - 2.0 * 0.005).abs() < 1e-15);
        assert!((bd[1] - 0.2).abs() < 1e-15);
    }

    #[test]
    fn riccati_gain_satisfies_the_dare() {
        let m = Model::from_params(&crate::control::test_params(), false);
        let d = LqrDesign::new(&m, &LqrConfig::default(), 0.005).expect("design");
        #[allow(non_snake_case)]
        for ax in [d.pitch, d.yaw] {
            let rho = ax
                .closed_loop_eigenvalues()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max);
            assert!(rho < 1.0, "spectral radius {rho}");
        }
    }
}
