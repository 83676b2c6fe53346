//! The period loop (see the module docs of [`crate::service`]).

use std::collections::BTreeMap;
use std::time::Duration;

use atoc_bus::Bus;
use atoc_bus::{BoundedRx, BusStats};
use atoc_protocol::{ClockMode, ClockTick, Id, Role};
use std::sync::Arc;
use tokio::sync::watch;
use tokio::time::Instant;

use super::commands::{self, CommandGate, Incoming};
use super::config::{Timing, WorldSimConfig};
use super::error::ServiceError;
use super::peers;
use super::publish::Publishers;
use super::report::WorldReport;
use super::shutdown::shutdown_requested;
use super::watchdog::Watchdog;
use crate::config::{RobotConfig, WorldConfig};
use crate::scenario::{Scenario, load_scenario};
use crate::score::{ChaseMetrics, ChaseScore, LandingProbe, LandingSample, LandingScore};
use crate::world::World;
use atoc_control::time::{ns_to_s, s_to_ns};

fn robot_ids(world: &WorldConfig) -> Result<Vec<Id>, ServiceError> {
    world
        .robots
        .iter()
        .map(|r| {
            Id::new(r.id.as_str())
                .map_err(|e| ServiceError::invalid(format!("robot id {:?}: {e}", r.id)))
        })
        .collect()
}

/// Run the world named by `cfg.world.scenario` (built-in name or TOML file) until its end or
/// `true` on `shutdown`.
pub async fn run(
    bus: Bus,
    cfg: WorldSimConfig,
    shutdown: watch::Receiver<bool>,
) -> Result<WorldReport, ServiceError> {
    let scenario = load_scenario(&cfg.world.scenario)?;
    run_with_scenario(bus, cfg, scenario, shutdown).await
}

