//! [`AgentCore`]: the per-period decision logic, with no I/O (the service does the zenoh part).
//!
//! One period, at tick t_k:
//! 1. [`AgentCore::prepare`]: feed the observer the encoders up to t_k, build ξ̃ and ξ̃_t, ask
//!    the [`Policy`] for N and the placement, estimate the delay d̂ of that placement and
//!    predict ξ̂(t_k + d̂), ξ̂_t(t_k + d̂) (see [`crate::delay`]); the warm start is the last
//!    sequence shifted to t_k.
//! 2. The service sends [`AgentCore::solve_request`] to a node if the plan is remote, and
//!    hands back what happened as a [`RemoteAttempt`].
//! 3. [`AgentCore::complete`]: use the remote solution if it came in time; else, with
//!    `remote_with_fallback`, solve onboard from the state predicted at
//!    `t_k + (time lost) + d̂_onboard`. A solution whose compute time d reaches T_s would
//!    apply after the next tick: it is not applied (a missed deadline) but becomes the held
//!    sequence. When nothing fresh is applied the next element of the held sequence is
//!    (`HeldPrevious`, delay 0: it is already onboard), or zero when there is none
//!    (`Stopped`, as before the first camera estimates).
//!
//! Every period produces exactly one [`WheelCmd`] (stamp t_k, delay d) and one [`Decision`]
//! (`horizon` `None` and placement `Onboard` when no solve was planned, before the first
//! estimates).

mod budget;
mod emitted;
mod gate;
mod inputs;
mod plan;
mod reply;
mod solution;
mod tally;

pub use plan::{Plan, Prepared};
pub use solution::Sequence;

use atoc_control::time::s_to_ns;
use atoc_control::{DdrModel, DdrState};
use atoc_nmpc::{Clock, ExitReason, NmpcSolver, NoClock, TargetState, WarmStart};
use atoc_protocol::{
    CameraUav, CameraUgv, ClockTick, Decision, DecisionOutcome, EncoderReading, Horizon, Id,
    Placement, SolveRequest, WheelCmd,
};

use crate::config::{AgentConfig, PlacementMode};
use crate::delay::{DelayEstimator, TimingModel, compensate};
use crate::error::{AgentError, ConfigError, InputError};
use crate::estimate::{Estimator, TargetEstimate};
use crate::policy::{Features, Outcome, Placed, Policy, PolicyContext, Ran};
use crate::remote::{FallbackReason, RemoteAttempt};
use crate::report::AgentReport;
use emitted::{DecisionMeta, Emitted};
pub use gate::{Gate, RemoteGate};
use inputs::Inputs;
use reply::{RemoteJudge, RemoteResult};
use solution::FreshSolution;
use tally::Tally;

/// How far past the latest tick an input's stamp (or the next tick) may be: world-sim stamps
/// encoders at or before their tick and the camera at its tick, so anything later by more
/// than a few periods is forged or from another run, and taking it would block every real
/// input after it (they would look out of order).
pub const MAX_LEAD_NS: u64 = 2_000_000_000;

/// Wall time without an accepted tick after which a tick past [`MAX_LEAD_NS`] is taken as the
/// world's clock again (the link was down, the world went on), not as a forgery: while the
/// world's ticks arrive, a forged far-future tick never gets in; after an outage the robot
/// resumes instead of refusing every tick for ever.
pub const RESYNC_AFTER_S: f64 = 1.0;

/// What one period publishes.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutput {
    pub cmd: WheelCmd,
    pub decision: Decision,
}

/// The agent's state and decision logic; see the module docs.
pub struct AgentCore {
    cfg: AgentConfig,
    inputs: Inputs,
    ts_ns: u64,
    /// `remote_deadline_s`, as every remote request carries it.
    remote_deadline_ns: u64,
    max_horizon: Horizon,
    /// The fingerprint every remote request carries: a node solves this problem or refuses.
    problem: u64,
    model: DdrModel,
    solver: NmpcSolver,
    delays: DelayEstimator,
    /// Measured onboard iteration times, the priors of the budgets.
    pace: budget::Pace,
    timing: TimingModel,
    gate: RemoteGate,
    /// The camera estimates are too old to act on (logged on the change).
    camera_stale: bool,
    policy: Box<dyn Policy>,
    sequence: Option<Sequence>,
    seq: u64,
    next_request_id: u64,
    last_tick_ns: Option<u64>,
    tally: Tally,
}

