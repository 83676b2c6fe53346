//! The end-of-run summary: what `atoc run` prints and writes with `--summary-json`.

use std::collections::BTreeMap;
use std::fmt::Write;

use atoc_agent::AgentReport;
use atoc_compute_node::service::NodeReport;
use atoc_world_sim::{ChaseScore, LandingScore, WorldReport};
use serde::Serialize;

use super::config::RunConfig;

/// Top-level figures summed (counts) or pooled (RMS) over the robots, then the details.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub scenario: String,
    /// `fixed` or `allocator`.
    pub policy: String,
    /// The fixed policy's N (the allocator's fallback N).
    pub horizon: usize,
    pub placement: String,
    /// Planar distance UAV–robot after the transient, RMS over truth samples and robots [m].
    pub position_error_rms_m: f64,
    pub position_error_max_m: f64,
    /// Heading alignment modulo π after the transient, RMS [rad].
    pub heading_error_rms_rad: f64,
    pub transient_s: f64,
    /// The largest horizontal offset quadrotor–robot centre at touchdown (the end of the
    /// descent), over the robots [m]; `null` when the run ended before it.
    pub landing_offset_max_m: f64,
    /// The largest relative speed quadrotor–robot at touchdown, over the robots [m/s].
    pub landing_relative_speed_max_mps: f64,
    /// Periods whose command was late: at the world (lockstep timeout) plus at the agents
    /// (solution ready after the next tick).
    pub missed_deadlines: u64,
    pub steps: u64,
    pub remote_solves: u64,
    pub onboard_solves: u64,
    pub fallbacks: u64,
    pub held_previous: u64,
    pub rejected_messages: u64,
    pub wall_time_s: f64,
    pub sim_time_s: f64,
    /// Wall time per control period, the whole loop included [ms].
    pub wall_ms_per_period: f64,
    /// Per robot (world-sim's scores).
    pub scores: BTreeMap<String, ChaseScore>,
    /// Per robot, the chase at touchdown (world-sim's `landing`).
    pub landing: BTreeMap<String, LandingScore>,
    pub agents: Vec<AgentReport>,
    pub world: WorldReport,
    pub compute_node: NodeReport,
}

impl RunSummary {
    pub fn new(
        cfg: &RunConfig,
        world: WorldReport,
        compute_node: NodeReport,
        agents: Vec<AgentReport>,
        wall_time_s: f64,
        rejected_messages: u64,
    ) -> Self {
        let sum = |f: fn(&AgentReport) -> u64| agents.iter().map(f).sum::<u64>();
        let periods = world.steps.max(1) as f64;
        Self {
            scenario: world.scenario.clone(),
            policy: serde_json::to_value(cfg.agent.policy.kind)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
            horizon: cfg.agent.policy.horizon,
            placement: serde_json::to_value(cfg.agent.policy.placement)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
            position_error_rms_m: world.position_error_rms_m(),
            position_error_max_m: world.position_error_max_m(),
            heading_error_rms_rad: world.heading_error_rms_rad(),
            transient_s: cfg.world_sim.score.transient_s,
            landing_offset_max_m: world.landing_offset_max_m(),
            landing_relative_speed_max_mps: world.landing_relative_speed_max_mps(),
            missed_deadlines: world.missed_deadlines_total + sum(|a| a.missed_deadlines),
            steps: world.steps,
            remote_solves: sum(|a| a.remote_fresh),
            onboard_solves: sum(|a| a.onboard_solves),
            fallbacks: sum(|a| a.fallbacks.total()),
            held_previous: sum(|a| a.held_previous),
            rejected_messages,
            wall_time_s,
            sim_time_s: world.sim_time_s,
            wall_ms_per_period: wall_time_s * 1e3 / periods,
            scores: world.scores.clone(),
            landing: world.landing.clone(),
            agents,
            world,
            compute_node,
        }
    }

