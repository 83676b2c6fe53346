//! The world-sim service over Zenoh: truth at its rate, commands moving the wheels, bad
//! commands refused, lockstep waiting and missed deadlines, determinism, two sessions on
//! loopback TCP, the shipped config. Every await is under a timeout; scouting is off.

use std::collections::BTreeMap;
use std::future::Future;
use std::time::Duration;

use atoc_bus::{Bus, ZenohArgs};
use atoc_protocol::{
    ClockMode, ClockTick, Id, Keys, Message, Role, TruthUgv, WheelCmd, WireFormat, encode,
    encoding_for,
};
use atoc_world_sim::scenario::load_scenario;
use atoc_world_sim::service::{self, ServiceError, WorldReport, WorldSimConfig};
use atoc_world_sim::{EncoderConfig, RobotConfig, Scenario, ScenarioError, World, WorldConfig};
use tokio::sync::watch;

pub(crate) const MS: u64 = 1_000_000;
/// Wall limit of any single await in these tests.
const LIMIT: Duration = Duration::from_secs(30);
pub(crate) const ROBOT: &str = "ugv0";

pub(crate) async fn within<F: Future>(what: &str, f: F) -> F::Output {
    tokio::time::timeout(LIMIT, f)
        .await
        .unwrap_or_else(|_| panic!("timed out: {what}"))
}

pub(crate) async fn open(args: ZenohArgs) -> zenoh::Session {
    within("open", atoc_bus::open(args.to_zenoh_config().unwrap()))
        .await
        .unwrap()
}

pub(crate) fn bus(session: &zenoh::Session, world: &str) -> Bus {
    Bus::new(
        session.clone(),
        Keys::new(world).unwrap(),
        WireFormat::Postcard,
    )
}

/// A short lockstep run of the gentle scenario with one robot.
pub(crate) fn config(world: &str, duration_s: f64) -> WorldSimConfig {
    WorldSimConfig {
        world: WorldConfig {
            world_id: world.into(),
            scenario: "hover_line".into(),
            ..WorldConfig::default()
        },
        clock: ClockMode::Lockstep,
        lockstep_timeout_s: 5.0,
        startup_wait_s: 0.0,
        duration_s: Some(duration_s),
        ..WorldSimConfig::default()
    }
}

/// Spawn the service; returns its join handle and the shutdown sender.
pub(crate) fn spawn_sim(
    bus: Bus,
    cfg: WorldSimConfig,
) -> (
    tokio::task::JoinHandle<Result<WorldReport, ServiceError>>,
    watch::Sender<bool>,
) {
    let (tx, rx) = watch::channel(false);
    (tokio::spawn(service::run(bus, cfg, rx)), tx)
}

pub(crate) async fn finish(
    h: tokio::task::JoinHandle<Result<WorldReport, ServiceError>>,
) -> WorldReport {
    within("the sim to finish", h).await.unwrap().unwrap()
}

/// What a subscriber to truth, encoders and the clock saw, in arrival order.
pub(crate) async fn drain(inbox: &mut atoc_bus::Inbox) -> Vec<(String, Message)> {
    let mut out = Vec::new();
    while let Some(r) = inbox.try_recv() {
        out.push((r.key, r.msg));
    }
    out
}

pub(crate) async fn observe(b: &Bus) -> atoc_bus::Inbox {
    let k = b.keys();
    within(
        "subscribe",
        b.subscribe_all(&[&k.truth_all(), &k.encoders_all(), &k.clock()]),
    )
    .await
    .unwrap()
}

/// Wheel set-points and delay (ns) a scripted agent sends for step k; `None` = skip.
pub(crate) type Script = fn(u64) -> Option<([f64; 2], u64)>;

#[derive(Debug, Default)]
pub(crate) struct AgentLog {
    ticks: Vec<ClockTick>,
    /// A tick found already queued right after one was received (the sim did not wait).
    saw_queued_tick: bool,
}

