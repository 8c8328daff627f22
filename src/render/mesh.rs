//! Triangle meshes of the rig, built on the CPU from a [`RigPose`] every frame: stand (three
//! discs, four posts), column, hub, main/tail/counterweight beams, both twin-motor units with
//! propellers, thrust arrows, the reference ghost, the tip trail and the pitch-stop arc.
//!
//! World frame: metres, z up, origin on the floor under the column. At θ = ψ = 0 the main beam
//! points along +x, the tail beam along −x, the counterweight beam hangs along −z (SPEC §0).
//! Must not: touch the GPU (that is `gpu.rs`) or egui.

use super::pose::{RigPose, RigTrail};
use crate::propulsion::PerMotor;
use nalgebra::{Matrix3, Rotation3, Vector3};

type V = Vector3<f32>;

/// One vertex: position [m], normal, colour (sRGB, straight alpha).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Position [m, world frame].
    pub position: [f32; 3],
    /// Unit normal (the shader lights both sides).
    pub normal: [f32; 3],
    /// Colour, sRGB-encoded RGB and straight alpha in [0, 1]. The surface shader reads
    /// these four numbers differently (see `surface.rs`).
    pub color: [f32; 4],
}

/// A scene as two triangle lists: opaque (depth-written) and translucent (blended after).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Opaque triangles.
    pub opaque: Vec<Vertex>,
    /// Translucent triangles (alpha < 1), drawn after the opaque ones without depth writes.
    pub translucent: Vec<Vertex>,
}

/// An sRGB colour with straight alpha.
pub type Rgba = [f32; 4];

impl Mesh {
    /// Number of triangles in both lists.
    pub fn triangle_count(&self) -> usize {
        (self.opaque.len() + self.translucent.len()) / 3
    }

    fn layer(&mut self, c: Rgba) -> &mut Vec<Vertex> {
        if c[3] < 0.999 {
            &mut self.translucent
        } else {
            &mut self.opaque
        }
    }

    /// One triangle with per-vertex normals; the winding is made counter-clockwise as seen
    /// from the side the normals point to.
    #[allow(clippy::too_many_arguments)]
    fn tri(&mut self, a: V, b: V, c: V, na: V, nb: V, nc: V, col: Rgba) {
        let face = (b - a).cross(&(c - a));
        let (b, c, nb, nc) = if face.dot(&(na + nb + nc)) < 0.0 {
            (c, b, nc, nb)
        } else {
            (b, c, nb, nc)
        };
        let layer = self.layer(col);
        for (p, n) in [(a, na), (b, nb), (c, nc)] {
            layer.push(Vertex {
                position: [p.x, p.y, p.z],
                normal: [n.x, n.y, n.z],
                color: col,
            });
        }
    }

    fn quad(&mut self, a: V, b: V, c: V, d: V, n: V, col: Rgba) {
        self.tri(a, b, c, n, n, n, col);
        self.tri(a, c, d, n, n, n, col);
    }

    /// A cylinder from `a` to `b` of radius `r`, with end caps.
    pub fn cylinder(&mut self, a: V, b: V, r: f32, col: Rgba, segments: u32) {
        let axis = b - a;
        let Some(u) = axis.try_normalize(1e-9) else {
            return;
        };
        let (p, q) = perpendicular_basis(u);
        let n = segments.max(3);
        let ring = |i: u32| {
            let t = std::f32::consts::TAU * i as f32 / n as f32;
            p * t.cos() + q * t.sin()
        };
        for i in 0..n {
            let (d0, d1) = (ring(i), ring(i + 1));
            let (a0, a1, b0, b1) = (a + d0 * r, a + d1 * r, b + d0 * r, b + d1 * r);
            self.tri(a0, a1, b1, d0, d1, d1, col);
            self.tri(a0, b1, b0, d0, d1, d0, col);
            self.tri(a, a1, a0, -u, -u, -u, col);
            self.tri(b, b0, b1, u, u, u, col);
        }
    }

