//! The fuzzy control-surface view (thesis Fig. 4.11/4.12): each FLC's output DC over (e, ė),
//! both motors of an axis, as a lit 3D surface coloured by height with labelled axes or as a
//! 2-D heat map, with the live operating point on it.
//!
//! The surface is plain grid data ([`FuzzySurface`]), filled by any `Fn(e, ė) -> (DC+, DC−)`;
//! [`FuzzySurface::from_rule_table`] fills it with the controller's own Mamdani inference
//! (`control::fuzzy::infer_pair`), so an edited rule table shows at once.
//! Must not: own the rule-table editor (an app panel) or implement inference itself.

use super::camera::OrbitCamera;
use super::gpu::{Pipeline, SceneFrame};
use super::mesh::{Mesh, Vertex};
use super::RenderError;
use crate::control::fuzzy::{infer_pair, RuleTable};
use nalgebra::Vector3;

mod widgets;

pub use widgets::surface_view_ui;

/// Output DC of both FLCs of one axis on a rectangular (e, ė) grid.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzySurface {
    /// Title, e.g. "Pitch FLC".
    pub title: String,
    /// Name of the motor read with (e, ė), e.g. "down motor".
    pub positive_motor: String,
    /// Name of the motor read with (−e, −ė), e.g. "up motor".
    pub negative_motor: String,
    /// Grid along e [deg], strictly increasing.
    pub e_deg: Vec<f64>,
    /// Grid along ė [deg/s], strictly increasing.
    pub edot_deg_s: Vec<f64>,
    /// DC [0, 100] of the positive motor, `e` outer, `ė` inner (index i·n_ė + j).
    pub positive_dc: Vec<f64>,
    /// DC [0, 100] of the negative motor, same layout.
    pub negative_dc: Vec<f64>,
}

/// The live operating point of the axis: the FLC inputs now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    /// e = r − y [deg].
    pub e_deg: f64,
    /// ė = ẏ − ṙ [deg/s] (SPEC §11).
    pub edot_deg_s: f64,
}

/// 3D surface or 2-D heat map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SurfaceMode {
    /// Lit 3D surface coloured by height.
    #[default]
    Surface3d,
    /// Flat heat map.
    HeatMap,
}

/// Which motor's FLC is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SurfaceMotor {
    /// The positive-torque motor (down / left).
    Positive,
    /// The negative-torque motor (up / right).
    Negative,
    /// Both, side by side.
    #[default]
    Both,
}

/// What the surface view keeps between frames.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceViewState {
    /// Camera of the 3D mode (shared by both motors' panels).
    pub camera: OrbitCamera,
    /// 3D or heat map.
    pub mode: SurfaceMode,
    /// Which motor(s).
    pub motor: SurfaceMotor,
    /// Show the mode / motor selector row.
    pub show_controls: bool,
}

impl Default for SurfaceViewState {
    fn default() -> Self {
        Self {
            camera: OrbitCamera::surface_default(),
            mode: SurfaceMode::default(),
            motor: SurfaceMotor::default(),
            show_controls: true,
        }
    }
}

/// World size of the plot box: e and ė span [−½, ½], DC 100 is this high.
const BOX_HEIGHT: f32 = 0.5;

impl FuzzySurface {
    /// `n` evenly spaced values over [−90, 90] (n < 2 is treated as 2).
    pub fn uniform_grid(n: usize) -> Vec<f64> {
        let n = n.max(2);
        (0..n)
            .map(|i| -90.0 + 180.0 * i as f64 / (n - 1) as f64)
            .collect()
    }

    /// Fill the grid with `f(e, ė) = (positive DC, negative DC)`; non-finite outputs become 0.
    pub fn from_fn(
        title: impl Into<String>,
        positive_motor: impl Into<String>,
        negative_motor: impl Into<String>,
        e_deg: Vec<f64>,
        edot_deg_s: Vec<f64>,
        f: impl Fn(f64, f64) -> (f64, f64),
    ) -> Self {
        let mut positive_dc = Vec::with_capacity(e_deg.len() * edot_deg_s.len());
        let mut negative_dc = Vec::with_capacity(positive_dc.capacity());
        let clean = |x: f64| {
            if x.is_finite() {
                x.clamp(0.0, 100.0)
            } else {
                0.0
            }
        };
        for &e in &e_deg {
            for &d in &edot_deg_s {
                let (p, n) = f(e, d);
                positive_dc.push(clean(p));
                negative_dc.push(clean(n));
            }
        }
        Self {
            title: title.into(),
            positive_motor: positive_motor.into(),
            negative_motor: negative_motor.into(),
            e_deg,
            edot_deg_s,
            positive_dc,
            negative_dc,
        }
    }

