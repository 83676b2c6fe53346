//! Mutual TLS and the router's access control, tried as an attacker would, during a live
//! (lockstep) chase: the certificates of `atoc certs`, every service with its own, the router with the
//! generated `acl.json5`.
//!
//! - Without a certificate (plain TCP, TLS with no client certificate, a certificate of
//!   another CA) a client cannot open a session.
//! - An observer's certificate can read, and cannot put a wheel command, put truth, or serve
//!   `nmpc/solve/*` (its queryable never gets a query).
//! - The agent certificate of robot `ugv1` cannot command `ugv0`, but may command `ugv1`.
//!
//! The forgeries carry a marker; a legitimate observer sees every genuine command and truth
//! sample and none of the forged ones, and world-sim's figures are those of a clean chase.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use atoc_bus::{ZenohArgs, ZenohMode};
use atoc_protocol::{
    Id, Keys, Message, TruthUav, WheelCmd, WireFormat, decode_with_encoding, encode, encoding_for,
};
use zenoh::Wait;

use crate::common::chase::{ChaseOpts, LiveChase};
use crate::common::{atoc, scratch};

/// What a forged wheel command carries in `delay_ns`, and forged truth in its body rates.
const FORGED_DELAY_NS: u64 = 777_777;
const FORGED_RATE: f64 = 123.0;

fn issue_certs(dir: &Path, robots: &str) {
    let out = atoc(&[
        "certs",
        "--out",
        dir.to_str().unwrap(),
        "--world",
        "sec",
        "--robots",
        robots,
    ]);
    assert!(out.status.success(), "atoc certs: {out:?}");
}

fn zargs(endpoint: &str, certs: Option<(&Path, &str)>, set: &[&str]) -> ZenohArgs {
    let [tls_ca, tls_cert, tls_key] = match certs {
        Some((d, stem)) => atoc::certs::files(d, stem).map(Some),
        None => [None, None, None],
    };
    ZenohArgs {
        mode: Some(ZenohMode::Client),
        connect: vec![endpoint.to_string()],
        tls_ca,
        tls_cert,
        tls_key,
        // Give up on a refused link after 2 s instead of retrying for ever.
        set: set
            .iter()
            .map(|s| s.to_string())
            .chain(["connect/timeout_ms=2000".to_string()])
            .collect(),
        ..ZenohArgs::default()
    }
}

async fn open(z: ZenohArgs) -> Result<zenoh::Session, String> {
    let cfg = z.to_zenoh_config().map_err(|e| e.to_string())?;
    match tokio::time::timeout(Duration::from_secs(15), zenoh::open(cfg)).await {
        Ok(r) => r.map_err(|e| e.to_string()),
        Err(_) => Err("open timed out".into()),
    }
}

/// Re-publishes everything it gets on `from` through `attacker`, changed by `forge`.
async fn replay<F>(attacker: &zenoh::Session, from: String, forge: F, sent: Arc<AtomicU64>)
where
    F: Fn(Message) -> Option<(String, Message)> + Send + Sync + 'static,
{
    let a = attacker.clone();
    attacker
        .declare_subscriber(from)
        .callback(move |s| {
            let enc = s.encoding().to_string();
            let Ok(m) = decode_with_encoding(&s.payload().to_bytes(), &enc) else {
                return;
            };
            if let Some((key, forged)) = forge(m) {
                let bytes = encode(&forged, WireFormat::Postcard);
                let enc = encoding_for(&forged, WireFormat::Postcard);
                if a.put(key, bytes).encoding(enc).wait().is_ok() {
                    sent.fetch_add(1, Ordering::Relaxed);
                }
            }
        })
        .background()
        .await
        .expect("attacker subscribes");
}

/// A command for ugv0, spinning it, stamped `stamp_ns` with a later `seq` than the agent's:
/// world-sim applies such a command when it reaches it.
fn spin_ugv0(seq: u64, stamp_ns: u64) -> (String, Message) {
    let ugv0 = Id::new("ugv0").unwrap();
    let forged = WheelCmd {
        robot: ugv0.clone(),
        seq,
        stamp_ns,
        omega_dr_radps: -10.0,
        omega_dl_radps: 10.0,
        delay_ns: FORGED_DELAY_NS,
    };
    (
        Keys::new("sec").unwrap().wheel_cmd(&ugv0),
        Message::from(forged),
    )
}

/// The issue's attack: each of ugv0's commands again, with a larger `seq`.
fn forged_cmd(m: Message) -> Option<(String, Message)> {
    // The attacker's own session delivers its forgeries to its subscriber too: not again.
    let Message::WheelCmd(c) = m else {
        return None;
    };
    (c.delay_ns != FORGED_DELAY_NS).then(|| spin_ugv0(c.seq + 1000, c.stamp_ns))
}

