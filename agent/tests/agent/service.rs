//! The agent over an in-process zenoh session, against a fake world (encoders, camera
//! estimates, clock ticks of a robot at rest with a target ahead) and fake compute nodes
//! (raw queryables). Every wait is under a timeout.

use std::time::Duration;

use atoc_agent::{AgentConfig, AgentReport, PlacementMode};
use atoc_bus::{Bus, Inbox, ZenohArgs};
use atoc_protocol::{
    CameraUav, CameraUgv, ClockTick, Decision, DecisionOutcome, EncoderReading, Horizon, Id, Keys,
    Message, Placement, Role, SolveOutcome, SolveReply, SolveRequest, WheelCmd, WireFormat,
    decode_as_with_encoding, encode_checked, encoding_for,
};
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tokio::time::timeout;
use zenoh::Wait;

const TS_NS: u64 = 40_000_000;
const WAIT: Duration = Duration::from_secs(20);

fn id(s: &str) -> Id {
    Id::new(s).unwrap()
}

async fn bus(world: &str) -> Bus {
    let cfg = ZenohArgs::in_process().to_zenoh_config().unwrap();
    let session = timeout(WAIT, atoc_bus::open(cfg)).await.unwrap().unwrap();
    Bus::new(session, Keys::new(world).unwrap(), WireFormat::Postcard)
}

fn config(placement: PlacementMode) -> AgentConfig {
    let mut cfg = AgentConfig::default();
    cfg.policy.horizon = 10;
    cfg.policy.placement = placement;
    cfg.camera = "c0".into();
    // Modeled solve times: "fresh within the period" must not depend on the machine's load.
    cfg.timing = atoc_agent::config::TimingMode::Modeled;
    cfg
}

struct Running {
    stop: watch::Sender<bool>,
    task: JoinHandle<Result<AgentReport, atoc_agent::AgentError>>,
    out: Inbox,
}

