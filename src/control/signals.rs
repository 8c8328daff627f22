//! The thesis controllers' view of one tick: the SI reference and estimate turned into the
//! degree signals (error, velocity relative to the reference, acceleration) that CFSF, PID
//! and fuzzy take (SPEC §1: degrees at this boundary).
//!
//! Must not: hold state or read gains.

use super::allocator::AxisSignals;
use crate::estimation::Estimate;
use crate::trajectory::Reference;

/// Degrees of an SI estimate and reference, the thesis controllers' view of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DegreeSignals {
    pub pitch: AxisSignals,
    pub yaw: AxisSignals,
}

/// Convert the estimate and the reference to degree signals; `None` when anything is
/// non-finite (the caller then outputs zero throttle).
pub(crate) fn degree_signals(r: &Reference, e: &Estimate) -> Option<DegreeSignals> {
    let x = &e.state;
    let vals = [
        r.theta_rad,
        r.theta_rate_rad_s,
        r.psi_rad,
        r.psi_rate_rad_s,
        x.theta_rad,
        x.theta_rate_rad_s,
        x.psi_rad,
        x.psi_rate_rad_s,
        e.accel_rad_s2[0],
        e.accel_rad_s2[1],
    ];
    if !vals.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(DegreeSignals {
        pitch: AxisSignals {
            e_deg: (r.theta_rad - x.theta_rad).to_degrees(),
            v_dps: (x.theta_rate_rad_s - r.theta_rate_rad_s).to_degrees(),
            accel_dps2: e.accel_rad_s2[0].to_degrees(),
        },
        yaw: AxisSignals {
            e_deg: (r.psi_rad - x.psi_rad).to_degrees(),
            v_dps: (x.psi_rate_rad_s - r.psi_rate_rad_s).to_degrees(),
            accel_dps2: e.accel_rad_s2[1].to_degrees(),
        },
    })
}
