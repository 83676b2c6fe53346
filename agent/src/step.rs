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
//! (`horizon` 0 and placement `Local` when no solve was planned, before the first estimates).

use atoc_control::{DdrModel, DdrState};
use atoc_nmpc::{Clock, NmpcSolver, NoClock, TargetState, WarmStart};
use atoc_protocol::{
    CameraUav, CameraUgv, ClockTick, Decision, DecisionCounters, DecisionOutcome, EncoderReading,
    HorizonPrediction, Id, Placement, SolveOutcome, SolveReply, SolveRequest, WheelCmd,
};

use crate::config::{AgentConfig, PlacementMode};
use crate::delay::{DelayEstimator, Site, TimingModel, predict_agent, predict_target, s_to_ns};
use crate::error::{AgentError, InputError, ReplyError};
use crate::estimate::{Encoders, Estimator, PoseEstimate, TargetEstimate};
use crate::policy::{Features, Policy, PolicyContext};
use crate::remote::{FallbackReason, RemoteAttempt};
use crate::report::{AgentReport, Samples, TimesByHorizon};

/// An optimal input sequence and the tick it was computed at: element j is meant for the
/// period starting at `origin_ns + j·T_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    pub inputs: Vec<f64>,
    pub origin_ns: u64,
}

impl Sequence {
    /// Element index for the period at `t_ns`.
    fn index(&self, t_ns: u64, ts_ns: u64) -> usize {
        let elapsed = t_ns.saturating_sub(self.origin_ns);
        ((elapsed + ts_ns / 2) / ts_ns) as usize
    }

    /// `[ω_dr, ω_dl]` for the period at `t_ns`; `None` once the sequence is used up.
    pub fn element(&self, t_ns: u64, ts_ns: u64) -> Option<[f64; 2]> {
        let j = self.index(t_ns, ts_ns);
        (2 * j + 1 < self.inputs.len()).then(|| [self.inputs[2 * j], self.inputs[2 * j + 1]])
    }

    /// The sequence re-timed to `t_ns` as a warm start of `2·horizon` values: stage k takes
    /// element k + j, the last element repeated past the end (the shift of
    /// [`atoc_nmpc::shift_warm_start`], by j periods).
    /// `None` for an empty sequence.
    pub fn warm_start(&self, t_ns: u64, ts_ns: u64, horizon: usize) -> Option<Vec<f64>> {
        let j = self.index(t_ns, ts_ns);
        let last = (self.inputs.len() / 2).checked_sub(1)?;
        Some(
            (0..horizon)
                .flat_map(|k| {
                    let s = (k + j).min(last);
                    [self.inputs[2 * s], self.inputs[2 * s + 1]]
                })
                .collect(),
        )
    }
}

/// This period's plan, when there is an estimate to plan from.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub horizon: usize,
    pub placement: PlacementMode,
    /// d̂ used for the prediction \[s\].
    pub expected_delay_s: f64,
    /// The policy's own compute-time prediction \[s\].
    pub policy_time_s: Option<f64>,
    pub predictions: Vec<HorizonPrediction>,
    /// ξ̃(t_k).
    pub state: DdrState,
    /// ξ̃_t as the camera gave it (at its stamp).
    pub target: TargetEstimate,
    /// ξ̂(t_k + d̂).
    pub predicted_state: DdrState,
    /// ξ̂_t(t_k + d̂).
    pub predicted_target: TargetState,
    pub warm_start: Option<Vec<f64>>,
    pub request_id: u64,
}

/// Output of [`AgentCore::prepare`].
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    pub step: u64,
    pub stamp_ns: u64,
    /// `None` before the first camera estimates (the period commands zero).
    pub plan: Option<Plan>,
}

/// What one period publishes.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutput {
    pub cmd: WheelCmd,
    pub decision: Decision,
}

/// A solution this period could apply.
struct Candidate {
    inputs: Vec<f64>,
    cost: f64,
    /// From t_k to the command being ready (lost time + compute + transport) \[s\].
    total_s: f64,
    site: Site,
}

/// The agent's state and decision logic; see the module docs.
pub struct AgentCore {
    cfg: AgentConfig,
    robot: Id,
    camera: Option<Id>,
    ts_ns: u64,
    model: DdrModel,
    solver: NmpcSolver,
    est: Estimator,
    delays: DelayEstimator,
    timing: TimingModel,
    policy: Box<dyn Policy>,
    sequence: Option<Sequence>,
    seq: u64,
    next_request_id: u64,
    last_tick_ns: Option<u64>,
    counters: DecisionCounters,
    report: AgentReport,
    local_times: TimesByHorizon,
    remote_times: TimesByHorizon,
    overhead: Samples,
}

