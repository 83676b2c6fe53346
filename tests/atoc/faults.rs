//! Fault tests: the chase across processes on the realtime clock (router, world-sim,
//! compute nodes and the agent as separate processes on loopback, every service a zenoh
//! client of the router) under injected faults, each scored against a run of the same
//! scenario and seed without the fault:
//!
//! - (a) one of two compute nodes killed mid-run;
//! - (b) the only compute node killed: the robot must come to rest;
//! - (c) the router killed and started again on the same port;
//! - (d) the compute node's link through a user-space proxy with 50 ± 20 ms one-way delay
//!   (this kernel has no netem: [`crate::common::fault_proxy`]).
//!
//! The test joins as a zenoh client too: it reads the truth (scoring the chase and the
//! robot's wheel speeds), the agent's decisions, the camera estimates and the wheel commands.
//! Each service logs to a file of its own (kept when a test fails, with their warnings
//! printed). Also the proxy's own tests (an echo server behind it).
//!
//! Needs the service binaries next to `atoc` (built by `cargo test --workspace`).

use std::collections::BTreeMap;
use std::fs::File;
use std::net::{SocketAddr, TcpStream as StdTcpStream};
use std::path::PathBuf;
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use atoc_bus::{Bus, ZenohArgs, ZenohMode};
use atoc_protocol::{Decision, DecisionOutcome, Keys, Message, Placement, Role, WireFormat};
use atoc_world_sim::ChaseMetrics;

use crate::common::fault_proxy::FaultProxy;
use crate::common::procs::{Procs, bin, free_port, serial};

const SCENARIO: &str = "thesis";
/// Simulated (= wall, realtime) seconds of each chase.
const DURATION_S: u64 = 20;
const SEED: &str = "3";
/// Ts = 0.04 s: 20 s is 500 periods, 501 ticks.
const PERIOD_S: f64 = 0.04;
const TICKS: u64 = 501;
/// When the fault strikes, seconds after the first truth sample (the thesis scenario's robot
/// is accelerating along its first line then).
const FAULT_AT_S: f64 = 8.0;
/// Scoring starts after the start-up transient (as world-sim's `[score]` default).
const TRANSIENT_S: f64 = 5.0;
/// Service logs (to their files).
const SERVICE_LOG: &str = "info,zenoh=warn";
const ROBOT: &str = "ugv0";

// ---------------------------------------------------------------------------------------
// Targets.

/// (a) one of two nodes lost: position RMS within this factor of the no-fault run.
const NODE_LOSS_RMS_FACTOR: f64 = 1.2;
/// (a) the other camera keeps publishing: no gap longer than this after the kill \[s\].
const CAMERA_GAP_MAX_S: f64 = 0.5;
/// (b) wheel speeds below this count as at rest \[rad/s\].
// At rest: wheel surface speed under 1 cm/s (ω·r with r = 0.034 m). With a zero set-point
// the wheel PI loops (A.1.4) leave a slow tail from their integrators: under 0.1 rad/s
// (3 mm/s) within 3 s, but not always under 0.05 rad/s.
const REST_RADPS: f64 = 0.3;
/// (b) at rest within this time of the kill \[s\], and from then on.
const REST_WITHIN_S: f64 = 3.0;
/// (b) world-sim keeps its period: no gap in the truth longer than this \[s\].
const TRUTH_GAP_MAX_S: f64 = 0.25;
/// (c) the router is down this long.
const ROUTER_DOWN: Duration = Duration::from_secs(1);
/// (c) the chase resumes within this time of the router being back \[s\].
const RESUME_WITHIN_S: f64 = 2.0;
/// (d) added one-way delay on the node's link.
const LINK_DELAY: Duration = Duration::from_millis(50);
const LINK_JITTER: Duration = Duration::from_millis(20);
/// (d) position RMS within this factor of the no-fault run.
const DELAY_RMS_FACTOR: f64 = 1.5;

// ---------------------------------------------------------------------------------------
// The harness.

#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    None,
    /// SIGKILL, at [`FAULT_AT_S`], the compute node the agent is solving on (else node0).
    KillNode,
    /// SIGKILL the router at [`FAULT_AT_S`], start it again on the same port `down` later.
    RestartRouter {
        down: Duration,
    },
    /// Every node's link through the fault proxy with this added one-way delay, all along.
    NodeLinkDelay {
        mean: Duration,
        jitter: Duration,
    },
}

#[derive(Debug, Clone, Copy)]
struct Setup {
    name: &'static str,
    nodes: usize,
    fault: Fault,
}

/// A temporary directory for one run's configs and logs: removed when the run passes, kept
/// (and named) when the test panics.
#[derive(Debug)]
struct RunDir(PathBuf);

