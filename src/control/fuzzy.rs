//! Mamdani fuzzy control (thesis §4.3; SPEC §6 exactly): two FLCs per axis.
//!
//! - Inputs e = r − y [deg] and ė = ṙ − ẏ [deg/s] (times the input scaling gains, default 1),
//!   nine triangular sets VNL … VPL centred at −90, −67.5, …, 90 with half-width 22.5
//!   (neighbours cross at 0.5); VNL and VPL are shoulders that stay at 1 beyond ±90.
//! - Output universe [0, 100] with six triangular sets QT, VS, S, M, F, VF centred at 0, 20,
//!   …, 100, half-width 20.
//! - AND = min, implication = min, aggregation = max, and the exact continuous centroid of the
//!   aggregated set (computed piecewise-linearly, no sampling; see [`centroid`]).
//! - Rule tables: Table 4.3 (pitch) and 4.4 (yaw), loaded from the CSV copies in
//!   `assets/data/` (or a CSV named in the scenario). The down (left) motor reads the table
//!   with (e, ė), the up (right) motor with (−e, −ė).
//! - Duty = Γ(θ) + k_out · DC / 100 (k_out default 24 duty points); yaw starts from the
//!   motors' dead-zone edges. With the centroid, ZE/ZE (QT) gives DC = 20/3 on both motors of
//!   an axis, whose thrusts then cancel (kept, as SPEC §6 says).
//!
//! Must not: see the true state; allocate in `update`.

use super::allocator;
use super::cfsf::degree_signals;
use super::gravity_comp::{GravityComp, GravityCompSource};
use super::{ControlError, Controller, ControllerKind, ControllerSection};
use crate::estimation::Estimate;
use crate::model::Model;
use crate::propulsion::{MotorDuties, PerMotor};
use crate::trajectory::Reference;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Input set names in universe order (SPEC §6).
pub const INPUT_SETS: [&str; 9] = ["VNL", "NL", "NM", "NS", "ZE", "PS", "PM", "PL", "VPL"];
/// Output set names in universe order (SPEC §6).
pub const OUTPUT_SETS: [&str; 6] = ["QT", "VS", "S", "M", "F", "VF"];
/// Input set spacing and half-width [universe units = deg or deg/s at scale 1].
pub const INPUT_STEP: f64 = 22.5;
/// Output set spacing and half-width [DC].
pub const OUTPUT_STEP: f64 = 20.0;

/// The thesis's pitch rule table (Table 4.3), as copied to `assets/data/`.
pub const PITCH_RULES_CSV: &str = include_str!("../../assets/data/table_4_3_fuzzy_rules_pitch.csv");
/// The thesis's yaw rule table (Table 4.4), as copied to `assets/data/`.
pub const YAW_RULES_CSV: &str = include_str!("../../assets/data/table_4_4_fuzzy_rules_yaw.csv");