    /// A cone with its base centred at `base` and its point at `tip`.
    pub fn cone(&mut self, base: V, tip: V, r: f32, col: Rgba, segments: u32) {
        let Some(u) = (tip - base).try_normalize(1e-9) else {
            return;
        };
        let h = (tip - base).norm();
        let (p, q) = perpendicular_basis(u);
        let n = segments.max(3);
        let ring = |i: u32| {
            let t = std::f32::consts::TAU * i as f32 / n as f32;
            p * t.cos() + q * t.sin()
        };
        for i in 0..n {
            let (d0, d1) = (ring(i), ring(i + 1));
            let n0 = (d0 * h + u * r).normalize();
            let n1 = (d1 * h + u * r).normalize();
            let nt = (n0 + n1).normalize();
            self.tri(base + d0 * r, base + d1 * r, tip, n0, n1, nt, col);
            self.tri(base, base + d1 * r, base + d0 * r, -u, -u, -u, col);
        }
    }

    /// A box centred at `c` with axes the columns of `rot` and half-extents `half`.
    pub fn cuboid(&mut self, c: V, rot: &Matrix3<f32>, half: V, col: Rgba) {
        let ax = [
            rot.column(0).into_owned(),
            rot.column(1).into_owned(),
            rot.column(2).into_owned(),
        ];
        for k in 0..3 {
            let (i, j) = ((k + 1) % 3, (k + 2) % 3);
            for s in [-1.0f32, 1.0] {
                let n = ax[k] * s;
                let fc = c + n * half[k];
                let (e1, e2) = (ax[i] * half[i], ax[j] * half[j]);
                self.quad(
                    fc - e1 - e2,
                    fc + e1 - e2,
                    fc + e1 + e2,
                    fc - e1 + e2,
                    n,
                    col,
                );
            }
        }
    }

    /// A flat disc (both faces) centred at `c` with normal `normal`.
    pub fn disc(&mut self, c: V, normal: V, r: f32, col: Rgba, segments: u32) {
        let Some(u) = normal.try_normalize(1e-9) else {
            return;
        };
        let (p, q) = perpendicular_basis(u);
        let n = segments.max(3);
        for i in 0..n {
            let t0 = std::f32::consts::TAU * i as f32 / n as f32;
            let t1 = std::f32::consts::TAU * (i + 1) as f32 / n as f32;
            let a = c + (p * t0.cos() + q * t0.sin()) * r;
            let b = c + (p * t1.cos() + q * t1.sin()) * r;
            self.tri(c, a, b, u, u, u, col);
            self.tri(c, a, b, -u, -u, -u, col);
        }
    }

    /// A UV sphere.
    pub fn sphere(&mut self, c: V, r: f32, col: Rgba, segments: u32) {
        let n = segments.max(4);
        let m = (n / 2).max(2);
        let pt = |i: u32, j: u32| {
            let phi = std::f32::consts::PI * j as f32 / m as f32;
            let th = std::f32::consts::TAU * i as f32 / n as f32;
            V::new(phi.sin() * th.cos(), phi.sin() * th.sin(), phi.cos())
        };
        for j in 0..m {
            for i in 0..n {
                let (a, b, cc, d) = (pt(i, j), pt(i + 1, j), pt(i + 1, j + 1), pt(i, j + 1));
                if j > 0 {
                    self.tri(c + a * r, c + b * r, c + cc * r, a, b, cc, col);
                }
                if j + 1 < m {
                    self.tri(c + a * r, c + cc * r, c + d * r, a, cc, d, col);
                }
            }
        }
    }

    /// An arrow from `from` along `dir` (unit) of total length `len`.
    pub fn arrow(&mut self, from: V, dir: V, len: f32, shaft_r: f32, col: Rgba) {
        let Some(u) = dir.try_normalize(1e-9) else {
            return;
        };
        if !(len.is_finite() && len > 1e-4) {
            return;
        }
        let head = (len * 0.35).min(shaft_r * 7.0);
        let neck = from + u * (len - head);
        self.cylinder(from, neck, shaft_r, col, 12);
        self.cone(neck, from + u * len, shaft_r * 2.6, col, 16);
    }

    /// A tube through `points` (a polyline of cylinders), one colour per segment.
    pub fn tube(&mut self, points: &[V], r: f32, colors: impl Fn(usize) -> Rgba) {
        for (k, w) in points.windows(2).enumerate() {
            self.cylinder(w[0], w[1], r, colors(k), 8);
        }
    }
}