impl RunDir {
    fn new(world: &str) -> Self {
        let p = std::env::temp_dir().join(format!("atoc-{world}"));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).expect("creating the run directory");
        Self(p)
    }
    fn file(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
    fn read(&self, name: &str) -> String {
        std::fs::read_to_string(self.file(name)).unwrap_or_default()
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("  (service logs kept in {})", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// Starts workspace binary `name` as child `label`, stdout and stderr to `<label>.out` and
/// `<label>.log` in `dir`.
fn spawn(procs: &mut Procs, dir: &RunDir, label: &str, name: &str, args: &[&str]) {
    let out = File::create(dir.file(&format!("{label}.out"))).unwrap();
    let log = File::options()
        .create(true)
        .append(true)
        .open(dir.file(&format!("{label}.log")))
        .unwrap();
    let child = Command::new(bin(name))
        .args(args)
        .env("RUST_LOG", SERVICE_LOG)
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(log)
        .spawn()
        .unwrap_or_else(|e| panic!("starting {name}: {e}"));
    procs.0.push((label.to_string(), child));
}

/// The exit status of child `label` if it has ended (it stays in `procs`).
fn exited(procs: &mut Procs, label: &str) -> Option<ExitStatus> {
    let (_, c) = procs.0.iter_mut().find(|(n, _)| n == label)?;
    c.try_wait().ok().flatten()
}

/// SIGTERM to child `label` (it writes its report), SIGKILL after `within`; reaped.
fn terminate(procs: &mut Procs, label: &str, within: Duration) -> Option<ExitStatus> {
    let i = procs.0.iter().position(|(n, _)| n == label)?;
    let (_, mut c) = procs.0.remove(i);
    if c.try_wait().ok().flatten().is_none() {
        let _ = Command::new("kill")
            .args(["-TERM", &c.id().to_string()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
    }
    let deadline = Instant::now() + within;
    loop {
        if let Ok(Some(s)) = c.try_wait() {
            return Some(s);
        }
        if Instant::now() > deadline {
            let _ = c.kill();
            let _ = c.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// One message seen by the test, with its arrival (wall seconds after the first truth).
#[derive(Debug, Default)]
struct Seen {
    /// `(arrival, sim time, [x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l])`.
    truth: Vec<(f64, f64, [f64; 9])>,
    decisions: Vec<(f64, Decision)>,
    /// `(arrival, cam)`.
    cameras: Vec<(f64, String)>,
    /// `(arrival, stamp s, ω_dr, ω_dl)`.
    cmds: Vec<(f64, f64, f64, f64)>,
}

/// What one run did.
#[derive(Debug)]
struct Run {
    /// world-sim's report.
    report: serde_json::Value,
    /// The agent's report (stdout at SIGTERM), if it wrote one.
    agent: Option<serde_json::Value>,
    /// The chase scored by the test from the truth it received.
    truth_score: atoc_world_sim::ChaseScore,
    seen: Seen,
    /// Wall / simulated time of the fault (s after the first truth sample).
    fault_at: Option<(f64, f64)>,
    /// The node killed.
    killed: Option<String>,
    /// (c) wall time the restarted router accepted connections.
    router_back: Option<f64>,
    /// (c) roles found live a while after the restart.
    live_after: BTreeMap<&'static str, usize>,
    /// (d) the proxy's counters.
    proxy: Option<String>,
    wall_s: f64,
    /// The services' last warnings, for a failure's message.
    warnings: String,
    /// The configs and logs, kept if the test fails.
    _dir: Option<RunDir>,
}

impl Run {
    /// Position error RMS: world-sim's own score (every truth sample) when its report has
    /// one, else the test's.
    fn position_rms(&self) -> (f64, &'static str) {
        match self.report["scores"][ROBOT]["position_error_rms_m"].as_f64() {
            Some(v) => (v, "world-sim"),
            None => (self.truth_score.position_error_rms_m, "test"),
        }
    }
    fn missed(&self) -> u64 {
        self.report["missed_deadlines_total"]
            .as_u64()
            .unwrap_or(u64::MAX)
    }
}

fn decision_counts<'a>(ds: impl Iterator<Item = &'a Decision>) -> BTreeMap<String, usize> {
    let mut m = BTreeMap::new();
    for d in ds {
        let place = match &d.placement {
            Placement::Onboard => "onboard".to_string(),
            Placement::Remote { node } => format!("remote:{node}"),
        };
        *m.entry(format!("{place}/{:?}", d.outcome)).or_insert(0) += 1;
    }
    m
}

/// Largest gap between consecutive arrival times (and the edges `from`, `to`).
fn largest_gap(times: impl Iterator<Item = f64>, from: f64, to: f64) -> f64 {
    let mut last = from;
    let mut gap: f64 = 0.0;
    for t in times.filter(|t| *t >= from && *t <= to) {
        gap = gap.max(t - last);
        last = t;
    }
    gap.max(to - last)
}

/// The warnings and errors of every service log: the last few of the services' own, and
/// how many zenoh logged (with its last one).
fn log_tails(dir: &RunDir, labels: &[&str]) -> String {
    let mut out = String::new();
    for l in labels {
        let text = dir.read(&format!("{l}.log"));
        let (zenoh, own): (Vec<&str>, Vec<&str>) = text
            .lines()
            .filter(|s| s.contains("WARN") || s.contains("ERROR") || s.contains("panicked"))
            .partition(|s| s.contains(" zenoh"));
        out += &format!(
            "  --- {l}: {} warnings/errors of its own, {} of zenoh\n",
            own.len(),
            zenoh.len()
        );
        let last = zenoh.last().map(|z| ("zenoh, last: ", *z));
        let own_last = own[own.len().saturating_sub(6)..].iter().map(|s| ("", *s));
        for (tag, s) in own_last.chain(last) {
            let s: String = s.chars().take(240).collect();
            out += &format!("    {tag}{s}\n");
        }
    }
    out
}

/// Runs one chase with `setup`'s fault; panics (with the services' warnings) when the run
/// itself does not complete.
fn run_chase(setup: Setup) -> Run {
    let world = format!("faults-{}-{}", setup.name, std::process::id());
    let dir = RunDir::new(&world);
    let mut procs = Procs::default();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let run = rt.block_on(chase(setup, &world, &dir, &mut procs));
    let labels: Vec<String> = procs.0.iter().map(|(n, _)| n.clone()).collect();
    for l in &labels {
        terminate(&mut procs, l, Duration::from_secs(3));
    }
    drop(procs);
    drop(rt);
    let mut services = vec!["router", "world-sim", "agent"];
    let nodes: Vec<String> = (0..setup.nodes).map(|i| format!("node{i}")).collect();
    services.extend(nodes.iter().map(String::as_str));
    let warnings = log_tails(&dir, &services);
    let mut run = match run {
        Ok(r) => r,
        Err(why) => panic!(
            "{}: the run did not complete: {why}\n{warnings}",
            setup.name
        ),
    };
    run.agent = serde_json::from_str(&dir.read("agent.out")).ok();
    run.warnings = warnings;
    run._dir = Some(dir);
    run
}

async fn open_client(endpoint: &str, world: &str) -> Result<Bus, String> {
    let zargs = ZenohArgs {
        mode: Some(ZenohMode::Client),
        connect: vec![endpoint.to_string()],
        // Reconnect fast after a router restart, so the test sees the services' recovery
        // rather than its own.
        set: vec![
            "connect/retry={period_init_ms:50,period_max_ms:100,period_increase_factor:1}".into(),
        ],
        ..ZenohArgs::default()
    };
    let session = tokio::time::timeout(
        Duration::from_secs(30),
        atoc_bus::open(zargs.to_zenoh_config().map_err(|e| e.to_string())?),
    )
    .await
    .map_err(|_| "opening the test's session timed out".to_string())?
    .map_err(|e| e.to_string())?;
    Ok(Bus::new(
        session,
        Keys::new(world).map_err(|e| e.to_string())?,
        WireFormat::Postcard,
    ))
}

/// Ids live in `role`, bounded.
async fn live(bus: &Bus, role: Role) -> Vec<String> {
    match tokio::time::timeout(
        Duration::from_secs(2),
        bus.live(role, Duration::from_millis(300)),
    )
    .await
    {
        Ok(Ok(ids)) => ids.into_iter().map(|i| i.to_string()).collect(),
        _ => Vec::new(),
    }
}

async fn chase(setup: Setup, world: &str, dir: &RunDir, procs: &mut Procs) -> Result<Run, String> {
    let port = free_port();
    let router_addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let endpoint = format!("tcp/{router_addr}");
    let router_args = [
        "router",
        "--listen",
        &endpoint,
        "--world",
        world,
        "--run-for-s",
        "150",
    ];
    spawn(procs, dir, "router", "atoc", &router_args);

    let proxy = match setup.fault {
        Fault::NodeLinkDelay { mean, jitter } => {
            let p = FaultProxy::start(router_addr, 7)
                .await
                .map_err(|e| format!("starting the proxy: {e}"))?;
            p.handle().set_delay(mean, jitter);
            Some(p)
        }
        _ => None,
    };
    let node_endpoint = proxy
        .as_ref()
        .map(FaultProxy::endpoint)
        .unwrap_or_else(|| endpoint.clone());

    let client = ["--mode", "client", "--connect", &endpoint, "--world", world];
    let node_ids: Vec<String> = (0..setup.nodes).map(|i| format!("node{i}")).collect();
    // Every service takes the built-in system file (one problem); flags name the parts.
    for (i, id) in node_ids.iter().enumerate() {
        let cam = format!("cam{i}");
        let args = [
            "--mode",
            "client",
            "--connect",
            &node_endpoint,
            "--world",
            world,
            "--camera-id",
            &cam,
            "--node",
            id,
        ];
        spawn(procs, dir, id, "compute-node", &args);
    }
    let mut agent_args = client.to_vec();
    agent_args.extend([
        "--clock",
        "realtime",
        "--robot",
        ROBOT,
        "--placement",
        "remote_with_fallback",
    ]);
    spawn(procs, dir, "agent", "agent", &agent_args);

    let bus = open_client(&endpoint, world).await?;
    let keys = bus.keys().clone();
    let mut inbox = tokio::time::timeout(
        Duration::from_secs(10),
        bus.subscribe_all(&[
            &keys.truth_uav(),
            &keys.truth_ugv_all(),
            &keys.decision_all(),
            &keys.camera_ugv_all(),
            &keys.wheel_cmd_all(),
        ]),
    )
    .await
    .map_err(|_| "subscribing timed out".to_string())?
    .map_err(|e| e.to_string())?;

    // Every node and the agent up; then one node refresh of the agent's (1 s) so it knows
    // the nodes before tick 0.
    let up = Instant::now();
    loop {
        let nodes = live(&bus, Role::ComputeNode).await;
        let agents = live(&bus, Role::Agent).await;
        if node_ids.iter().all(|n| nodes.contains(n)) && agents.iter().any(|a| a == ROBOT) {
            break;
        }
        if up.elapsed() > Duration::from_secs(30) {
            return Err(format!(
                "services not up after 30 s: nodes {nodes:?}, agents {agents:?}"
            ));
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    tokio::time::sleep(Duration::from_millis(1500)).await;

    let duration = DURATION_S.to_string();
    let mut world_args = client.to_vec();
    world_args.extend([
        "--clock",
        "realtime",
        "--scenario",
        SCENARIO,
        "--duration-s",
        &duration,
        "--seed",
        SEED,
    ]);
    spawn(procs, dir, "world-sim", "world-sim", &world_args);
    let started = Instant::now();

    let mut seen = Seen::default();
    let mut metrics = ChaseMetrics::new(TRANSIENT_S, 0.1);
    let mut last_uav: Option<(u64, [f64; 3], [f64; 3])> = None;
    let mut t0: Option<Instant> = None;
    let mut last_sim = 0.0;
    let mut fault_at: Option<(f64, f64)> = None;
    let mut killed = None;
    let mut router_respawned: Option<f64> = None;
    let mut router_back: Option<f64> = None;
    let mut live_after = BTreeMap::new();
    let limit = Duration::from_secs(DURATION_S + 45);
    let status = loop {
        if started.elapsed() > limit {
            return Err(format!("world-sim still running after {limit:?}"));
        }
        if let Some(s) = exited(procs, "world-sim") {
            break s;
        }
        let now = t0.map(|t| t.elapsed().as_secs_f64());
        if let Some(now) = now {
            match setup.fault {
                Fault::KillNode if fault_at.is_none() && now >= FAULT_AT_S => {
                    // The node the agent solves on now, if any.
                    let node = seen
                        .decisions
                        .iter()
                        .rev()
                        .find_map(|(_, d)| match &d.placement {
                            Placement::Remote { node } => Some(node.to_string()),
                            Placement::Onboard => None,
                        })
                        .filter(|n| node_ids.contains(n))
                        .unwrap_or_else(|| node_ids[0].clone());
                    procs.kill(&node);
                    fault_at = Some((now, last_sim));
                    killed = Some(node);
                }
                Fault::RestartRouter { down } => {
                    if fault_at.is_none() && now >= FAULT_AT_S {
                        procs.kill("router");
                        fault_at = Some((now, last_sim));
                    }
                    if let Some((tf, _)) = fault_at {
                        let due = tf + down.as_secs_f64();
                        if router_back.is_none() && now >= due {
                            // Started, and again if it could not take the port yet.
                            let gone = exited(procs, "router").is_some();
                            if router_respawned.is_none() || gone {
                                if gone {
                                    procs.kill("router");
                                }
                                spawn(procs, dir, "router", "atoc", &router_args);
                                router_respawned = Some(now);
                            }
                            if StdTcpStream::connect_timeout(
                                &router_addr,
                                Duration::from_millis(20),
                            )
                            .is_ok()
                            {
                                router_back = Some(t0.unwrap().elapsed().as_secs_f64());
                            }
                        }
                        if let Some(b) = router_back
                            && live_after.is_empty()
                            && now >= b + RESUME_WITHIN_S + 0.5
                        {
                            for (name, role) in [
                                ("world-sim", Role::WorldSim),
                                ("compute-node", Role::ComputeNode),
                                ("agent", Role::Agent),
                            ] {
                                live_after.insert(name, live(&bus, role).await.len());
                            }
                        }
                    }
                }
                _ => {}
            }
        }
        let Some(r) = inbox.recv_timeout(Duration::from_millis(20)).await else {
            continue;
        };
        if t0.is_none() && matches!(r.msg, Message::TruthUav(_)) {
            t0 = Some(Instant::now());
        }
        let Some(at) = t0.map(|t| t.elapsed().as_secs_f64()) else {
            continue;
        };
        match r.msg {
            Message::TruthUav(u) => last_uav = Some((u.stamp_ns, u.position_m, u.velocity_mps)),
            Message::TruthUgv(g) if g.robot.as_str() == ROBOT => {
                let t = g.stamp_ns as f64 * 1e-9;
                last_sim = t;
                seen.truth.push((at, t, g.state));
                if let Some((ts, p, v)) = last_uav
                    && ts == g.stamp_ns
                {
                    metrics.add(
                        t,
                        [p[0], p[1]],
                        [v[0], v[1]],
                        [g.state[0], g.state[1], g.state[2]],
                    );
                }
            }
            Message::Decision(d) => seen.decisions.push((at, d)),
            Message::CameraUgv(c) => seen.cameras.push((at, c.cam.to_string())),
            Message::WheelCmd(c) => seen.cmds.push((
                at,
                c.stamp_ns as f64 * 1e-9,
                c.omega_dr_radps,
                c.omega_dl_radps,
            )),
            _ => {}
        }
    };
    let wall_s = started.elapsed().as_secs_f64();
    if !status.success() {
        return Err(format!("world-sim failed: {status}"));
    }
    let out = dir.read("world-sim.out");
    let report: serde_json::Value = serde_json::from_str(&out)
        .map_err(|e| format!("world-sim's report is not JSON ({e}): {out:?}"))?;
    let proxy = proxy.map(|p| {
        let s = p.handle();
        let st = s.stats();
        use std::sync::atomic::Ordering::Relaxed;
        format!(
            "accepted {}, refused {}, cuts {}, chunks {}, bytes up {} down {}",
            st.accepted.load(Relaxed),
            st.refused.load(Relaxed),
            st.cuts.load(Relaxed),
            st.chunks.load(Relaxed),
            st.bytes_up.load(Relaxed),
            st.bytes_down.load(Relaxed)
        )
    });
    drop(inbox);
    let _ = tokio::time::timeout(Duration::from_secs(3), bus.session().close()).await;
    Ok(Run {
        report,
        agent: None,
        truth_score: metrics.score(),
        seen,
        fault_at,
        killed,
        router_back,
        live_after,
        proxy,
        wall_s,
        warnings: String::new(),
        _dir: None,
    })
}

/// The no-fault run the fault runs are compared with (one node, same scenario and seed),
/// run once per test process by the first test that needs it.
fn nominal() -> f64 {
    static NOMINAL: Mutex<Option<f64>> = Mutex::new(None);
    let mut n = NOMINAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(v) = *n {
        return v;
    }
    let run = run_chase(Setup {
        name: "nominal",
        nodes: 1,
        fault: Fault::None,
    });
    let (rms, src) = run.position_rms();
    eprintln!(
        "[faults] nominal: position RMS {:.2} cm ({src}), missed {}, wall {:.1} s, decisions {:?}",
        rms * 100.0,
        run.missed(),
        run.wall_s,
        decision_counts(run.seen.decisions.iter().map(|(_, d)| d)),
    );
    assert!(rms.is_finite() && rms > 0.0, "nominal run scored: {run:?}");
    *n = Some(rms);
    rms
}

/// Figures every test prints.
fn common_figures(name: &str, run: &Run, nominal_rms: f64) -> String {
    let (rms, src) = run.position_rms();
    let mut s = format!(
        "[faults] {name}: missed deadlines {} (ticks {}, applied {}, rejected {}, watchdog \
         stops {}), position RMS {:.2} cm ({src}; test's own {:.2} cm over {} samples) = \
         {:.2}x nominal {:.2} cm, wall {:.1} s",
        run.missed(),
        run.report["steps"],
        run.report["commands_applied"],
        run.report["rejected_commands"],
        run.report
            .get("watchdog_stops")
            .map(|w| w.to_string())
            .unwrap_or_else(|| "n/a".into()),
        rms * 100.0,
        run.truth_score.position_error_rms_m * 100.0,
        run.truth_score.samples,
        rms / nominal_rms,
        nominal_rms * 100.0,
        run.wall_s,
    );
    if let Some((w, sim)) = run.fault_at {
        s += &format!("\n  fault at wall {w:.2} s / sim {sim:.2} s");
    }
    if let Some(a) = &run.agent {
        s += &format!(
            "\n  agent: outcomes {}, fallbacks {}, stopped_no_estimate {}, remote_fresh {}",
            a["outcomes"], a["fallbacks"], a["stopped_no_estimate"], a["remote_fresh"]
        );
    }
    s
}

/// Panics with every failed check (and the services' warnings) if there is one.
fn check(name: &str, run: &Run, failures: Vec<String>) {
    if !failures.is_empty() {
        panic!(
            "{name}: {}\n  services' warnings:\n{}",
            failures.join("; "),
            run.warnings
        );
    }
}

// ---------------------------------------------------------------------------------------
// The fault tests.

#[test]
fn faults_a_one_of_two_compute_nodes_killed() {
    let _serial = serial();
    let nominal_rms = nominal();
    let run = run_chase(Setup {
        name: "node-lost",
        nodes: 2,
        fault: Fault::KillNode,
    });
    let (wf, sf) = run.fault_at.expect("the node was killed");
    let killed = run.killed.clone().unwrap();
    let other = if killed == "node0" { "node1" } else { "node0" };
    let other_cam = if other == "node0" { "cam0" } else { "cam1" };
    let end = run.seen.truth.last().map(|t| t.0).unwrap_or(wf);
    let cam_gap = largest_gap(
        run.seen
            .cameras
            .iter()
            .filter(|(_, c)| c == other_cam)
            .map(|(t, _)| *t),
        wf,
        end,
    );
    let after: Vec<&Decision> = run
        .seen
        .decisions
        .iter()
        .map(|(_, d)| d)
        .filter(|d| d.stamp_ns as f64 * 1e-9 > sf)
        .collect();
    let on_other = |d: &&&Decision| {
        d.outcome == DecisionOutcome::Fresh
            && matches!(&d.placement, Placement::Remote { node } if node.as_str() == other)
    };
    let recovery = after
        .iter()
        .find(on_other)
        .map(|d| d.stamp_ns as f64 * 1e-9 - sf);
    let fresh_after = after
        .iter()
        .filter(|d| d.outcome == DecisionOutcome::Fresh)
        .count();
    let before = run
        .seen
        .decisions
        .iter()
        .map(|(_, d)| d)
        .filter(|d| d.stamp_ns as f64 * 1e-9 <= sf);
    let before = decision_counts(before);
    // Every solve planned on another node from then on.
    let moved = after
        .iter()
        .rev()
        .find(|d| matches!(&d.placement, Placement::Remote { node } if node.as_str() == killed))
        .map_or(0.0, |d| d.stamp_ns as f64 * 1e-9 + PERIOD_S - sf);
    let to_dead = after
        .iter()
        .filter(|d| d.stamp_ns as f64 * 1e-9 > sf + 1.5)
        .filter(|d| matches!(&d.placement, Placement::Remote { node } if node.as_str() == killed))
        .count();
    let (rms, _) = run.position_rms();
    eprintln!(
        "{}\n  killed {killed} (the agent's node); {other}'s camera: largest gap {cam_gap:.3} s \
         after the kill; first fresh remote solve on {other} {} after the kill, none planned on \
         {killed} from {moved:.2} s after the kill on; after the kill: {} decisions, \
         {fresh_after} fresh, {to_dead} still planned on {killed} after 1.5 s, {:?}; before \
         the kill: {before:?}",
        common_figures("(a) one of two nodes killed", &run, nominal_rms),
        recovery
            .map(|r| format!("{r:.2} s"))
            .unwrap_or_else(|| "never".into()),
        after.len(),
        decision_counts(after.iter().copied()),
    );
    let mut failures = Vec::new();
    if run.missed() != 0 {
        failures.push(format!("{} missed actuations (target 0)", run.missed()));
    }
    if rms.is_nan() || rms > NODE_LOSS_RMS_FACTOR * nominal_rms {
        failures.push(format!(
            "position RMS {:.2} cm > {NODE_LOSS_RMS_FACTOR} x nominal {:.2} cm",
            rms * 100.0,
            nominal_rms * 100.0
        ));
    }
    if cam_gap > CAMERA_GAP_MAX_S {
        failures.push(format!(
            "{other_cam} estimates stopped for {cam_gap:.2} s after the kill"
        ));
    }
    if recovery.is_none() {
        failures.push(format!("no remote solve moved to {other}"));
    }
    if to_dead > 0 {
        failures.push(format!(
            "{to_dead} solves still planned on the dead {killed}"
        ));
    }
    check("(a)", &run, failures);
}

#[test]
fn faults_b_the_only_compute_node_killed_the_robot_comes_to_rest() {
    let _serial = serial();
    let nominal_rms = nominal();
    let run = run_chase(Setup {
        name: "blind",
        nodes: 1,
        fault: Fault::KillNode,
    });
    let (wf, sf) = run.fault_at.expect("the node was killed");
    let after: Vec<&(f64, f64, [f64; 9])> =
        run.seen.truth.iter().filter(|(_, t, _)| *t > sf).collect();
    let moving = |s: &[f64; 9]| s[4].abs() >= REST_RADPS || s[7].abs() >= REST_RADPS;
    // At rest from the sample after the last one moving.
    let last_moving = after.iter().rev().find(|(_, _, s)| moving(s));
    let rest_after = match last_moving {
        None => Some(0.0),
        Some((_, t, _)) if after.last().is_some_and(|(_, tl, _)| tl > t) => Some(t - sf),
        Some(_) => None,
    };
    let speed_at_kill = run
        .seen
        .truth
        .iter()
        .rev()
        .find(|(_, t, _)| *t <= sf)
        .map(|(_, _, s)| s[4].abs().max(s[7].abs()))
        .unwrap_or(f64::NAN);
    // How fast it still goes once it should be at rest.
    let max_late = after
        .iter()
        .filter(|(_, t, _)| *t > sf + REST_WITHIN_S)
        .map(|(_, _, s)| s[4].abs().max(s[7].abs()))
        .fold(0.0, f64::max);
    let end = run.seen.truth.last().map(|t| t.0).unwrap_or(wf);
    let truth_gap = largest_gap(run.seen.truth.iter().map(|t| t.0), wf, end);
    let last_sim = run.seen.truth.last().map(|t| t.1).unwrap_or(0.0);
    let last_cmd_moving = run
        .seen
        .cmds
        .iter()
        .rev()
        .find(|c| c.2.abs() > 1e-9 || c.3.abs() > 1e-9)
        .map(|c| c.1 - sf);
    let cmds_after = run.seen.cmds.iter().filter(|c| c.1 > sf).count();
    let after_d: Vec<&Decision> = run
        .seen
        .decisions
        .iter()
        .map(|(_, d)| d)
        .filter(|d| d.stamp_ns as f64 * 1e-9 > sf)
        .collect();
    let world_wall = run.report["wall_time_s"].as_f64().unwrap_or(f64::NAN);
    eprintln!(
        "{}\n  wheel speed at the kill {speed_at_kill:.3} rad/s; at rest (|ω| < {REST_RADPS}) {} \
         after the kill; largest |ω| from {REST_WITHIN_S} s after the kill on {max_late:.3} \
         rad/s; last non-zero wheel command stamped {} after the kill; {cmds_after} commands \
         after the kill; truth: largest gap {truth_gap:.3} s after the kill, last sample at \
         sim {last_sim:.2} s; world wall {world_wall:.2} s for {DURATION_S} s; decisions after \
         the kill {:?}",
        common_figures("(b) the only node killed", &run, nominal_rms),
        rest_after
            .map(|r| format!("{r:.2} s"))
            .unwrap_or_else(|| "never".into()),
        last_cmd_moving
            .map(|r| format!("{r:.2} s"))
            .unwrap_or_else(|| "never".into()),
        decision_counts(after_d.iter().copied()),
    );
    let mut failures = Vec::new();
    match rest_after {
        Some(r) if r <= REST_WITHIN_S => {}
        Some(r) => failures.push(format!(
            "the robot came to rest {r:.2} s after the kill (target {REST_WITHIN_S} s)"
        )),
        None => failures.push("the robot never came to rest after the kill".into()),
    }
    if run.report["steps"].as_u64() != Some(TICKS) {
        failures.push(format!(
            "world-sim published {} ticks, not {TICKS}",
            run.report["steps"]
        ));
    }
    if truth_gap > TRUTH_GAP_MAX_S || last_sim < DURATION_S as f64 - 0.5 {
        failures.push(format!(
            "world-sim's truth stalled: gap {truth_gap:.2} s, last at {last_sim:.2} s"
        ));
    }
    if world_wall.is_nan() || world_wall >= DURATION_S as f64 + 0.5 {
        failures.push(format!(
            "world-sim lost its period: {world_wall:.2} s of wall time for {DURATION_S} s"
        ));
    }
    check("(b)", &run, failures);
}

#[test]
fn faults_c_the_router_restarted() {
    let _serial = serial();
    let nominal_rms = nominal();
    let run = run_chase(Setup {
        name: "router-restart",
        nodes: 1,
        fault: Fault::RestartRouter { down: ROUTER_DOWN },
    });
    let (wf, _) = run.fault_at.expect("the router was killed");
    let back = run.router_back;
    /// The first time at or after `back`, as seconds after it.
    fn first_after(back: Option<f64>, mut times: impl Iterator<Item = f64>) -> Option<f64> {
        let b = back?;
        times.find(|t| *t >= b).map(|t| t - b)
    }
    let truth_resumed = first_after(back, run.seen.truth.iter().map(|t| t.0));
    let cmd_resumed = first_after(back, run.seen.cmds.iter().map(|c| c.0));
    let fresh_resumed = first_after(
        back,
        run.seen
            .decisions
            .iter()
            .filter(|(_, d)| d.outcome == DecisionOutcome::Fresh)
            .map(|(t, _)| *t),
    );
    let camera_resumed = first_after(back, run.seen.cameras.iter().map(|c| c.0));
    let missed = run.missed();
    // Every period without a command reached world-sim is one missed: their time beyond
    // the outage is the services' own reconnection.
    let outage = back.map_or(f64::NAN, |b| b - wf);
    let from_world = missed as f64 * PERIOD_S - outage;
    let fmt = |x: Option<f64>| {
        x.map(|r| format!("{r:.2} s"))
            .unwrap_or_else(|| "never".into())
    };
    eprintln!(
        "{}\n  router down {} (killed at {wf:.2} s, accepting again {}); after it was back: \
         first truth {}, camera estimate {}, wheel command {}, fresh decision {}; missed \
         periods x Ts - outage = {from_world:.2} s; live after the restart {:?}; \
         interrupted {}",
        common_figures("(c) router restarted", &run, nominal_rms),
        fmt(Some(outage)),
        fmt(back),
        fmt(truth_resumed),
        fmt(camera_resumed),
        fmt(cmd_resumed),
        fmt(fresh_resumed),
        run.live_after,
        run.report["interrupted"],
    );
    let mut failures = Vec::new();
    if back.is_none() {
        failures.push("the router did not come back".to_string());
    }
    for (what, t) in [
        ("truth", truth_resumed),
        ("wheel commands", cmd_resumed),
        ("fresh solves", fresh_resumed),
    ] {
        match t {
            Some(t) if t <= RESUME_WITHIN_S => {}
            Some(t) => failures.push(format!(
                "{what} resumed {t:.2} s after the router was back (target {RESUME_WITHIN_S} s)"
            )),
            None => failures.push(format!("{what} never resumed")),
        }
    }
    for role in ["world-sim", "compute-node", "agent"] {
        if run.live_after.get(role).copied().unwrap_or(0) == 0 {
            failures.push(format!("no {role} live after the restart"));
        }
    }
    if run.report["steps"].as_u64() != Some(TICKS) || run.report["interrupted"] != false {
        failures.push(format!(
            "the run did not complete: {} ticks, interrupted {}",
            run.report["steps"], run.report["interrupted"]
        ));
    }
    check("(c)", &run, failures);
}

#[test]
fn faults_d_node_link_delayed_50_ms() {
    let _serial = serial();
    let nominal_rms = nominal();
    let run = run_chase(Setup {
        name: "link-delay",
        nodes: 1,
        fault: Fault::NodeLinkDelay {
            mean: LINK_DELAY,
            jitter: LINK_JITTER,
        },
    });
    let (rms, _) = run.position_rms();
    let scored: Vec<&Decision> = run
        .seen
        .decisions
        .iter()
        .map(|(_, d)| d)
        .filter(|d| d.stamp_ns as f64 * 1e-9 >= TRANSIENT_S)
        .collect();
    eprintln!(
        "{}\n  link {LINK_DELAY:?} ± {LINK_JITTER:?} one way; proxy: {}; decisions after the \
         transient {:?}",
        common_figures("(d) node link delayed", &run, nominal_rms),
        run.proxy.as_deref().unwrap_or("-"),
        decision_counts(scored.iter().copied()),
    );
    let mut failures = Vec::new();
    if run.missed() != 0 {
        failures.push(format!("{} missed actuations (target 0)", run.missed()));
    }
    if rms.is_nan() || rms > DELAY_RMS_FACTOR * nominal_rms {
        failures.push(format!(
            "position RMS {:.2} cm > {DELAY_RMS_FACTOR} x nominal {:.2} cm",
            rms * 100.0,
            nominal_rms * 100.0
        ));
    }
    check("(d)", &run, failures);
}

// ---------------------------------------------------------------------------------------
// The proxy's own tests: an echo server behind it.

mod proxy {
    use std::net::SocketAddr;
    use std::sync::atomic::Ordering;
    use std::time::Duration;

    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    use tokio::net::{TcpListener, TcpStream};
    use tokio::time::Instant;

    use crate::common::fault_proxy::FaultProxy;
    use crate::common::procs::serial;

    /// Every await of these tests is bounded by this.
    const T: Duration = Duration::from_secs(5);

    /// An echo server on loopback; returns its address.
    async fn echo_server() -> SocketAddr {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = l.local_addr().unwrap();
        tokio::spawn(async move {
            while let Ok((mut s, _)) = l.accept().await {
                let _ = s.set_nodelay(true);
                tokio::spawn(async move {
                    let mut buf = vec![0u8; 4096];
                    loop {
                        match s.read(&mut buf).await {
                            Ok(0) | Err(_) => return,
                            Ok(n) => {
                                if s.write_all(&buf[..n]).await.is_err() {
                                    return;
                                }
                            }
                        }
                    }
                });
            }
        });
        addr
    }

    async fn connect(p: &FaultProxy) -> TcpStream {
        let s = tokio::time::timeout(T, TcpStream::connect(p.addr()))
            .await
            .expect("connect timed out")
            .expect("connect");
        s.set_nodelay(true).unwrap();
        s
    }

    /// Writes `msg`, reads it back; the round-trip time.
    async fn round_trip(s: &mut TcpStream, msg: &[u8]) -> Duration {
        let t0 = Instant::now();
        tokio::time::timeout(T, s.write_all(msg))
            .await
            .expect("write timed out")
            .unwrap();
        let mut back = vec![0u8; msg.len()];
        tokio::time::timeout(T, s.read_exact(&mut back))
            .await
            .expect("echo timed out")
            .unwrap();
        assert_eq!(back, msg);
        t0.elapsed()
    }

    /// Runs `f` on a runtime of its own; the proxy tests do not share the cores with a chase.
    fn run<F: std::future::Future<Output = ()>>(f: F) {
        let _serial = serial();
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap()
            .block_on(f);
    }

    #[test]
    fn faults_proxy_forwards_both_ways() {
        run(async {
            let p = FaultProxy::start(echo_server().await, 1).await.unwrap();
            let mut s = connect(&p).await;
            let rtt = round_trip(&mut s, b"hello").await;
            assert!(rtt < Duration::from_millis(50), "{rtt:?}");
            let big: Vec<u8> = (0..200_000u32).map(|i| i as u8).collect();
            round_trip(&mut s, &big).await;
            let st = p.handle();
            assert_eq!(st.stats().accepted.load(Ordering::Relaxed), 1);
            assert_eq!(st.stats().bytes_up.load(Ordering::Relaxed), 200_005);
            assert_eq!(st.stats().bytes_down.load(Ordering::Relaxed), 200_005);
        });
    }

    #[test]
    fn faults_proxy_added_delay_is_within_bounds() {
        run(async {
            let p = FaultProxy::start(echo_server().await, 2).await.unwrap();
            let mut s = connect(&p).await;
            let base = round_trip(&mut s, b"warm").await;
            // 30 ms each way: an echo crosses the proxy twice.
            p.handle()
                .set_delay(Duration::from_millis(30), Duration::ZERO);
            let mut added = Vec::new();
            for _ in 0..5 {
                let rtt = round_trip(&mut s, b"ping").await;
                // Never early (each chunk is held at least its delay), a little late at most.
                assert!(rtt >= Duration::from_millis(60), "{rtt:?} for 2 x 30 ms");
                added.push(rtt.saturating_sub(base));
            }
            for a in &added {
                assert!(
                    *a < Duration::from_millis(90),
                    "added {a:?} for 2 x 30 ms (base {base:?})"
                );
            }
            // 30 ± 20 ms each way: a round trip within [20, 100] ms, and spread.
            p.handle()
                .set_delay(Duration::from_millis(30), Duration::from_millis(20));
            let mut rtts = Vec::new();
            for _ in 0..20 {
                rtts.push(round_trip(&mut s, b"jitter").await);
            }
            let (lo, hi) = (*rtts.iter().min().unwrap(), *rtts.iter().max().unwrap());
            eprintln!(
                "[faults] proxy: added {added:?} for 2 x 30 ms; 2 x (30 ± 20) ms: {lo:?}..{hi:?}"
            );
            assert!(lo >= Duration::from_millis(20), "min {lo:?}");
            assert!(hi < Duration::from_millis(120), "max {hi:?}");
            assert!(
                hi - lo > Duration::from_millis(10),
                "no jitter: {lo:?}..{hi:?}"
            );
            // Back to none.
            p.handle().set_delay(Duration::ZERO, Duration::ZERO);
            let rtt = round_trip(&mut s, b"fast").await;
            assert!(rtt < Duration::from_millis(20), "{rtt:?}");
        });
    }

    #[test]
    fn faults_proxy_jitter_keeps_the_order_within_a_direction() {
        run(async {
            let p = FaultProxy::start(echo_server().await, 3).await.unwrap();
            p.handle()
                .set_delay(Duration::from_millis(20), Duration::from_millis(20));
            let s = connect(&p).await;
            let (mut rd, mut wr) = s.into_split();
            let sent: Vec<u8> = (0..4000u32).map(|i| (i % 251) as u8).collect();
            let writer = {
                let sent = sent.clone();
                async move {
                    for c in sent.chunks(40) {
                        wr.write_all(c).await.unwrap();
                        tokio::time::sleep(Duration::from_micros(500)).await;
                    }
                    wr
                }
            };
            let reader = async {
                let mut back = vec![0u8; sent.len()];
                rd.read_exact(&mut back).await.unwrap();
                back
            };
            let (_wr, back) = tokio::time::timeout(T, async { tokio::join!(writer, reader) })
                .await
                .expect("ordered echo timed out");
            assert_eq!(back, sent, "bytes out of order or lost");
            assert!(p.handle().stats().chunks.load(Ordering::Relaxed) > 10);
        });
    }

    #[test]
    fn faults_proxy_a_stall_holds_bytes_until_released() {
        run(async {
            let p = FaultProxy::start(echo_server().await, 4).await.unwrap();
            let mut s = connect(&p).await;
            round_trip(&mut s, b"before").await;
            p.handle().stall();
            tokio::time::timeout(T, s.write_all(b"held"))
                .await
                .unwrap()
                .unwrap();
            let mut back = [0u8; 4];
            let early = tokio::time::timeout(Duration::from_millis(300), s.read_exact(&mut back));
            assert!(early.await.is_err(), "bytes passed a stall");
            let t0 = Instant::now();
            p.handle().release();
            tokio::time::timeout(T, s.read_exact(&mut back))
                .await
                .expect("held bytes never came")
                .unwrap();
            assert_eq!(&back, b"held");
            assert!(
                t0.elapsed() < Duration::from_millis(100),
                "{:?}",
                t0.elapsed()
            );
            round_trip(&mut s, b"after").await;
        });
    }

    #[test]
    fn faults_proxy_a_cut_closes_connections_and_refuses_for_a_while() {
        run(async {
            let p = FaultProxy::start(echo_server().await, 5).await.unwrap();
            let mut s = connect(&p).await;
            round_trip(&mut s, b"up").await;
            p.handle().cut(Duration::from_millis(500));
            let mut buf = [0u8; 8];
            let r = tokio::time::timeout(T, s.read(&mut buf))
                .await
                .expect("a cut connection stayed open");
            assert!(matches!(r, Ok(0) | Err(_)), "read after a cut: {r:?}");
            // Refused: accepted by the kernel, closed by the proxy at once.
            let mut s2 = connect(&p).await;
            let r = tokio::time::timeout(T, s2.read(&mut buf))
                .await
                .expect("a refused connection stayed open");
            assert!(matches!(r, Ok(0) | Err(_)), "read while refusing: {r:?}");
            let st = p.handle();
            assert!(st.stats().refused.load(Ordering::Relaxed) >= 1);
            assert_eq!(st.stats().cuts.load(Ordering::Relaxed), 1);
            tokio::time::sleep(Duration::from_millis(600)).await;
            let mut s3 = connect(&p).await;
            round_trip(&mut s3, b"back").await;
        });
    }

    #[test]
    fn faults_proxy_dropped_closes_its_connections() {
        run(async {
            let p = FaultProxy::start(echo_server().await, 6).await.unwrap();
            let mut s = connect(&p).await;
            round_trip(&mut s, b"x").await;
            drop(p);
            let mut buf = [0u8; 1];
            let r = tokio::time::timeout(T, s.read(&mut buf))
                .await
                .expect("connection outlived the proxy");
            assert!(matches!(r, Ok(0) | Err(_)));
        });
    }
}
