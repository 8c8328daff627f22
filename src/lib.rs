//! DTRAS Studio core: model, propulsion, sensors, estimation, control, trajectories,
//! metrics, scenarios and the deterministic simulation runner for the Double Twin Rotor
//! Aerodynamic System.
//!
//! Tiers (left never imports right):
//!
//! ```text
//! units → error → spectrum → files → propulsion → model → sensors → trajectory
//!       → estimation → control → metrics → scenario → linear → sim → experiments → figures
//!                                             (core, no GUI / serial / rerun crates)
//! ```
//!
//! [`settings`] (the typed fields, labels and units of the live settings) sits beside
//! control: it reads the control and estimation configurations, and only the app reads it.
//!
//! Data flows one way: plant → sensors → estimator → controller → allocator → plant, and
//! out to telemetry ([`sim::LoopRecord`]). The runner in [`sim`] is the only code that wires
//! the stages together.
#![warn(missing_docs)]

pub mod control;
pub mod error;
pub mod estimation;
pub mod experiments;
pub mod figures;
pub mod files;
pub mod hardware;
pub mod linear;
pub mod link;
pub mod metrics;
pub mod model;
pub mod propulsion;
pub mod record;
#[cfg(feature = "app")]
pub mod render;
#[cfg(feature = "rerun")]
pub mod rerun_log;
pub mod scenario;
pub mod sensors;
pub mod settings;
pub mod sim;
pub mod spectrum;
pub mod stage;
pub mod trajectory;
pub mod um7;
pub mod units;

#[cfg(feature = "app")]
pub mod app;
