//! Every live-editable setting of the controllers and estimators, with its human label and
//! tooltip (meaning and the SPEC section or thesis equation): the one place this text lives.
//!
//! A field added to a configuration struct must get a line here; the tests below compare
//! each kind's fields with the struct's serde form, so a missing line fails them. Labels and
//! tooltips use only glyphs the app's bundled font has (a test checks): no combining dots
//! (write dθ/dt, not θ with a dot) and no arrows. Must not: validate or apply settings.

use super::{meta, Element, FieldMeta, FieldMut, FieldRef, FieldValue, FieldVisitor};
use super::{FieldVisitorMut, Fields};
use crate::control::allocator::CfsfMotorGains;
use crate::control::fuzzy::{FuzzyAxisConfig, RuleTable};
use crate::control::lqr::LqrAxisWeights;
use crate::control::pid::PidMotorGains;
use crate::control::{
    CfsfGains, ControllerKind, ControllerSection, FuzzyConfig, GravityCompSource, LqrConfig,
    OpenLoopConfig, PidGains, YawCableComp,
};
use crate::estimation::{
    AccelFilterConfig, AccelSource, EstimatorKind, EstimatorSection, FusionConfig, FusionMethod,
    KalmanConfig, TruthConfig,
};
use crate::propulsion::MotorDuties;
use crate::{choice, fields};

/// Tables of the `[estimator]` section that every IMU-based estimator shares (shown after
/// the kind's own table; not for `truth`).
pub const ESTIMATOR_SHARED: [&str; 2] = ["fusion", "accel"];

// ---------------------------------------------------------------------------------------
// Controllers

/// The duty ceiling: the one setting every controller shares.
const DUTY_CEILING: FieldMeta = meta(
    "duty ceiling",
    "Safe maximum duty of every motor, after each controller's own clamp to [0, 100] %. The \
     thrust saturates at 74–76 % duty (SPEC §1, §6; thesis Table 3.2).",
)
.with_key("duty_ceiling_pct")
.range(50.0, 100.0);

/// The group heading of a controller kind's settings.
fn controller_meta(kind: ControllerKind) -> FieldMeta {
    let (label, help) = match kind {
        ControllerKind::OpenLoop => (
            "open loop — constant duties or a schedule",
            "No feedback: constant duties, or a piecewise-constant duty schedule from a CSV.",
        ),
        ControllerKind::Cfsf => (
            "CFSF — cascade full-state feedback",
            "Cascade full-state feedback with the control allocator: one active and one \
             reactive motor per axis (thesis §4.1, eq. 4.1–4.14; SPEC §6).",
        ),
        ControllerKind::Pid => (
            "PID — two opposing PIDs per axis",
            "Two opposing PIDs per axis, no gravity compensation, with anti-windup \
             (thesis §4.2, eq. 4.16/4.17; SPEC §6).",
        ),
        ControllerKind::Fuzzy => (
            "fuzzy — Mamdani FLCs",
            "Two Mamdani FLCs per axis on (e, ė), min/max inference, centroid \
             (thesis §4.3, Tables 4.3/4.4; SPEC §6, §11).",
        ),
        ControllerKind::Lqr => (
            "LQR — discrete LQR with integral action",
            "Discrete LQR on the model linearised at an operating point, weights by Bryson's \
             rule, integral action (SPEC §6, beyond the thesis).",
        ),
    };
    meta(label, help).with_key(kind.as_str())
}

/// What the Controller panel edits: the duty ceiling and the settings of the selected kind
/// only (the other kinds' tables are kept as they are).
impl Fields for ControllerSection {
    fn visit(&self, v: &mut dyn FieldVisitor) {
        v.field(&DUTY_CEILING, FieldRef::Number(self.duty_ceiling_pct));
        let m = controller_meta(self.kind);
        match self.kind {
            ControllerKind::OpenLoop => v.field(&m, self.open_loop.field_ref()),
            ControllerKind::Cfsf => v.field(&m, self.cfsf.field_ref()),
            ControllerKind::Pid => v.field(&m, self.pid.field_ref()),
            ControllerKind::Fuzzy => v.field(&m, self.fuzzy.field_ref()),
            ControllerKind::Lqr => v.field(&m, self.lqr.field_ref()),
        }
    }
    fn visit_mut(&mut self, v: &mut dyn FieldVisitorMut) {
        v.field(&DUTY_CEILING, FieldMut::Number(&mut self.duty_ceiling_pct));
        let m = controller_meta(self.kind);
        match self.kind {
            ControllerKind::OpenLoop => v.field(&m, self.open_loop.field_mut()),
            ControllerKind::Cfsf => v.field(&m, self.cfsf.field_mut()),
            ControllerKind::Pid => v.field(&m, self.pid.field_mut()),
            ControllerKind::Fuzzy => v.field(&m, self.fuzzy.field_mut()),
            ControllerKind::Lqr => v.field(&m, self.lqr.field_mut()),
        }
    }
}

