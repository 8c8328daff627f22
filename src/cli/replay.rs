//! `dtras replay LOG.csv --estimator NAME [--q a,b,c,d] [--r a,b,c,d] [--scenario S] --out est.csv`,
//! or `dtras replay SESSION_DIR --estimator NAME …` for a recorded session folder (its scenario,
//! rate, start state and events set the replay up as the loop ran).
//!
//! Q and R from data (docs/consistency.md): `--consistency [--consistency-out FILE.csv]`
//! judges the filter's innovations (NIS against its χ² bounds, ±2σ shares, verdicts);
//! `--fit-qr [--fit-q | --fit-entries r_theta,…] [--fit-out FILE.toml]` fits R (and Q) by
//! maximum innovation likelihood and writes the fitted `[estimator]` table.

use anyhow::{bail, Context};
use clap::Args;
use dtras::estimation::consistency::{
    self, ChiSquareBounds, ConsistencyConfig, ConsistencyReport, CHANNEL_KEYS, CHANNEL_LABELS,
};
use dtras::estimation::{EstimatorContext, EstimatorKind, EstimatorSection};
use dtras::experiments::qr_fit::{self, NoiseEntry, QrFit, QrFitSpec};
use dtras::model::{Model, ParamSet, RigState};
use dtras::scenario::Scenario;
use dtras::sensors::{EncoderConfig, ImuConfig};
use dtras::sim::replay::{self, context_from_scenario, ReplayOptions, ReplaySetup, TelemetryLog};
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `dtras replay`.
#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// Telemetry CSV (as written by `dtras sim --out`), or a recorded session folder.
    pub log: PathBuf,
    /// Estimator to run: truth, complementary, kf, ekf, ukf.
    #[arg(long)]
    pub estimator: EstimatorKind,
    /// Diagonal of Q [deg², (deg/s)², deg², (deg/s)²] per IMU period, e.g. 1e-4,1e-4,1e-4,1e-4.
    #[arg(long, value_parser = parse_diag)]
    pub q: Option<[f64; 4]>,
    /// Diagonal of R [deg², (deg/s)², deg², (deg/s)²], e.g. 0.02,0.5,0.03,0.6.
    #[arg(long, value_parser = parse_diag)]
    pub r: Option<[f64; 4]>,
    /// Scenario the log was recorded with (model, IMU calibration and rate, control rate,
    /// initial state, estimator settings). Without it: default parameters and IMU settings.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Estimate CSV to write (the replay with the settings given, before any --fit-qr).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Judge the Kalman filter's innovations: NIS against its χ² bounds, ±2σ shares, a verdict
    /// per channel and overall (kf, ekf, ukf; docs/consistency.md).
    #[arg(long)]
    pub consistency: bool,
    /// Write one row per measurement update (t_s, nis, nis_lo, nis_hi, the window mean and its
    /// bounds, y_*, two_sigma_*, accepted; degrees) to this CSV; implies --consistency. With
    /// --fit-qr the rows are the fitted filter's.
    #[arg(long, value_name = "FILE.csv")]
    pub consistency_out: Option<PathBuf>,
    /// Updates in the averaged-NIS window, also the N the run's mean NIS is judged as.
    #[arg(long, default_value_t = consistency::DEFAULT_WINDOW)]
    pub window: usize,
    /// Two-sided confidence of the χ² bounds.
    #[arg(long, default_value_t = consistency::DEFAULT_CONFIDENCE)]
    pub confidence: f64,
    /// Fit R's diagonal to the log by maximum innovation likelihood (Nelder–Mead over
    /// ln-scaled entries, each replay as above); prints before/after values and statistics.
    #[arg(long)]
    pub fit_qr: bool,
    /// With --fit-qr: fit Q's diagonal too (Q and R trade off: see docs/consistency.md).
    #[arg(long, requires = "fit_qr")]
    pub fit_q: bool,
    /// With --fit-qr: fit exactly these entries, comma-separated (r_theta, r_theta_rate, r_psi,
    /// r_psi_rate, q_theta, q_theta_rate, q_psi, q_psi_rate).
    #[arg(
        long,
        requires = "fit_qr",
        conflicts_with = "fit_q",
        value_delimiter = ','
    )]
    pub fit_entries: Option<Vec<NoiseEntry>>,
    /// With --fit-qr: most Nelder–Mead iterations.
    #[arg(long, default_value_t = qr_fit::DEFAULT_MAX_ITERS)]
    pub max_iters: u64,
    /// With --fit-qr: write the fitted `[estimator]` table (TOML) here, to paste over the
    /// scenario's `[estimator]` (as `dtras tune --out` does for `[controller]`).
    #[arg(long, requires = "fit_qr", value_name = "FILE.toml")]
    pub fit_out: Option<PathBuf>,
}

