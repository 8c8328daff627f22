//! Equations of motion, SPEC §2 (Lagrangian-consistent form of thesis eq. 3.8/3.15), the
//! thesis's printed form behind `thesis_exact`, and a fixed-step RK4 integrator.

use super::params::ParamSet;
use crate::propulsion::{MotorCommand, PerMotor, Propulsion};

/// Rigid-body state x = [θ, θ̇, ψ, ψ̇] (SPEC §2), SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RigState {
    /// Pitch θ [rad], + = main-beam end up.
    pub theta_rad: f64,
    /// Pitch rate θ̇ [rad/s].
    pub theta_rate_rad_s: f64,
    /// Yaw ψ [rad], + = counter-clockwise seen from above.
    pub psi_rad: f64,
    /// Yaw rate ψ̇ [rad/s].
    pub psi_rate_rad_s: f64,
}

impl RigState {
    /// As the vector [θ, θ̇, ψ, ψ̇].
    pub fn to_array(&self) -> [f64; 4] {
        [
            self.theta_rad,
            self.theta_rate_rad_s,
            self.psi_rad,
            self.psi_rate_rad_s,
        ]
    }
    /// From the vector [θ, θ̇, ψ, ψ̇].
    pub fn from_array(a: [f64; 4]) -> Self {
        Self {
            theta_rad: a[0],
            theta_rate_rad_s: a[1],
            psi_rad: a[2],
            psi_rate_rad_s: a[3],
        }
    }
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// Full plant state: rigid body plus the four motor speeds [rad/s].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantState {
    /// Rigid-body state.
    pub body: RigState,
    /// Motor speeds ω [rad/s].
    pub motor_rad_s: PerMotor<f64>,
}

/// sin and cos of θ₀ + δ from those of θ₀: angle addition with Taylor series of δ for small
/// δ (|δ| < 0.02 rad: truncation below 1e-17), a full `sin_cos` otherwise.
#[inline]
fn shifted_sin_cos(s0: f64, c0: f64, d: f64) -> (f64, f64) {
    let (sd, cd) = if d.abs() < 0.02 {
        let d2 = d * d;
        (
            // Multiplications by constant reciprocals: a divide per term would cost more than
            // the sin_cos it replaces.
            d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0)))),
            1.0 - d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0))),
        )
    } else {
        d.sin_cos()
    };
    (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
}

/// External disturbance torques [N·m] (SPEC §7 push).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Torques {
    /// About the pitch axis [N·m], + raises the main-beam end.
    pub pitch_nm: f64,
    /// About the yaw axis [N·m], + turns +ψ.
    pub yaw_nm: f64,
}

/// Partial derivatives of the accelerations [θ̈, ψ̈] (SPEC §2) at one state and input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyJacobian {
    /// ∂θ̈/∂[θ, θ̇, ψ, ψ̇] [1/s², 1/s, 1/s², 1/s].
    pub theta_dd: [f64; 4],
    /// ∂ψ̈/∂[θ, θ̇, ψ, ψ̇] [1/s², 1/s, 1/s², 1/s].
    pub psi_dd: [f64; 4],
    /// ∂θ̈/∂[U_θ, U_ψ] [rad/(s² N)].
    pub theta_dd_du: [f64; 2],
    /// ∂ψ̈/∂[U_θ, U_ψ] [rad/(s² N)].
    pub psi_dd_du: [f64; 2],
}

/// The model with every derived constant precomputed (no allocation, no table search per
/// evaluation: what the RK4 inner loop needs).
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Main beam length l_m [m].
    pub l_m: f64,
    /// Tail beam length l_t [m].
    pub l_t: f64,
    /// J_θ [kg·m²] (eq. 3.9, times the parameter set's inertia scale s_θ).
    pub j_theta: f64,
    /// 1/J_θ [1/(kg·m²)] (a multiply is cheaper than a divide in the integrator).
    pub inv_j_theta: f64,
    /// K1 = F l_m² + E l_t² [kg·m²] (eq. 3.16, times the yaw inertia scale s_ψ).
    pub k1: f64,
    /// K2 = G l_c² [kg·m²] (eq. 3.16, times s_ψ).
    pub k2: f64,
    /// Thesis D constant of eq. 3.13 [kg·m²] (used only with `thesis_exact`).
    pub d_thesis: f64,
    /// g(A l_t − B l_m) [N·m]: cos θ coefficient of M_g.
    pub grav_cos_nm: f64,
    /// g C l_c [N·m]: sin θ coefficient of M_g (restoring).
    pub grav_sin_nm: f64,
    /// k_p [N·m·s/rad].
    pub k_p: f64,
    /// k_y [N·m·s/rad].
    pub k_y: f64,
    /// Pitch cable stiffness [N·m/rad].
    pub k_c_theta: f64,
    /// Pitch cable rest angle [rad].
    pub theta_c0: f64,
    /// Yaw cable stiffness [N·m/rad].
    pub k_c_psi: f64,
    /// Pitch stop [rad].
    pub theta_max: f64,
    /// Reaction torque coefficient [N·m/N].
    pub yaw_reaction: f64,
    /// 1/τ_m [1/s].
    pub inv_tau_m: f64,
    /// Use the thesis's printed equations (D constant, + sin θ gravity sign, no Coriolis).
    pub thesis_exact: bool,
    /// Propulsion curves (looked up once per duty change, outside the integrator).
    pub propulsion: Propulsion,
}

