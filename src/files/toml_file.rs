//! TOML files → typed values, with the line and dotted field of any problem.
//!
//! Syntax is checked first, on its own: a truncated or malformed file gets the parser's
//! message and its line, never a field name guessed from the broken text.
//!
//! Must not: know any section's fields.

use crate::error::FileError;
use serde::de::DeserializeOwned;
use std::path::Path;

/// Parse TOML text into `T`; `path` names the file in errors.
pub fn parse_toml<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T, FileError> {
    if let Err(e) = toml::from_str::<toml::Table>(text) {
        return Err(syntax_error(text, path, &e));
    }
    toml::from_str::<T>(text).map_err(|e| {
        let (line, field) = locate(text, &e);
        FileError::at(path, line, field.as_deref(), e.message().trim())
    })
}

/// A TOML syntax error: its line and the parser's message ("unexpected end of file" when the
/// parser stopped at the end of the text).
fn syntax_error(text: &str, path: &Path, e: &toml::de::Error) -> FileError {
    let msg = e.message().trim().replace('\n', "; ");
    let start = e.span().map(|s| s.start);
    let at_end = start.is_some_and(|s| s >= text.trim_end().len());
    let line = start.map(|s| line_of_offset(text, s)).unwrap_or(0);
    let reason = if at_end {
        format!("not valid TOML: unexpected end of file ({msg})")
    } else {
        format!("not valid TOML: {msg}")
    };
    FileError::at(path, line, None, reason)
}

/// 1-based line of a byte offset.
fn line_of_offset(text: &str, off: usize) -> usize {
    text.as_bytes()[..off.min(text.len())]
        .iter()
        .filter(|b| **b == b'\n')
        .count()
        + 1
}

/// The table header (`[a.b]` or `[[a]]`) in force at a line, without brackets.
fn table_at(text: &str, line: usize) -> Option<String> {
    text.lines()
        .take(line)
        .filter_map(|l| header_name(l.trim()))
        .last()
}

/// `a.b` of a `[a.b]` or `[[a.b]]` header line.
fn header_name(t: &str) -> Option<String> {
    t.starts_with('[').then(|| {
        t.trim_start_matches('[')
            .split(']')
            .next()
            .unwrap_or("")
            .trim()
            .to_string()
    })
}

/// Line and dotted field of a deserialisation error in syntactically valid TOML.
fn locate(text: &str, e: &toml::de::Error) -> (usize, Option<String>) {
    let line = e.span().map(|s| line_of_offset(text, s.start)).unwrap_or(0);
    let msg = e.message();
    let quoted = msg.split('`').nth(1).map(str::to_string);
    let key_on_line = if line > 0 {
        text.lines().nth(line - 1).and_then(|l| {
            let t = l.trim();
            (!t.starts_with('[') && !t.starts_with('#'))
                .then(|| t.split_once('=').map(|(k, _)| k.trim().to_string()))
                .flatten()
                .filter(|k| !k.is_empty())
        })
    } else {
        None
    };
    let key = if msg.contains("unknown field") || msg.contains("missing field") {
        quoted.or(key_on_line)
    } else {
        key_on_line
    };
    let table = if line > 0 { table_at(text, line) } else { None };
    let field = match (table, key) {
        (Some(t), Some(k)) if !t.is_empty() => Some(format!("{t}.{k}")),
        (_, Some(k)) => Some(k),
        (Some(t), None) if !t.is_empty() => Some(t),
        _ => None,
    };
    (line, field)
}

/// Best-effort 1-based line of a dotted key (`rates.plant_hz`); 0 when not found.
pub fn line_of_key(text: &str, dotted: &str) -> usize {
    let parts: Vec<&str> = dotted.split('.').collect();
    let key = parts
        .last()
        .copied()
        .unwrap_or("")
        .split('[')
        .next()
        .unwrap_or("");
    let table = parts[..parts.len().saturating_sub(1)].join(".");
    let mut current = String::new();
    let mut fallback = 0;
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        if let Some(h) = header_name(t) {
            current = h;
            continue;
        }
        if let Some((k, _)) = t.split_once('=') {
            let k = k.trim();
            let full = if current.is_empty() {
                k.to_string()
            } else {
                format!("{current}.{k}")
            };
            if full == format!("{table}.{key}")
                || (table.is_empty() && current.is_empty() && k == key)
            {
                return i + 1;
            }
            if fallback == 0 && (k == key || full.ends_with(&format!(".{key}"))) {
                fallback = i + 1;
            }
        }
    }
    fallback
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Doc {
        name: String,
        rates: Rates,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Rates {
        plant_hz: f64,
    }

    #[test]
    fn line_of_key_finds_key_in_its_table() {
        let t = "name = \"x\"\n[rates]\nplant_hz = -1\n[controller]\nkind = \"cfsf\"\n";
        assert_eq!(line_of_key(t, "rates.plant_hz"), 3);
        assert_eq!(line_of_key(t, "controller.kind"), 5);
        assert_eq!(line_of_key(t, "name"), 1);
    }

    #[test]
    fn truncated_toml_reports_end_of_file_and_no_field() {
        let e = parse_toml::<Doc>("name = \"x\"\n[rates]\nplant_hz =", Path::new("t.toml"))
            .expect_err("truncated");
        assert_eq!(e.field, None, "{e}");
        assert_eq!(e.line, Some(3), "{e}");
        assert!(e.reason.contains("unexpected end of file"), "{e}");
    }

    #[test]
    fn wrong_type_names_the_dotted_field_and_its_line() {
        let e = parse_toml::<Doc>(
            "name = \"x\"\n[rates]\nplant_hz = \"fast\"\n",
            Path::new("t.toml"),
        )
        .expect_err("string for a rate");
        assert_eq!(e.line, Some(3));
        assert_eq!(e.field.as_deref(), Some("rates.plant_hz"));
    }
}