fields!(OpenLoopConfig {
    duties_pct => meta(
        "constant duties",
        "Duties of the four motors when no CSV is given. 50 % is zero throttle, the motor \
         turns from about 51 %, the linear range is 55–73 % (SPEC §1, §3).",
    ),
    csv => meta(
        "duty schedule CSV",
        "Piecewise-constant duties (columns t_s, down_pct, up_pct, left_pct, right_pct), \
         relative to the scenario file; loaded with the scenario, so it is changed there.",
    ),
});

fields!(MotorDuties {
    down => meta("down motor", "Pitch down motor: blows downward, raises the main beam (+θ)."),
    up => meta("up motor", "Pitch up motor: pushes the main beam down (−θ)."),
    left => meta("left motor", "Yaw left motor: turns +ψ."),
    right => meta("right motor", "Yaw right motor: turns −ψ."),
});

/// Γ(θ), shared by CFSF and fuzzy.
const GRAVITY: FieldMeta = meta(
    "Γ(θ) — gravity compensation",
    "Duty that holds the beam at θ without feedback, added to both pitch motors (thesis \
     eq. 4.3, 4.8; SPEC §6). model: inverted from the identified static balance; thesis: \
     the polynomials of thesis eq. 3.34/3.35; off: both motors idle at their dead-zone edges.",
);

choice!(GravityCompSource {
    Model => "model",
    Thesis => "thesis",
    Off => "off",
});

choice!(YawCableComp {
    Model => "model",
    Off => "off",
});

fields!(CfsfGains {
    pitch_down => meta(
        "pitch down motor",
        "Gains of the down motor, active while θ_r > θ (thesis eq. 4.3–4.5).",
    ),
    pitch_up => meta(
        "pitch up motor",
        "Gains of the up motor, active while θ_r < θ (thesis eq. 4.6–4.8).",
    ),
    yaw => meta(
        "yaw motors",
        "One gain set for both yaw motors, as in the thesis; no gravity compensation \
         (thesis eq. 4.9–4.14).",
    ),
    gravity => GRAVITY,
    yaw_cable => meta(
        "yaw cable compensation",
        "Duty that balances the yaw cable at the reference, k_cψ ψ_r / (l_t cos θ), on the yaw \
         motor that pulls against it (the LQR's trim; not in the thesis). off: both yaw motors \
         start from their dead-zone edges, thesis eq. 4.9/4.10 (docs/control.md).",
    ),
    printed_reactive => meta(
        "reactive term as printed",
        "Use thesis eq. 4.7/4.12 as printed ((+e K_P + dy/dt) in the up/right reactive term) \
         instead of the mirror image of eq. 4.5 (docs/control.md).",
    ),
});

fields!(CfsfMotorGains {
    k_p_per_s => meta(
        "K_P — position gain",
        "Velocity demand per degree of angle error: u_c = [((r − y) K_P − dy/dt) K_V − \
         d²y/dt²] K_A (thesis eq. 4.1, SPEC §6); also in the reactive term (thesis eq. 4.2).",
    ),
    k_v_per_s => meta(
        "K_V — velocity gain",
        "Acceleration demand per °/s of velocity error (r − y) K_P − dy/dt (thesis eq. 4.1); \
         with K_P it sets the reactive, braking term of the mirror motor (thesis eq. 4.2).",
    ),
    k_a_pct_per_dps2 => meta(
        "K_A — acceleration gain",
        "Duty of the active motor per °/s² of acceleration error (thesis eq. 4.1, 4.4, 4.6).",
    ),
    k_r_pct_per_dps2 => meta(
        "K_R — reactive output gain",
        "Duty of the reactive (braking) motor per °/s² of the reactive term of thesis eq. 4.2, \
         which prints no output gain (docs/control.md); it acts only while the beam moves \
         towards the reference (thesis eq. 4.5, 4.7).",
    ),
});

