//! The 3D rig view as one egui call: [`rig_view_ui`] builds the scene from a [`RigPose`],
//! hands it to the paint callback (`gpu.rs`), applies the mouse to the camera and writes the
//! attitude, motor read-outs and a legend over it. Must not: simulate or own app state.

use super::camera::OrbitCamera;
use super::gpu::SceneFrame;
pub use super::mesh::RigViewOptions;
use super::mesh::{build_rig_scene, RigGeometry};
use super::pose::{RigPose, RigTrail};

/// What the rig view keeps between frames: camera, options, geometry and the tip trail.
#[derive(Debug, Clone, PartialEq)]
pub struct RigViewState {
    /// The orbit camera.
    pub camera: OrbitCamera,
    /// What is drawn besides the rig.
    pub options: RigViewOptions,
    /// Rig dimensions.
    pub geometry: RigGeometry,
    /// Recent attitudes (filled by [`rig_view_ui`] as time advances).
    pub trail: RigTrail,
    /// Show the text overlays (attitude, motors, legend, mouse help).
    pub show_overlay: bool,
    last_t_s: Option<f64>,
}

impl Default for RigViewState {
    fn default() -> Self {
        Self {
            camera: OrbitCamera::rig_default(),
            options: RigViewOptions::default(),
            geometry: RigGeometry::default(),
            trail: RigTrail::default(),
            show_overlay: true,
            last_t_s: None,
        }
    }
}

impl RigViewState {
    /// A state with the rig dimensions of a parameter set.
    pub fn with_geometry(geometry: RigGeometry) -> Self {
        Self {
            geometry,
            ..Self::default()
        }
    }

    /// Add a pose to the trail if time advanced (time going back clears the trail).
    pub fn record(&mut self, pose: &RigPose) {
        match self.last_t_s {
            Some(t) if pose.t_s < t => self.trail.clear(),
            Some(t) if pose.t_s == t => return,
            _ => {}
        }
        self.last_t_s = Some(pose.t_s);
        self.trail.push(pose);
    }
}

/// Draw the 3D rig into all the space `ui` has left; returns the view's response.
///
/// Needs [`crate::render::register`] once at start-up, else a notice is shown.
pub fn rig_view_ui(ui: &mut egui::Ui, pose: &RigPose, state: &mut RigViewState) -> egui::Response {
    state.record(pose);
    let size = ui.available_size().max(egui::vec2(64.0, 64.0));
    let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
    state.camera.handle_input(ui, &response);
    let id = response.id;
    let dark = ui.visuals().dark_mode;
    let (top, bottom) = if dark {
        (
            egui::Color32::from_rgb(44, 52, 64),
            egui::Color32::from_rgb(16, 18, 22),
        )
    } else {
        (
            egui::Color32::from_rgb(236, 241, 247),
            egui::Color32::from_rgb(196, 204, 214),
        )
    };
    let painter = ui.painter_at(rect);
    let text = ui.visuals().text_color();
    painter.text(
        rect.center(),
        egui::Align2::CENTER_CENTER,
        "3D view unavailable: the wgpu renderer is not registered",
        egui::FontId::proportional(14.0),
        text,
    );
    let mesh = build_rig_scene(&state.geometry, pose, Some(&state.trail), &state.options);
    let mut frame = SceneFrame::new(id, rect, &state.camera, top, bottom);
    frame.push_mesh(&mesh);
    painter.add(frame.into_shape());
    if state.show_overlay {
        overlay(&painter, rect, pose, state, dark);
    }
    response
}

