//! Typed settings fields: how a controller's or estimator's configuration tells a user
//! interface which values it has, without a serde round trip and without UI code per struct.
//!
//! A configuration implements [`Fields`] (usually through the [`fields!`] macro, in
//! [`catalog`]): it reports every field with its [`FieldMeta`] (the serde field name, a human
//! label, a tooltip with its meaning and the SPEC or thesis equation, a range, a scale) and a
//! typed value ([`FieldRef`] / [`FieldMut`]: a number, a fixed-size vector, a flag, a choice
//! among an enum's scenario names, a read-only text, or a nested group). The unit shown with
//! a value comes from the field name's suffix ([`units`]), so a field is named once, in the
//! struct, and its unit follows.
//!
//! The visitor edits the typed value in place; whoever visits a copy then validates it once
//! into a [`crate::stage::Valid`] and applies that. Must not: know about any GUI crate,
//! validate or apply settings itself.

pub mod catalog;
pub mod units;

pub use units::unit_and_range;

use std::ops::RangeInclusive;

/// Range of a log-scale entry (Q and R diagonals) when its metadata names none.
pub const LOG_RANGE: (f64, f64) = (1.0e-12, 1.0e6);

/// How a number is dragged in a UI (typing a value is exact either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    /// Dragging changes the value.
    #[default]
    Linear,
    /// Dragging changes the exponent (a strictly positive value such as a variance).
    Log,
}

/// One entry of a vector field: its own name (whose suffix gives its unit) and label.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Element {
    /// Name with a unit suffix (`theta_deg2`, `theta_rate_dps_sq`).
    pub key: &'static str,
    /// Short human label (`R_θ`).
    pub label: &'static str,
}

/// What a user interface shows with one field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldMeta {
    /// The serde field name (its suffix gives the unit; the dotted path of these names is the
    /// setting's scenario path and the widget's accessible name).
    pub key: &'static str,
    /// Human label without the unit (`K_P — position gain`); the unit is added from `key`.
    pub label: &'static str,
    /// Tooltip: what the value means, with the SPEC section or thesis equation it enters.
    pub help: &'static str,
    /// Allowed range of a typed value; `None`: the range of the unit suffix.
    pub range: Option<(f64, f64)>,
    /// How the value drags.
    pub scale: Scale,
    /// Per-entry names and labels of a vector field (empty: every entry is labelled by the
    /// field and shares its unit).
    pub elements: &'static [Element],
}

/// Metadata of a field whose key the [`fields!`] macro fills in (from the struct field).
pub const fn meta(label: &'static str, help: &'static str) -> FieldMeta {
    FieldMeta {
        key: "",
        label,
        help,
        range: None,
        scale: Scale::Linear,
        elements: &[],
    }
}

impl FieldMeta {
    /// The same metadata for the field named `key`.
    #[must_use]
    pub const fn with_key(mut self, key: &'static str) -> Self {
        self.key = key;
        self
    }

    /// Allow typed values in `[lo, hi]` only (instead of the unit suffix's range).
    #[must_use]
    pub const fn range(mut self, lo: f64, hi: f64) -> Self {
        self.range = Some((lo, hi));
        self
    }

    /// Drag on a log scale.
    #[must_use]
    pub const fn log(mut self) -> Self {
        self.scale = Scale::Log;
        self
    }

    /// Name and label every entry of a vector field.
    #[must_use]
    pub const fn elements(mut self, elements: &'static [Element]) -> Self {
        self.elements = elements;
        self
    }

    /// The name whose suffix gives this field's unit: its own key, or, when that has no unit
    /// suffix, the enclosing group's (`duties_pct.down` is in %).
    pub fn unit_key<'a>(&'a self, parent_key: &'a str) -> &'a str {
        if unit_and_range(self.key).0.is_empty() {
            parent_key
        } else {
            self.key
        }
    }

