//! `dtras screenshot --scenario S --at T --view app|plots|rig|fuzzy --size WxH --out FILE.png`:
//! run a scenario to time T and render one view off-screen to a PNG, without a display.
//!
//! `app` and `plots` run the app itself on a manual clock (deterministic: the loop advances T
//! of virtual wall time) and draw it through [`DtrasApp::frame_ui`] / [`DtrasApp::plots_ui`]
//! into our [`OffscreenRenderer`]; `rig` and `fuzzy` run the core simulation to T.

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use dtras::app::loop_handle::Clock;
use dtras::app::{AppOptions, DtrasApp};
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
    /// The whole app window (menu, side bar, plots, 3D rig, status bar).
    App,
    /// The 3D rig.
    Rig,
    /// The app's plot area alone, filling the image.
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
    /// Axis of the fuzzy view (default pitch; only with --view fuzzy).
    #[arg(long, value_enum)]
    pub axis: Option<FuzzyAxis>,
    /// Side-bar tab shown in the app view (default Controller; only with --view app).
    #[arg(long)]
    pub tab: Option<String>,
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
    // Still one thread here: nothing has started the renderer or a loop yet.
    dtras::render::offscreen::prepare_headless_environment();
    if a.axis.is_some() && a.view != View::Fuzzy {
        bail!(
            "--axis applies to --view fuzzy only (got --view {})",
            a.view.name()
        );
    }
    if a.tab.is_some() && a.view != View::App {
        bail!(
            "--tab applies to --view app only (got --view {})",
            a.view.name()
        );
    }
    if !(a.at.is_finite() && a.at >= 0.0) {
        bail!("--at must be a time ≥ 0 s, got {}", a.at);
    }
    let sc = Scenario::load(&a.scenario)
        .with_context(|| format!("loading scenario {}", a.scenario.display()))?;
    let duration_s = sc.file.duration_s;
    if a.at > duration_s + 1e-9 {
        bail!(
            "--at {} s is beyond the end of scenario {} (duration_s = {duration_s} s)",
            a.at,
            a.scenario.display()
        );
    }
    let mut renderer = OffscreenRenderer::new().context("creating the off-screen renderer")?;
    let (image, t_s) = match a.view {
        View::App | View::Plots => render_app(&a, &mut renderer)?,
        View::Rig | View::Fuzzy => render_sim_view(&a, &sc, &mut renderer)?,
    };
    super::write_atomic(&a.out, |w| {
        image
            .write_to(w, image::ImageFormat::Png)
            .context("encoding PNG")
    })?;
    let (w, h) = a.size;
    println!(
        "{} at t = {t_s:.3} s, {w}×{h} px, on {}: {}",
        a.view.name(),
        renderer.adapter_summary(),
        a.out.display()
    );
    Ok(())
}

impl View {
    fn name(self) -> &'static str {
        match self {
            Self::App => "app",
            Self::Rig => "rig",
            Self::Plots => "plots",
            Self::Fuzzy => "fuzzy",
        }
    }
}

/// The app (or its plot area) on a manual clock after `a.at` of virtual wall time at 1×.
fn render_app(
    a: &ScreenshotArgs,
    renderer: &mut OffscreenRenderer,
) -> anyhow::Result<(image::RgbaImage, f64)> {
    // The window's fonts (the emoji fallbacks change the row height), as `DtrasApp::new`.
    dtras::app::install_fonts(renderer.context());
    let mut app = DtrasApp::headless(AppOptions {
        scenario: Some(a.scenario.clone()),
        clock: Clock::Manual,
        start_paused: false,
        persist: false,
    })?;
    if let Some(tab) = &a.tab {
        app.select_tab(tab)?;
    }
    let (w, h) = a.size;
    let plots = a.view == View::Plots;
    let frame = |app: &mut DtrasApp, renderer: &mut OffscreenRenderer, passes| {
        if plots {
            // In a central panel with the app's margins, as the window shows it.
            renderer.render_root(w, h, a.scale, passes, |ui| {
                egui::CentralPanel::default().show(ui, |ui| app.plots_ui(ui));
            })
        } else {
            renderer.render_root(w, h, a.scale, passes, |ui| app.frame_ui(ui))
        }
    };
    // Two frames at t = 0 (the window's first), the loop runs to T, then two more of which
    // the last is kept: the same sequence as the snapshot tests, so the same picture.
    frame(&mut app, renderer, 2)?;
    app.session_mut().run_for(a.at);
    let image = frame(&mut app, renderer, 2)?;
    let t_s = app.session().handle.shared().sim_time_s();
    Ok((image, t_s))
}

/// The rig or fuzzy view at the tick of the core simulation that reaches `a.at`.
fn render_sim_view(
    a: &ScreenshotArgs,
    sc: &Scenario,
    renderer: &mut OffscreenRenderer,
) -> anyhow::Result<(image::RgbaImage, f64)> {
    let mut sim = Simulation::new(sc)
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
    let (w, h) = a.size;
    let image = if a.view == View::Rig {
        let pose = RigPose::from_record(&rec);
        renderer.render(w, h, a.scale, 2, |ui| {
            rig_view_ui(ui, &pose, &mut rig);
        })?
    } else {
        // The thesis rule tables through the controller's own inference.
        let (surface, e, edot) = match a.axis.unwrap_or(FuzzyAxis::Pitch) {
            FuzzyAxis::Pitch => (
                FuzzySurface::thesis_pitch(61),
                rec.reference.theta_rad - rec.truth.theta_rad,
                rec.truth.theta_rate_rad_s - rec.reference.theta_rate_rad_s,
            ),
            FuzzyAxis::Yaw => (
                FuzzySurface::thesis_yaw(61),
                rec.reference.psi_rad - rec.truth.psi_rad,
                rec.truth.psi_rate_rad_s - rec.reference.psi_rate_rad_s,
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
    };
    Ok((image, rec.t_s))
}
