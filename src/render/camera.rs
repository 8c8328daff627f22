//! Orbit camera around a target point in the rig's world frame (z up, metres): orbit, pan,
//! zoom and reset, driven by an egui response. Must not: know about meshes or the GPU.

use nalgebra::{Matrix4, Point3, Vector3, Vector4};

/// A camera looking at `target` from a point on a sphere around it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    /// The point looked at [m, world frame, z up].
    pub target: [f32; 3],
    /// Angle of the eye around the vertical axis, from +x toward +y [rad].
    pub azimuth_rad: f32,
    /// Angle of the eye above the horizontal plane through the target [rad].
    pub elevation_rad: f32,
    /// Eye–target distance [m].
    pub distance_m: f32,
    /// Vertical field of view [rad].
    pub fov_y_rad: f32,
    home: (Vector3<f32>, f32, f32, f32),
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self::rig_default()
    }
}

impl OrbitCamera {
    /// A camera with the given home position (what [`Self::reset`] returns to).
    pub fn new(target: [f32; 3], azimuth_rad: f32, elevation_rad: f32, distance_m: f32) -> Self {
        Self {
            target,
            azimuth_rad,
            elevation_rad,
            distance_m,
            fov_y_rad: 38f32.to_radians(),
            home: (
                Vector3::from(target),
                azimuth_rad,
                elevation_rad,
                distance_m,
            ),
        }
    }

    /// The rig seen from the front-left, a little above the hub, the whole stand in view.
    pub fn rig_default() -> Self {
        Self::new(
            [0.0, 0.0, 0.38],
            (-58f32).to_radians(),
            14f32.to_radians(),
            1.40,
        )
    }

    /// The fuzzy surface box ([−0.5, 0.5]² × [0, 0.6]) seen from the thesis's viewpoint.
    pub fn surface_default() -> Self {
        Self::new(
            [0.0, 0.0, 0.10],
            (-125f32).to_radians(),
            30f32.to_radians(),
            2.45,
        )
    }

    /// Back to the home position.
    pub fn reset(&mut self) {
        let (t, a, e, d) = self.home;
        self.target = [t.x, t.y, t.z];
        self.azimuth_rad = a;
        self.elevation_rad = e;
        self.distance_m = d;
    }

    /// Turn the eye around the target by (Δazimuth, Δelevation) [rad]; elevation stays within
    /// ±88°.
    pub fn orbit(&mut self, d_azimuth_rad: f32, d_elevation_rad: f32) {
        if d_azimuth_rad.is_finite() && d_elevation_rad.is_finite() {
            self.azimuth_rad = (self.azimuth_rad + d_azimuth_rad) % std::f32::consts::TAU;
            let lim = 88f32.to_radians();
            self.elevation_rad = (self.elevation_rad + d_elevation_rad).clamp(-lim, lim);
        }
    }

    /// Move the target in the view plane by (right, up) [m].
    pub fn pan(&mut self, right_m: f32, up_m: f32) {
        if !(right_m.is_finite() && up_m.is_finite()) {
            return;
        }
        let (r, u, _) = self.basis();
        let t = Vector3::from(self.target) + r * right_m + u * up_m;
        self.target = [t.x, t.y, t.z];
    }

