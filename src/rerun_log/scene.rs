//! The 3D side of the rerun log: the rig as simple shapes under a transform hierarchy (yaw
//! about the column, pitch about the axle), its attitude over time as transform columns, and
//! the fuzzy control surfaces as meshes.

use super::{log_err, RerunError, TIMELINE};
use crate::control::fuzzy::{surface, RuleTable};
use crate::model::RigGeometry;
use nalgebra::Vector3;

type V = Vector3<f32>;

/// Roots of the two rig hierarchies: the measured/true rig and the reference ghost.
pub const RIG_ROOTS: [&str; 2] = ["rig", "reference"];

const STEEL: [u8; 4] = [190, 194, 204, 255];
const STAND: [u8; 4] = [77, 82, 95, 255];
const PITCH_UNIT: [u8; 4] = [230, 118, 31, 255];
const YAW_UNIT: [u8; 4] = [46, 118, 230, 255];
const BRASS: [u8; 4] = [204, 163, 66, 255];
const PROP: [u8; 4] = [40, 40, 44, 200];
const GHOST: [u8; 4] = [90, 217, 255, 70];

/// Capsule of radius `r` from `a` to `b`: rerun capsules start at their translation and run
/// along +z, so the pair is turned into (length, translation, rotation of +z onto b − a).
struct Capsules {
    lengths: Vec<f32>,
    radii: Vec<f32>,
    translations: Vec<[f32; 3]>,
    rotations: Vec<rerun::RotationAxisAngle>,
    colors: Vec<rerun::Color>,
}

impl Capsules {
    fn new() -> Self {
        Self {
            lengths: vec![],
            radii: vec![],
            translations: vec![],
            rotations: vec![],
            colors: vec![],
        }
    }

    fn push(&mut self, a: V, b: V, r: f32, color: [u8; 4]) {
        let d = b - a;
        let len = d.norm();
        let (axis, angle) = rotation_from_z(d);
        self.lengths.push(len);
        self.radii.push(r);
        self.translations.push([a.x, a.y, a.z]);
        self.rotations.push(rerun::RotationAxisAngle::new(
            axis,
            rerun::Angle::from_radians(angle),
        ));
        self.colors.push(rgba(color));
    }

    fn archetype(self) -> rerun::Capsules3D {
        rerun::Capsules3D::from_lengths_and_radii(self.lengths, self.radii)
            .with_translations(self.translations)
            .with_rotation_axis_angles(self.rotations)
            .with_colors(self.colors)
    }
}

fn rgba(c: [u8; 4]) -> rerun::Color {
    rerun::Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3])
}

/// Axis and angle turning +z onto `d`.
fn rotation_from_z(d: V) -> ([f32; 3], f32) {
    let z = V::z();
    let n = d.norm();
    if n < 1e-9 {
        return ([1.0, 0.0, 0.0], 0.0);
    }
    let u = d / n;
    let axis = z.cross(&u);
    let s = axis.norm();
    let c = z.dot(&u);
    if s < 1e-7 {
        // Parallel or antiparallel to z: any perpendicular axis.
        return (
            [1.0, 0.0, 0.0],
            if c > 0.0 { 0.0 } else { std::f32::consts::PI },
        );
    }
    let a = axis / s;
    ([a.x, a.y, a.z], s.atan2(c))
}

/// Disc-shaped cylinders (propellers, stand plates) of radius `r`, thickness `h`, at `centers`
/// with their axis along `axis`.
fn discs(centers: &[V], r: f32, h: f32, axis: V, color: [u8; 4]) -> rerun::Cylinders3D {
    let (ax, angle) = rotation_from_z(axis);
    rerun::Cylinders3D::from_lengths_and_radii(vec![h; centers.len()], vec![r; centers.len()])
        .with_centers(centers.iter().map(|c| [c.x, c.y, c.z]).collect::<Vec<_>>())
        .with_rotation_axis_angles(vec![
            rerun::RotationAxisAngle::new(
                ax,
                rerun::Angle::from_radians(angle)
            );
            centers.len()
        ])
        .with_colors(vec![rgba(color); centers.len()])
}