impl AgentCore {
    pub fn new(cfg: AgentConfig, policy: Box<dyn Policy>) -> Result<Self, AgentError> {
        cfg.validate()?;
        let robot = cfg.robot_id()?;
        let camera = cfg.camera_id()?;
        let model = DdrModel::new(cfg.ddr).map_err(AgentError::Model)?;
        let solver = NmpcSolver::new(model.clone(), cfg.nmpc).map_err(AgentError::Nmpc)?;
        let est = Estimator::new(&cfg.ddr, &cfg.observer).map_err(AgentError::Observer)?;
        Ok(Self {
            ts_ns: s_to_ns(cfg.ts_s),
            delays: DelayEstimator::new(&cfg),
            timing: TimingModel::new(&cfg),
            report: AgentReport {
                robot: robot.to_string(),
                ..AgentReport::default()
            },
            cfg,
            robot,
            camera,
            model,
            solver,
            est,
            policy,
            sequence: None,
            seq: 0,
            next_request_id: 1,
            last_tick_ns: None,
            counters: DecisionCounters::default(),
            local_times: TimesByHorizon::default(),
            remote_times: TimesByHorizon::default(),
            overhead: Samples::default(),
        })
    }

    pub fn config(&self) -> &AgentConfig {
        &self.cfg
    }

    pub fn robot(&self) -> &Id {
        &self.robot
    }

    pub fn estimator(&self) -> &Estimator {
        &self.est
    }

    pub fn model(&self) -> &DdrModel {
        &self.model
    }

    pub fn delays(&self) -> &DelayEstimator {
        &self.delays
    }

    /// The last optimal sequence (held when a fresh one misses its deadline).
    pub fn sequence(&self) -> Option<&Sequence> {
        self.sequence.as_ref()
    }

    pub fn counters(&self) -> &DecisionCounters {
        &self.counters
    }

    // ---- inputs -------------------------------------------------------------------------

    /// An encoder reading of this robot (queued for the tick it belongs to).
    pub fn on_encoders(&mut self, r: &EncoderReading) -> Result<(), InputError> {
        let res = self
            .check_robot("encoder reading", &r.robot)
            .and_then(|()| {
                self.est.push_encoders(Encoders {
                    stamp_ns: r.stamp_ns,
                    angles_rad: [r.angle_r_rad, r.angle_l_rad],
                })
            });
        if res.is_err() {
            self.report.bad_inputs.encoders += 1;
        }
        res
    }

    /// A camera pose; ignored (`Ok(false)`) when it is another camera's.
    pub fn on_camera_ugv(&mut self, m: &CameraUgv) -> Result<bool, InputError> {
        if self.camera.as_ref().is_some_and(|c| *c != m.cam) {
            return Ok(false);
        }
        let res = self.check_robot("camera pose", &m.robot).and_then(|()| {
            self.est.set_pose(PoseEstimate {
                stamp_ns: m.stamp_ns,
                x_m: m.x_m,
                y_m: m.y_m,
                theta_rad: m.theta_rad,
            })
        });
        if res.is_err() {
            self.report.bad_inputs.camera_ugv += 1;
        }
        res.map(|()| true)
    }

    /// A camera target estimate; ignored (`Ok(false)`) when it is another camera's.
    pub fn on_camera_uav(&mut self, m: &CameraUav) -> Result<bool, InputError> {
        if self.camera.as_ref().is_some_and(|c| *c != m.cam) {
            return Ok(false);
        }
        let res = self.est.set_target(TargetEstimate {
            stamp_ns: m.stamp_ns,
            target: TargetState::from_array(m.target()),
            valid: m.valid,
        });
        if res.is_err() {
            self.report.bad_inputs.camera_uav += 1;
        }
        res.map(|()| true)
    }

    fn check_robot(&self, what: &'static str, robot: &Id) -> Result<(), InputError> {
        if *robot == self.robot {
            Ok(())
        } else {
            Err(InputError::WrongRobot {
                what,
                expected: self.robot.to_string(),
                got: robot.to_string(),
            })
        }
    }