fn perpendicular_basis(u: V) -> (V, V) {
    let helper = if u.z.abs() < 0.9 { V::z() } else { V::x() };
    let p = u.cross(&helper).normalize();
    let q = u.cross(&p);
    (p, q)
}

pub use crate::model::RigGeometry;

/// What the rig view draws besides the rig itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigViewOptions {
    /// Translucent ghost of the reference attitude.
    pub show_ghost: bool,
    /// Trail of the main-beam tip.
    pub show_trail: bool,
    /// Thrust arrows, length ∝ thrust.
    pub show_thrust: bool,
    /// The ±θ_max pitch stop range as an arc.
    pub show_pitch_stops: bool,
    /// The checkered floor.
    pub show_floor: bool,
    /// Arrow length per newton of thrust [m/N].
    pub thrust_scale_m_per_n: f32,
    /// Above this speed [rpm] a propeller is drawn as a translucent disc.
    pub blur_rpm: f32,
}

impl Default for RigViewOptions {
    fn default() -> Self {
        Self {
            show_ghost: true,
            show_trail: true,
            show_thrust: true,
            show_pitch_stops: true,
            show_floor: true,
            thrust_scale_m_per_n: 0.10,
            blur_rpm: 400.0,
        }
    }
}

/// Colours (sRGB).
mod palette {
    use super::Rgba;
    pub const STEEL: Rgba = [0.74, 0.76, 0.80, 1.0];
    pub const ALU: Rgba = [0.84, 0.85, 0.88, 1.0];
    pub const STAND: Rgba = [0.30, 0.32, 0.37, 1.0];
    pub const POST: Rgba = [0.64, 0.66, 0.70, 1.0];
    pub const PITCH_UNIT: Rgba = [0.90, 0.46, 0.12, 1.0];
    pub const YAW_UNIT: Rgba = [0.18, 0.46, 0.90, 1.0];
    pub const MOTOR: Rgba = [0.16, 0.16, 0.18, 1.0];
    pub const BLADE: Rgba = [0.10, 0.10, 0.11, 1.0];
    pub const BLUR: Rgba = [0.30, 0.32, 0.36, 0.38];
    pub const BRASS: Rgba = [0.80, 0.64, 0.26, 1.0];
    pub const TILE_A: Rgba = [0.40, 0.41, 0.43, 1.0];
    pub const TILE_B: Rgba = [0.46, 0.47, 0.49, 1.0];
    pub const GHOST: Rgba = [0.35, 0.85, 1.0, 0.28];
    pub const STOP_ARC: Rgba = [1.0, 0.50, 0.08, 0.55];
    pub const STOP_END: Rgba = [0.90, 0.16, 0.12, 1.0];
    pub const PUSH_POS: Rgba = [0.20, 0.85, 0.30, 1.0];
    pub const PUSH_NEG: Rgba = [0.95, 0.25, 0.45, 1.0];
    pub const TRAIL: [f32; 3] = [1.0, 1.0, 0.35];
}

/// The whole rig scene for one pose.
pub fn build_rig_scene(
    geom: &RigGeometry,
    pose: &RigPose,
    trail: Option<&RigTrail>,
    opts: &RigViewOptions,
) -> Mesh {
    let mut m = Mesh::default();
    let finite = |x: f64| if x.is_finite() { x as f32 } else { 0.0 };
    let (theta, psi) = (finite(pose.theta_rad), finite(pose.psi_rad));
    if opts.show_floor {
        floor(&mut m);
    }
    stand(&mut m, geom, psi);
    let spin = pose.prop_angle_rad().map(|a| a as f32);
    let rpm = pose
        .motor_rpm
        .map(|r| if r.is_finite() { r.abs() as f32 } else { 0.0 });
    fuselage(&mut m, geom, theta, psi, Some((&spin, &rpm, opts)), None);
    if opts.show_thrust {
        thrust_arrows(&mut m, geom, theta, psi, &pose.thrust_n, opts);
    }
    if opts.show_pitch_stops {
        pitch_stops(&mut m, geom, psi);
    }
    if opts.show_ghost {
        if let Some((tr, pr)) = pose.reference_rad {
            let (tr, pr) = (finite(tr), finite(pr));
            if (tr - theta).abs() > 1.5f32.to_radians() || (pr - psi).abs() > 1.5f32.to_radians() {
                fuselage(&mut m, geom, tr, pr, None, Some(palette::GHOST));
            }
        }
    }
    if let (true, Some(t)) = (opts.show_trail, trail) {
        let pts: Vec<V> = t
            .attitudes()
            .map(|(a, b)| V::from(geom.main_tip(a, b)))
            .collect();
        let n = pts.len().max(2) as f32;
        m.tube(&pts, 0.0026, |k| {
            let age = (k as f32 + 1.0) / n;
            let c = palette::TRAIL;
            [c[0], c[1], c[2], 0.15 + 0.8 * age]
        });
    }
    m
}

