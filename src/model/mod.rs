//! Rigid-body model of the rig (SPEC §2), its parameters with provenance, and the
//! identification that produces the default parameter set from static-test tables.
//!
//! Must not: do I/O beyond reading the tables it is given, or add noise.

pub mod dynamics;
pub mod geometry;
pub mod identification;
pub mod params;

pub use dynamics::{BodyJacobian, Model, PlantState, RigState};
pub use geometry::RigGeometry;
pub use params::{Param, ParamSet, Provenance};
