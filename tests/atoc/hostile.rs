//! Hostile bytes over the wire (docs/hostile-input.md). During a live realtime chase a zenoh
//! client floods, for a few seconds, every key the services subscribe to or query with
//! forgeries of every class: random bytes, truncated / trailing / wrong-version mutations of
//! valid messages, non-finite and out-of-range values, wrong robot ids, replayed (old) and
//! far-future stamps. Each service must stay up and report, count every forgery that reached
//! it under the reason its class implies, log the refusals rate-limited, and the chase must
//! track as well as a clean one.
//!
//! Forgeries that are indistinguishable from the real publisher's samples (a plausible
//! stamp and plausible values on the right key) are not sent: telling those apart needs
//! authentication (the router's access control), not input checks.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use atoc_protocol::{
    CameraUav, CameraUgv, ClockTick, EncoderReading, Horizon, Id, Keys, Message, NodeLoad,
    POSTCARD_ENCODING, PROTOCOL_VERSION, SolveOutcome, SolveRequest, TruthUav, TruthUgv, WheelCmd,
    WireFormat, decode_with_encoding, encode, encoding_for,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use zenoh::qos::CongestionControl;

use crate::common::chase::{ChaseOpts, LiveChase};
use crate::common::procs::serial;
use crate::common::{client, scratch};

const WORLD: &str = "hostile";
const ROBOT: &str = "ugv0";
const NODE: &str = "node0";
const FLOOD: Duration = Duration::from_secs(4);
const CHASE_S: f64 = 12.0;
/// `atoc_bus::refusals::DEFAULT_LOG_INTERVAL`.
const LOG_INTERVAL_S: f64 = 5.0;
/// A clean chase of this scenario tracks to 1.4 cm RMS (README, lockstep 60 s); a realtime
/// one on a loaded machine somewhat worse. A forgery that got through (a far-future stamp
/// blocking the real camera, a bogus command) costs decimetres.
const TRACKING_BOUND_M: f64 = 0.05;
const HOUR_NS: u64 = 3_600_000_000_000;
const SECOND_NS: u64 = 1_000_000_000;

/// What a forgery is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Class {
    Random,
    Truncated,
    Trailing,
    WrongVersion,
    OutOfRange,
    WrongRobot,
    Replayed,
    FarFuture,
}

const CLASSES: [Class; 8] = [
    Class::Random,
    Class::Truncated,
    Class::Trailing,
    Class::WrongVersion,
    Class::OutOfRange,
    Class::WrongRobot,
    Class::Replayed,
    Class::FarFuture,
];

/// Which key a forgery goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Target {
    Cmd,
    Clock,
    Encoders,
    CameraUgv,
    CameraUav,
    TruthUav,
    TruthUgv,
    Load,
    Decision,
}

const TARGETS: [Target; 9] = [
    Target::Cmd,
    Target::Clock,
    Target::Encoders,
    Target::CameraUgv,
    Target::CameraUav,
    Target::TruthUav,
    Target::TruthUgv,
    Target::Load,
    Target::Decision,
];

/// The services that subscribe to a target's key.
fn receivers(t: Target) -> &'static [&'static str] {
    match t {
        Target::Cmd => &["world-sim"],
        Target::Clock => &["agent", "compute-node"],
        Target::Encoders | Target::CameraUgv | Target::CameraUav | Target::Load => &["agent"],
        Target::TruthUav | Target::TruthUgv => &["compute-node"],
        Target::Decision => &[],
    }
}

