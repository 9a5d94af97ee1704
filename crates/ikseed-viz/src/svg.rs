//! Orthographic drawings of a scene's posed steps as one SVG: the steps side by side, a column
//! each, with the robot seen from the front, the side and above (a row each); every solid drawn as the filled outline of its
//! projection (its projected convex hull), painted back to front; targets and hands as small
//! frames; the other steps' targets as a faint trail; a scale bar in metres.
//!
//! The drawing is deterministic (fixed number formatting, stable ordering) and self-describing
//! for tests: every view group carries `data-view`, `data-step`, `data-scale` (pixels per metre),
//! `data-x0` and `data-y0`, so that a world point `p` is drawn at
//! `x = x0 + scale (p . right)`, `y = y0 - scale (p . up)` with the view's [`View`] axes, and every
//! solid's path carries `data-body`, `data-part` (the solid's index in its body) and
//! `data-origin` (its body frame's origin, projected).

use std::fmt::Write as _;

use glam::{DAffine3, DVec2, DVec3};

use crate::{FrameKind, Scene, VizError};

/// An orthographic view direction: screen right and up, and the direction toward the viewer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Its name in the drawing.
    pub name: &'static str,
    /// The world direction drawn to the right.
    pub right: DVec3,
    /// The world direction drawn up.
    pub up: DVec3,
    /// The world direction toward the viewer (`right x up`): nearer solids are painted last.
    pub toward: DVec3,
}

/// The three views, for a robot whose forward is +x and up +z (ROS REP 103): from the front
/// (looking along -x, the robot's left on the right), from its right side (looking along +y,
/// forward to the right) and from above (forward up, the robot's right on the right).
pub const VIEWS: [View; 3] = [
    View { name: "front", right: DVec3::Y, up: DVec3::Z, toward: DVec3::X },
    View { name: "side", right: DVec3::X, up: DVec3::Z, toward: DVec3::NEG_Y },
    View { name: "top", right: DVec3::NEG_Y, up: DVec3::X, toward: DVec3::Z },
];

/// Options of the drawing.
#[derive(Clone, Debug)]
pub struct SvgOptions {
    /// The drawn size of the largest extent of any view, in pixels.
    pub view_size: f64,
    /// The length of a drawn frame axis, in pixels.
    pub axis_px: f64,
}

impl Default for SvgOptions {
    fn default() -> Self {
        SvgOptions { view_size: 300.0, axis_px: 16.0 }
    }
}

const PAD: f64 = 14.0;
const GAP: f64 = 10.0;
const HEADER: f64 = 22.0;
const LINE: f64 = 14.0;
const MIN_COLUMN: f64 = 200.0;
const TITLE: f64 = 34.0;
const FOOTER: f64 = 50.0;
const AXIS_COLORS: [&str; 3] = ["#d62728", "#2ca02c", "#1f5fd6"];

/// A filled outline to paint: its depth toward the viewer, body index, points.
struct Item {
    depth: f64,
    body: usize,
    part: usize,
    points: Vec<DVec2>,
}

