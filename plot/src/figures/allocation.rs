//! Fig. 8.8's companion: the horizon N chosen each period, and where each period's solve was
//! planned (one lane per place) with how its command came about.

use atoc_control::time::ns_to_s;
use atoc_protocol::DecisionOutcome;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{
    DrawErr, FLAG, LABEL_PX, LEGEND_TOP_PX, Legend, MUTED, Swatch, TICK_PX, draw_legend, font,
    no_data, nth_colour, segments_steps, time_range, titled, with_legend_column,
};
use crate::output::Figure;
use crate::series::{horizons, lanes, outcome_name, placement_lane};
use crate::trace::ChaseTrace;

pub struct AllocationFigure<'a> {
    pub trace: &'a ChaseTrace,
    pub robot: &'a str,
}

const OUTCOMES: [(DecisionOutcome, RGBColor); 4] = [
    (DecisionOutcome::Fresh, RGBColor(44, 160, 44)),
    (DecisionOutcome::FallbackOnboard, RGBColor(255, 127, 14)),
    (DecisionOutcome::HeldPrevious, MUTED),
    (DecisionOutcome::Stopped, FLAG),
];

impl Figure for AllocationFigure<'_> {
    fn stem(&self) -> String {
        format!("horizon_{}", self.robot)
    }

    fn size(&self) -> (u32, u32) {
        (1400, 820)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawErr<DB>> {
        let area = titled(
            root,
            &format!("Horizon and placement chosen each period by {}", self.robot),
        )?;
        let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 * 55 / 100);
        let empty = Default::default();
        let d = &self
            .trace
            .robots
            .get(self.robot)
            .unwrap_or(&empty)
            .decisions;
        let period_s = self.trace.period_ns.map_or(0.04, ns_to_s);
        let t = time_range(d.last().map(|x| ns_to_s(x.stamp_ns) + period_s));

        let n: Vec<(f64, f64)> = horizons(d)
            .into_iter()
            .filter_map(|(t, h)| Some((t, f64::from(h?))))
            .collect();
        let n_max = n.iter().map(|p| p.1).fold(0.0, f64::max);
        let y_top = if n_max > 0.0 {
            n_max * 1.15 + 1.0
        } else {
            110.0
        };
        let (chart_area, legend_area) = with_legend_column(&top);
        let mut chart = ChartBuilder::on(&chart_area)
            .caption("horizon N* (steps of T_s)", font(LABEL_PX + 2))
            .margin(12)
            .margin_right(28)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(t.clone(), 0.0..y_top)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .x_label_formatter(&|v| super::style::tick(*v))
            .y_desc("N")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .axis_desc_style(font(LABEL_PX))
            .label_style(font(TICK_PX))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()?;
        let c = nth_colour(0);
        for seg in segments_steps(&n, period_s) {
            chart.draw_series(LineSeries::new(seg, c.stroke_width(2)))?;
        }
        let legend: Legend = vec![(
            Swatch::Line(c, 2),
            format!(
                "N* of {} periods\n(none planned in {})",
                d.len(),
                d.len() - n.len()
            ),
        )];
        if n.is_empty() {
            no_data(&mut chart)?;
        }
        draw_legend(&legend_area, &legend, LEGEND_TOP_PX)?;

        // One lane per place; each period a bar coloured by its outcome.
        let names = lanes(d);
        let k = names.len();
        let (chart_area, legend_area) = with_legend_column(&bottom);
        let mut chart = ChartBuilder::on(&chart_area)
            .caption(
                "placement planned, and what the command came from",
                font(LABEL_PX + 2),
            )
            .margin(12)
            .margin_right(28)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(t.clone(), -0.5..k as f64 - 0.5)?;
        let label_of = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .x_label_formatter(&|v| super::style::tick(*v))
            .y_labels(2 * k + 1)
            .y_label_formatter(&label_of)
            .disable_y_mesh()
            .axis_desc_style(font(LABEL_PX))
            .label_style(font(TICK_PX))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()?;
        let mut legend: Legend = Vec::new();
        for (outcome, colour) in OUTCOMES {
            let bars: Vec<_> = d
                .iter()
                .filter(|x| x.outcome == outcome)
                .map(|x| {
                    let lane = names
                        .iter()
                        .position(|n| *n == placement_lane(&x.placement))
                        .unwrap_or(0) as f64;
                    let t0 = ns_to_s(x.stamp_ns);
                    Rectangle::new(
                        [(t0, lane - 0.3), (t0 + period_s, lane + 0.3)],
                        colour.filled(),
                    )
                })
                .collect();
            if !bars.is_empty() {
                legend.push((
                    Swatch::Bar(colour),
                    format!("{} ({})", outcome_name(outcome), bars.len()),
                ));
                chart.draw_series(bars)?;
            }
        }
        if d.is_empty() {
            no_data(&mut chart)?;
        }
        draw_legend(&legend_area, &legend, LEGEND_TOP_PX)
    }
}
