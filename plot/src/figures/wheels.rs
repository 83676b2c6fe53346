//! Fig. 8.2: each wheel's commanded speed ω_d (as applied) against its actual speed and the
//! NMPC's bounds; commands outside the bounds are marked.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{
    BOUND, DrawErr, FLAG, LEGEND_TOP_PX, Legend, Swatch, draw_legend, no_data, nth_colour,
    padded_range, steps, time_chart, time_range, titled, with_legend_column,
};
use crate::output::Figure;
use crate::series::{FigureConfig, Wheel, commands_applied, out_of_bounds, wheel_speed};
use crate::trace::ChaseTrace;
use atoc_control::time::ns_to_s;

pub struct WheelsFigure<'a> {
    pub trace: &'a ChaseTrace,
    pub robot: &'a str,
    pub cfg: &'a FigureConfig,
}

impl Figure for WheelsFigure<'_> {
    fn stem(&self) -> String {
        format!("wheels_{}", self.robot)
    }

    fn size(&self) -> (u32, u32) {
        (1400, 820)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawErr<DB>> {
        let area = titled(root, &format!("Wheel speeds of {}", self.robot))?;
        let panels = area.split_evenly((2, 1));
        let empty = Default::default();
        let robot = self.trace.robots.get(self.robot).unwrap_or(&empty);
        let b = &self.cfg.wheel_bounds;
        let t = time_range(
            robot
                .truth
                .last()
                .map(|g| ns_to_s(g.stamp_ns))
                .into_iter()
                .chain(robot.commands.last().map(|c| ns_to_s(c.apply_at_ns))),
        );
        let (c_cmd, c_act) = (nth_colour(0), nth_colour(3));
        for (wheel, panel) in Wheel::BOTH.into_iter().zip(panels.iter()) {
            let (name, cmd_name, act_name) = match wheel {
                Wheel::Right => ("right wheel", "ω_dr", "ω_r"),
                Wheel::Left => ("left wheel", "ω_dl", "ω_l"),
            };
            let cmd = commands_applied(&robot.commands, wheel);
            let actual = wheel_speed(robot, wheel);
            let flagged = out_of_bounds(&robot.commands, wheel, b);
            let values = cmd.iter().chain(&actual).map(|p| p.1);
            let y = padded_range(
                values.chain([b.min_radps, b.max_radps]),
                0.06,
                b.min_radps..b.max_radps,
            );
            let (chart_area, legend_area) = with_legend_column(panel);
            let mut chart = time_chart(&chart_area, name, t.clone(), y, "wheel speed [rad/s]")?;
            for bound in [b.min_radps, b.max_radps] {
                chart.draw_series(DashedLineSeries::new(
                    [(t.start, bound), (t.end, bound)],
                    8,
                    6,
                    BOUND.stroke_width(2),
                ))?;
            }
            // The smoother actual speed on top of the commands, so both stay visible.
            chart.draw_series(LineSeries::new(steps(&cmd, t.end), c_cmd.stroke_width(1)))?;
            chart.draw_series(LineSeries::new(
                actual.iter().copied(),
                c_act.stroke_width(2),
            ))?;
            chart.draw_series(
                flagged
                    .iter()
                    .map(|&p| Cross::new(p, 6, FLAG.stroke_width(2))),
            )?;
            let legend: Legend = vec![
                (
                    Swatch::Line(c_cmd, 2),
                    format!("{cmd_name} commanded\n(as applied)"),
                ),
                (Swatch::Line(c_act, 2), format!("{act_name} actual (truth)")),
                (
                    Swatch::Dashed(BOUND, 2),
                    format!(
                        "bounds ω_min, ω_max\n= {}, {} rad/s",
                        b.min_radps, b.max_radps
                    ),
                ),
                (
                    Swatch::Cross(FLAG),
                    format!("out of bounds: {} commands", flagged.len()),
                ),
            ];
            if cmd.is_empty() && actual.is_empty() {
                no_data(&mut chart)?;
            }
            draw_legend(&legend_area, &legend, LEGEND_TOP_PX)?;
        }
        Ok(())
    }
}
