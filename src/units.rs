//! Unit conversions at the UI/config boundary (SPEC §1): SI inside, degrees outside.

/// Degrees → radians.
#[inline]
pub fn deg_to_rad(deg: f64) -> f64 {
    deg.to_radians()
}

/// Radians → degrees.
#[inline]
pub fn rad_to_deg(rad: f64) -> f64 {
    rad.to_degrees()
}

/// Revolutions per minute → rad/s.
#[inline]
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * std::f64::consts::TAU / 60.0
}

/// rad/s → revolutions per minute.
#[inline]
pub fn rad_s_to_rpm(w: f64) -> f64 {
    w * 60.0 / std::f64::consts::TAU
}

/// Standard gravity used for g ↔ m/s² conversions of accelerometer data [m/s²].
pub const STANDARD_GRAVITY: f64 = 9.80665;
