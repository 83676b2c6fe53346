//! A live chase across processes on loopback for the tests that watch one: `atoc router`,
//! one compute node (`node0`), one agent (`ugv0`, remote with fallback) and world-sim, every
//! service a zenoh client of the router. Children are killed however the test ends.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::procs::{Procs, bin, free_port, wait};

/// What differs between the tests that watch a chase.
#[derive(Debug, Clone)]
pub struct ChaseOpts {
    /// `--format` of every service (`postcard` or `json`).
    pub format: &'static str,
    /// `--clock` of world-sim and the agent (`lockstep` or `realtime`).
    pub clock: &'static str,
    pub scenario: &'static str,
    pub duration_s: f64,
    pub seed: u64,
    /// Extra arguments of `atoc router` (e.g. `--rest-http-port`).
    pub router_args: Vec<String>,
    /// Mutual TLS and the router's access control from this `atoc certs` directory: every
    /// service shows its own certificate, the health probes an observer's.
    pub certs: Option<PathBuf>,
    /// Where each service's stderr goes (`<dir>/<name>.log`); inherited when `None`.
    pub log_dir: Option<std::path::PathBuf>,
    /// Extra arguments of the compute node (e.g. `--camera-kind rendered`).
    pub node_args: Vec<String>,
    /// The agent's `--placement` (default `remote_with_fallback`).
    pub placement: &'static str,
    /// Extra arguments of the agent (e.g. `--config FILE`).
    pub agent_args: Vec<String>,
}

impl Default for ChaseOpts {
    fn default() -> Self {
        ChaseOpts {
            format: "postcard",
            clock: "lockstep",
            scenario: "thesis",
            duration_s: 10.0,
            seed: 1,
            router_args: Vec::new(),
            certs: None,
            log_dir: None,
            node_args: Vec::new(),
            placement: "remote_with_fallback",
            agent_args: Vec::new(),
        }
    }
}

pub struct LiveChase {
    /// Router, node and agent: held so that they die with the chase.
    _services: Procs,
    /// The router's endpoint, `tcp/127.0.0.1:PORT` (`tls/` with certificates).
    pub endpoint: String,
    pub world: String,
    certs: Option<PathBuf>,
    world_sim: Option<Child>,
    log_dir: Option<std::path::PathBuf>,
}

impl LiveChase {
    /// Starts router, node and agent, waits (≤ 30 s) until both are live, then starts the
    /// world, which runs the chase.
    pub fn start(world: &str, opts: &ChaseOpts) -> LiveChase {
        let mut c = LiveChase::services(world, opts);
        c.start_world(opts);
        c
    }

    /// Router, node and agent, live (≤ 30 s each); the chase starts with [`Self::start_world`]
    /// (start your observers in between).
    pub fn services(world: &str, opts: &ChaseOpts) -> LiveChase {
        let link = if opts.certs.is_some() { "tls" } else { "tcp" };
        let endpoint = format!("{link}/127.0.0.1:{}", free_port());
        let tls = |stem: &str| tls_args(opts.certs.as_deref(), stem);
        let mut procs = Procs::default();
        let mut router: Vec<String> = ["router", "--listen", &endpoint, "--world", world]
            .map(String::from)
            .to_vec();
        router.extend(["--run-for-s", "120"].map(String::from));
        router.extend(opts.router_args.iter().cloned());
        router.extend(tls("router"));
        if let Some(dir) = &opts.certs {
            router.extend(["--acl".into(), dir.join("acl.json5").display().to_string()]);
        }
        let stderr = |name: &str| match &opts.log_dir {
            Some(d) => Stdio::from(std::fs::File::create(d.join(format!("{name}.log"))).unwrap()),
            None => Stdio::inherit(),
        };
        procs.spawn_with("atoc", &strs(&router), Stdio::null(), stderr("router"));
        let client = [
            "--mode",
            "client",
            "--connect",
            &endpoint,
            "--world",
            world,
            "--format",
            opts.format,
        ];
        let node_tls = tls("compute-node.node0");
        let mut node = client.to_vec();
        node.extend(["--node", "node0"]);
        node.extend(strs(&node_tls));
        node.extend(opts.node_args.iter().map(String::as_str));
        // The node writes its report to a file (else to its log).
        let node_report = opts
            .log_dir
            .as_ref()
            .map(|d| d.join("compute-node.json").display().to_string());
        if let Some(path) = &node_report {
            node.extend(["--report", path]);
        }
        // Piped: the report a service prints when stopped ([`Self::stop`]); nothing else
        // goes to stdout, so the pipe never fills.
        procs.spawn_with(
            "compute-node",
            &node,
            Stdio::piped(),
            stderr("compute-node"),
        );
        let agent_tls = tls("agent.ugv0");
        let mut agent = client.to_vec();
        agent.extend(["--robot", "ugv0", "--placement", opts.placement]);
        agent.extend(opts.agent_args.iter().map(String::as_str));
        agent.extend(["--clock", opts.clock]);
        agent.extend(strs(&agent_tls));
        procs.spawn_with("agent", &agent, Stdio::piped(), stderr("agent"));
        let probe = tls("observer.observer");
        for (role, id) in [("compute-node", "node0"), ("agent", "ugv0")] {
            wait_live(&endpoint, world, role, id, &probe);
        }
        LiveChase {
            _services: procs,
            endpoint,
            world: world.to_string(),
            certs: opts.certs.clone(),
            world_sim: None,
            log_dir: opts.log_dir.clone(),
        }
    }

