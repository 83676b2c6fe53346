//! Fig. 8.1a: the x–y paths of the target (the quadrotor's ground projection) and the robots,
//! on equal axes.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{
    DrawErr, LABEL_PX, LEGEND_TOP_PX, Legend, Swatch, TARGET, TICK_PX, draw_legend, font, no_data,
    nth_colour, padded_range, titled, with_legend_column,
};
use crate::output::Figure;
use crate::trace::ChaseTrace;

pub struct PathsFigure<'a> {
    pub trace: &'a ChaseTrace,
}

const MARGIN: u32 = 16;
const X_LABELS: u32 = 52;
const Y_LABELS: u32 = 72;

impl Figure for PathsFigure<'_> {
    fn stem(&self) -> String {
        "paths".into()
    }

    fn size(&self) -> (u32, u32) {
        (1200, 860)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawErr<DB>> {
        let area = titled(root, "x–y paths of the target and the robot")?;
        let (area, legend_area) = with_legend_column(&area);
        let t = self.trace;
        let target: Vec<(f64, f64)> = t.uav.iter().map(|u| (u.xy_m[0], u.xy_m[1])).collect();
        let robots: Vec<(&String, Vec<(f64, f64)>)> = t
            .robots
            .iter()
            .map(|(id, r)| (id, r.truth.iter().map(|g| (g.pose[0], g.pose[1])).collect()))
            .collect();
        let all = || {
            target
                .iter()
                .chain(robots.iter().flat_map(|(_, p)| p.iter()))
        };
        let x = padded_range(all().map(|p| p.0), 0.05, -1.0..1.0);
        let y = padded_range(all().map(|p| p.1), 0.05, -1.0..1.0);
        let (w, h) = area.dim_in_pixel();
        let plot_px = (
            f64::from(w.saturating_sub(2 * MARGIN + Y_LABELS).max(1)),
            f64::from(h.saturating_sub(2 * MARGIN + X_LABELS).max(1)),
        );
        let (x, y) = equal_scale(x, y, plot_px);
        let mut chart = ChartBuilder::on(&area)
            .margin(MARGIN)
            .x_label_area_size(X_LABELS)
            .y_label_area_size(Y_LABELS)
            .build_cartesian_2d(x, y)?;
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .x_label_formatter(&|v| super::style::tick(*v))
            .y_label_formatter(&|v| super::style::tick(*v))
            .y_desc("y [m]")
            .axis_desc_style(font(LABEL_PX))
            .label_style(font(TICK_PX))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()?;
        let mut legend: Legend = vec![(
            Swatch::Dashed(TARGET, 2),
            "target (the quadrotor's\nground projection)".into(),
        )];
        // The robots first: the dashed target on top stays visible where they overlap.
        for (i, (id, path)) in robots.iter().enumerate() {
            let c = nth_colour(i);
            chart.draw_series(LineSeries::new(path.iter().copied(), c.stroke_width(2)))?;
            legend.push((Swatch::Line(c, 2), format!("robot {id}")));
        }
        chart.draw_series(DashedLineSeries::new(
            target.iter().copied(),
            10,
            6,
            TARGET.stroke_width(2),
        ))?;
        // Where each path starts (circle) and ends (square).
        let ends = std::iter::once((&target, TARGET)).chain(
            robots
                .iter()
                .enumerate()
                .map(|(i, (_, p))| (p, nth_colour(i))),
        );
        for (path, c) in ends {
            if let (Some(&a), Some(&b)) = (path.first(), path.last()) {
                chart.draw_series(std::iter::once(
                    EmptyElement::at(a) + Circle::new((0, 0), 6, c.stroke_width(2)),
                ))?;
                chart.draw_series(std::iter::once(
                    EmptyElement::at(b) + Rectangle::new([(-5, -5), (5, 5)], c.filled()),
                ))?;
            }
        }
        legend.push((Swatch::StartEnd, "start, end".into()));
        if target.is_empty() && robots.iter().all(|(_, p)| p.is_empty()) {
            no_data(&mut chart)?;
        }
        draw_legend(&legend_area, &legend, LEGEND_TOP_PX)
    }
}

/// Widens the shorter axis so one metre has the same length in x and y.
fn equal_scale(
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    (plot_w, plot_h): (f64, f64),
) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (sx, sy) = ((x.end - x.start) / plot_w, (y.end - y.start) / plot_h);
    let m_per_px = sx.max(sy);
    let widen = |r: std::ops::Range<f64>, px: f64| {
        let (mid, half) = (0.5 * (r.start + r.end), 0.5 * m_per_px * px);
        mid - half..mid + half
    };
    (widen(x, plot_w), widen(y, plot_h))
}
