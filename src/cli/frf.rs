//! `dtras frf SCENARIO --axis pitch|yaw --out FILE.csv [--figures DIR] [--inject reference|output]
//! [--motor M] [--f0-hz F] [--f1-hz F] [--amplitude A] [--duration-s T] [--start-s T]
//! [--segment-len N] [--overlap F]`: run the scenario with a logarithmic chirp on the
//! simulated rig, write the H1 response, its coherence and the linearised model
//! (`dtras::experiments::frf`), and print a one-screen summary. The scenario's `[chirp]` is
//! the starting point; each option replaces one of its fields. `dtras frf --recording DIR
//! --out FILE.csv` measures a recorded session that ran a chirp (on the rig: the encoders).
//!
//! Must not: compute anything the library does not (the summary only formats `FrfResult`).

use anyhow::Context;
use clap::{Args, ValueEnum};
use dtras::experiments::frf::{self, FrfResult, COHERENCE_THRESHOLD};
use dtras::linear::state_space::natural_frequency_and_damping;
use dtras::scenario::Scenario;
use dtras::trajectory::{Axis, Chirp, Injection, Motor};
use std::path::PathBuf;

/// Axis on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum AxisArg {
    /// θ.
    Pitch,
    /// ψ.
    Yaw,
}

/// Injection point on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum InjectArg {
    /// Added to the reference (value and rate).
    Reference,
    /// Added to one motor's duty after the controller.
    Output,
}

/// Motor on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum MotorArg {
    /// Pitch down motor.
    Down,
    /// Pitch up motor.
    Up,
    /// Yaw left motor.
    Left,
    /// Yaw right motor.
    Right,
}

/// Arguments of `dtras frf`.
#[derive(Args, Debug)]
pub struct FrfArgs {
    /// Scenario TOML (its `[chirp]` is used when it has one); not with `--recording`.
    #[arg(required_unless_present = "recording", conflicts_with = "recording")]
    pub scenario: Option<PathBuf>,
    /// Measure a recorded session (a folder from `dtras sim --record`, `dtras rig --record`
    /// or the app) that ran with a `[chirp]` instead of simulating: the chirp is the
    /// recorded scenario's; the chirp options must not be given.
    #[arg(long, conflicts_with_all = ["axis", "inject", "motor", "f0_hz", "f1_hz", "amplitude", "duration_s", "start_s"])]
    pub recording: Option<PathBuf>,
    /// Also write the Bode figure (magnitude, phase, coherence) as frf.svg and frf.png here.
    #[arg(long)]
    pub figures: Option<PathBuf>,
    /// Axis to excite and measure (default: the scenario chirp's).
    #[arg(long, value_enum)]
    pub axis: Option<AxisArg>,
    /// Output CSV: freq_hz, mag_db, phase_deg, coherence, model_mag_db, model_phase_deg.
    #[arg(long)]
    pub out: PathBuf,
    /// Where the chirp enters (default: the scenario chirp's, else reference).
    #[arg(long, value_enum)]
    pub inject: Option<InjectArg>,
    /// Output chirp: the motor whose duty gets it (default: the axis's down / left motor).
    #[arg(long, value_enum)]
    pub motor: Option<MotorArg>,
    /// Start frequency [Hz] (default 0.1).
    #[arg(long)]
    pub f0_hz: Option<f64>,
    /// End frequency [Hz] (default 10).
    #[arg(long)]
    pub f1_hz: Option<f64>,
    /// Amplitude: [deg] for a reference chirp, [% duty] for an output chirp (default 0.5).
    #[arg(long)]
    pub amplitude: Option<f64>,
    /// Sweep duration [s] (default 60).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Sweep start [s] (default 2).
    #[arg(long)]
    pub start_s: Option<f64>,
    /// Welch segment length [samples] (default: the largest power of two ≤ a quarter of the
    /// sweep's samples).
    #[arg(long)]
    pub segment_len: Option<usize>,
    /// Welch overlap as a fraction of a segment.
    #[arg(long, default_value_t = frf::DEFAULT_OVERLAP)]
    pub overlap: f64,
}

