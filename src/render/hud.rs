//! Where the rig view's text overlays go, from the measured sizes of the texts alone (no
//! painting here, so the layout is tested without a GPU). Priority when the view is small:
//! the attitude line (always, on one line or stacked), then the motor table (beside it, else
//! below it), then the legend, then the mouse hint (one line, two lines, below the legend, or
//! hidden). No two blocks overlap, and every shown block lies inside the view.
//! Must not: paint or know what the texts say.

use egui::{Pos2, Rect, Vec2};

/// Margin between the view's edge and the text [points].
pub const PAD: f32 = 8.0;
/// Smallest horizontal gap between two blocks side by side [points].
pub const GAP_X: f32 = 12.0;
/// Gap between two blocks stacked vertically [points].
pub const GAP_Y: f32 = 6.0;
/// Height kept free for the rig between the top and the bottom texts [points].
pub const MIN_SCENE_H: f32 = 40.0;

/// The measured sizes of the overlay's blocks [points].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HudSizes {
    /// The attitude line as one line.
    pub head_line: Vec2,
    /// The attitude line stacked (one part per line).
    pub head_stacked: Vec2,
    /// The motor table.
    pub motors: Vec2,
    /// The legend (swatches and labels).
    pub legend: Vec2,
    /// The mouse hint as one line.
    pub hint_line: Vec2,
    /// The mouse hint on two lines.
    pub hint_two_lines: Vec2,
}

/// How the mouse hint is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HintForm {
    /// One line.
    OneLine,
    /// Two lines.
    TwoLines,
}

/// Where each block goes (None: hidden).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HudLayout {
    /// The attitude block, and whether it is stacked.
    pub head: (Rect, bool),
    /// The motor table.
    pub motors: Option<Rect>,
    /// The legend.
    pub legend: Option<Rect>,
    /// The mouse hint and its form.
    pub hint: Option<(Rect, HintForm)>,
}

impl HudLayout {
    /// Every shown block's rectangle.
    pub fn rects(&self) -> Vec<Rect> {
        let mut v = vec![self.head.0];
        v.extend(self.motors);
        v.extend(self.legend);
        v.extend(self.hint.map(|(r, _)| r));
        v
    }
}

#[derive(Clone, Copy)]
enum Top {
    /// Attitude (one line or stacked) with the motor table to its right.
    Beside(bool),
    /// Attitude (one line or stacked) with the motor table below it.
    Below(bool),
    /// Attitude alone.
    Alone(bool),
}

#[derive(Clone, Copy)]
enum Bottom {
    /// Legend at the left, hint at the right on the same band.
    Beside(HintForm),
    /// Hint at the bottom, legend above it.
    Below(HintForm),
    LegendOnly,
    None,
}

/// Lay the overlay out in `view` (the whole view rectangle).
pub fn layout(view: Rect, s: &HudSizes) -> HudLayout {
    let inner = view.shrink(PAD);
    let w = inner.width();
    let head = |stacked: bool| {
        if stacked {
            s.head_stacked
        } else {
            s.head_line
        }
    };
    // Below or alone, the attitude is on one line when that fits, else stacked.
    let must_stack = s.head_line.x > w;
    let tops = [
        Top::Beside(false),
        Top::Beside(true),
        Top::Below(must_stack),
        Top::Alone(must_stack),
    ];
    let top_ok = |t: Top| match t {
        Top::Beside(st) => head(st).x + GAP_X + s.motors.x <= w,
        Top::Below(st) => head(st).x <= w && s.motors.x <= w,
        Top::Alone(_) => true,
    };
    let top_h = |t: Top| match t {
        Top::Beside(st) => head(st).y.max(s.motors.y),
        Top::Below(st) => head(st).y + GAP_Y + s.motors.y,
        Top::Alone(st) => head(st).y,
    };
    let hint = |f: HintForm| match f {
        HintForm::OneLine => s.hint_line,
        HintForm::TwoLines => s.hint_two_lines,
    };
    let bottoms = [
        Bottom::Beside(HintForm::OneLine),
        Bottom::Beside(HintForm::TwoLines),
        Bottom::Below(HintForm::OneLine),
        Bottom::Below(HintForm::TwoLines),
        Bottom::LegendOnly,
        Bottom::None,
    ];
    let bottom_ok = |b: Bottom| match b {
        Bottom::Beside(f) => s.legend.x + GAP_X + hint(f).x <= w,
        Bottom::Below(f) => s.legend.x <= w && hint(f).x <= w,
        Bottom::LegendOnly => s.legend.x <= w,
        Bottom::None => true,
    };
    let bottom_h = |b: Bottom| match b {
        Bottom::Beside(f) => s.legend.y.max(hint(f).y),
        Bottom::Below(f) => s.legend.y + GAP_Y + hint(f).y,
        Bottom::LegendOnly => s.legend.y,
        Bottom::None => 0.0,
    };
    // Keep the motors before the legend, the legend before the hint: for the best top
    // arrangement try every bottom one (down to none) before giving up a top block.
    let mut chosen = (Top::Alone(must_stack), Bottom::None);
    'search: for t in tops.into_iter().filter(|t| top_ok(*t)) {
        for b in bottoms.into_iter().filter(|b| bottom_ok(*b)) {
            let bottom_gap = if matches!(b, Bottom::None) {
                0.0
            } else {
                MIN_SCENE_H
            };
            if top_h(t) + bottom_gap + bottom_h(b) <= inner.height() {
                chosen = (t, b);
                break 'search;
            }
        }
    }

    let (t, b) = chosen;
    let at = |p: Pos2, size: Vec2| Rect::from_min_size(p, size);
    let (head_rect, stacked, motors) = match t {
        Top::Beside(st) => (
            at(inner.left_top(), head(st)),
            st,
            Some(at(
                inner.right_top() - egui::vec2(s.motors.x, 0.0),
                s.motors,
            )),
        ),
        Top::Below(st) => {
            let h = at(inner.left_top(), head(st));
            let m = at(
                egui::pos2(inner.right() - s.motors.x, h.bottom() + GAP_Y),
                s.motors,
            );
            (h, st, Some(m))
        }
        Top::Alone(st) => (at(inner.left_top(), head(st)), st, None),
    };
    let legend_at = |bottom: f32| at(egui::pos2(inner.left(), bottom - s.legend.y), s.legend);
    let hint_at = |f: HintForm| {
        let size = hint(f);
        (at(inner.right_bottom() - size, size), f)
    };
    let (legend, hint) = match b {
        Bottom::Beside(f) => (Some(legend_at(inner.bottom())), Some(hint_at(f))),
        Bottom::Below(f) => {
            let h = hint_at(f);
            (Some(legend_at(h.0.top() - GAP_Y)), Some(h))
        }
        Bottom::LegendOnly => (Some(legend_at(inner.bottom())), None),
        Bottom::None => (None, None),
    };
    HudLayout {
        head: (head_rect, stacked),
        motors,
        legend,
        hint,
    }
}
