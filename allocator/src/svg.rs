//! Predicted-versus-true scatter plots (Figs. 7.7–7.10), as hand-written SVG: a row of square
//! panels, each with the same range on both axes so that a perfect model lies on the drawn
//! `y = x` line. Non-finite points are skipped and counted in the panel's `<desc>`.

use std::fmt::Write as _;

/// One panel: a model's (true, predicted) pairs.
#[derive(Debug, Clone, Copy)]
pub struct Panel<'a> {
    pub title: &'a str,
    /// Unit of both axes (e.g. "rad/s", "ms").
    pub unit: &'a str,
    /// (true, predicted).
    pub points: &'a [(f64, f64)],
}

const TITLE_H: f64 = 36.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 18.0;
const TOP: f64 = 34.0;
const BOTTOM: f64 = 50.0;
/// Side of a panel's square plot area.
const SIDE: f64 = 260.0;
const PANEL_W: f64 = LEFT + SIDE + RIGHT;
const PANEL_H: f64 = TOP + SIDE + BOTTOM;

/// Escapes the five XML special characters.
pub fn escape_xml(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // Control characters other than tab/newline are not allowed in XML 1.0.
            c if c.is_control() && c != '\t' && c != '\n' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// A 1-2-5 tick step giving about five intervals over `span` (> 0, finite).
fn nice_step(span: f64) -> f64 {
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// Axis range (tick-aligned) and tick step for the finite values `lo..=hi`.
fn axis(lo: f64, hi: f64) -> Option<(f64, f64, f64)> {
    let (mut lo, mut hi) = (lo, hi);
    let scale = lo.abs().max(hi.abs());
    if hi - lo <= 1e-9 * scale {
        // A constant: widen by 5 % of its size (or ±1 around 0).
        let pad = if scale > 0.0 { 0.05 * scale } else { 1.0 };
        lo -= pad;
        hi += pad;
    }
    let step = nice_step(hi - lo);
    let (a, b) = ((lo / step).floor() * step, (hi / step).ceil() * step);
    (step.is_finite() && step > 0.0 && a.is_finite() && b.is_finite() && b > a)
        .then_some((a, b, step))
}

fn tick_label(v: f64, step: f64) -> String {
    let v = if v.abs() < step * 1e-9 { 0.0 } else { v };
    if step < 1e-4 || v.abs() >= 1e5 {
        format!("{v:.2e}")
    } else {
        let decimals = (-step.log10().floor()).max(0.0) as usize;
        format!("{v:.decimals$}")
    }
}

fn panel(svg: &mut String, p: &Panel<'_>, ox: f64, oy: f64) {
    let finite: Vec<(f64, f64)> = p
        .points
        .iter()
        .copied()
        .filter(|(t, y)| t.is_finite() && y.is_finite())
        .collect();
    let range = finite
        .iter()
        .fold(None, |acc: Option<(f64, f64)>, &(t, y)| {
            let (lo, hi) = acc.unwrap_or((t, t));
            Some((lo.min(t).min(y), hi.max(t).max(y)))
        })
        .unwrap_or((0.0, 1.0));
    let (lo, hi, step) = axis(range.0, range.1).unwrap_or((0.0, 1.0, 0.2));
    let (x0, y0) = (ox + LEFT, oy + TOP);
    let to_x = |v: f64| x0 + (v - lo) / (hi - lo) * SIDE;
    let to_y = |v: f64| y0 + SIDE - (v - lo) / (hi - lo) * SIDE;
    // Points whose mapping is not finite (ranges near f64::MAX) are skipped too.
    let inside =
        |c: f64, base: f64| c.is_finite() && (base - 1e-6..=base + SIDE + 1e-6).contains(&c);
    let mapped: Vec<(f64, f64)> = finite
        .iter()
        .map(|&(t, y)| (to_x(t), to_y(y)))
        .filter(|&(cx, cy)| inside(cx, x0) && inside(cy, y0))
        .collect();
    let skipped = p.points.len() - mapped.len();

    let title = escape_xml(p.title);
    let unit = escape_xml(p.unit);
    let _ = writeln!(svg, "<g>");
    let _ = writeln!(
        svg,
        "<desc>{title}: {} points plotted, {skipped} skipped (non-finite or out of range)</desc>",
        mapped.len()
    );
    let _ = writeln!(
        svg,
        r#"<text x="{:.2}" y="{:.2}" text-anchor="middle" font-size="14">{title}</text>"#,
        x0 + SIDE / 2.0,
        oy + TOP - 12.0
    );
    let _ = writeln!(
        svg,
        r##"<rect x="{x0:.2}" y="{y0:.2}" width="{SIDE:.2}" height="{SIDE:.2}" fill="none" stroke="#000"/>"##
    );
    let n_ticks = ((hi - lo) / step).round() as usize;
    let _ = writeln!(svg, r##"<g stroke="#000" font-size="10">"##);
    for k in 0..=n_ticks.min(20) {
        let v = lo + k as f64 * step;
        let (tx, ty) = (to_x(v), to_y(v));
        let label = tick_label(v, step);
        let _ = writeln!(
            svg,
            r#"<line x1="{tx:.2}" y1="{:.2}" x2="{tx:.2}" y2="{:.2}"/><text x="{tx:.2}" y="{:.2}" text-anchor="middle" stroke="none">{label}</text>"#,
            y0 + SIDE,
            y0 + SIDE + 5.0,
            y0 + SIDE + 17.0
        );
        let _ = writeln!(
            svg,
            r#"<line x1="{:.2}" y1="{ty:.2}" x2="{x0:.2}" y2="{ty:.2}"/><text x="{:.2}" y="{:.2}" text-anchor="end" stroke="none">{label}</text>"#,
            x0 - 5.0,
            x0 - 7.0,
            ty + 3.5
        );
    }
    let _ = writeln!(svg, "</g>");
    let _ = writeln!(
        svg,
        r#"<text x="{:.2}" y="{:.2}" text-anchor="middle" font-size="12">true [{unit}]</text>"#,
        x0 + SIDE / 2.0,
        y0 + SIDE + 38.0
    );
    let (lx, ly) = (ox + 16.0, y0 + SIDE / 2.0);
    let _ = writeln!(
        svg,
        r#"<text x="{lx:.2}" y="{ly:.2}" text-anchor="middle" font-size="12" transform="rotate(-90 {lx:.2} {ly:.2})">predicted [{unit}]</text>"#
    );
    let _ = writeln!(
        svg,
        r##"<line x1="{x0:.2}" y1="{:.2}" x2="{:.2}" y2="{y0:.2}" stroke="#c00" stroke-dasharray="4 3"/>"##,
        y0 + SIDE,
        x0 + SIDE
    );
    if mapped.is_empty() {
        let _ = writeln!(
            svg,
            r##"<text x="{:.2}" y="{:.2}" text-anchor="middle" font-size="12" fill="#666">no data</text>"##,
            x0 + SIDE / 2.0,
            y0 + SIDE / 2.0
        );
    }
    let _ = writeln!(svg, r##"<g fill="#1f5fa8" fill-opacity="0.5">"##);
    for (cx, cy) in mapped {
        let _ = writeln!(svg, r#"<circle cx="{cx:.2}" cy="{cy:.2}" r="1.8"/>"#);
    }
    let _ = writeln!(svg, "</g>\n</g>");
}

/// An SVG document: `title` above a row of `panels` (predicted versus true, `y = x` dashed).
pub fn scatter_svg(title: &str, panels: &[Panel<'_>]) -> String {
    let width = PANEL_W * panels.len().max(1) as f64;
    let height = TITLE_H + PANEL_H;
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"#
    );
    let title = escape_xml(title);
    let _ = writeln!(svg, "<title>{title}</title>");
    let _ = writeln!(
        svg,
        r##"<rect x="0" y="0" width="{width:.0}" height="{height:.0}" fill="#fff"/>"##
    );
    let _ = writeln!(
        svg,
        r#"<text x="{:.2}" y="24" text-anchor="middle" font-size="16">{title}</text>"#,
        width / 2.0
    );
    for (i, p) in panels.iter().enumerate() {
        panel(&mut svg, p, i as f64 * PANEL_W, TITLE_H);
    }
    svg.push_str("</svg>\n");
    svg
}
