//! Mamdani inference (SPEC §6): min for AND and implication, max aggregation, the exact
//! centroid; both FLCs of an axis, and whole control surfaces.
//!
//! Must not: allocate in `infer` or `infer_pair` (the controller calls them every tick).

use super::membership::{input_memberships, OUTPUT_STEP};
use super::rules::RuleTable;
use crate::error::SettingError;

/// Largest surface grid [points per input]: 1001 × 1001 points (about 32 MB, a 60 MB CSV)
/// already resolve 0.18° against sets 22.5° apart; more only exhausts memory.
pub const MAX_SURFACE_GRID: usize = 1001;

/// Check a surface grid size: 2 ..= [`MAX_SURFACE_GRID`] points per input.
pub fn check_surface_grid(n: usize) -> Result<(), SettingError> {
    if (2..=MAX_SURFACE_GRID).contains(&n) {
        Ok(())
    } else {
        Err(SettingError::new(
            "grid",
            format!("must be 2 ..= {MAX_SURFACE_GRID} points per input, got {n}"),
        ))
    }
}

/// Exact centroid of the aggregated output set max_k min(α_k, μ_k(y)) on [0, 100] (SPEC §6).
///
/// On each segment [20i, 20i + 20] only sets i and i+1 are nonzero; with t the position in
/// the segment, μ(t) = max(min(α_i, 1 − t), min(α_{i+1}, t)) is linear between the points
/// {0, 1, 1 − α_i, α_{i+1}, ½, 1 − α_{i+1}, α_i} (every kink and every possible crossing), so
/// ∫μ and ∫yμ are exact sums over those pieces. Returns 0 when nothing fires.
pub fn centroid(alpha: &[f64; 6]) -> f64 {
    let (mut area, mut moment) = (0.0, 0.0);
    for i in 0..5 {
        let (a0, a1) = (alpha[i], alpha[i + 1]);
        if a0 <= 0.0 && a1 <= 0.0 {
            continue;
        }
        let mut pts = [0.0, 1.0, 1.0 - a0, a1, 0.5, 1.0 - a1, a0];
        // Insertion sort: seven numbers.
        for k in 1..pts.len() {
            let mut j = k;
            while j > 0 && pts[j - 1] > pts[j] {
                pts.swap(j - 1, j);
                j -= 1;
            }
        }
        let mu = |t: f64| a0.min(1.0 - t).max(a1.min(t));
        let y0 = OUTPUT_STEP * i as f64;
        let mut prev_t = pts[0];
        let mut prev_mu = mu(prev_t);
        for &t in &pts[1..] {
            if t > prev_t {
                let m = mu(t);
                let (ya, yb) = (y0 + OUTPUT_STEP * prev_t, y0 + OUTPUT_STEP * t);
                let h = yb - ya;
                area += h * (prev_mu + m) * 0.5;
                moment += h / 6.0 * (prev_mu * (2.0 * ya + yb) + m * (ya + 2.0 * yb));
                prev_t = t;
                prev_mu = m;
            }
        }
    }
    if area > 0.0 {
        moment / area
    } else {
        0.0
    }
}

/// Firing strengths α_k of the six output sets for (e, ė) in universe units (min/max).
#[inline]
pub fn firing(table: &RuleTable, e: f64, edot: f64) -> [f64; 6] {
    let (ie, me) = input_memberships(e);
    let (id, md) = input_memberships(edot);
    let mut alpha = [0.0f64; 6];
    for (a, mu_e) in me.iter().enumerate() {
        for (b, mu_d) in md.iter().enumerate() {
            let w = mu_e.min(*mu_d); // AND = min
            if w > 0.0 {
                let k = usize::from(table.rules[ie + a][id + b]).min(5);
                alpha[k] = alpha[k].max(w); // aggregation = max
            }
        }
    }
    alpha
}

/// One FLC: DC [0, 100] for (e, ė) in universe units. Non-finite input ⇒ 0.
#[inline]
pub fn infer(table: &RuleTable, e: f64, edot: f64) -> f64 {
    if !(e.is_finite() && edot.is_finite()) {
        return 0.0;
    }
    centroid(&firing(table, e, edot))
}

/// Both FLCs of an axis: (positive motor DC, negative motor DC) — down/right read (e, ė),
/// up/left read (−e, −ė) (SPEC §6, §11).
#[inline]
pub fn infer_pair(table: &RuleTable, e: f64, edot: f64) -> (f64, f64) {
    (infer(table, e, edot), infer(table, -e, -edot))
}

/// One row of a control surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// e [deg].
    pub e_deg: f64,
    /// ė [deg/s].
    pub edot_deg_s: f64,
    /// Positive (down / right) motor DC [0, 100].
    pub positive_motor_dc: f64,
    /// Negative (up / left) motor DC [0, 100].
    pub negative_motor_dc: f64,
}

