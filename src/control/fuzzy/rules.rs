//! Fuzzy rule tables (thesis Tables 4.3/4.4): the 9×9 grid of output sets, read from the
//! CSV copies in `assets/data/`, from a CSV a scenario names, or inline in a scenario.
//!
//! Must not: evaluate rules (that is `inference.rs`).

use super::membership::{INPUT_SETS, OUTPUT_SETS};
use crate::error::FileError;
use crate::files::LabelledGrid;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The thesis's pitch rule table (Table 4.3), as copied to `assets/data/`.
pub const PITCH_RULES_CSV: &str =
    include_str!("../../../assets/data/table_4_3_fuzzy_rules_pitch.csv");
/// Where [`PITCH_RULES_CSV`] comes from (named in errors).
pub const PITCH_RULES_FILE: &str = "assets/data/table_4_3_fuzzy_rules_pitch.csv";
/// The thesis's yaw rule table (Table 4.4), as copied to `assets/data/`.
pub const YAW_RULES_CSV: &str = include_str!("../../../assets/data/table_4_4_fuzzy_rules_yaw.csv");
/// Where [`YAW_RULES_CSV`] comes from (named in errors).
pub const YAW_RULES_FILE: &str = "assets/data/table_4_4_fuzzy_rules_yaw.csv";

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
    /// Read a rule-table CSV (layout of `assets/data/table_4_3_fuzzy_rules_pitch.csv`).
    pub fn read(path: &Path) -> Result<Self, FileError> {
        Self::from_grid(&LabelledGrid::read(path)?, path)
    }

    /// Parse the CSV layout of `assets/data/table_4_3_fuzzy_rules_pitch.csv`: a header
    /// `e\edot,VNL,…,VPL`, then nine rows `VNL,F,M,…`; `path` names the file in errors.
    pub fn from_csv(text: &str, path: &Path) -> Result<Self, FileError> {
        Self::from_grid(&LabelledGrid::parse(text, path)?, path)
    }

    /// The rule table in a parsed grid: columns and row labels must be the nine input sets.
    fn from_grid(g: &LabelledGrid, path: &Path) -> Result<Self, FileError> {
        if g.columns != INPUT_SETS {
            return Err(FileError::at(
                path,
                1,
                Some("header"),
                format!(
                    "expected `e\\edot,{}`, got `{}`",
                    INPUT_SETS.join(","),
                    g.columns.join(",")
                ),
            ));
        }
        let mut rules = [[0u8; 9]; 9];
        let mut seen = [false; 9];
        for (line, label, cells) in &g.rows {
            let i = INPUT_SETS.iter().position(|s| s == label).ok_or_else(|| {
                FileError::at(path, *line, Some("row"), format!("unknown e set `{label}`"))
            })?;
            for (j, c) in cells.iter().enumerate() {
                rules[i][j] = output_index(c).ok_or_else(|| {
                    FileError::at(
                        path,
                        *line,
                        Some(INPUT_SETS[j]),
                        format!("unknown output set `{c}`"),
                    )
                })?;
            }
            seen[i] = true;
        }
        if let Some(i) = seen.iter().position(|s| !s) {
            return Err(FileError::at(
                path,
                0,
                Some("row"),
                format!("row {} missing", INPUT_SETS[i]),
            ));
        }
        Ok(Self { rules })
    }

    /// Table 4.3 (pitch), parsed from the `assets/data` copy compiled into the program.
    pub fn thesis_pitch() -> Self {
        // Parsed once per process: every scenario's default controller section holds one, and
        // a Monte-Carlo batch builds thousands of scenarios. The embedded CSV is parsed by a
        // unit test, so this cannot fail at run time.
        static TABLE: std::sync::OnceLock<RuleTable> = std::sync::OnceLock::new();
        *TABLE.get_or_init(|| {
            Self::from_csv(PITCH_RULES_CSV, Path::new(PITCH_RULES_FILE))
                .expect("assets/data/table_4_3 parses (unit-tested)")
        })
    }

    /// Table 4.4 (yaw), parsed from the `assets/data` copy compiled into the program.
    pub fn thesis_yaw() -> Self {
        static TABLE: std::sync::OnceLock<RuleTable> = std::sync::OnceLock::new();
        *TABLE.get_or_init(|| {
            Self::from_csv(YAW_RULES_CSV, Path::new(YAW_RULES_FILE))
                .expect("assets/data/table_4_4 parses (unit-tested)")
        })
    }

    /// Output set name of a cell.
    pub fn cell(&self, e_set: usize, edot_set: usize) -> &'static str {
        let k = self.rules[e_set.min(8)][edot_set.min(8)];
        OUTPUT_SETS[usize::from(k).min(5)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn csv_errors_name_line_and_column() {
        let bad = PITCH_RULES_CSV.replace("NL,M,S,VS", "NL,M,X,VS");
        let e = RuleTable::from_csv(&bad, Path::new("rules.csv")).expect_err("X is no set");
        assert_eq!(e.line, Some(3));
        assert_eq!(e.field.as_deref(), Some("NL"));
        assert_eq!(
            e.to_string(),
            "rules.csv:3: field `NL`: unknown output set `X`"
        );
    }
    #[test]
    fn rule_table_round_trips_through_strings() {
        let p = RuleTable::thesis_pitch();
        let v: Vec<String> = p.into();
        assert_eq!(v[0], "F M S QT M VS S S QT");
        assert_eq!(RuleTable::try_from(v), Ok(p));
    }
}
