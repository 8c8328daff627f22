//! The fuzzy-surface widgets: the lit 3D surface with labelled axes (drawn by the renderer in
//! an egui paint callback) and the 2-D heat map with its colour bar, with the live operating
//! point on both.
//!
//! Must not: compute the surface (the parent module's `FuzzySurface` holds it).

use super::*;

/// Draw the surface view into the space `ui` has left; returns the response of the plot area.
///
/// `op` is the live operating point (drawn as a marker on each surface) or `None`.
pub fn surface_view_ui(
    ui: &mut egui::Ui,
    surface: &FuzzySurface,
    op: Option<OperatingPoint>,
    state: &mut SurfaceViewState,
) -> egui::Response {
    if state.show_controls {
        // Wrapped: in a narrow panel the row folds instead of widening the panel.
        ui.horizontal_wrapped(|ui| {
            ui.selectable_value(&mut state.mode, SurfaceMode::Surface3d, "3D surface");
            ui.selectable_value(&mut state.mode, SurfaceMode::HeatMap, "Heat map");
            ui.separator();
            ui.selectable_value(
                &mut state.motor,
                SurfaceMotor::Positive,
                surface.positive_motor.as_str(),
            );
            ui.selectable_value(
                &mut state.motor,
                SurfaceMotor::Negative,
                surface.negative_motor.as_str(),
            );
            ui.selectable_value(&mut state.motor, SurfaceMotor::Both, "both");
            if state.mode == SurfaceMode::Surface3d {
                ui.separator();
                ui.weak("drag: orbit · scroll: zoom · double-click: reset");
            }
        });
    }
    let size = ui.available_size().max(egui::vec2(120.0, 80.0));
    let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
    if let Err(e) = surface.validate() {
        ui.painter_at(rect).text(
            rect.center(),
            egui::Align2::CENTER_CENTER,
            format!("{e}"),
            egui::FontId::proportional(14.0),
            ui.visuals().error_fg_color,
        );
        return response;
    }
    if state.mode == SurfaceMode::Surface3d {
        state.camera.handle_input(ui, &response);
    }
    // Colour bar on the right, panels share the rest.
    let bar_w = 64.0;
    let plots = egui::Rect::from_min_max(rect.min, egui::pos2(rect.right() - bar_w, rect.bottom()));
    let motors: &[bool] = match state.motor {
        SurfaceMotor::Positive => &[true],
        SurfaceMotor::Negative => &[false],
        SurfaceMotor::Both => &[true, false],
    };
    // Two motors side by side in a wide area, one above the other in a tall one (a side
    // panel): each surface then gets a landscape box, which its camera fills.
    let n = motors.len() as f32;
    let stacked = motors.len() > 1 && plots.height() > plots.width();
    let cell = if stacked {
        egui::vec2(plots.width(), plots.height() / n)
    } else {
        egui::vec2(plots.width() / n, plots.height())
    };
    for (k, &positive) in motors.iter().enumerate() {
        let offset = if stacked {
            egui::vec2(0.0, cell.y * k as f32)
        } else {
            egui::vec2(cell.x * k as f32, 0.0)
        };
        let r = egui::Rect::from_min_size(plots.min + offset, cell).shrink(2.0);
        let name = if positive {
            &surface.positive_motor
        } else {
            &surface.negative_motor
        };
        let title = format!("{} — {name}", surface.title);
        match state.mode {
            SurfaceMode::Surface3d => surface_3d(
                ui,
                response.id.with(k),
                r,
                surface,
                positive,
                op,
                &state.camera,
                &title,
            ),
            SurfaceMode::HeatMap => heat_map(ui, r, surface, positive, op, &title),
        }
    }
    color_bar(
        ui,
        egui::Rect::from_min_max(egui::pos2(rect.right() - bar_w, rect.top()), rect.max),
    );
    response
}

fn text_colors(ui: &egui::Ui) -> (egui::Color32, egui::Color32) {
    if ui.visuals().dark_mode {
        (egui::Color32::from_gray(230), egui::Color32::from_gray(160))
    } else {
        (egui::Color32::from_gray(20), egui::Color32::from_gray(90))
    }
}