    /// Stops `name` (`agent` or `compute-node`) with SIGINT, waits (≤ `timeout`) and returns
    /// the report it printed (JSON).
    pub fn stop(&mut self, name: &str, timeout: Duration) -> serde_json::Value {
        let i = self._services.0.iter().position(|(n, _)| n == name);
        let (_, mut child) = self._services.0.remove(i.expect("a service of the chase"));
        crate::common::procs::interrupt(&child);
        let status = crate::common::procs::wait_or_kill(&mut child, timeout);
        assert!(
            status.is_some_and(|s| s.success()),
            "{name} did not stop cleanly: {status:?}"
        );
        let mut out = String::new();
        child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        // The agent prints its report; the node writes it to `--report` (see `services`).
        if out.trim().is_empty()
            && let Some(d) = &self.log_dir
        {
            out = std::fs::read_to_string(d.join(format!("{name}.json"))).unwrap_or_default();
        }
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("{name} report {e}: {out}"))
    }

    /// Starts world-sim (once), which runs the chase.
    pub fn start_world(&mut self, opts: &ChaseOpts) {
        assert!(self.world_sim.is_none(), "the world is started once");
        // The agent refreshes its node list every 0.5 s: let it see the node first.
        std::thread::sleep(Duration::from_millis(800));
        let (duration, seed) = (opts.duration_s.to_string(), opts.seed.to_string());
        let client = [
            "--mode",
            "client",
            "--connect",
            &self.endpoint,
            "--world",
            &self.world,
            "--format",
            opts.format,
        ];
        let world_sim = Command::new(bin("world-sim"))
            .args(client)
            .args(["--clock", opts.clock, "--scenario", opts.scenario])
            .args(["--duration-s", &duration, "--seed", &seed])
            .args(tls_args(self.certs.as_deref(), "world-sim"))
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(match &self.log_dir {
                Some(d) => Stdio::from(std::fs::File::create(d.join("world-sim.log")).unwrap()),
                None => Stdio::inherit(),
            })
            .spawn()
            .expect("starting world-sim");
        self.world_sim = Some(world_sim);
    }

    /// Is the world still running the chase?
    pub fn running(&mut self) -> bool {
        self.world_sim
            .as_mut()
            .is_some_and(|w| w.try_wait().expect("world-sim status").is_none())
    }

    /// Waits (≤ `timeout`) for world-sim to end the chase and returns its report (JSON).
    pub fn report(&mut self, timeout: Duration) -> serde_json::Value {
        let mut w = self.world_sim.take().expect("report taken once");
        let status = wait(&mut w, timeout);
        assert!(status.success(), "world-sim failed: {status}");
        let mut out = String::new();
        w.stdout.take().unwrap().read_to_string(&mut out).unwrap();
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("world-sim report {e}: {out}"))
    }
}

impl Drop for LiveChase {
    fn drop(&mut self) {
        if let Some(mut w) = self.world_sim.take() {
            let _ = w.kill();
            let _ = w.wait();
        }
    }
}

/// `--tls-ca/--tls-cert/--tls-key` for the certificate `stem` of `certs`; none without.
pub fn tls_args(certs: Option<&Path>, stem: &str) -> Vec<String> {
    certs.map_or_else(Vec::new, |dir| atoc::certs::flags(dir, stem))
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// Polls `atoc health` until `role`/`id` is live; panics after 30 s.
fn wait_live(endpoint: &str, world: &str, role: &str, id: &str, tls: &[String]) {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let ok = Command::new(bin("atoc"))
            .args([
                "health",
                "--mode",
                "client",
                "--connect",
                endpoint,
                "--world",
                world,
            ])
            .args(["--role", role, "--id", id, "--timeout-s", "2"])
            .args(tls)
            .env("RUST_LOG", "error")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            return;
        }
        assert!(Instant::now() < deadline, "{role} {id} not live after 30 s");
        std::thread::sleep(Duration::from_millis(200));
    }
}
