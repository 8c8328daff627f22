//! `dtras identify --thrust FILE --static FILE --out params.toml` (static: thrust curves,
//! gravity and cable terms, ESC offsets from tables) and `dtras identify --dynamic SESSION…
//! [--params FILE] [--fit NAME,…] [--out FILE.toml] [--overlay FILE.csv]` (dynamic: friction,
//! motor lag, inertia scales, … fitted to recorded sessions; docs/identification.md).

use anyhow::Context;
use clap::Args;
use dtras::experiments::identify::{self, overlay, DynamicFitSpec};
use dtras::model::{identification, ParamSet};
use dtras::record::fit_input;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `dtras identify`.
#[derive(Args, Debug)]
pub struct IdentifyArgs {
    /// Static thrust table (layout of thesis Table 3.2).
    #[arg(long, required_unless_present = "dynamic", conflicts_with = "dynamic")]
    pub thrust: Option<PathBuf>,
    /// Static pitch table (layout of thesis Table 3.4).
    #[arg(
        long = "static",
        required_unless_present = "dynamic",
        conflicts_with = "dynamic"
    )]
    pub static_table: Option<PathBuf>,
    /// Fit the dynamic parameters to these recorded session folders (`dtras sim --record`,
    /// `dtras rig --record`, the app's Record) instead.
    #[arg(long, num_args = 1.., value_name = "SESSION")]
    pub dynamic: Vec<PathBuf>,
    /// With --dynamic: the parameter file to start from; what is not fitted keeps its value
    /// (default: assets/params/default.toml).
    #[arg(long, requires = "dynamic")]
    pub params: Option<PathBuf>,
    /// With --dynamic: the parameters to fit, comma-separated, as the parameter file names them
    /// (`k_p,tau_m,motors.down.esc_zero_duty_pct`; default: k_p, inertia_scale_theta, k_y,
    /// inertia_scale_psi for the axes the sessions move, and tau_m).
    #[arg(long, value_delimiter = ',', requires = "dynamic")]
    pub fit: Vec<String>,
    /// With --dynamic: write the simulated and recorded responses here (CSV).
    #[arg(long, requires = "dynamic")]
    pub overlay: Option<PathBuf>,
    /// Parameter file to write (required for the static fit).
    #[arg(long, required_unless_present = "dynamic")]
    pub out: Option<PathBuf>,
}

/// Run the command.
pub fn run(a: IdentifyArgs) -> anyhow::Result<()> {
    if !a.dynamic.is_empty() {
        return run_dynamic(a);
    }
    let (Some(thrust), Some(stat), Some(out)) = (&a.thrust, &a.static_table, &a.out) else {
        anyhow::bail!("the static fit needs --thrust, --static and --out");
    };
    let id = identification::identify(thrust, stat).context("identification failed")?;
    print!("{}", identification::report(&id));
    let text = id.params.to_toml_string();
    super::write_atomic(out, |w| {
        w.write_all(text.as_bytes())?;
        Ok(())
    })?;
    println!("wrote {}", out.display());
    Ok(())
}

fn run_dynamic(a: IdentifyArgs) -> anyhow::Result<()> {
    let start = a.params.clone().unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/params/default.toml")
    });
    let base = ParamSet::load(&start)
        .with_context(|| format!("loading parameters {}", start.display()))?;
    let recs = a
        .dynamic
        .iter()
        .map(|d| {
            fit_input::recording(d).with_context(|| format!("reading session {}", d.display()))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let spec = DynamicFitSpec {
        fit: a.fit.clone(),
        start_name: start.display().to_string(),
        ..DynamicFitSpec::default()
    };
    // A spinner on stderr (hidden when it is not a terminal): a fit of several sessions runs
    // for minutes.
    let bar = indicatif::ProgressBar::new_spinner();
    let progress = |p: &identify::FitProgress| {
        bar.set_message(format!(
            "fitting {} parameter(s): {} evaluations, best Σr² {:.4e} counts²",
            p.parameters, p.evaluations, p.best_ssr
        ));
        bar.tick();
    };
    let never = std::sync::atomic::AtomicBool::new(false);
    let fit = identify::fit_with_progress(&recs, &base, &spec, &progress, &never);
    bar.finish_and_clear();
    let fit = fit.context("dynamic identification failed")?;
    print!("{}", identify::outcome::report(&fit));
    if let Some(path) = &a.overlay {
        super::write_atomic(path, |w| Ok(overlay::write_overlay_csv(w, &fit.overlay)?))?;
        println!("wrote {}", path.display());
    }
    if let Some(out) = &a.out {
        let text = fit.params.to_toml_string();
        super::write_atomic(out, |w| {
            w.write_all(text.as_bytes())?;
            Ok(())
        })?;
        println!("wrote {}", out.display());
    }
    Ok(())
}