    /// Both FLCs of an axis from a rule table, by the controller's own inference
    /// (`control::fuzzy::infer_pair`: down/right motor at (e, ė), up/left at (−e, −ė)), on an
    /// n×n grid over [−90, 90]², DC before the output gain (thesis Fig. 4.11/4.12).
    pub fn from_rule_table(
        title: &str,
        positive_motor: &str,
        negative_motor: &str,
        table: &RuleTable,
        n: usize,
    ) -> Self {
        let grid = Self::uniform_grid(n);
        Self::from_fn(
            title,
            positive_motor,
            negative_motor,
            grid.clone(),
            grid,
            |e, d| infer_pair(table, e, d),
        )
    }

    /// The pitch FLCs of thesis Table 4.3 (down / up motor) on an n×n grid.
    pub fn thesis_pitch(n: usize) -> Self {
        Self::from_rule_table(
            "Pitch FLC",
            "down motor",
            "up motor",
            &RuleTable::thesis_pitch(),
            n,
        )
    }

    /// The yaw FLCs of thesis Table 4.4 (right / left motor) on an n×n grid.
    pub fn thesis_yaw(n: usize) -> Self {
        Self::from_rule_table(
            "Yaw FLC",
            "right motor",
            "left motor",
            &RuleTable::thesis_yaw(),
            n,
        )
    }

    /// Check the grid: at least 2×2, increasing, finite, value counts matching.
    pub fn validate(&self) -> Result<(), RenderError> {
        let bad = |reason: String| Err(RenderError::Surface { reason });
        let (ne, nd) = (self.e_deg.len(), self.edot_deg_s.len());
        if ne < 2 || nd < 2 {
            return bad(format!("grid is {ne}×{nd}, needs at least 2×2"));
        }
        for (name, g) in [("e", &self.e_deg), ("ė", &self.edot_deg_s)] {
            if !g.iter().all(|x| x.is_finite()) || g.windows(2).any(|w| w[1] <= w[0]) {
                return bad(format!("{name} grid is not finite and strictly increasing"));
            }
        }
        for (name, v) in [
            ("positive", &self.positive_dc),
            ("negative", &self.negative_dc),
        ] {
            if v.len() != ne * nd {
                return bad(format!(
                    "{name} DC has {} values for a {ne}×{nd} grid",
                    v.len()
                ));
            }
        }
        Ok(())
    }

    fn values(&self, positive: bool) -> &[f64] {
        if positive {
            &self.positive_dc
        } else {
            &self.negative_dc
        }
    }

    /// DC of one motor at (e, ė), bilinear between grid points, clamped to the grid.
    pub fn value_at(&self, positive: bool, e_deg: f64, edot_deg_s: f64) -> Option<f64> {
        self.validate().ok()?;
        let locate = |g: &[f64], x: f64| {
            let x = x.clamp(g[0], g[g.len() - 1]);
            let i = g.partition_point(|v| *v <= x).clamp(1, g.len() - 1) - 1;
            let f = (x - g[i]) / (g[i + 1] - g[i]);
            (i, f)
        };
        let (i, fe) = locate(&self.e_deg, e_deg);
        let (j, fd) = locate(&self.edot_deg_s, edot_deg_s);
        let n = self.edot_deg_s.len();
        let v = self.values(positive);
        let at = |a: usize, b: usize| v[a * n + b];
        Some(
            at(i, j) * (1.0 - fe) * (1.0 - fd)
                + at(i + 1, j) * fe * (1.0 - fd)
                + at(i, j + 1) * (1.0 - fe) * fd
                + at(i + 1, j + 1) * fe * fd,
        )
    }
}