impl AgentCore {
    pub fn new(cfg: AgentConfig, policy: Box<dyn Policy>) -> Result<Self, AgentError> {
        cfg.validate()?;
        let robot = cfg.robot_id()?;
        let camera = cfg.camera_id()?;
        let max_horizon = Horizon::try_from(cfg.nmpc.max_horizon.min(usize::from(u16::MAX)))
            .map_err(|e| ConfigError::Invalid {
                field: "nmpc.max_horizon",
                reason: e.to_string(),
            })?;
        let model = DdrModel::new(cfg.ddr).map_err(AgentError::Model)?;
        let solver = NmpcSolver::new(model.clone(), cfg.nmpc).map_err(AgentError::Nmpc)?;
        let est = Estimator::new(&cfg.ddr, &cfg.observer)
            .map_err(AgentError::Observer)?
            .with_reference(cfg.reference);
        let mut tally = Tally::default();
        tally.report.robot = robot.to_string();
        Ok(Self {
            ts_ns: s_to_ns(cfg.ts_s),
            remote_deadline_ns: s_to_ns(cfg.remote_deadline_s),
            problem: cfg.nmpc.problem_fingerprint(&cfg.ddr),
            delays: DelayEstimator::new(&cfg),
            pace: budget::Pace::default(),
            timing: TimingModel::new(&cfg),
            gate: RemoteGate::new(&cfg),
            camera_stale: false,
            cfg,
            inputs: Inputs::new(robot, camera, est),
            max_horizon,
            model,
            solver,
            policy,
            sequence: None,
            seq: 0,
            next_request_id: 1,
            last_tick_ns: None,
            tally,
        })
    }

    pub fn robot(&self) -> &Id {
        &self.inputs.robot
    }

    /// The running delay estimates (per horizon, and per node's link).
    pub fn delays(&self) -> &DelayEstimator {
        &self.delays
    }

    /// The compute nodes alive now (the allocator prices a remote solve on the fastest).
    pub fn set_live_nodes(&mut self, ids: &[Id]) {
        self.delays.set_live(ids);
    }

    /// The last optimal sequence (held when a fresh one misses its deadline).
    pub fn sequence(&self) -> Option<&Sequence> {
        self.sequence.as_ref()
    }

    // ---- inputs -------------------------------------------------------------------------

    /// An encoder reading of this robot (queued for the tick it belongs to).
    pub fn on_encoders(&mut self, r: &EncoderReading) -> Result<(), InputError> {
        let bad = &mut self.tally.report.bad_inputs.encoders;
        lead_check(self.last_tick_ns, "encoder reading", r.stamp_ns, bad)?;
        self.inputs.encoders(r, &mut self.tally.report)
    }

    /// A camera pose; ignored (`Ok(false)`) when it is another camera's.
    pub fn on_camera_ugv(&mut self, m: &CameraUgv) -> Result<bool, InputError> {
        let bad = &mut self.tally.report.bad_inputs.camera_ugv;
        lead_check(self.last_tick_ns, "camera pose", m.stamp_ns, bad)?;
        self.inputs.camera_ugv(m, &mut self.tally.report)
    }

    /// A camera target estimate; ignored (`Ok(false)`) when it is another camera's.
    pub fn on_camera_uav(&mut self, m: &CameraUav) -> Result<bool, InputError> {
        let bad = &mut self.tally.report.bad_inputs.camera_uav;
        lead_check(self.last_tick_ns, "camera target", m.stamp_ns, bad)?;
        self.inputs.camera_uav(m, &mut self.tally.report)
    }

    /// Encoder readings refused while feeding the observer at the last ticks (counted in the
    /// report already), for the service to log by reason.
    pub fn take_refused(&mut self) -> Vec<InputError> {
        std::mem::take(&mut self.inputs.refused)
    }

    /// Both camera estimates are stamped at or after `t_ns` (lockstep: the period may start).
    pub fn camera_ready(&self, t_ns: u64) -> bool {
        self.inputs.camera_ready(t_ns)
    }

