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

/// Narrowest view (width / height) the camera's vertical field of view is meant for: a
/// narrower, taller view widens the field of view so that the rig keeps the width it has in a
/// square view (a tall panel then shows more floor and sky around the whole rig instead of
/// cutting the beams off at the sides).
pub const FIT_ASPECT: f32 = 1.0;

/// The camera as drawn into `rect`: `cam` itself, or for a view narrower than
/// [`FIT_ASPECT`] the same eye with the vertical field of view widened until the horizontal
/// one is what it is at [`FIT_ASPECT`].
pub fn fitted_camera(cam: &OrbitCamera, rect: egui::Rect) -> OrbitCamera {
    let aspect = rect.width() / rect.height().max(1.0);
    let mut c = *cam;
    if aspect.is_finite() && aspect > 0.0 && aspect < FIT_ASPECT {
        let half = (c.fov_y_rad * 0.5).tan() * FIT_ASPECT / aspect;
        c.fov_y_rad = 2.0 * half.atan();
    }
    c
}

/// Draw the 3D rig into all the space `ui` has left; returns the view's response.
///
/// Needs [`crate::render::register`] once at start-up, else a notice is shown.
pub fn rig_view_ui(ui: &mut egui::Ui, pose: &RigPose, state: &mut RigViewState) -> egui::Response {
    state.record(pose);
    let size = ui.available_size().max(egui::vec2(64.0, 64.0));
    let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
    state.camera.handle_input(ui, &response);
    let camera = fitted_camera(&state.camera, rect);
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
    let mut frame = SceneFrame::new(id, rect, &camera, top, bottom);
    frame.push_mesh(&mesh);
    painter.add(frame.into_shape());
    if state.show_overlay {
        overlay(&painter, rect, pose, state, &camera, dark);
    }
    response
}

/// Distance between two rows of the motor table and of the legend [points].
const ROW_H: f32 = 16.0;