/// Polynomial fit of matplotlib's viridis, t in [0, 1] → sRGB (same fit as `surface.wgsl`).
pub fn viridis(t: f32) -> egui::Color32 {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let c: [[f32; 3]; 7] = [
        [0.277_727_3, 0.005_407_3, 0.334_099_8],
        [0.105_093, 1.404_613_5, 1.384_590_2],
        [-0.330_861_8, 0.214_847_6, 0.095_095_2],
        [-4.634_230_5, -5.799_101, -19.332_441],
        [6.228_27, 14.179_933, 56.690_55],
        [4.776_385, -13.745_145, -65.353_033],
        [-5.435_456, 4.645_852_6, 26.312_435],
    ];
    let ch = |k: usize| {
        let mut v = c[6][k];
        for i in (0..6).rev() {
            v = c[i][k] + t * v;
        }
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    };
    egui::Color32::from_rgb(ch(0), ch(1), ch(2))
}

/// World position of (e, ė, DC) inside the plot box.
fn world(e: f64, d: f64, dc: f64) -> Vector3<f32> {
    Vector3::new(
        (e.clamp(-90.0, 90.0) / 180.0) as f32,
        (d.clamp(-90.0, 90.0) / 180.0) as f32,
        (dc.clamp(0.0, 100.0) / 100.0) as f32 * BOX_HEIGHT,
    )
}

/// Triangles of one motor's surface for the surface shader (vertex colour = data, see
/// `surface.wgsl`), with smooth normals from the grid.
fn surface_vertices(s: &FuzzySurface, positive: bool) -> Vec<Vertex> {
    let (ne, nd) = (s.e_deg.len(), s.edot_deg_s.len());
    let vals = s.values(positive);
    let p = |i: usize, j: usize| world(s.e_deg[i], s.edot_deg_s[j], vals[i * nd + j]);
    let normal = |i: usize, j: usize| {
        let dx = p((i + 1).min(ne - 1), j) - p(i.saturating_sub(1), j);
        let dy = p(i, (j + 1).min(nd - 1)) - p(i, j.saturating_sub(1));
        dx.cross(&dy).try_normalize(1e-9).unwrap_or(Vector3::z())
    };
    let vert = |i: usize, j: usize| {
        let q = p(i, j);
        let n = normal(i, j);
        Vertex {
            position: [q.x, q.y, q.z],
            normal: [n.x, n.y, n.z],
            color: [
                (vals[i * nd + j] / 100.0) as f32,
                ((s.e_deg[i] + 90.0) / 22.5) as f32,
                ((s.edot_deg_s[j] + 90.0) / 22.5) as f32,
                1.0,
            ],
        }
    };
    let mut out = Vec::with_capacity((ne - 1) * (nd - 1) * 6);
    for i in 0..ne - 1 {
        for j in 0..nd - 1 {
            let (a, b, c, d) = (
                vert(i, j),
                vert(i + 1, j),
                vert(i + 1, j + 1),
                vert(i, j + 1),
            );
            out.extend_from_slice(&[a, b, c, a, c, d]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_pitch_surface_is_the_controllers_inference_and_mirrors_the_up_motor() {
        let s = FuzzySurface::thesis_pitch(9);
        s.validate().expect("valid");
        // ZE/ZE fires QT alone: the centroid is 20/3 on both motors (SPEC §6).
        let ze = s.value_at(true, 0.0, 0.0).expect("on the grid");
        assert!((ze - 20.0 / 3.0).abs() < 1e-9, "{ze}");
        // The up motor reads (−e, −ė).
        let (p, n) = (
            s.value_at(true, 45.0, -22.5),
            s.value_at(false, -45.0, 22.5),
        );
        assert_eq!(p, n);
    }

    #[test]
    fn malformed_grid_is_an_error_not_a_panic() {
        let mut s = FuzzySurface::thesis_yaw(5);
        s.positive_dc.pop();
        assert!(s.validate().is_err());
        assert_eq!(s.value_at(true, 0.0, 0.0), None);
    }

    #[test]
    fn viridis_ends_are_purple_and_yellow() {
        let (a, b) = (viridis(0.0), viridis(1.0));
        assert!(a.b() > a.g() && b.r() > 200 && b.g() > 200 && b.b() < 80);
    }
}