impl Model {
    /// Build the model from a parameter set (SPEC §2 mass constants, eq. 3.9–3.16).
    pub fn from_params(p: &ParamSet, thesis_exact: bool) -> Self {
        let (l_m, l_t, l_c) = (p.l_m.value, p.l_t.value, p.l_c.value);
        let e = p.m_tb.value / 3.0 + p.m_tm.value + p.m_ts.value;
        let f = p.m_mb.value / 3.0 + p.m_mm.value + p.m_ms.value;
        let gg = p.m_cb.value / 3.0 + p.m_cm.value;
        let a = p.m_tb.value / 2.0 + p.m_tm.value + p.m_ts.value;
        let b = p.m_mb.value / 2.0 + p.m_mm.value + p.m_ms.value;
        let c = p.m_cb.value / 2.0 + p.m_cm.value;
        let g = p.g.value;
        let d_thesis = (p.m_tb.value * l_t * l_t + p.m_mb.value * l_m * l_m) / 8.0
            + (p.m_tm.value * l_t * l_t
                + p.m_mm.value * l_m * l_m
                + p.m_ts.value * l_t * l_t
                + p.m_ms.value * l_m * l_m)
                / 2.0;
        let prop = p.propulsion();
        // Inertia corrections of a dynamic fit (1 when the file has none; x · 1 = x exactly).
        // J_ψ(θ) scales as a whole, K1 and K2 together, so the centrifugal and Coriolis terms
        // (from the same J_ψ) keep the energy balance of SPEC §2.
        let s_theta = p.inertia_scale_theta_value();
        let s_psi = p.inertia_scale_psi_value();
        let j_theta = (e * l_t * l_t + f * l_m * l_m + gg * l_c * l_c) * s_theta;
        Self {
            l_m,
            l_t,
            j_theta,
            inv_j_theta: 1.0 / j_theta,
            k1: (f * l_m * l_m + e * l_t * l_t) * s_psi,
            k2: gg * l_c * l_c * s_psi,
            d_thesis: d_thesis * s_psi,
            grav_cos_nm: g * (a * l_t - b * l_m),
            grav_sin_nm: g * c * l_c,
            k_p: p.k_p.value,
            k_y: p.k_y.value,
            k_c_theta: p.k_c_theta.value,
            theta_c0: p.theta_c0.value,
            k_c_psi: p.k_c_psi.value,
            theta_max: p.theta_max.value,
            yaw_reaction: p.yaw_reaction.value,
            inv_tau_m: 1.0 / p.tau_m.value,
            thesis_exact,
            propulsion: prop,
        }
    }

    /// J_ψ(θ) = K1 cos²θ + K2 sin²θ [kg·m²] (eq. 3.16).
    #[inline]
    pub fn j_psi(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        self.k1 * c * c + self.k2 * s * s
    }

    /// Gravity moment M_g(θ) [N·m], SPEC §2 (counterweight restoring).
    #[inline]
    pub fn gravity_moment_nm(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        self.grav_cos_nm * c - self.grav_sin_nm * s
    }

    /// Pitch cable moment M_cable,θ [N·m] = −k_cθ (θ − θ_c0).
    #[inline]
    pub fn cable_pitch_nm(&self, theta: f64) -> f64 {
        -self.k_c_theta * (theta - self.theta_c0)
    }

