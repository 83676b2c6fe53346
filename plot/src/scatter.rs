//! Predicted-versus-true scatter plots of the GP validation (Figs. 7.7–7.10): a row of square
//! panels, each with the same range on both axes so that a perfect model lies on the dashed
//! `y = x` line. Points that cannot be placed (non-finite or beyond ±1e100) are skipped, and
//! the panel says how many.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::PlotError;
use crate::figures::style::{
    DrawErr, FLAG, LABEL_PX, MUTED, TICK_PX, font, nth_colour, padded_range, titled,
};
use crate::output::{Figure, write_figure};

/// One panel: a model's (true, predicted) pairs.
#[derive(Debug, Clone, Copy)]
pub struct Panel<'a> {
    pub title: &'a str,
    /// Unit of both axes (e.g. "rad/s", "s").
    pub unit: &'a str,
    /// (true, predicted).
    pub points: &'a [(f64, f64)],
}

/// Largest magnitude placed on an axis (a range past it has no finite span).
const MAX_ABS: f64 = 1e100;
const SIDE_PX: u32 = 440;

/// A titled row of [`Panel`]s, written as `<stem>.png` and `<stem>.svg`.
pub struct ScatterFigure<'a> {
    pub stem: &'a str,
    pub title: &'a str,
    pub panels: &'a [Panel<'a>],
}

impl<'a> Panel<'a> {
    /// The points that can be drawn.
    pub fn plotted(&self) -> Vec<(f64, f64)> {
        let ok = |v: f64| v.is_finite() && v.abs() <= MAX_ABS;
        self.points
            .iter()
            .copied()
            .filter(|&(t, y)| ok(t) && ok(y))
            .collect()
    }

    /// How many points cannot be drawn.
    pub fn skipped(&self) -> usize {
        self.points.len() - self.plotted().len()
    }
}

impl Figure for ScatterFigure<'_> {
    fn stem(&self) -> String {
        self.stem.to_owned()
    }

    fn size(&self) -> (u32, u32) {
        (SIDE_PX * self.panels.len().max(1) as u32, SIDE_PX + 60)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawErr<DB>> {
        let area = titled(root, self.title)?;
        if self.panels.is_empty() {
            return Ok(());
        }
        let cells = area.split_evenly((1, self.panels.len()));
        for (p, cell) in self.panels.iter().zip(&cells) {
            draw_panel(p, cell)?;
        }
        Ok(())
    }
}

fn draw_panel<DB: DrawingBackend>(
    p: &Panel<'_>,
    cell: &DrawingArea<DB, Shift>,
) -> Result<(), DrawErr<DB>> {
    let pts = p.plotted();
    let r = padded_range(pts.iter().flat_map(|&(t, y)| [t, y]), 0.05, 0.0..1.0);
    let mut chart = ChartBuilder::on(cell)
        .caption(p.title, font(LABEL_PX + 2))
        .margin(14)
        .x_label_area_size(46)
        .y_label_area_size(70)
        .build_cartesian_2d(r.clone(), r.clone())?;
    chart
        .configure_mesh()
        .x_desc(format!("true [{}]", p.unit))
        .y_desc(format!("predicted [{}]", p.unit))
        .axis_desc_style(font(LABEL_PX - 2))
        .label_style(font(TICK_PX - 2))
        .x_labels(6)
        .y_labels(6)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()?;
    chart.draw_series(DashedLineSeries::new(
        [(r.start, r.start), (r.end, r.end)],
        6,
        5,
        FLAG.stroke_width(1),
    ))?;
    let c = nth_colour(0).mix(0.5);
    chart.draw_series(pts.iter().map(|&q| Circle::new(q, 2, c.filled())))?;
    let note = match (pts.len(), p.skipped()) {
        (0, _) => Some("no data".to_owned()),
        (_, 0) => None,
        (_, k) => Some(format!("{k} points skipped (non-finite or too large)")),
    };
    if let Some(note) = note {
        let at = (
            r.start + 0.04 * (r.end - r.start),
            r.end - 0.04 * (r.end - r.start),
        );
        chart.draw_series(std::iter::once(Text::new(
            note,
            at,
            font(TICK_PX).color(&MUTED),
        )))?;
    }
    Ok(())
}

/// Writes the scatter plots into `dir` as `<stem>.png` and `<stem>.svg`.
pub fn write_scatter(
    dir: &Path,
    stem: &str,
    title: &str,
    panels: &[Panel<'_>],
) -> Result<[PathBuf; 2], PlotError> {
    write_figure(
        dir,
        &ScatterFigure {
            stem,
            title,
            panels,
        },
    )
}
