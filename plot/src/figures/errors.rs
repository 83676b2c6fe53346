//! Fig. 8.3 (distance and alignment): the position error and the heading alignment error
//! (modulo π) of one robot over time, with world-sim's RMS after the transient.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{
    Chart, DrawErr, LEGEND_TOP_PX, Legend, MUTED, Swatch, draw_legend, no_data, nth_colour,
    padded_range, time_chart, time_range, titled, with_legend_column,
};
use crate::output::Figure;
use crate::series::{FigureConfig, heading_error, position_error, score, segments};
use crate::trace::ChaseTrace;

pub struct ErrorsFigure<'a> {
    pub trace: &'a ChaseTrace,
    pub robot: &'a str,
    pub cfg: &'a FigureConfig,
}

impl Figure for ErrorsFigure<'_> {
    fn stem(&self) -> String {
        format!("errors_{}", self.robot)
    }

    fn size(&self) -> (u32, u32) {
        (1400, 820)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawErr<DB>> {
        let area = titled(root, &format!("Tracking errors of {}", self.robot))?;
        let panels = area.split_evenly((2, 1));
        let empty = Default::default();
        let robot = self.trace.robots.get(self.robot).unwrap_or(&empty);
        let uav = &self.trace.uav;
        let sc = &self.cfg.score;
        let pos = position_error(uav, robot);
        let head = heading_error(uav, robot, sc.heading_min_speed_mps);
        let s = score(uav, robot, sc);
        let t = time_range(pos.last().map(|p| p.0));
        // A gap longer than a few truth periods: the target was too slow to have a heading.
        let gap_s = 0.1;
        let c = nth_colour(0);
        let none = || format!("no samples after the\n{} s transient", sc.transient_s);

        let (chart_area, legend_area) = with_legend_column(&panels[0]);
        let y = 0.0..padded_range(pos.iter().map(|p| p.1), 0.05, 0.0..1.0).end;
        let mut chart = time_chart(
            &chart_area,
            "position error ‖p_t − p‖ (5.1.5a)",
            t.clone(),
            y.clone(),
            "error [m]",
        )?;
        let mut legend = transient_line(&mut chart, sc.transient_s, &y)?;
        chart.draw_series(LineSeries::new(pos.iter().copied(), c.stroke_width(2)))?;
        legend.push((
            Swatch::Line(c, 2),
            if s.samples == 0 {
                none()
            } else {
                format!(
                    "RMS after {} s: {:.2} cm\nmax after {} s: {:.2} cm",
                    sc.transient_s,
                    100.0 * s.position_error_rms_m,
                    sc.transient_s,
                    100.0 * s.position_error_max_m
                )
            },
        ));
        if pos.is_empty() {
            no_data(&mut chart)?;
        }
        draw_legend(&legend_area, &legend, LEGEND_TOP_PX)?;

        let (chart_area, legend_area) = with_legend_column(&panels[1]);
        // Symmetric around 0, as large as the data (at most ±π/2, the range modulo π).
        let peak = head.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
        let half = (1.15 * peak).clamp(0.05, 1.05 * std::f64::consts::FRAC_PI_2);
        let y = -half..half;
        let mut chart = time_chart(
            &chart_area,
            "heading alignment error modulo π (5.1.5b)",
            t,
            y.clone(),
            "error [rad]",
        )?;
        let mut legend = transient_line(&mut chart, sc.transient_s, &y)?;
        for seg in segments(&head, gap_s) {
            chart.draw_series(LineSeries::new(seg.iter().copied(), c.stroke_width(2)))?;
        }
        legend.push((
            Swatch::Line(c, 2),
            if s.heading_samples == 0 {
                none()
            } else {
                format!(
                    "RMS after {} s: {:.3} rad",
                    sc.transient_s, s.heading_error_rms_rad
                )
            },
        ));
        legend.push((
            Swatch::Line(RGBColor(255, 255, 255), 1),
            format!(
                "gaps: the target slower than\n{} m/s has no heading",
                sc.heading_min_speed_mps
            ),
        ));
        if head.is_empty() {
            no_data(&mut chart)?;
        }
        draw_legend(&legend_area, &legend, LEGEND_TOP_PX)
    }
}

/// The end of the unscored start-up transient, dashed, and its legend entry.
fn transient_line<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    t_s: f64,
    y: &std::ops::Range<f64>,
) -> Result<Legend, DrawErr<DB>> {
    if !(t_s > 0.0 && t_s < chart.x_range().end) {
        return Ok(Vec::new());
    }
    chart.draw_series(DashedLineSeries::new(
        [(t_s, y.start), (t_s, y.end)],
        6,
        5,
        MUTED.stroke_width(2),
    ))?;
    Ok(vec![(
        Swatch::Dashed(MUTED, 2),
        "end of the transient\n(not scored before)".into(),
    )])
}