fn floor(m: &mut Mesh) {
    let n = 6;
    let s = 0.1f32;
    for i in 0..n {
        for j in 0..n {
            let x0 = (i as f32 - n as f32 / 2.0) * s;
            let y0 = (j as f32 - n as f32 / 2.0) * s;
            let col = if (i + j) % 2 == 0 {
                palette::TILE_A
            } else {
                palette::TILE_B
            };
            let z = -0.0005;
            m.quad(
                V::new(x0, y0, z),
                V::new(x0 + s, y0, z),
                V::new(x0 + s, y0 + s, z),
                V::new(x0, y0 + s, z),
                V::z(),
                col,
            );
        }
    }
}

/// Stand of three discs (bottom r 10 cm, upper two r 8 cm) held by four posts 12 cm long,
/// r 0.8 cm (thesis §2.2.3), and the column through them up to the hub.
fn stand(m: &mut Mesh, g: &RigGeometry, psi: f32) {
    let z = |h: f32| V::new(0.0, 0.0, h);
    m.cylinder(z(0.0), z(0.008), 0.10, palette::STAND, 64);
    m.cylinder(z(0.062), z(0.068), 0.08, palette::STAND, 64);
    m.cylinder(z(0.128), z(0.136), 0.08, palette::STAND, 64);
    for k in 0..4 {
        let a = std::f32::consts::FRAC_PI_4 + std::f32::consts::FRAC_PI_2 * k as f32;
        let c = V::new(0.058 * a.cos(), 0.058 * a.sin(), 0.0);
        m.cylinder(c + z(0.008), c + z(0.128), 0.008, palette::POST, 20);
    }
    // Column (turns with yaw) and column joint (10×10×10 mm, Table 2.2).
    m.cylinder(z(0.0), z(g.pivot_height - 0.005), 0.005, palette::STEEL, 20);
    let yaw = Rotation3::from_axis_angle(&V::z_axis(), psi);
    let rot = *yaw.matrix();
    m.cuboid(
        z(g.pivot_height),
        &rot,
        V::new(0.005, 0.005, 0.006),
        palette::ALU,
    );
    // Pitch axle through the column joint and the fuselage joint.
    let a = yaw * V::new(0.0, 0.006, 0.0) + z(g.pivot_height);
    let b = yaw * V::new(0.0, -g.axle_offset - 0.007, 0.0) + z(g.pivot_height);
    m.cylinder(a, b, 0.0025, palette::STEEL, 16);
}

