//! What the live plots draw: the six plots, their lines, colours and the value each line
//! takes from a loop record (display units), and what a line is called on the rig.
//!
//! Must not: draw, or hold any state.

use crate::sim::LoopRecord;
use egui::Color32;

/// Shortest and longest time window [s].
pub const WINDOW_RANGE_S: std::ops::RangeInclusive<f64> = 0.5..=60.0;

/// What a series needs besides the record (conversion constants of the scenario).
#[derive(Debug, Clone, Copy)]
pub struct SeriesContext {
    /// Pitch encoder resolution [rad/count].
    pub pitch_rad_per_count: f64,
    /// Yaw encoder resolution [rad/count].
    pub yaw_rad_per_count: f64,
}

/// What a series is called when the data come from the rig, where the "true" state is the
/// encoders' (angles quantised, rates differentiated and low-passed in the hardware loop) and
/// there is no true acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RigName {
    /// The same name as in the simulation.
    Same,
    /// Another name (what the line is on the rig).
    Named(&'static str),
    /// Not drawn: the rig has no such signal.
    Hidden,
}

/// One line of a plot.
pub struct Series {
    /// Legend name (simulation).
    pub name: &'static str,
    /// Legend name on the rig.
    pub rig: RigName,
    /// Colour.
    pub color: Color32,
    /// Dashed (references).
    pub dashed: bool,
    /// Drawn as a step line once zoomed in to single samples (a quantised measurement holds
    /// its value until the next sample; straight segments would draw a filled band).
    pub step: bool,
    /// The value drawn (display units).
    pub value: fn(&LoopRecord, &SeriesContext) -> f64,
}

/// One plot.
pub struct PlotDef {
    /// Stable id (plot memory: hidden lines, bounds).
    pub id: &'static str,
    /// Title and y-axis label with unit.
    pub title: &'static str,
    /// Unit for the hover readout.
    pub unit: &'static str,
    /// Lines.
    pub series: &'static [Series],
    /// Smallest y span the automatic range shows (display units): steady noise is drawn
    /// as the small wiggle it is, not stretched over the plot's height.
    pub min_span: f64,
}

pub(super) const REF: Color32 = Color32::from_rgb(0xd0, 0xd0, 0xd0);
pub(super) const TRUE: Color32 = Color32::from_rgb(0x4f, 0x9d, 0xff);
pub(super) const EST: Color32 = Color32::from_rgb(0xff, 0x9f, 0x1c);
pub(super) const MEAS: Color32 = Color32::from_rgb(0x5c, 0xd6, 0x5c);
pub(super) const PITCH2: Color32 = Color32::from_rgb(0x9b, 0x6b, 0xff);
pub(super) const YAW2: Color32 = Color32::from_rgb(0xff, 0x5c, 0x8a);
/// Colours of re-estimation overlays, in overlay order.
pub(super) const OVERLAY: [Color32; 4] = [
    Color32::from_rgb(0xff, 0xe0, 0x4f),
    Color32::from_rgb(0x3f, 0xe0, 0xd0),
    Color32::from_rgb(0xff, 0x7f, 0xff),
    Color32::from_rgb(0xb0, 0xff, 0x6f),
];
pub(super) const CURSOR: Color32 = Color32::from_rgb(0xf0, 0xf0, 0xf0);

/// A line colour for the theme: the palette is made for the dark background; on the light
/// one the near-white reference and cursor and the yellow overlay would vanish, so they
/// get dark shades there.
pub fn themed(c: Color32, dark: bool) -> Color32 {
    if dark {
        return c;
    }
    match c {
        REF => Color32::from_gray(0x55),
        CURSOR => Color32::from_gray(0x20),
        c if c == OVERLAY[0] => Color32::from_rgb(0xb0, 0x8a, 0x00),
        c if c == OVERLAY[3] => Color32::from_rgb(0x4a, 0x9a, 0x10),
        c => c,
    }
}

fn deg(v: f64) -> f64 {
    v.to_degrees()
}

/// Measured pitch: the filter's fused measurement when it reports one, else the encoder.
fn meas_theta(r: &LoopRecord, c: &SeriesContext) -> f64 {
    match r.estimate.fused_measurement {
        Some(z) => deg(z[0]),
        None => deg(r.encoders.pitch_counts as f64 * c.pitch_rad_per_count),
    }
}

fn meas_psi(r: &LoopRecord, c: &SeriesContext) -> f64 {
    match r.estimate.fused_measurement {
        Some(z) => deg(z[2]),
        None => deg(r.encoders.yaw_counts as f64 * c.yaw_rad_per_count),
    }
}