/// Starts the agent and waits until it is alive (subscribed), listening to its outputs.
async fn start(bus: &Bus, cfg: AgentConfig) -> Running {
    let robot = id(&cfg.robot);
    let keys = bus.keys().clone();
    let out = timeout(
        WAIT,
        bus.subscribe_all(&[&keys.wheel_cmd(&robot), &keys.decision(&robot)]),
    )
    .await
    .unwrap()
    .unwrap();
    let (stop, rx) = watch::channel(false);
    let task = tokio::spawn(atoc_agent::run(bus.clone(), cfg, rx));
    let alive = async {
        loop {
            let live = bus
                .live(Role::Agent, Duration::from_millis(200))
                .await
                .unwrap();
            if live.contains(&robot) {
                return;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    };
    timeout(WAIT, alive).await.expect("agent alive");
    Running { stop, task, out }
}

impl Running {
    async fn stop(self) -> AgentReport {
        self.stop.send(true).unwrap();
        timeout(WAIT, self.task).await.unwrap().unwrap().unwrap()
    }
}

/// One period of the fake world: the robot at rest at the origin, the target 1 m ahead.
async fn publish_period(bus: &Bus, k: u64) {
    let keys = bus.keys();
    let (robot, cam) = (id("r1"), id("c0"));
    let t = k * TS_NS;
    let put = |key: String, msg: Message| async move {
        timeout(WAIT, bus.put(&key, msg)).await.unwrap().unwrap();
    };
    put(
        keys.encoders(&robot),
        EncoderReading {
            stamp_ns: t,
            robot: robot.clone(),
            angle_r_rad: 0.0,
            angle_l_rad: 0.0,
        }
        .into(),
    )
    .await;
    put(
        keys.clock(),
        ClockTick {
            stamp_ns: t,
            step: k,
            period_ns: TS_NS,
        }
        .into(),
    )
    .await;
    // The camera answers after the tick, as the compute node does.
    put(
        keys.camera_ugv(&cam, &robot),
        CameraUgv {
            stamp_ns: t,
            cam: cam.clone(),
            robot: robot.clone(),
            x_m: 0.0,
            y_m: 0.0,
            theta_rad: 0.0,
            vx_mps: 0.0,
            vy_mps: 0.0,
        }
        .into(),
    )
    .await;
    put(
        keys.camera_uav(&cam),
        CameraUav {
            stamp_ns: t,
            cam: cam.clone(),
            x_m: 1.0,
            y_m: 0.1,
            theta_rad: 0.0,
            v_mps: 0.1,
            omega_radps: 0.0,
            z_m: 1.0,
            valid: true,
        }
        .into(),
    )
    .await;
}

/// The command and the decision of one period.
async fn outputs(out: &mut Inbox) -> (WheelCmd, Decision) {
    let mut cmd = None;
    let mut decision = None;
    while cmd.is_none() || decision.is_none() {
        let r = timeout(WAIT, out.recv())
            .await
            .expect("agent output")
            .unwrap();
        match r.msg {
            Message::WheelCmd(c) => {
                assert!(cmd.is_none(), "two commands in one period");
                cmd = Some(c);
            }
            Message::Decision(d) => {
                assert!(decision.is_none(), "two decisions in one period");
                decision = Some(d);
            }
            other => panic!("unexpected {other:?}"),
        }
    }
    (cmd.unwrap(), decision.unwrap())
}

async fn no_more_output(out: &mut Inbox) {
    assert!(out.recv_timeout(Duration::from_millis(300)).await.is_none());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_command_and_one_decision_per_tick_with_the_tick_stamp() {
    let bus = bus("agent-onboard").await;
    let mut run = start(&bus, config(PlacementMode::Onboard)).await;
    for k in 0..4 {
        publish_period(&bus, k).await;
        let (cmd, d) = outputs(&mut run.out).await;
        assert_eq!(
            (cmd.stamp_ns, cmd.seq, cmd.robot.as_str()),
            (k * TS_NS, k, "r1")
        );
        assert_eq!((d.stamp_ns, d.cmd_seq), (k * TS_NS, k));
        assert_eq!(d.outcome, DecisionOutcome::Fresh);
        assert_eq!(
            (d.horizon, d.placement.clone()),
            (Horizon::new(10), Placement::Onboard)
        );
        assert!(cmd.delay_ns > 0 && cmd.delay_ns < TS_NS, "{cmd:?}");
        assert_eq!(cmd.delay_ns, (d.actual_time_s * 1e9).round() as u64);
        // The target is ahead: forward.
        assert!(cmd.omega_dr_radps + cmd.omega_dl_radps > 1.0, "{cmd:?}");
        assert_eq!(d.counters.steps, k + 1);
    }
    no_more_output(&mut run.out).await;
    let report = run.stop().await;
    assert_eq!(
        (report.steps, report.outcomes.fresh, report.onboard_solves),
        (4, 4, 4)
    );
    assert_eq!(report.onboard_solve_ms[0].count, 4);
    assert_eq!(report.stale_inputs.camera_wait_timeouts, 0);
    assert_eq!(report.bad_inputs.bus_rejected, 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_a_compute_node_it_falls_back_onboard() {
    let bus = bus("agent-no-node").await;
    let mut run = start(&bus, config(PlacementMode::RemoteWithFallback)).await;
    for k in 0..3 {
        publish_period(&bus, k).await;
        let (cmd, d) = outputs(&mut run.out).await;
        assert_eq!(cmd.stamp_ns, k * TS_NS);
        assert_eq!(d.outcome, DecisionOutcome::FallbackOnboard);
        assert_eq!(d.placement, Placement::Onboard);
        assert_eq!(d.fallback_reason.as_deref(), Some("remote no live node"));
        assert_eq!(d.counters.fallback_onboard, k + 1);
        assert_eq!(d.counters.remote_requests, 0);
    }
    let report = run.stop().await;
    assert_eq!(report.fallbacks.no_live_node, 3);
    assert_eq!(report.fallbacks.total(), 3);
    assert_eq!((report.onboard_solves, report.remote_requests), (3, 0));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_busy_node_makes_it_fall_back_and_count_busy() {
    let bus = bus("agent-busy").await;
    let keys = bus.keys().clone();
    let node = id("n1");
    // A raw queryable answering Busy to every request, and the node's liveliness token.
    let reply_key = keys.nmpc_solve(&node);
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::<SolveRequest>::new()));
    let seen_cb = seen.clone();
    let node_cb = node.clone();
    let _queryable = timeout(
        WAIT,
        bus.session()
            .declare_queryable(reply_key.clone())
            .callback(move |query| {
                let bytes = query
                    .payload()
                    .map(|p| p.to_bytes().to_vec())
                    .unwrap_or_default();
                let encoding = query.encoding().map(|e| e.to_string()).unwrap_or_default();
                let req: SolveRequest = decode_as_with_encoding(&bytes, &encoding).unwrap();
                let reply = Message::from(SolveReply {
                    request_id: req.request_id,
                    node: node_cb.clone(),
                    outcome: SolveOutcome::Busy { queue_len: 4 },
                });
                seen_cb.lock().unwrap().push(req);
                let payload = encode_checked(&reply, WireFormat::Postcard).unwrap();
                query
                    .reply(query.key_expr().clone(), payload)
                    .encoding(encoding_for(&reply, WireFormat::Postcard))
                    .wait()
                    .unwrap();
            }),
    )
    .await
    .unwrap()
    .unwrap();
    let _token = timeout(WAIT, bus.declare_alive(Role::ComputeNode, &node))
        .await
        .unwrap()
        .unwrap();
    let mut cfg = config(PlacementMode::RemoteWithFallback);
    // A loaded test machine must not turn "busy" into "no reply".
    cfg.remote_deadline_s = 0.5;
    let mut run = start(&bus, cfg).await;
    for k in 0..3 {
        publish_period(&bus, k).await;
        let (cmd, d) = outputs(&mut run.out).await;
        assert_eq!(cmd.stamp_ns, k * TS_NS);
        assert_eq!(d.placement, Placement::Remote { node: node.clone() });
        assert_eq!(d.fallback_reason.as_deref(), Some("remote busy"));
        assert_eq!(d.counters.remote_busy, k + 1);
        // The onboard fallback was solved in time (or held when the machine is slow).
        assert!(
            matches!(
                d.outcome,
                DecisionOutcome::FallbackOnboard
                    | DecisionOutcome::HeldPrevious
                    | DecisionOutcome::Stopped
            ),
            "{d:?}"
        );
    }
    let report = run.stop().await;
    assert_eq!((report.fallbacks.busy, report.remote_requests), (3, 3));
    assert_eq!(report.onboard_solves, 3);
    let seen = seen.lock().unwrap();
    assert_eq!(seen.len(), 3);
    for (k, req) in seen.iter().enumerate() {
        assert_eq!((req.robot.as_str(), req.horizon.get()), ("r1", 10));
        assert!(req.stamp_ns >= k as u64 * TS_NS && req.stamp_ns < (k as u64 + 1) * TS_NS);
        assert_eq!(req.deadline_ns, 500_000_000);
        // From the second request on, the warm start is the previous sequence.
        assert_eq!(req.warm_start.is_some(), k > 0);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_waits_for_the_camera_and_survives_garbage() {
    let bus = bus("agent-wait").await;
    let keys = bus.keys().clone();
    let mut cfg = config(PlacementMode::Onboard);
    cfg.camera_wait_s = 0.3;
    let mut run = start(&bus, cfg).await;
    // Garbage on the encoder key and a message of the wrong type on the clock key.
    timeout(
        WAIT,
        bus.session()
            .put(keys.encoders(&id("r1")), b"\x01garbage".to_vec())
            .encoding(atoc_protocol::POSTCARD_ENCODING),
    )
    .await
    .unwrap()
    .unwrap();
    let wrong = EncoderReading {
        stamp_ns: 0,
        robot: id("r1"),
        angle_r_rad: 0.0,
        angle_l_rad: 0.0,
    };
    timeout(WAIT, bus.put(&keys.clock(), wrong))
        .await
        .unwrap()
        .unwrap();
    // Tick 0 with no estimate at all: the wait runs out, the wheels get zero.
    let tick = |k: u64| ClockTick {
        stamp_ns: k * TS_NS,
        step: k,
        period_ns: TS_NS,
    };
    timeout(WAIT, bus.put(&keys.clock(), tick(0)))
        .await
        .unwrap()
        .unwrap();
    let (cmd, d) = outputs(&mut run.out).await;
    assert_eq!((cmd.stamp_ns, d.outcome), (0, DecisionOutcome::Stopped));
    assert_eq!(
        (cmd.omega_dr_radps, cmd.omega_dl_radps, cmd.delay_ns),
        (0.0, 0.0, 0)
    );
    // Tick 1: the camera answers 100 ms after the tick; the agent waits for it.
    timeout(WAIT, bus.put(&keys.clock(), tick(1)))
        .await
        .unwrap()
        .unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert!(
        run.out.try_recv().is_none(),
        "decided before the camera answered"
    );
    publish_period(&bus, 1).await; // encoders, a duplicate tick 1 (refused), camera
    let (cmd, d) = outputs(&mut run.out).await;
    assert_eq!((cmd.stamp_ns, d.outcome), (TS_NS, DecisionOutcome::Fresh));
    no_more_output(&mut run.out).await;
    let report = run.stop().await;
    assert_eq!(report.steps, 2);
    assert_eq!(report.stopped_no_estimate, 1);
    assert_eq!(report.stale_inputs.camera_wait_timeouts, 1);
    assert_eq!(report.bad_inputs.ticks, 1);
    assert_eq!(report.bad_inputs.bus_rejected, 2);
}
