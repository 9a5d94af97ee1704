//! Small, dependency-free SVG plots for reports: the best fitness per generation (the paper's
//! fitness figure) and success against fitness.

use std::fmt::Write as _;

/// One series of a plot.
#[derive(Clone, Debug)]
pub struct Series {
    /// The legend label.
    pub label: String,
    /// The points.
    pub points: Vec<(f64, f64)>,
    /// Draw lines between the points (otherwise markers only).
    pub line: bool,
    /// Optional vertical error bars `(low, high)` per point.
    pub error_bars: Option<Vec<(f64, f64)>>,
}

/// A plot: title, axis labels and series.
#[derive(Clone, Debug)]
pub struct Plot {
    /// The title.
    pub title: String,
    /// The x axis label.
    pub x_label: String,
    /// The y axis label.
    pub y_label: String,
    /// The series.
    pub series: Vec<Series>,
    /// Annotated vertical markers `(x, label)`.
    pub markers: Vec<(f64, String)>,
    /// Start the y axis at 0 (otherwise it fits the data, with a margin).
    pub y_from_zero: bool,
}

const COLORS: [&str; 6] = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"];

/// "Nice" tick values covering [lo, hi].
fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if hi.is_nan() || lo.is_nan() || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() * step;
    let mut out = Vec::new();
    let mut x = start;
    while x <= hi + step * 1e-9 {
        out.push(if x.abs() < step * 1e-9 { 0.0 } else { x });
        x += step;
    }
    out
}

fn label(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e4 || x.abs() < 1e-2 {
        format!("{x:.2e}")
    } else {
        let s = format!("{x:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

impl Plot {
    /// Renders the plot as a self-contained SVG document.
    pub fn to_svg(&self) -> String {
        let (w, h) = (720.0, 440.0);
        let (ml, mr, mt, mb) = (84.0, 24.0, 40.0, 56.0);
        let pts = self.series.iter().flat_map(|s| {
            s.points
                .iter()
                .copied()
                .chain(s.error_bars.iter().flatten().zip(&s.points).flat_map(|(&(lo, hi), &(x, _))| [(x, lo), (x, hi)]))
        });
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for (x, y) in pts.filter(|(x, y)| x.is_finite() && y.is_finite()) {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        if !self.y_from_zero {
            // Scatter-like plots: keep the end points off the frame.
            let pad = (x1 - x0) * 0.03;
            x0 -= pad;
            x1 += pad;
        }
        if self.y_from_zero {
            y0 = y0.min(0.0);
        }
        if y1 <= y0 {
            y1 = y0 + 1.0;
        }
        let pad = (y1 - y0) * 0.05;
        y1 += pad;
        if !self.y_from_zero {
            y0 -= pad;
        }
        let px = |x: f64| ml + (x - x0) / (x1 - x0) * (w - ml - mr);
        let py = |y: f64| h - mb - (y - y0) / (y1 - y0) * (h - mt - mb);
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            s,
            r#"<text x="{}" y="24" text-anchor="middle" font-size="15">{}</text>"#,
            w / 2.0,
            esc(&self.title)
        );
        for t in ticks(y0, y1, 6) {
            let y = py(t);
            let _ = writeln!(s, r##"<line x1="{ml}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#e0e0e0"/>"##, w - mr);
            let _ = writeln!(s, r#"<text x="{}" y="{:.1}" text-anchor="end">{}</text>"#, ml - 6.0, y + 4.0, label(t));
        }
        for t in ticks(x0, x1, 8) {
            let x = px(t);
            let _ = writeln!(s, r##"<line x1="{x:.1}" y1="{mt}" x2="{x:.1}" y2="{}" stroke="#f0f0f0"/>"##, h - mb);
            let _ = writeln!(s, r#"<text x="{x:.1}" y="{}" text-anchor="middle">{}</text>"#, h - mb + 18.0, label(t));
        }
        let _ = writeln!(
            s,
            r#"<rect x="{ml}" y="{mt}" width="{}" height="{}" fill="none" stroke="black"/>"#,
            w - ml - mr,
            h - mt - mb
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            (ml + w - mr) / 2.0,
            h - 14.0,
            esc(&self.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text x="18" y="{}" text-anchor="middle" transform="rotate(-90 18 {})">{}</text>"#,
            (mt + h - mb) / 2.0,
            (mt + h - mb) / 2.0,
            esc(&self.y_label)
        );
        for (x, text) in &self.markers {
            let xp = px(*x);
            let _ = writeln!(
                s,
                r##"<line x1="{xp:.1}" y1="{mt}" x2="{xp:.1}" y2="{}" stroke="#999" stroke-dasharray="4 3"/>"##,
                h - mb
            );
            let _ = writeln!(
                s,
                r##"<text x="{:.1}" y="{}" fill="#555" font-size="10">{}</text>"##,
                xp + 3.0,
                mt + 12.0,
                esc(text)
            );
        }
        for (i, series) in self.series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            if series.line && series.points.len() > 1 {
                let d: Vec<String> = series.points.iter().map(|&(x, y)| format!("{:.1},{:.1}", px(x), py(y))).collect();
                let _ = writeln!(
                    s,
                    r#"<polyline fill="none" stroke="{color}" stroke-width="2" points="{}"/>"#,
                    d.join(" ")
                );
            }
            if let Some(bars) = &series.error_bars {
                for (&(x, _), &(lo, hi)) in series.points.iter().zip(bars) {
                    let xp = px(x);
                    let _ = writeln!(
                        s,
                        r#"<line x1="{xp:.1}" y1="{:.1}" x2="{xp:.1}" y2="{:.1}" stroke="{color}"/>"#,
                        py(lo),
                        py(hi)
                    );
                }
            }
            if !series.line || series.points.len() <= 1 || series.error_bars.is_some() {
                for &(x, y) in &series.points {
                    let _ = writeln!(s, r#"<circle cx="{:.1}" cy="{:.1}" r="4" fill="{color}"/>"#, px(x), py(y));
                }
            }
            let ly = mt + 16.0 + 16.0 * i as f64;
            let lx = w - mr - 190.0;
            let _ = writeln!(s, r#"<rect x="{lx}" y="{}" width="12" height="4" fill="{color}"/>"#, ly - 4.0);
            let _ = writeln!(s, r#"<text x="{}" y="{ly}">{}</text>"#, lx + 18.0, esc(&series.label));
        }
        s.push_str("</svg>\n");
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice_and_cover_the_range() {
        assert_eq!(ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
        let t = ticks(1.2e-5, 2.9e-5, 6);
        assert!(t.first().unwrap() >= &1.2e-5 && t.last().unwrap() <= &2.9e-5 && t.len() >= 3, "{t:?}");
        assert_eq!(ticks(3.0, 3.0, 5), vec![3.0]);
    }

    #[test]
    fn svg_has_every_series_and_escapes_text() {
        let p = Plot {
            title: "fitness <best>".into(),
            x_label: "generation".into(),
            y_label: "fitness".into(),
            series: vec![
                Series { label: "best".into(), points: vec![(0.0, 1.0), (1.0, 2.0)], line: true, error_bars: None },
                Series {
                    label: "trials".into(),
                    points: vec![(0.5, 0.9)],
                    line: false,
                    error_bars: Some(vec![(0.8, 0.95)]),
                },
            ],
            markers: vec![(1.0, "gen 1".into())],
            y_from_zero: true,
        };
        let svg = p.to_svg();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("fitness &lt;best&gt;") && svg.contains("<polyline") && svg.contains("<circle"));
        assert!(svg.matches("<text").count() >= 6);
    }
}