#[allow(clippy::too_many_arguments)]
fn surface_3d(
    ui: &egui::Ui,
    id: egui::Id,
    rect: egui::Rect,
    s: &FuzzySurface,
    positive: bool,
    op: Option<OperatingPoint>,
    cam: &OrbitCamera,
    title: &str,
) {
    let (text, _) = text_colors(ui);
    let painter = ui.painter_at(rect);
    painter.text(
        rect.center(),
        egui::Align2::CENTER_CENTER,
        "3D view unavailable: the wgpu renderer is not registered",
        egui::FontId::proportional(13.0),
        text,
    );
    let (top, bottom) = if ui.visuals().dark_mode {
        (
            egui::Color32::from_rgb(40, 44, 52),
            egui::Color32::from_rgb(22, 24, 28),
        )
    } else {
        (
            egui::Color32::from_rgb(250, 250, 252),
            egui::Color32::from_rgb(226, 230, 236),
        )
    };
    // Narrow panels (two side by side) step back so the whole box and its labels fit.
    let aspect = rect.width() / rect.height().max(1.0);
    let mut cam = *cam;
    cam.distance_m *= (1.15 / aspect).max(1.0);
    let cam = &cam;
    let mut frame = SceneFrame::new(id, rect, cam, top, bottom);
    frame.push(Pipeline::Surface, &surface_vertices(s, positive));
    let mut extra = Mesh::default();
    let floor_col = if ui.visuals().dark_mode {
        [0.30, 0.32, 0.36, 1.0]
    } else {
        [0.80, 0.82, 0.85, 1.0]
    };
    extra.cuboid(
        Vector3::new(0.0, 0.0, -0.004),
        &nalgebra::Matrix3::identity(),
        Vector3::new(0.5, 0.5, 0.003),
        floor_col,
    );
    let marker = op.and_then(|o| {
        let dc = s.value_at(positive, o.e_deg, o.edot_deg_s)?;
        Some((o, dc))
    });
    if let Some((o, dc)) = marker {
        let p = world(o.e_deg, o.edot_deg_s, dc);
        extra.sphere(p, 0.024, [1.0, 0.15, 0.1, 1.0], 20);
        extra.cylinder(
            Vector3::new(p.x, p.y, 0.0),
            p,
            0.003,
            [1.0, 0.95, 0.9, 1.0],
            10,
        );
    }
    frame.push_mesh(&extra);
    painter.add(frame.into_shape());

    // Axes along the box edges nearest the eye, drawn over the scene.
    let eye = cam.eye();
    let xf = if eye[0] >= 0.0 { 0.5 } else { -0.5 };
    let yf = if eye[1] >= 0.0 { 0.5 } else { -0.5 };
    let proj = |v: [f32; 3]| cam.project(v, rect);
    let stroke = egui::Stroke::new(1.2, text);
    let small = egui::FontId::proportional(12.0);
    let label_font = egui::FontId::proportional(14.0);
    let line = |a: [f32; 3], b: [f32; 3]| {
        if let (Some(a), Some(b)) = (proj(a), proj(b)) {
            painter.line_segment([a, b], stroke);
        }
    };
    line([-0.5, yf, 0.0], [0.5, yf, 0.0]);
    line([xf, -0.5, 0.0], [xf, 0.5, 0.0]);
    // Vertical axis at the left corner, away from the e and ė labels.
    let zc = [xf, -yf, 0.0];
    line(zc, [zc[0], zc[1], BOX_HEIGHT]);
    let ticks = [-90.0f32, -45.0, 0.0, 45.0, 90.0];
    let put = |p: [f32; 3], s: String, font: &egui::FontId, c: egui::Color32| {
        if let Some(q) = proj(p) {
            painter.text(q, egui::Align2::CENTER_CENTER, s, font.clone(), c);
        }
    };
    for t in ticks {
        let x = t / 180.0;
        line([x, yf, 0.0], [x, yf * 1.06, 0.0]);
        put([x, yf * 1.18, 0.0], format!("{t:.0}"), &small, text);
        line([xf, x, 0.0], [xf * 1.06, x, 0.0]);
        put([xf * 1.18, x, 0.0], format!("{t:.0}"), &small, text);
    }
    put([0.0, yf * 1.42, 0.0], "e [deg]".into(), &label_font, text);
    put([xf * 1.42, 0.0, 0.0], "ė [deg/s]".into(), &label_font, text);
    for k in 0..=5 {
        let z = BOX_HEIGHT * k as f32 / 5.0;
        let (ox, oy) = (xf * 0.06, -yf * 0.06);
        line([zc[0], zc[1], z], [zc[0] + ox * 0.5, zc[1] + oy * 0.5, z]);
        put(
            [zc[0] + ox * 1.9, zc[1] + oy * 1.9, z],
            format!("{}", k * 20),
            &small,
            text,
        );
    }
    // The axis title above the top of the axis and its "100", whatever the scale.
    let top = [zc[0], zc[1], BOX_HEIGHT];
    let tick = [zc[0] + xf * 0.06 * 1.9, zc[1] - yf * 0.06 * 1.9, BOX_HEIGHT];
    if let (Some(a), Some(b)) = (proj(top), proj(tick)) {
        painter.text(
            egui::pos2(a.x, a.y.min(b.y) - 9.0),
            egui::Align2::CENTER_BOTTOM,
            "DC [%]",
            label_font.clone(),
            text,
        );
    }
    painter.text(
        rect.center_top() + egui::vec2(0.0, 6.0),
        egui::Align2::CENTER_TOP,
        title,
        egui::FontId::proportional(15.0),
        text,
    );
    if let Some((o, dc)) = marker {
        painter.text(
            rect.left_bottom() + egui::vec2(6.0, -6.0),
            egui::Align2::LEFT_BOTTOM,
            format!(
                "operating point: e {:+.1}°, ė {:+.1}°/s, DC {dc:.1} %",
                tenths(o.e_deg),
                tenths(o.edot_deg_s)
            ),
            small.clone(),
            text,
        );
    }
}