/// Draws the scene's posed steps (those with a state); a scene without one gives a drawing that
/// says so. Errors on a scene that [`Scene::validate`] refuses.
pub fn render(scene: &Scene, options: &SvgOptions) -> Result<String, VizError> {
    scene.validate()?;
    let steps: Vec<_> = scene.posed_steps().collect();
    // Every point drawn, per view, for the common scale and each view's extent.
    let mut lo = [DVec2::INFINITY; 3];
    let mut hi = [DVec2::NEG_INFINITY; 3];
    let mut items: Vec<[Vec<Item>; 3]> = Vec::new();
    for (_, poses) in &steps {
        let mut per_view: [Vec<Item>; 3] = Default::default();
        for (b, body) in scene.bodies.iter().enumerate() {
            for (k, part) in body.parts.iter().enumerate() {
                let world = poses[b] * part.pose;
                for (v, view) in VIEWS.iter().enumerate() {
                    let local_view = world.matrix3.transpose() * -view.toward;
                    let pts: Vec<DVec3> = part
                        .solid
                        .outline_points(local_view.normalize_or(DVec3::Z))
                        .iter()
                        .map(|p| world.transform_point3(*p))
                        .collect();
                    if pts.is_empty() {
                        continue;
                    }
                    let depth = pts.iter().map(|p| p.dot(view.toward)).sum::<f64>() / pts.len() as f64;
                    let hull = convex_hull_2d(pts.iter().map(|p| project(view, *p)).collect());
                    for p in &hull {
                        lo[v] = lo[v].min(*p);
                        hi[v] = hi[v].max(*p);
                    }
                    per_view[v].push(Item { depth, body: b, part: k, points: hull });
                }
            }
        }
        items.push(per_view);
    }
    for step in &scene.steps {
        for f in &step.frames {
            for (v, view) in VIEWS.iter().enumerate() {
                let p = project(view, f.pose.translation);
                lo[v] = lo[v].min(p);
                hi[v] = hi[v].max(p);
            }
        }
    }
    let extent = |v: usize| (hi[v] - lo[v]).max(DVec2::splat(0.05));
    let largest = (0..3).map(|v| extent(v).max_element()).fold(0.0, f64::max);
    let scale = if largest.is_finite() && largest > 0.0 { options.view_size / largest } else { 100.0 };
    // A column per step, a row per view: the steps side by side.
    let col_w = ((0..3).map(|v| extent(v).x * scale).fold(0.0, f64::max) + 2.0 * PAD).max(MIN_COLUMN);
    let row_h: Vec<f64> = (0..3).map(|v| extent(v).y * scale + 2.0 * PAD).collect();
    let lines = steps.iter().map(|(st, _)| st.lines.len()).max().unwrap_or(0);
    let header = HEADER + LINE * lines as f64;
    let width = (GAP + (col_w + GAP) * steps.len() as f64).max(520.0);
    let height = TITLE + header + row_h.iter().map(|h| h + GAP).sum::<f64>() + FOOTER;

    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.0} {h:.0}" font-family="sans-serif" font-size="11">"#,
        w = width.ceil(),
        h = height.ceil()
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
    let _ =
        writeln!(s, r##"<text x="{GAP}" y="20" font-size="14" font-weight="bold">{}</text>"##, escape(&scene.title));
    if steps.is_empty() {
        let _ = writeln!(s, r##"<text x="{GAP}" y="{}" fill="#a00">no seeded state to draw</text>"##, TITLE + 20.0);
    }
    for (c, (step, _)) in steps.iter().enumerate() {
        let x = GAP + c as f64 * (col_w + GAP);
        let _ = writeln!(s, r#"<g class="step" data-step="{}">"#, escape(&step.name));
        let _ = writeln!(
            s,
            r##"<text x="{x:.1}" y="{:.1}" font-size="13" font-weight="bold">{}</text>"##,
            TITLE + 12.0,
            escape(&step.name)
        );
        for (k, line) in step.lines.iter().enumerate() {
            let _ = writeln!(
                s,
                r##"<text x="{x:.1}" y="{:.1}" fill="#444">{}</text>"##,
                TITLE + 12.0 + LINE * (k + 1) as f64,
                escape(line)
            );
        }
        let mut y_top = TITLE + header;
        for (v, view) in VIEWS.iter().enumerate() {
            let (panel_w, panel_h) = (col_w, row_h[v]);
            let x0 = x + (col_w - extent(v).x * scale) / 2.0 - lo[v].x * scale;
            let y0 = y_top + PAD + hi[v].y * scale;
            let to_px = |p: DVec2| DVec2::new(x0 + scale * p.x, y0 - scale * p.y);
            let _ = writeln!(
                s,
                r#"<g class="view" data-view="{}" data-step="{}" data-scale="{scale:.6}" data-x0="{x0:.4}" data-y0="{y0:.4}">"#,
                view.name,
                escape(&step.name)
            );
            let _ = writeln!(
                s,
                r##"<rect x="{x:.1}" y="{y_top:.1}" width="{panel_w:.1}" height="{panel_h:.1}" fill="#f6f7f9" stroke="#d0d4da"/>"##
            );
            let _ = writeln!(
                s,
                r##"<text x="{:.1}" y="{:.1}" fill="#778" font-size="10">{}</text>"##,
                x + 4.0,
                y_top + 11.0,
                view.name
            );
            // The trail: every step's targets, one faint polyline per target name.
            trail(&mut s, scene, view, &to_px);
            // The solids, back to front.
            let list = &items[c][v];
            let mut order: Vec<usize> = (0..list.len()).collect();
            order.sort_by(|&a, &b| {
                list[a]
                    .depth
                    .total_cmp(&list[b].depth)
                    .then((list[a].body, list[a].part).cmp(&(list[b].body, list[b].part)))
            });
            let (dmin, dmax) =
                list.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), i| (a.min(i.depth), b.max(i.depth)));
            for &i in &order {
                let it = &list[i];
                let body = &scene.bodies[it.body];
                let t = if dmax > dmin { (it.depth - dmin) / (dmax - dmin) } else { 1.0 };
                let fill = rgb(body.color, 0.72 + 0.28 * t);
                let stroke = rgb(body.color, 0.45);
                let origin = to_px(project(view, steps[c].1[it.body].translation));
                let _ = write!(
                    s,
                    r#"<path class="part" data-body="{}" data-part="{}" data-origin="{:.2} {:.2}" fill="{fill}" stroke="{stroke}" stroke-width="0.6" stroke-linejoin="round"{} d=""#,
                    escape(&body.name),
                    it.part,
                    origin.x,
                    origin.y,
                    if body.kind == crate::BodyKind::Object { r#" fill-opacity="0.8""# } else { "" }
                );
                for (k, p) in it.points.iter().enumerate() {
                    let q = to_px(*p);
                    let _ = write!(s, "{}{:.2} {:.2}", if k == 0 { "M" } else { " L" }, q.x, q.y);
                }
                let _ = writeln!(s, r#" Z"><title>{}</title></path>"#, escape(&body.name));
            }
            // Frames on top: hands first, targets over them.
            for kind in [FrameKind::Hand, FrameKind::Target] {
                for f in step.frames.iter().filter(|f| f.kind == kind) {
                    frame(&mut s, view, &f.pose, &f.name, kind, options.axis_px, &to_px);
                }
            }
            let _ = writeln!(s, "</g>");
            y_top += panel_h + GAP;
        }
        let _ = writeln!(s, "</g>");
    }
    footer(&mut s, scale, height, options);
    s.push_str("</svg>\n");
    Ok(s)
}

/// `p` in a view's screen coordinates (metres, y up).
pub fn project(view: &View, p: DVec3) -> DVec2 {
    DVec2::new(p.dot(view.right), p.dot(view.up))
}

fn trail(s: &mut String, scene: &Scene, view: &View, to_px: &dyn Fn(DVec2) -> DVec2) {
    let mut names: Vec<&str> = Vec::new();
    for st in &scene.steps {
        for f in st.frames.iter().filter(|f| f.kind == FrameKind::Target) {
            if !names.contains(&f.name.as_str()) {
                names.push(&f.name);
            }
        }
    }
    for name in names {
        let pts: Vec<DVec2> = scene
            .steps
            .iter()
            .flat_map(|st| st.frames.iter().filter(|f| f.kind == FrameKind::Target && f.name == name))
            .map(|f| to_px(project(view, f.pose.translation)))
            .collect();
        if pts.len() >= 2 {
            let d: Vec<String> = pts.iter().map(|p| format!("{:.2},{:.2}", p.x, p.y)).collect();
            let _ = writeln!(
                s,
                r##"<polyline class="trail" fill="none" stroke="#9aa3ad" stroke-width="1" stroke-dasharray="3 2" points="{}"/>"##,
                d.join(" ")
            );
        }
        for p in &pts {
            let _ = writeln!(s, r##"<circle class="trail" cx="{:.2}" cy="{:.2}" r="1.5" fill="#9aa3ad"/>"##, p.x, p.y);
        }
    }
}

fn frame(
    s: &mut String,
    view: &View,
    pose: &DAffine3,
    name: &str,
    kind: FrameKind,
    axis_px: f64,
    to_px: &dyn Fn(DVec2) -> DVec2,
) {
    let o = to_px(project(view, pose.translation));
    let (class, width) = match kind {
        FrameKind::Target => ("target", 1.8),
        FrameKind::Hand => ("hand", 1.1),
    };
    let _ = writeln!(s, r#"<g class="{class}" data-name="{}">"#, escape(name));
    for (a, color) in AXIS_COLORS.iter().enumerate() {
        let axis = pose.matrix3.col(a);
        let d = DVec2::new(axis.dot(view.right), -axis.dot(view.up)) * axis_px;
        let _ = writeln!(
            s,
            r#"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="{color}" stroke-width="{width}" stroke-linecap="round"/>"#,
            o.x,
            o.y,
            o.x + d.x,
            o.y + d.y
        );
    }
    match kind {
        FrameKind::Target => {
            let _ = writeln!(
                s,
                r##"<circle cx="{:.2}" cy="{:.2}" r="3" fill="none" stroke="#111" stroke-width="1"/><text x="{:.2}" y="{:.2}" font-size="9" fill="#111">{}</text>"##,
                o.x,
                o.y,
                o.x + 5.0,
                o.y - 5.0,
                escape(name)
            );
        }
        FrameKind::Hand => {
            let _ = writeln!(s, r##"<circle cx="{:.2}" cy="{:.2}" r="1.6" fill="#111"/>"##, o.x, o.y);
        }
    }
    let _ = writeln!(s, "</g>");
}

fn footer(s: &mut String, scale: f64, height: f64, options: &SvgOptions) {
    let y = height - FOOTER + 18.0;
    // A "nice" length between 40 and 200 pixels.
    let nice = [0.01, 0.02, 0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0];
    let len = nice.iter().copied().find(|m| m * scale >= 40.0).unwrap_or(100.0);
    let px = len * scale;
    let _ = writeln!(
        s,
        r##"<g class="scale-bar" data-metres="{len}"><path d="M{GAP} {:.1} v6 h{px:.2} v-6" fill="none" stroke="#111" stroke-width="1.5"/><text x="{:.2}" y="{:.1}">{len} m</text></g>"##,
        y - 6.0,
        GAP + px + 6.0,
        y
    );
    let lx = GAP + px + 70.0;
    let _ = writeln!(
        s,
        r##"<g class="legend" font-size="10" fill="#333"><circle cx="{lx:.1}" cy="{:.1}" r="3" fill="none" stroke="#111"/><text x="{:.1}" y="{:.1}">target</text><circle cx="{:.1}" cy="{:.1}" r="1.6" fill="#111"/><text x="{:.1}" y="{:.1}">hand in the seeded state</text><text x="{GAP}" y="{:.1}">axes: x red, y green, z blue ({} px); dashed: the targets of every step</text></g>"##,
        y - 3.0,
        lx + 6.0,
        y,
        lx + 50.0,
        y - 3.0,
        lx + 56.0,
        y,
        y + 16.0,
        options.axis_px
    );
}

fn rgb(c: [f64; 3], k: f64) -> String {
    let ch = |x: f64| ((x * k).clamp(0.0, 1.0) * 255.0).round() as u8;
    format!("#{:02x}{:02x}{:02x}", ch(c[0]), ch(c[1]), ch(c[2]))
}

/// Text for SVG: `&`, `<`, `>` and `"` escaped, control characters dropped.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c if c.is_control() => {}
            c => out.push(c),
        }
    }
    out
}

/// The convex hull of points in the plane, counter-clockwise from the lowest-leftmost point
/// (Andrew's monotone chain), without vertices on an edge (to a relative 1e-9); fewer than three
/// distinct points are returned as they are.
pub fn convex_hull_2d(mut pts: Vec<DVec2>) -> Vec<DVec2> {
    pts.sort_unstable_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    // A turn this small relative to the two edges is no turn: nearly collinear points are
    // dropped, so that the last bits of a pose cannot change the outline's vertex list.
    let cross = |o: DVec2, a: DVec2, b: DVec2| {
        let (u, v) = (a - o, b - o);
        let c = u.perp_dot(v);
        if c.abs() <= 1e-9 * u.length() * v.length() { 0.0 } else { c }
    };
    let mut hull: Vec<DVec2> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> =
            if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_inner_and_repeated_points() {
        let p = |x: f64, y: f64| DVec2::new(x, y);
        let h = convex_hull_2d(vec![
            p(0.0, 0.0),
            p(1.0, 0.0),
            p(0.5, 0.5),
            p(1.0, 1.0),
            p(0.0, 1.0),
            p(1.0, 1.0),
            p(0.5, 0.0),
        ]);
        assert_eq!(h, vec![p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)]);
        assert_eq!(convex_hull_2d(vec![p(1.0, 1.0), p(1.0, 1.0)]), vec![p(1.0, 1.0)]);
    }

    #[test]
    fn views_are_right_handed() {
        for v in VIEWS {
            assert_eq!(v.right.cross(v.up), v.toward, "{}", v.name);
        }
    }

    #[test]
    fn escape_makes_text_safe() {
        assert_eq!(escape("a<b & \"c\">\u{7}"), "a&lt;b &amp; &quot;c&quot;&gt;");
    }
}
