//! `dtras sweep SCENARIO (--grid "PATH=v1,v2,…")… | --random N --vary "PATH=lo..hi"…
//! [--seed S] --out FILE.csv`: runs variations of a scenario in parallel on all cores
//! (rayon) with a progress bar and writes one CSV row of metrics per run. Path syntax and
//! semantics: `dtras::experiments::sweep` (docs/control.md).
//!
//! Every varied path is checked against the scenario before the first run: an unknown path
//! fails at once (non-zero exit, one line). A run whose values are out of range, or that
//! fails while running, gets its reason in the CSV's `error` column and the others go on.

use anyhow::{bail, Context};
use clap::Args;
use dtras::experiments::shard::Shard;
use dtras::experiments::sweep::{self, SweepPlan};
use dtras::scenario::Scenario;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// Arguments of `dtras sweep`.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// Base scenario TOML.
    pub scenario: PathBuf,
    /// Grid axis `PATH=v1,v2,…` (repeatable; all combinations run).
    #[arg(long)]
    pub grid: Vec<String>,
    /// Number of random runs (with --vary).
    #[arg(long)]
    pub random: Option<usize>,
    /// Random variation `PATH=lo..hi` or `PATH=v1,v2,…` (repeatable; with --random).
    #[arg(long)]
    pub vary: Vec<String>,
    /// Seed of the random draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output CSV.
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run only shard i of n (i from 1): a contiguous block of the runs, each with its global
    /// index and settings; only shard 1 writes the header, so the shards' CSVs concatenated
    /// in order are the unsharded CSV (docs/scaling.md).
    #[arg(long)]
    pub shard: Option<Shard>,
}

fn plan(a: &SweepArgs) -> anyhow::Result<SweepPlan> {
    Ok(match (a.random, a.grid.is_empty()) {
        (Some(_), false) => bail!("use either --grid or --random/--vary, not both"),
        (None, true) => {
            bail!("nothing to vary: give --grid PATH=v1,v2 or --random N --vary PATH=lo..hi")
        }
        (None, false) => SweepPlan::grid(&a.grid)?,
        (Some(_), true) if a.vary.is_empty() => {
            bail!("--random needs at least one --vary PATH=lo..hi")
        }
        (Some(n), true) => SweepPlan::random(n, &a.vary, a.seed)?,
    })
}

/// Run the command.
pub fn run(a: SweepArgs) -> anyhow::Result<()> {
    let base = Scenario::load(&a.scenario)
        .with_context(|| format!("loading scenario {}", a.scenario.display()))?;
    let plan = plan(&a)?;
    let (rows, failed) = run_plan(&base, &plan, a.shard, a.jobs)?;
    let shard = a.shard.unwrap_or(Shard::ALL);
    super::write_atomic(&a.out, |w| {
        Ok(sweep::write_csv_shard(w, &plan, &rows, shard)?)
    })?;
    eprintln!(
        "{} runs ({failed} failed) written to {}",
        rows.len(),
        a.out.display()
    );
    Ok(())
}

/// A pool of `jobs` worker threads (default: all cores) for the batch commands.
pub fn worker_pool(jobs: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        b = b.num_threads(j.max(1));
    }
    b.build().context("starting worker threads")
}

/// Check the plan's paths, then run this shard's part of it on `jobs` threads with a progress
/// bar: the rows and how many failed (shared with `dtras montecarlo`).
pub fn run_plan(
    base: &Scenario,
    plan: &SweepPlan,
    shard: Option<Shard>,
    jobs: Option<usize>,
) -> anyhow::Result<(Vec<sweep::SweepRow>, usize)> {
    sweep::check_paths(base, plan)?;
    let range = shard.unwrap_or(Shard::ALL).range(plan.runs.len());
    let part = SweepPlan {
        paths: plan.paths.clone(),
        runs: plan.runs[range].to_vec(),
    };
    let scenarios = sweep::variants(base, &part);
    let pool = worker_pool(jobs)?;
    let pb = ProgressBar::new(scenarios.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let rows = pool.install(|| sweep::run_all(&scenarios, || pb.inc(1)));
    pb.finish_and_clear();
    let failed = rows.iter().filter(|r| r.is_err()).count();
    Ok((rows, failed))
}