fn parse_diag(s: &str) -> Result<[f64; 4], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{p}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [a, b, c, d] if v.iter().all(|x| x.is_finite()) => Ok([*a, *b, *c, *d]),
        _ => Err(format!("need four finite numbers a,b,c,d, got `{s}`")),
    }
}

/// Apply `--q`/`--r` to an estimator section.
fn set_q_r(section: &mut EstimatorSection, a: &ReplayArgs) -> anyhow::Result<()> {
    if a.q.is_some() || a.r.is_some() {
        let Some(k) = section.kalman_mut() else {
            bail!("--q and --r apply to kf, ekf and ukf only");
        };
        if let Some(q) = a.q {
            k.q_diag_deg2 = q;
        }
        if let Some(r) = a.r {
            k.r_diag_deg2 = r;
        }
    }
    Ok(())
}

/// Run the command.
pub fn run(a: ReplayArgs) -> anyhow::Result<()> {
    let (log, mut setup) = if a.log.is_dir() {
        session_setup(&a)?
    } else {
        csv_setup(&a)?
    };
    set_q_r(&mut setup.section, &a)?;
    setup
        .section
        .validate()
        .map_err(|e| anyhow::anyhow!("{}", e.within("estimator")))?;
    let cfg = ConsistencyConfig {
        confidence: a.confidence,
        window: a.window,
    };
    if a.consistency || a.consistency_out.is_some() || a.fit_qr {
        if setup.section.kalman().is_none() {
            bail!(
                "{}",
                qr_fit::QrFitError::NotKalman {
                    kind: a.estimator.as_str()
                }
            );
        }
        cfg.validate().context("--window / --confidence")?;
    }
    let out = replay::reestimate(&log, &setup).context("building the estimator")?;
    if let Some(path) = &a.out {
        super::write_atomic(path, |w| {
            replay::write_estimates_csv(w, &out)?;
            Ok(())
        })?;
        eprintln!(
            "wrote {} estimates to {}",
            out.estimates.len(),
            path.display()
        );
    }
    let mut json = summary_json(&a, &out);
    let judged = if a.fit_qr {
        let fit = run_fit(&a, &log, &setup, cfg)?;
        json["fit"] = fit_json(&fit);
        json["consistency"] = json!({
            "before": report_json(&fit.before),
            "after": report_json(&fit.after),
        });
        Some(fit.after)
    } else if a.consistency || a.consistency_out.is_some() {
        let r = consistency::analyse(out.updates(), &cfg)
            .with_context(|| format!("judging the innovations of {}", a.log.display()))?;
        print_report("consistency", &r);
        json["consistency"] = report_json(&r);
        Some(r)
    } else {
        None
    };
    if let (Some(path), Some(r)) = (&a.consistency_out, &judged) {
        super::write_atomic(path, |w| {
            consistency::write_csv(w, r)?;
            Ok(())
        })?;
        eprintln!("wrote {} updates to {}", r.points.len(), path.display());
    }
    println!("{}", serde_json::to_string_pretty(&json)?);
    Ok(())
}

/// A CSV log: set up from `--scenario`, or from the defaults and the log's first row.
fn csv_setup(a: &ReplayArgs) -> anyhow::Result<(TelemetryLog, ReplaySetup)> {
    let log =
        replay::read_log(&a.log).with_context(|| format!("reading log {}", a.log.display()))?;
    let (mut section, ctx, dt_s) = match &a.scenario {
        Some(p) => {
            let sc =
                Scenario::load(p).with_context(|| format!("loading scenario {}", p.display()))?;
            let ctx = context_from_scenario(&sc);
            (
                sc.file.estimator.clone(),
                ctx,
                Some(1.0 / sc.file.rates.control_hz),
            )
        }
        None => {
            let path = super::params::default_params_path();
            let params = ParamSet::load(&path)
                .with_context(|| format!("loading parameters {}", path.display()))?;
            let first = &log.rows[0];
            let encoders = EncoderConfig::default();
            let x0 = first.truth.unwrap_or_else(|| {
                let (th, ps) = encoders.angles_rad(&first.encoders);
                RigState {
                    theta_rad: th,
                    psi_rad: ps,
                    ..Default::default()
                }
            });
            let ctx = EstimatorContext {
                model: Model::from_params(&params, false),
                imu: ImuConfig::default(),
                imu_rate_hz: dtras::scenario::Rates::default().imu_hz,
                encoders,
                x0,
                fused_noise: dtras::estimation::FusedNoise::default(),
            };
            (EstimatorSection::default(), ctx, None)
        }
    };
    section.kind = a.estimator;
    let setup = ReplaySetup {
        section,
        ctx,
        options: ReplayOptions {
            dt_s,
            ..Default::default()
        },
        pre_roll: None,
    };
    Ok((log, setup))
}