    /// Bookkeeping the service does: a realtime tick skipped, a lockstep camera wait that
    /// ran out, a publish refused, a tick refused.
    pub fn note_skipped_tick(&mut self) {
        self.tally.report.skipped_ticks += 1;
    }
    pub fn note_camera_wait_timeout(&mut self) {
        self.tally.report.stale_inputs.camera_wait_timeouts += 1;
    }
    pub fn note_publish_error(&mut self) {
        self.tally.report.publish_errors += 1;
    }
    pub fn note_bad_reply_message(&mut self) {
        self.tally.report.bad_inputs.replies += 1;
    }

    // ---- one period ---------------------------------------------------------------------

    /// A tick is refused (and counted) unless it is world-sim's: stamp `step × T_s`, period
    /// `T_s`, after `last_ns` (the last tick served or queued) by at most [`MAX_LEAD_NS`].
    /// The service checks ticks as they arrive, so a forged one never takes a real one's
    /// place in its queue. `clock_silent`: no tick was accepted for [`RESYNC_AFTER_S`] of wall
    /// time, so the lead is not checked.
    pub fn check_tick(
        &mut self,
        tick: &ClockTick,
        last_ns: Option<u64>,
        clock_silent: bool,
    ) -> Result<(), InputError> {
        let t_k = tick.stamp_ns;
        let bad = &mut self.tally.report.bad_inputs.ticks;
        if tick.period_ns != self.ts_ns || tick.step.checked_mul(self.ts_ns) != Some(t_k) {
            *bad += 1;
            return Err(InputError::InconsistentTick {
                step: tick.step,
                stamp_ns: t_k,
                period_ns: tick.period_ns,
                expected_period_ns: self.ts_ns,
            });
        }
        let last_ns = last_ns.max(self.last_tick_ns);
        if let Some(last) = last_ns
            && t_k <= last
        {
            *bad += 1;
            return Err(InputError::OutOfOrder {
                what: "clock tick",
                stamp_ns: t_k,
                last_ns: last,
            });
        }
        if clock_silent {
            return Ok(());
        }
        lead_check(last_ns, "clock tick", t_k, bad)
    }

    /// Step 1 (module docs). A tick not after the previous one is refused.
    pub fn prepare(&mut self, tick: &ClockTick, live_nodes: usize) -> Result<Prepared, InputError> {
        let t_k = tick.stamp_ns;
        // The lead was checked on arrival (the service), or the ticks are the world's own (in
        // process): only the order here.
        self.check_tick(tick, self.last_tick_ns, true)?;
        self.last_tick_ns = Some(t_k);
        self.timing.link_extra_s = self.cfg.link_delay.extra_s_at(t_k);
        let no_plan = |stale_camera_s| Prepared {
            step: tick.step,
            stamp_ns: t_k,
            plan: None,
            stale_camera_s,
        };
        let Some((state, target)) = self.inputs.at_tick(t_k, &mut self.tally.report) else {
            return Ok(no_plan(None));
        };
        let age_s = self.inputs.camera_age_s(t_k);
        let stale = age_s > self.cfg.camera_max_age_s;
        if stale != self.camera_stale {
            self.camera_stale = stale;
            if stale {
                tracing::warn!(
                    robot = %self.inputs.robot,
                    age_s,
                    limit_s = self.cfg.camera_max_age_s,
                    "camera estimates too old: bringing the robot to rest"
                );
            } else {
                tracing::info!(robot = %self.inputs.robot, age_s, "camera estimates fresh again");
            }
        }
        if stale {
            return Ok(no_plan(Some(age_s)));
        }
        let report = &mut self.tally.report;
        report.camera_age_max_s = report.camera_age_max_s.max(age_s);
        let ctx = PolicyContext {
            step: tick.step,
            stamp_ns: t_k,
            agent: &state,
            target: &target.target,
            features: Features::new(&state, &target.target),
            live_nodes,
            delays: &self.delays,
            ts_s: self.cfg.ts_s,
            held: self.sequence.as_ref(),
        };
        let choice = self.policy.decide(&ctx);
        let mut horizon = choice.horizon.min(self.max_horizon);
        if horizon != choice.horizon {
            tracing::warn!(
                asked = %choice.horizon,
                used = %horizon,
                "policy horizon out of range"
            );
        }
        let mut placement = choice.placement;
        let mut remote_paused = false;
        if placement == PlacementMode::RemoteWithFallback && live_nodes > 0 {
            let expected_s = self.delays.remote_mean_s(horizon);
            let deadline_s = self.cfg.remote_deadline_s;
            if self.gate.check(t_k, expected_s, deadline_s, choice.probe) == Gate::Paused {
                placement = PlacementMode::Onboard;
                remote_paused = true;
                self.tally.report.remote_paused += 1;
                // Kept onboard, it takes the horizon a fallback would: one sent away because it
                // does not fit onboard would be stopped by its budget far from converged.
                let fits = self.onboard_horizon(horizon, 0.0);
                if fits != horizon {
                    self.tally.report.paused_shortened += 1;
                    horizon = fits;
                }
            }
        }
        let d_hat = if placement.is_remote() && live_nodes > 0 {
            self.delays.expected_remote_s(horizon)
        } else {
            self.delays.expected_onboard_s(horizon)
        };
        let (predicted_state, predicted_target) = self.predict(&state, &target, t_k, d_hat);
        let warm_start = self
            .sequence
            .as_ref()
            .and_then(|s| s.warm_start(t_k, self.ts_ns, horizon));
        let request_id = self.next_request_id;
        self.next_request_id += 1;
        Ok(Prepared {
            step: tick.step,
            stamp_ns: t_k,
            stale_camera_s: None,
            plan: Some(Plan {
                horizon,
                placement,
                remote_paused,
                expected_delay_s: d_hat,
                policy_time_s: choice.predicted_time_s,
                predictions: choice.predictions,
                state,
                target,
                predicted_state,
                predicted_target,
                warm_start,
                request_id,
            }),
        })
    }