fields!(PidGains {
    pitch_down => meta(
        "pitch down motor",
        "PID of the down motor on e = θ_r − θ (thesis eq. 4.16).",
    ),
    pitch_up => meta(
        "pitch up motor",
        "PID of the up motor on −e (thesis eq. 4.17).",
    ),
    yaw => meta(
        "yaw motors",
        "One gain set for both yaw motors: left on e = ψ_r − ψ, right on −e.",
    ),
    anti_windup => meta(
        "anti-windup",
        "Stop integrating while the output saturates in the error's direction or |e| is \
         outside the integration band, and bound the integral (SPEC §6, beyond the thesis). \
         Off only to show what it prevents.",
    ),
});

fields!(PidMotorGains {
    k_p_pct_per_deg => meta(
        "K_P — proportional gain",
        "Duty above the motor's idle per degree of error e = r − y (thesis eq. 4.16/4.17).",
    ),
    k_i_pct_per_deg_s => meta(
        "K_I — integral gain",
        "Duty per degree-second of integrated error, K_I ∫e dt (thesis eq. 4.16/4.17).",
    ),
    k_d_pct_per_dps => meta(
        "K_D — derivative gain",
        "Duty per °/s of error rate de/dt; thesis eq. 4.16 prints the term as a rate times \
         dt, read as K_D de/dt (docs/control.md).",
    ),
    integral_limit_pct => meta(
        "integral limit",
        "Bound on the integral term (anti-windup, SPEC §6, beyond the thesis).",
    ),
    integral_band_deg => meta(
        "integration band",
        "The integrator runs only while |e| is inside this band (integral separation: a \
         large error is the P term's job).",
    ),
});

fields!(FuzzyConfig {
    pitch => meta(
        "pitch FLCs",
        "Scaling of the down and up motors' FLCs (thesis §4.3).",
    ),
    yaw => meta(
        "yaw FLCs",
        "Scaling of the left and right motors' FLCs (thesis §4.3).",
    ),
    pitch_rules => meta(
        "pitch rule table",
        "Output set per (e, ė) input set, thesis Table 4.3; edited in the Fuzzy tab, or \
         replaced by pitch_rules_csv.",
    ),
    yaw_rules => meta(
        "yaw rule table",
        "Output set per (e, ė) input set, thesis Table 4.4; edited in the Fuzzy tab, or \
         replaced by yaw_rules_csv.",
    ),
    pitch_rules_csv => meta(
        "pitch rule CSV",
        "A CSV replacing Table 4.3, relative to the scenario file; loaded with the scenario.",
    ),
    yaw_rules_csv => meta(
        "yaw rule CSV",
        "A CSV replacing Table 4.4, relative to the scenario file; loaded with the scenario.",
    ),
    gravity => GRAVITY,
    gravity_at_reference => meta(
        "Γ at the reference",
        "Evaluate Γ at θ_r instead of the estimate θ: a position feed-forward through the \
         beam's own gravity and cable stiffness (docs/control.md).",
    ),
});

fields!(FuzzyAxisConfig {
    e_scale_per_deg => meta(
        "k_e — error input scale",
        "Maps e = r − y [°] into the input universe of the nine sets VNL … VPL centred at \
         −90 … 90 (SPEC §6; thesis eq. 4.18). Negative mirrors the table's position action.",
    ),
    edot_scale_per_dps => meta(
        "k_ė — error-rate input scale",
        "Maps the error rate ė = dy/dt − dr/dt [°/s] (the sign SPEC §11 fixes) into the input \
         universe (SPEC §6). Negative mirrors the table's rate action.",
    ),
    k_out_pct => meta(
        "k_out — output gain",
        "duty = Γ(θ) + k_out · DC / 100, DC the centroid in [0, 100] (SPEC §6, default 24).",
    ),
    rate_demand_per_s => meta(
        "λ — velocity demand",
        "The rate input becomes ė − λ e = dy/dt − (dr/dt + λ e), the rate error against the \
         velocity demand λ e (SPEC §11, beyond the thesis; 0 is the thesis's controller).",
    ),
});

/// A rule table is edited in its own grid (the Fuzzy tab); here it says which table it is.
impl FieldValue for RuleTable {
    fn field_ref(&self) -> FieldRef<'_> {
        FieldRef::Text(rule_table_text(self))
    }
    fn field_mut(&mut self) -> FieldMut<'_> {
        FieldMut::Text(rule_table_text(self))
    }
}