/// The chirp: the scenario's (or defaults), with each given option in place.
fn chirp_from(a: &FrfArgs, sc: &Scenario) -> anyhow::Result<Chirp> {
    let axis = match (a.axis, &sc.file.chirp) {
        (Some(AxisArg::Pitch), _) => Axis::Pitch,
        (Some(AxisArg::Yaw), _) => Axis::Yaw,
        (None, Some(c)) => c.axis,
        (None, None) => anyhow::bail!("the scenario has no [chirp]: give --axis pitch|yaw"),
    };
    let mut c = sc.file.chirp.clone().unwrap_or(Chirp {
        axis,
        inject: Injection::Reference,
        motor: None,
        f0_hz: 0.1,
        f1_hz: 10.0,
        amplitude_deg: Some(0.5),
        amplitude_pct: None,
        duration_s: 60.0,
        start_s: 2.0,
    });
    if c.axis != axis {
        c.axis = axis;
        c.motor = None;
    }
    if let Some(i) = a.inject {
        let inject = match i {
            InjectArg::Reference => Injection::Reference,
            InjectArg::Output => Injection::Output,
        };
        if inject != c.inject {
            // The other injection point's amplitude has other units: start from 0.5 of them.
            c.inject = inject;
            c.amplitude_deg = None;
            c.amplitude_pct = None;
            c.motor = None;
            match inject {
                Injection::Reference => c.amplitude_deg = Some(0.5),
                Injection::Output => c.amplitude_pct = Some(0.5),
            }
        }
    }
    if let Some(m) = a.motor {
        c.motor = Some(match m {
            MotorArg::Down => Motor::Down,
            MotorArg::Up => Motor::Up,
            MotorArg::Left => Motor::Left,
            MotorArg::Right => Motor::Right,
        });
    }
    if let Some(v) = a.amplitude {
        match c.inject {
            Injection::Reference => c.amplitude_deg = Some(v),
            Injection::Output => c.amplitude_pct = Some(v),
        }
    }
    for (slot, v) in [
        (&mut c.f0_hz, a.f0_hz),
        (&mut c.f1_hz, a.f1_hz),
        (&mut c.duration_s, a.duration_s),
        (&mut c.start_s, a.start_s),
    ] {
        if let Some(v) = v {
            *slot = v;
        }
    }
    Ok(c)
}

/// Run the command.
pub fn run(a: FrfArgs) -> anyhow::Result<()> {
    let res = match (&a.recording, &a.scenario) {
        // Its errors name the folder or the file already.
        (Some(dir), _) => frf::measure_session(dir, a.segment_len, a.overlap)?,
        (None, Some(path)) => {
            let base = Scenario::load(path)
                .with_context(|| format!("loading scenario {}", path.display()))?;
            let chirp = chirp_from(&a, &base)?;
            let sc = frf::with_chirp(&base, chirp).context("the chirp")?;
            frf::run(&sc, a.segment_len, a.overlap).with_context(|| {
                format!("measuring the frequency response of {}", path.display())
            })?
        }
        (None, None) => anyhow::bail!("give a SCENARIO or --recording DIR"),
    };
    super::write_atomic(&a.out, |w| Ok(frf::write_csv(w, &res.rows)?))?;
    if let Some(dir) = &a.figures {
        write_figures(dir, &res)?;
    }
    print_summary(&res);
    eprintln!(
        "{} frequencies written to {}",
        res.rows.len(),
        a.out.display()
    );
    Ok(())
}

/// The Bode figure as SVG and 300-dpi PNG (the publication renderer needs the app feature).
#[cfg(feature = "app")]
fn write_figures(dir: &std::path::Path, res: &FrfResult) -> anyhow::Result<()> {
    use dtras::render::publication::{self, PublicationStyle};
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let fig = dtras::figures::bode::figure("frf", res);
    let style = PublicationStyle::default();
    std::fs::write(dir.join("frf.svg"), publication::svg(&fig, &style)?)
        .with_context(|| format!("writing {}", dir.join("frf.svg").display()))?;
    publication::write_png(&fig, &style, &dir.join("frf.png"))?;
    eprintln!(
        "Bode figure written to {}",
        dir.join("frf.{svg,png}").display()
    );
    Ok(())
}