    /// The horizon a planned remote solve of `planned` runs at onboard, after `lost_s` spent
    /// on the request ([`budget::fallback_horizon`] with the running onboard estimates).
    fn onboard_horizon(&self, planned: Horizon, lost_s: f64) -> Horizon {
        budget::fallback_horizon(&self.cfg, planned, self.policy.horizons(), lost_s, |h| {
            self.delays.expected_onboard_s(h)
        })
    }

    /// ξ̂ and ξ̂_t at `t_k + d` (module docs of [`crate::delay`]).
    fn predict(
        &self,
        state: &DdrState,
        target: &TargetEstimate,
        t_k: u64,
        d_s: f64,
    ) -> (DdrState, TargetState) {
        let schedule = self.inputs.est.schedule();
        compensate(&self.model, schedule, state, target, t_k, d_s)
    }

    /// The request for a remote plan (`None` when the plan is onboard or there is none).
    pub fn solve_request(&self, p: &Prepared) -> Option<SolveRequest> {
        let plan = p.plan.as_ref()?;
        if !plan.placement.is_remote() {
            return None;
        }
        Some(SolveRequest {
            request_id: plan.request_id,
            robot: self.inputs.robot.clone(),
            stamp_ns: p.stamp_ns + s_to_ns(plan.expected_delay_s),
            horizon: plan.horizon,
            state: plan.predicted_state.into(),
            target: plan.predicted_target.to_array(),
            warm_start: plan.warm_start.clone(),
            deadline_ns: self.remote_deadline_ns,
            problem: self.problem,
        })
    }