fn rule_table_text(t: &RuleTable) -> String {
    if *t == RuleTable::thesis_pitch() {
        "thesis Table 4.3".to_string()
    } else if *t == RuleTable::thesis_yaw() {
        "thesis Table 4.4".to_string()
    } else {
        "edited 9 × 9 table".to_string()
    }
}

fields!(LqrConfig {
    operating_theta_deg => meta(
        "θ_op — operating point",
        "Pitch angle at which the model of SPEC §2 is linearised for the design (SPEC §6, \
         beyond the thesis).",
    ),
    pitch => meta(
        "pitch weights",
        "Bryson weights of the pitch axis: Q = diag(1/Δθ², 1/Δ(dθ/dt)², 1/Δz²), R = 1/ΔU².",
    ),
    yaw => meta(
        "yaw weights",
        "Bryson weights of the yaw axis: Q = diag(1/Δψ², 1/Δ(dψ/dt)², 1/Δz²), R = 1/ΔU².",
    ),
});

fields!(LqrAxisWeights {
    angle_deg => meta(
        "Δ angle — acceptable angle error",
        "Largest acceptable angle error; weight 1/Δ² in Q (Bryson's rule).",
    ),
    rate_dps => meta(
        "Δ rate — acceptable rate error",
        "Largest acceptable rate error; weight 1/Δ² in Q (Bryson's rule).",
    ),
    integral_deg_s => meta(
        "Δz — acceptable error integral",
        "Largest acceptable integral of the angle error z = ∫(y − r) dt; weight 1/Δz² in Q.",
    ),
    thrust_n => meta(
        "ΔU — acceptable thrust deviation",
        "Largest acceptable net thrust deviation from the trim; weight 1/ΔU² in R.",
    ),
    integral_limit_n => meta(
        "integral thrust limit",
        "Bound on the integral term's thrust |K_z z| (anti-windup).",
    ),
});

// ---------------------------------------------------------------------------------------
// Estimators

/// The group heading of an estimator kind's own settings; `None` for a kind without any.
fn estimator_meta(kind: EstimatorKind) -> Option<FieldMeta> {
    let (label, help) = match kind {
        EstimatorKind::Truth => (
            "truth — the true state",
            "The simulation's true state (an oracle, simulation only), optionally through \
             the encoders.",
        ),
        EstimatorKind::Complementary => return None,
        EstimatorKind::Kf => (
            "KF — linear Kalman filter",
            "The model linearised once at the equilibrium, as the thesis does (thesis \
             eq. 3.77–3.81); the comparison variant of SPEC §5.6 (Table 5.1 KF vs EKF).",
        ),
        EstimatorKind::Ekf => (
            "EKF — extended Kalman filter",
            "The model of SPEC §2, Euler-discretised (thesis eq. 3.76), Jacobian at the \
             estimate every step (thesis eq. 3.71–3.75; SPEC §5.6).",
        ),
        EstimatorKind::Ukf => (
            "UKF — unscented Kalman filter",
            "Nine sigma points through the same model as the EKF (SPEC §5, beyond the \
             thesis).",
        ),
    };
    Some(meta(label, help).with_key(kind.as_str()))
}

/// Whether an estimator kind has a table of its own (`complementary` runs only the shared IMU
/// pipeline).
pub fn estimator_has_own_settings(kind: EstimatorKind) -> bool {
    estimator_meta(kind).is_some()
}

const FUSION: FieldMeta = meta(
    "IMU fusion (shared)",
    "The IMU pipeline every IMU-based estimator runs first: calibration, accelerometer and \
     gyro angles, fusion, tilt-compensated heading (SPEC §5.1–5.5; thesis Fig. 3.18).",
)
.with_key("fusion");

const ACCEL: FieldMeta = meta(
    "acceleration filter (shared)",
    "Angular acceleration: difference of the estimated rate through a second-order \
     low-pass (SPEC §5.7; thesis §3.10.4).",
)
.with_key("accel");