const LEGEND: [(egui::Color32, &str); 5] = [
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

const HINT: &str = "drag: orbit · right-drag: pan · scroll: zoom · double-click: reset";
const HINT_TWO_LINES: [&str; 2] = [
    "drag: orbit · right-drag: pan",
    "scroll: zoom · double-click: reset",
];

/// The attitude, motor table, legend and mouse hint, laid out by [`super::hud::layout`] so
/// that nothing overlaps however small the view is; part labels that would run into a block
/// are left out.
fn overlay(
    painter: &egui::Painter,
    rect: egui::Rect,
    pose: &RigPose,
    st: &RigViewState,
    camera: &OrbitCamera,
    dark: bool,
) {
    use super::hud::{self, HintForm, HudSizes};
    use std::sync::Arc;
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
    let mono = egui::FontId::monospace(12.0);
    let galley = |s: String, f: &egui::FontId, c| painter.layout_no_wrap(s, f.clone(), c);
    let block = |rows: &[Arc<egui::Galley>], pitch: Option<f32>| {
        let w = rows.iter().map(|g| g.size().x).fold(0.0, f32::max);
        let h = match pitch {
            Some(p) => p * rows.len() as f32,
            None => rows.iter().map(|g| g.size().y).sum(),
        };
        egui::vec2(w, h)
    };

    // Attitude: one line, or one part per line.
    let mut parts = vec![format!(
        "θ {:+.1}°   ψ {:+.1}°",
        pose.theta_rad.to_degrees() + 0.0,
        pose.psi_rad.to_degrees() + 0.0
    )];
    if let Some((tr, pr)) = pose.reference_rad {
        parts.push(format!(
            "ref θ {:+.1}°  ψ {:+.1}°",
            tr.to_degrees() + 0.0,
            pr.to_degrees() + 0.0
        ));
    }
    parts.push(format!("t {:.2} s", pose.t_s));
    let head_line = galley(parts.join("   "), &font, text);
    let head_rows: Vec<_> = parts
        .iter()
        .map(|p| galley(p.clone(), &font, text))
        .collect();

    let motor_rows: Vec<_> = [
        ("down", pose.motor_rpm.down, pose.thrust_n.down),
        ("up", pose.motor_rpm.up, pose.thrust_n.up),
        ("left", pose.motor_rpm.left, pose.thrust_n.left),
        ("right", pose.motor_rpm.right, pose.thrust_n.right),
    ]
    .iter()
    .map(|(name, rpm, t)| {
        galley(
            format!("{name:>5}  {rpm:>6.0} rpm  {t:>5.2} N"),
            &mono,
            text,
        )
    })
    .collect();
    let legend_rows: Vec<_> = LEGEND
        .iter()
        .map(|(_, label)| galley((*label).to_owned(), &small, weak))
        .collect();
    let hint_line = galley(HINT.to_owned(), &small, weak);
    let hint_rows: Vec<_> = HINT_TWO_LINES
        .iter()
        .map(|l| galley((*l).to_owned(), &small, weak))
        .collect();

    let legend_size = block(&legend_rows, Some(ROW_H)) + egui::vec2(20.0, 0.0);
    let motors_size = {
        let b = block(&motor_rows, Some(ROW_H));
        // The last row needs only its own height.
        let last = motor_rows.last().map_or(0.0, |g| g.size().y);
        egui::vec2(b.x, b.y - ROW_H + last)
    };
    let sizes = HudSizes {
        head_line: head_line.size(),
        head_stacked: block(&head_rows, None),
        motors: motors_size,
        legend: legend_size,
        hint_line: hint_line.size(),
        hint_two_lines: block(&hint_rows, None),
    };
    let lay = hud::layout(rect, &sizes);

    // Attitude.
    let (head_rect, stacked) = lay.head;
    if stacked {
        let mut y = head_rect.top();
        for g in head_rows {
            let h = g.size().y;
            painter.galley(egui::pos2(head_rect.left(), y), g, text);
            y += h;
        }
    } else {
        painter.galley(head_rect.left_top(), head_line, text);
    }
    // Motor table, right-aligned.
    if let Some(m) = lay.motors {
        for (k, g) in motor_rows.into_iter().enumerate() {
            let p = egui::pos2(m.right() - g.size().x, m.top() + ROW_H * k as f32);
            painter.galley(p, g, text);
        }
    }
    // Legend.
    if let Some(l) = lay.legend {
        for (k, ((c, _), g)) in LEGEND.iter().zip(legend_rows).enumerate() {
            let p = egui::pos2(l.left(), l.top() + ROW_H * k as f32);
            painter.rect_filled(
                egui::Rect::from_min_size(p + egui::vec2(0.0, 3.0), egui::vec2(14.0, 8.0)),
                2.0,
                *c,
            );
            painter.galley(p + egui::vec2(20.0, 0.0), g, weak);
        }
    }
    // Mouse hint, right-aligned.
    match lay.hint {
        Some((r, HintForm::OneLine)) => {
            painter.galley(
                r.right_top() - egui::vec2(hint_line.size().x, 0.0),
                hint_line,
                weak,
            );
        }
        Some((r, HintForm::TwoLines)) => {
            let mut y = r.top();
            for g in hint_rows {
                let h = g.size().y;
                painter.galley(egui::pos2(r.right() - g.size().x, y), g, weak);
                y += h;
            }
        }
        None => {}
    }

    // Part labels next to the two motor units, unless they would run into a text block.
    let blocks = lay.rects();
    let g = &st.geometry;
    let tip = g.main_tip(pose.theta_rad, pose.psi_rad);
    let tail = g.tail_tip(pose.theta_rad, pose.psi_rad);
    for (p, label) in [(tip, "pitch unit"), (tail, "yaw unit")] {
        if let Some(s) = camera.project([p[0], p[1], p[2] + 0.075], rect) {
            let g = galley(label.to_owned(), &small, text);
            let r = egui::Align2::CENTER_BOTTOM.anchor_size(s, g.size());
            if rect.contains_rect(r) && !blocks.iter().any(|b| b.intersects(r)) {
                painter.galley(r.min, g, text);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tall_view_keeps_the_horizontal_extent_of_a_square_one() {
        let cam = OrbitCamera::rig_default();
        let square = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(400.0, 400.0));
        let tall = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(400.0, 900.0));
        assert_eq!(
            fitted_camera(&cam, square),
            cam,
            "square and wider views unchanged"
        );
        // A point at the side of the target lands at the same fraction of the width.
        let (r, _, _) = {
            let e = cam.eye();
            let f = nalgebra::Vector3::new(
                cam.target[0] - e[0],
                cam.target[1] - e[1],
                cam.target[2] - e[2],
            );
            let r = f.cross(&nalgebra::Vector3::z()).normalize();
            (r, 0, 0)
        };
        let p = [
            cam.target[0] + 0.3 * r.x,
            cam.target[1] + 0.3 * r.y,
            cam.target[2],
        ];
        let in_square = cam.project(p, square).expect("in front").x / square.width();
        let fitted = fitted_camera(&cam, tall);
        let in_tall = fitted.project(p, tall).expect("in front").x / tall.width();
        assert!(
            (in_square - in_tall).abs() < 1e-4,
            "{in_square} vs {in_tall}"
        );
        // Without the fit the point would leave the tall view.
        let unfitted = cam.project(p, tall).expect("in front").x / tall.width();
        assert!(unfitted > 1.0, "{unfitted}");
    }
}
