//! `dtras replay LOG.csv --estimator NAME [--q a,b,c,d] [--r a,b,c,d] [--scenario S] --out est.csv`,
//! or `dtras replay SESSION_DIR --estimator NAME …` for a recorded session folder (its scenario,
//! rate, start state and events set the replay up as the loop ran).

use anyhow::{bail, Context};
use clap::Args;
use dtras::estimation::{self, EstimatorContext, EstimatorKind, EstimatorSection};
use dtras::model::{Model, ParamSet, RigState};
use dtras::scenario::Scenario;
use dtras::sensors::{EncoderConfig, ImuConfig};
use dtras::sim::replay::{self, context_from_scenario};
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
    /// Estimate CSV to write.
    #[arg(long)]
    pub out: Option<PathBuf>,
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
    if a.log.is_dir() {
        return run_session(&a);
    }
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
    set_q_r(&mut section, &a)?;
    section
        .validate()
        .map_err(|e| anyhow::anyhow!("{}", e.within("estimator")))?;
    let mut est = estimation::build(&section, &ctx).context("building the estimator")?;
    est.reset(&ctx.x0);
    let out = replay::replay(&log, est.as_mut(), dt_s, &ctx.encoders);
    report(&a, est.kind().as_str(), &out)
}

/// A session folder: set up from its own files (`--scenario` is not needed).
fn run_session(a: &ReplayArgs) -> anyhow::Result<()> {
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
    let mut setup = s.replay_setup(a.estimator)?;
    set_q_r(&mut setup.section, a)?;
    setup
        .section
        .validate()
        .map_err(|e| anyhow::anyhow!("{}", e.within("estimator")))?;
    let out = replay::reestimate(&data.log, &setup).context("building the estimator")?;
    report(a, a.estimator.as_str(), &out)
}

fn report(a: &ReplayArgs, name: &str, out: &replay::ReplayOutput) -> anyhow::Result<()> {
    if let Some(path) = &a.out {
        super::write_atomic(path, |w| {
            replay::write_estimates_csv(w, out)?;
            Ok(())
        })?;
        eprintln!(
            "wrote {} estimates to {}",
            out.estimates.len(),
            path.display()
        );
    }
    let rejected = out.estimates.last().map(|e| e.rejected_count).unwrap_or(0);
    let json = serde_json::json!({
        "log": a.log.display().to_string(),
        "estimator": name,
        "ticks": out.estimates.len(),
        "rejected": rejected,
        "rms_vs_truth": out.rms_vs_truth.map(|r| serde_json::json!({
            "theta_deg": r[0], "theta_rate_dps": r[1], "psi_deg": r[2], "psi_rate_dps": r[3],
        })),
        "rms_vs_encoder": {
            "theta_deg": out.rms_vs_encoder_deg[0],
            "psi_deg": out.rms_vs_encoder_deg[1],
        },
    });
    println!("{}", serde_json::to_string_pretty(&json)?);
    Ok(())
}
