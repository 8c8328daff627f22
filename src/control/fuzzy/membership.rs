//! The fuzzy sets of SPEC §6: nine triangular input sets (shoulders at ±90) and six
//! triangular output sets on [0, 100].
//!
//! Must not: allocate.

/// Input set names in universe order (SPEC §6).
pub const INPUT_SETS: [&str; 9] = ["VNL", "NL", "NM", "NS", "ZE", "PS", "PM", "PL", "VPL"];
/// Output set names in universe order (SPEC §6).
pub const OUTPUT_SETS: [&str; 6] = ["QT", "VS", "S", "M", "F", "VF"];
/// Input set spacing and half-width [universe units = deg or deg/s at scale 1].
pub const INPUT_STEP: f64 = 22.5;
/// Output set spacing and half-width [DC].
pub const OUTPUT_STEP: f64 = 20.0;

/// Memberships of x in the nine input sets: (index i, [μ_i, μ_{i+1}]); all other sets are 0.
/// Beyond ±90 the shoulders hold at 1.
#[inline]
pub fn input_memberships(x: f64) -> (usize, [f64; 2]) {
    let s = (x.clamp(-90.0, 90.0) + 90.0) / INPUT_STEP;
    let i = (s.floor() as usize).min(7);
    let f = s - i as f64;
    (i, [1.0 - f, f])
}
