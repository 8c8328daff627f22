//! Events of a session: what a live change changed, as `field: old → new` pairs found by
//! comparing the serde form of the settings before and after, so a gain added to a
//! configuration struct is logged without code here.
//!
//! Must not: apply anything (the loops apply commands and call this to describe them).

use super::Event;
use crate::scenario::Scenario;
use crate::sim::SimCommand;
use crate::trajectory::{Axis, Chirp};
use serde::Serialize;
use serde_json::{json, Value};

/// One changed setting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Change {
    /// Dotted path with indices (`controller.cfsf.pitch_down.k_p_per_s`, `…values_deg[1]`).
    pub field: String,
    /// Value before (`null` when the field did not exist).
    pub old: Value,
    /// Value after (`null` when the field no longer exists).
    pub new: Value,
}

/// Every leaf that differs between `old` and `new`, under the dotted `prefix`. Objects are
/// compared key by key, arrays of equal length element by element; anything else that
/// differs (numbers, strings, arrays that changed length) is one change.
pub fn changes(prefix: &str, old: &Value, new: &Value) -> Vec<Change> {
    let mut out = Vec::new();
    diff(prefix, old, new, &mut out);
    out
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

fn diff(path: &str, old: &Value, new: &Value, out: &mut Vec<Change>) {
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            // Sorted keys: the same change always logs in the same order.
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let (x, y) = (
                    a.get(k.as_str()).unwrap_or(&Value::Null),
                    b.get(k.as_str()).unwrap_or(&Value::Null),
                );
                diff(&join(path, k), x, y, out);
            }
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                diff(&format!("{path}[{i}]"), x, y, out);
            }
        }
        (a, b) if a != b => out.push(Change {
            field: path.to_string(),
            old: a.clone(),
            new: b.clone(),
        }),
        _ => {}
    }
}

/// The `detail` of a setting-change event (`{"changes": […]}`), or None when nothing
/// changed (re-applying the same settings is not an event).
pub fn change_detail<T: Serialize>(prefix: &str, old: &T, new: &T) -> Option<Value> {
    let (a, b) = (
        serde_json::to_value(old).ok()?,
        serde_json::to_value(new).ok()?,
    );
    let c = changes(prefix, &a, &b);
    (!c.is_empty()).then(|| json!({ "changes": c }))
}

/// Axis name as in scenario files.
pub fn axis_name(axis: Axis) -> &'static str {
    match axis {
        Axis::Pitch => "pitch",
        Axis::Yaw => "yaw",
    }
}

/// Which part of the scenario a command edits.
#[derive(Debug, Clone, Copy)]
enum Section {
    None,
    Controller,
    Estimator,
    Trajectory(Axis),
    NoiseScale,
}

impl Section {
    fn prefix(self) -> String {
        match self {
            Self::None => String::new(),
            Self::Controller => "controller".into(),
            Self::Estimator => "estimator".into(),
            Self::Trajectory(a) => format!("trajectory.{}", axis_name(a)),
            Self::NoiseScale => "sensors.imu.noise_scale".into(),
        }
    }

    fn value(self, sc: &Scenario) -> Value {
        let f = &sc.file;
        let v = match self {
            Self::None => return Value::Null,
            Self::Controller => serde_json::to_value(&f.controller),
            Self::Estimator => serde_json::to_value(&f.estimator),
            Self::Trajectory(Axis::Pitch) => serde_json::to_value(&f.trajectory.pitch),
            Self::Trajectory(Axis::Yaw) => serde_json::to_value(&f.trajectory.yaw),
            Self::NoiseScale => serde_json::to_value(f.sensors.imu.noise_scale),
        };
        v.unwrap_or(Value::Null)
    }
}

/// A live simulation command described before it is applied (the old values are taken
/// then); [`PendingEvent::after`] completes it once the command succeeded.
#[derive(Debug, Clone)]
pub struct PendingEvent {
    kind: &'static str,
    section: Section,
    old: Value,
    detail: Value,
}

