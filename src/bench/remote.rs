//! `atoc bench remote`: what a remote solve costs beyond the solve itself, across processes
//! through a router, against zenoh's own floor on the same path.
//!
//! One run starts, as child processes on a free loopback port, `atoc router`, a
//! `compute-node` (pool only, one worker) and the hidden `atoc bench echo` (an empty
//! queryable), all zenoh clients of the router; this process joins as a client too and
//! measures, one request at a time:
//! - `bare_get`: a `get` on the echo's key answered with an empty reply from its callback,
//!   zenoh's floor for one request/reply through the router;
//! - `rejected`: a solve request the node refuses at intake (a horizon above its maximum):
//!   transport, codec and intake, no worker;
//! - `solve` at each N: the agent's own request path ([`atoc_agent::remote::request`]),
//!   warm-started from the previous reply like the agent's shifted sequence; overhead is the
//!   round trip minus the solve time the node reports.
//!
//! The rows are measured in interleaved blocks of [`BLOCK`] requests, after a warm-up of each,
//! so that their ratios to the floor hold even while the machine's load changes.
//!
//! The children are found next to the running `atoc` executable and killed on every exit
//! path (a guard's `Drop`); the router and the echo also stop by themselves after a time
//! limit, in case this process is killed outright.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::LazyLock;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail, ensure};
use atoc_agent::RemoteAttempt;
use atoc_bus::{Bus, ZenohArgs, ZenohMode};
use atoc_protocol::{Horizon, Id, Keys, Role, SolveOutcome, SolveReply, SolveRequest, WireFormat};
use serde::Serialize;
use zenoh::Wait;
use zenoh::query::ConsolidationMode;

use super::report::percentile;

/// The node's id in the bench world.
const NODE: &str = "bench0";
/// How long a child may take to become reachable.
const READY_TIMEOUT: Duration = Duration::from_secs(30);
/// A horizon every node refuses (above the cap on `NmpcConfig::max_horizon`).
const REFUSED_HORIZON: Horizon = Horizon::MAX;
/// Requests of one row before the next row's turn.
const BLOCK: usize = 25;

/// What to measure.
#[derive(Debug, Clone)]
pub struct RemoteBenchOptions {
    /// Timed requests per row.
    pub requests: usize,
    /// Untimed requests before each row.
    pub warmup: usize,
    pub horizons: Vec<usize>,
    /// Zenoh settings (`KEY=JSON5`) for every session of the run: router, node, echo, bench.
    pub zenoh_set: Vec<String>,
    /// Wait for one reply at most this long (also the request's deadline).
    pub timeout: Duration,
    /// Idle time before each request (zero: back to back). The agent asks once a control
    /// period, and after an idle spell every thread and cache on the path starts cold.
    pub gap: Duration,
    /// Where `compute-node` is (and `atoc`, when `atoc` is not the running executable).
    pub bin_dir: PathBuf,
    /// The `atoc` executable (the router and the echo are its subcommands).
    pub atoc: PathBuf,
    /// Mutual TLS on every link (certificates made for the run by `atoc certs`' code).
    pub tls: bool,
}

impl RemoteBenchOptions {
    pub fn validate(&self) -> Result<()> {
        ensure!(self.requests > 0, "--requests must be at least 1");
        ensure!(!self.horizons.is_empty(), "--horizons is empty");
        for &n in &self.horizons {
            ensure!(
                Horizon::try_from(n).is_ok(),
                "horizon {n} is not in 1..=65535"
            );
        }
        ensure!(!self.timeout.is_zero(), "the timeout must be positive");
        Ok(())
    }
}

/// One line of the report; times in µs.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// `bare_get`, `rejected` or `solve`.
    pub what: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub horizon: Option<usize>,
    /// Timed round trips that got the expected reply.
    pub samples: usize,
    /// Timed requests without the expected reply (none, or another outcome).
    pub failures: usize,
    pub rtt_p50_us: f64,
    pub rtt_p99_us: f64,
    /// The node's reported solve time (`solve` rows only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solve_p50_us: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solve_p99_us: Option<f64>,
    /// Per request `rtt − solve` (the round trip itself on rows without a solve).
    pub overhead_p50_us: f64,
    pub overhead_p99_us: f64,
    /// `overhead_p50 / bare_get rtt_p50`.
    pub overhead_over_floor_p50: f64,
}

