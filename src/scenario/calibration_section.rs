//! Writing the `[calibration]` section into a scenario file's text, keeping everything else
//! — comments, order, layout — as it was: the section is replaced where it stands (or
//! appended at the end), and only the section's own old lines (comments in it included) go.
//!
//! Must not: change any other key of the file.

use super::Scenario;
use crate::error::FileError;
use crate::sensors::RigCalibration;
use std::path::Path;

fn is_header(line: &str) -> bool {
    line.trim_start().starts_with('[')
}

fn is_calibration_header(line: &str) -> bool {
    let t = line.trim();
    let t = t.split('#').next().unwrap_or("").trim();
    t.strip_prefix('[')
        .and_then(|r| r.strip_suffix(']'))
        .is_some_and(|name| name.trim() == "calibration")
}

fn list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// The section as written (header, a comment saying where it came from, four keys).
pub fn calibration_toml(c: &RigCalibration) -> String {
    format!(
        "[calibration]\n\
         # Measured in DTRAS Studio's Bring-up tab (docs/hardware.md, Bring-up); applied on the rig only.\n\
         gyro_bias_deg_per_s = {}\n\
         accel_offset_m_per_s2 = {}\n\
         accel_scale = {}\n\
         esc_zero_duty_pct = {}\n",
        list(&c.gyro_bias_deg_per_s),
        list(&c.accel_offset_m_per_s2),
        list(&c.accel_scale),
        list(&c.esc_zero_duty_pct),
    )
}

/// `text` with its `[calibration]` section set to `c` (see the module doc).
pub fn with_calibration_section(text: &str, c: &RigCalibration) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let section = calibration_toml(c);
    let Some(start) = lines.iter().position(|l| is_calibration_header(l)) else {
        let mut out = text.to_string();
        if !out.is_empty() && !out.ends_with('\n') {
            out.push('\n');
        }
        if !out.is_empty() {
            out.push('\n');
        }
        out.push_str(&section);
        return out;
    };
    let end = lines[start + 1..]
        .iter()
        .position(|l| is_header(l))
        .map_or(lines.len(), |i| start + 1 + i);
    let mut out = String::new();
    for l in &lines[..start] {
        out.push_str(l);
        out.push('\n');
    }
    out.push_str(&section);
    if end < lines.len() {
        out.push('\n');
    }
    for l in &lines[end..] {
        out.push_str(l);
        out.push('\n');
    }
    out
}

/// Write `c` into the scenario file at `path` (see the module doc). The new text is loaded as
/// a scenario before it is written, so a file that would not load again is never written.
pub fn save_calibration(path: &Path, c: &RigCalibration) -> Result<Scenario, FileError> {
    let text = crate::files::read_text(path)?;
    let new = with_calibration_section(&text, c);
    let sc = Scenario::from_toml_str(&new, path)?;
    std::fs::write(path, &new).map_err(|e| FileError::whole(path, format!("writing: {e}")))?;
    Ok(sc)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cal() -> RigCalibration {
        RigCalibration {
            gyro_bias_deg_per_s: [0.5, -1.25, 0.0],
            esc_zero_duty_pct: [51.0, 50.5, 50.0, 49.5],
            ..Default::default()
        }
    }

    #[test]
    fn an_existing_section_is_replaced_in_place_and_every_other_line_kept() {
        let text = "# my rig\nname = \"x\" # inline\n\n[calibration]\n# old\ngyro_bias_deg_per_s = [9.0, 9.0, 9.0]\n\n[rates]\n# keep me\nplant_hz = 1000.0\n";
        let out = with_calibration_section(text, &cal());
        assert!(
            out.starts_with("# my rig\nname = \"x\" # inline\n\n[calibration]\n"),
            "{out}"
        );
        assert!(
            out.contains("gyro_bias_deg_per_s = [0.5, -1.25, 0.0]\n"),
            "{out}"
        );
        assert!(
            out.contains("esc_zero_duty_pct = [51.0, 50.5, 50.0, 49.5]\n"),
            "{out}"
        );
        assert!(
            out.ends_with("\n[rates]\n# keep me\nplant_hz = 1000.0\n"),
            "{out}"
        );
        assert!(!out.contains("9.0") && !out.contains("# old"));
        let parsed: toml::Value = toml::from_str(&out).expect("valid toml");
        assert_eq!(
            parsed["calibration"]["accel_scale"]
                .as_array()
                .map(Vec::len),
            Some(3)
        );
    }

    #[test]
    fn a_file_without_the_section_gets_it_appended() {
        let out = with_calibration_section("name = \"x\"\n[rates]\nplant_hz = 1000.0", &cal());
        assert!(
            out.starts_with("name = \"x\"\n[rates]\nplant_hz = 1000.0\n\n[calibration]\n"),
            "{out}"
        );
        let v: toml::Value = toml::from_str(&out).expect("valid toml");
        assert_eq!(v["rates"]["plant_hz"].as_float(), Some(1000.0));
        assert_eq!(
            v["calibration"]["gyro_bias_deg_per_s"][1].as_float(),
            Some(-1.25)
        );
    }
}
