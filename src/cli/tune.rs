//! `dtras tune SCENARIO --controller cfsf|pid|lqr|fuzzy [--draws N] [--spread-pct P]
//! [--seed S] [--max-iters K] [--fresh-draws M] [--out FILE.toml]`: Nelder–Mead on the
//! controller's gains, robust over Monte-Carlo draws of the model
//! (`dtras::experiments::tune`); prints each gain before and after, the robust costs and the
//! share of fresh draws the tuned gains win, and writes the tuned `[controller]` table.
//!
//! `dtras tune SCENARIO --controller C --evaluate TUNED.toml --csv FILE.csv [--shard i/n]`
//! runs only the before/after check of a tuned table (as `--out` wrote it) on the fresh
//! draws, or one shard of them (docs/scaling.md): one row per draw, the shards' files
//! concatenate to the unsharded one.

use anyhow::Context;
use clap::Args;
use dtras::control::ControllerKind;
use dtras::control::ControllerSection;
use dtras::experiments::shard::Shard;
use dtras::experiments::tune::{self, TuneSpec};
use dtras::scenario::{OverrideValue, Scenario};
use std::path::PathBuf;

/// Arguments of `dtras tune`.
#[derive(Args, Debug)]
pub struct TuneArgs {
    /// Scenario TOML (its trajectories are the steps the cost measures).
    pub scenario: PathBuf,
    /// Controller to tune: cfsf, pid, lqr or fuzzy.
    #[arg(long)]
    pub controller: String,
    /// Monte-Carlo draws per evaluation.
    #[arg(long, default_value_t = 20)]
    pub draws: usize,
    /// Parameter spread of the draws [± %].
    #[arg(long, default_value_t = 10.0)]
    pub spread_pct: f64,
    /// Seed of the draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Most Nelder–Mead iterations.
    #[arg(long, default_value_t = 40)]
    pub max_iters: u64,
    /// Fresh draws for the before/after comparison.
    #[arg(long, default_value_t = 50)]
    pub fresh_draws: usize,
    /// Write the tuned `[controller]` table (TOML) here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Do not search: compare the `[controller]` table of this file (as `--out` writes it)
    /// with the scenario's gains on the fresh draws, writing `--csv`.
    #[arg(long, requires = "csv")]
    pub evaluate: Option<PathBuf>,
    /// With `--evaluate`: the per-draw costs (run, factors, seed, cost_before, cost_after).
    #[arg(long, requires = "evaluate")]
    pub csv: Option<PathBuf>,
    /// With `--evaluate`: check only shard i of n of the fresh draws (as `dtras sweep`).
    #[arg(long, requires = "evaluate")]
    pub shard: Option<Shard>,
}

/// Run the command.
pub fn run(a: TuneArgs) -> anyhow::Result<()> {
    let base = Scenario::load(&a.scenario)
        .with_context(|| format!("loading scenario {}", a.scenario.display()))?;
    let controller = match a.controller.as_str() {
        "cfsf" => ControllerKind::Cfsf,
        "pid" => ControllerKind::Pid,
        "lqr" => ControllerKind::Lqr,
        "fuzzy" => ControllerKind::Fuzzy,
        other => anyhow::bail!("--controller `{other}`: expected cfsf, pid, lqr or fuzzy"),
    };
    if a.draws == 0 || a.fresh_draws == 0 {
        anyhow::bail!("--draws and --fresh-draws must be at least 1");
    }
    let spec = TuneSpec {
        controller,
        draws: a.draws,
        spread_pct: a.spread_pct,
        seed: a.seed,
        max_iters: a.max_iters,
        fresh_draws: a.fresh_draws,
    };
    let pool = super::sweep::worker_pool(a.jobs)?;
    if let (Some(file), Some(csv)) = (&a.evaluate, &a.csv) {
        return evaluate(
            &base,
            &spec,
            file,
            csv,
            a.shard.unwrap_or(Shard::ALL),
            &pool,
        );
    }
    let t0 = std::time::Instant::now();
    let r = pool.install(|| tune::tune(&base, &spec))?;
    let secs = t0.elapsed().as_secs_f64();
    println!("| gain | before | tuned |\n|---|---|---|");
    for ((p, b), t) in r.paths.iter().zip(&r.initial).zip(&r.tuned) {
        println!("| {p} | {b:.4} | {t:.4} |");
    }
    println!(
        "\nrobust cost over {} draws (±{} %): {:.4} → {:.4} ({} evaluations, {secs:.1} s)\n\
         tuned gains cost less on {:.0} % of {} fresh draws",
        a.draws,
        a.spread_pct,
        r.cost_initial,
        r.cost_tuned,
        r.evaluations,
        100.0 * r.fresh_beaten_share,
        r.fresh_draws
    );
    if let Some(out) = &a.out {
        let mut sc = base.clone();
        sc.file.controller.kind = controller;
        for (p, g) in r.paths.iter().zip(&r.tuned) {
            sc = sc.with_override(p, &OverrideValue::Float(*g))?;
        }
        let mut t = toml::map::Map::new();
        t.insert(
            "controller".into(),
            toml::Value::try_from(&sc.file.controller).context("serialising the controller")?,
        );
        let text = format!(
            "# Tuned by `dtras tune` ({} draws, ±{} %): paste over the scenario's [controller].\n{}",
            a.draws,
            a.spread_pct,
            toml::to_string(&toml::Value::Table(t)).context("serialising the controller")?
        );
        std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}

/// `--evaluate`: the tuned table's gains against the scenario's on (a shard of) the fresh draws.
fn evaluate(
    base: &Scenario,
    spec: &TuneSpec,
    file: &std::path::Path,
    csv: &std::path::Path,
    shard: Shard,
    pool: &rayon::ThreadPool,
) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    #[derive(serde::Deserialize)]
    struct Tuned {
        controller: ControllerSection,
    }
    let tuned: Tuned = toml::from_str(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}: {}",
            file.display(),
            e.to_string().trim_end().replace('\n', " ")
        )
    })?;
    if tuned.controller.kind != spec.controller {
        anyhow::bail!(
            "{}: its controller is {}, not the --controller {}",
            file.display(),
            tuned.controller.kind.as_str(),
            spec.controller.as_str()
        );
    }
    let mut sc = base.clone();
    sc.file.controller = tuned.controller;
    sc.file
        .validate()
        .with_context(|| format!("{}: the tuned [controller]", file.display()))?;
    let paths = tune::gain_paths(spec.controller);
    let gains = tune::current_gains(&sc, &paths)?;
    let (plan, rows) = pool.install(|| tune::evaluate(base, spec, &gains, shard))?;
    let mut out = Vec::new();
    tune::write_evaluation_csv(&mut out, &plan, &rows, shard)?;
    std::fs::write(csv, out).with_context(|| format!("writing {}", csv.display()))?;
    let beaten = rows.iter().filter(|r| r.cost_after < r.cost_before).count();
    println!(
        "tuned gains cost less on {beaten} of {} fresh draws (shard {}/{})",
        rows.len(),
        shard.index,
        shard.count
    );
    Ok(())
}