/// A fake agent: subscribes to the clock (before returning, so it cannot miss tick 0), then
/// on each tick, after `think` of wall time, sends the scripted command stamped with the
/// tick. Its task ends after the tick of `last_step`.
pub(crate) async fn start_agent(
    b: Bus,
    last_step: u64,
    think: Duration,
    script: Script,
) -> tokio::task::JoinHandle<AgentLog> {
    let robot = Id::new(ROBOT).unwrap();
    let mut inbox = within("subscribe", b.subscribe(&b.keys().clock()))
        .await
        .unwrap();
    tokio::spawn(async move { agent_loop(b, robot, &mut inbox, last_step, think, script).await })
}

async fn agent_loop(
    b: Bus,
    robot: Id,
    inbox: &mut atoc_bus::Inbox,
    last_step: u64,
    think: Duration,
    script: Script,
) -> AgentLog {
    let mut log = AgentLog::default();
    loop {
        let r = within("a tick", inbox.recv()).await.expect("bus gone");
        let tick = b.expect::<ClockTick>(&r.key, r.msg).expect("a tick");
        if inbox.try_recv().is_some() {
            log.saw_queued_tick = true;
        }
        log.ticks.push(tick.clone());
        if tick.step == last_step {
            return log;
        }
        if let Some((omega, delay_ns)) = script(tick.step) {
            tokio::time::sleep(think).await;
            let cmd = WheelCmd {
                robot: robot.clone(),
                seq: tick.step,
                stamp_ns: tick.stamp_ns,
                omega_dr_radps: omega[0],
                omega_dl_radps: omega[1],
                delay_ns,
            };
            within("put", b.put(&b.keys().wheel_cmd(&robot), cmd))
                .await
                .unwrap();
        }
    }
}

pub(crate) fn truth_ugvs(msgs: &[(String, Message)]) -> Vec<TruthUgv> {
    msgs.iter()
        .filter_map(|(_, m)| match m {
            Message::TruthUgv(t) => Some(t.clone()),
            _ => None,
        })
        .collect()
}