/// The stand and, for both hierarchies, the beams and motor units in their body frames
/// (static: only the transforms move).
pub fn log_static_rig(
    rec: &rerun::RecordingStream,
    g: &RigGeometry,
    roots: &[&str],
) -> Result<(), RerunError> {
    rec.log_static("/", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
        .map_err(log_err("/"))?;
    // Stand: three discs and the column (world frame; thesis Fig. 2.4 proportions).
    let plates = [
        V::new(0.0, 0.0, 0.01),
        V::new(0.0, 0.0, 0.05),
        V::new(0.0, 0.0, 0.09),
    ];
    rec.log_static(
        "rig/stand/plates",
        &discs(&plates, 0.09, 0.012, V::z(), STAND),
    )
    .map_err(log_err("rig/stand/plates"))?;
    let mut column = Capsules::new();
    column.push(
        V::new(0.0, 0.0, 0.09),
        V::new(0.0, 0.0, g.pivot_height - 0.02),
        0.008,
        STEEL,
    );
    rec.log_static("rig/stand/column", &column.archetype())
        .map_err(log_err("rig/stand/column"))?;

    for &root in roots {
        let ghost = root == "reference";
        let col = |c: [u8; 4]| if ghost { GHOST } else { c };
        let body = format!("{root}/yaw/pitch");
        let mut beams = Capsules::new();
        let r = g.beam_radius;
        beams.push(V::zeros(), V::new(g.l_m, 0.0, 0.0), r, col(STEEL));
        beams.push(V::zeros(), V::new(-g.l_t, 0.0, 0.0), r, col(STEEL));
        beams.push(V::zeros(), V::new(0.0, 0.0, -g.l_c), r, col(STEEL));
        rec.log_static(format!("{body}/beams"), &beams.archetype())
            .map_err(log_err(&body))?;
        // Motor units: a housing box at each beam tip; the pitch unit's props face ±z (thrust
        // lifts or lowers the main beam), the yaw unit's face ±y (thrust turns the rig).
        let units = rerun::Boxes3D::from_centers_and_half_sizes(
            [[g.l_m, 0.0, 0.0], [-g.l_t, 0.0, 0.0], [0.0, 0.0, -g.l_c]],
            [
                [0.03, 0.02, 0.035],
                [0.03, 0.035, 0.02],
                [0.018, 0.018, 0.018],
            ],
        )
        .with_colors([col(PITCH_UNIT), col(YAW_UNIT), col(BRASS)].map(rgba));
        rec.log_static(format!("{body}/units"), &units)
            .map_err(log_err(&body))?;
        let off = 0.045;
        let pitch_props = [V::new(g.l_m, 0.0, off), V::new(g.l_m, 0.0, -off)];
        let yaw_props = [V::new(-g.l_t, off, 0.0), V::new(-g.l_t, -off, 0.0)];
        rec.log_static(
            format!("{body}/pitch_props"),
            &discs(&pitch_props, g.prop_radius, 0.003, V::z(), col(PROP)),
        )
        .map_err(log_err(&body))?;
        rec.log_static(
            format!("{body}/yaw_props"),
            &discs(&yaw_props, g.prop_radius, 0.003, V::y(), col(PROP)),
        )
        .map_err(log_err(&body))?;
    }
    Ok(())
}

/// Transform columns of both hierarchies for the buffered rows: `…/yaw` turns ψ about z,
/// `…/yaw/pitch` sits at the pivot and turns −θ about y (world_from_body = R_z(ψ) R_y(−θ),
/// SPEC §0, as [`RigGeometry`]). `attitude` holds (θ, ψ, θ_r, ψ_r) [rad] per row.
pub fn send_attitudes(
    rec: &rerun::RecordingStream,
    g: &RigGeometry,
    roots: &[&str],
    times: &[f64],
    attitude: &[[f64; 4]],
) -> Result<(), RerunError> {
    let pivot = g.pivot(0.0);
    for (k, root) in roots.iter().enumerate() {
        let (ti, pi) = (2 * k, 2 * k + 1);
        let yaw_entity = format!("{root}/yaw");
        let yaw = rerun::Transform3D::update_fields()
            .with_many_rotation_axis_angle(attitude.iter().map(|a| {
                rerun::RotationAxisAngle::new(
                    [0.0, 0.0, 1.0],
                    rerun::Angle::from_radians(a[pi] as f32),
                )
            }))
            .columns_of_unit_batches()
            .map_err(log_err(&yaw_entity))?;
        let time = || rerun::TimeColumn::new_duration_secs(TIMELINE, times.iter().copied());
        rec.send_columns(yaw_entity.as_str(), [time()], yaw)
            .map_err(log_err(&yaw_entity))?;
        let pitch_entity = format!("{root}/yaw/pitch");
        let pitch = rerun::Transform3D::update_fields()
            .with_many_translation(attitude.iter().map(|_| [pivot.x, pivot.y, pivot.z]))
            .with_many_rotation_axis_angle(attitude.iter().map(|a| {
                rerun::RotationAxisAngle::new(
                    [0.0, 1.0, 0.0],
                    rerun::Angle::from_radians(-(a[ti] as f32)),
                )
            }))
            .columns_of_unit_batches()
            .map_err(log_err(&pitch_entity))?;
        rec.send_columns(pitch_entity.as_str(), [time()], pitch)
            .map_err(log_err(&pitch_entity))?;
    }
    Ok(())
}

/// Grid points per side of a logged fuzzy surface.
pub const SURFACE_GRID: usize = 37;

/// Height colour: blue (0 %) → green → yellow → red (100 %).
fn height_color(dc: f64) -> rerun::Color {
    let t = (dc / 100.0).clamp(0.0, 1.0) as f32;
    let stops = [
        [0.19, 0.30, 0.85],
        [0.12, 0.70, 0.55],
        [0.95, 0.85, 0.20],
        [0.88, 0.22, 0.15],
    ];
    let x = t * 3.0;
    let i = (x.floor() as usize).min(2);
    let f = x - i as f32;
    let c: Vec<u8> = (0..3)
        .map(|k| ((stops[i][k] * (1.0 - f) + stops[i + 1][k] * f) * 255.0).round() as u8)
        .collect();
    rerun::Color::from_rgb(c[0], c[1], c[2])
}

/// Both motors' surfaces of one axis (thesis Fig. 4.11/4.12) as meshes over a unit square:
/// x = e/90, y = ė/90 (normalised universe), z = DC/100.
pub fn log_fuzzy_surface(
    rec: &rerun::RecordingStream,
    base: &str,
    table: &RuleTable,
) -> Result<(), RerunError> {
    let n = SURFACE_GRID;
    let pts = surface(table, n);
    let mut indices = Vec::with_capacity(2 * (n - 1) * (n - 1));
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            let a = (i * n + j) as u32;
            let b = a + 1;
            let c = a + n as u32;
            let d = c + 1;
            indices.push([a, c, b]);
            indices.push([b, c, d]);
        }
    }
    for (name, pick) in [
        (
            "positive_motor",
            (|p: &crate::control::fuzzy::SurfacePoint| p.positive_motor_dc) as fn(&_) -> f64,
        ),
        ("negative_motor", |p| p.negative_motor_dc),
    ] {
        let positions: Vec<[f32; 3]> = pts
            .iter()
            .map(|p| {
                [
                    (p.e_deg / 90.0) as f32,
                    (p.edot_deg_s / 90.0) as f32,
                    (pick(p) / 100.0) as f32,
                ]
            })
            .collect();
        let colors: Vec<rerun::Color> = pts.iter().map(|p| height_color(pick(p))).collect();
        let entity = format!("{base}/{name}");
        rec.log_static(
            entity.as_str(),
            &rerun::Mesh3D::new(positions)
                .with_triangle_indices(indices.clone())
                .with_vertex_colors(colors),
        )
        .map_err(log_err(&entity))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_from_z_turns_z_onto_the_direction() {
        for d in [
            V::new(1.0, 0.0, 0.0),
            V::new(0.0, -2.0, 0.0),
            V::new(0.3, 0.4, -0.5),
            V::new(0.0, 0.0, -1.0),
            V::new(0.0, 0.0, 3.0),
        ] {
            let (axis, angle) = rotation_from_z(d);
            let r = nalgebra::Rotation3::from_axis_angle(
                &nalgebra::Unit::new_normalize(V::new(axis[0], axis[1], axis[2])),
                angle,
            );
            let got = r * V::z();
            assert!((got - d.normalize()).norm() < 1e-5, "{d:?} -> {got:?}");
        }
    }

    #[test]
    fn height_colours_run_from_blue_to_red() {
        let lo = height_color(0.0);
        let hi = height_color(100.0);
        assert_eq!(lo, rerun::Color::from_rgb(48, 77, 217));
        assert_eq!(hi, rerun::Color::from_rgb(224, 56, 38));
    }
}