/// Without the app feature there is no renderer: say so instead of ignoring the option.
#[cfg(not(feature = "app"))]
fn write_figures(_dir: &std::path::Path, _res: &FrfResult) -> anyhow::Result<()> {
    anyhow::bail!("--figures needs a build with the `app` feature (the figure renderer)")
}

fn fmt_root(s: nalgebra::Complex<f64>) -> String {
    let (f, z) = natural_frequency_and_damping(s);
    if s.im.abs() < 1e-9 {
        format!("{:>10.4} (real, {:.3} Hz)", s.re, f)
    } else {
        format!(
            "{:>10.4} ± {:.4}j ({:.3} Hz, ζ {:.3})",
            s.re,
            s.im.abs(),
            f,
            z
        )
    }
}

fn print_roots(title: &str, roots: &[nalgebra::Complex<f64>]) {
    let mut r: Vec<_> = roots.iter().filter(|s| s.im >= -1e-9).copied().collect();
    r.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    println!("{title} ({} in all) [rad/s]:", roots.len());
    for s in r {
        println!("  {}", fmt_root(s));
    }
}

fn print_summary(r: &FrfResult) {
    let c = &r.chirp;
    let unit = match c.inject {
        Injection::Reference => "rad/rad",
        Injection::Output => "rad/% duty",
    };
    let op = &r.linearisation.operating_point;
    println!(
        "frequency response: {} chirp on {} ({}), {}–{} Hz over {} s, {} samples at {} Hz, segments of {}",
        c.inject.as_str(),
        if c.axis == Axis::Pitch { "pitch" } else { "yaw" },
        if c.inject == Injection::Output { r.motor.as_str() } else { "reference" },
        c.f0_hz,
        c.f1_hz,
        c.duration_s,
        (c.duration_s * r.fs_hz).round(),
        r.fs_hz,
        r.welch.segment_len
    );
    println!(
        "operating point: θ {:.2}°, ψ {:.2}°, duties down {:.2} up {:.2} left {:.2} right {:.2} %; response in {unit}",
        op.state.theta_rad.to_degrees(),
        op.state.psi_rad.to_degrees(),
        op.duties.down,
        op.duties.up,
        op.duties.left,
        op.duties.right
    );
    print_roots("closed-loop poles (s = ln z / T)", &r.closed_loop_poles);
    print_roots(
        &format!("plant poles, {} duty → angle", r.motor.as_str()),
        &r.plant_poles,
    );
    print_roots("plant zeros", &r.plant_zeros);
    for m in &r.margins {
        let g = &m.margins;
        let gm = g
            .gain_margin_db
            .map_or("none in band (∞)".to_string(), |v| {
                format!(
                    "{v:.2} dB at {:.3} Hz",
                    g.phase_crossover_hz.unwrap_or(f64::NAN)
                )
            });
        let pm = g
            .phase_margin_deg
            .map_or("no gain crossover (∞)".to_string(), |v| {
                format!(
                    "{v:.2}° at {:.3} Hz",
                    g.gain_crossover_hz.unwrap_or(f64::NAN)
                )
            });
        println!(
            "{} loop (broken at the {} duty): gain margin {gm}, phase margin {pm}",
            if m.axis == Axis::Pitch {
                "pitch"
            } else {
                "yaw"
            },
            m.motor.as_str()
        );
    }
    println!(
        "{} of {} frequencies with coherence > {COHERENCE_THRESHOLD}; worst mismatch there {:.3} dB, {:.3}°",
        r.coherent,
        r.rows.len(),
        r.worst_mag_db,
        r.worst_phase_deg
    );
    for n in &r.notes {
        println!("note: {n}");
    }
}