/// [`run`] with an already loaded scenario (`cfg.world.scenario` is then ignored).
pub async fn run_with_scenario(
    bus: Bus,
    cfg: WorldSimConfig,
    scenario: Scenario,
    mut shutdown: watch::Receiver<bool>,
) -> Result<WorldReport, ServiceError> {
    let timing = cfg.timing()?;
    let world_id = bus.keys().world().clone();
    if world_id.as_str() != cfg.world.world_id {
        return Err(ServiceError::WorldMismatch {
            bus: world_id.to_string(),
            config: cfg.world.world_id.clone(),
        });
    }
    let duration_ns = cfg.duration_ns(&scenario)?;
    let last_step = duration_ns.div_ceil(timing.period_ns);
    let scenario_name = scenario.name().to_string();
    let mut world_cfg = cfg.world.clone();
    let configured = if cfg.auto_robots {
        None
    } else {
        Some(robot_ids(&world_cfg)?)
    };

    let _token = bus.declare_alive(Role::WorldSim, &world_id).await?;
    let (_subscriber, inbox) = commands::subscribe(&bus).await?;
    tracing::info!(
        world = %world_id,
        scenario = %scenario_name,
        clock = %cfg.clock,
        periods = last_step,
        period_ns = timing.period_ns,
        robots = configured.as_ref().map_or_else(|| "auto".to_string(), |r| r.len().to_string()),
        "world-sim ready"
    );

    let startup = Instant::now();
    let peers = peers::wait_for_peers(
        &bus,
        configured.as_deref(),
        timing.startup_wait,
        &mut shutdown,
    )
    .await?;
    let startup_wall_s = startup.elapsed().as_secs_f64();
    let robots = match configured {
        Some(r) => r,
        None => {
            if peers.agents.is_empty() {
                return Err(ServiceError::invalid(format!(
                    "auto_robots: no agent live on world {world_id} after {:.1} s",
                    timing.startup_wait.as_secs_f64()
                )));
            }
            let template = world_cfg.robots.first().cloned().unwrap_or_default();
            world_cfg.robots = peers
                .agents
                .iter()
                .map(|id| RobotConfig {
                    id: id.to_string(),
                    ..template.clone()
                })
                .collect();
            tracing::info!(robots = ?world_cfg.robots.iter().map(|r| &r.id).collect::<Vec<_>>(), "robots from the live agents");
            peers.agents.iter().cloned().collect()
        }
    };
    let touchdown_s = scenario.touchdown_s();
    let world = World::new(world_cfg, scenario)?;
    let publishers = Publishers::declare(&bus, &robots).await?;

    let mut sim = Sim {
        missed: vec![0; robots.len()],
        scores: vec![ChaseMetrics::from_config(&cfg.score); robots.len()],
        landing: vec![LandingProbe::new(touchdown_s); robots.len()],
        watchdog: Watchdog::new(robots.len(), s_to_ns(cfg.command_timeout_s)),
        progress_every_ns: s_to_ns(cfg.progress_every_s),
        gate: CommandGate::new(bus.keys().clone(), robots),
        world,
        publishers,
        inbox,
        stats: bus.stats().clone(),
        timing,
        clock: cfg.clock,
        realtime_factor: cfg.realtime_factor,
        start: Instant::now(),
        rejected: 0,
        applied: 0,
        truth_samples: 0,
        encoder_readings: 0,
    };
    let mut steps = 0;
    let mut interrupted = *shutdown.borrow();
    if !interrupted {
        interrupted = sim
            .run_periods(last_step, &mut steps, &mut shutdown)
            .await?;
    }
    let wall_time_s = sim.start.elapsed().as_secs_f64();
    let missed_deadlines = sim.per_robot(&sim.missed);
    bus.stats().refusals.flush();
    let report = WorldReport {
        world_id: world_id.to_string(),
        scenario: scenario_name,
        clock: cfg.clock,
        steps,
        sim_time_s: sim.world.time_ns() as f64 / 1e9,
        wall_time_s,
        startup_wall_s,
        missed_deadlines_total: sim.missed.iter().sum(),
        missed_deadlines,
        rejected_commands: sim.rejected,
        commands_applied: sim.applied,
        truth_samples: sim.truth_samples,
        encoder_readings: sim.encoder_readings,
        interrupted,
        agents_on_other_worlds: peers.agents_elsewhere,
        scores: sim.scores_by_robot(),
        landing: sim.landing_by_robot(),
        watchdog_stops: sim.per_robot(&sim.watchdog.stops),
        refusals: bus.stats().refusals.counts(),
        queue_dropped: bus.stats().inbox_dropped(),
        queue_high_water: bus.stats().inbox_high_water(),
    };
    tracing::info!(
        steps = report.steps,
        position_rms_m = report.position_error_rms_m(),
        landing_offset_max_m = report.landing_offset_max_m(),
        sim_time_s = report.sim_time_s,
        wall_time_s = report.wall_time_s,
        missed = report.missed_deadlines_total,
        rejected = report.rejected_commands,
        applied = report.commands_applied,
        interrupted,
        "world-sim done"
    );
    Ok(report)
}

struct Sim {
    world: World,
    gate: CommandGate,
    publishers: Publishers,
    inbox: BoundedRx<Incoming>,
    /// The bus's counters: refusals by reason, queue drops.
    stats: Arc<BusStats>,
    timing: Timing,
    clock: ClockMode,
    realtime_factor: f64,
    /// Wall time of tick 0.
    start: Instant,
    missed: Vec<u64>,
    scores: Vec<ChaseMetrics>,
    landing: Vec<LandingProbe>,
    watchdog: Watchdog,
    progress_every_ns: u64,
    rejected: u64,
    applied: u64,
    truth_samples: u64,
    encoder_readings: u64,
}

