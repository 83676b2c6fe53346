//! The chase across processes: `atoc router` plus the three service binaries as separate
//! processes on loopback, every service a zenoh client of the router. The test itself joins
//! as a client too and scores the chase from the truth it receives.
//!
//! Needs the service binaries next to `atoc` (built by `cargo test --workspace`).

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use atoc_bus::Bus;
use atoc_protocol::{Keys, Message, WireFormat};

use crate::common::procs::{Procs, bin, free_port};

const WORLD: &str = "e2e";

#[test]
fn chase_across_processes_through_a_router() {
    let _one_at_a_time = crate::common::procs::serial();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let client = ["--mode", "client", "--connect", &endpoint, "--world", WORLD];
    let mut procs = Procs::default();
    procs.spawn_router(&endpoint, WORLD);
    procs.spawn("compute-node", &client, Stdio::null());
    let mut agent_args = client.to_vec();
    agent_args.extend(["--robot", "ugv0", "--placement", "remote_with_fallback"]);
    procs.spawn("agent", &agent_args, Stdio::null());

    let rt = tokio::runtime::Runtime::new().unwrap();
    let (metrics, remote_solves) = rt.block_on(async {
        let session = crate::common::client(&endpoint).await;
        let bus = Bus::new(session, Keys::new(WORLD).unwrap(), WireFormat::Postcard);
        let keys = bus.keys().clone();
        let mut inbox = bus.subscribe_all(&[&keys.decision_all()]).await.unwrap();

        // The agent refreshes its list of live nodes every second: let it see the node
        // before the chase starts, or it would (rightly) solve onboard.
        let seen = async {
            loop {
                let nodes = bus
                    .live(atoc_protocol::Role::ComputeNode, Duration::from_millis(500))
                    .await
                    .unwrap();
                let agents = bus
                    .live(atoc_protocol::Role::Agent, Duration::from_millis(500))
                    .await
                    .unwrap();
                if !nodes.is_empty() && !agents.is_empty() {
                    break;
                }
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        };
        tokio::time::timeout(Duration::from_secs(30), seen)
            .await
            .expect("services came up");
        tokio::time::sleep(Duration::from_millis(1500)).await;

        // The world starts last: it waits for the agent's and the node's liveliness.
        let mut world = Command::new(bin("world-sim"))
            .args(client)
            .args([
                "--scenario",
                "hover_line",
                "--duration-s",
                "12",
                "--seed",
                "3",
            ])
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("starting world-sim");

        let mut remote_solves = 0u64;
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            assert!(
                Instant::now() < deadline,
                "the chase did not finish in time"
            );
            if let Some(status) = world.try_wait().unwrap() {
                assert!(status.success(), "world-sim failed: {status}");
                break;
            }
            let Some(r) = inbox.recv_timeout(Duration::from_millis(200)).await else {
                continue;
            };
            if let Message::Decision(d) = r.msg {
                remote_solves = d.counters.remote_fresh;
            }
        }
        let mut out = String::new();
        use std::io::Read;
        world
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        let report: serde_json::Value = serde_json::from_str(&out).expect("world-sim report JSON");
        assert_eq!(report["steps"], 301, "12 s at Ts = 0.04 s is 301 ticks");
        assert_eq!(report["interrupted"], false);
        assert_eq!(report["rejected_commands"], 0);
        assert_eq!(
            report["commands_applied"], 300,
            "one command per period reached the world"
        );
        let score: atoc_world_sim::ChaseScore =
            serde_json::from_value(report["scores"]["ugv0"].clone()).expect("ugv0 scored");
        (score, remote_solves)
    });
    // 7 s after the transient at 100 Hz truth plus the ticks off the truth grid.
    assert!(
        metrics.samples >= 700,
        "world-sim scored the chase: {metrics:?}"
    );
    assert!(
        metrics.position_error_rms_m < 0.10,
        "the robot stays under the quadrotor: {metrics:?}"
    );
    assert!(
        remote_solves > 0,
        "solves went over the network to the compute node"
    );
}

#[test]
fn a_bad_scenario_fails_at_once_without_waiting_for_a_router() {
    // No router listens on this port: a zenoh client would wait for one for ever.
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut child = Command::new(bin("world-sim"))
        .args(["--mode", "client", "--connect", &endpoint])
        .args(["--scenario", "no-such-scenario"])
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting world-sim");
    let status = crate::common::procs::wait_or_kill(&mut child, Duration::from_secs(20))
        .expect("world-sim reports the bad scenario instead of waiting for the router");
    assert!(!status.success());
    let mut err = String::new();
    use std::io::Read;
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(err.contains("no-such-scenario"), "{err}");
}