    /// The unit of entry `i` of a vector field (the entry's own suffix, else the field's).
    pub fn element_unit(&self, i: usize, parent_key: &str) -> String {
        let own = self
            .elements
            .get(i)
            .map(|e| unit_and_range(e.key).0)
            .unwrap_or_default();
        if own.is_empty() {
            unit_and_range(self.unit_key(parent_key)).0
        } else {
            own
        }
    }

    /// The range a typed value must lie in, for a field whose unit comes from `unit_key`.
    pub fn allowed_range(&self, unit_key: &str) -> RangeInclusive<f64> {
        match (self.range, self.scale) {
            (Some((lo, hi)), _) => lo..=hi,
            (None, Scale::Log) => LOG_RANGE.0..=LOG_RANGE.1,
            (None, Scale::Linear) => unit_and_range(unit_key).1,
        }
    }
}

/// A value chosen among named options (an enum with its scenario names).
pub trait Choice {
    /// Every option's scenario name, in menu order.
    fn options(&self) -> &'static [&'static str];
    /// Index of the current option in [`Choice::options`].
    fn index(&self) -> usize;
    /// Choose option `i`; false (and nothing changed) when there is no such option.
    fn set_index(&mut self, i: usize) -> bool;
}

/// A field's value, read only.
pub enum FieldRef<'a> {
    /// A number.
    Number(f64),
    /// A fixed-size vector of numbers (a covariance diagonal).
    Numbers(&'a [f64]),
    /// A switch.
    Flag(bool),
    /// One of several named options.
    Choice(&'a dyn Choice),
    /// Shown, not edited here (a file name, a rule table edited elsewhere).
    Text(String),
    /// A nested table of fields.
    Group(&'a dyn Fields),
}

/// A field's value, editable in place.
pub enum FieldMut<'a> {
    /// A number.
    Number(&'a mut f64),
    /// A fixed-size vector of numbers.
    Numbers(&'a mut [f64]),
    /// A switch.
    Flag(&'a mut bool),
    /// One of several named options.
    Choice(&'a mut dyn Choice),
    /// Shown, not edited here.
    Text(String),
    /// A nested table of fields.
    Group(&'a mut dyn Fields),
}

/// Receives every field of a [`Fields`] value, read only.
pub trait FieldVisitor {
    /// One field: its metadata and value.
    fn field(&mut self, meta: &FieldMeta, value: FieldRef<'_>);
}

/// Receives every field of a [`Fields`] value, editable.
pub trait FieldVisitorMut {
    /// One field: its metadata and value, to be changed in place.
    fn field(&mut self, meta: &FieldMeta, value: FieldMut<'_>);
}

/// A configuration whose fields a user interface can list and edit.
pub trait Fields {
    /// Report every field, in display order.
    fn visit(&self, v: &mut dyn FieldVisitor);
    /// Report every field for editing, in the same order.
    fn visit_mut(&mut self, v: &mut dyn FieldVisitorMut);
}

/// How a Rust type appears as a field value (numbers, vectors, flags, choices, groups).
pub trait FieldValue {
    /// The value, read only.
    fn field_ref(&self) -> FieldRef<'_>;
    /// The value, editable.
    fn field_mut(&mut self) -> FieldMut<'_>;
}

impl FieldValue for f64 {
    fn field_ref(&self) -> FieldRef<'_> {
        FieldRef::Number(*self)
    }
    fn field_mut(&mut self) -> FieldMut<'_> {
        FieldMut::Number(self)
    }
}

impl<const N: usize> FieldValue for [f64; N] {
    fn field_ref(&self) -> FieldRef<'_> {
        FieldRef::Numbers(self)
    }
    fn field_mut(&mut self) -> FieldMut<'_> {
        FieldMut::Numbers(self)
    }
}

impl FieldValue for bool {
    fn field_ref(&self) -> FieldRef<'_> {
        FieldRef::Flag(*self)
    }
    fn field_mut(&mut self) -> FieldMut<'_> {
        FieldMut::Flag(self)
    }
}

/// An optional file name (relative to the scenario file): shown, not edited in a panel,
/// because the data it names is loaded when the scenario is.
impl FieldValue for Option<std::path::PathBuf> {
    fn field_ref(&self) -> FieldRef<'_> {
        FieldRef::Text(path_text(self.as_deref()))
    }
    fn field_mut(&mut self) -> FieldMut<'_> {
        FieldMut::Text(path_text(self.as_deref()))
    }
}