/// What the Estimator panel edits: the selected kind's own settings, then (for every kind
/// but `truth`) the shared IMU pipeline and acceleration filter.
impl Fields for EstimatorSection {
    fn visit(&self, v: &mut dyn FieldVisitor) {
        if let Some(m) = estimator_meta(self.kind) {
            match self.kind {
                EstimatorKind::Truth => v.field(&m, self.truth.field_ref()),
                EstimatorKind::Kf => v.field(&m, self.kf.field_ref()),
                EstimatorKind::Ekf => v.field(&m, self.ekf.field_ref()),
                EstimatorKind::Ukf => v.field(&m, self.ukf.field_ref()),
                EstimatorKind::Complementary => {}
            }
        }
        if self.kind != EstimatorKind::Truth {
            v.field(&FUSION, self.fusion.field_ref());
            v.field(&ACCEL, self.accel.field_ref());
        }
    }
    fn visit_mut(&mut self, v: &mut dyn FieldVisitorMut) {
        if let Some(m) = estimator_meta(self.kind) {
            match self.kind {
                EstimatorKind::Truth => v.field(&m, self.truth.field_mut()),
                EstimatorKind::Kf => v.field(&m, self.kf.field_mut()),
                EstimatorKind::Ekf => v.field(&m, self.ekf.field_mut()),
                EstimatorKind::Ukf => v.field(&m, self.ukf.field_mut()),
                EstimatorKind::Complementary => {}
            }
        }
        if self.kind != EstimatorKind::Truth {
            v.field(&FUSION, self.fusion.field_mut());
            v.field(&ACCEL, self.accel.field_mut());
        }
    }
}

fields!(TruthConfig {
    quantize_encoders => meta(
        "through the encoders",
        "Replace the true angles by the encoder readings (pitch 256, yaw 300 lines, ×4 \
         quadrature; SPEC §4).",
    ),
});

/// The entries of a Q or R diagonal: state order [θ, dθ/dt, ψ, dψ/dt], each named with its
/// own unit suffix (angles in deg², rates in (deg/s)², SPEC §5.6).
const Q_ENTRIES: [Element; 4] = [
    Element {
        key: "theta_deg2",
        label: "Q θ",
    },
    Element {
        key: "theta_rate_dps_sq",
        label: "Q dθ/dt",
    },
    Element {
        key: "psi_deg2",
        label: "Q ψ",
    },
    Element {
        key: "psi_rate_dps_sq",
        label: "Q dψ/dt",
    },
];
const R_ENTRIES: [Element; 4] = [
    Element {
        key: "theta_deg2",
        label: "R θ",
    },
    Element {
        key: "theta_rate_dps_sq",
        label: "R dθ/dt",
    },
    Element {
        key: "psi_deg2",
        label: "R ψ",
    },
    Element {
        key: "psi_rate_dps_sq",
        label: "R dψ/dt",
    },
];

fields!(KalmanConfig {
    q_diag_deg2 => meta(
        "Q — process noise per IMU period",
        "Diagonal of the process noise covariance in P- = A P A^T + Q (thesis eq. 3.72), \
         default 1e-4 each (thesis eq. 3.83; SPEC §5.6). In deg² and (deg/s)² here, SI in \
         the filter; a step of another length scales it by dt · IMU rate.",
    )
    .log()
    .elements(&Q_ENTRIES),
    r_diag_deg2 => meta(
        "R — measurement noise",
        "Diagonal of the noise covariance of the fused measurement z = [θ, dθ/dt, ψ, dψ/dt] \
         (H = I), in K = P H^T (H P H^T + R)^-1 (thesis eq. 3.75); default 0.02, 0.5, 0.03, \
         0.6 (thesis eq. 3.83; SPEC §5.6): R = 0.02 °² is σ_θ ≈ 0.14°.",
    )
    .log()
    .elements(&R_ENTRIES),
    initial_std_deg => meta(
        "σ₀ — initial std. dev.",
        "Standard deviation of every state after a reset, P₀ = σ₀² I: in ° for θ and ψ, in \
         °/s for the two rates.",
    ),
    gate_sigma => meta(
        "innovation gate (σ; 0 = off)",
        "Refuse an update whose normalised innovation |z_i − x_i| / √S_ii exceeds this in any \
         component (beyond the thesis); 0 = no gate.",
    ),
    equilibrium_theta_deg => meta(
        "θ⁰ — KF linearisation point",
        "kf only: the model is linearised once about θ⁰ with the hover thrust (thesis \
         eq. 3.77–3.81); ekf and ukf ignore it.",
    ),
    motor_lag => meta(
        "motor lag in the model",
        "The filter's model takes the thrust through the motor lag τ_m (SPEC §3); off: at \
         steady motor speed.",
    ),
    disturbance_states => meta(
        "disturbance states (6-state filter)",
        "Add a random-walk disturbance d_θ, d_ψ (torque over inertia) to the model's \
         accelerations, d²θ/dt² = f_θ(x, u) + d_θ (SPEC §11): the estimate then follows a hand or \
         a push the model cannot know, instead of drifting from the encoder.",
    ),
    disturbance_q_diag_dps2_sq => meta(
        "Q_d — disturbance random walk per IMU period",
        "Diagonal of the disturbance states' process noise (SPEC §11): larger follows a \
         changing disturbance faster, and lets more gyro noise into d.",
    )
    .log()
    .elements(&QD_ENTRIES),
    disturbance_initial_std_dps2 => meta(
        "σ_d0 — disturbance initial std. dev.",
        "Standard deviation of d_θ and d_ψ after a reset, in °/s².",
    ),
});