/// The control surfaces of both motors on an n×n grid over [−90, 90]² (e outer, ė inner),
/// DC before the output gain (thesis Fig. 4.11/4.12). n is clamped to
/// 2 ..= [`MAX_SURFACE_GRID`] (callers taking n from a user check it with
/// [`check_surface_grid`] first).
pub fn surface(table: &RuleTable, n: usize) -> Vec<SurfacePoint> {
    let n = n.clamp(2, MAX_SURFACE_GRID);
    let step = 180.0 / (n - 1) as f64;
    let mut out = Vec::with_capacity(n * n);
    for i in 0..n {
        let e = -90.0 + step * i as f64;
        for j in 0..n {
            let d = -90.0 + step * j as f64;
            let (p, q) = infer_pair(table, e, d);
            out.push(SurfacePoint {
                e_deg: e,
                edot_deg_s: d,
                positive_motor_dc: p,
                negative_motor_dc: q,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::membership::input_memberships;
    use super::*;

    /// Centroid by brute-force midpoint integration of the aggregated set.
    fn numeric_centroid(alpha: &[f64; 6], n: usize) -> f64 {
        let (mut a, mut m) = (0.0, 0.0);
        let h = 100.0 / n as f64;
        for k in 0..n {
            let y = (k as f64 + 0.5) * h;
            let mut mu: f64 = 0.0;
            for (s, al) in alpha.iter().enumerate() {
                let tri = (1.0 - (y - 20.0 * s as f64).abs() / 20.0).max(0.0);
                mu = mu.max(tri.min(*al));
            }
            a += mu * h;
            m += mu * y * h;
        }
        m / a
    }

    #[test]
    fn nl_pl_gives_up_motor_fast_and_down_motor_slow() {
        // SPEC §6 check: e = NL (−67.5°), ė = PL (+67.5°/s): up = F (80), down = S (40).
        let (down, up) = infer_pair(&RuleTable::thesis_pitch(), -67.5, 67.5);
        assert!((down - 40.0).abs() < 1e-9, "down {down}");
        assert!((up - 80.0).abs() < 1e-9, "up {up}");
    }
    #[test]
    fn ze_ze_gives_twenty_thirds() {
        let dc = infer(&RuleTable::thesis_pitch(), 0.0, 0.0);
        assert!((dc - 20.0 / 3.0).abs() < 1e-12, "{dc}");
    }
    #[test]
    fn exact_centroid_matches_fine_numerical_integration() {
        let p = RuleTable::thesis_pitch();
        let y = RuleTable::thesis_yaw();
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200 {
            let (e, d) = (rnd() * 200.0 - 100.0, rnd() * 200.0 - 100.0);
            for t in [&p, &y] {
                let a = firing(t, e, d);
                let exact = centroid(&a);
                let num = numeric_centroid(&a, 200_000);
                assert!((exact - num).abs() < 1e-3, "({e}, {d}): {exact} vs {num}");
            }
        }
        // Overlapping clipped sets of different heights.
        let a = [0.0, 0.3, 0.8, 0.0, 0.55, 0.2];
        assert!((centroid(&a) - numeric_centroid(&a, 400_000)).abs() < 1e-4);
    }
    #[test]
    fn shoulders_hold_beyond_ninety() {
        let p = RuleTable::thesis_pitch();
        for (e, d) in [
            (90.0f64, 10.0f64),
            (-90.0, -33.0),
            (90.0, 90.0),
            (-90.0, 90.0),
        ] {
            let far = (e * 3.0, if d.abs() >= 90.0 { d * 5.0 } else { d });
            assert_eq!(infer(&p, e, d), infer(&p, far.0, far.1));
        }
        assert_eq!(input_memberships(500.0), (7, [0.0, 1.0]));
        assert_eq!(input_memberships(-500.0), (0, [1.0, 0.0]));
        // VPL/VPL on the pitch table is M: exactly 60.
        assert!((infer(&p, 200.0, 200.0) - 60.0).abs() < 1e-12);
    }
    #[test]
    fn surface_is_point_symmetric_where_the_table_is() {
        // The two motors' surfaces mirror each other exactly.
        let p = RuleTable::thesis_pitch();
        let s = surface(&p, 21);
        for pt in &s {
            let (pos, _) = infer_pair(&p, -pt.e_deg, -pt.edot_deg_s);
            assert!((pos - pt.negative_motor_dc).abs() < 1e-12);
        }
        // Inside every 2×2 block whose mirror block has the same rules, the surface is point
        // symmetric: DC(e, ė) = DC(−e, −ė).
        for t in [RuleTable::thesis_pitch(), RuleTable::thesis_yaw()] {
            let mut blocks = 0;
            for i in 0..8 {
                for j in 0..8 {
                    let same = (0..2).all(|a| {
                        (0..2).all(|b| t.rules[i + a][j + b] == t.rules[8 - i - a][8 - j - b])
                    });
                    if !same {
                        continue;
                    }
                    blocks += 1;
                    for (fa, fb) in [(0.25, 0.5), (0.7, 0.1), (0.5, 0.5)] {
                        let e = -90.0 + 22.5 * (i as f64 + fa);
                        let d = -90.0 + 22.5 * (j as f64 + fb);
                        let (x, y) = (infer(&t, e, d), infer(&t, -e, -d));
                        assert!((x - y).abs() < 1e-9, "block ({i},{j}) at ({e},{d})");
                    }
                }
            }
            assert!(blocks > 0);
        }
        // A fully point-symmetric table gives a fully symmetric surface, and one asymmetric
        // cell breaks it (the test can fail).
        let mut sym = p;
        for i in 0..9 {
            for j in 0..9 {
                sym.rules[8 - i][8 - j] = sym.rules[i][j];
            }
        }
        let asym_max = |t: &RuleTable| {
            surface(t, 31)
                .iter()
                .map(|pt| (pt.positive_motor_dc - pt.negative_motor_dc).abs())
                .fold(0.0, f64::max)
        };
        assert!(asym_max(&sym) < 1e-9);
        assert!(asym_max(&p) > 1.0);
    }

    #[test]
    fn surface_grid_is_bounded_with_a_clear_error() {
        assert!(check_surface_grid(101).is_ok());
        let e = check_surface_grid(100_000).expect_err("320 GB");
        assert_eq!(
            e.to_string(),
            "field `grid`: must be 2 ..= 1001 points per input, got 100000"
        );
        assert!(check_surface_grid(1).is_err());
        // The library itself never allocates beyond the bound.
        assert_eq!(
            surface(&RuleTable::thesis_pitch(), 5000).len(),
            MAX_SURFACE_GRID * MAX_SURFACE_GRID
        );
    }
}