    /// Angular accelerations [θ̈, ψ̈] for a rigid-body state, net thrusts U_θ = T_down − T_up,
    /// U_ψ = T_left − T_right [N] and disturbances. SPEC §2 (or the thesis's eq. 3.21 form).
    #[inline]
    pub fn accelerations(
        &self,
        x: &RigState,
        u_theta_n: f64,
        u_psi_n: f64,
        dist: &Torques,
    ) -> [f64; 2] {
        let (s, c) = x.theta_rad.sin_cos();
        self.accelerations_sc(x, s, c, u_theta_n, u_psi_n, dist)
    }

    /// [`Model::accelerations`] with sin θ and cos θ supplied (the integrator shares them).
    #[inline]
    fn accelerations_sc(
        &self,
        x: &RigState,
        s: f64,
        c: f64,
        u_theta_n: f64,
        u_psi_n: f64,
        dist: &Torques,
    ) -> [f64; 2] {
        let (th, thd, ps, psd) = (x.theta_rad, x.theta_rate_rad_s, x.psi_rad, x.psi_rate_rad_s);
        let cable_th = -self.k_c_theta * (th - self.theta_c0);
        let cable_ps = -self.k_c_psi * ps;
        let reaction = self.yaw_reaction * u_theta_n;
        let j_psi = self.k1 * c * c + self.k2 * s * s;
        if self.thesis_exact {
            // Thesis eq. 3.21 as printed (+C l_c g sin θ, D ψ̇² sin 2θ, no Coriolis), with the
            // input signs of SPEC §1 so the same controllers apply.
            let thdd = (self.grav_cos_nm * c + self.grav_sin_nm * s + self.l_m * u_theta_n
                - self.d_thesis * psd * psd * 2.0 * s * c
                - self.k_p * thd
                + cable_th
                + dist.pitch_nm)
                * self.inv_j_theta;
            let psdd =
                (self.l_t * c * u_psi_n - self.k_y * psd + cable_ps + dist.yaw_nm + reaction)
                    / j_psi;
            return [thdd, psdd];
        }
        // (K1 − K2) ψ̇ sin θ cos θ, shared by the centrifugal and Coriolis terms.
        let dk_psd_sc = (self.k1 - self.k2) * psd * s * c;
        // SPEC §2: J_θ θ̈ = l_m U_θ + M_g + M_cable − k_p θ̇ − ½(K1−K2) ψ̇² sin 2θ + τ
        let thdd = (self.l_m * u_theta_n + self.grav_cos_nm * c - self.grav_sin_nm * s + cable_th
            - self.k_p * thd
            - dk_psd_sc * psd
            + dist.pitch_nm)
            * self.inv_j_theta;
        // SPEC §2: J_ψ ψ̈ = l_t cos θ U_ψ + M_cable,ψ − k_y ψ̇ + (K1−K2) sin 2θ θ̇ ψ̇ + τ
        let psdd = (self.l_t * c * u_psi_n + cable_ps - self.k_y * psd
            + 2.0 * dk_psd_sc * thd
            + dist.yaw_nm
            + reaction)
            / j_psi;
        [thdd, psdd]
    }

    /// Time derivative of the full plant state (rigid body + motor lag) for the steady motor
    /// speeds `w_ss` the ESCs are driving towards.
    #[inline]
    fn derivative(
        &self,
        x: &[f64; 8],
        sc: (f64, f64),
        w_ss: &[f64; 4],
        k: &[f64; 4],
        dist: &Torques,
    ) -> [f64; 8] {
        let u_theta = k[0] * x[4] * x[4] - k[1] * x[5] * x[5];
        let u_psi = k[2] * x[6] * x[6] - k[3] * x[7] * x[7];
        let body = RigState {
            theta_rad: x[0],
            theta_rate_rad_s: x[1],
            psi_rad: x[2],
            psi_rate_rad_s: x[3],
        };
        let [thdd, psdd] = self.accelerations_sc(&body, sc.0, sc.1, u_theta, u_psi, dist);
        [
            x[1],
            thdd,
            x[3],
            psdd,
            (w_ss[0] - x[4]) * self.inv_tau_m,
            (w_ss[1] - x[5]) * self.inv_tau_m,
            (w_ss[2] - x[6]) * self.inv_tau_m,
            (w_ss[3] - x[7]) * self.inv_tau_m,
        ]
    }

