//! The figures' data, derived from a [`ChaseTrace`] by pure functions (what the tests check).

use std::collections::HashMap;

use atoc_control::time::ns_to_s;
use atoc_protocol::{DecisionOutcome, Placement};
use atoc_world_sim::score::{ChaseMetrics, ChaseScore, ScoreConfig, alignment_error_rad};

use crate::trace::{CommandSample, DecisionSample, RobotTrace, UavSample};

/// The wheel-speed set-point bounds ω_min, ω_max of the NMPC (Table 8.5) (rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelBounds {
    pub min_radps: f64,
    pub max_radps: f64,
}

impl Default for WheelBounds {
    /// Table 8.5's ±10 rad/s, the NMPC's default.
    fn default() -> Self {
        Self {
            min_radps: -10.0,
            max_radps: 10.0,
        }
    }
}

impl WheelBounds {
    pub fn contains(&self, omega_radps: f64) -> bool {
        (self.min_radps..=self.max_radps).contains(&omega_radps)
    }
}

/// What the figures take besides the trace: the run's bounds and its scoring.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FigureConfig {
    pub wheel_bounds: WheelBounds,
    /// The transient and the slowest target speed whose heading is scored (world-sim's).
    pub score: ScoreConfig,
}

/// `(t s, value)` points of a time series.
pub type Series = Vec<(f64, f64)>;

/// The truth of the quadrotor at each robot truth stamp (exact stamp match: world-sim
/// publishes both at the same instants).
fn matched<'a>(
    uav: &'a [UavSample],
    robot: &'a RobotTrace,
) -> impl Iterator<Item = (u64, &'a UavSample, [f64; 3])> + 'a {
    let by_stamp: HashMap<u64, &UavSample> = uav.iter().map(|u| (u.stamp_ns, u)).collect();
    robot
        .truth
        .iter()
        .filter_map(move |g| by_stamp.get(&g.stamp_ns).map(|u| (g.stamp_ns, *u, g.pose)))
}

/// Planar distance between the quadrotor's ground projection and the robot (5.1.5a) (m).
pub fn position_error(uav: &[UavSample], robot: &RobotTrace) -> Series {
    matched(uav, robot)
        .map(|(t, u, p)| (ns_to_s(t), (u.xy_m[0] - p[0]).hypot(u.xy_m[1] - p[1])))
        .collect()
}

/// Heading alignment error modulo π (5.1.5b), as world-sim scores it: only while the target
/// moves at `min_speed_mps` or more (rad).
pub fn heading_error(uav: &[UavSample], robot: &RobotTrace, min_speed_mps: f64) -> Series {
    matched(uav, robot)
        .filter(|(_, u, _)| u.vxy_mps[0].hypot(u.vxy_mps[1]) >= min_speed_mps)
        .map(|(t, u, p)| {
            let target = u.vxy_mps[1].atan2(u.vxy_mps[0]);
            (ns_to_s(t), alignment_error_rad(target, p[2]))
        })
        .collect()
}

/// The run's score from the trace, through world-sim's own scorer (same numbers as its report
/// when every truth sample was recorded).
pub fn score(uav: &[UavSample], robot: &RobotTrace, cfg: &ScoreConfig) -> ChaseScore {
    let mut m = ChaseMetrics::from_config(cfg);
    for (t, u, p) in matched(uav, robot) {
        m.add(ns_to_s(t), u.xy_m, u.vxy_mps, p);
    }
    m.score()
}

/// A wheel: index 0 right, 1 left (the order of the messages).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wheel {
    Right,
    Left,
}

impl Wheel {
    pub const BOTH: [Wheel; 2] = [Wheel::Right, Wheel::Left];

    pub fn index(self) -> usize {
        match self {
            Wheel::Right => 0,
            Wheel::Left => 1,
        }
    }
}