/// Beams, fuselage joint and both motor units at (θ, ψ). With `ghost` every part is drawn in
/// that one translucent colour (and propellers as plain discs).
fn fuselage(
    m: &mut Mesh,
    g: &RigGeometry,
    theta: f32,
    psi: f32,
    props: Option<(&PerMotor<f32>, &PerMotor<f32>, &RigViewOptions)>,
    ghost: Option<Rgba>,
) {
    let rot = RigGeometry::world_from_body(theta, psi);
    let o = g.pivot(psi);
    let w = |x: f32, y: f32, zz: f32| o + rot * V::new(x, y, zz);
    let c = |col: Rgba| ghost.unwrap_or(col);
    let r = g.beam_radius;
    let rm = *rot.matrix();
    // Fuselage joint 10×8×10 mm (Table 2.2).
    m.cuboid(o, &rm, V::new(0.005, 0.004, 0.005), c(palette::ALU));
    m.cylinder(
        w(0.004, 0.0, 0.0),
        w(g.l_m, 0.0, 0.0),
        r,
        c(palette::STEEL),
        18,
    );
    m.cylinder(
        w(-0.004, 0.0, 0.0),
        w(-g.l_t, 0.0, 0.0),
        r,
        c(palette::STEEL),
        18,
    );
    m.cylinder(
        w(0.0, 0.0, -0.004),
        w(0.0, 0.0, -g.l_c),
        r,
        c(palette::STEEL),
        18,
    );
    // Counterweight at the end of its beam (its mass m_cm is identified, its size assumed).
    m.cylinder(
        w(0.0, 0.0, -g.l_c + 0.03),
        w(0.0, 0.0, -g.l_c),
        0.013,
        c(palette::BRASS),
        24,
    );

    // Pitch unit at the main-beam tip: bed in the horizontal plane, the "down" motor on top
    // (its prop blows downward and lifts the beam end), the "up" motor below.
    let tip = w(g.l_m, 0.0, 0.0);
    let bz = rot * V::z();
    m.cuboid(
        tip,
        &rm,
        V::new(0.017, 0.017, 0.003),
        c(palette::PITCH_UNIT),
    );
    motor(m, g, tip, bz, 0, props, ghost);
    motor(m, g, tip, -bz, 1, props, ghost);

    // Yaw unit at the tail-beam tip: bed in the vertical plane, motors thrusting sideways.
    // +ψ turns the tail tip toward −y, so the "left" motor (+ψ torque) pushes toward −y.
    let tail = w(-g.l_t, 0.0, 0.0);
    let by = rot * V::y();
    m.cuboid(tail, &rm, V::new(0.017, 0.003, 0.017), c(palette::YAW_UNIT));
    motor(m, g, tail, -by, 2, props, ghost);
    motor(m, g, tail, by, 3, props, ghost);
}

/// One motor on a bed at `bed`, its shaft along `axis`, with its propeller. `k`: 0 down,
/// 1 up, 2 left, 3 right.
fn motor(
    m: &mut Mesh,
    g: &RigGeometry,
    bed: V,
    axis: V,
    k: usize,
    props: Option<(&PerMotor<f32>, &PerMotor<f32>, &RigViewOptions)>,
    ghost: Option<Rgba>,
) {
    let c = |col: Rgba| ghost.unwrap_or(col);
    let can0 = bed + axis * 0.003;
    let can1 = bed + axis * 0.021;
    m.cylinder(can0, can1, 0.0125, c(palette::MOTOR), 24);
    let hub = bed + axis * 0.026;
    m.cylinder(can1, hub, 0.0025, c(palette::STEEL), 10);
    // The ghost has no propellers (their discs would hide the real rig).
    let Some((spin, rpm, opts)) = props else {
        return;
    };
    let pick = |p: &PerMotor<f32>| match k {
        0 => p.down,
        1 => p.up,
        2 => p.left,
        _ => p.right,
    };
    m.cylinder(
        hub - axis * 0.002,
        hub + axis * 0.004,
        0.006,
        palette::MOTOR,
        16,
    );
    if pick(rpm) >= opts.blur_rpm {
        m.disc(hub, axis, g.prop_radius, palette::BLUR, 48);
        return;
    }
    let (p, q) = perpendicular_basis(axis);
    let phase = pick(spin);
    for b in 0..3 {
        let a = phase + std::f32::consts::TAU * b as f32 / 3.0;
        let dir = p * a.cos() + q * a.sin();
        let side = axis.cross(&dir);
        // Blade: a thin plate, slightly pitched about its own axis.
        let pitch = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(dir), 0.35);
        let side = pitch * side;
        let normal = dir.cross(&side);
        let rot = Matrix3::from_columns(&[dir, side, normal]);
        let mid = hub + dir * (g.prop_radius * 0.5 + 0.003);
        m.cuboid(
            mid,
            &rot,
            V::new(g.prop_radius * 0.5 - 0.003, 0.0065, 0.0008),
            palette::BLADE,
        );
    }
}