const QD_ENTRIES: [Element; 2] = [
    Element {
        key: "theta_dps2_sq",
        label: "Q d_θ",
    },
    Element {
        key: "psi_dps2_sq",
        label: "Q d_ψ",
    },
];

choice!(FusionMethod {
    Complementary => "complementary",
    Kalman => "kalman",
});

fields!(FusionConfig {
    method => meta(
        "fusion method",
        "How the gyro angle is fused with the accelerometer and magnetometer angles before \
         the model-based filters (SPEC §5.4): a complementary blend, or one linear KF per \
         angle as the thesis does (thesis §3.9.4). The complementary estimator always blends.",
    ),
    complementary_alpha => meta(
        "α — complementary blend",
        "angle = α · (gyro path) + (1 − α) · (absolute angle), per IMU sample (SPEC §5.4).",
    ),
    gyro_noise_dps => meta(
        "σ_gyro — gyro rate noise",
        "Per-angle KF: std. dev. of the gyro rate error (white noise, vibration, bias drift).",
    ),
    accel_angle_noise_deg => meta(
        "σ_acc — accelerometer angle noise",
        "Per-angle KF: std. dev. of the accelerometer pitch and roll angles (thesis \
         eq. 3.43–3.44); vibration dominates while the motors run (thesis Fig. 3.17).",
    ),
    mag_heading_noise_deg => meta(
        "σ_mag — magnetometer heading noise",
        "Per-angle KF: std. dev. of the tilt-compensated heading (thesis eq. 3.48–3.50).",
    ),
    heading_offset_deg => meta(
        "heading offset",
        "Magnetic heading of the rig's ψ = 0 direction; ψ = heading − offset (0 in \
         simulation, where ψ = 0 points to magnetic north).",
    ),
});

fields!(AccelFilterConfig {
    cutoff_hz => meta(
        "f_c — low-pass cut-off",
        "Cut-off of the second-order low-pass on the differenced rate (thesis eq. 3.84–3.86; \
         SPEC §5.7); must stay below half the control rate.",
    ),
    source => meta(
        "differenced rate",
        "Which rate the acceleration is differenced from: the filter's estimated rate \
         (smooth, the default), or the measured gyro rate held between IMU samples, as \
         thesis §3.10.4 does, so measurement noise reaches the controller as on the rig \
         (SPEC §11, Table 5.2).",
    ),
});

choice!(AccelSource {
    EstimatedRate => "estimated_rate",
    MeasuredRate => "measured_rate",
});

#[cfg(test)]
mod tests {
    use super::super::{leaf_paths, unit_and_range, Choice, FieldRef, FieldVisitor};
    use super::*;
    use std::collections::BTreeSet;