    /// Multiply the distance by `factor` (< 1 moves closer), kept within 0.05…50 m.
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance_m = (self.distance_m * factor).clamp(0.05, 50.0);
        }
    }

    /// Eye position [m].
    pub fn eye(&self) -> [f32; 3] {
        let e = self.eye_v();
        [e.x, e.y, e.z]
    }

    fn eye_v(&self) -> Vector3<f32> {
        let (ca, sa) = (self.azimuth_rad.cos(), self.azimuth_rad.sin());
        let (ce, se) = (self.elevation_rad.cos(), self.elevation_rad.sin());
        Vector3::from(self.target) + self.distance_m * Vector3::new(ce * ca, ce * sa, se)
    }

    /// (right, up, forward) unit vectors of the view.
    fn basis(&self) -> (Vector3<f32>, Vector3<f32>, Vector3<f32>) {
        let f = (Vector3::from(self.target) - self.eye_v()).normalize();
        let r = f
            .cross(&Vector3::z())
            .try_normalize(1e-6)
            .unwrap_or(Vector3::x());
        let u = r.cross(&f);
        (r, u, f)
    }

    /// World → clip matrix for a viewport of the given aspect ratio (width / height), wgpu
    /// depth range [0, 1], column-major.
    pub fn view_proj(&self, aspect: f32) -> Matrix4<f32> {
        let eye = Point3::from(self.eye_v());
        let target = Point3::from(self.target);
        let view = Matrix4::look_at_rh(&eye, &target, &Vector3::z());
        let near = (self.distance_m * 0.02).max(0.005);
        let far = self.distance_m * 10.0 + 5.0;
        let f = 1.0 / (self.fov_y_rad * 0.5).tan();
        let aspect = if aspect.is_finite() && aspect > 0.0 {
            aspect
        } else {
            1.0
        };
        #[rustfmt::skip]
        let proj = Matrix4::new(
            f / aspect, 0.0, 0.0, 0.0,
            0.0, f, 0.0, 0.0,
            0.0, 0.0, far / (near - far), near * far / (near - far),
            0.0, 0.0, -1.0, 0.0,
        );
        proj * view
    }

    /// Where a world point lands in `rect` (egui points), or `None` behind the eye.
    pub fn project(&self, p: [f32; 3], rect: egui::Rect) -> Option<egui::Pos2> {
        let m = self.view_proj(rect.width() / rect.height());
        let c = m * Vector4::new(p[0], p[1], p[2], 1.0);
        if c.w <= 1e-6 {
            return None;
        }
        let (x, y) = (c.x / c.w, c.y / c.w);
        Some(egui::pos2(
            rect.left() + (x + 1.0) * 0.5 * rect.width(),
            rect.top() + (1.0 - y) * 0.5 * rect.height(),
        ))
    }

    /// Apply the mouse to the camera: left-drag orbits, right- or middle-drag (or shift +
    /// left-drag) pans, scroll or pinch zooms, double-click resets. Returns whether it moved.
    pub fn handle_input(&mut self, ui: &egui::Ui, response: &egui::Response) -> bool {
        let before = *self;
        let shift = ui.input(|i| i.modifiers.shift);
        let d = response.drag_delta();
        if response.dragged_by(egui::PointerButton::Primary) && !shift {
            self.orbit(-d.x * 0.008, d.y * 0.008);
        } else if response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle)
            || (response.dragged_by(egui::PointerButton::Primary) && shift)
        {
            let scale = self.distance_m * (self.fov_y_rad * 0.5).tan() * 2.0
                / response.rect.height().max(1.0);
            self.pan(-d.x * scale, d.y * scale);
        }
        if response.hovered() {
            let (scroll, pinch) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta()));
            if scroll != 0.0 {
                self.zoom((-scroll * 0.002).exp());
            }
            if pinch != 1.0 && pinch > 0.0 {
                self.zoom(1.0 / pinch);
            }
        }
        if response.double_clicked() {
            self.reset();
        }
        *self != before
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_projects_to_the_centre_and_reset_restores_home() {
        let mut c = OrbitCamera::rig_default();
        let rect = egui::Rect::from_min_size(egui::pos2(0.0, 0.0), egui::vec2(200.0, 100.0));
        let p = c.project(c.target, rect).expect("in front");
        assert!((p.x - 100.0).abs() < 1e-3 && (p.y - 50.0).abs() < 1e-3);
        c.orbit(1.0, 0.3);
        c.pan(0.1, 0.1);
        c.zoom(0.5);
        c.reset();
        assert_eq!(c, OrbitCamera::rig_default());
    }

    #[test]
    fn points_above_the_target_project_higher_on_screen() {
        let c = OrbitCamera::rig_default();
        let rect = egui::Rect::from_min_size(egui::pos2(0.0, 0.0), egui::vec2(200.0, 100.0));
        let t = c.target;
        let a = c.project([t[0], t[1], t[2] + 0.1], rect).expect("in front");
        assert!(a.y < 50.0);
    }
}