/// A wheel's command as the world applies it: `(apply time s, ω_d rad/s)`.
pub fn commands_applied(commands: &[CommandSample], wheel: Wheel) -> Series {
    let mut s: Series = commands
        .iter()
        .map(|c| (ns_to_s(c.apply_at_ns), c.omega_radps[wheel.index()]))
        .collect();
    s.sort_by(|a, b| a.0.total_cmp(&b.0));
    s
}

/// The actual wheel speed from the truth: `(t s, ω rad/s)`.
pub fn wheel_speed(robot: &RobotTrace, wheel: Wheel) -> Series {
    robot
        .truth
        .iter()
        .map(|g| (ns_to_s(g.stamp_ns), g.wheel_radps[wheel.index()]))
        .collect()
}

/// The commands of `wheel` outside the bounds (applied time, value).
pub fn out_of_bounds(commands: &[CommandSample], wheel: Wheel, b: &WheelBounds) -> Series {
    commands_applied(commands, wheel)
        .into_iter()
        .filter(|&(_, w)| !b.contains(w))
        .collect()
}

/// The horizon chosen each period, `(t s, N)`; `None` where no solve was planned.
pub fn horizons(decisions: &[DecisionSample]) -> Vec<(f64, Option<u16>)> {
    decisions
        .iter()
        .map(|d| (ns_to_s(d.stamp_ns), d.horizon))
        .collect()
}

/// Where each period's solve was planned, as a lane name: `onboard` or the node id.
pub fn placement_lane(p: &Placement) -> String {
    match p {
        Placement::Onboard => "onboard".to_owned(),
        Placement::Remote { node } => node.to_string(),
    }
}

/// The lanes of the placement chart: `onboard` first, then the nodes in name order.
pub fn lanes(decisions: &[DecisionSample]) -> Vec<String> {
    let mut nodes: Vec<String> = decisions
        .iter()
        .filter(|d| matches!(d.placement, Placement::Remote { .. }))
        .map(|d| placement_lane(&d.placement))
        .collect();
    nodes.sort();
    nodes.dedup();
    std::iter::once("onboard".to_owned()).chain(nodes).collect()
}

/// How a period's command came about, for the legend.
pub fn outcome_name(o: DecisionOutcome) -> &'static str {
    match o {
        DecisionOutcome::Fresh => "fresh solve",
        DecisionOutcome::FallbackOnboard => "fallback onboard",
        DecisionOutcome::HeldPrevious => "held previous",
        DecisionOutcome::Stopped => "stopped",
    }
}

/// Time from each period's start to its command, `(t s, ms)`, for the periods with `placement`
/// lane `lane` that solved (fresh or fallback).
pub fn solve_times_ms(decisions: &[DecisionSample], lane: &str) -> Series {
    decisions
        .iter()
        .filter(|d| {
            matches!(
                d.outcome,
                DecisionOutcome::Fresh | DecisionOutcome::FallbackOnboard
            ) && effective_lane(d) == lane
        })
        .map(|d| (ns_to_s(d.stamp_ns), 1e3 * d.actual_time_s))
        .collect()
}

/// Where the applied solve ran: a fallback ran onboard whatever was planned.
pub fn effective_lane(d: &DecisionSample) -> String {
    if d.outcome == DecisionOutcome::FallbackOnboard {
        "onboard".to_owned()
    } else {
        placement_lane(&d.placement)
    }
}

/// The allocator's predicted compute time of the chosen option, `(t s, ms)`.
pub fn predicted_times_ms(decisions: &[DecisionSample]) -> Series {
    decisions
        .iter()
        .filter_map(|d| Some((ns_to_s(d.stamp_ns), 1e3 * d.predicted_time_s?)))
        .collect()
}

/// Splits a series where consecutive times are more than `max_gap_s` apart (so a line does
/// not bridge the periods without data).
pub fn segments(s: &[(f64, f64)], max_gap_s: f64) -> Vec<&[(f64, f64)]> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..s.len() {
        if s[i].0 - s[i - 1].0 > max_gap_s {
            out.push(&s[start..i]);
            start = i;
        }
    }
    if start < s.len() {
        out.push(&s[start..]);
    }
    out
}