/// A session folder: set up from its own files (`--scenario` is not needed).
fn session_setup(a: &ReplayArgs) -> anyhow::Result<(TelemetryLog, ReplaySetup)> {
    if a.scenario.is_some() {
        bail!("--scenario is for a CSV log; a session folder has its scenario.toml");
    }
    let s = dtras::record::Session::open(&a.log)?;
    let data = s.read_data()?;
    if let Some(line) = data.cut_line {
        eprintln!(
            "{}:{line}: last line cut off (interrupted recording); left out",
            s.telemetry_path().display()
        );
    }
    let setup = s.replay_setup(a.estimator)?;
    Ok((data.log, setup))
}

fn summary_json(a: &ReplayArgs, out: &replay::ReplayOutput) -> serde_json::Value {
    let rejected = out.estimates.last().map(|e| e.rejected_count).unwrap_or(0);
    json!({
        "log": a.log.display().to_string(),
        "estimator": a.estimator.as_str(),
        "ticks": out.estimates.len(),
        "rejected": rejected,
        "rms_vs_truth": out.rms_vs_truth.map(|r| json!({
            "theta_deg": r[0], "theta_rate_dps": r[1], "psi_deg": r[2], "psi_rate_dps": r[3],
        })),
        "rms_vs_encoder": {
            "theta_deg": out.rms_vs_encoder_deg[0],
            "psi_deg": out.rms_vs_encoder_deg[1],
        },
    })
}

