//! The one clamp every controller output passes: [0, 100] % and then the duty ceiling
//! (SPEC §6). The active/reactive motor split of eq. 4.4–4.7 and 4.11–4.14 also lives here.

use crate::propulsion::MotorDuties;

/// Clamp duties to [0, min(ceiling, 100)] %; non-finite duties become 0 (motor stopped).
pub fn clamp_duties(d: MotorDuties, ceiling_pct: f64) -> MotorDuties {
    d.clamped(ceiling_pct)
}

/// sgn with sgn(0) = 0 (SPEC §6).
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
