//! `dtras montecarlo SCENARIO --draws N [--spread-pct P] [--param NAME]… [--seed S]
//! [--shard i/n] --out FILE.csv [--figures DIR]`: the scenario's step metrics over random
//! draws of its model parameters (`dtras::experiments::montecarlo`), one CSV row per draw as
//! `dtras sweep` writes them, and with `--figures` a histogram of every metric (SVG and PNG).

use anyhow::Context;
use clap::Args;
use dtras::experiments::montecarlo::{self, MonteCarloSpec, DEFAULT_PARAMS};
use dtras::experiments::shard::Shard;
use dtras::experiments::sweep;
use dtras::figures::histogram::histograms;
use dtras::render::publication::{self, PublicationStyle};
use dtras::scenario::Scenario;
use std::path::PathBuf;

/// Arguments of `dtras montecarlo`.
#[derive(Args, Debug)]
pub struct MonteCarloArgs {
    /// Scenario TOML.
    pub scenario: PathBuf,
    /// Number of draws.
    #[arg(long)]
    pub draws: usize,
    /// Each parameter is scaled by a factor drawn uniformly from 1 ± this [%].
    #[arg(long, default_value_t = 10.0)]
    pub spread_pct: f64,
    /// A parameter to draw (repeatable; default: k_p, k_y, k_c_theta, k_c_psi, tau_m).
    #[arg(long = "param")]
    pub params: Vec<String>,
    /// Seed of the draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run only shard i of n (as `dtras sweep --shard`).
    #[arg(long)]
    pub shard: Option<Shard>,
    /// Output CSV.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write histograms of every metric to this folder (montecarlo.svg, .png).
    #[arg(long)]
    pub figures: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// Run the command.
pub fn run(a: MonteCarloArgs) -> anyhow::Result<()> {
    let base = Scenario::load(&a.scenario)
        .with_context(|| format!("loading scenario {}", a.scenario.display()))?;
    let spec = MonteCarloSpec {
        draws: a.draws,
        spread_pct: a.spread_pct,
        params: if a.params.is_empty() {
            DEFAULT_PARAMS.iter().map(|s| (*s).to_string()).collect()
        } else {
            a.params.clone()
        },
        seed: a.seed,
    };
    let plan = montecarlo::plan(&base, &spec)?;
    let (rows, failed) = super::sweep::run_plan(&base, &plan, a.shard, a.jobs)?;
    let shard = a.shard.unwrap_or(Shard::ALL);
    super::write_atomic(&a.out, |w| {
        Ok(sweep::write_csv_shard(w, &plan, &rows, shard)?)
    })?;
    if let Some(dir) = &a.figures {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let columns = sweep::metric_columns(&rows);
        let fig = histograms(
            "montecarlo",
            &format!(
                "Monte-Carlo: {} draws of {} ±{} %",
                rows.len(),
                spec.params.join(", "),
                spec.spread_pct
            ),
            &columns,
            20,
        );
        let style = PublicationStyle::default();
        std::fs::write(dir.join("montecarlo.svg"), publication::svg(&fig, &style)?)?;
        publication::write_png(&fig, &style, &dir.join("montecarlo.png"))?;
    }
    eprintln!(
        "{} draws ({failed} failed) written to {}",
        rows.len(),
        a.out.display()
    );
    Ok(())
}