    /// Step 3 (module docs): decide what to apply. `clock` times the onboard solve.
    pub fn complete(
        &mut self,
        p: Prepared,
        attempt: RemoteAttempt,
        clock: &dyn Clock,
    ) -> StepOutput {
        self.tally.counters.steps += 1;
        let t_k = p.stamp_ns;
        let Some(plan) = p.plan else {
            if let Some(age_s) = p.stale_camera_s {
                self.tally.report.stopped_stale_camera += 1;
                let why = format!("camera estimates {age_s:.2} s old: at rest");
                return self.emit(t_k, Emitted::stopped(&why), None);
            }
            self.tally.report.stopped_no_estimate += 1;
            return self.emit(t_k, Emitted::stopped("no camera estimate yet"), None);
        };
        let mut n = plan.horizon;
        let remote = if plan.placement.is_remote() {
            let judge = RemoteJudge {
                timing: self.timing,
                deadline_s: self.cfg.remote_deadline_s,
                tally: &mut self.tally,
                delays: &mut self.delays,
            };
            judge.judge(&plan, attempt)
        } else {
            RemoteResult::default()
        };
        let RemoteResult {
            reason,
            lost_s,
            node,
            mut solution,
        } = remote;
        if plan.placement.is_remote() {
            match reason {
                Some(FallbackReason::NoLiveNode) => {}
                Some(
                    FallbackReason::NoReply | FallbackReason::Late | FallbackReason::QueryError,
                ) => {
                    self.gate.record(false);
                }
                _ => self.gate.record(true),
            }
        }
        let mut fallback = false;
        match plan.placement {
            PlacementMode::Onboard => {
                let (x, tg) = (&plan.predicted_state, &plan.predicted_target);
                let warm = plan.warm_start.as_deref();
                solution = self.solve_onboard(x, tg, n, warm, 0.0, clock);
            }
            PlacementMode::RemoteWithFallback if solution.is_none() => {
                fallback = true;
                self.tally.counters.fallback_onboard += 1;
                n = self.onboard_horizon(n, lost_s);
                if n != plan.horizon {
                    self.tally.report.fallback_shortened += 1;
                }
                // The plan's warm start is for its own horizon; a shorter one takes the held
                // sequence's shift at that length.
                let shorter;
                let warm = if n == plan.horizon {
                    plan.warm_start.as_deref()
                } else {
                    let seq = self.sequence.as_ref();
                    shorter = seq.and_then(|s| s.warm_start(t_k, self.ts_ns, n));
                    shorter.as_deref()
                };
                let d = self
                    .delays
                    .capped(lost_s + self.delays.expected_onboard_s(n));
                let (x, tg) = self.predict(&plan.state, &plan.target, t_k, d);
                solution = self.solve_onboard(&x, &tg, n, warm, lost_s, clock);
            }
            _ => {}
        }
        if let Some(r) = reason {
            self.tally.fallback(r);
        }
        let meta = DecisionMeta {
            horizon: n,
            placement: node.map_or(Placement::Onboard, |node| Placement::Remote { node }),
            predicted_time_s: plan.policy_time_s.or(Some(plan.expected_delay_s)),
            predictions: plan.predictions,
        };
        let why = match reason {
            Some(r) => Some(format!("remote {r}")),
            None if plan.remote_paused => Some("remote paused: replies not back in time".into()),
            None => None,
        };
        // A request went out (and was paid for) unless there was no node to send it to.
        let requested = plan.placement.is_remote() && reason != Some(FallbackReason::NoLiveNode);
        let emitted = match &solution {
            Some(s) if s.total_s < self.cfg.ts_s => {
                if s.placement != Placement::Onboard {
                    self.tally.counters.remote_fresh += 1;
                }
                let delay_ns = s_to_ns(s.total_s).min(self.ts_ns.saturating_sub(1));
                Emitted::fresh(s, fallback, delay_ns, why)
            }
            Some(s) => {
                self.tally.report.missed_deadlines += 1;
                let late = Some("solution late (after the next tick)");
                self.hold(t_k, s.total_s, late, why)
            }
            None => {
                let what = match plan.placement {
                    PlacementMode::Remote => None,
                    _ => Some("no onboard solution"),
                };
                self.hold(t_k, lost_s, what, why)
            }
        };
        self.policy.settle(&outcome(
            n,
            &emitted,
            solution.as_ref(),
            requested.then_some(lost_s),
        ));
        // A solution, in time or late, is the newest plan: it is held from now on (a late one
        // only after this period's hold above).
        if let Some(s) = solution {
            let prev = self.sequence.take();
            self.sequence = Some(Sequence::succeeding(prev, s.inputs, t_k, self.ts_ns));
        }
        self.emit(t_k, emitted, Some(meta))
    }

