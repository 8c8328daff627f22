//! Shared helpers for the integration tests.
#![allow(dead_code)]

#[cfg(feature = "rerun")]
pub mod rrd;

use std::path::PathBuf;

/// Repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A file under assets/.
pub fn asset(rel: &str) -> PathBuf {
    root().join("assets").join(rel)
}

/// The shipped default parameter set.
pub fn default_params() -> dtras::model::ParamSet {
    dtras::model::ParamSet::load(&asset("params/default.toml")).expect("default params load")
}

/// Build a scenario from TOML text as if it lived in assets/scenarios/.
pub fn scenario_from(text: &str) -> dtras::scenario::Scenario {
    dtras::scenario::Scenario::from_toml_str(text, &asset("scenarios/test.toml"))
        .expect("scenario parses")
}