fn count_kind(msgs: &[(String, Message)], kind: atoc_protocol::MessageKind) -> usize {
    msgs.iter().filter(|(_, m)| m.kind() == kind).count()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn truth_arrives_at_the_configured_rate_in_realtime() {
    let s = open(ZenohArgs::in_process()).await;
    let b = bus(&s, "rate");
    let mut inbox = observe(&b).await;
    let cfg = WorldSimConfig {
        clock: ClockMode::Realtime,
        truth_rate_hz: 200,
        realtime_factor: 4.0,
        ..config("rate", 0.48)
    };
    let (h, _stop) = spawn_sim(b.clone(), cfg);
    let report = finish(h).await;
    let msgs = drain(&mut inbox).await;

    // 0.48 s = 12 periods: ticks 0..=12; truth every 5 ms from 0 to 480 ms.
    assert_eq!(report.steps, 13);
    assert_eq!(report.sim_time_s, 0.48);
    let uav: Vec<u64> = msgs
        .iter()
        .filter_map(|(k, m)| match m {
            Message::TruthUav(t) => {
                assert_eq!(k, &b.keys().truth_uav());
                Some(t.stamp_ns)
            }
            _ => None,
        })
        .collect();
    assert_eq!(uav, (0..=96).map(|i| i * 5 * MS).collect::<Vec<_>>());
    assert_eq!(report.truth_samples, 97);
    let ugv: Vec<u64> = truth_ugvs(&msgs).iter().map(|t| t.stamp_ns).collect();
    assert_eq!(ugv, uav);
    // Nobody answered: in realtime every finished period is a missed deadline.
    assert_eq!(report.missed_deadlines_total, 12);
    assert_eq!(
        report.missed_deadlines,
        BTreeMap::from([(ROBOT.to_string(), 12)])
    );
    // Paced: 0.48 simulated seconds at 4x take at least 0.12 s of wall time.
    assert!(report.wall_time_s >= 0.12, "{}", report.wall_time_s);
    // The decoded truth is the scenario's start at t = 0: at rest, level.
    let Message::TruthUav(first) = &msgs[0].1 else {
        panic!("truth/uav first, got {:?}", msgs[0].1.kind())
    };
    let start = Scenario::builtin("hover_line")
        .unwrap()
        .trajectory()
        .sample(0.0);
    assert_eq!(first.position_m, [start.pos[0], start.pos[1], start.pos[2]]);
    assert_eq!(first.velocity_mps, [0.0; 3]);
    s.close().await.unwrap();
}

/// Whatever order the sim publishes in at a tick: truth/uav, truth/ugv, encoders, clock.
fn assert_tick_order(keys: &Keys, msgs: &[(String, Message)]) {
    let robot = Id::new(ROBOT).unwrap();
    let mut saw_clock = 0;
    for (i, (key, m)) in msgs.iter().enumerate() {
        if let Message::ClockTick(t) = m {
            saw_clock += 1;
            let before: Vec<&str> = msgs[..i].iter().rev().map(|(k, _)| k.as_str()).collect();
            // Right before the tick: encoders (one per 10 ms since the last tick), then the
            // truth of t_k, robot then UAV (read backwards).
            let n_enc = if t.step == 0 { 1 } else { 4 };
            let enc = keys.encoders(&robot);
            assert!(
                before[..n_enc].iter().all(|k| *k == enc),
                "{:?}",
                &before[..n_enc]
            );
            assert_eq!(before[n_enc], keys.truth_ugv(&robot));
            assert_eq!(before[n_enc + 1], keys.truth_uav());
            for (_, m) in &msgs[i - n_enc - 2..i] {
                if let Message::EncoderReading(e) = m {
                    assert!(e.stamp_ns <= t.stamp_ns && e.stamp_ns + 40 * MS > t.stamp_ns);
                } else {
                    assert_eq!(m.stamp_ns(), Some(t.stamp_ns));
                }
            }
            assert_eq!(key, &keys.clock());
        }
    }
    assert!(saw_clock > 0);
}

fn steady_command(_k: u64) -> Option<([f64; 2], u64)> {
    Some(([6.0, 3.0], 5 * MS))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn commands_over_zenoh_drive_the_wheels_as_in_the_pure_world() {
    let s = open(ZenohArgs::in_process()).await;
    let b = bus(&s, "drive");
    let mut inbox = observe(&b).await;
    let cfg = config("drive", 1.0);
    let agent = start_agent(bus(&s, "drive"), 25, Duration::ZERO, steady_command).await;
    let (h, _stop) = spawn_sim(b.clone(), cfg.clone());
    let report = finish(h).await;
    let log = within("agent", agent).await.unwrap();
    let msgs = drain(&mut inbox).await;

    assert_eq!(log.ticks.len(), 26);
    assert_eq!(report.steps, 26);
    assert_eq!(report.commands_applied, 25, "ticks 0..24 answered");
    assert_eq!(
        (report.missed_deadlines_total, report.rejected_commands),
        (0, 0)
    );
    assert_tick_order(b.keys(), &msgs);

    // The same commands applied to the pure world give the same truth, bit for bit.
    let scenario = Scenario::builtin("hover_line").unwrap();
    let mut w = World::new(cfg.world.clone(), scenario).unwrap();
    let truth = truth_ugvs(&msgs);
    assert_eq!(truth.len(), 101);
    for t in &truth {
        w.advance_to(t.stamp_ns).unwrap();
        assert_eq!(w.ugv(0).unwrap().state, t.state, "t = {} ns", t.stamp_ns);
        if t.stamp_ns % (40 * MS) == 0 && t.stamp_ns < 1000 * MS {
            w.apply_command_at(0, t.stamp_ns + 5 * MS, [6.0, 3.0])
                .unwrap();
        }
    }
    // And the wheels went from rest toward the set-points.
    let (first, last) = (&truth[0].state, &truth[truth.len() - 1].state);
    assert_eq!((first[4], first[7]), (0.0, 0.0));
    assert!((last[4] - 6.0).abs() < 1.5, "ω_r = {}", last[4]);
    assert!((last[7] - 3.0).abs() < 0.75, "ω_l = {}", last[7]);
    assert!(last[4] > last[7] + 1.0, "turning left: ω_r > ω_l");
    s.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_commands_are_rejected_counted_and_the_sim_runs_on() {
    let s = open(ZenohArgs::in_process()).await;
    let b = bus(&s, "bad");
    let bus_stats = b.stats().clone();
    let mut inbox = observe(&b).await;
    let keys = b.keys().clone();
    let robot = Id::new(ROBOT).unwrap();
    let key = keys.wheel_cmd(&robot);
    let mut clock = within("subscribe", b.subscribe(&keys.clock()))
        .await
        .unwrap();
    let (h, _stop) = spawn_sim(b.clone(), config("bad", 0.4));

    let agent_bus = bus(&s, "bad");
    let good = |t: &ClockTick| WheelCmd {
        robot: robot.clone(),
        seq: t.step,
        stamp_ns: t.stamp_ns,
        omega_dr_radps: 2.0,
        omega_dl_radps: 2.0,
        delay_ns: 0,
    };
    loop {
        let r = within("tick", clock.recv()).await.unwrap();
        let t = agent_bus.expect::<ClockTick>(&r.key, r.msg).unwrap();
        if t.step == 10 {
            break;
        }
        if t.step == 2 {
            let raw = |bytes: Vec<u8>, enc: String| {
                let (s, key) = (s.clone(), key.clone());
                async move { s.put(key, bytes).encoding(enc).await.unwrap() }
            };
            // Garbage with the postcard encoding, and garbage JSON.
            within(
                "put",
                raw(
                    vec![0xff, 0x13, 0x37, 0x00],
                    "application/postcard;WheelCmd".into(),
                ),
            )
            .await;
            within(
                "put",
                raw(
                    b"{\"version\":1,\"message\":".to_vec(),
                    "application/json".into(),
                ),
            )
            .await;
            // A NaN command (the bus refuses to send it, so encode it unchecked).
            let nan = Message::WheelCmd(WheelCmd {
                omega_dr_radps: f64::NAN,
                ..good(&t)
            });
            within(
                "put",
                raw(
                    encode(&nan, WireFormat::Postcard),
                    encoding_for(&nan, WireFormat::Postcard),
                ),
            )
            .await;
            // Valid messages that the world must still refuse.
            let ghost = Id::new("ghost").unwrap();
            let put = |k: String, c: WheelCmd| {
                let ab = agent_bus.clone();
                async move { ab.put(&k, c).await.unwrap() }
            };
            within(
                "put",
                put(
                    keys.wheel_cmd(&ghost),
                    WheelCmd {
                        robot: ghost.clone(),
                        ..good(&t)
                    },
                ),
            )
            .await;
            within(
                "put",
                put(
                    key.clone(),
                    WheelCmd {
                        robot: ghost.clone(),
                        ..good(&t)
                    },
                ),
            )
            .await;
            within(
                "put",
                put(
                    key.clone(),
                    WheelCmd {
                        stamp_ns: t.stamp_ns + 40 * MS,
                        ..good(&t)
                    },
                ),
            )
            .await;
            // A message of the wrong type on the command key.
            within("put", agent_bus.put(&key, t.clone())).await.unwrap();
        }
        within("put", agent_bus.put(&key, good(&t))).await.unwrap();
    }
    let report = finish(h).await;
    let msgs = drain(&mut inbox).await;

    assert_eq!(report.rejected_commands, 7);
    // Three never decoded and one was the wrong type: the bus counted those four.
    assert_eq!(bus_stats.rejected(), 4);
    // The run went on to the end with every good command applied in time.
    assert_eq!(report.steps, 11);
    assert_eq!(report.commands_applied, 10);
    assert_eq!(report.missed_deadlines_total, 0);
    assert_eq!(count_kind(&msgs, atoc_protocol::MessageKind::ClockTick), 11);
    let last = truth_ugvs(&msgs).pop().unwrap();
    assert_eq!(last.stamp_ns, 400 * MS);
    assert!(
        last.state[4] > 0.5 && last.state[7] > 0.5,
        "{:?}",
        last.state
    );
    s.close().await.unwrap();
}

fn skip_step_3(k: u64) -> Option<([f64; 2], u64)> {
    (k != 3).then_some(([1.0, -1.0], 2 * MS))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_waits_for_each_command_and_counts_a_missing_one() {
    let s = open(ZenohArgs::in_process()).await;
    let b = bus(&s, "lock");
    let cfg = WorldSimConfig {
        lockstep_timeout_s: 0.3,
        ..config("lock", 0.4)
    };
    // The agent thinks 15 ms per tick: a sim that did not wait would run ahead of it.
    let agent = start_agent(bus(&s, "lock"), 10, Duration::from_millis(15), skip_step_3).await;
    let (h, _stop) = spawn_sim(b, cfg);
    let report = finish(h).await;
    let log = within("agent", agent).await.unwrap();

    assert_eq!(report.steps, 11);
    assert_eq!(
        log.ticks.iter().map(|t| t.step).collect::<Vec<_>>(),
        (0..=10).collect::<Vec<_>>()
    );
    assert!(
        !log.saw_queued_tick,
        "the sim published a tick before the previous command"
    );
    assert_eq!(
        report.missed_deadlines,
        BTreeMap::from([(ROBOT.to_string(), 1)])
    );
    assert_eq!(report.missed_deadlines_total, 1);
    assert_eq!(report.commands_applied, 9);
    assert_eq!(report.rejected_commands, 0);
    // It waited the 0.3 s timeout for step 3 and 15 ms for each of the others.
    assert!(
        report.wall_time_s >= 0.3 + 9.0 * 0.015,
        "{}",
        report.wall_time_s
    );
    s.close().await.unwrap();
}

fn varying(k: u64) -> Option<([f64; 2], u64)> {
    let x = k as f64;
    Some((
        [4.0 + (0.7 * x).sin(), 3.0 + (0.3 * x).cos()],
        (k % 7) * MS + 300_000,
    ))
}

async fn scripted_run(seed: u64) -> (WorldReport, Vec<(String, Message)>) {
    let s = open(ZenohArgs::in_process()).await;
    let b = bus(&s, "det");
    let mut inbox = observe(&b).await;
    let mut cfg = config("det", 0.6);
    cfg.world.seed = seed;
    cfg.world.encoder = EncoderConfig {
        noise_std_counts: 0.8,
        ..EncoderConfig::default()
    };
    let agent = start_agent(bus(&s, "det"), 15, Duration::ZERO, varying).await;
    let (h, _stop) = spawn_sim(b, cfg);
    let report = finish(h).await;
    within("agent", agent).await.unwrap();
    let msgs = drain(&mut inbox).await;
    s.close().await.unwrap();
    (report, msgs)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_runs_with_the_same_seed_and_commands_are_identical() {
    let (ra, a) = scripted_run(11).await;
    let (rb, b) = scripted_run(11).await;
    let (rc, c) = scripted_run(12).await;
    for r in [&ra, &rb, &rc] {
        assert_eq!(
            (r.steps, r.commands_applied, r.missed_deadlines_total),
            (16, 15, 0)
        );
    }
    assert_eq!(a.len(), b.len());
    assert_eq!(a, b, "same seed, same commands: the same stream");
    // Same commands, another encoder-noise seed: the truth is the same, the encoders not.
    let only = |m: &[(String, Message)], kind| {
        m.iter()
            .filter(|(_, x)| x.kind() == kind)
            .cloned()
            .collect::<Vec<_>>()
    };
    use atoc_protocol::MessageKind::{EncoderReading, TruthUgv};
    assert_eq!(only(&a, TruthUgv), only(&c, TruthUgv));
    assert_ne!(only(&a, EncoderReading), only(&c, EncoderReading));
    assert_eq!(only(&a, EncoderReading).len(), 61);
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn works_across_two_sessions_on_loopback_tcp() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let sim_session = open(ZenohArgs {
        listen: vec![endpoint.clone()],
        ..ZenohArgs::in_process()
    })
    .await;
    let agent_session = open(ZenohArgs {
        connect: vec![endpoint],
        ..ZenohArgs::in_process()
    })
    .await;
    // Declare only once the link is up, so the declarations below travel in order.
    within("the link", async {
        while agent_session.info().peers_zid().await.next().is_none() {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await;
    let ab = bus(&agent_session, "tcp");
    let keys = ab.keys().clone();
    let robot = Id::new(ROBOT).unwrap();
    // Subscriptions first, then the tokens the sim waits for: declarations travel in order.
    let mut truth = within("subscribe", ab.subscribe(&keys.truth_uav()))
        .await
        .unwrap();
    let mut clock = within("subscribe", ab.subscribe(&keys.clock()))
        .await
        .unwrap();
    let _agent = within("token", ab.declare_alive(Role::Agent, &robot))
        .await
        .unwrap();
    let _node = within(
        "token",
        ab.declare_alive(Role::ComputeNode, &Id::new("n1").unwrap()),
    )
    .await
    .unwrap();

    let cfg = WorldSimConfig {
        startup_wait_s: 10.0,
        ..config("tcp", 0.4)
    };
    let (h, _stop) = spawn_sim(bus(&sim_session, "tcp"), cfg);
    // The sim's token is visible from this session (it cannot pass tick 0 without us).
    let world_sim = || ab.live(Role::WorldSim, Duration::from_millis(200));
    within("the sim's token", async {
        while world_sim().await.unwrap().is_empty() {}
    })
    .await;
    let log = agent_loop(
        ab.clone(),
        robot,
        &mut clock,
        10,
        Duration::ZERO,
        steady_command,
    )
    .await;
    let report = finish(h).await;

    assert!(
        report.startup_wall_s < 10.0,
        "the sim saw the agent and the node"
    );
    assert_eq!(log.ticks.len(), 11);
    assert_eq!((report.steps, report.commands_applied), (11, 10));
    assert_eq!(report.missed_deadlines_total, 0);
    let mut stamps = Vec::new();
    while let Some(r) = truth.recv_timeout(Duration::from_millis(500)).await {
        stamps.push(r.msg.stamp_ns().unwrap());
    }
    assert_eq!(stamps, (0..=40).map(|i| i * 10 * MS).collect::<Vec<_>>());
    // The token is withdrawn when the run ends.
    within("the token withdrawn", async {
        while !world_sim().await.unwrap().is_empty() {}
    })
    .await;
    agent_session.close().await.unwrap();
    sim_session.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_stops_a_run_and_the_report_says_so() {
    let s = open(ZenohArgs::in_process()).await;
    let b = bus(&s, "stop");
    let mut clock = within("subscribe", b.subscribe(&b.keys().clock()))
        .await
        .unwrap();
    let token_seen = bus(&s, "stop");
    let cfg = WorldSimConfig {
        clock: ClockMode::Realtime,
        ..config("stop", 60.0)
    };
    let (h, stop) = spawn_sim(b, cfg);
    for _ in 0..3 {
        within("tick", clock.recv()).await.unwrap();
    }
    let alive = within(
        "live",
        token_seen.live(Role::WorldSim, Duration::from_millis(200)),
    )
    .await
    .unwrap();
    assert_eq!(alive, vec![Id::new("stop").unwrap()]);
    stop.send(true).unwrap();
    let report = finish(h).await;
    assert!(report.interrupted);
    assert!((3..50).contains(&report.steps), "{}", report.steps);
    s.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bus_of_another_world_is_refused() {
    let s = open(ZenohArgs::in_process()).await;
    let (_h, rx) = watch::channel(false);
    let err = within("run", service::run(bus(&s, "a"), config("b", 1.0), rx))
        .await
        .unwrap_err();
    assert!(matches!(err, ServiceError::WorldMismatch { .. }), "{err}");
    s.close().await.unwrap();
}

#[test]
fn the_shipped_config_parses_and_checks() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../deploy/config/world-sim.toml"
    );
    let cfg = WorldSimConfig::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let t = cfg.timing().unwrap();
    assert_eq!((t.period_ns, t.truth_period_ns), (40 * MS, 10 * MS));
    assert_eq!(t.lockstep_timeout, Duration::from_secs(2));
    // It writes out the defaults, except the robot named like the agent's config.
    let defaults = WorldSimConfig::default();
    assert_eq!(
        WorldSimConfig {
            world: WorldConfig {
                robots: vec![RobotConfig::default()],
                ..cfg.world.clone()
            },
            ..cfg.clone()
        },
        defaults
    );
    assert_eq!(cfg.world.robots[0].id, "r1");
    let sc = load_scenario(&cfg.world.scenario).unwrap();
    assert_eq!(sc.name(), "thesis");
    assert_eq!(
        cfg.duration_ns(&sc).unwrap(),
        (sc.duration_s() * 1e9).round() as u64
    );
}

#[test]
fn bad_configs_are_typed_errors() {
    let bad = |text: &str| match WorldSimConfig::from_toml_str(text) {
        Ok(c) => c.timing().map(|_| ()).unwrap_err(),
        Err(e) => e,
    };
    assert!(matches!(
        bad("clok = \"lockstep\""),
        ServiceError::ConfigParse(_)
    ));
    assert!(matches!(
        bad("clock = \"fast\""),
        ServiceError::ConfigParse(_)
    ));
    assert!(matches!(
        bad("[world]\nworld_idd = \"x\""),
        ServiceError::ConfigParse(_)
    ));
    for text in [
        "control_period_s = 0.0405", // not on the 1 ms grid
        "control_period_s = -0.04",
        "truth_rate_hz = 30",   // 1e9 / 30 is not an integer
        "truth_rate_hz = 2000", // 0.5 ms, finer than the 1 ms step
        "lockstep_timeout_s = 0.0",
        "startup_wait_s = -1.0",
        "realtime_factor = 0.0",
        "duration_s = 0.0",
        "[world]\nfine_step_ns = 0",
    ] {
        assert!(
            matches!(
                bad(text),
                ServiceError::InvalidConfig(_) | ServiceError::World(_)
            ),
            "{text}"
        );
    }
    assert!(matches!(
        load_scenario("no-such-scenario"),
        Err(ScenarioError::Source { .. })
    ));
    assert_eq!(
        "realtime".parse::<ClockMode>().unwrap(),
        ClockMode::Realtime
    );
    assert!("fast".parse::<ClockMode>().is_err());
}

#[test]
fn a_scenario_file_path_loads() {
    let dir = std::env::temp_dir().join(format!("atoc-world-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("short.toml");
    std::fs::write(
        &path,
        "name = \"short\"\n[takeoff]\naltitude_m = 1.0\nduration_s = 2.0\n\
         [descent]\naltitude_m = 0.2\nduration_s = 2.0\n",
    )
    .unwrap();
    let sc = load_scenario(path.to_str().unwrap()).unwrap();
    assert_eq!((sc.name(), sc.duration_s()), ("short", 4.0));
    std::fs::write(&path, "name = \"broken\"\n").unwrap();
    assert!(matches!(
        load_scenario(path.to_str().unwrap()),
        Err(ScenarioError::Parse(_))
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The binary's command line, as `src/main.rs` declares it.
#[derive(clap::Parser)]
pub(crate) struct Cli {
    #[command(flatten)]
    service: atoc_bus::ServiceArgs,
    #[command(flatten)]
    overrides: atoc_world_sim::WorldSimOverrides,
}

pub(crate) fn cli(args: &[&str]) -> Cli {
    use clap::Parser;
    Cli::try_parse_from(std::iter::once("world-sim").chain(args.iter().copied())).unwrap()
}

pub(crate) fn resolve(cli: &Cli) -> Result<WorldSimConfig, ServiceError> {
    WorldSimConfig::resolve(&cli.service, &cli.overrides)
}

/// A temporary folder with a config naming `scenario` and, next to it, a scenario file.
fn config_dir(tag: &str, scenario: &str) -> (std::path::PathBuf, String) {
    let dir = std::env::temp_dir().join(format!("atoc-world-sim-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("short.toml"),
        "name = \"short\"\n[takeoff]\naltitude_m = 1.0\nduration_s = 2.0\n\
         [descent]\naltitude_m = 0.2\nduration_s = 2.0\n",
    )
    .unwrap();
    let path = dir.join("world-sim.toml");
    std::fs::write(
        &path,
        format!(
            "clock = \"lockstep\"\n[world]\nworld_id = \"from-file\"\nscenario = \"{scenario}\"\n"
        ),
    )
    .unwrap();
    (dir, path.display().to_string())
}

#[test]
fn the_command_line_overrides_the_config_file() {
    let cfg = resolve(&cli(&[])).unwrap();
    assert_eq!(cfg, WorldSimConfig::default());
    assert_eq!(cfg.world.world_id, atoc_protocol::DEFAULT_WORLD);

    let (dir, path) = config_dir("overrides", "thesis");
    let cfg = resolve(&cli(&["--config", &path])).unwrap();
    assert_eq!(
        (cfg.world.world_id.as_str(), cfg.world.scenario.as_str()),
        ("from-file", "thesis")
    );
    let cfg = resolve(&cli(&[
        "--config",
        &path,
        "--world",
        "cli",
        "--scenario",
        "hover_line",
        "--clock",
        "realtime",
        "--seed",
        "7",
        "--duration-s",
        "2.5",
    ]))
    .unwrap();
    assert_eq!(cfg.world.world_id, "cli");
    assert_eq!(cfg.world.scenario, "hover_line");
    assert_eq!(cfg.clock, ClockMode::Realtime);
    assert_eq!((cfg.world.seed, cfg.duration_s), (7, Some(2.5)));

    // Checked after the overrides; a missing or malformed file is its own error.
    assert!(matches!(
        resolve(&cli(&["--config", &path, "--duration-s=-1"])),
        Err(ServiceError::InvalidConfig(_))
    ));
    let missing = dir.join("missing.toml").display().to_string();
    assert!(matches!(
        resolve(&cli(&["--config", &missing])),
        Err(ServiceError::ConfigFile(
            atoc_bus::ConfigFileError::Read { .. }
        ))
    ));
    std::fs::write(&path, "clok = \"lockstep\"\n").unwrap();
    assert!(matches!(
        resolve(&cli(&["--config", &path])),
        Err(ServiceError::ConfigFile(
            atoc_bus::ConfigFileError::Parse { .. }
        ))
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_scenario_file_in_the_config_is_relative_to_its_folder() {
    let (dir, path) = config_dir("relative", "short.toml");
    let cfg = resolve(&cli(&["--config", &path])).unwrap();
    assert_eq!(
        cfg.world.scenario,
        dir.join("short.toml").display().to_string()
    );
    let sc = load_scenario(&cfg.world.scenario).unwrap();
    assert_eq!(sc.name(), "short");
    // `--scenario` is the caller's path, left as written; so is a file not in the folder.
    let cfg = resolve(&cli(&["--config", &path, "--scenario", "short.toml"])).unwrap();
    assert_eq!(cfg.world.scenario, "short.toml");
    let (_, other) = config_dir("relative-missing", "elsewhere/short.toml");
    let cfg = resolve(&cli(&["--config", &other])).unwrap();
    assert_eq!(cfg.world.scenario, "elsewhere/short.toml");
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(std::path::Path::new(&other).parent().unwrap()).unwrap();
}

/// A world-sim whose agent joined another world says where the agent is.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_missing_agent_seen_on_another_world_is_named() {
    let session = open(ZenohArgs::in_process()).await;
    let elsewhere = bus(&session, "other-world");
    let _agent = within(
        "token",
        elsewhere.declare_alive(Role::Agent, &Id::new(ROBOT).unwrap()),
    )
    .await
    .unwrap();
    let cfg = WorldSimConfig {
        startup_wait_s: 0.3,
        lockstep_timeout_s: 0.02, // nobody commands: do not wait long for it
        ..config("this-world", 0.08)
    };
    let (h, _stop) = spawn_sim(bus(&session, "this-world"), cfg);
    let report = finish(h).await;
    assert_eq!(
        report.agents_on_other_worlds,
        [("other-world".to_string(), vec![ROBOT.to_string()])].into()
    );

    // With the agent on its own world there is nothing to name.
    let here = bus(&session, "w-ok");
    let _a = within(
        "token",
        here.declare_alive(Role::Agent, &Id::new(ROBOT).unwrap()),
    )
    .await
    .unwrap();
    let cfg = WorldSimConfig {
        startup_wait_s: 0.3,
        lockstep_timeout_s: 0.02, // nobody commands: do not wait long for it
        ..config("w-ok", 0.08)
    };
    let (h, _stop) = spawn_sim(here.clone(), cfg);
    let report = finish(h).await;
    assert!(report.agents_on_other_worlds.is_empty(), "{report:?}");
}