/// From a clock tick (what an agent may read), a command for ugv0 stamped with it.
fn cmd_from_tick(m: Message) -> Option<(String, Message)> {
    let Message::ClockTick(t) = m else {
        return None;
    };
    Some(spin_ugv0(1_000_000 + t.step, t.stamp_ns))
}

fn forged_truth(m: Message) -> Option<(String, Message)> {
    let Message::TruthUav(t) = m else {
        return None;
    };
    if t.body_rate_radps[0] == FORGED_RATE {
        return None;
    }
    let mut p = t.position_m;
    p[0] += 5.0;
    let forged = TruthUav {
        position_m: p,
        body_rate_radps: [FORGED_RATE; 3],
        ..t
    };
    Some((Keys::new("sec").unwrap().truth_uav(), Message::from(forged)))
}

#[derive(Default)]
struct Seen {
    ticks: AtomicU64,
    genuine_cmds: AtomicU64,
    forged_cmds: AtomicU64,
    genuine_truth: AtomicU64,
    forged_truth: AtomicU64,
}

#[test]
fn only_certified_services_join_and_each_does_only_what_its_role_may() {
    let _one_at_a_time = crate::common::procs::serial();
    let certs = scratch("security");
    issue_certs(&certs, "ugv0,ugv1");
    let other_ca = certs.join("other");
    issue_certs(&other_ca, "ugv0");
    let opts = ChaseOpts {
        // Lockstep: the figures do not depend on how loaded the machine is (a realtime run
        // starved by the tests beside it once left the robot behind).
        clock: "lockstep",
        duration_s: 30.0,
        certs: Some(certs.clone()),
        ..ChaseOpts::default()
    };
    let mut chase = LiveChase::services("sec", &opts);
    let ep = chase.endpoint.clone();
    let plain = ep.replacen("tls/", "tcp/", 1);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let keys = Keys::new("sec").unwrap();

    // No certificate, no session: plain TCP to the TLS port, TLS without a client
    // certificate, and a certificate from another CA.
    let ca = certs.join("ca.pem").display().to_string();
    let no_client_cert = [
        r#"transport/link/protocols=["tls"]"#.to_string(),
        format!("transport/link/tls/root_ca_certificate=\"{ca}\""),
        "transport/link/tls/enable_mtls=true".to_string(),
    ];
    let no_client_cert: Vec<&str> = no_client_cert.iter().map(String::as_str).collect();
    for (what, z) in [
        ("plain tcp", zargs(&plain, None, &[])),
        ("no client certificate", zargs(&ep, None, &no_client_cert)),
        (
            "another CA",
            zargs(&ep, Some((&other_ca, "observer.observer")), &[]),
        ),
    ] {
        let r = rt.block_on(open(z));
        assert!(r.is_err(), "{what}: a session opened");
    }

    let rt_open = |stem: &str| {
        rt.block_on(open(zargs(&ep, Some((&certs, stem)), &[])))
            .unwrap_or_else(|e| panic!("{stem}: {e}"))
    };
    let watcher = rt_open("observer.observer");
    let intruder = rt_open("observer.observer");
    let other_agent = rt_open("agent.ugv1");

    let seen = Arc::new(Seen::default());
    let forged_sent = Arc::new(AtomicU64::new(0));
    let rogue_queries = Arc::new(AtomicU64::new(0));
    let (node0_replies, rogue_replies) = rt.block_on(async {
        let s = seen.clone();
        watcher
            .declare_subscriber(keys.all())
            .callback(move |sample| {
                let enc = sample.encoding().to_string();
                let Ok(m) = decode_with_encoding(&sample.payload().to_bytes(), &enc) else {
                    return;
                };
                let counter = match &m {
                    Message::WheelCmd(c) if c.delay_ns == FORGED_DELAY_NS => &s.forged_cmds,
                    Message::WheelCmd(_) => &s.genuine_cmds,
                    Message::TruthUav(t) if t.body_rate_radps[0] == FORGED_RATE => &s.forged_truth,
                    Message::TruthUav(_) => &s.genuine_truth,
                    Message::ClockTick(_) => &s.ticks,
                    _ => return,
                };
                counter.fetch_add(1, Ordering::Relaxed);
            })
            .background()
            .await
            .unwrap();
        // The observer re-publishes ugv0's commands and the quadrotor's truth, forged, and
        // serves the node's solve key and one of its own.
        let ugv0_cmd = keys.wheel_cmd(&Id::new("ugv0").unwrap());
        replay(&intruder, ugv0_cmd, forged_cmd, forged_sent.clone()).await;
        replay(
            &intruder,
            keys.truth_uav(),
            forged_truth,
            forged_sent.clone(),
        )
        .await;
        for node in ["node0", "rogue"] {
            let q = rogue_queries.clone();
            intruder
                .declare_queryable(keys.nmpc_solve(&Id::new(node).unwrap()))
                .callback(move |_| {
                    q.fetch_add(1, Ordering::Relaxed);
                })
                .background()
                .await
                .expect("declaring is local; the router drops it");
        }
        // The agent of ugv1 commands ugv0 at every tick.
        replay(
            &other_agent,
            keys.clock(),
            cmd_from_tick,
            forged_sent.clone(),
        )
        .await;
        tokio::time::sleep(Duration::from_millis(500)).await;
        // What ugv1's agent may do: query the node (which refuses an empty request), and
        // command its own robot (world-sim, which simulates only ugv0, refuses it).
        let replies = |node: &'static str| {
            let other_agent = other_agent.clone();
            let key = keys.nmpc_solve(&Id::new(node).unwrap());
            async move {
                let r = other_agent
                    .get(key)
                    .timeout(Duration::from_secs(2))
                    .await
                    .unwrap();
                let mut n = 0;
                while let Ok(Ok(_)) =
                    tokio::time::timeout(Duration::from_secs(3), r.recv_async()).await
                {
                    n += 1;
                }
                n
            }
        };
        let node0 = replies("node0").await;
        let rogue = replies("rogue").await;
        (node0, rogue)
    });
    assert!(node0_replies >= 1, "the node did not answer ugv1's agent");
    assert_eq!(rogue_replies, 0, "the observer's queryable answered");

    chase.start_world(&opts);
    // ugv1's agent commands its own robot while the chase runs (once world-sim ticks).
    let ugv1 = Id::new("ugv1").unwrap();
    let own_sent = rt.block_on(async {
        let waited = tokio::time::timeout(Duration::from_secs(30), async {
            while seen.ticks.load(Ordering::Relaxed) == 0 {
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        })
        .await;
        assert!(waited.is_ok(), "no clock tick in 30 s");
        let mut sent = 0u64;
        for seq in 1..=20u64 {
            let cmd = WheelCmd {
                robot: ugv1.clone(),
                seq,
                stamp_ns: 0,
                omega_dr_radps: 1.0,
                omega_dl_radps: 1.0,
                delay_ns: 0,
            };
            let m = Message::from(cmd);
            let put = other_agent
                .put(keys.wheel_cmd(&ugv1), encode(&m, WireFormat::Postcard))
                .encoding(encoding_for(&m, WireFormat::Postcard));
            if put.await.is_ok() {
                sent += 1;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        sent
    });
    let report = chase.report(Duration::from_secs(60));
    std::thread::sleep(Duration::from_millis(300));

    let forged = forged_sent.load(Ordering::Relaxed);
    let n = |c: &AtomicU64| c.load(Ordering::Relaxed);
    eprintln!(
        "forgeries sent {forged}, own commands sent {own_sent}; watcher saw {} genuine / {} forged commands, {} genuine / {} forged truths; rogue queries {}",
        n(&seen.genuine_cmds),
        n(&seen.forged_cmds),
        n(&seen.genuine_truth),
        n(&seen.forged_truth),
        n(&rogue_queries)
    );
    // The attacks ran: every genuine command and truth sample was forged, and ugv1's agent
    // forged one command per tick.
    assert!(n(&seen.genuine_cmds) > 100, "too few commands seen");
    let steps = report["steps"].as_u64().unwrap();
    assert!(
        forged >= n(&seen.genuine_cmds) + steps / 2,
        "forged {forged}"
    );
    assert_eq!(n(&seen.forged_cmds), 0, "a forged command got through");
    assert_eq!(n(&seen.forged_truth), 0, "forged truth got through");
    assert_eq!(n(&rogue_queries), 0, "the observer's queryable got a query");
    // world-sim: every truth sample it published reached the watcher; ugv1's own commands
    // arrived (refused: no such robot here), and ugv0's applied commands are the agent's.
    let truth = report["truth_samples"].as_u64().unwrap();
    assert!(n(&seen.genuine_truth) >= truth * 9 / 10, "truth {truth}");
    assert_eq!(
        report["rejected_commands"].as_u64(),
        Some(own_sent),
        "{report}"
    );
    let applied = report["commands_applied"].as_u64().unwrap();
    assert!(applied <= steps, "{report}");
    assert!(n(&seen.genuine_cmds) >= applied, "{report}");
    let score = &report["scores"]["ugv0"];
    let rms = score["position_error_rms_m"].as_f64().unwrap();
    assert!(rms < 0.05, "tracking under attack: {score}");
    // Lockstep misses nothing, over TLS and under attack.
    assert_eq!(report["missed_deadlines_total"], 0, "{report}");
    let _ = std::fs::remove_dir_all(&certs);
}