    /// Dotted paths of every leaf of a serde value (objects descended, arrays are leaves).
    fn serde_leaves(prefix: &str, v: &serde_json::Value, out: &mut BTreeSet<String>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, v) in m {
                    serde_leaves(&super::super::join(prefix, k), v, out);
                }
            }
            _ => {
                out.insert(prefix.to_string());
            }
        }
    }

    fn visited(f: &dyn Fields) -> BTreeSet<String> {
        let paths = leaf_paths(f);
        let set: BTreeSet<String> = paths.iter().cloned().collect();
        assert_eq!(
            set.len(),
            paths.len(),
            "a field is visited twice: {paths:?}"
        );
        set
    }

    const CONTROLLER_KINDS: [ControllerKind; 5] = [
        ControllerKind::OpenLoop,
        ControllerKind::Cfsf,
        ControllerKind::Pid,
        ControllerKind::Fuzzy,
        ControllerKind::Lqr,
    ];
    const ESTIMATOR_KINDS: [EstimatorKind; 5] = [
        EstimatorKind::Truth,
        EstimatorKind::Complementary,
        EstimatorKind::Kf,
        EstimatorKind::Ekf,
        EstimatorKind::Ukf,
    ];

    #[test]
    fn every_controller_kind_shows_every_serde_field_of_its_table() {
        let json = serde_json::to_value(ControllerSection::default()).expect("serialises");
        // A new table in the section must be a kind's (or get a visitor entry).
        let top: BTreeSet<&str> = json
            .as_object()
            .expect("a table")
            .keys()
            .map(String::as_str)
            .collect();
        let mut expected_top: BTreeSet<&str> = ["kind", "duty_ceiling_pct"].into();
        expected_top.extend(
            CONTROLLER_KINDS
                .iter()
                .map(crate::control::ControllerKind::as_str),
        );
        assert_eq!(top, expected_top);
        for kind in CONTROLLER_KINDS {
            let section = ControllerSection {
                kind,
                ..ControllerSection::default()
            };
            let mut expected = BTreeSet::from(["duty_ceiling_pct".to_string()]);
            serde_leaves(kind.as_str(), &json[kind.as_str()], &mut expected);
            assert_eq!(visited(&section), expected, "{}", kind.as_str());
        }
    }

    #[test]
    fn every_estimator_kind_shows_every_serde_field_of_its_tables() {
        let json = serde_json::to_value(EstimatorSection::default()).expect("serialises");
        let top: BTreeSet<&str> = json
            .as_object()
            .expect("a table")
            .keys()
            .map(String::as_str)
            .collect();
        let mut expected_top: BTreeSet<&str> = ["kind"].into();
        expected_top.extend(
            ESTIMATOR_KINDS
                .iter()
                .map(crate::estimation::EstimatorKind::as_str),
        );
        expected_top.extend(ESTIMATOR_SHARED);
        // `complementary` has no table of its own.
        expected_top.remove("complementary");
        assert_eq!(top, expected_top);
        for kind in ESTIMATOR_KINDS {
            let section = EstimatorSection {
                kind,
                ..EstimatorSection::default()
            };
            let mut expected = BTreeSet::new();
            if let Some(own) = json.get(kind.as_str()) {
                serde_leaves(kind.as_str(), own, &mut expected);
            }
            if kind != EstimatorKind::Truth {
                for shared in ESTIMATOR_SHARED {
                    serde_leaves(shared, &json[shared], &mut expected);
                }
            }
            assert_eq!(visited(&section), expected, "{}", kind.as_str());
        }
    }

    #[test]
    fn choices_are_the_serde_names_of_every_variant() {
        fn check<T: Choice + serde::Serialize>(mut v: T) {
            for (i, name) in v.options().iter().enumerate() {
                assert!(v.set_index(i));
                assert_eq!(v.index(), i);
                assert_eq!(serde_json::to_value(&v).expect("serialises"), *name);
            }
            assert!(!v.set_index(v.options().len()), "no option past the end");
        }
        check(GravityCompSource::Model);
        check(FusionMethod::Kalman);
        check(AccelSource::EstimatedRate);
    }

    /// (path, label with unit) of every leaf and vector entry, as a panel labels them.
    fn labels(f: &dyn Fields) -> Vec<(String, String, String)> {
        struct L {
            prefix: String,
            parent_key: String,
            out: Vec<(String, String, String)>,
        }
        impl FieldVisitor for L {
            fn field(&mut self, meta: &FieldMeta, value: FieldRef<'_>) {
                let path = super::super::join(&self.prefix, meta.key);
                let unit_key = meta.unit_key(&self.parent_key).to_string();
                match value {
                    FieldRef::Group(g) => {
                        let mut inner = L {
                            prefix: path,
                            parent_key: unit_key,
                            out: Vec::new(),
                        };
                        g.visit(&mut inner);
                        self.out.append(&mut inner.out);
                    }
                    FieldRef::Numbers(xs) if !meta.elements.is_empty() => {
                        assert_eq!(xs.len(), meta.elements.len(), "{path}: one label per entry");
                        for (i, e) in meta.elements.iter().enumerate() {
                            let unit = meta.element_unit(i, &self.parent_key);
                            self.out
                                .push((format!("{path}[{i}]"), e.label.to_string(), unit));
                        }
                    }
                    _ => {
                        let unit = unit_and_range(&unit_key).0;
                        self.out.push((path, meta.label.to_string(), unit));
                    }
                }
            }
        }
        let mut l = L {
            prefix: String::new(),
            parent_key: String::new(),
            out: Vec::new(),
        };
        f.visit(&mut l);
        l.out
    }

    fn find(all: &[(String, String, String)], path: &str) -> (String, String) {
        let (_, label, unit) = all
            .iter()
            .find(|(p, ..)| p == path)
            .unwrap_or_else(|| panic!("{path} not shown"));
        (label.clone(), unit.clone())
    }

    #[test]
    fn known_fields_have_their_label_and_unit() {
        let cfsf = ControllerSection {
            kind: ControllerKind::Cfsf,
            ..ControllerSection::default()
        };
        let all = labels(&cfsf);
        let (label, unit) = find(&all, "cfsf.pitch_down.k_p_per_s");
        assert_eq!(
            (label.as_str(), unit.as_str()),
            ("K_P — position gain", "1/s")
        );
        let (label, unit) = find(&all, "cfsf.yaw.k_a_pct_per_dps2");
        assert_eq!(
            (label.as_str(), unit.as_str()),
            ("K_A — acceleration gain", "%/(°/s²)")
        );
        assert_eq!(find(&all, "duty_ceiling_pct").1, "%");

        let pid = ControllerSection {
            kind: ControllerKind::Pid,
            ..ControllerSection::default()
        };
        let all = labels(&pid);
        assert_eq!(find(&all, "pid.pitch_up.k_i_pct_per_deg_s").1, "%/(°·s)");
        let open = ControllerSection::default();
        // A key without a suffix takes its group's unit.
        assert_eq!(find(&labels(&open), "open_loop.duties_pct.down").1, "%");

        let ekf = EstimatorSection {
            kind: EstimatorKind::Ekf,
            ..EstimatorSection::default()
        };
        let all = labels(&ekf);
        for m in ["q", "r"] {
            let units: Vec<String> = (0..4)
                .map(|i| find(&all, &format!("ekf.{m}_diag_deg2[{i}]")).1)
                .collect();
            assert_eq!(
                units,
                ["°²", "(°/s)²", "°²", "(°/s)²"],
                "{m}: angles °², rates (°/s)²"
            );
        }
        assert_eq!(find(&all, "ekf.r_diag_deg2[1]").0, "R dθ/dt");
        assert_eq!(find(&all, "fusion.gyro_noise_dps").1, "°/s");
    }

    /// Every glyph of the labels and tooltips is in the app's bundled proportional font
    /// (Ubuntu-Light; each checked with `fc-query --format=%{charset}`): a missing glyph would
    /// draw a box.
    #[test]
    fn labels_and_tooltips_use_only_glyphs_the_font_has() {
        const NON_ASCII: &str = "§—–·°²±×√≈≤≥−…∫ΓΔθψφλσατωεμπδėΣ⁰₀";
        struct Texts(Vec<String>);
        impl FieldVisitor for Texts {
            fn field(&mut self, meta: &FieldMeta, value: FieldRef<'_>) {
                self.0.push(meta.label.to_string());
                self.0.push(meta.help.to_string());
                self.0
                    .extend(meta.elements.iter().map(|e| e.label.to_string()));
                if let FieldRef::Group(g) = value {
                    g.visit(self);
                }
            }
        }
        let mut t = Texts(Vec::new());
        for kind in CONTROLLER_KINDS {
            let s = ControllerSection {
                kind,
                ..ControllerSection::default()
            };
            s.visit(&mut t);
        }
        for kind in ESTIMATOR_KINDS {
            let s = EstimatorSection {
                kind,
                ..EstimatorSection::default()
            };
            s.visit(&mut t);
        }
        assert!(t.0.len() > 100, "every text visited ({})", t.0.len());
        for text in &t.0 {
            assert!(!text.trim().is_empty(), "a label or tooltip is empty");
            for c in text.chars() {
                assert!(
                    c.is_ascii() || NON_ASCII.contains(c),
                    "`{c}` (U+{:04X}) in `{text}` is not in the bundled font",
                    u32::from(c)
                );
            }
        }
    }
}