/// The reason a receiver counts a forgery under; `None` for the random bytes (whatever the
/// decoder trips on first) and the classes that do not apply to the target.
fn reason(t: Target, c: Class) -> Option<&'static str> {
    Some(match c {
        Class::Random => return None,
        Class::Truncated => "malformed",
        Class::Trailing => "trailing_bytes",
        Class::WrongVersion => "wrong_version",
        Class::OutOfRange => match t {
            Target::Clock | Target::Load => "out_of_range",
            _ => "non_finite",
        },
        Class::WrongRobot => match t {
            Target::Cmd | Target::Encoders | Target::CameraUgv | Target::TruthUgv => "wrong_robot",
            _ => return None,
        },
        Class::Replayed => match t {
            Target::Cmd | Target::TruthUav | Target::TruthUgv => "stale",
            Target::Clock | Target::Encoders | Target::CameraUgv | Target::CameraUav => {
                "out_of_order"
            }
            _ => return None,
        },
        Class::FarFuture => match t {
            Target::Load | Target::Decision => return None,
            _ => "far_future",
        },
    })
}

/// Does class `c` apply to target `t`?
fn applies(t: Target, c: Class) -> bool {
    c == Class::Random || reason(t, c).is_some()
}

/// Reasons the bus gives for undecodable bytes (what random bytes may be counted under).
const DECODE_REASONS: [&str; 6] = [
    "malformed",
    "wrong_version",
    "trailing_bytes",
    "wrong_type",
    "non_finite",
    "out_of_range",
];

struct Forger {
    keys: Keys,
    robot: Id,
    ghost: Id,
    cam: Id,
    node: Id,
    rng: ChaCha8Rng,
}

impl Forger {
    /// A valid message of `t` stamped `stamp_ns` (its ids and values the real ones').
    fn valid(&self, t: Target, stamp_ns: u64, robot: &Id) -> Message {
        let (cam, node) = (self.cam.clone(), self.node.clone());
        match t {
            Target::Cmd => WheelCmd {
                robot: robot.clone(),
                seq: stamp_ns / 40_000_000,
                stamp_ns,
                omega_dr_radps: 1.0,
                omega_dl_radps: 1.0,
                delay_ns: 1_000_000,
            }
            .into(),
            Target::Clock => {
                let step = stamp_ns / 40_000_000;
                ClockTick {
                    stamp_ns: step * 40_000_000,
                    step,
                    period_ns: 40_000_000,
                }
                .into()
            }
            Target::Encoders => EncoderReading {
                stamp_ns,
                robot: robot.clone(),
                angle_r_rad: 1.0,
                angle_l_rad: 1.0,
            }
            .into(),
            Target::CameraUgv => CameraUgv {
                stamp_ns,
                cam,
                robot: robot.clone(),
                x_m: 0.0,
                y_m: 0.0,
                theta_rad: 0.0,
                vx_mps: 0.0,
                vy_mps: 0.0,
            }
            .into(),
            Target::CameraUav => CameraUav {
                stamp_ns,
                cam,
                x_m: 0.0,
                y_m: 0.0,
                theta_rad: 0.0,
                v_mps: 0.0,
                omega_radps: 0.0,
                z_m: 1.0,
                valid: true,
            }
            .into(),
            Target::TruthUav => TruthUav {
                stamp_ns,
                position_m: [0.0, 0.0, 1.0],
                attitude_rad: [0.0; 3],
                velocity_mps: [0.0; 3],
                body_rate_radps: [0.0; 3],
            }
            .into(),
            Target::TruthUgv => TruthUgv {
                stamp_ns,
                robot: robot.clone(),
                state: [0.0; 9],
            }
            .into(),
            Target::Load => NodeLoad {
                stamp_ns,
                node,
                queue_len: 0,
                capacity: 4,
                workers: 2,
                busy_workers: 0,
                solved: 0,
                rejected: 0,
                busy_replies: 0,
            }
            .into(),
            Target::Decision => {
                // Nobody among the services subscribes to decisions: random bytes only.
                unreachable!("decisions are forged as random bytes")
            }
        }
    }

