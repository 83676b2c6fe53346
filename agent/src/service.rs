//! The agent's zenoh loop: inputs into the [`AgentCore`], one command and one decision per
//! tick, remote requests, the live-node refresh.
//!
//! Start-up: subscribe to the clock, this robot's encoders, the camera estimates and the
//! node loads (one inbox, so one publisher's order is kept: encoders before their tick), list
//! the live compute nodes, then declare `alive/agent/<robot>` (world-sim waits for it before
//! tick 0, so no tick is missed). The live list is refreshed every `node_refresh_s` by a
//! background task; the loop never waits for it.

use std::collections::VecDeque;
use std::time::Duration;

use atoc_bus::{Bus, MonotonicClock, Received};
use atoc_control::Clock;
use atoc_protocol::{ClockMode, ClockTick, Id, Message, Role};
use tokio::sync::watch;

use crate::config::{AgentConfig, TimingMode};
use crate::core::{AgentCore, RESYNC_AFTER_S};
use crate::error::AgentError;
use crate::policy::{self, Policy};
use crate::remote::{self, NodeDirectory, RemoteAttempt};
use crate::report::AgentReport;

/// Longest wait for the answers of one liveliness query.
pub const LIVE_QUERY_TIMEOUT: Duration = Duration::from_millis(200);

/// Resolves once `true` is on the channel, or when its sender is gone.
async fn shutdown_requested(rx: &mut watch::Receiver<bool>) {
    loop {
        if *rx.borrow_and_update() {
            return;
        }
        if rx.changed().await.is_err() {
            return;
        }
    }
}

async fn live_nodes(bus: &Bus) -> Option<Vec<Id>> {
    match bus.live(Role::ComputeNode, LIVE_QUERY_TIMEOUT).await {
        Ok(ids) => Some(ids),
        Err(e) => {
            tracing::warn!(error = %e, "listing compute nodes failed");
            None
        }
    }
}

async fn refresh_nodes(bus: Bus, period: Duration, tx: watch::Sender<Vec<Id>>) {
    let mut every = tokio::time::interval(period);
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    every.tick().await;
    loop {
        every.tick().await;
        if let Some(ids) = live_nodes(&bus).await
            && tx.send(ids).is_err()
        {
            return;
        }
    }
}

/// Runs the agent with the policy its configuration names until `shutdown` is `true` (or its
/// sender is dropped); returns what it did.
pub async fn run(
    bus: Bus,
    cfg: AgentConfig,
    shutdown: watch::Receiver<bool>,
) -> Result<AgentReport, AgentError> {
    let policy = policy::from_config(&cfg)?;
    run_with_policy(bus, cfg, policy, shutdown).await
}

/// [`run`] with any [`Policy`] (e.g. one built before the run, so a bad model file fails
/// early).
pub async fn run_with_policy(
    bus: Bus,
    cfg: AgentConfig,
    policy: Box<dyn Policy>,
    mut shutdown: watch::Receiver<bool>,
) -> Result<AgentReport, AgentError> {
    let mut core = AgentCore::new(cfg.clone(), policy)?;
    let keys = bus.keys().clone();
    let robot = core.robot().clone();
    let (ugv_key, uav_key) = match cfg.camera_id()? {
        Some(c) => (keys.camera_ugv(&c, &robot), keys.camera_uav(&c)),
        None => (keys.camera_ugv_of(&robot), keys.camera_uav_all()),
    };
    let inputs = [
        keys.clock(),
        keys.encoders(&robot),
        ugv_key,
        uav_key,
        keys.compute_load_all(),
    ];
    let refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
    let mut inbox = bus.subscribe_all(&refs).await?;
    let mut nodes = NodeDirectory::new();
    nodes.set_live(live_nodes(&bus).await.unwrap_or_default());
    core.set_live_nodes(nodes.live());
    let (live_tx, mut live_rx) = watch::channel(nodes.live().to_vec());
    let refresher = tokio::spawn(refresh_nodes(
        bus.clone(),
        Duration::from_secs_f64(cfg.node_refresh_s),
        live_tx,
    ));
    let token = bus.declare_alive(Role::Agent, &robot).await?;
    tracing::info!(%robot, nodes = nodes.live().len(), "agent up");

    let mut svc = Service {
        bus: &bus,
        core: &mut core,
        nodes: &mut nodes,
        ticks: VecDeque::new(),
        wall: MonotonicClock::new(),
        cmd_key: keys.wheel_cmd(&robot),
        decision_key: keys.decision(&robot),
        last_tick_wall_s: None,
        link_delay: match cfg.timing {
            TimingMode::Measured => Some(cfg.link_delay.clone()),
            TimingMode::Modeled => None,
        },
        remote_timeout: Duration::from_secs_f64(match cfg.timing {
            TimingMode::Measured => cfg.remote_deadline_s,
            TimingMode::Modeled => cfg.remote_deadline_s.max(cfg.modeled.wall_timeout_s),
        }),
    };
    let camera_wait = Duration::from_secs_f64(cfg.camera_wait_s);
    'run: loop {
        let next = tokio::select! {
            biased;
            () = shutdown_requested(&mut shutdown) => break 'run,
            m = inbox.recv() => m,
        };
        let Some(m) = next else { break 'run };
        svc.dispatch(m);
        while let Some(tick) = svc.ticks.pop_front() {
            if cfg.clock == ClockMode::Realtime && !svc.ticks.is_empty() {
                svc.core.note_skipped_tick();
                continue;
            }
            if cfg.clock == ClockMode::Lockstep && !svc.core.camera_ready(tick.stamp_ns) {
                let deadline = tokio::time::Instant::now() + camera_wait;
                loop {
                    tokio::select! {
                        biased;
                        () = shutdown_requested(&mut shutdown) => break 'run,
                        () = tokio::time::sleep_until(deadline) => {
                            svc.core.note_camera_wait_timeout();
                            tracing::debug!(stamp_ns = tick.stamp_ns, "camera wait timed out");
                            break;
                        }
                        m = inbox.recv() => match m {
                            Some(m) => svc.dispatch(m),
                            None => break 'run,
                        },
                    }
                    if svc.core.camera_ready(tick.stamp_ns) {
                        break;
                    }
                }
            }
            if live_rx.has_changed().unwrap_or(false) {
                let ids = live_rx.borrow_and_update().clone();
                svc.nodes.set_live(ids);
                svc.core.set_live_nodes(svc.nodes.live());
            }
            svc.serve(&tick).await;
        }
    }
    refresher.abort();
    drop(token);
    let mut report = core.report();
    let stats = bus.stats();
    stats.refusals.flush();
    report.bad_inputs.bus_rejected = stats.rejected();
    report.bad_inputs.reasons = stats.refusals.counts();
    report.bad_inputs.inbox_dropped = stats.inbox_dropped();
    report.bad_inputs.inbox_high_water = stats.inbox_high_water();
    tracing::info!("{report}");
    Ok(report)
}

