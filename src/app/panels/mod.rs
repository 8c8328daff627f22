//! One file per panel. The side-bar tools implement [`Panel`](super::panel::Panel); the plot
//! area is [`plots::PlotsPanel`] in the centre.

pub mod bringup;
pub mod consistency;
pub mod controller;
pub mod disturbances;
pub mod estimator;
pub mod frf;
pub mod fuzzy_rules;
pub mod identify;
pub mod metrics;
pub mod montecarlo;
pub mod parameters;
pub mod plots;
pub mod recording;
pub mod source;
pub mod steps;
pub mod trajectory;
pub mod tune;

use super::panel::Panel;

/// The thread pool a tab's background job (tuning, Monte-Carlo draws, a fit) runs on: all
/// cores but one, which stays with the live loop and the GUI.
pub fn background_pool() -> Result<rayon::ThreadPool, String> {
    let threads =
        std::thread::available_parallelism().map_or(1, |n| n.get().saturating_sub(1).max(1));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())
}

/// Every side-bar panel, in tab order.
pub fn all() -> Vec<Box<dyn Panel>> {
    vec![
        Box::new(source::SourcePanel::default()),
        Box::new(bringup::BringupPanel::default()),
        Box::new(controller::ControllerPanel::default()),
        Box::new(estimator::EstimatorPanel::default()),
        Box::new(consistency::ConsistencyPanel::default()),
        Box::new(trajectory::TrajectoryPanel::default()),
        Box::new(disturbances::DisturbancesPanel::default()),
        Box::new(parameters::ParametersPanel::default()),
        Box::new(identify::IdentifyPanel::default()),
        Box::new(metrics::MetricsPanel::default()),
        Box::new(steps::StepsPanel::default()),
        Box::new(frf::FrfPanel::default()),
        Box::new(tune::TunePanel::default()),
        Box::new(montecarlo::MonteCarloPanel::default()),
        Box::new(fuzzy_rules::FuzzyRulesPanel::default()),
        Box::new(recording::RecordingPanel::default()),
    ]
}