/// Why a rule table could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RuleTableError {
    /// A cell, row or header is wrong.
    #[error("line {line}, column `{field}`: {reason}")]
    Invalid {
        /// 1-based line.
        line: usize,
        /// Column (header name) or `row`.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

/// A 9×9 rule table: `rules[i][j]` is the output set index (0 = QT … 5 = VF) for e in input
/// set i and ė in input set j. (De)serialises as nine strings of nine set names, one per e
/// row, e.g. `"F M S QT M VS S S QT"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "Vec<String>", into = "Vec<String>")]
pub struct RuleTable {
    /// Output set index per (e set, ė set).
    pub rules: [[u8; 9]; 9],
}

fn output_index(name: &str) -> Option<u8> {
    // Accept the Cyrillic "М" the thesis's typesetting put in Table 4.3/4.4.
    let n = name.trim().replace('М', "M");
    OUTPUT_SETS
        .iter()
        .position(|s| s.eq_ignore_ascii_case(&n))
        .and_then(|i| u8::try_from(i).ok())
}

impl TryFrom<Vec<String>> for RuleTable {
    type Error = String;
    fn try_from(rows: Vec<String>) -> Result<Self, String> {
        if rows.len() != 9 {
            return Err(format!("needs 9 rows (one per e set), got {}", rows.len()));
        }
        let mut rules = [[0u8; 9]; 9];
        for (i, row) in rows.iter().enumerate() {
            let cells: Vec<&str> = row.split_whitespace().collect();
            if cells.len() != 9 {
                return Err(format!(
                    "row {} ({}) needs 9 set names, got {}",
                    i,
                    INPUT_SETS[i],
                    cells.len()
                ));
            }
            for (j, c) in cells.iter().enumerate() {
                rules[i][j] = output_index(c).ok_or_else(|| {
                    format!(
                        "row {} ({}), column {}: unknown output set `{c}`",
                        i, INPUT_SETS[i], INPUT_SETS[j]
                    )
                })?;
            }
        }
        Ok(Self { rules })
    }
}

impl From<RuleTable> for Vec<String> {
    fn from(t: RuleTable) -> Self {
        t.rules
            .iter()
            .map(|r| {
                r.iter()
                    .map(|k| OUTPUT_SETS[usize::from(*k).min(5)])
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .collect()
    }
}

impl RuleTable {
    /// Parse the CSV layout of `assets/data/table_4_3_fuzzy_rules_pitch.csv`: a header
    /// `e\edot,VNL,…,VPL`, then nine rows `VNL,F,M,…`.
    pub fn from_csv(text: &str) -> Result<Self, RuleTableError> {
        let bad = |line: usize, field: &str, reason: String| RuleTableError::Invalid {
            line,
            field: field.into(),
            reason,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (hl, header) = lines
            .next()
            .ok_or_else(|| bad(1, "header", "empty file".into()))?;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols.len() != 10 || cols[1..] != INPUT_SETS {
            return Err(bad(
                hl + 1,
                "header",
                format!(
                    "expected `e\\edot,{}`, got `{header}`",
                    INPUT_SETS.join(",")
                ),
            ));
        }
        let mut rules = [[0u8; 9]; 9];
        let mut seen = [false; 9];
        for (ln, l) in lines {
            let cells: Vec<&str> = l.split(',').map(str::trim).collect();
            let i = INPUT_SETS
                .iter()
                .position(|s| cells.first() == Some(s))
                .ok_or_else(|| bad(ln + 1, "row", format!("unknown e set in `{l}`")))?;
            if cells.len() != 10 {
                return Err(bad(
                    ln + 1,
                    INPUT_SETS[i],
                    format!("needs 9 cells, got {}", cells.len().saturating_sub(1)),
                ));
            }
            for j in 0..9 {
                rules[i][j] = output_index(cells[j + 1]).ok_or_else(|| {
                    bad(
                        ln + 1,
                        INPUT_SETS[j],
                        format!("unknown output set `{}`", cells[j + 1]),
                    )
                })?;
            }
            seen[i] = true;
        }
        if let Some(i) = seen.iter().position(|s| !s) {
            return Err(bad(0, "row", format!("row {} missing", INPUT_SETS[i])));
        }
        Ok(Self { rules })
    }

    /// Table 4.3 (pitch), parsed from the `assets/data` copy compiled into the program.
    pub fn thesis_pitch() -> Self {
        // The embedded CSV is parsed by a unit test, so this cannot fail at run time.
        Self::from_csv(PITCH_RULES_CSV).expect("assets/data/table_4_3 parses (unit-tested)")
    }

    /// Table 4.4 (yaw), parsed from the `assets/data` copy compiled into the program.
    pub fn thesis_yaw() -> Self {
        Self::from_csv(YAW_RULES_CSV).expect("assets/data/table_4_4 parses (unit-tested)")
    }

    /// Output set name of a cell.
    pub fn cell(&self, e_set: usize, edot_set: usize) -> &'static str {
        let k = self.rules[e_set.min(8)][edot_set.min(8)];
        OUTPUT_SETS[usize::from(k).min(5)]
    }
}

/// Memberships of x in the nine input sets: (index i, [μ_i, μ_{i+1}]); all other sets are 0.
/// Beyond ±90 the shoulders hold at 1.
#[inline]
pub fn input_memberships(x: f64) -> (usize, [f64; 2]) {
    let s = (x.clamp(-90.0, 90.0) + 90.0) / INPUT_STEP;
    let i = (s.floor() as usize).min(7);
    let f = s - i as f64;
    (i, [1.0 - f, f])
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

/// Both FLCs of an axis: (positive motor DC, negative motor DC) — down/left read (e, ė),
/// up/right read (−e, −ė) (SPEC §6).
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
    /// Positive (down / left) motor DC [0, 100].
    pub positive_motor_dc: f64,
    /// Negative (up / right) motor DC [0, 100].
    pub negative_motor_dc: f64,
}

/// The control surfaces of both motors on an n×n grid over [−90, 90]² (e outer, ė inner),
/// DC before the output gain (thesis Fig. 4.11/4.12). n < 2 is treated as 2.
pub fn surface(table: &RuleTable, n: usize) -> Vec<SurfacePoint> {
    let n = n.max(2);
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

/// Scaling of one axis's FLCs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuzzyAxisConfig {
    /// Input scaling of e [universe units per deg] (default 1).
    pub e_scale_per_deg: f64,
    /// Input scaling of ė [universe units per deg/s] (SPEC default 1). A negative value
    /// feeds ẏ − ṙ instead of ṙ − ẏ: the reading of Table 4.3 the thesis's own narrative
    /// implies (NL/PL = "crossed the reference and moving away", docs/control.md).
    pub edot_scale_per_dps: f64,
    /// Output gain k_out [duty points at DC = 100] (default 24).
    pub k_out_pct: f64,
    /// λ [1/s]: the rate input becomes ė + λ e, the rate error against the velocity demand
    /// λ e (as CFSF's K_P, eq. 4.1). 0 is SPEC §6 exactly; with Tables 4.3/4.4 and λ = 0 the
    /// FLC pair has no position action at rest (the ZE column is symmetric), so the default
    /// is > 0 (docs/control.md).
    pub rate_demand_per_s: f64,
}

impl FuzzyAxisConfig {
    fn validate(&self) -> Result<(), (String, String)> {
        for (n, v) in [
            ("e_scale_per_deg", self.e_scale_per_deg),
            ("edot_scale_per_dps", self.edot_scale_per_dps),
            ("k_out_pct", self.k_out_pct),
            ("rate_demand_per_s", self.rate_demand_per_s),
        ] {
            // A negative rate scale flips the rate convention (docs/control.md).
            if !v.is_finite() || (v < 0.0 && n != "edot_scale_per_dps") {
                return Err((n.into(), format!("must be a finite number ≥ 0, got {v}")));
            }
        }
        Ok(())
    }
}

/// Fuzzy settings: rule tables (inline or from a CSV), scaling per axis, Γ source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzyConfig {
    /// Pitch scaling.
    pub pitch: FuzzyAxisConfig,
    /// Yaw scaling.
    pub yaw: FuzzyAxisConfig,
    /// Pitch rule table (default Table 4.3); replaced by `pitch_rules_csv` when given.
    pub pitch_rules: RuleTable,
    /// Yaw rule table (default Table 4.4); replaced by `yaw_rules_csv` when given.
    pub yaw_rules: RuleTable,
    /// Optional pitch rule CSV (relative to the scenario file).
    pub pitch_rules_csv: Option<PathBuf>,
    /// Optional yaw rule CSV (relative to the scenario file).
    pub yaw_rules_csv: Option<PathBuf>,
    /// Γ(θ) source.
    pub gravity: GravityCompSource,
    /// Evaluate Γ at the reference θ_r instead of the estimate θ (a position feed-forward:
    /// the beam's own gravity/cable stiffness then pulls it to θ_r; docs/control.md).
    pub gravity_at_reference: bool,
}

impl Default for FuzzyConfig {
    fn default() -> Self {
        // Tuned on the default model (docs/control.md).
        Self {
            pitch: FuzzyAxisConfig {
                e_scale_per_deg: 8.0,
                edot_scale_per_dps: -9.5,
                k_out_pct: 30.0,
                rate_demand_per_s: 5.0,
            },
            yaw: FuzzyAxisConfig {
                e_scale_per_deg: 1.4,
                edot_scale_per_dps: 5.8,
                k_out_pct: 14.7,
                rate_demand_per_s: 4.3,
            },
            pitch_rules: RuleTable::thesis_pitch(),
            yaw_rules: RuleTable::thesis_yaw(),
            pitch_rules_csv: None,
            yaw_rules_csv: None,
            gravity: GravityCompSource::Model,
            gravity_at_reference: false,
        }
    }
}

impl FuzzyConfig {
    /// Validate the scaling (returns dotted field, reason).
    pub fn validate(&self) -> Result<(), (String, String)> {
        self.pitch
            .validate()
            .map_err(|(f, r)| (format!("pitch.{f}"), r))?;
        self.yaw
            .validate()
            .map_err(|(f, r)| (format!("yaw.{f}"), r))
    }

    /// Load the rule CSVs named in the scenario (relative to `base`). Errors: (line, field,
    /// reason).
    pub fn load_files(&mut self, base: &Path) -> Result<(), (usize, String, String)> {
        for (name, csv, table) in [
            (
                "pitch_rules_csv",
                &self.pitch_rules_csv,
                &mut self.pitch_rules,
            ),
            ("yaw_rules_csv", &self.yaw_rules_csv, &mut self.yaw_rules),
        ] {
            let Some(rel) = csv else { continue };
            let path = base.join(rel);
            let text = std::fs::read_to_string(&path).map_err(|e| {
                (
                    0,
                    name.to_string(),
                    format!("cannot read {}: {e}", path.display()),
                )
            })?;
            *table = RuleTable::from_csv(&text).map_err(|e| match e {
                RuleTableError::Invalid {
                    line,
                    field,
                    reason,
                } => (line, field, format!("{}: {reason}", path.display())),
            })?;
        }
        Ok(())
    }
}

/// The fuzzy controller.
#[derive(Debug, Clone)]
pub struct FuzzyController {
    cfg: FuzzyConfig,
    gravity: GravityComp,
    idle: MotorDuties,
    ceiling_pct: f64,
}

impl FuzzyController {
    /// New controller for a model.
    pub fn new(cfg: FuzzyConfig, model: &Model, ceiling_pct: f64) -> Self {
        let gravity = GravityComp::new(cfg.gravity, model);
        let idle = gravity.allocator().idle_pct();
        Self {
            cfg,
            gravity,
            idle,
            ceiling_pct,
        }
    }
}

impl Controller for FuzzyController {
    fn kind(&self) -> super::ControllerKind {
        super::ControllerKind::Fuzzy
    }

    fn update(&mut self, _t_s: f64, r: &Reference, e: &Estimate, _dt_s: f64) -> MotorDuties {
        let Some(s) = degree_signals(r, e) else {
            return MotorDuties::zero();
        };
        let (cp, cy) = (&self.cfg.pitch, &self.cfg.yaw);
        // ė = ṙ − ẏ = −v, plus the optional velocity demand λ e.
        let (down, up) = infer_pair(
            &self.cfg.pitch_rules,
            s.pitch.e_deg * cp.e_scale_per_deg,
            (cp.rate_demand_per_s * s.pitch.e_deg - s.pitch.v_dps) * cp.edot_scale_per_dps,
        );
        let (left, right) = infer_pair(
            &self.cfg.yaw_rules,
            s.yaw.e_deg * cy.e_scale_per_deg,
            (cy.rate_demand_per_s * s.yaw.e_deg - s.yaw.v_dps) * cy.edot_scale_per_dps,
        );
        let g = self.gravity.pitch_duties(if self.cfg.gravity_at_reference {
            r.theta_rad
        } else {
            e.state.theta_rad
        });
        let d = PerMotor {
            down: g.down_pct + cp.k_out_pct * down / 100.0,
            up: g.up_pct + cp.k_out_pct * up / 100.0,
            left: self.idle.left + cy.k_out_pct * left / 100.0,
            right: self.idle.right + cy.k_out_pct * right / 100.0,
        };
        allocator::finish(d, self.ceiling_pct)
    }

    fn reset(&mut self) {}

    fn set_config(&mut self, cfg: &ControllerSection) -> Result<(), ControlError> {
        if cfg.kind != ControllerKind::Fuzzy {
            return Err(ControlError::InvalidSetting {
                field: "kind".into(),
                reason: "not a fuzzy configuration".into(),
            });
        }
        cfg.validate()
            .map_err(|(field, reason)| ControlError::InvalidSetting { field, reason })?;
        if cfg.fuzzy.gravity != self.gravity.source() {
            self.gravity = GravityComp::new(cfg.fuzzy.gravity, self.gravity.model());
        }
        self.cfg = cfg.fuzzy.clone();
        self.ceiling_pct = cfg.duty_ceiling_pct;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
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
    fn embedded_rule_tables_parse_and_match_the_thesis_corners() {
        let p = RuleTable::thesis_pitch();
        assert_eq!(p.cell(0, 0), "F");
        assert_eq!(p.cell(8, 8), "M");
        assert_eq!(p.cell(4, 4), "QT");
        let y = RuleTable::thesis_yaw();
        assert_eq!(y.cell(0, 8), "VF");
        assert_eq!(y.cell(8, 0), "QT");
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
    fn csv_errors_name_line_and_column() {
        let bad = PITCH_RULES_CSV.replace("NL,M,S,VS", "NL,M,X,VS");
        match RuleTable::from_csv(&bad) {
            Err(RuleTableError::Invalid { line, field, .. }) => {
                assert_eq!(line, 3);
                assert_eq!(field, "NL");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn rule_table_round_trips_through_strings() {
        let p = RuleTable::thesis_pitch();
        let v: Vec<String> = p.into();
        assert_eq!(v[0], "F M S QT M VS S S QT");
        assert_eq!(RuleTable::try_from(v), Ok(p));
    }
}