impl Row {
    fn new(what: &'static str, horizon: Option<usize>, s: &Samples) -> Self {
        let solve = (!s.solve_us.is_empty()).then_some(&s.solve_us);
        Self {
            what,
            horizon,
            samples: s.rtt_us.len(),
            failures: s.failures,
            rtt_p50_us: percentile(&s.rtt_us, 0.5),
            rtt_p99_us: percentile(&s.rtt_us, 0.99),
            solve_p50_us: solve.map(|v| percentile(v, 0.5)),
            solve_p99_us: solve.map(|v| percentile(v, 0.99)),
            overhead_p50_us: percentile(&s.overhead_us, 0.5),
            overhead_p99_us: percentile(&s.overhead_us, 0.99),
            overhead_over_floor_p50: f64::NAN,
        }
    }
}

/// Everything measured.
#[derive(Debug, Clone, Serialize)]
pub struct RemoteBenchReport {
    pub rows: Vec<Row>,
    pub requests: usize,
    pub zenoh_set: Vec<String>,
    /// `ZENOH_RUNTIME` of every process of the run (`None`: zenoh's default).
    pub zenoh_runtime: Option<String>,
    /// Idle time before each request [ms].
    pub gap_ms: f64,
    /// Every link over mutual TLS.
    pub tls: bool,
}

#[derive(Debug, Default)]
struct Samples {
    rtt_us: Vec<f64>,
    solve_us: Vec<f64>,
    overhead_us: Vec<f64>,
    failures: usize,
}

/// Consecutive failed requests after which a row is abandoned.
const MAX_CONSECUTIVE_FAILURES: usize = 10;

impl Samples {
    /// Counts a failed timed request; an error once a child has exited or too many failed in
    /// a row (each may have waited the whole timeout).
    fn fail(&mut self, children: &mut Children, streak: &mut usize) -> Result<()> {
        self.failures += 1;
        *streak += 1;
        children.check_running()?;
        ensure!(
            *streak < MAX_CONSECUTIVE_FAILURES,
            "{streak} requests in a row without the expected reply"
        );
        Ok(())
    }

    fn push(&mut self, rtt_s: f64, solve_s: Option<f64>) {
        self.rtt_us.push(rtt_s * 1e6);
        if let Some(s) = solve_s {
            self.solve_us.push(s * 1e6);
        }
        self.overhead_us
            .push((rtt_s - solve_s.unwrap_or(0.0)) * 1e6);
    }
}

/// The child processes of one run, killed (and reaped) when this is dropped.
struct Children(Vec<(String, Child)>);

impl Children {
    fn spawn(&mut self, name: &str, program: &Path, args: &[String]) -> Result<()> {
        tracing::debug!(name, program = %program.display(), ?args, "starting");
        let child = Command::new(program)
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("starting {name} ({})", program.display()))?;
        self.0.push((name.to_string(), child));
        Ok(())
    }

    /// An error naming the first child that has exited.
    fn check_running(&mut self) -> Result<()> {
        for (name, child) in &mut self.0 {
            if let Some(status) = child.try_wait().context("polling a child")? {
                bail!("{name} exited early ({status})");
            }
        }
        Ok(())
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        for (name, child) in &mut self.0 {
            if let Err(e) = child.kill() {
                tracing::debug!(name, error = %e, "killing (already gone?)");
            }
            let _ = child.wait();
        }
    }
}

fn free_port() -> Result<u16> {
    Ok(TcpListener::bind("127.0.0.1:0")
        .context("finding a free port")?
        .local_addr()?
        .port())
}

fn zenoh_set_args(set: &[String]) -> Vec<String> {
    set.iter()
        .flat_map(|kv| ["--zenoh-set".to_string(), kv.clone()])
        .collect()
}

fn echo_key(world: &str) -> String {
    format!("atoc/{world}/bench/echo")
}

/// The problem a `compute-node` started without a config solves: the built-in system file's
/// (hashed once, not per request).
static NODE_PROBLEM: LazyLock<u64> = LazyLock::new(|| {
    let (node, _): (atoc_compute_node::ComputeNodeConfig, _) =
        atoc_bus::system::load_service(None, "compute_node", atoc_bus::system::COMPUTE_NODE)
            .expect("the built-in system file parses (a test checks it)");
    node.problem_fingerprint()
});

/// A solve request like the agent's: the robot at rest, the target behind it and moving a
/// little from one request to the next, so that a warm start still takes iterations.
fn solve_request(
    id: u64,
    horizon: Horizon,
    warm: Option<Vec<f64>>,
    deadline: Duration,
) -> SolveRequest {
    let phase = id as f64;
    SolveRequest {
        request_id: id,
        robot: Id::new("bench").expect("a valid id"),
        stamp_ns: 0,
        horizon,
        state: [0.0; 9],
        target: [
            -0.5 + 0.2 * phase.sin(),
            0.2 + 0.2 * (0.7 * phase).cos(),
            3.0,
            0.2,
            0.1,
        ],
        warm_start: warm,
        deadline_ns: u64::try_from(deadline.as_nanos()).unwrap_or(u64::MAX),
        problem: *NODE_PROBLEM,
    }
}

