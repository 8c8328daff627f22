//! Reading user files, in one place: text with its OS error said once, TOML with the line and
//! field of every problem, numeric CSV tables, labelled CSV grids (rule tables). Every error is
//! a [`FileError`] naming the file, the line and the field. (The telemetry CSV has its own
//! reader in `sim::telemetry`.)
//!
//! This sits below the model in the core tiers so that the model, the scenario, the
//! controllers and the estimators can all read their files without importing each other.
//!
//! Must not: know any section's fields or any table's meaning (the callers check those).

mod csv_table;
mod toml_file;

pub use csv_table::{LabelledGrid, Table, TextTable};
pub use toml_file::{line_of_key, parse_toml};

use crate::error::FileError;
use std::path::Path;

/// The whole file as text.
pub fn read_text(path: &Path) -> Result<String, FileError> {
    std::fs::read_to_string(path).map_err(|e| FileError::io(path, &e))
}
