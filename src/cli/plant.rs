//! `dtras plant [--scenario S]`: the scenario's plant on stdin/stdout for the firmware-in-the-loop
//! harness (`firmware/hil/run MCU --plant "dtras plant …"`), protocol in docs/hardware.md.
//!
//! Must not: write anything but the channel's lines to stdout (the harness reads every line).

use anyhow::Context;
use clap::Args;
use dtras::hardware::plant_channel::{serve, PlantChannel, PlantChannelError};
use dtras::scenario::Scenario;
use std::path::PathBuf;

/// Arguments of `dtras plant`.
#[derive(Args, Debug)]
pub struct PlantArgs {
    /// Scenario whose plant, sensors and seed are simulated (default: assets/scenarios/default.toml).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
}

/// Run the command. A line it cannot parse ends the process with status 2 (the protocol's
/// "cannot parse" status), after one line on stderr.
pub fn run(a: PlantArgs) -> anyhow::Result<()> {
    let path = a.scenario.unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios/default.toml")
    });
    let sc =
        Scenario::load(&path).with_context(|| format!("loading scenario {}", path.display()))?;
    let mut ch = PlantChannel::new(&sc);
    let stdin = std::io::stdin().lock();
    let stdout = std::io::stdout().lock();
    match serve(&mut ch, stdin, stdout) {
        Ok(steps) => {
            eprintln!(
                "dtras plant: {steps} steps, plant at {:.3} s (scenario {})",
                ch.plant().time_s(),
                path.display()
            );
            Ok(())
        }
        Err(e @ PlantChannelError::BadLine { .. }) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
        Err(e) => Err(e.into()),
    }
}