/// One bare `get` with the bus's request settings (`Bus::query`'s); the time to the first
/// reply, if any.
async fn bare_get(bus: &Bus, key: &str, timeout: Duration) -> Result<Option<f64>> {
    let t0 = Instant::now();
    let replies = bus
        .session()
        .get(key)
        .consolidation(ConsolidationMode::None)
        .timeout(timeout)
        .await
        .map_err(anyhow::Error::from_boxed)?;
    let first =
        tokio::time::timeout(timeout + Duration::from_millis(50), replies.recv_async()).await;
    let rtt = t0.elapsed().as_secs_f64();
    Ok(match first {
        Ok(Ok(reply)) if reply.result().is_ok() => Some(rtt),
        _ => None,
    })
}

async fn wait_for_echo(bus: &Bus, key: &str, children: &mut Children) -> Result<()> {
    let t0 = Instant::now();
    loop {
        if bare_get(bus, key, Duration::from_millis(500))
            .await?
            .is_some()
        {
            return Ok(());
        }
        children.check_running()?;
        if t0.elapsed() > READY_TIMEOUT {
            bail!("the echo queryable did not answer within {READY_TIMEOUT:?}");
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn wait_for_node(bus: &Bus, node: &Id, children: &mut Children) -> Result<()> {
    let t0 = Instant::now();
    loop {
        let live = bus
            .live(Role::ComputeNode, Duration::from_millis(500))
            .await?;
        if live.contains(node) {
            return Ok(());
        }
        children.check_running()?;
        if t0.elapsed() > READY_TIMEOUT {
            bail!("the compute node was not live within {READY_TIMEOUT:?}");
        }
    }
}

/// What one row measures.
#[derive(Debug, Clone, Copy)]
enum Kind {
    Bare,
    Rejected,
    Solve(Horizon),
}

/// One row under way: its samples, its run of failures and (solves) the warm start.
struct RowRun {
    kind: Kind,
    done: usize,
    samples: Samples,
    streak: usize,
    warm: Option<Vec<f64>>,
}

/// One request of `row`'s kind; counted once the row's warm-up is over.
async fn measure_one(
    bus: &Bus,
    node: &Id,
    echo: &str,
    opts: &RemoteBenchOptions,
    row: &mut RowRun,
    children: &mut Children,
) -> Result<()> {
    if !opts.gap.is_zero() {
        tokio::time::sleep(opts.gap).await;
    }
    let id = row.done as u64;
    let timed = row.done >= opts.warmup;
    row.done += 1;
    // (round trip, solve time) of a reply of the expected kind.
    let sample = match row.kind {
        Kind::Bare => bare_get(bus, echo, opts.timeout)
            .await?
            .map(|rtt| (rtt, None)),
        Kind::Rejected => {
            let req = solve_request(id, REFUSED_HORIZON, None, opts.timeout);
            match atoc_agent::remote::request(bus, node.clone(), req, opts.timeout).await {
                RemoteAttempt::Replied {
                    reply,
                    round_trip_s,
                    ..
                } if matches!(reply.outcome, SolveOutcome::Rejected { .. }) => {
                    Some((round_trip_s, None))
                }
                other => {
                    tracing::debug!(?other, "unexpected answer to a refused request");
                    None
                }
            }
        }
        Kind::Solve(h) => {
            let req = solve_request(id, h, row.warm.take(), opts.timeout);
            match atoc_agent::remote::request(bus, node.clone(), req, opts.timeout).await {
                RemoteAttempt::Replied {
                    reply:
                        SolveReply {
                            outcome: SolveOutcome::Solved { inputs, status, .. },
                            ..
                        },
                    round_trip_s,
                    ..
                } => {
                    row.warm = Some(inputs);
                    Some((round_trip_s, Some(status.solve_time_s)))
                }
                other => {
                    tracing::debug!(?other, "a solve request not solved");
                    None
                }
            }
        }
    };
    match sample {
        Some((rtt, solve)) => {
            row.streak = 0;
            if timed {
                row.samples.push(rtt, solve);
            }
            Ok(())
        }
        None => row.samples.fail(children, &mut row.streak),
    }
}

/// The bench's own session and the echo show this certificate.
const OBSERVER: &str = "observer.bench";

/// Certificates for one run, in a directory removed with it.
struct Tls {
    dir: TempDir,
}

impl Tls {
    fn issue(keys: &Keys, node: &Id) -> Result<Self> {
        let dir = TempDir::new("atoc-bench-tls")?;
        let roster = crate::certs::Roster {
            keys: keys.clone(),
            principals: vec![
                atoc_protocol::Principal::ComputeNode {
                    node: node.clone(),
                    camera: Id::new("cam0").context("camera id")?,
                },
                OBSERVER.parse().context("observer")?,
            ],
            router_names: vec!["127.0.0.1".into()],
        };
        crate::certs::issue(dir.path(), &roster, crate::certs::today_days()?, 1)?;
        Ok(Self { dir })
    }

    fn args(&self, stem: &str) -> Vec<String> {
        crate::certs::flags(self.dir.path(), stem)
    }
}

/// A directory of this process, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(prefix: &str) -> Result<Self> {
        let d = std::env::temp_dir().join(format!("{prefix}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
        Ok(Self(d))
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Starts the children, measures every row, stops the children.
pub fn run(opts: &RemoteBenchOptions) -> Result<RemoteBenchReport> {
    opts.validate()?;
    let node_bin = opts.bin_dir.join("compute-node");
    ensure!(
        node_bin.exists(),
        "{} not found: build it next to atoc (`cargo build --release --workspace --bin atoc \
         --bin compute-node`)",
        node_bin.display()
    );
    let port = free_port()?;
    let world = format!("bench{}", std::process::id());
    let keys = Keys::new(&world).context("world id")?;
    let node = Id::new(NODE).context("node id")?;
    let tls = opts.tls.then(|| Tls::issue(&keys, &node)).transpose()?;
    let link = if tls.is_some() { "tls" } else { "tcp" };
    let endpoint = format!("{link}/127.0.0.1:{port}");
    let tls_args = |stem: &str| tls.as_ref().map_or_else(Vec::new, |t| t.args(stem));
    // A safety net if this process is killed outright: the router and the echo stop alone.
    let rows = 2 + opts.horizons.len();
    let per_request_s = 0.2 + opts.gap.as_secs_f64();
    let limit_s = 120.0 + (rows * (opts.warmup + opts.requests)) as f64 * per_request_s;
    let limit = format!("{limit_s:.0}");
    let set = zenoh_set_args(&opts.zenoh_set);
    let client = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = [
            "--mode",
            "client",
            "--connect",
            &endpoint,
            "--world",
            &world,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a.extend(set.iter().cloned());
        a
    };

    let mut children = Children(Vec::new());
    let mut router = vec!["router".to_string(), "--listen".into(), endpoint.clone()];
    router.extend([
        "--world".into(),
        world.clone(),
        "--run-for-s".into(),
        limit.clone(),
    ]);
    router.extend(set.iter().cloned());
    router.extend(tls_args("router"));
    children.spawn("atoc router", &opts.atoc, &router)?;
    let mut echo = vec!["bench".to_string(), "echo".into()];
    echo.extend(client(&["--run-for-s", &limit]));
    echo.extend(tls_args(OBSERVER));
    children.spawn("atoc bench echo", &opts.atoc, &echo)?;
    let mut node_args = client(&["--no-camera", "--workers", "1", "--node", NODE]);
    node_args.extend(tls_args(&format!("compute-node.{NODE}")));
    children.spawn("compute-node", &node_bin, &node_args)?;

    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    let report = rt.block_on(async {
        let [tls_ca, tls_cert, tls_key] = match &tls {
            Some(t) => crate::certs::files(t.dir.path(), OBSERVER).map(Some),
            None => [None, None, None],
        };
        let zargs = ZenohArgs {
            mode: Some(ZenohMode::Client),
            connect: vec![endpoint.clone()],
            set: opts.zenoh_set.clone(),
            tls_ca,
            tls_cert,
            tls_key,
            ..ZenohArgs::default()
        };
        let session = atoc_bus::open(zargs.to_zenoh_config()?)
            .await
            .context("opening the bench's zenoh session")?;
        let bus = Bus::new(session, keys, WireFormat::Postcard);
        let result = measure_all(&bus, &node, &world, opts, &mut children).await;
        if let Err(e) = atoc_bus::binary::close_bus(&bus).await {
            tracing::warn!(error = %e, "closing the bench session");
        }
        result
    });
    drop(children);
    report
}

async fn measure_all(
    bus: &Bus,
    node: &Id,
    world: &str,
    opts: &RemoteBenchOptions,
    children: &mut Children,
) -> Result<RemoteBenchReport> {
    let echo = echo_key(world);
    wait_for_echo(bus, &echo, children).await?;
    wait_for_node(bus, node, children).await?;
    let mut kinds = vec![Kind::Bare, Kind::Rejected];
    kinds.extend(
        opts.horizons
            .iter()
            .map(|&n| Kind::Solve(Horizon::try_from(n).expect("validated"))),
    );
    let mut runs: Vec<RowRun> = kinds
        .into_iter()
        .map(|kind| RowRun {
            kind,
            done: 0,
            samples: Samples::default(),
            streak: 0,
            warm: None,
        })
        .collect();
    // Blocks of every row in turn: a change of load on the machine shifts every row alike.
    let total = opts.warmup + opts.requests;
    let mut round = 0;
    while runs.iter().any(|r| r.done < total) {
        round += 1;
        tracing::debug!(round, "measuring a block of every row");
        for run in &mut runs {
            let n = BLOCK.min(total - run.done);
            for _ in 0..n {
                measure_one(bus, node, &echo, opts, run, children).await?;
            }
        }
        children.check_running()?;
    }
    let mut rows: Vec<Row> = runs
        .iter()
        .map(|r| match r.kind {
            Kind::Bare => Row::new("bare_get", None, &r.samples),
            Kind::Rejected => Row::new("rejected", None, &r.samples),
            Kind::Solve(h) => Row::new("solve", Some(h.steps()), &r.samples),
        })
        .collect();
    let floor = rows[0].rtt_p50_us;
    for r in &mut rows {
        r.overhead_over_floor_p50 = r.overhead_p50_us / floor;
    }
    Ok(RemoteBenchReport {
        rows,
        requests: opts.requests,
        zenoh_set: opts.zenoh_set.clone(),
        zenoh_runtime: std::env::var(atoc_bus::session::ZENOH_RUNTIME_ENV).ok(),
        gap_ms: opts.gap.as_secs_f64() * 1e3,
        tls: opts.tls,
    })
}

/// The text table.
pub fn table(report: &RemoteBenchReport) -> String {
    let f = |v: f64| format!("{v:.0}");
    let o = |v: Option<f64>| v.map_or("-".to_string(), f);
    let mut out = format!(
        "{:<9} {:>4} {:>7} {:>5} {:>8} {:>8} {:>9} {:>9} {:>8} {:>8} {:>7}\n",
        "what",
        "N",
        "samples",
        "fail",
        "rtt p50",
        "rtt p99",
        "solve p50",
        "solve p99",
        "ovh p50",
        "ovh p99",
        "ovh/flr"
    );
    for r in &report.rows {
        out.push_str(&format!(
            "{:<9} {:>4} {:>7} {:>5} {:>8} {:>8} {:>9} {:>9} {:>8} {:>8} {:>7.2}\n",
            r.what,
            r.horizon.map_or("-".to_string(), |n| n.to_string()),
            r.samples,
            r.failures,
            f(r.rtt_p50_us),
            f(r.rtt_p99_us),
            o(r.solve_p50_us),
            o(r.solve_p99_us),
            f(r.overhead_p50_us),
            f(r.overhead_p99_us),
            r.overhead_over_floor_p50
        ));
    }
    out
}

/// The hidden `atoc bench echo`: an empty queryable on `atoc/<world>/bench/echo`, answered
/// from zenoh's callback, until `run_for` has passed.
pub fn echo(zenoh: &ZenohArgs, world: &str, run_for: Duration) -> Result<()> {
    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    rt.block_on(async {
        let session = atoc_bus::open(zenoh.to_zenoh_config()?)
            .await
            .context("opening the echo's zenoh session")?;
        let key = echo_key(world);
        let reply_key = key.clone();
        let queryable = session
            .declare_queryable(key.as_str())
            .complete(true)
            .callback(move |query| {
                if let Err(e) = query
                    .reply(reply_key.as_str(), zenoh::bytes::ZBytes::new())
                    .wait()
                {
                    tracing::warn!(error = %e, "echo reply");
                }
            })
            .await
            .map_err(anyhow::Error::from_boxed)?;
        tracing::info!(%key, "echo serving");
        tokio::time::sleep(run_for).await;
        queryable
            .undeclare()
            .await
            .map_err(anyhow::Error::from_boxed)?;
        session.close().await.map_err(anyhow::Error::from_boxed)?;
        anyhow::Ok(())
    })
}