struct Service<'a> {
    bus: &'a Bus,
    core: &'a mut AgentCore,
    nodes: &'a mut NodeDirectory,
    ticks: VecDeque<ClockTick>,
    /// Times the onboard solves.
    wall: MonotonicClock,
    cmd_key: String,
    decision_key: String,
    remote_timeout: Duration,
    /// Wall time of the last accepted tick (the world's clock is silent past
    /// [`RESYNC_AFTER_S`]).
    last_tick_wall_s: Option<f64>,
    /// The injected link delay, waited for real (measured timing; modeled timing adds it to
    /// the modeled transport instead).
    link_delay: Option<crate::delay::LinkDelay>,
}

impl Service<'_> {
    /// Routes one input; a message of the wrong type for its key is refused and counted.
    fn dispatch(&mut self, r: Received) {
        let Received { key, msg } = r;
        let expected = self
            .bus
            .keys()
            .parse(&key)
            .ok()
            .and_then(|k| k.message_kind());
        if expected != Some(msg.kind()) {
            let detail = format!("{} on this key", msg.kind());
            self.bus.stats().reject("wrong_type", &key, &detail);
            return;
        }
        let result = match msg {
            Message::ClockTick(t) => {
                let last = self.ticks.back().map(|q| q.stamp_ns);
                let now_s = self.wall.now_s();
                let silent = self
                    .last_tick_wall_s
                    .is_none_or(|at| now_s - at >= RESYNC_AFTER_S);
                self.core.check_tick(&t, last, silent).map(|()| {
                    self.last_tick_wall_s = Some(now_s);
                    self.ticks.push_back(t);
                })
            }
            Message::EncoderReading(e) => self.core.on_encoders(&e),
            Message::CameraUgv(m) => self.core.on_camera_ugv(&m).map(|_| ()),
            Message::CameraUav(m) => self.core.on_camera_uav(&m).map(|_| ()),
            Message::NodeLoad(l) => self.nodes.on_load(l),
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.bus.stats().refusals.refuse(e.reason(), &key, &e);
        }
    }

    /// One period: plan, remote request if planned, decide, publish.
    async fn serve(&mut self, tick: &ClockTick) {
        let prepared = self.core.prepare(tick, self.nodes.live().len());
        let refusals = &self.bus.stats().refusals;
        for e in self.core.take_refused() {
            refusals.refuse(e.reason(), "encoders", &e);
        }
        let prepared = match prepared {
            Ok(p) => p,
            Err(e) => {
                refusals.refuse(e.reason(), "clock", &e);
                return;
            }
        };
        let attempt = match self.core.solve_request(&prepared) {
            None => RemoteAttempt::NotPlanned,
            Some(req) => {
                let delays = self.core.delays();
                match self.nodes.pick_fastest(|id| delays.link_s(id)) {
                    None => RemoteAttempt::NoLiveNode,
                    Some(node) => {
                        let injected = self
                            .link_delay
                            .as_ref()
                            .map_or(0.0, |l| l.extra_s_at(tick.stamp_ns));
                        let injected = Duration::from_secs_f64(injected);
                        remote::request_delayed(self.bus, node, req, self.remote_timeout, injected)
                            .await
                    }
                }
            }
        };
        if let RemoteAttempt::Failed { .. } = &attempt {
            self.core.note_bad_reply_message();
        }
        let out = self.core.complete(prepared, attempt, &self.wall);
        tracing::debug!(
            stamp_ns = out.cmd.stamp_ns,
            outcome = ?out.decision.outcome,
            delay_ns = out.cmd.delay_ns,
            "period served"
        );
        if let Err(e) = self.bus.put(&self.cmd_key, out.cmd).await {
            self.core.note_publish_error();
            tracing::warn!(error = %e, "publishing the wheel command failed");
        }
        if let Err(e) = self.bus.put(&self.decision_key, out.decision).await {
            self.core.note_publish_error();
            tracing::warn!(error = %e, "publishing the decision failed");
        }
    }
}