    /// Both camera estimates are stamped at or after `t_ns` (lockstep: the period may start).
    pub fn camera_ready(&self, t_ns: u64) -> bool {
        let pose = self.est.pose().is_some_and(|p| p.stamp_ns >= t_ns);
        let target = self.est.target().is_some_and(|t| t.stamp_ns >= t_ns);
        pose && target
    }

    /// Bookkeeping the service does: a realtime tick skipped, a lockstep camera wait that
    /// ran out, a publish refused, a tick refused.
    pub fn note_skipped_tick(&mut self) {
        self.report.skipped_ticks += 1;
    }
    pub fn note_camera_wait_timeout(&mut self) {
        self.report.stale_inputs.camera_wait_timeouts += 1;
    }
    pub fn note_publish_error(&mut self) {
        self.report.publish_errors += 1;
    }
    pub fn note_bad_reply_message(&mut self) {
        self.report.bad_inputs.replies += 1;
    }

    // ---- one period ---------------------------------------------------------------------

    /// Step 1 (module docs). A tick not after the previous one is refused.
    pub fn prepare(&mut self, tick: &ClockTick, live_nodes: usize) -> Result<Prepared, InputError> {
        let t_k = tick.stamp_ns;
        if let Some(last) = self.last_tick_ns
            && t_k <= last
        {
            self.report.bad_inputs.ticks += 1;
            return Err(InputError::OutOfOrder {
                what: "clock tick",
                stamp_ns: t_k,
                last_ns: last,
            });
        }
        self.last_tick_ns = Some(t_k);
        for e in self.est.apply_encoders(t_k) {
            self.report.bad_inputs.encoders += 1;
            tracing::warn!(robot = %self.robot, error = %e, "encoder reading refused");
        }
        self.report.bad_inputs.encoders_dropped = self.est.dropped_encoders();
        let (Some(state), Some(pose), Some(target)) =
            (self.est.agent_state(), self.est.pose(), self.est.target())
        else {
            return Ok(Prepared {
                step: tick.step,
                stamp_ns: t_k,
                plan: None,
            });
        };
        let stale = &mut self.report.stale_inputs;
        stale.camera_ugv += u64::from(pose.stamp_ns < t_k);
        stale.camera_uav += u64::from(target.stamp_ns < t_k);
        stale.encoders += u64::from(self.est.encoders_stamp_ns().is_none_or(|s| s < t_k));
        stale.target_held_by_camera += u64::from(!target.valid);

        let ctx = PolicyContext {
            step: tick.step,
            stamp_ns: t_k,
            agent: &state,
            target: &target.target,
            features: Features::new(&state, &target.target),
            live_nodes,
            delays: &self.delays,
            ts_s: self.cfg.ts_s,
        };
        let choice = self.policy.decide(&ctx);
        let max = self.cfg.nmpc.max_horizon.min(usize::from(u16::MAX));
        let horizon = choice.horizon.clamp(1, max);
        if horizon != choice.horizon {
            tracing::warn!(
                asked = choice.horizon,
                used = horizon,
                "policy horizon out of range"
            );
        }
        let site = if choice.placement.is_remote() && live_nodes > 0 {
            Site::Remote
        } else {
            Site::Onboard
        };
        let d_hat = self.delays.expected_s(site, horizon);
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
            plan: Some(Plan {
                horizon,
                placement: choice.placement,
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

    /// ξ̂ and ξ̂_t at `t_k + d` (module docs of [`crate::delay`]).
    fn predict(
        &self,
        state: &DdrState,
        target: &TargetEstimate,
        t_k: u64,
        d_s: f64,
    ) -> (DdrState, TargetState) {
        let x =
            predict_agent(&self.model, self.est.schedule(), state, t_k, d_s).unwrap_or_else(|e| {
                tracing::warn!(error = %e, "delay compensation failed; solving from ξ̃(t_k)");
                *state
            });
        let t_apply = t_k + s_to_ns(d_s);
        let dt_target = (t_apply as f64 - target.stamp_ns as f64) * 1e-9;
        (x, predict_target(&target.target, dt_target))
    }

    /// The request for a remote plan (`None` when the plan is onboard or there is none).
    pub fn solve_request(&self, p: &Prepared) -> Option<SolveRequest> {
        let plan = p.plan.as_ref()?;
        if !plan.placement.is_remote() {
            return None;
        }
        Some(SolveRequest {
            request_id: plan.request_id,
            robot: self.robot.clone(),
            stamp_ns: p.stamp_ns + s_to_ns(plan.expected_delay_s),
            horizon: u16::try_from(plan.horizon).unwrap_or(u16::MAX),
            state: plan.predicted_state.into(),
            target: plan.predicted_target.to_array(),
            warm_start: plan.warm_start.clone(),
            deadline_ns: s_to_ns(self.cfg.remote_deadline_s),
        })
    }

    fn check_reply(&self, plan: &Plan, reply: &SolveReply) -> Result<(), ReplyError> {
        if reply.request_id != plan.request_id {
            return Err(ReplyError::WrongRequest {
                expected: plan.request_id,
                got: reply.request_id,
            });
        }
        if let SolveOutcome::Solved { inputs, cost, .. } = &reply.outcome {
            if inputs.len() != 2 * plan.horizon {
                return Err(ReplyError::WrongLength {
                    expected: 2 * plan.horizon,
                    got: inputs.len(),
                });
            }
            if !inputs.iter().all(|v| v.is_finite()) {
                return Err(ReplyError::NonFinite { what: "input" });
            }
            if !cost.is_finite() {
                return Err(ReplyError::NonFinite { what: "cost" });
            }
        }
        Ok(())
    }

    /// Step 3 (module docs): decide what to apply. `clock` times the onboard solve.
    pub fn complete(
        &mut self,
        p: Prepared,
        attempt: RemoteAttempt,
        clock: &dyn Clock,
    ) -> StepOutput {
        self.counters.steps += 1;
        self.report.steps += 1;
        let t_k = p.stamp_ns;
        let Some(plan) = p.plan else {
            self.report.stopped_no_estimate += 1;
            return self.emit(t_k, Emitted::stopped("no camera estimate yet"), None);
        };
        let n = plan.horizon;
        let deadline_s = self.cfg.remote_deadline_s;
        let mut reason = None;
        let mut lost_s = 0.0;
        let mut node_used = None;
        let mut candidate = None;
        if plan.placement.is_remote() {
            match attempt {
                RemoteAttempt::NotPlanned | RemoteAttempt::NoLiveNode => {
                    reason = Some(FallbackReason::NoLiveNode);
                }
                RemoteAttempt::NoReply { node, waited_s } => {
                    self.counters.remote_requests += 1;
                    self.counters.remote_no_reply += 1;
                    reason = Some(FallbackReason::NoReply);
                    lost_s = self.timing.lost_s(waited_s, false, deadline_s);
                    node_used = Some(node);
                }
                RemoteAttempt::Failed {
                    node,
                    error,
                    waited_s,
                } => {
                    self.counters.remote_requests += 1;
                    tracing::warn!(%node, %error, "remote solve failed");
                    reason = Some(FallbackReason::QueryError);
                    lost_s = self.timing.lost_s(waited_s, true, deadline_s);
                    node_used = Some(node);
                }
                RemoteAttempt::Replied {
                    node,
                    reply,
                    round_trip_s,
                } => {
                    self.counters.remote_requests += 1;
                    let (r, lost, cand) = self.use_reply(&plan, &node, reply, round_trip_s);
                    reason = r;
                    lost_s = lost;
                    candidate = cand;
                    node_used = Some(node);
                }
            }
        }
        let mut fallback = false;
        match plan.placement {
            PlacementMode::Local => {
                candidate = self.solve_onboard(
                    &plan.predicted_state,
                    &plan.predicted_target,
                    n,
                    plan.warm_start.as_deref(),
                    0.0,
                    clock,
                );
            }
            PlacementMode::RemoteWithFallback if candidate.is_none() => {
                fallback = true;
                self.counters.fallback_local += 1;
                let d = lost_s + self.delays.expected_s(Site::Onboard, n);
                let d = d.min(self.cfg.ts_s * (1.0 - 1e-9));
                let (x, tg) = self.predict(&plan.state, &plan.target, t_k, d);
                candidate =
                    self.solve_onboard(&x, &tg, n, plan.warm_start.as_deref(), lost_s, clock);
            }
            _ => {}
        }
        if let Some(r) = reason {
            self.report.fallbacks.add(r);
        }
        let placement = match node_used {
            Some(node) => Placement::Remote { node },
            None => Placement::Local,
        };
        let predicted_time_s = plan.policy_time_s.or(Some(plan.expected_delay_s));
        let meta = Meta {
            horizon: n,
            placement,
            predicted_time_s,
            predictions: plan.predictions,
        };
        let why = reason.map(|r| format!("remote {r}"));
        let emitted = match candidate {
            Some(c) if c.total_s < self.cfg.ts_s => {
                if c.site == Site::Remote {
                    self.counters.remote_fresh += 1;
                    self.report.remote_fresh += 1;
                }
                let u = [c.inputs[0], c.inputs[1]];
                let e = Emitted {
                    outcome: if fallback {
                        DecisionOutcome::FallbackLocal
                    } else {
                        DecisionOutcome::Fresh
                    },
                    omega_d: u,
                    delay_ns: s_to_ns(c.total_s).min(self.ts_ns.saturating_sub(1)),
                    cost: Some(c.cost),
                    actual_time_s: c.total_s,
                    reason: why,
                };
                self.sequence = Some(Sequence {
                    inputs: c.inputs,
                    origin_ns: t_k,
                });
                e
            }
            Some(c) => {
                self.report.missed_deadlines += 1;
                let held = self.hold(
                    t_k,
                    c.total_s,
                    Some("solution late (after the next tick)"),
                    why,
                );
                // The late solution is still the newest plan: hold it from now on.
                self.sequence = Some(Sequence {
                    inputs: c.inputs,
                    origin_ns: t_k,
                });
                held
            }
            None => {
                let what = match plan.placement {
                    PlacementMode::Remote => None,
                    _ => Some("no onboard solution"),
                };
                self.hold(t_k, lost_s, what, why)
            }
        };
        self.emit(t_k, emitted, Some(meta))
    }

    /// Uses a decodable reply: `(reason it is not used, time lost, candidate)`.
    fn use_reply(
        &mut self,
        plan: &Plan,
        node: &Id,
        reply: SolveReply,
        round_trip_s: f64,
    ) -> (Option<FallbackReason>, f64, Option<Candidate>) {
        let n = plan.horizon;
        let deadline_s = self.cfg.remote_deadline_s;
        let lost_answered = self.timing.lost_s(round_trip_s, true, deadline_s);
        if let Err(e) = self.check_reply(plan, &reply) {
            self.report.bad_inputs.replies += 1;
            tracing::warn!(%node, error = %e, "solve reply refused");
            return (Some(FallbackReason::BadReply), lost_answered, None);
        }
        match reply.outcome {
            SolveOutcome::Solved {
                inputs,
                cost,
                status,
            } => {
                self.report.remote_solves += 1;
                let node_s = self
                    .timing
                    .node_solve_s(status.solve_time_s, n, status.iterations);
                self.remote_times.push(n, node_s);
                self.overhead.push(round_trip_s - status.solve_time_s);
                let total =
                    self.timing
                        .remote_s(round_trip_s, status.solve_time_s, n, status.iterations);
                self.delays.record(Site::Remote, n, total);
                if total > deadline_s {
                    self.counters.remote_late += 1;
                    let lost = self.timing.lost_s(round_trip_s, false, deadline_s);
                    return (Some(FallbackReason::Late), lost, None);
                }
                let c = Candidate {
                    inputs,
                    cost,
                    total_s: total,
                    site: Site::Remote,
                };
                (None, 0.0, Some(c))
            }
            SolveOutcome::Busy { .. } => {
                self.counters.remote_busy += 1;
                (Some(FallbackReason::Busy), lost_answered, None)
            }
            SolveOutcome::Rejected { reason } => {
                self.counters.remote_rejected += 1;
                tracing::warn!(%node, %reason, "solve request rejected");
                (Some(FallbackReason::Rejected), lost_answered, None)
            }
        }
    }

    fn solve_onboard(
        &mut self,
        state: &DdrState,
        target: &TargetState,
        n: usize,
        warm: Option<&[f64]>,
        lost_s: f64,
        clock: &dyn Clock,
    ) -> Option<Candidate> {
        let warm = match warm {
            Some(w) => WarmStart::Sequence(w),
            None => WarmStart::Cold,
        };
        // The solver's time budget (if any) runs on the given clock; otherwise it reads none,
        // so the two readings below are the only ones.
        let budget_clock: &dyn Clock = if self.cfg.nmpc.max_time_s.is_some() {
            clock
        } else {
            &NoClock
        };
        let t0 = clock.now_s();
        let result = self.solver.solve(state, target, n, warm, budget_clock);
        let measured_s = clock.now_s() - t0;
        self.counters.local_solves += 1;
        self.report.local_solves += 1;
        match result {
            Ok(sol) => {
                let t = self.timing.onboard_s(measured_s, n, sol.status.iterations);
                self.local_times.push(n, t);
                self.delays.record(Site::Onboard, n, t);
                Some(Candidate {
                    inputs: sol.inputs,
                    cost: sol.status.cost,
                    total_s: lost_s + t,
                    site: Site::Onboard,
                })
            }
            Err(e) => {
                self.report.solver_errors += 1;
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
        let reason = match (remote, what) {
            (Some(r), Some(w)) => Some(format!("{r}; {w}")),
            (Some(r), None) => Some(r),
            (None, Some(w)) => Some(w.to_string()),
            (None, None) => None,
        };
        match self
            .sequence
            .as_ref()
            .and_then(|s| s.element(t_k, self.ts_ns))
        {
            Some(u) => {
                self.counters.held_previous += 1;
                self.report.held_previous += 1;
                Emitted {
                    outcome: DecisionOutcome::HeldPrevious,
                    omega_d: u,
                    delay_ns: 0,
                    cost: None,
                    actual_time_s,
                    reason,
                }
            }
            None => {
                self.report.stopped_no_sequence += 1;
                let mut e = Emitted::stopped("nothing to hold");
                e.actual_time_s = actual_time_s;
                if let Some(r) = reason {
                    e.reason = Some(format!("{r}; nothing to hold"));
                }
                e
            }
        }
    }

    fn emit(&mut self, t_k: u64, e: Emitted, meta: Option<Meta>) -> StepOutput {
        let o = &mut self.report.outcomes;
        match e.outcome {
            DecisionOutcome::Fresh => o.fresh += 1,
            DecisionOutcome::FallbackLocal => o.fallback_local += 1,
            DecisionOutcome::HeldPrevious => o.held_previous += 1,
            DecisionOutcome::Stopped => o.stopped += 1,
        }
        let seq = self.seq;
        self.seq += 1;
        self.est.record_command(t_k + e.delay_ns, e.omega_d);
        let cmd = WheelCmd {
            robot: self.robot.clone(),
            seq,
            stamp_ns: t_k,
            omega_dr_radps: e.omega_d[0],
            omega_dl_radps: e.omega_d[1],
            delay_ns: e.delay_ns,
        };
        let (horizon, placement, predicted_time_s, predictions) = match meta {
            Some(m) => (
                u16::try_from(m.horizon).unwrap_or(u16::MAX),
                m.placement,
                m.predicted_time_s,
                m.predictions,
            ),
            None => (0, Placement::Local, None, Vec::new()),
        };
        let decision = Decision {
            stamp_ns: t_k,
            robot: self.robot.clone(),
            cmd_seq: seq,
            horizon,
            placement,
            outcome: e.outcome,
            predicted_time_s,
            actual_time_s: e.actual_time_s.max(0.0),
            cost: e.cost,
            predictions,
            fallback_reason: e.reason,
            counters: self.counters.clone(),
        };
        StepOutput { cmd, decision }
    }

    /// The report so far (the service adds the bus counters).
    pub fn report(&self) -> AgentReport {
        let mut r = self.report.clone();
        r.remote_requests = self.counters.remote_requests;
        r.local_solve_ms = self.local_times.report();
        r.remote_solve_ms = self.remote_times.report();
        r.remote_overhead_us = crate::report::OverheadStats::from_samples(&self.overhead);
        r.allocator = self.policy.allocator_report();
        r
    }
}

/// The command a period emits and how it came about.
struct Emitted {
    outcome: DecisionOutcome,
    omega_d: [f64; 2],
    delay_ns: u64,
    cost: Option<f64>,
    actual_time_s: f64,
    reason: Option<String>,
}

impl Emitted {
    fn stopped(reason: &str) -> Self {
        Self {
            outcome: DecisionOutcome::Stopped,
            omega_d: [0.0, 0.0],
            delay_ns: 0,
            cost: None,
            actual_time_s: 0.0,
            reason: Some(reason.to_string()),
        }
    }
}

/// Decision fields known once a plan exists.
struct Meta {
    horizon: usize,
    placement: Placement,
    predicted_time_s: Option<f64>,
    predictions: Vec<HorizonPrediction>,
}