/// Describe `cmd` against the scenario it is about to change.
pub fn before_sim_command(cmd: &SimCommand, sc: &Scenario) -> PendingEvent {
    let (kind, section, detail) = match cmd {
        SimCommand::SetController(_) => ("set_controller", Section::Controller, Value::Null),
        SimCommand::SetEstimator(_) => ("set_estimator", Section::Estimator, Value::Null),
        SimCommand::SetTrajectory { axis, .. } => {
            ("set_trajectory", Section::Trajectory(*axis), Value::Null)
        }
        SimCommand::SetNoiseScale(_) => ("set_noise_scale", Section::NoiseScale, Value::Null),
        SimCommand::ResetEstimator => ("reset_estimator", Section::None, json!({})),
        SimCommand::Push {
            axis,
            torque_nm,
            duration_s,
        } => (
            "push",
            Section::None,
            json!({"axis": axis_name(*axis), "torque_nm": torque_nm, "duration_s": duration_s}),
        ),
        SimCommand::Hold { axis, angle_rad } => (
            "hold",
            Section::None,
            json!({"axis": axis_name(*axis), "angle_deg": angle_rad.to_degrees()}),
        ),
        SimCommand::Release => ("release", Section::None, json!({})),
        SimCommand::EmergencyStop => (
            "emergency_stop",
            Section::None,
            json!({"duties_zeroed": true}),
        ),
        SimCommand::Arm => ("arm", Section::None, json!({})),
        SimCommand::SetLiveChirp(c) => (
            "live_chirp",
            Section::None,
            live_chirp_detail(c.as_deref().map(crate::stage::Valid::get)),
        ),
    };
    PendingEvent {
        kind,
        old: section.value(sc),
        section,
        detail,
    }
}

/// The detail of a `live_chirp` event: the chirp started (its settings, `start_s` on the
/// records' clock) or `{"chirp": null}` when one is aborted; the simulation and the rig log it
/// alike.
pub fn live_chirp_detail(c: Option<&Chirp>) -> Value {
    json!({ "chirp": c.map_or(Value::Null, |c| serde_json::to_value(c).unwrap_or(Value::Null)) })
}

impl PendingEvent {
    /// The event, given the scenario after the command was applied at loop time `t_s`
    /// before row `row`; None for a setting change that changed nothing.
    pub fn after(self, sc: &Scenario, t_s: f64, row: u64) -> Option<Event> {
        let detail = match self.section {
            Section::None => self.detail,
            s => {
                let c = changes(&s.prefix(), &self.old, &s.value(sc));
                if c.is_empty() {
                    return None;
                }
                json!({ "changes": c })
            }
        };
        Some(Event {
            t_s,
            row,
            kind: self.kind.to_string(),
            detail,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_changes_are_listed_with_dotted_paths_and_indices() {
        let a = json!({"cfsf": {"k": 4.0, "v": [1.0, 2.0]}, "kind": "cfsf", "x": 1});
        let b = json!({"cfsf": {"k": 5.5, "v": [1.0, 3.0]}, "kind": "pid", "y": 2});
        let c = changes("controller", &a, &b);
        let fields: Vec<&str> = c.iter().map(|c| c.field.as_str()).collect();
        assert_eq!(
            fields,
            [
                "controller.cfsf.k",
                "controller.cfsf.v[1]",
                "controller.kind",
                "controller.x",
                "controller.y"
            ]
        );
        assert_eq!(
            (c[0].old.clone(), c[0].new.clone()),
            (json!(4.0), json!(5.5))
        );
        assert_eq!(c[3].new, Value::Null);
        assert!(changes("p", &a, &a).is_empty());
    }

    #[test]
    fn arrays_of_another_length_are_one_change() {
        let c = changes("t", &json!({"v": [1, 2]}), &json!({"v": [1, 2, 3]}));
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].field, "t.v");
    }
}