    fn key(&self, t: Target) -> String {
        let k = &self.keys;
        match t {
            Target::Cmd => k.wheel_cmd(&self.robot),
            Target::Clock => k.clock(),
            Target::Encoders => k.encoders(&self.robot),
            Target::CameraUgv => k.camera_ugv(&self.cam, &self.robot),
            Target::CameraUav => k.camera_uav(&self.cam),
            Target::TruthUav => k.truth_uav(),
            Target::TruthUgv => k.truth_ugv(&self.robot),
            Target::Load => k.compute_load(&self.node),
            Target::Decision => k.decision(&self.robot),
        }
    }

    /// `(key, payload, encoding)` of one forgery of class `c` for `t`, at simulated `now_ns`.
    fn forge(&mut self, t: Target, c: Class, now_ns: u64) -> (String, Vec<u8>, String) {
        let key = self.key(t);
        if c == Class::Random || t == Target::Decision {
            let n = self.rng.random_range(0..48);
            let bytes: Vec<u8> = (0..n).map(|_| self.rng.random()).collect();
            return (key, bytes, POSTCARD_ENCODING.to_string());
        }
        let (robot, ghost) = (self.robot.clone(), self.ghost.clone());
        let mut msg = match c {
            Class::WrongRobot => self.valid(t, now_ns, &ghost),
            Class::Replayed => self.valid(t, now_ns.saturating_sub(SECOND_NS), &robot),
            Class::FarFuture => self.valid(t, now_ns + HOUR_NS, &robot),
            _ => self.valid(t, now_ns, &robot),
        };
        if c == Class::OutOfRange {
            out_of_range(&mut msg);
        }
        let encoding = encoding_for(&msg, WireFormat::Postcard);
        let mut bytes = encode(&msg, WireFormat::Postcard);
        match c {
            Class::Truncated => {
                let cut = self.rng.random_range(1..=bytes.len().min(8));
                bytes.truncate(bytes.len() - cut);
            }
            Class::Trailing => {
                let n = self.rng.random_range(1..4);
                bytes.extend((0..n).map(|_| self.rng.random::<u8>()));
            }
            // The leading varint is the version: any other one-byte value.
            Class::WrongVersion => {
                let v = self.rng.random_range(0..0x7f_u8);
                bytes[0] = if u16::from(v) >= PROTOCOL_VERSION {
                    v + 1
                } else {
                    v
                };
            }
            _ => {}
        }
        (key, bytes, encoding)
    }
}

/// A value the protocol refuses: a NaN in a float, or counts that cannot be.
fn out_of_range(msg: &mut Message) {
    match msg {
        Message::WheelCmd(m) => m.omega_dr_radps = f64::NAN,
        Message::EncoderReading(m) => m.angle_l_rad = f64::INFINITY,
        Message::CameraUgv(m) => m.x_m = f64::NAN,
        Message::CameraUav(m) => m.theta_rad = f64::NEG_INFINITY,
        Message::TruthUav(m) => m.position_m[2] = f64::NAN,
        Message::TruthUgv(m) => m.state[0] = f64::NAN,
        Message::ClockTick(m) => m.period_ns = 0,
        Message::NodeLoad(m) => m.busy_workers = m.workers + 1,
        other => unreachable!("no out-of-range forgery of {:?}", other.kind()),
    }
}

/// Solve queries to the node: random bytes, mutations, NaN, another problem.
fn forged_request(f: &mut Forger, c: Class, now_ns: u64) -> (Vec<u8>, &'static str) {
    if c == Class::Random {
        let n = f.rng.random_range(0..64);
        return ((0..n).map(|_| f.rng.random()).collect(), "random");
    }
    let horizon = Horizon::try_from(10usize).unwrap();
    let mut req = SolveRequest {
        request_id: f.rng.random(),
        robot: f.robot.clone(),
        stamp_ns: now_ns,
        horizon,
        state: [0.0; 9],
        target: [1.0, 1.0, 0.0, 0.5, 0.0],
        warm_start: None,
        deadline_ns: 20_000_000,
        // No agent's fingerprint: a valid request for a problem this node does not solve.
        problem: 0,
    };
    if c == Class::OutOfRange {
        req.state[3] = f64::NAN;
    }
    let mut bytes = encode(&Message::from(req), WireFormat::Postcard);
    let expected = match c {
        Class::Truncated => {
            bytes.truncate(bytes.len() - 1);
            "malformed"
        }
        Class::Trailing => {
            bytes.push(0);
            "trailing_bytes"
        }
        Class::WrongVersion => {
            bytes[0] = 9;
            "wrong_version"
        }
        Class::OutOfRange => "non_finite",
        _ => "problem_mismatch",
    };
    (bytes, expected)
}

