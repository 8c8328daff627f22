//! CSV files: numeric tables with named columns ([`Table`]: the thesis's measurement tables,
//! trajectory and duty schedules), tables of text cells ([`TextTable`]: the thesis's result
//! tables) and labelled grids of names ([`LabelledGrid`]: the fuzzy rule tables). Errors name the file, the line and the column.
//!
//! Must not: know what a column means.

use crate::error::FileError;
use std::path::Path;

/// A CSV table with named numeric columns; every value checked finite.
#[derive(Debug, Clone)]
pub struct Table {
    /// Column names.
    pub columns: Vec<String>,
    /// Rows of values, in column order.
    pub rows: Vec<Vec<f64>>,
    /// File line of each row (header = line 1).
    pub lines: Vec<usize>,
}

impl Table {
    /// Read a numeric CSV, requiring the named columns; errors name file, line and column.
    pub fn read(path: &Path, required: &[&str]) -> Result<Self, FileError> {
        let text = super::read_text(path)?;
        Self::parse(&text, path, required)
    }

    /// Parse CSV text (see [`Table::read`]); `path` names the file in errors.
    pub fn parse(text: &str, path: &Path, required: &[&str]) -> Result<Self, FileError> {
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let headers = rdr
            .headers()
            .map_err(|e| FileError::at(path, 1, Some("header"), e.to_string()))?
            .clone();
        let columns: Vec<String> = headers
            .iter()
            .map(std::string::ToString::to_string)
            .collect();
        for r in required {
            if !columns.iter().any(|c| c == r) {
                return Err(FileError::at(
                    path,
                    1,
                    Some(r),
                    format!("missing column (header has: {})", columns.join(",")),
                ));
            }
        }
        let mut rows = Vec::new();
        let mut lines = Vec::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| {
                let line = e.position().map(|p| p.line() as usize).unwrap_or(0);
                FileError::at(path, line, None, e.to_string())
            })?;
            let line = rec.position().map(|p| p.line() as usize).unwrap_or(0);
            let mut row = Vec::with_capacity(columns.len());
            for (i, f) in rec.iter().enumerate() {
                let name = columns
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| format!("column {}", i + 1));
                let v: f64 = f.parse().map_err(|_| {
                    FileError::at(path, line, Some(&name), format!("`{f}` is not a number"))
                })?;
                if !v.is_finite() {
                    return Err(FileError::at(
                        path,
                        line,
                        Some(&name),
                        format!("non-finite value `{f}`"),
                    ));
                }
                row.push(v);
            }
            rows.push(row);
            lines.push(line);
        }
        if rows.is_empty() {
            return Err(FileError::whole(path, "table has no data rows"));
        }
        Ok(Self {
            columns,
            rows,
            lines,
        })
    }

    /// Index of a column (checked present by `read`).
    pub fn col(&self, name: &str) -> usize {
        self.columns.iter().position(|c| c == name).unwrap_or(0)
    }
}

/// A CSV file of text cells with a header (the thesis's result tables).
#[derive(Debug, Clone, PartialEq)]
pub struct TextTable {
    /// Column names.
    pub columns: Vec<String>,
    /// Rows: (file line, cells).
    pub rows: Vec<(usize, Vec<String>)>,
}

impl TextTable {
    /// Read a CSV of text cells; errors name the file and line.
    pub fn read(path: &Path) -> Result<Self, FileError> {
        let text = super::read_text(path)?;
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let columns = rdr
            .headers()
            .map_err(|e| FileError::at(path, 1, Some("header"), e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        let mut rows = Vec::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| {
                let line = e.position().map(|p| p.line() as usize).unwrap_or(0);
                FileError::at(path, line, None, e.to_string())
            })?;
            let line = rec.position().map(|p| p.line() as usize).unwrap_or(0);
            rows.push((line, rec.iter().map(str::to_string).collect()));
        }
        Ok(Self { columns, rows })
    }
}

/// A CSV grid of names: a header `corner,c1,…,cn`, then rows `label,v1,…,vn` (blank lines
/// skipped). Cells are trimmed strings; the caller gives them meaning.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledGrid {
    /// Column labels (the header without its first cell).
    pub columns: Vec<String>,
    /// Rows: (file line, row label, cells).
    pub rows: Vec<(usize, String, Vec<String>)>,
}

impl LabelledGrid {
    /// Read a grid file.
    pub fn read(path: &Path) -> Result<Self, FileError> {
        let text = super::read_text(path)?;
        Self::parse(&text, path)
    }

    /// Parse grid text; `path` names the file in errors. Every row must have as many cells
    /// as the header has labels.
    pub fn parse(text: &str, path: &Path) -> Result<Self, FileError> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            return Err(FileError::at(path, 1, Some("header"), "empty file"));
        };
        let columns: Vec<String> = header
            .split(',')
            .skip(1)
            .map(|s| s.trim().to_string())
            .collect();
        let mut rows = Vec::new();
        for (ln, l) in lines {
            let mut cells = l.split(',').map(|s| s.trim().to_string());
            let label = cells.next().unwrap_or_default();
            let cells: Vec<String> = cells.collect();
            if cells.len() != columns.len() {
                return Err(FileError::at(
                    path,
                    ln + 1,
                    Some(&label),
                    format!("needs {} cells, got {}", columns.len(), cells.len()),
                ));
            }
            rows.push((ln + 1, label, cells));
        }
        Ok(Self { columns, rows })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_errors_name_line_and_column() {
        let e = Table::parse("a,b\n1,2\n3,x\n", Path::new("t.csv"), &["a", "b"])
            .expect_err("x is no number");
        assert_eq!(e.to_string(), "t.csv:3: field `b`: `x` is not a number");
        let e = Table::parse("a\n1\n", Path::new("t.csv"), &["a", "b"]).expect_err("no b");
        assert_eq!(e.line, Some(1));
        assert_eq!(e.field.as_deref(), Some("b"));
    }

    #[test]
    fn grid_rows_keep_their_lines_and_labels() {
        let g = LabelledGrid::parse("x,A,B\n\nP,1,2\nQ,3,4\n", Path::new("g.csv")).expect("ok");
        assert_eq!(g.columns, vec!["A", "B"]);
        assert_eq!(g.rows[1], (4, "Q".into(), vec!["3".into(), "4".into()]));
        let e = LabelledGrid::parse("x,A,B\nP,1\n", Path::new("g.csv")).expect_err("short");
        assert_eq!(e.to_string(), "g.csv:2: field `P`: needs 2 cells, got 1");
    }
}