/// `v` rounded to tenths, never −0 (so a read-out shows "+0.0", not "-0.0").
fn tenths(v: f64) -> f64 {
    (v * 10.0).round() / 10.0 + 0.0
}

fn heat_map(
    ui: &egui::Ui,
    rect: egui::Rect,
    s: &FuzzySurface,
    positive: bool,
    op: Option<OperatingPoint>,
    title: &str,
) {
    let (text, _) = text_colors(ui);
    let painter = ui.painter_at(rect);
    let small = egui::FontId::proportional(12.0);
    let label_font = egui::FontId::proportional(14.0);
    painter.text(
        rect.center_top() + egui::vec2(0.0, 6.0),
        egui::Align2::CENTER_TOP,
        title,
        egui::FontId::proportional(15.0),
        text,
    );
    // Square plot area with room for ticks and labels.
    let avail = rect.shrink2(egui::vec2(30.0, 30.0));
    let side = (avail.width() - 30.0).min(avail.height() - 40.0).max(20.0);
    let plot = egui::Rect::from_center_size(
        egui::pos2(avail.center().x + 15.0, avail.center().y + 4.0),
        egui::vec2(side, side),
    );
    let (e0, e1) = (s.e_deg[0], s.e_deg[s.e_deg.len() - 1]);
    let (d0, d1) = (s.edot_deg_s[0], s.edot_deg_s[s.edot_deg_s.len() - 1]);
    let sx = |e: f64| plot.left() + ((e - e0) / (e1 - e0)) as f32 * plot.width();
    let sy = |d: f64| plot.bottom() - ((d - d0) / (d1 - d0)) as f32 * plot.height();
    let nd = s.edot_deg_s.len();
    let vals = s.values(positive);
    let mut mesh = egui::Mesh::default();
    for (i, &e) in s.e_deg.iter().enumerate() {
        for (j, &d) in s.edot_deg_s.iter().enumerate() {
            mesh.colored_vertex(
                egui::pos2(sx(e), sy(d)),
                viridis((vals[i * nd + j] / 100.0) as f32),
            );
        }
    }
    for i in 0..s.e_deg.len() - 1 {
        for j in 0..nd - 1 {
            let a = (i * nd + j) as u32;
            let b = ((i + 1) * nd + j) as u32;
            mesh.add_triangle(a, b, b + 1);
            mesh.add_triangle(a, b + 1, a + 1);
        }
    }
    painter.add(egui::Shape::mesh(mesh));
    // Rule-cell grid at the input set centres.
    let grid = egui::Stroke::new(0.6, egui::Color32::from_black_alpha(90));
    for k in 0..9 {
        let v = -90.0 + 22.5 * f64::from(k);
        if v > e0 && v < e1 {
            painter.line_segment(
                [
                    egui::pos2(sx(v), plot.top()),
                    egui::pos2(sx(v), plot.bottom()),
                ],
                grid,
            );
        }
        if v > d0 && v < d1 {
            painter.line_segment(
                [
                    egui::pos2(plot.left(), sy(v)),
                    egui::pos2(plot.right(), sy(v)),
                ],
                grid,
            );
        }
    }
    painter.rect_stroke(
        plot,
        0.0,
        egui::Stroke::new(1.0, text),
        egui::StrokeKind::Outside,
    );
    for t in [-90.0, -45.0, 0.0, 45.0, 90.0] {
        if t >= e0 && t <= e1 {
            let x = sx(t);
            painter.line_segment(
                [
                    egui::pos2(x, plot.bottom()),
                    egui::pos2(x, plot.bottom() + 4.0),
                ],
                egui::Stroke::new(1.0, text),
            );
            painter.text(
                egui::pos2(x, plot.bottom() + 6.0),
                egui::Align2::CENTER_TOP,
                format!("{t:.0}"),
                small.clone(),
                text,
            );
        }
        if t >= d0 && t <= d1 {
            let y = sy(t);
            painter.line_segment(
                [egui::pos2(plot.left() - 4.0, y), egui::pos2(plot.left(), y)],
                egui::Stroke::new(1.0, text),
            );
            painter.text(
                egui::pos2(plot.left() - 6.0, y),
                egui::Align2::RIGHT_CENTER,
                format!("{t:.0}"),
                small.clone(),
                text,
            );
        }
    }
    painter.text(
        egui::pos2(plot.center().x, plot.bottom() + 22.0),
        egui::Align2::CENTER_TOP,
        "e [deg]",
        label_font.clone(),
        text,
    );
    painter.add(egui::Shape::Text(
        egui::epaint::TextShape::new(
            egui::pos2(plot.left() - 44.0, plot.center().y + 30.0),
            painter.layout_no_wrap("ė [deg/s]".into(), label_font, text),
            text,
        )
        .with_angle(-std::f32::consts::FRAC_PI_2),
    ));
    if let Some(o) = op {
        if let Some(dc) = s.value_at(positive, o.e_deg, o.edot_deg_s) {
            let p = egui::pos2(sx(o.e_deg.clamp(e0, e1)), sy(o.edot_deg_s.clamp(d0, d1)));
            painter.circle(
                p,
                5.0,
                egui::Color32::from_rgb(255, 40, 25),
                egui::Stroke::new(1.5, egui::Color32::WHITE),
            );
            painter.text(
                rect.left_bottom() + egui::vec2(6.0, -6.0),
                egui::Align2::LEFT_BOTTOM,
                format!(
                    "operating point: e {:+.1}°, ė {:+.1}°/s, DC {dc:.1} %",
                    tenths(o.e_deg),
                    tenths(o.edot_deg_s)
                ),
                small.clone(),
                text,
            );
        }
    }
}

