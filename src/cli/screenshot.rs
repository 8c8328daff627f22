//! `dtras screenshot --scenario S --at T --view rig|fuzzy --size WxH --out FILE.png`: run a
//! scenario to time T with the core simulation and render one view off-screen to a PNG.

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use dtras::render::mesh::RigGeometry;
use dtras::render::{
    rig_view_ui, surface_view_ui, FuzzySurface, OffscreenRenderer, OperatingPoint, RigPose,
    RigViewState, SurfaceViewState,
};
use dtras::scenario::Scenario;
use dtras::sim::Simulation;
use std::path::PathBuf;

/// Which view to render.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum View {
    /// The whole app window (wired once the app lands).
    App,
    /// The 3D rig.
    Rig,
    /// The plots panel (wired once the app lands).
    Plots,
    /// The fuzzy control surfaces of one axis.
    Fuzzy,
}

/// Axis of the fuzzy view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FuzzyAxis {
    /// Pitch FLCs (down / up motor).
    Pitch,
    /// Yaw FLCs (left / right motor).
    Yaw,
}

/// Arguments of `dtras screenshot`.
#[derive(Args, Debug)]
pub struct ScreenshotArgs {
    /// Scenario TOML file.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Simulated time to render [s].
    #[arg(long, default_value_t = 3.0)]
    pub at: f64,
    /// View to render.
    #[arg(long, value_enum, default_value_t = View::Rig)]
    pub view: View,
    /// Image size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "1600x1000", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Pixels per point (UI scale).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f32,
    /// Axis of the fuzzy view.
    #[arg(long, value_enum, default_value_t = FuzzyAxis::Pitch)]
    pub axis: FuzzyAxis,
    /// PNG file to write.
    #[arg(long)]
    pub out: PathBuf,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X', '×'])
        .ok_or_else(|| format!("`{s}` is not WIDTHxHEIGHT"))?;
    let p = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|n| (16..=8192).contains(n))
            .ok_or_else(|| format!("`{v}` is not a size in 16…8192 px"))
    };
    Ok((p(w)?, p(h)?))
}

/// Run the command.
pub fn run(a: ScreenshotArgs) -> anyhow::Result<()> {
    if matches!(a.view, View::App | View::Plots) {
        bail!(
            "view `{}` is drawn by the app and is not wired to `dtras screenshot` yet; \
             use --view rig or --view fuzzy",
            if a.view == View::App { "app" } else { "plots" }
        );
    }
    if !(a.at.is_finite() && a.at >= 0.0) {
        bail!("--at must be a time ≥ 0 s, got {}", a.at);
    }
    let sc = Scenario::load(&a.scenario)
        .with_context(|| format!("loading scenario {}", a.scenario.display()))?;
    let mut sim = Simulation::new(&sc)
        .with_context(|| format!("building simulation of {}", a.scenario.display()))?;
    let mut rig = RigViewState::with_geometry(RigGeometry::from_params(&sc.params));
    let mut last = None;
    while !sim.finished() {
        let r = sim.step();
        let done = r.t_s >= a.at;
        if r.t_s >= a.at - 2.0 {
            rig.record(&RigPose::from_record(&r));
        }
        last = Some(r);
        if done {
            break;
        }
    }
    let Some(rec) = last else {
        bail!("scenario {} produced no records", a.scenario.display());
    };
    if rec.t_s + 1e-9 < a.at {
        eprintln!(
            "note: scenario ends at {:.3} s, rendering its last tick instead of {:.3} s",
            rec.t_s, a.at
        );
    }
    let mut renderer = OffscreenRenderer::new().context("creating the off-screen renderer")?;
    let (w, h) = a.size;
    let image = match a.view {
        View::Rig => {
            let pose = RigPose::from_record(&rec);
            renderer.render(w, h, a.scale, 2, |ui| {
                rig_view_ui(ui, &pose, &mut rig);
            })?
        }
        _ => {
            // The thesis rule tables through the controller's own inference.
            let (surface, e, edot) = match a.axis {
                FuzzyAxis::Pitch => (
                    FuzzySurface::thesis_pitch(61),
                    rec.reference.theta_rad - rec.truth.theta_rad,
                    rec.reference.theta_rate_rad_s - rec.truth.theta_rate_rad_s,
                ),
                FuzzyAxis::Yaw => (
                    FuzzySurface::thesis_yaw(61),
                    rec.reference.psi_rad - rec.truth.psi_rad,
                    rec.reference.psi_rate_rad_s - rec.truth.psi_rate_rad_s,
                ),
            };
            let op = OperatingPoint {
                e_deg: e.to_degrees(),
                edot_deg_s: edot.to_degrees(),
            };
            let mut state = SurfaceViewState::default();
            renderer.render(w, h, a.scale, 2, |ui| {
                surface_view_ui(ui, &surface, Some(op), &mut state);
            })?
        }
    };
    super::write_atomic(&a.out, |w| {
        image
            .write_to(w, image::ImageFormat::Png)
            .context("encoding PNG")
    })?;
    println!(
        "{} at t = {:.3} s, {w}×{h} px, on {}: {}",
        match a.view {
            View::Rig => "rig",
            _ => "fuzzy",
        },
        rec.t_s,
        renderer.adapter_summary(),
        a.out.display()
    );
    Ok(())
}