fn overlay(
    painter: &egui::Painter,
    rect: egui::Rect,
    pose: &RigPose,
    st: &RigViewState,
    dark: bool,
) {
    let text = if dark {
        egui::Color32::from_gray(230)
    } else {
        egui::Color32::from_gray(20)
    };
    let weak = if dark {
        egui::Color32::from_gray(170)
    } else {
        egui::Color32::from_gray(70)
    };
    let font = egui::FontId::proportional(14.0);
    let small = egui::FontId::proportional(12.0);
    let pad = 8.0;
    let mut head = format!(
        "θ {:+.1}°   ψ {:+.1}°",
        pose.theta_rad.to_degrees() + 0.0,
        pose.psi_rad.to_degrees() + 0.0
    );
    if let Some((tr, pr)) = pose.reference_rad {
        head.push_str(&format!(
            "   ref θ {:+.1}°  ψ {:+.1}°",
            tr.to_degrees() + 0.0,
            pr.to_degrees() + 0.0
        ));
    }
    head.push_str(&format!("   t {:.2} s", pose.t_s));
    painter.text(
        rect.left_top() + egui::vec2(pad, pad),
        egui::Align2::LEFT_TOP,
        head,
        font,
        text,
    );
    let motors = [
        ("down", pose.motor_rpm.down, pose.thrust_n.down),
        ("up", pose.motor_rpm.up, pose.thrust_n.up),
        ("left", pose.motor_rpm.left, pose.thrust_n.left),
        ("right", pose.motor_rpm.right, pose.thrust_n.right),
    ];
    for (k, (name, rpm, t)) in motors.iter().enumerate() {
        painter.text(
            rect.right_top() + egui::vec2(-pad, pad + 16.0 * k as f32),
            egui::Align2::RIGHT_TOP,
            format!("{name:>5}  {rpm:>6.0} rpm  {t:>5.2} N"),
            egui::FontId::monospace(12.0),
            text,
        );
    }
    // Legend.
    let legend = [
        (
            egui::Color32::from_rgb(51, 217, 77),
            "thrust: +θ / +ψ motor (down, left)",
        ),
        (
            egui::Color32::from_rgb(242, 64, 115),
            "thrust: −θ / −ψ motor (up, right)",
        ),
        (
            egui::Color32::from_rgb(89, 217, 255),
            "ghost: reference attitude",
        ),
        (
            egui::Color32::from_rgb(255, 128, 20),
            "arc: pitch stops ±85°",
        ),
        (
            egui::Color32::from_rgb(255, 255, 90),
            "trail: main-beam tip",
        ),
    ];
    for (k, (c, label)) in legend.iter().enumerate() {
        let y = rect.bottom() - pad - 16.0 * (legend.len() - k) as f32;
        let p = egui::pos2(rect.left() + pad, y);
        painter.rect_filled(
            egui::Rect::from_min_size(p + egui::vec2(0.0, 3.0), egui::vec2(14.0, 8.0)),
            2.0,
            *c,
        );
        painter.text(
            p + egui::vec2(20.0, 0.0),
            egui::Align2::LEFT_TOP,
            *label,
            small.clone(),
            weak,
        );
    }
    painter.text(
        rect.right_bottom() - egui::vec2(pad, pad),
        egui::Align2::RIGHT_BOTTOM,
        "drag: orbit · right-drag: pan · scroll: zoom · double-click: reset",
        small.clone(),
        weak,
    );
    // Part labels next to the two motor units.
    let g = &st.geometry;
    let tip = g.main_tip(pose.theta_rad, pose.psi_rad);
    let tail = g.tail_tip(pose.theta_rad, pose.psi_rad);
    for (p, label) in [(tip, "pitch unit"), (tail, "yaw unit")] {
        if let Some(s) = st.camera.project([p[0], p[1], p[2] + 0.075], rect) {
            if rect.contains(s) {
                painter.text(s, egui::Align2::CENTER_BOTTOM, label, small.clone(), text);
            }
        }
    }
}

/// A row of toggles for the rig view (ghost, trail, thrust, pitch stops, floor) with
/// "reset camera" and "clear trail" buttons, for the panel that hosts the view.
pub fn rig_view_options_ui(ui: &mut egui::Ui, state: &mut RigViewState) {
    ui.horizontal_wrapped(|ui| {
        let o = &mut state.options;
        ui.checkbox(&mut o.show_ghost, "reference ghost");
        ui.checkbox(&mut o.show_trail, "tip trail");
        ui.checkbox(&mut o.show_thrust, "thrust arrows");
        ui.checkbox(&mut o.show_pitch_stops, "pitch stops");
        ui.checkbox(&mut o.show_floor, "floor");
        ui.checkbox(&mut state.show_overlay, "labels");
        if ui.button("reset camera").clicked() {
            state.camera.reset();
        }
        if ui.button("clear trail").clicked() {
            state.trail.clear();
        }
    });
}
