//! The two errors every user-facing input shares: [`FileError`] (a file, a line, a field,
//! why) and [`SettingError`] (a dotted field and why, given context as it rises through the
//! sections that hold it). Module errors wrap them instead of copying their fields.
//!
//! Each message says its cause once: neither type has a `source()`, so `{:#}` (which prints
//! every source after the message) never repeats what the message already holds.
//!
//! Must not: read files (that is [`crate::files`]), know any section's fields.

use std::fmt;
use std::path::{Path, PathBuf};

/// A setting (field of a scenario section, a gain, a Q/R entry) that is out of range.
///
/// The field is dotted and relative to the value that was validated; each section that holds
/// it adds its own name on the way up with [`SettingError::within`]
/// (`k_p_per_s` → `pitch_down.k_p_per_s` → `controller.cfsf.pitch_down.k_p_per_s`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SettingError {
    /// Dotted field path (`controller.cfsf.pitch_down.k_p_per_s`, `times_s[1]`).
    pub field: String,
    /// What is wrong, with the value found (`must be > 0, got -1`).
    pub reason: String,
}

impl SettingError {
    /// A setting error on `field`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The same error seen from the section `prefix` that holds the field.
    #[must_use]
    pub fn within(mut self, prefix: &str) -> Self {
        if prefix.is_empty() {
            return self;
        }
        self.field = if self.field.is_empty() {
            prefix.to_string()
        } else if self.field.starts_with('[') {
            // An index (`[2].at_s`) binds to the section name without a dot.
            format!("{prefix}{}", self.field)
        } else {
            format!("{prefix}.{}", self.field)
        };
        self
    }
}

impl fmt::Display for SettingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.reason)
    }
}

impl std::error::Error for SettingError {}

/// Something wrong with a user file: it cannot be read, it is not valid TOML/CSV, or a value
/// in it is out of range. Shown as `PATH[:LINE][: field `FIELD`]: REASON`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileError {
    /// The file.
    pub path: PathBuf,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// Dotted field or column name, when the problem is one field's.
    pub field: Option<String>,
    /// What is wrong (for an unreadable file: the OS's reason).
    pub reason: String,
}

impl FileError {
    /// A problem with a whole file (unreadable, empty, cannot be fitted).
    pub fn whole(path: &Path, reason: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            line: None,
            field: None,
            reason: reason.into(),
        }
    }

    /// The file could not be read.
    pub fn io(path: &Path, e: &std::io::Error) -> Self {
        Self::whole(path, format!("cannot read: {e}"))
    }

    /// A problem at a line (0 = unknown) and, when given, one field.
    pub fn at(path: &Path, line: usize, field: Option<&str>, reason: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            line: (line > 0).then_some(line),
            field: field.map(str::to_string),
            reason: reason.into(),
        }
    }

    /// A setting error found in this file at `line` (0 = unknown).
    pub fn setting(path: &Path, line: usize, e: SettingError) -> Self {
        Self::at(path, line, Some(&e.field), e.reason)
    }

    /// The same error with `note` added to its reason (e.g. which file named this one).
    #[must_use]
    pub fn noting(mut self, note: &str) -> Self {
        self.reason = format!("{} ({note})", self.reason);
        self
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        if let Some(field) = &self.field {
            write!(f, ": field `{field}`")?;
        }
        write!(f, ": {}", self.reason)
    }
}

impl std::error::Error for FileError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn within_adds_the_section_names_as_the_error_rises() {
        let e = SettingError::new("k_p", "must be ≥ 0, got -1")
            .within("gains")
            .within("controller");
        assert_eq!(e.field, "controller.gains.k_p");
        assert_eq!(
            e.to_string(),
            "field `controller.gains.k_p`: must be ≥ 0, got -1"
        );
        let e = SettingError::new("[1].at_s", "must be ≥ 0").within("disturbance");
        assert_eq!(e.field, "disturbance[1].at_s");
        assert_eq!(SettingError::new("", "bad").within("seed").field, "seed");
    }

    #[test]
    fn file_error_leaves_out_what_it_does_not_know() {
        let p = Path::new("a.toml");
        assert_eq!(
            FileError::at(p, 5, Some("rates.plant_hz"), "must be > 0").to_string(),
            "a.toml:5: field `rates.plant_hz`: must be > 0"
        );
        assert_eq!(
            FileError::at(p, 0, None, "empty").to_string(),
            "a.toml: empty"
        );
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let e = FileError::io(p, &io);
        assert_eq!(e.to_string(), "a.toml: cannot read: gone");
        assert!(std::error::Error::source(&e).is_none());
    }
}