    fn solve_onboard(
        &mut self,
        state: &DdrState,
        target: &TargetState,
        n: Horizon,
        warm: Option<&[f64]>,
        lost_s: f64,
        clock: &dyn Clock,
    ) -> Option<FreshSolution> {
        let warm = match warm {
            Some(w) => WarmStart::Sequence(w),
            None => WarmStart::MultiStart,
        };
        // What is left of the period bounds the solve (module `budget`): a solve cannot
        // make the command late.
        let Some(budget) = budget::onboard(&self.cfg, n, lost_s, self.pace.prior_s(n)) else {
            self.tally.report.budget_skips += 1;
            tracing::debug!(horizon = %n, lost_s, "no time left for an onboard solve");
            return None;
        };
        // Measured timing: the budget runs on the given clock. Modeled: it is in iterations
        // and the solver reads no clock (unless the config's own time limit asks for one),
        // so the two readings below are the only ones.
        let budget_clock: &dyn Clock =
            if budget.time_s.is_some() || self.cfg.nmpc.max_time_s.is_some() {
                clock
            } else {
                &NoClock
            };
        let t0 = clock.now_s();
        let result =
            self.solver
                .solve_budgeted(state, target, n.steps(), warm, budget, budget_clock);
        let measured_s = clock.now_s() - t0;
        self.tally.counters.onboard_solves += 1;
        match result {
            Ok(sol) => {
                let stopped = sol.status.exit == ExitReason::BudgetExhausted;
                if stopped {
                    self.tally.report.budget_stops += 1;
                }
                let t = self.timing.onboard_s(measured_s, n, sol.status.iterations);
                self.pace.record(n, measured_s, sol.status.iterations);
                self.tally.onboard_times.push(n, t);
                // A solve the budget stopped says only that N takes longer than the time it
                // had: counted as a solve time, it would make N look fast enough for the next
                // fallback, which would be stopped again (docs/deadlines.md).
                if !stopped {
                    self.delays.record_onboard(n, t);
                }
                Some(FreshSolution {
                    inputs: sol.inputs,
                    cost: sol.status.cost,
                    total_s: lost_s + t,
                    placement: Placement::Onboard,
                })
            }
            Err(e) => {
                self.tally.report.solver_errors += 1;
                tracing::warn!(error = %e, "onboard solve failed");
                None
            }
        }
    }

    /// The next element of the held sequence, or zero.
    fn hold(
        &mut self,
        t_k: u64,
        actual_time_s: f64,
        what: Option<&str>,
        remote: Option<String>,
    ) -> Emitted {
        let element = self
            .sequence
            .as_ref()
            .and_then(|s| s.element(t_k, self.ts_ns));
        if element.is_some() {
            self.tally.counters.held_previous += 1;
        } else {
            self.tally.report.stopped_no_sequence += 1;
        }
        Emitted::held(element, actual_time_s, emitted::join_reasons(remote, what))
    }

    fn emit(&mut self, t_k: u64, e: Emitted, meta: Option<DecisionMeta>) -> StepOutput {
        self.tally.report.outcomes.add(e.outcome);
        let seq = self.seq;
        self.seq += 1;
        self.inputs.est.record_command(t_k + e.delay_ns, e.omega_d);
        let cmd = e.command(&self.inputs.robot, seq, t_k);
        let decision = e.decision(&cmd, meta, self.tally.counters.clone());
        StepOutput { cmd, decision }
    }

    /// The report so far (the service adds the bus counters).
    pub fn report(&self) -> AgentReport {
        let mut r = self.tally.report();
        r.allocator = self.policy.allocator_report();
        r
    }
}

/// How the period's choice ran ([`Policy::settle`]): `lost_remote` is the time a request
/// that went out lost before the onboard solve (`None`: no request, or its reply was used).
fn outcome(
    horizon: Horizon,
    emitted: &Emitted,
    solution: Option<&FreshSolution>,
    lost_remote: Option<f64>,
) -> Outcome {
    let ran = match solution {
        Some(s)
            if matches!(
                emitted.outcome,
                DecisionOutcome::Fresh | DecisionOutcome::FallbackOnboard
            ) =>
        {
            Ran::Solved(match (&s.placement, lost_remote) {
                (Placement::Remote { .. }, _) => Placed::Node,
                (Placement::Onboard, Some(lost_s)) => Placed::AfterRemote { lost_s },
                (Placement::Onboard, None) => Placed::Onboard,
            })
        }
        _ => Ran::Held {
            omega_d: emitted.omega_d,
            time_s: solution.map_or(emitted.actual_time_s, |s| s.total_s),
            remote: lost_remote.is_some(),
        },
    };
    Outcome { horizon, ran }
}

/// Refuses (and counts in `bad`) a stamp more than [`MAX_LEAD_NS`] after the latest tick.
fn lead_check(
    last_tick_ns: Option<u64>,
    what: &'static str,
    stamp_ns: u64,
    bad: &mut u64,
) -> Result<(), InputError> {
    let Some(last) = last_tick_ns else {
        return Ok(());
    };
    let limit_ns = last.saturating_add(MAX_LEAD_NS);
    if stamp_ns > limit_ns {
        *bad += 1;
        return Err(InputError::FarFuture {
            what,
            stamp_ns,
            limit_ns,
        });
    }
    Ok(())
}