fn color_bar(ui: &egui::Ui, rect: egui::Rect) {
    let (text, _) = text_colors(ui);
    let painter = ui.painter_at(rect);
    let bar = egui::Rect::from_min_max(
        egui::pos2(rect.left() + 8.0, rect.top() + 40.0),
        egui::pos2(rect.left() + 22.0, rect.bottom() - 40.0),
    );
    if bar.height() < 20.0 {
        return;
    }
    let mut mesh = egui::Mesh::default();
    let n = 32;
    for k in 0..=n {
        let t = k as f32 / n as f32;
        let y = bar.bottom() - t * bar.height();
        let c = viridis(t);
        mesh.colored_vertex(egui::pos2(bar.left(), y), c);
        mesh.colored_vertex(egui::pos2(bar.right(), y), c);
        if k > 0 {
            let i = (2 * k) as u32;
            mesh.add_triangle(i - 2, i - 1, i + 1);
            mesh.add_triangle(i - 2, i + 1, i);
        }
    }
    painter.add(egui::Shape::mesh(mesh));
    painter.rect_stroke(
        bar,
        0.0,
        egui::Stroke::new(1.0, text),
        egui::StrokeKind::Outside,
    );
    for k in 0..=5 {
        let y = bar.bottom() - bar.height() * k as f32 / 5.0;
        painter.text(
            egui::pos2(bar.right() + 4.0, y),
            egui::Align2::LEFT_CENTER,
            format!("{}", k * 20),
            egui::FontId::proportional(12.0),
            text,
        );
    }
    painter.text(
        egui::pos2(bar.center().x + 6.0, bar.top() - 8.0),
        egui::Align2::CENTER_BOTTOM,
        "DC [%]",
        egui::FontId::proportional(13.0),
        text,
    );
}