impl Sim {
    /// Ticks 0..=last_step; `Ok(true)` when stopped by the shutdown signal.
    async fn run_periods(
        &mut self,
        last_step: u64,
        steps: &mut u64,
        shutdown: &mut watch::Receiver<bool>,
    ) -> Result<bool, ServiceError> {
        self.start = Instant::now();
        let (period, truth) = (self.timing.period_ns, self.timing.truth_period_ns);
        for k in 0..=last_step {
            let t_k = k * period;
            if k > 0 {
                let mut t = ((k - 1) * period / truth + 1) * truth;
                while t < t_k {
                    if !self.pace(t, shutdown).await {
                        return Ok(true);
                    }
                    self.advance_to(t)?;
                    self.publish_truth().await?;
                    t += truth;
                }
                if !self.pace(t_k, shutdown).await {
                    return Ok(true);
                }
                self.advance_to(t_k)?;
                self.count_missed(k - 1);
                self.watchdog_check(t_k);
                self.log_progress(t_k);
            }
            self.publish_tick(k).await?;
            *steps += 1;
            if self.clock == ClockMode::Lockstep
                && k < last_step
                && self.wait_commands(k, shutdown).await
            {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Realtime: sleep until the wall time of simulated `t_ns`; `false` on shutdown.
    async fn pace(&mut self, t_ns: u64, shutdown: &mut watch::Receiver<bool>) -> bool {
        if self.clock != ClockMode::Realtime {
            return !*shutdown.borrow();
        }
        let at = self.start + Duration::from_secs_f64(t_ns as f64 * 1e-9 / self.realtime_factor);
        tokio::select! {
            _ = tokio::time::sleep_until(at) => true,
            _ = shutdown_requested(shutdown) => false,
        }
    }

    /// Apply what arrived, then integrate to `t_ns`.
    fn advance_to(&mut self, t_ns: u64) -> Result<(), ServiceError> {
        while let Some(item) = self.inbox.try_recv() {
            self.handle(item);
        }
        self.world.advance_to(t_ns)?;
        Ok(())
    }

    fn handle(&mut self, item: Incoming) {
        let (key, cmd) = match item {
            Incoming::Cmd { key, cmd } => (key, cmd),
            Incoming::Undecodable { key } => {
                tracing::debug!(key, "undecodable command");
                self.rejected += 1;
                return;
            }
        };
        let index = match self.gate.admit(&key, &cmd) {
            Ok(i) => i,
            Err(why) => {
                self.stats.refusals.refuse(why.reason(), &key, &why);
                self.rejected += 1;
                return;
            }
        };
        self.watchdog.fed(index, cmd.stamp_ns);
        let omega = [cmd.omega_dr_radps, cmd.omega_dl_radps];
        match self.world.apply_command_at(index, cmd.apply_at_ns(), omega) {
            Ok(()) => {
                tracing::trace!(
                    key,
                    stamp_ns = cmd.stamp_ns,
                    at_ns = cmd.apply_at_ns(),
                    "command"
                );
                self.applied += 1;
            }
            Err(e) => {
                self.stats.refusals.refuse("world_refused", &key, &e);
                self.rejected += 1;
            }
        }
    }

    /// At tick `t_ns`: a robot with no command stamped within the timeout stops its wheels.
    fn watchdog_check(&mut self, t_ns: u64) {
        for i in self.watchdog.trips(t_ns) {
            let robot = &self.gate.robots()[i];
            tracing::warn!(%robot, t_s = ns_to_s(t_ns), "watchdog: no fresh command, wheels to rest");
            if let Err(e) = self.world.apply_command_at(i, t_ns, [0.0, 0.0]) {
                tracing::warn!(%robot, error = %e, "the world refused the watchdog's stop");
            }
        }
    }

    /// Period `k` is over: robots without its command missed it.
    fn count_missed(&mut self, k: u64) {
        let missing: Vec<usize> = self.gate.unanswered().collect();
        for i in missing {
            self.missed[i] += 1;
            let robot = &self.gate.robots()[i];
            match self.clock {
                ClockMode::Lockstep => tracing::warn!(%robot, step = k, "missed deadline"),
                ClockMode::Realtime => tracing::debug!(%robot, step = k, "missed deadline"),
            }
        }
    }

    async fn publish_truth(&mut self) -> Result<(), ServiceError> {
        let (uav, ugvs) = (self.world.uav(), self.world.ugvs());
        let t_s = ns_to_s(uav.t_ns);
        let (p, v) = (uav.position_m, uav.velocity_mps);
        for (m, g) in self.scores.iter_mut().zip(&ugvs) {
            m.add(
                t_s,
                [p[0], p[1]],
                [v[0], v[1]],
                [g.state[0], g.state[1], g.state[2]],
            );
        }
        for (i, (probe, g)) in self.landing.iter_mut().zip(&ugvs).enumerate() {
            let Some(robot) = self.world.robot(i) else {
                continue;
            };
            let speed = robot.model().body_speeds(&robot.state())[0];
            let (sn, cs) = g.state[2].sin_cos();
            probe.add(&LandingSample {
                t_s,
                uav_position_m: p,
                uav_velocity_mps: v,
                ugv_xy_m: [g.state[0], g.state[1]],
                ugv_velocity_mps: [speed * cs, speed * sn],
            });
        }
        self.publishers.truth(&uav, &ugvs).await?;
        self.truth_samples += 1;
        Ok(())
    }

    fn per_robot<T: Clone>(&self, values: &[T]) -> BTreeMap<String, T> {
        self.gate
            .robots()
            .iter()
            .zip(values)
            .map(|(r, v)| (r.to_string(), v.clone()))
            .collect()
    }

    fn scores_by_robot(&self) -> BTreeMap<String, ChaseScore> {
        let scores: Vec<ChaseScore> = self.scores.iter().map(ChaseMetrics::score).collect();
        self.per_robot(&scores)
    }

    fn landing_by_robot(&self) -> BTreeMap<String, LandingScore> {
        self.gate
            .robots()
            .iter()
            .zip(&self.landing)
            .filter_map(|(r, p)| Some((r.to_string(), p.score()?)))
            .collect()
    }

    /// Every `progress_every_s` of simulated time: the chase so far, at info.
    fn log_progress(&self, t_ns: u64) {
        if self.progress_every_ns == 0 || t_ns == 0 || !t_ns.is_multiple_of(self.progress_every_ns)
        {
            return;
        }
        for (i, robot) in self.gate.robots().iter().enumerate() {
            let s = self.scores[i].score();
            tracing::info!(
                %robot,
                t_s = %format_args!("{:.2}", ns_to_s(t_ns)),
                position_rms_m = s.position_error_rms_m,
                heading_rms_rad = s.heading_error_rms_rad,
                missed = self.missed[i],
                watchdog_stops = self.watchdog.stops[i],
                "chase so far"
            );
        }
    }

    async fn publish_tick(&mut self, k: u64) -> Result<(), ServiceError> {
        let t_k = self.world.time_ns();
        debug_assert_eq!(t_k, k * self.timing.period_ns);
        self.publish_truth().await?;
        for r in self.world.take_encoder_readings() {
            self.publishers.encoder(&r).await?;
            self.encoder_readings += 1;
        }
        self.gate.open_period(t_k);
        self.publishers
            .clock(ClockTick {
                stamp_ns: t_k,
                step: k,
                period_ns: self.timing.period_ns,
            })
            .await?;
        tracing::trace!(step = k, t_ns = t_k, "tick");
        Ok(())
    }

    /// Lockstep: until every robot's command for tick `k` is in, or the timeout; `true` on
    /// shutdown.
    async fn wait_commands(&mut self, k: u64, shutdown: &mut watch::Receiver<bool>) -> bool {
        let deadline = Instant::now() + self.timing.lockstep_timeout;
        while !self.gate.all_answered() {
            tokio::select! {
                item = self.inbox.recv() => match item {
                    Some(item) => self.handle(item),
                    None => break,
                },
                _ = tokio::time::sleep_until(deadline) => {
                    tracing::debug!(step = k, "lockstep timeout");
                    break;
                }
                _ = shutdown_requested(shutdown) => return true,
            }
        }
        false
    }
}