    /// One classical RK4 step of length `dt_s`, then the pitch stop (SPEC §2: velocity into the
    /// stop is removed; the beam rests there until its acceleration points away).
    pub fn rk4_step(
        &self,
        s: &PlantState,
        cmd: &MotorCommand,
        dist: &Torques,
        dt_s: f64,
    ) -> PlantState {
        let w = cmd.w_ss_rad_s.to_array();
        let kt = cmd.k_thrust.to_array();
        let m = s.motor_rad_s;
        let x0 = [
            s.body.theta_rad,
            s.body.theta_rate_rad_s,
            s.body.psi_rad,
            s.body.psi_rate_rad_s,
            m.down,
            m.up,
            m.left,
            m.right,
        ];
        let h = dt_s;
        // One sin_cos per step: the stages' θ differ from θ₀ by a small δ (angle addition).
        let (s0, c0) = x0[0].sin_cos();
        let k1 = self.derivative(&x0, (s0, c0), &w, &kt, dist);
        let mut xt = [0.0; 8];
        for i in 0..8 {
            xt[i] = x0[i] + 0.5 * h * k1[i];
        }
        let k2 = self.derivative(&xt, shifted_sin_cos(s0, c0, xt[0] - x0[0]), &w, &kt, dist);
        for i in 0..8 {
            xt[i] = x0[i] + 0.5 * h * k2[i];
        }
        let k3 = self.derivative(&xt, shifted_sin_cos(s0, c0, xt[0] - x0[0]), &w, &kt, dist);
        for i in 0..8 {
            xt[i] = x0[i] + h * k3[i];
        }
        let k4 = self.derivative(&xt, shifted_sin_cos(s0, c0, xt[0] - x0[0]), &w, &kt, dist);
        let mut x = [0.0; 8];
        for i in 0..8 {
            x[i] = x0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        // Pitch stop.
        if x[0] >= self.theta_max {
            x[0] = self.theta_max;
            x[1] = x[1].min(0.0);
        } else if x[0] <= -self.theta_max {
            x[0] = -self.theta_max;
            x[1] = x[1].max(0.0);
        }
        PlantState {
            body: RigState {
                theta_rad: x[0],
                theta_rate_rad_s: x[1],
                psi_rad: x[2],
                psi_rate_rad_s: x[3],
            },
            motor_rad_s: PerMotor {
                down: x[4].max(0.0),
                up: x[5].max(0.0),
                left: x[6].max(0.0),
                right: x[7].max(0.0),
            },
        }
    }

    /// Net thrusts (U_θ, U_ψ) [N] at the given motor speeds under a command (SPEC §1 signs).
    pub fn net_thrusts_n(&self, cmd: &MotorCommand, w: &PerMotor<f64>) -> (f64, f64) {
        let t = cmd.thrusts_n(w);
        (t.down - t.up, t.left - t.right)
    }

    /// Total mechanical energy ½J_θθ̇² + ½J_ψψ̇² + V(θ) [J], V = −∫M_g dθ (cables excluded).
    pub fn energy_j(&self, x: &RigState) -> f64 {
        let (s, c) = x.theta_rad.sin_cos();
        let v = -(self.grav_cos_nm * s + self.grav_sin_nm * c);
        0.5 * self.j_theta * x.theta_rate_rad_s.powi(2)
            + 0.5 * self.j_psi(x.theta_rad) * x.psi_rate_rad_s.powi(2)
            + v
    }

    /// Analytic Jacobian of the accelerations [θ̈, ψ̈] of SPEC §2 (or the thesis's printed
    /// form with `thesis_exact`) at state x and net thrusts U_θ, U_ψ, disturbances aside: the
    /// continuous-time rows of thesis eq. 3.77 evaluated anywhere. The EKF's Euler-step
    /// Jacobian (`estimation::process`) and the frequency-response linearisation
    /// (`crate::linear`) both use it.
    pub fn body_jacobian(&self, x: &RigState, u_theta_n: f64, u_psi_n: f64) -> BodyJacobian {
        let m = self;
        let (th, w, ps, om) = (x.theta_rad, x.theta_rate_rad_s, x.psi_rad, x.psi_rate_rad_s);
        let (s, c) = th.sin_cos();
        let s2 = 2.0 * s * c;
        let c2 = c * c - s * s;
        let dk = m.k1 - m.k2;
        let j_psi = m.k1 * c * c + m.k2 * s * s;
        // dJ_ψ/dθ = (K2 − K1) sin 2θ.
        let dj_psi = -dk * s2;
        // One division each; the entries multiply by the reciprocals.
        let inv_jth = 1.0 / m.j_theta;
        let inv_jpsi = 1.0 / j_psi;
        let reaction = m.yaw_reaction * u_theta_n;
        let (a_th, a_w, a_om, b_th, b_w, b_ps, b_om);
        if m.thesis_exact {
            // θ̈ = (g_c cos θ + g_s sin θ + l_m U_θ − D ψ̇² sin 2θ − k_p θ̇ + cable + τ)/J_θ
            a_th = (-m.grav_cos_nm * s + m.grav_sin_nm * c
                - 2.0 * m.d_thesis * om * om * c2
                - m.k_c_theta)
                * inv_jth;
            a_w = -m.k_p * inv_jth;
            a_om = -2.0 * m.d_thesis * om * s2 * inv_jth;
            // ψ̈ = N/J_ψ, N = l_t cos θ U_ψ − k_y ψ̇ − k_cψ ψ + reaction
            let nn = m.l_t * c * u_psi_n - m.k_y * om - m.k_c_psi * ps + reaction;
            b_th = (-m.l_t * s * u_psi_n) * inv_jpsi - nn * dj_psi * (inv_jpsi * inv_jpsi);
            b_w = 0.0;
            b_ps = -m.k_c_psi * inv_jpsi;
            b_om = -m.k_y * inv_jpsi;
        } else {
            // SPEC §2: J_θ θ̈ = l_m U_θ + g_c cos θ − g_s sin θ − k_cθ(θ − θ_c0) − k_p θ̇
            //                    − ½(K1 − K2) ψ̇² sin 2θ
            a_th = (-m.grav_cos_nm * s - m.grav_sin_nm * c - m.k_c_theta - dk * om * om * c2)
                * inv_jth;
            a_w = -m.k_p * inv_jth;
            a_om = -dk * om * s2 * inv_jth;
            // J_ψ ψ̈ = N = l_t cos θ U_ψ − k_cψ ψ − k_y ψ̇ + (K1 − K2) sin 2θ θ̇ ψ̇ + reaction
            let nn =
                m.l_t * c * u_psi_n - m.k_c_psi * ps - m.k_y * om + dk * s2 * w * om + reaction;
            let dn_dth = -m.l_t * s * u_psi_n + 2.0 * dk * c2 * w * om;
            b_th = dn_dth * inv_jpsi - nn * dj_psi * (inv_jpsi * inv_jpsi);
            b_w = dk * s2 * om * inv_jpsi;
            b_ps = -m.k_c_psi * inv_jpsi;
            b_om = (-m.k_y + dk * s2 * w) * inv_jpsi;
        }
        BodyJacobian {
            theta_dd: [a_th, a_w, 0.0, a_om],
            psi_dd: [b_th, b_w, b_ps, b_om],
            // θ̈ = (l_m U_θ + …)/J_θ; ψ̈ = (l_t cos θ U_ψ + reaction U_θ + …)/J_ψ (SPEC §2, §3).
            theta_dd_du: [m.l_m * inv_jth, 0.0],
            psi_dd_du: [m.yaw_reaction * inv_jpsi, m.l_t * c * inv_jpsi],
        }
    }

    /// Net pitch thrust that holds the beam still at θ (static balance l_m U + M_g + M_cable = 0).
    pub fn hover_thrust_n(&self, theta: f64) -> f64 {
        -(self.gravity_moment_nm(theta) + self.cable_pitch_nm(theta)) / self.l_m
    }

    /// Net yaw thrust U_ψ [N] that balances the yaw cable at ψ with the beam at θ: the static
    /// balance l_t cos θ U_ψ − k_cψ ψ = 0 (SPEC §2), with cos θ floored at 0.1 so that a
    /// beam near vertical, where the yaw motors have no authority, asks for a bounded thrust.
    pub fn yaw_cable_thrust_n(&self, theta: f64, psi: f64) -> f64 {
        self.k_c_psi * psi / (self.l_t * theta.cos().max(0.1))
    }
}

#[cfg(test)]
mod tests {
    use super::shifted_sin_cos;

    #[test]
    fn shifted_sin_cos_matches_the_library_to_rounding() {
        for i in 0..2000 {
            let th = -1.6 + f64::from(i) * 0.0016;
            let (s0, c0) = th.sin_cos();
            for d in [-0.03, -0.019, -1e-3, 0.0, 2e-4, 0.0195, 0.5] {
                let (s, c) = shifted_sin_cos(s0, c0, d);
                let (se, ce) = (th + d).sin_cos();
                assert!(
                    (s - se).abs() < 4e-16 && (c - ce).abs() < 4e-16,
                    "θ {th}, δ {d}"
                );
            }
        }
    }
}