    /// A human-readable table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        if self.policy == "allocator" {
            let _ = writeln!(
                s,
                "atoc run: scenario {}, GP allocator (7.2.1)",
                self.scenario
            );
        } else {
            let _ = writeln!(
                s,
                "atoc run: scenario {}, N = {}, placement {}",
                self.scenario, self.horizon, self.placement
            );
        }
        let _ = writeln!(
            s,
            "  sim time            {:>10.2} s in {:.2} s wall ({:.3} ms per period, {:.0}x real time)",
            self.sim_time_s,
            self.wall_time_s,
            self.wall_ms_per_period,
            self.sim_time_s / self.wall_time_s.max(1e-9)
        );
        let _ = writeln!(
            s,
            "  position error RMS  {:>10.4} m (max {:.4} m, after {} s)",
            self.position_error_rms_m, self.position_error_max_m, self.transient_s
        );
        let _ = writeln!(
            s,
            "  heading error RMS   {:>10.4} rad (mod pi)",
            self.heading_error_rms_rad
        );
        if self.landing.is_empty() {
            let _ = writeln!(
                s,
                "  landing             not reached (the run ended before the descent did)"
            );
        }
        for (robot, l) in &self.landing {
            let _ = writeln!(
                s,
                "  landing {robot:<11} {:>10.4} m offset, relative speed {:.4} m/s (at {:.2} s)",
                l.offset_m, l.relative_speed_mps, l.t_s
            );
        }
        let _ = writeln!(s, "  steps               {:>10}", self.steps);
        let _ = writeln!(s, "  missed deadlines    {:>10}", self.missed_deadlines);
        let _ = writeln!(
            s,
            "  solves onboard/remote {:>10} / {}",
            self.onboard_solves, self.remote_solves
        );
        let _ = writeln!(
            s,
            "  fallbacks / held    {:>10} / {}",
            self.fallbacks, self.held_previous
        );
        let _ = writeln!(s, "  rejected messages   {:>10}", self.rejected_messages);
        for a in &self.agents {
            for t in &a.onboard_solve_ms {
                let _ = writeln!(
                    s,
                    "  {} onboard N={:<3} solves {:>6}  mean {:.3} ms  p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms",
                    a.robot, t.horizon, t.count, t.mean_ms, t.p50_ms, t.p99_ms, t.max_ms
                );
            }
            for t in &a.remote_solve_ms {
                let _ = writeln!(
                    s,
                    "  {} remote N={:<3} solves {:>6}  mean {:.3} ms  p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms",
                    a.robot, t.horizon, t.count, t.mean_ms, t.p50_ms, t.p99_ms, t.max_ms
                );
            }
            if let Some(r) = &a.allocator {
                // Per horizon: choices (of which sent to a node).
                let choices: Vec<String> = r
                    .choices
                    .iter()
                    .map(|(n, c)| {
                        let remote = r.remote_choices.get(n).copied().unwrap_or(0);
                        format!("N={n}: {c} ({} onboard, {remote} remote)", c - remote)
                    })
                    .collect();
                let _ = writeln!(
                    s,
                    "  {} allocator choices {} ({} external, {} prediction failures)",
                    a.robot,
                    choices.join(", "),
                    r.external_choices,
                    r.prediction_failures
                );
                if let Some(au) = &r.audit {
                    let _ = writeln!(
                        s,
                        "  {} oracle audit: {} steps, agreement {:.1} %, regret {:.2} % \
                         ({} fallbacks and {} held inputs priced as they ran; always one \
                         horizon: {})",
                        a.robot,
                        au.steps,
                        100.0 * au.agreements as f64 / au.steps.max(1) as f64,
                        100.0 * au.regret_fraction,
                        au.scored_fallbacks,
                        au.scored_held,
                        au.constant_regret
                            .iter()
                            .map(|(h, r)| format!("N={h} {:.1} %", 100.0 * r))
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                }
            }
            if let Some(o) = &a.remote_overhead_us {
                let _ = writeln!(
                    s,
                    "  {} remote overhead (round trip - solve): {} requests  mean {:.0} us  \
                     p50 {:.0} us  p99 {:.0} us  max {:.0} us",
                    a.robot, o.count, o.mean_us, o.p50_us, o.p99_us, o.max_us
                );
            }
        }
        s
    }
}