/// What the flood sent.
#[derive(Debug, Default)]
struct Sent {
    /// Per receiving service and expected reason.
    expected: BTreeMap<(&'static str, &'static str), u64>,
    /// Per receiving service: random samples (any decode reason).
    random: BTreeMap<&'static str, u64>,
    /// Per receiving service: every forgery.
    total: BTreeMap<&'static str, u64>,
    samples: u64,
    /// Solve queries by expected reason, and the `Rejected` replies they got.
    queries: BTreeMap<&'static str, u64>,
    rejected_replies: u64,
    by_class: BTreeMap<String, u64>,
}

async fn flood(endpoint: &str, seed: u64) -> Sent {
    let keys = Keys::new(WORLD).unwrap();
    let session = client(endpoint).await;
    let observer = client(endpoint).await;
    // The simulated time now, from world-sim's ticks; the forged ticks reach this subscriber
    // too, so only a tick less than a second after the last one moves it.
    let clock = observer.declare_subscriber(keys.clock()).await.unwrap();
    let now_ns = Arc::new(AtomicU64::new(0));
    let first = tokio::time::timeout(Duration::from_secs(20), clock.recv_async())
        .await
        .expect("a tick within 20 s")
        .unwrap();
    let tick = |s: &zenoh::sample::Sample| {
        let enc = s.encoding().to_string();
        match decode_with_encoding(&s.payload().to_bytes(), &enc) {
            Ok(Message::ClockTick(t)) => Some(t.stamp_ns),
            _ => None,
        }
    };
    now_ns.store(tick(&first).unwrap(), Ordering::Relaxed);
    let watcher = {
        let now_ns = now_ns.clone();
        tokio::spawn(async move {
            while let Ok(s) = clock.recv_async().await {
                let last = now_ns.load(Ordering::Relaxed);
                // Forged ticks (replayed, far-future) are outside this window.
                if let Some(t) = tick(&s).filter(|t| *t > last && *t < last + SECOND_NS) {
                    now_ns.store(t, Ordering::Relaxed);
                }
            }
        })
    };
    // Let the chase settle before the flood.
    tokio::time::sleep(Duration::from_secs(2)).await;

    let mut f = Forger {
        keys: keys.clone(),
        robot: Id::new(ROBOT).unwrap(),
        ghost: Id::new("ghost").unwrap(),
        cam: Id::new("cam0").unwrap(),
        node: Id::new(NODE).unwrap(),
        rng: ChaCha8Rng::seed_from_u64(seed),
    };
    let combos: Vec<(Target, Class)> = TARGETS
        .iter()
        .flat_map(|t| CLASSES.iter().map(move |c| (*t, *c)))
        .filter(|(t, c)| applies(*t, *c))
        .collect();
    let query_classes = [
        Class::Random,
        Class::Truncated,
        Class::Trailing,
        Class::WrongVersion,
        Class::OutOfRange,
        Class::Replayed, // a valid request for another problem
    ];
    let rejected = Arc::new(AtomicU64::new(0));
    let mut queries = Vec::new();
    let mut sent = Sent::default();
    let start = Instant::now();
    let mut i = 0u64;
    while start.elapsed() < FLOOD {
        let now = now_ns.load(Ordering::Relaxed);
        let (t, c) = combos[f.rng.random_range(0..combos.len())];
        let (key, bytes, encoding) = f.forge(t, c, now);
        session
            .put(key, bytes)
            .encoding(encoding)
            .congestion_control(CongestionControl::Block)
            .await
            .expect("put");
        sent.samples += 1;
        *sent.by_class.entry(format!("{c:?}")).or_default() += 1;
        for &r in receivers(t) {
            *sent.total.entry(r).or_default() += 1;
            match reason(t, c) {
                Some(why) if c != Class::Random => *sent.expected.entry((r, why)).or_default() += 1,
                _ => *sent.random.entry(r).or_default() += 1,
            }
        }
        // A solve query every 20 samples, answered by the node at once (never solved).
        if i.is_multiple_of(20) {
            let c = query_classes[f.rng.random_range(0..query_classes.len())];
            let (bytes, why) = forged_request(&mut f, c, now);
            *sent.queries.entry(why).or_default() += 1;
            let replies = session
                .get(keys.nmpc_solve(&f.node))
                .payload(bytes)
                .encoding(format!("{POSTCARD_ENCODING};SolveRequest"))
                .timeout(Duration::from_secs(2))
                .await
                .expect("query");
            let rejected = rejected.clone();
            queries.push(tokio::spawn(async move {
                while let Ok(reply) = replies.recv_async().await {
                    let Ok(s) = reply.result() else { continue };
                    let enc = s.encoding().to_string();
                    if let Ok(Message::SolveReply(r)) =
                        decode_with_encoding(&s.payload().to_bytes(), &enc)
                        && matches!(r.outcome, SolveOutcome::Rejected { .. })
                    {
                        rejected.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }));
        }
        i += 1;
        if i.is_multiple_of(4) {
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
    }
    for q in queries {
        let _ = tokio::time::timeout(Duration::from_secs(5), q).await;
    }
    watcher.abort();
    sent.rejected_replies = rejected.load(Ordering::Relaxed);
    sent
}

/// Refusal counts of a report's map (`{reason: count}`).
fn counts(v: &Value) -> BTreeMap<String, u64> {
    v.as_object()
        .unwrap_or_else(|| panic!("not a refusal map: {v}"))
        .iter()
        .map(|(k, n)| (k.clone(), n.as_u64().unwrap()))
        .collect()
}

/// Checks one service's counts against what reached it; returns a summary line.
fn check_service(name: &'static str, got: &BTreeMap<String, u64>, sent: &Sent) -> String {
    let get = |r: &str| got.get(r).copied().unwrap_or(0);
    for ((svc, why), n) in &sent.expected {
        if *svc == name {
            assert!(
                get(why) >= *n,
                "{name}: {n} forgeries sent that must be refused as {why}, counted {}: {got:?}",
                get(why)
            );
        }
    }
    let total = sent.total.get(name).copied().unwrap_or(0);
    let counted: u64 = got.values().sum();
    // Every forgery is refused once: the counts cover them all and the chase's own inputs
    // add few (a realtime chase refuses little of its own).
    assert!(
        counted >= total,
        "{name}: {total} forgeries reached it, {counted} refusals counted: {got:?}"
    );
    assert!(
        counted <= total + 50,
        "{name}: {counted} refusals for {total} forgeries: {got:?}"
    );
    let random = sent.random.get(name).copied().unwrap_or(0);
    let decode: u64 = DECODE_REASONS.iter().map(|r| get(r)).sum();
    let deterministic: u64 = sent
        .expected
        .iter()
        .filter(|((s, r), _)| *s == name && DECODE_REASONS.contains(r))
        .map(|(_, n)| n)
        .sum();
    assert!(
        decode >= deterministic + random,
        "{name}: {random} random samples not all counted as decode failures: {got:?}"
    );
    format!("{name}: {total} forgeries, {counted} refusals {got:?}")
}

/// Lines of `refused input` in a service's log, and every warn line.
fn log_lines(dir: &std::path::Path, name: &str) -> (usize, usize, String) {
    let log = std::fs::read_to_string(dir.join(format!("{name}.log"))).unwrap_or_default();
    let refused = log.lines().filter(|l| l.contains("refused input")).count();
    let warns = log.lines().filter(|l| l.contains("WARN")).count();
    (refused, warns, log)
}

#[test]
fn hostile_flood_during_a_chase_is_refused_counted_and_harmless() {
    let _serial = serial();
    let dir = scratch("hostile");
    let opts = ChaseOpts {
        clock: "realtime",
        duration_s: CHASE_S,
        log_dir: Some(dir.clone()),
        ..ChaseOpts::default()
    };
    let started = Instant::now();
    let mut chase = LiveChase::start(WORLD, &opts);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let sent = rt.block_on(flood(&chase.endpoint, 12));
    eprintln!("hostile: sent {sent:?}");
    assert!(chase.running(), "world-sim died during the flood");

    let world = chase.report(Duration::from_secs(30));
    let agent = chase.stop("agent", Duration::from_secs(10));
    let node = chase.stop("compute-node", Duration::from_secs(10));
    let wall_s = started.elapsed().as_secs_f64();

    let mut summary = vec![
        check_service("world-sim", &counts(&world["refusals"]), &sent),
        check_service("agent", &counts(&agent["bad_inputs"]["reasons"]), &sent),
        check_service("compute-node", &counts(&node["refusals"]), &sent),
    ];
    // Solve queries: every one answered `Rejected`, counted by the pool under its reason.
    let pool = counts(&node["pool"]["refusals"]);
    let queries: u64 = sent.queries.values().sum();
    for (why, n) in &sent.queries {
        let got = if *why == "random" {
            DECODE_REASONS
                .iter()
                .filter_map(|r| pool.get(*r))
                .sum::<u64>()
        } else {
            pool.get(*why).copied().unwrap_or(0)
        };
        assert!(
            got >= *n,
            "pool: {n} {why} queries, {got} counted: {pool:?}"
        );
    }
    assert_eq!(
        sent.rejected_replies, queries,
        "every forged query is answered Rejected"
    );
    summary.push(format!("pool: {queries} queries, {pool:?}"));
    // No queue overflowed at this rate (the bound is for floods the loop cannot drain).
    assert_eq!(world["queue_dropped"], 0, "{world}");

    // Tracking as in a clean chase: no forgery got through.
    let rms = world["scores"][ROBOT]["position_error_rms_m"]
        .as_f64()
        .expect("a score");
    assert!(
        rms < TRACKING_BOUND_M,
        "position RMS {rms} m under the flood, clean ≈ 0.014 m"
    );
    assert_eq!(world["watchdog_stops"][ROBOT], 0, "{world}");

    // The log: a few lines per reason, not one per forgery.
    let runs_s = wall_s;
    for (name, reasons) in [
        ("world-sim", counts(&world["refusals"]).len()),
        ("agent", counts(&agent["bad_inputs"]["reasons"]).len()),
        (
            "compute-node",
            counts(&node["refusals"]).len() + counts(&node["pool"]["refusals"]).len(),
        ),
    ] {
        let (refused, warns, log) = log_lines(&dir, name);
        // Per reason: the first, one per interval, one at shutdown.
        let bound = reasons * ((runs_s / LOG_INTERVAL_S).ceil() as usize + 2);
        assert!(
            refused <= bound,
            "{name}: {refused} refusal lines > {bound}:\n{log}"
        );
        assert!(warns <= bound + 20, "{name}: {warns} warn lines:\n{log}");
        summary.push(format!(
            "{name} log: {refused} refusal lines, {warns} warn lines"
        ));
    }
    eprintln!(
        "hostile: {} samples in {:.1} s, RMS {rms:.4} m, wall {wall_s:.1} s\n  {}",
        sent.samples,
        FLOOD.as_secs_f64(),
        summary.join("\n  ")
    );
}
