//! `dtras fuzzy surface --axis pitch|yaw --grid N --out FILE.csv` and
//! `dtras fuzzy eval --axis A E EDOT`: the fuzzy controllers' rule tables (thesis Tables
//! 4.3/4.4, `assets/data` copies) evaluated on the [0, 100] DC universe, before the output
//! gain and with unit input scaling (thesis Fig. 4.11/4.12).

use clap::{Args, Subcommand, ValueEnum};
use dtras::control::fuzzy::{self, RuleTable};
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `dtras fuzzy`.
#[derive(Args, Debug)]
pub struct FuzzyArgs {
    #[command(subcommand)]
    cmd: FuzzyCmd,
}

/// Which axis's rule table.
#[derive(ValueEnum, Clone, Copy, Debug)]
enum AxisArg {
    /// Table 4.3: down motor (e, ė), up motor (−e, −ė).
    Pitch,
    /// Table 4.4: right motor (e, ė), left motor (−e, −ė) (SPEC §11).
    Yaw,
}

#[derive(Subcommand, Debug)]
enum FuzzyCmd {
    /// Write both motors' control surfaces on an N×N grid over [−90, 90]².
    Surface {
        /// Axis.
        #[arg(long, value_enum)]
        axis: AxisArg,
        /// Grid points per input (2 ..= 1001, `control::fuzzy::MAX_SURFACE_GRID`).
        #[arg(long, default_value_t = 101)]
        grid: usize,
        /// Output CSV (columns e_deg,edot_deg_s,positive_motor_dc,negative_motor_dc).
        #[arg(long)]
        out: PathBuf,
        /// Rule table CSV instead of the thesis's (same layout as assets/data/table_4_3…).
        #[arg(long)]
        rules: Option<PathBuf>,
    },
    /// Print both motors' DC for one (e, ė).
    Eval {
        /// Axis.
        #[arg(long, value_enum)]
        axis: AxisArg,
        /// Error e [deg].
        #[arg(allow_hyphen_values = true)]
        e: f64,
        /// Error rate ė [deg/s].
        #[arg(allow_hyphen_values = true)]
        edot: f64,
        /// Rule table CSV instead of the thesis's.
        #[arg(long)]
        rules: Option<PathBuf>,
    },
}

fn table(axis: AxisArg, rules: &Option<PathBuf>) -> anyhow::Result<RuleTable> {
    match rules {
        Some(p) => Ok(RuleTable::read(p)?),
        None => Ok(match axis {
            AxisArg::Pitch => RuleTable::thesis_pitch(),
            AxisArg::Yaw => RuleTable::thesis_yaw(),
        }),
    }
}

fn motor_names(axis: AxisArg) -> (&'static str, &'static str) {
    match axis {
        AxisArg::Pitch => ("down", "up"),
        AxisArg::Yaw => ("right", "left"),
    }
}

/// Run the command.
pub fn run(a: FuzzyArgs) -> anyhow::Result<()> {
    match a.cmd {
        FuzzyCmd::Surface {
            axis,
            grid,
            out,
            rules,
        } => {
            fuzzy::check_surface_grid(grid).map_err(|e| anyhow::anyhow!("--grid: {}", e.reason))?;
            let t = table(axis, &rules)?;
            let pts = fuzzy::surface(&t, grid);
            super::write_atomic(&out, |w| {
                writeln!(w, "e_deg,edot_deg_s,positive_motor_dc,negative_motor_dc")?;
                for p in &pts {
                    writeln!(
                        w,
                        "{},{},{},{}",
                        p.e_deg, p.edot_deg_s, p.positive_motor_dc, p.negative_motor_dc
                    )?;
                }
                Ok(())
            })?;
            let (pos, neg) = motor_names(axis);
            eprintln!(
                "wrote {} points ({grid}×{grid}; positive = {pos}, negative = {neg} motor) to {}",
                pts.len(),
                out.display()
            );
        }
        FuzzyCmd::Eval {
            axis,
            e,
            edot,
            rules,
        } => {
            anyhow::ensure!(
                e.is_finite() && edot.is_finite(),
                "E and EDOT must be finite numbers"
            );
            let t = table(axis, &rules)?;
            let (p, n) = fuzzy::infer_pair(&t, e, edot);
            let (pos, neg) = motor_names(axis);
            println!("{pos}_dc = {p:.4}");
            println!("{neg}_dc = {n:.4}");
        }
    }
    Ok(())
}
