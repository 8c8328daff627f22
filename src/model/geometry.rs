//! Dimensions of the rig for drawing it (the wgpu view and the rerun log): beam lengths, pitch
//! stop and propeller size from the parameter set, the rest from thesis Table 2.1.
//!
//! World frame: metres, z up, origin on the floor under the column. At θ = ψ = 0 the main beam
//! points along +x, the tail beam along −x, the counterweight beam hangs along −z (SPEC §0).

use super::ParamSet;
use nalgebra::{Rotation3, Vector3};

type V = Vector3<f32>;

/// Dimensions of the rig [m] (thesis Table 2.1 and §2.2.3; SPEC §0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigGeometry {
    /// Main beam length l_m [m] (pivot to pitch unit).
    pub l_m: f32,
    /// Tail beam length l_t [m] (pivot to yaw unit).
    pub l_t: f32,
    /// Counterweight beam length l_c [m].
    pub l_c: f32,
    /// Beam radius [m] (Ø 7.85 mm, Table 2.1).
    pub beam_radius: f32,
    /// Pitch stop θ_max [rad] (±85°, SPEC §2).
    pub theta_max_rad: f32,
    /// Propeller radius [m] (5" props).
    pub prop_radius: f32,
    /// Pivot height above the floor [m]. Not in the thesis: chosen so the counterweight beam
    /// clears the stand and the pitch unit clears it at −85°.
    pub pivot_height: f32,
    /// Sideways offset of the beams from the column axis along the pitch axle [m] (the
    /// fuselage joint sits beside the column joint, Fig. 2.4).
    pub axle_offset: f32,
}

impl Default for RigGeometry {
    fn default() -> Self {
        Self {
            l_m: 0.266,
            l_t: 0.242,
            l_c: 0.203,
            beam_radius: 0.007_85 / 2.0,
            theta_max_rad: 85f32.to_radians(),
            prop_radius: 0.0635,
            pivot_height: 0.45,
            axle_offset: 0.0095,
        }
    }
}

impl RigGeometry {
    /// Beam lengths, pitch stop and propeller radius from a parameter set; the rest default.
    pub fn from_params(p: &ParamSet) -> Self {
        let d = Self::default();
        let pick = |v: f64, fallback: f32| {
            if v.is_finite() && v > 0.0 {
                v as f32
            } else {
                fallback
            }
        };
        Self {
            l_m: pick(p.l_m.value, d.l_m),
            l_t: pick(p.l_t.value, d.l_t),
            l_c: pick(p.l_c.value, d.l_c),
            theta_max_rad: pick(p.theta_max.value, d.theta_max_rad),
            prop_radius: pick(p.prop_radius.value, d.prop_radius),
            ..d
        }
    }

    /// The pivot (centre of the pitch axle in the fuselage joint) at yaw ψ [m].
    pub fn pivot(&self, psi: f32) -> V {
        Rotation3::from_axis_angle(&V::z_axis(), psi) * V::new(0.0, -self.axle_offset, 0.0)
            + V::new(0.0, 0.0, self.pivot_height)
    }

    /// world_from_body rotation at (θ, ψ): yaw about z, then pitch lifting +x toward +z.
    pub fn world_from_body(theta: f32, psi: f32) -> Rotation3<f32> {
        Rotation3::from_axis_angle(&V::z_axis(), psi)
            * Rotation3::from_axis_angle(&V::y_axis(), -theta)
    }

    /// Position of the main-beam tip (centre of the pitch unit) at (θ, ψ) [rad], in metres.
    pub fn main_tip(&self, theta_rad: f64, psi_rad: f64) -> [f32; 3] {
        let (t, p) = (theta_rad as f32, psi_rad as f32);
        let v = self.pivot(p) + Self::world_from_body(t, p) * V::new(self.l_m, 0.0, 0.0);
        [v.x, v.y, v.z]
    }

    /// Position of the tail-beam tip (centre of the yaw unit) at (θ, ψ) [rad], in metres.
    pub fn tail_tip(&self, theta_rad: f64, psi_rad: f64) -> [f32; 3] {
        let (t, p) = (theta_rad as f32, psi_rad as f32);
        let v = self.pivot(p) + Self::world_from_body(t, p) * V::new(-self.l_t, 0.0, 0.0);
        [v.x, v.y, v.z]
    }
}