/// Run the fit and print its table and the before/after statistics (stderr).
fn run_fit(
    a: &ReplayArgs,
    log: &TelemetryLog,
    setup: &ReplaySetup,
    cfg: ConsistencyConfig,
) -> anyhow::Result<QrFit> {
    let mut spec = if a.fit_q {
        QrFitSpec::with_q()
    } else {
        QrFitSpec::default()
    };
    if let Some(e) = &a.fit_entries {
        spec.entries.clone_from(e);
    }
    spec.max_iters = a.max_iters;
    spec.consistency = cfg;
    let t0 = std::time::Instant::now();
    let fit = qr_fit::fit_qr(log, setup, &spec)
        .with_context(|| format!("fitting Q/R to {}", a.log.display()))?;
    let secs = t0.elapsed().as_secs_f64();
    eprintln!("| entry | unit | before | fitted | ±1σ (factor) |\n|---|---|---|---|---|");
    for e in &fit.entries {
        let sd = match (e.ln_std, e.at_bound) {
            (_, true) => "at the search bound: not identifiable here".to_string(),
            (Some(s), false) if e.identified() => format!("×/÷ {:.3}", s.exp()),
            (Some(s), false) => format!("×/÷ {:.3} (weakly identified)", s.exp()),
            (None, false) => "flat likelihood: not identifiable here".to_string(),
        };
        eprintln!(
            "| {} | {} | {:.6} | {:.6} | {sd} |",
            e.entry.label(),
            e.entry.unit(),
            e.initial,
            e.fitted
        );
    }
    let per = |v: f64| v / fit.updates.max(1) as f64;
    eprintln!(
        "\ninnovation NLL over {} updates: {:.2} → {:.2} ({:+.4} per update; {} replays, {secs:.1} s)",
        fit.updates,
        fit.nll_initial,
        fit.nll_fitted,
        per(fit.nll_fitted - fit.nll_initial),
        fit.evaluations
    );
    print_report("before", &fit.before);
    print_report("after", &fit.after);
    let k = &fit.fitted;
    let list = |v: &[f64; 4]| {
        v.iter()
            .map(|x| format!("{x:.6e}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    eprintln!(
        "re-run with: --q {} --r {}",
        list(&k.q_diag_deg2),
        list(&k.r_diag_deg2)
    );
    if let Some(path) = &a.fit_out {
        let mut section = setup.section.clone();
        if let Some(kc) = section.kalman_mut() {
            *kc = fit.fitted.clone();
        }
        let mut t = toml::map::Map::new();
        t.insert(
            "estimator".into(),
            toml::Value::try_from(&section).context("serialising the estimator")?,
        );
        let text = format!(
            "# Fitted by `dtras replay {} --estimator {} --fit-qr` (maximum innovation likelihood \
             over {} updates; entries {}): paste over the scenario's [estimator].\n{}",
            a.log.display(),
            a.estimator.as_str(),
            fit.updates,
            spec.entries
                .iter()
                .map(NoiseEntry::key)
                .collect::<Vec<_>>()
                .join(", "),
            toml::to_string(&toml::Value::Table(t)).context("serialising the estimator")?
        );
        super::write_atomic(path, |w| {
            use std::io::Write;
            w.write_all(text.as_bytes())?;
            Ok(())
        })?;
        eprintln!("wrote the fitted [estimator] table to {}", path.display());
    }
    Ok(fit)
}

/// The statistics for people (stderr; degrees).
fn print_report(title: &str, r: &ConsistencyReport) {
    let b = |x: &ChiSquareBounds| format!("[{:.3}, {:.3}]", x.lo, x.hi);
    eprintln!(
        "\n{title}: {} over {} updates (NIS mean {:.3}, m = {}; bounds of a {}-update mean {}; \
         strict bounds over all {})",
        r.verdict,
        r.updates,
        r.mean_nis,
        r.dim,
        r.judged_over,
        b(&r.mean_bounds),
        b(&r.strict_mean_bounds),
    );
    eprintln!(
        "  NIS outside {} per update: {:.1} % (expected {:.1} %); window means outside their \
         bounds: {:.1} %",
        b(&r.nis_bounds),
        100.0 * r.outside_fraction,
        100.0 * (1.0 - r.config.confidence),
        100.0 * r.window_outside_fraction
    );
    eprintln!(
        "  | channel | mean (y/σ)² | bounds | outside ±2σ | RMS y | RMS σ | lag-1 corr. | verdict |"
    );
    for (i, c) in r.channels.iter().enumerate() {
        let u = if i % 2 == 0 { "°" } else { "°/s" };
        eprintln!(
            "  | {} | {:.3} | {} | {:.1} % | {:.4} {u} | {:.4} {u} | {:.2} | {} |",
            CHANNEL_LABELS[i],
            c.mean_normalised_sq,
            b(&c.bounds),
            100.0 * c.outside_two_sigma,
            c.rms_innovation.to_degrees(),
            c.rms_predicted_std.to_degrees(),
            c.lag1_autocorrelation,
            c.verdict
        );
    }
}

fn report_json(r: &ConsistencyReport) -> serde_json::Value {
    let b = |x: &ChiSquareBounds| json!([x.lo, x.hi]);
    let mut channels = serde_json::Map::new();
    for (i, c) in r.channels.iter().enumerate() {
        let unit = if i % 2 == 0 { "deg" } else { "dps" };
        let mut v = json!({
            "mean_normalised_sq": c.mean_normalised_sq,
            "bounds": b(&c.bounds),
            "outside_two_sigma": c.outside_two_sigma,
            "lag1_autocorrelation": c.lag1_autocorrelation,
            "verdict": c.verdict.as_str(),
        });
        v[format!("rms_innovation_{unit}")] = json!(c.rms_innovation.to_degrees());
        v[format!("rms_predicted_std_{unit}")] = json!(c.rms_predicted_std.to_degrees());
        channels.insert(CHANNEL_KEYS[i].into(), v);
    }
    json!({
        "updates": r.updates,
        "skipped": r.skipped,
        "refused": r.refused,
        "confidence": r.config.confidence,
        "window": r.config.window,
        "mean_nis": r.mean_nis,
        "nis_bounds": b(&r.nis_bounds),
        "outside_fraction": r.outside_fraction,
        "above_fraction": r.above_fraction,
        "below_fraction": r.below_fraction,
        "judged_over": r.judged_over,
        "mean_bounds": b(&r.mean_bounds),
        "strict_mean_bounds": b(&r.strict_mean_bounds),
        "strictly_consistent": r.strictly_consistent(),
        "window_outside_fraction": r.window_outside_fraction,
        "verdict": r.verdict.as_str(),
        "nll": r.nll,
        "channels": channels,
    })
}

fn fit_json(f: &QrFit) -> serde_json::Value {
    let entries: Vec<serde_json::Value> = f
        .entries
        .iter()
        .map(|e| {
            json!({
                "entry": e.entry.key(),
                "field": e.entry.field(),
                "unit": e.entry.unit(),
                "initial": e.initial,
                "fitted": e.fitted,
                "ln_std": e.ln_std,
                "at_bound": e.at_bound,
                "identified": e.identified(),
            })
        })
        .collect();
    json!({
        "entries": entries,
        "q_diag_deg2": f.fitted.q_diag_deg2,
        "r_diag_deg2": f.fitted.r_diag_deg2,
        "nll_initial": f.nll_initial,
        "nll_fitted": f.nll_fitted,
        "updates": f.updates,
        "evaluations": f.evaluations,
    })
}
