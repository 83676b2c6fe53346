//! The chase across processes: `atoc router` plus the three service binaries as separate
//! processes on loopback, every service a zenoh client of the router. The test itself joins
//! as a client too and scores the chase from the truth it receives.
//!
//! Needs the service binaries next to `atoc` (built by `cargo test --workspace`).

use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use atoc::chase_metrics::ChaseMetrics;
use atoc_bus::{Bus, ZenohArgs, ZenohMode};
use atoc_protocol::{Keys, Message, WireFormat};

const WORLD: &str = "e2e";

fn bin(name: &str) -> PathBuf {
    let atoc = PathBuf::from(env!("CARGO_BIN_EXE_atoc"));
    let p = atoc.with_file_name(name);
    assert!(
        p.exists(),
        "{} not built: run the workspace tests (`cargo test --workspace`)",
        p.display()
    );
    p
}

/// Kills its children when the test ends, however it ends.
struct Procs(Vec<(String, Child)>);

impl Drop for Procs {
    fn drop(&mut self) {
        for (_, c) in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn spawn(procs: &mut Procs, name: &str, args: &[&str], stdout: Stdio) {
    let child = Command::new(bin(name))
        .args(args)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {name}: {e}"));
    procs.0.push((name.to_string(), child));
}

#[test]
fn chase_across_processes_through_a_router() {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let client = ["--mode", "client", "--connect", &endpoint, "--world", WORLD];
    let mut procs = Procs(Vec::new());
    spawn(
        &mut procs,
        "atoc",
        &[
            "router",
            "--listen",
            &endpoint,
            "--world",
            WORLD,
            "--run-for-s",
            "120",
        ],
        Stdio::null(),
    );
    spawn(&mut procs, "compute-node", &client, Stdio::null());
    let mut agent_args = client.to_vec();
    agent_args.extend(["--robot", "ugv0", "--placement", "remote_with_fallback"]);
    spawn(&mut procs, "agent", &agent_args, Stdio::null());

    let rt = tokio::runtime::Runtime::new().unwrap();
    let (metrics, remote_solves) = rt.block_on(async {
        let zargs = ZenohArgs {
            mode: Some(ZenohMode::Client),
            connect: vec![endpoint.clone()],
            ..ZenohArgs::default()
        };
        let session = tokio::time::timeout(
            Duration::from_secs(30),
            atoc_bus::open(zargs.to_zenoh_config().unwrap()),
        )
        .await
        .expect("open timed out")
        .expect("open");
        let bus = Bus::new(session, Keys::new(WORLD).unwrap(), WireFormat::Postcard);
        let keys = bus.keys().clone();
        let mut inbox = bus
            .subscribe_all(&[
                &keys.truth_uav(),
                &keys.truth_ugv_all(),
                &keys.decision_all(),
            ])
            .await
            .unwrap();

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

        let mut metrics = ChaseMetrics::new(5.0, 0.1);
        let mut last_uav = None;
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
            match r.msg {
                Message::TruthUav(u) => {
                    last_uav = Some((u.stamp_ns, u.position_m, u.velocity_mps));
                }
                Message::TruthUgv(g) => {
                    if let Some((t, p, v)) = last_uav
                        && t == g.stamp_ns
                    {
                        metrics.add(
                            t as f64 * 1e-9,
                            [p[0], p[1]],
                            [v[0], v[1]],
                            [g.state[0], g.state[1], g.state[2]],
                        );
                    }
                }
                Message::Decision(d) => remote_solves = d.counters.remote_fresh,
                _ => {}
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
        (metrics.score(), remote_solves)
    });
    assert!(metrics.samples > 500, "truth reached the test: {metrics:?}");
    assert!(
        metrics.position_error_rms_m < 0.10,
        "the robot stays under the quadrotor: {metrics:?}"
    );
    assert!(
        remote_solves > 0,
        "solves went over the network to the compute node"
    );
}