/// The six plots, in grid order (two per row).
pub const PLOTS: &[PlotDef] = &[
    PlotDef {
        id: "plot_pitch",
        title: "pitch θ [°]",
        unit: "°",
        min_span: 4.0,
        series: &[
            Series {
                name: "θ measured",
                rig: RigName::Same,
                color: MEAS,
                dashed: false,
                step: true,
                value: meas_theta,
            },
            Series {
                name: "θ estimate",
                rig: RigName::Same,
                color: EST,
                dashed: false,
                step: false,
                value: |r, _| deg(r.estimate.state.theta_rad),
            },
            Series {
                name: "θ true",
                rig: RigName::Named("θ encoder"),
                color: TRUE,
                dashed: false,
                step: false,
                value: |r, _| deg(r.truth.theta_rad),
            },
            Series {
                name: "θ_r reference",
                rig: RigName::Same,
                color: REF,
                dashed: true,
                step: false,
                value: |r, _| deg(r.reference.theta_rad),
            },
        ],
    },
    PlotDef {
        id: "plot_yaw",
        title: "yaw ψ [°]",
        unit: "°",
        min_span: 4.0,
        series: &[
            Series {
                name: "ψ measured",
                rig: RigName::Same,
                color: MEAS,
                dashed: false,
                step: true,
                value: meas_psi,
            },
            Series {
                name: "ψ estimate",
                rig: RigName::Same,
                color: EST,
                dashed: false,
                step: false,
                value: |r, _| deg(r.estimate.state.psi_rad),
            },
            Series {
                name: "ψ true",
                rig: RigName::Named("ψ encoder"),
                color: TRUE,
                dashed: false,
                step: false,
                value: |r, _| deg(r.truth.psi_rad),
            },
            Series {
                name: "ψ_r reference",
                rig: RigName::Same,
                color: REF,
                dashed: true,
                step: false,
                value: |r, _| deg(r.reference.psi_rad),
            },
        ],
    },
    PlotDef {
        id: "plot_rates",
        title: "rates [°/s]",
        unit: "°/s",
        min_span: 20.0,
        series: &[
            Series {
                name: "dθ/dt true",
                rig: RigName::Named("θ̇ encoder (filtered)"),
                color: TRUE,
                dashed: false,
                step: false,
                value: |r, _| deg(r.truth.theta_rate_rad_s),
            },
            Series {
                name: "dθ/dt estimate",
                rig: RigName::Same,
                color: EST,
                dashed: false,
                step: false,
                value: |r, _| deg(r.estimate.state.theta_rate_rad_s),
            },
            Series {
                name: "dψ/dt true",
                rig: RigName::Named("ψ̇ encoder (filtered)"),
                color: PITCH2,
                dashed: false,
                step: false,
                value: |r, _| deg(r.truth.psi_rate_rad_s),
            },
            Series {
                name: "dψ/dt estimate",
                rig: RigName::Same,
                color: YAW2,
                dashed: false,
                step: false,
                value: |r, _| deg(r.estimate.state.psi_rate_rad_s),
            },
        ],
    },
    PlotDef {
        id: "plot_accel",
        title: "acceleration [°/s²]",
        unit: "°/s²",
        min_span: 100.0,
        series: &[
            Series {
                name: "d²θ/dt² true",
                rig: RigName::Hidden,
                color: TRUE,
                dashed: false,
                step: false,
                value: |r, _| deg(r.truth_accel_rad_s2[0]),
            },
            Series {
                name: "d²θ/dt² estimate",
                rig: RigName::Same,
                color: EST,
                dashed: false,
                step: false,
                value: |r, _| deg(r.estimate.accel_rad_s2[0]),
            },
            Series {
                name: "d²ψ/dt² true",
                rig: RigName::Hidden,
                color: PITCH2,
                dashed: false,
                step: false,
                value: |r, _| deg(r.truth_accel_rad_s2[1]),
            },
            Series {
                name: "d²ψ/dt² estimate",
                rig: RigName::Same,
                color: YAW2,
                dashed: false,
                step: false,
                value: |r, _| deg(r.estimate.accel_rad_s2[1]),
            },
        ],
    },
    PlotDef {
        id: "plot_duties",
        title: "duties [%]",
        unit: "%",
        min_span: 10.0,
        series: &[
            Series {
                name: "down",
                rig: RigName::Same,
                color: TRUE,
                dashed: false,
                step: false,
                value: |r, _| r.duties.down,
            },
            Series {
                name: "up",
                rig: RigName::Same,
                color: EST,
                dashed: false,
                step: false,
                value: |r, _| r.duties.up,
            },
            Series {
                name: "left",
                rig: RigName::Same,
                color: MEAS,
                dashed: false,
                step: false,
                value: |r, _| r.duties.left,
            },
            Series {
                name: "right",
                rig: RigName::Same,
                color: YAW2,
                dashed: false,
                step: false,
                value: |r, _| r.duties.right,
            },
        ],
    },
    PlotDef {
        id: "plot_errors",
        title: "errors [°]",
        unit: "°",
        min_span: 2.0,
        series: &[
            Series {
                name: "θ_r − θ (tracking)",
                rig: RigName::Named("θ_r − θ encoder (tracking)"),
                color: TRUE,
                dashed: false,
                step: false,
                value: |r, _| deg(r.reference.theta_rad - r.truth.theta_rad),
            },
            Series {
                name: "ψ_r − ψ (tracking)",
                rig: RigName::Named("ψ_r − ψ encoder (tracking)"),
                color: PITCH2,
                dashed: false,
                step: false,
                value: |r, _| deg(r.reference.psi_rad - r.truth.psi_rad),
            },
            Series {
                name: "θ estimate − θ",
                rig: RigName::Named("θ estimate − θ encoder"),
                color: EST,
                dashed: false,
                step: false,
                value: |r, _| deg(r.estimate.state.theta_rad - r.truth.theta_rad),
            },
            Series {
                name: "ψ estimate − ψ",
                rig: RigName::Named("ψ estimate − ψ encoder"),
                color: YAW2,
                dashed: false,
                step: false,
                value: |r, _| deg(r.estimate.state.psi_rad - r.truth.psi_rad),
            },
        ],
    },
];
