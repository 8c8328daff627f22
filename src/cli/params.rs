//! `dtras params show [FILE]`.

use anyhow::Context;
use clap::{Args, Subcommand};
use dtras::model::ParamSet;
use std::path::PathBuf;

/// Arguments of `dtras params`.
#[derive(Args, Debug)]
pub struct ParamsArgs {
    #[command(subcommand)]
    cmd: ParamsCmd,
}

#[derive(Subcommand, Debug)]
enum ParamsCmd {
    /// Print a parameter set with units and provenance (default: the shipped default set).
    Show {
        /// Parameter file (default assets/params/default.toml).
        file: Option<PathBuf>,
    },
}

/// Default parameter file shipped with the program.
pub fn default_params_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/params/default.toml")
}

/// Run the command.
pub fn run(a: ParamsArgs) -> anyhow::Result<()> {
    match a.cmd {
        ParamsCmd::Show { file } => {
            let path = file.unwrap_or_else(default_params_path);
            let p = ParamSet::load(&path)
                .with_context(|| format!("loading parameters {}", path.display()))?;
            println!("{} ({})", p.name, path.display());
            println!(
                "{:<14} {:>14} {:<10} {:<9} source",
                "parameter", "value", "unit", "provenance"
            );
            for (name, q) in p.scalars() {
                println!(
                    "{:<14} {:>14.6} {:<10} {:<9} {}",
                    name,
                    q.value,
                    q.unit,
                    format!("{:?}", q.provenance).to_lowercase(),
                    q.source
                );
            }
            for (name, m) in [
                ("down", &p.motors.down),
                ("up", &p.motors.up),
                ("left", &p.motors.left),
                ("right", &p.motors.right),
            ] {
                println!(
                    "motor {:<6} k_T = {:.4e} N/(rad/s)^2, C_T = {:.5}, dead zone {:.2} %, {} points, {} ({})",
                    name,
                    m.k_thrust_n_s2,
                    m.c_t,
                    m.duty_pct.first().copied().unwrap_or(0.0),
                    m.duty_pct.len(),
                    format!("{:?}", m.provenance).to_lowercase(),
                    m.source
                );
            }
            if let Some(r) = &p.identification {
                println!(
                    "identified from {} and {}: angle residual RMS {:.3} deg, worst {:+.3} deg (row {}), excluded rows {:?}",
                    r.thrust_table, r.static_table, r.angle_residual_rms_deg, r.angle_residual_worst_deg, r.angle_residual_worst_row, r.excluded_rows
                );
            }
            Ok(())
        }
    }
}