fn path_text(p: Option<&std::path::Path>) -> String {
    p.map_or_else(|| "none".to_string(), |p| p.display().to_string())
}

/// Implement [`Fields`] (and [`FieldValue`], as a nested group) for a struct: one line per
/// field, `field => meta("label", "tooltip")` with optional builder calls
/// (`.range(lo, hi)`, `.log()`, `.elements(&[..])`). The field's name is its key.
#[macro_export]
macro_rules! fields {
    ($ty:ty { $($field:ident => $meta:expr),* $(,)? }) => {
        impl $crate::settings::Fields for $ty {
            fn visit(&self, v: &mut dyn $crate::settings::FieldVisitor) {
                $(
                    v.field(
                        &$meta.with_key(stringify!($field)),
                        $crate::settings::FieldValue::field_ref(&self.$field),
                    );
                )*
            }
            fn visit_mut(&mut self, v: &mut dyn $crate::settings::FieldVisitorMut) {
                $(
                    v.field(
                        &$meta.with_key(stringify!($field)),
                        $crate::settings::FieldValue::field_mut(&mut self.$field),
                    );
                )*
            }
        }
        impl $crate::settings::FieldValue for $ty {
            fn field_ref(&self) -> $crate::settings::FieldRef<'_> {
                $crate::settings::FieldRef::Group(self)
            }
            fn field_mut(&mut self) -> $crate::settings::FieldMut<'_> {
                $crate::settings::FieldMut::Group(self)
            }
        }
    };
}

/// Implement [`Choice`] and [`FieldValue`] for a fieldless enum: `Enum { Variant => "name" }`
/// with the variants' scenario (serde) names, in menu order. A variant left out does not
/// compile (the index match is exhaustive).
#[macro_export]
macro_rules! choice {
    ($ty:ident { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $crate::settings::Choice for $ty {
            fn options(&self) -> &'static [&'static str] {
                &[$($name),+]
            }
            fn index(&self) -> usize {
                let all = [$($ty::$variant),+];
                all.iter().position(|v| v == self).unwrap_or(0)
            }
            fn set_index(&mut self, i: usize) -> bool {
                let all = [$($ty::$variant),+];
                // Exhaustive on purpose: a new variant must be listed here.
                match *self {
                    $($ty::$variant => {})+
                }
                match all.get(i) {
                    Some(v) => {
                        *self = *v;
                        true
                    }
                    None => false,
                }
            }
        }
        impl $crate::settings::FieldValue for $ty {
            fn field_ref(&self) -> $crate::settings::FieldRef<'_> {
                $crate::settings::FieldRef::Choice(self)
            }
            fn field_mut(&mut self) -> $crate::settings::FieldMut<'_> {
                $crate::settings::FieldMut::Choice(self)
            }
        }
    };
}

/// Dotted paths (`pitch_down.k_p_per_s`) of every leaf field of `fields`, groups descended:
/// what a panel shows, for tests and for tools that list settings.
pub fn leaf_paths(fields: &dyn Fields) -> Vec<String> {
    struct Paths {
        prefix: String,
        out: Vec<String>,
    }
    impl FieldVisitor for Paths {
        fn field(&mut self, meta: &FieldMeta, value: FieldRef<'_>) {
            let path = join(&self.prefix, meta.key);
            if let FieldRef::Group(g) = value {
                let mut inner = Paths {
                    prefix: path,
                    out: Vec::new(),
                };
                g.visit(&mut inner);
                self.out.append(&mut inner.out);
            } else {
                self.out.push(path);
            }
        }
    }
    let mut p = Paths {
        prefix: String::new(),
        out: Vec::new(),
    };
    fields.visit(&mut p);
    p.out
}

/// `path.key`, or `key` at the top.
pub fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}
