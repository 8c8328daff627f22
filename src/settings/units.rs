//! Units and default ranges from a setting's name suffix (SPEC §1 naming: `_pct`, `_deg`,
//! `_s`, …), and quotient units for gains named `<quantity>_per_<quantity>`.
//!
//! The one place a suffix becomes a unit: panels and the field catalog both ask here. Must
//! not: know any setting by name (only suffixes).

use std::ops::RangeInclusive;

/// Suffix, unit shown, and the range a typed value of that unit may take. Longer suffixes
/// that end like shorter ones come first (`_dps_sq` before `_s`, `_dps2` before `_s`).
const UNIT_TABLE: &[(&str, &str, f64, f64)] = &[
    ("_pct", "%", 0.0, 100.0),
    // A variance of a rate, (deg/s)² (Q and R entries of θ̇ and ψ̇, SPEC §5.6).
    ("_dps_sq", "(°/s)²", 0.0, 1.0e6),
    // A variance of an angular acceleration (the disturbance states' Q, SPEC §11).
    ("_dps2_sq", "(°/s²)²", 0.0, 1.0e8),
    ("_dps2", "°/s²", -1.0e5, 1.0e5),
    ("_dps", "°/s", -1.0e4, 1.0e4),
    ("_deg2", "°²", 0.0, 1.0e6),
    // An angle integrated over time (an integral gain's denominator, an LQR weight).
    ("_deg_s", "°·s", 0.0, 1.0e6),
    ("_deg", "°", -360.0, 360.0),
    ("_hz", "Hz", 0.0, 1.0e5),
    ("_rad_s", "rad/s", -1.0e4, 1.0e4),
    ("_rad", "rad", -10.0, 10.0),
    ("_nm", "N·m", -100.0, 100.0),
    ("_n", "N", -100.0, 100.0),
    ("_ms", "ms", 0.0, 1.0e6),
    ("_s", "s", 0.0, 1.0e6),
    ("_m", "m", 0.0, 100.0),
    ("_kg", "kg", 0.0, 100.0),
];

fn suffix_unit(key: &str) -> Option<(&'static str, f64, f64)> {
    UNIT_TABLE
        .iter()
        .find(|(suffix, ..)| key.ends_with(suffix))
        .map(|(_, unit, lo, hi)| (*unit, *lo, *hi))
}

/// Unit shown and range allowed for a setting, from its name's suffix. A gain named
/// `<quantity>_per_<quantity>` (`k_a_pct_per_dps2`, `k_p_per_s`) gets the quotient unit
/// (`%/(°/s²)`, `1/s`) and a symmetric range. No suffix: no unit, a wide range.
pub fn unit_and_range(key: &str) -> (String, RangeInclusive<f64>) {
    if let Some(i) = key.rfind("_per_") {
        let (num, den) = (&key[..i], &key[i + 4..]);
        if let Some((den_unit, ..)) = suffix_unit(den) {
            let num_unit = suffix_unit(num).map_or("1", |(u, ..)| u);
            let den_unit = if den_unit.contains(['/', '·']) {
                format!("({den_unit})")
            } else {
                den_unit.to_string()
            };
            return (format!("{num_unit}/{den_unit}"), -1.0e4..=1.0e4);
        }
    }
    match suffix_unit(key) {
        Some((unit, lo, hi)) => (unit.to_string(), lo..=hi),
        None => (String::new(), -1.0e6..=1.0e6),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_come_from_name_suffixes_and_quotients() {
        assert_eq!(unit_and_range("duty_ceiling_pct").0, "%");
        assert_eq!(unit_and_range("k_a_pct_per_dps2").0, "%/(°/s²)");
        assert_eq!(unit_and_range("k_p_per_s").0, "1/s");
        assert_eq!(unit_and_range("kp").0, "");
        assert_eq!(unit_and_range("theta_deg2").0, "°²");
        assert_eq!(unit_and_range("theta_rate_dps_sq").0, "(°/s)²");
        assert_eq!(unit_and_range("gyro_noise_dps").0, "°/s");
        assert_eq!(unit_and_range("integral_deg_s").0, "°·s");
        assert_eq!(unit_and_range("k_i_pct_per_deg_s").0, "%/(°·s)");
        assert_eq!(*unit_and_range("hold_angle_deg").1.start(), -360.0);
    }
}