fn thrust_arrows(
    m: &mut Mesh,
    g: &RigGeometry,
    theta: f32,
    psi: f32,
    thrust: &PerMotor<f64>,
    opts: &RigViewOptions,
) {
    let rot = RigGeometry::world_from_body(theta, psi);
    let o = g.pivot(psi);
    let (bz, by) = (rot * V::z(), rot * V::y());
    let tip = o + rot * V::new(g.l_m, 0.0, 0.0);
    let tail = o + rot * V::new(-g.l_t, 0.0, 0.0);
    let arrows = [
        (tip, bz, thrust.down, palette::PUSH_POS),
        (tip, -bz, thrust.up, palette::PUSH_NEG),
        (tail, -by, thrust.left, palette::PUSH_POS),
        (tail, by, thrust.right, palette::PUSH_NEG),
    ];
    for (at, dir, t, col) in arrows {
        if !t.is_finite() || t <= 0.002 {
            continue;
        }
        let len = (t as f32 * opts.thrust_scale_m_per_n).min(0.35);
        // Start just past the propeller so the arrow is never hidden by the blur disc.
        m.arrow(at + dir * 0.032, dir, len.max(0.012), 0.0026, col);
    }
}

/// The ±θ_max range as an arc of radius l_m + 3 cm in the pitch plane, red ends at the stops.
fn pitch_stops(m: &mut Mesh, g: &RigGeometry, psi: f32) {
    let o = g.pivot(psi);
    let yaw = Rotation3::from_axis_angle(&V::z_axis(), psi);
    let rad = g.l_m + 0.03;
    let n = 48;
    let pts: Vec<V> = (0..=n)
        .map(|i| {
            let t = -g.theta_max_rad + 2.0 * g.theta_max_rad * i as f32 / n as f32;
            o + yaw * V::new(rad * t.cos(), 0.0, rad * t.sin())
        })
        .collect();
    m.tube(&pts, 0.0012, |_| palette::STOP_ARC);
    for s in [-1.0f32, 1.0] {
        let t = s * g.theta_max_rad;
        let d = yaw * V::new(t.cos(), 0.0, t.sin());
        m.cylinder(
            o + d * (rad - 0.012),
            o + d * (rad + 0.012),
            0.0022,
            palette::STOP_END,
            10,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn main_tip_rises_with_pitch_and_turns_ccw_with_yaw() {
        let g = RigGeometry::default();
        let level = g.main_tip(0.0, 0.0);
        assert!((level[0] - g.l_m).abs() < 1e-6);
        assert!((level[2] - g.pivot_height).abs() < 1e-6);
        let up = g.main_tip(30f64.to_radians(), 0.0);
        assert!((up[2] - (g.pivot_height + g.l_m * 0.5)).abs() < 1e-5);
        let turned = g.main_tip(0.0, 90f64.to_radians());
        assert!(
            turned[1] > 0.2,
            "ψ = +90° puts the main beam on +y: {turned:?}"
        );
    }

    #[test]
    fn scene_has_opaque_and_translucent_parts_and_no_nan() {
        let mut pose = RigPose::at_attitude_deg(20.0, 10.0);
        pose.reference_rad = Some((0.0, 0.0));
        pose.motor_rpm.down = 5000.0;
        pose.thrust_n.down = 0.8;
        let mut trail = RigTrail::default();
        trail.push(&RigPose::at_attitude_deg(0.0, 0.0));
        trail.push(&pose);
        let m = build_rig_scene(
            &RigGeometry::default(),
            &pose,
            Some(&trail),
            &RigViewOptions::default(),
        );
        assert!(m.opaque.len() > 1000 && !m.translucent.is_empty());
        assert!(m.opaque.iter().chain(&m.translucent).all(|v| v
            .position
            .iter()
            .chain(&v.normal)
            .all(|x| x.is_finite())));
    }

    #[test]
    fn nan_pose_still_builds_a_finite_scene() {
        let pose = RigPose::at_attitude(f64::NAN, f64::INFINITY);
        let m = build_rig_scene(
            &RigGeometry::default(),
            &pose,
            None,
            &RigViewOptions::default(),
        );
        assert!(m
            .opaque
            .iter()
            .all(|v| v.position.iter().all(|x| x.is_finite())));
    }
}
