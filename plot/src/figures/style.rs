//! Shared look of the figures: colours, font sizes, axis ranges and the time-series chart.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::font::FAMILY;

pub(crate) const CAPTION_PX: u32 = 24;
pub(crate) const LABEL_PX: u32 = 18;
pub(crate) const TICK_PX: u32 = 15;
pub(crate) const LEGEND_PX: u32 = 15;

pub(crate) const TARGET: RGBColor = RGBColor(214, 39, 40);
pub(crate) const BOUND: RGBColor = RGBColor(110, 110, 110);
pub(crate) const FLAG: RGBColor = RGBColor(214, 39, 40);
pub(crate) const MUTED: RGBColor = RGBColor(150, 150, 150);
/// One colour per robot or node (tab10 without its red, which marks the target and flags).
pub(crate) const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];

pub(crate) fn nth_colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

pub(crate) fn font(px: u32) -> TextStyle<'static> {
    (FAMILY, px).into_font().color(&BLACK)
}

pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
pub(crate) type DrawErr<DB> = DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>;

/// `lo..hi` over the finite values, padded by `pad` of the span; `fallback` when there are
/// none, and widened around a constant.
pub(crate) fn padded_range(
    values: impl IntoIterator<Item = f64>,
    pad: f64,
    fallback: Range<f64>,
) -> Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return fallback;
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(1.0) {
        let w = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return lo - w..hi + w;
    }
    lo - pad * span..hi + pad * span
}

/// The time axis: 0 to the last stamp of any series.
pub(crate) fn time_range(last_s: impl IntoIterator<Item = f64>) -> Range<f64> {
    let end = last_s
        .into_iter()
        .filter(|t| t.is_finite())
        .fold(0.0f64, f64::max);
    0.0..if end > 0.0 { end } else { 1.0 }
}

/// A chart with a time axis on `area`: caption, axis names, a light grid.
pub(crate) fn time_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    t: Range<f64>,
    y: Range<f64>,
    y_desc: &str,
) -> Result<Chart<'a, DB>, DrawErr<DB>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, font(CAPTION_PX - 4))
        .margin(12)
        .margin_right(28)
        .x_label_area_size(48)
        .y_label_area_size(78)
        .build_cartesian_2d(t, y)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_desc)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .axis_desc_style(font(LABEL_PX))
        .label_style(font(TICK_PX))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()?;
    Ok(chart)
}

/// Width of the legend column right of each chart (legends never cover data).
pub(crate) const LEGEND_COL_PX: u32 = 340;

/// What a legend entry shows before its label.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Swatch {
    Line(RGBColor, u32),
    Dashed(RGBColor, u32),
    Dot(RGBColor),
    Cross(RGBColor),
    Bar(RGBColor),
    /// Start and end markers of a path.
    StartEnd,
}

/// A legend: entries of a swatch and a label (`\n` breaks a label into lines).
pub(crate) type Legend = Vec<(Swatch, String)>;

/// Splits `panel` into the chart's area (left) and its legend column (right).
pub(crate) fn with_legend_column<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
) -> (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>) {
    let w = panel.dim_in_pixel().0;
    panel.split_horizontally(w.saturating_sub(LEGEND_COL_PX))
}

/// Draws `legend` down the column `area`, from `top_px`.
pub(crate) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    legend: &Legend,
    top_px: i32,
) -> Result<(), DrawErr<DB>> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    const LINE: i32 = 20;
    let (x, mut y) = (4, top_px);
    let style = font(LEGEND_PX).pos(Pos::new(HPos::Left, VPos::Center));
    for (swatch, label) in legend {
        let mid = (x + 13, y);
        match *swatch {
            Swatch::Line(c, w) => area.draw(&PathElement::new(
                vec![(x, y), (x + 26, y)],
                c.stroke_width(w.max(2)),
            ))?,
            Swatch::Dashed(c, w) => {
                for a in [x, x + 10, x + 20] {
                    area.draw(&PathElement::new(
                        vec![(a, y), (a + 6, y)],
                        c.stroke_width(w.max(2)),
                    ))?;
                }
            }
            Swatch::Dot(c) => area.draw(&Circle::new(mid, 4, c.filled()))?,
            Swatch::Cross(c) => area.draw(&Cross::new(mid, 5, c.stroke_width(2)))?,
            Swatch::Bar(c) => {
                area.draw(&Rectangle::new([(x, y - 6), (x + 26, y + 6)], c.filled()))?
            }
            Swatch::StartEnd => {
                area.draw(&Circle::new((x + 5, y), 5, BLACK.stroke_width(2)))?;
                area.draw(&Rectangle::new(
                    [(x + 17, y - 4), (x + 25, y + 4)],
                    BLACK.filled(),
                ))?;
            }
        }
        for line in label.lines() {
            area.draw(&Text::new(line.to_owned(), (x + 36, y), style.clone()))?;
            y += LINE;
        }
        y += 8;
    }
    Ok(())
}

/// Where a legend column starts: level with the top of its chart, under the chart's caption.
pub(crate) const LEGEND_TOP_PX: i32 = 52;

/// The figure's title over the whole canvas; returns the area under it.
pub(crate) fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>, DrawErr<DB>> {
    root.fill(&WHITE)?;
    root.titled(title, font(CAPTION_PX))
}

/// "no data" in the middle of a chart.
pub(crate) fn no_data<DB: DrawingBackend>(chart: &mut Chart<'_, DB>) -> Result<(), DrawErr<DB>> {
    let (x, y) = (chart.x_range(), chart.y_range());
    let at = (
        x.start + 0.5 * (x.end - x.start),
        y.start + 0.5 * (y.end - y.start),
    );
    let style = font(LABEL_PX)
        .color(&MUTED)
        .pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ));
    chart.draw_series(std::iter::once(Text::new("no data", at, style)))?;
    Ok(())
}

/// The step function of set-points applied at the given times.
pub(crate) fn steps(points: &[(f64, f64)], end_s: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(2 * points.len() + 1);
    for (i, &(t, v)) in points.iter().enumerate() {
        out.push((t, v));
        let next = points.get(i + 1).map_or(end_s.max(t), |p| p.0);
        out.push((next, v));
    }
    out
}

/// A set-point series as steps, one polyline per run of consecutive periods (a gap of more
/// than 1.5 periods, where nothing was set, is left open).
pub(crate) fn segments_steps(points: &[(f64, f64)], period_s: f64) -> Vec<Vec<(f64, f64)>> {
    crate::series::segments(points, 1.5 * period_s)
        .into_iter()
        .map(|seg| steps(seg, seg.last().map_or(0.0, |p| p.0 + period_s)))
        .collect()
}

/// A tick label without trailing zeros or a negative zero (0.005, 10, -1.5).
pub(crate) fn tick(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_owned() }
}
