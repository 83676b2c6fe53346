//! Fig. 8.9: the compute time of each period's solve (from the period's start to its command),
//! by where it ran, against the period T_s, with the time expected before the solve. A log
//! axis: sub-millisecond solves and the 40 ms deadline on one chart.

use atoc_control::stats::percentile;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{
    DrawErr, FLAG, LABEL_PX, LEGEND_TOP_PX, Legend, MUTED, Swatch, TICK_PX, draw_legend, font,
    nth_colour, tick, time_range, titled, with_legend_column,
};
use crate::output::Figure;
use crate::series::{lanes, predicted_times_ms, solve_times_ms};
use crate::trace::ChaseTrace;

pub struct SolveTimesFigure<'a> {
    pub trace: &'a ChaseTrace,
    pub robot: &'a str,
}

impl Figure for SolveTimesFigure<'_> {
    fn stem(&self) -> String {
        format!("solve_times_{}", self.robot)
    }

    fn size(&self) -> (u32, u32) {
        (1400, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawErr<DB>> {
        let area = titled(
            root,
            &format!("Compute time of each period, {}", self.robot),
        )?;
        let (chart_area, legend_area) = with_legend_column(&area);
        let empty = Default::default();
        let d = &self
            .trace
            .robots
            .get(self.robot)
            .unwrap_or(&empty)
            .decisions;
        let period_ms = self.trace.period_ns.map(|p| p as f64 * 1e-6);
        let by_lane: Vec<(String, Vec<(f64, f64)>)> = lanes(d)
            .into_iter()
            .map(|l| {
                let s = solve_times_ms(d, &l);
                (l, s)
            })
            .filter(|(_, s)| !s.is_empty())
            .collect();
        let predicted = predicted_times_ms(d);
        let positive: Vec<f64> = by_lane
            .iter()
            .flat_map(|(_, s)| s.iter().map(|p| p.1))
            .chain(predicted.iter().map(|p| p.1))
            .chain(period_ms)
            .filter(|v| v.is_finite() && *v > 0.0)
            .collect();
        let lo = positive.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = positive.iter().copied().fold(0.0, f64::max);
        let (lo, hi) = if positive.is_empty() {
            (0.1, 100.0)
        } else {
            (lo / 1.6, (hi * 1.6).max(lo * 10.0))
        };
        let t = time_range(d.last().map(|x| atoc_control::time::ns_to_s(x.stamp_ns)));
        let mut chart = ChartBuilder::on(&chart_area)
            .caption(
                "from the period's start to its command: the solve (onboard, scaled to the robot's CPU) or the round trip",
                font(LABEL_PX),
            )
            .margin(12)
            .margin_right(28)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(t.clone(), (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("time [ms] (log scale)")
            .y_labels(12)
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .axis_desc_style(font(LABEL_PX))
            .label_style(font(TICK_PX))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()?;
        let mut legend: Legend = Vec::new();
        if let Some(p) = period_ms {
            chart.draw_series(DashedLineSeries::new(
                [(t.start, p), (t.end, p)],
                8,
                6,
                FLAG.stroke_width(2),
            ))?;
            legend.push((
                Swatch::Dashed(FLAG, 2),
                format!("period T_s = {p:.0} ms\n(the deadline)"),
            ));
        }
        for (i, (lane, s)) in by_lane.iter().enumerate() {
            let c = nth_colour(i);
            let ms: Vec<f64> = s.iter().map(|p| p.1).collect();
            chart.draw_series(
                s.iter()
                    .filter(|p| p.1 > 0.0)
                    .map(|&p| Circle::new(p, 2, c.filled())),
            )?;
            legend.push((
                Swatch::Dot(c),
                format!(
                    "{lane}: {} solves\np50 {:.2} ms, p95 {:.2} ms\nmax {:.2} ms",
                    s.len(),
                    percentile(&ms, 0.5),
                    percentile(&ms, 0.95),
                    ms.iter().copied().fold(f64::NAN, f64::max)
                ),
            ));
        }
        if !predicted.is_empty() {
            // On top of the dots: the expectation is what the measured times scatter around.
            chart.draw_series(LineSeries::new(
                predicted.iter().copied().filter(|p| p.1 > 0.0),
                MUTED.stroke_width(1),
            ))?;
            legend.push((
                Swatch::Line(MUTED, 1),
                "expected before the solve\n(the allocator's T, or the\nagent's delay estimate)"
                    .into(),
            ));
        }
        if by_lane.is_empty() {
            let at = (t.start + 0.45 * (t.end - t.start), (lo * hi).sqrt());
            chart.draw_series(std::iter::once(Text::new(
                "no data",
                at,
                font(LABEL_PX).color(&MUTED),
            )))?;
        }
        draw_legend(&legend_area, &legend, LEGEND_TOP_PX)
    }
}
