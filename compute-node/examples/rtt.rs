//! Where a remote solve's overhead goes: round trips on `nmpc/solve/<node>` and their pieces.
//!
//! Scenarios (`--scenario`):
//! - `router` (default): a zenoh router and a compute node as child processes (this example
//!   re-run with `--role`), every session a client of the router, as deployed. The node runs
//!   the pool behind an instrumented copy of the service's queryable and prints, when it
//!   stops, where its share of the time went: intake → reply (minus the solve), encoding, the
//!   reply's send and the final response's.
//! - `peer`: two peer sessions in this process over loopback TCP (no router).
//! - `inproc`: the node and the client share one session (no transport).
//!
//! Rows: a bare `get` answered from the queryable's callback (zenoh's floor, timed both to
//! the reply callback on zenoh's thread and to the waiting task), a request refused at
//! intake (no worker), and solves (round trip − the node's solve time).
//!
//! `cargo run --release -p atoc-compute-node --example rtt -- --samples 500 --horizon 10
//! [--scenario router|peer|inproc] [--zenoh-set KEY=JSON5]...`

use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use atoc_bus::{Bus, ZenohArgs, ZenohMode};
use atoc_compute_node::{ComputeNodeConfig, Pool, PoolConfig, run};
use atoc_protocol::{
    Horizon, Id, Keys, Message, Role, SolveOutcome, SolveReply, SolveRequest, WireFormat,
    encode_checked, encoding_for,
};
use clap::{Parser, ValueEnum};
use zenoh::Wait;
use zenoh::query::{ConsolidationMode, Query};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Scenario {
    Router,
    Peer,
    Inproc,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ChildRole {
    Router,
    Node,
}

#[derive(Debug, Parser)]
struct Args {
    #[arg(long, default_value_t = 500)]
    samples: usize,
    #[arg(long, default_value_t = 10)]
    horizon: u16,
    #[arg(long, value_enum, default_value = "router")]
    scenario: Scenario,
    /// Cold solves (no warm start): real solve times instead of a converged warm start.
    #[arg(long)]
    cold: bool,
    /// Zenoh settings for every session, KEY=JSON5 (the one variant without `--variant`).
    #[arg(long = "zenoh-set")]
    zenoh_set: Vec<String>,
    /// A configuration to compare, `NAME [express] [KEY=JSON5]...` (space-separated);
    /// repeatable. All run at once and are measured in interleaved blocks.
    #[arg(long)]
    variant: Vec<Variant>,
    /// Requests of each kind per block.
    #[arg(long, default_value_t = 20)]
    block: usize,
    /// Idle time before each request [ms] (the agent asks once a control period).
    #[arg(long, default_value_t = 0.0)]
    gap_ms: f64,
    /// Internal: run as this child of the `router` scenario.
    #[arg(long, value_enum, hide = true)]
    role: Option<ChildRole>,
    #[arg(long, hide = true)]
    port: Option<u16>,
}

const WORLD: &str = "rtt";

/// `--gap-ms`, read by every request loop.
static GAP: std::sync::OnceLock<Duration> = std::sync::OnceLock::new();

async fn gap() {
    if let Some(g) = GAP.get().filter(|g| !g.is_zero()) {
        tokio::time::sleep(*g).await;
    }
}

fn echo_key() -> String {
    format!("atoc/{WORLD}/bench/echo")
}

/// The problem of [`ComputeNodeConfig::default`], hashed once rather than per request.
static PROBLEM: std::sync::LazyLock<u64> =
    std::sync::LazyLock::new(|| ComputeNodeConfig::default().problem_fingerprint());

fn request(id: u64, horizon: u16, warm: Option<Vec<f64>>) -> SolveRequest {
    SolveRequest {
        request_id: id,
        robot: Id::new("r1").expect("id"),
        stamp_ns: 0,
        horizon: Horizon::new(horizon).expect("horizon ≥ 1"),
        state: [0.0; 9],
        target: [-0.5, 0.2, 3.0, 0.2, 0.1], // behind the robot: a few iterations
        warm_start: warm,
        deadline_ns: 1_000_000_000,
        problem: *PROBLEM,
    }
}

fn quantiles(name: &str, mut v: Vec<f64>) {
    if v.is_empty() {
        println!("  {name:<28} no samples");
        return;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize] * 1e6;
    println!(
        "  {name:<28} p50 {:7.1} µs  p10 {:7.1}  p90 {:7.1}  p99 {:7.1}  max {:8.1}",
        q(0.5),
        q(0.1),
        q(0.9),
        q(0.99),
        q(1.0)
    );
}

/// A bare get: (time to the reply callback, time to the waiting task), or `None`.
async fn bare_get(
    session: &zenoh::Session,
    express: bool,
    t_out: Duration,
) -> anyhow::Result<Option<(f64, f64)>> {
    let (tx, rx) = tokio::sync::oneshot::channel::<Instant>();
    let tx = Mutex::new(Some(tx));
    let t0 = Instant::now();
    session
        .get(echo_key())
        .consolidation(ConsolidationMode::None)
        .express(express)
        .timeout(t_out)
        .callback(move |reply| {
            let at = Instant::now();
            if reply.result().is_ok()
                && let Some(tx) = tx.lock().expect("lock").take()
            {
                let _ = tx.send(at);
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)?;
    let Ok(Ok(at)) = tokio::time::timeout(t_out, rx).await else {
        return Ok(None);
    };
    let woke = t0.elapsed().as_secs_f64();
    Ok(Some(((at - t0).as_secs_f64(), woke)))
}

/// One configuration measured: its zenoh settings and whether requests go express.
#[derive(Debug, Clone)]
struct Variant {
    name: String,
    express: bool,
    set: Vec<String>,
}

impl std::str::FromStr for Variant {
    type Err = String;
    /// `NAME [express] [KEY=JSON5]...`, space-separated.
    fn from_str(s: &str) -> Result<Self, String> {
        let mut it = s.split_whitespace();
        let name = it.next().ok_or("an empty variant")?.to_string();
        let mut v = Variant {
            name,
            express: false,
            set: Vec::new(),
        };
        for tok in it {
            match tok {
                "express" => v.express = true,
                kv if kv.contains('=') => v.set.push(kv.to_string()),
                other => return Err(format!("unknown variant token {other:?}")),
            }
        }
        Ok(v)
    }
}

#[derive(Default)]
struct Rows {
    cb: Vec<f64>,
    task: Vec<f64>,
    rejected: Vec<f64>,
    solve: Vec<f64>,
    overhead: Vec<f64>,
}

/// A solve request as the bus sends it, with the variant's express flag: (rtt, reply).
async fn query(
    session: &zenoh::Session,
    key: &str,
    req: SolveRequest,
    express: bool,
    t_out: Duration,
) -> anyhow::Result<(f64, SolveReply)> {
    let msg = Message::from(req);
    let bytes = encode_checked(&msg, WireFormat::Postcard)?;
    let t0 = Instant::now();
    let replies = session
        .get(key)
        .payload(bytes)
        .encoding(encoding_for(&msg, WireFormat::Postcard))
        .consolidation(ConsolidationMode::None)
        .express(express)
        .timeout(t_out)
        .await
        .map_err(anyhow::Error::from_boxed)?;
    let reply = tokio::time::timeout(t_out, replies.recv_async())
        .await
        .context("no reply")?
        .map_err(anyhow::Error::from_boxed)?;
    let sample = reply
        .result()
        .map_err(|e| anyhow::anyhow!("error reply {e:?}"))?;
    let decoded = atoc_protocol::decode_with_encoding(
        &sample.payload().to_bytes(),
        &sample.encoding().to_string(),
    )?;
    let rtt = t0.elapsed().as_secs_f64();
    let Message::SolveReply(r) = decoded else {
        bail!("not a SolveReply");
    };
    Ok((rtt, r))
}

/// `n` requests of each kind on one setup, appended to `rows` when `keep`.
#[allow(clippy::too_many_arguments)]
async fn block(
    session: &zenoh::Session,
    key: &str,
    v: &Variant,
    n: usize,
    horizon: u16,
    cold: bool,
    keep: bool,
    rows: &mut Rows,
    warm: &mut Option<Vec<f64>>,
) -> anyhow::Result<()> {
    let t_out = Duration::from_secs(2);
    for _ in 0..n {
        gap().await;
        let Some((c, t)) = bare_get(session, v.express, t_out).await? else {
            bail!("no reply to a bare get");
        };
        if keep {
            rows.cb.push(c);
            rows.task.push(t);
        }
    }
    for i in 0..n {
        gap().await;
        let (rtt, r) = query(
            session,
            key,
            request(i as u64, 10_000, None),
            v.express,
            t_out,
        )
        .await?;
        if !matches!(r.outcome, SolveOutcome::Rejected { .. }) {
            bail!("a refused request: {:?}", r.outcome);
        }
        if keep {
            rows.rejected.push(rtt);
        }
    }
    for i in 0..n {
        gap().await;
        let req = request(i as u64, horizon, warm.take());
        let (rtt, r) = query(session, key, req, v.express, t_out).await?;
        let SolveOutcome::Solved { status, inputs, .. } = r.outcome else {
            bail!("a solve request: {:?}", r.outcome);
        };
        *warm = (!cold).then_some(inputs);
        if keep {
            rows.overhead.push(rtt - status.solve_time_s);
            rows.solve.push(status.solve_time_s);
        }
    }
    Ok(())
}

fn print_rows(r: Rows) {
    quantiles("bare get → reply callback", r.cb);
    quantiles("bare get → waiting task", r.task);
    quantiles("refused at intake", r.rejected);
    quantiles("solve (node)", r.solve);
    quantiles("solve: rtt − solve", r.overhead);
}

fn zargs(mode: ZenohMode, set: &[String]) -> ZenohArgs {
    ZenohArgs {
        mode: Some(mode),
        set: set.to_vec(),
        ..ZenohArgs::default()
    }
}

fn node_config() -> ComputeNodeConfig {
    ComputeNodeConfig {
        workers: Some(1),
        enable_camera: false,
        ..ComputeNodeConfig::default()
    }
}

async fn start_node(bus: Bus) -> anyhow::Result<tokio::sync::watch::Sender<bool>> {
    let (tx, rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        if let Err(e) = run(bus, node_config(), rx).await {
            eprintln!("node: {e}");
        }
    });
    Ok(tx)
}

async fn declare_echo(session: &zenoh::Session) -> anyhow::Result<zenoh::query::Queryable<()>> {
    let key = echo_key();
    let reply_key = key.clone();
    session
        .declare_queryable(key)
        .complete(true)
        .callback(move |q: Query| {
            // The reply inherits the query's QoS (express included).
            let _ = q
                .reply(reply_key.as_str(), zenoh::bytes::ZBytes::new())
                .wait();
        })
        .await
        .map_err(anyhow::Error::from_boxed)
}

async fn wait_live(client: &Bus, node: &Id) -> anyhow::Result<()> {
    let t0 = Instant::now();
    while !client
        .live(Role::ComputeNode, Duration::from_millis(200))
        .await?
        .contains(node)
    {
        if t0.elapsed() > Duration::from_secs(20) {
            bail!("node not live");
        }
    }
    Ok(())
}

/// Times of one reply in the instrumented node, seconds.
#[derive(Default)]
struct NodeTimes {
    /// Callback entry → reply callback entry, minus the solve: decode, queue, wake-up.
    handoff: Vec<f64>,
    encode: Vec<f64>,
    reply: Vec<f64>,
    drop: Vec<f64>,
}

/// A pool whose jobs carry their query and arrival time.
type TimedPool = Pool<(Query, Instant)>;

/// The service's queryable with timing around each step; one worker.
fn instrumented_pool(
    session: &zenoh::Session,
    key: String,
    times: Arc<Mutex<NodeTimes>>,
) -> anyhow::Result<(Arc<TimedPool>, zenoh::query::Queryable<()>)> {
    let cfg = node_config();
    let pool_cfg = PoolConfig::from_service(&cfg, WireFormat::Postcard);
    let reply_key = key.clone();
    let pool = Arc::new(Pool::new(
        pool_cfg,
        move |(q, received): (Query, Instant), format, reply: SolveReply| {
            let t_enter = Instant::now();
            let solve = match &reply.outcome {
                SolveOutcome::Solved { status, .. } => status.solve_time_s,
                _ => 0.0,
            };
            let msg = Message::from(reply);
            let bytes = encode_checked(&msg, format).expect("a valid reply");
            let t_enc = Instant::now();
            let _ = q
                .reply(reply_key.as_str(), bytes)
                .encoding(encoding_for(&msg, format))
                .wait();
            let t_sent = Instant::now();
            drop(q);
            let t_dropped = Instant::now();
            let mut t = times.lock().expect("lock");
            t.handoff.push((t_enter - received).as_secs_f64() - solve);
            t.encode.push((t_enc - t_enter).as_secs_f64());
            t.reply.push((t_sent - t_enc).as_secs_f64());
            t.drop.push((t_dropped - t_sent).as_secs_f64());
        },
    )?);
    let intake = pool.clone();
    let queryable = session
        .declare_queryable(key)
        .complete(true)
        .callback(move |query: Query| {
            let received = Instant::now();
            let payload = query.payload().map(|p| p.to_bytes().into_owned());
            let encoding = query.encoding().map(|e| e.to_string());
            let received_s = intake.now_s();
            intake.offer(
                (query, received),
                payload.as_deref(),
                encoding.as_deref(),
                received_s,
            );
        })
        .wait()
        .map_err(anyhow::Error::from_boxed)?;
    Ok((pool, queryable))
}

/// Blocks until stdin closes (the parent is done or gone).
fn wait_for_stdin_eof() {
    let mut buf = [0u8; 64];
    let mut stdin = std::io::stdin();
    while matches!(stdin.read(&mut buf), Ok(n) if n > 0) {}
}

async fn child(role: ChildRole, port: u16, v: &Variant) -> anyhow::Result<()> {
    let set = &v.set;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    match role {
        ChildRole::Router => {
            let mut a = zargs(ZenohMode::Router, set);
            a.listen = vec![endpoint];
            let s = atoc_bus::open(a.to_zenoh_config()?).await?;
            tokio::task::spawn_blocking(wait_for_stdin_eof).await?;
            s.close().await.map_err(anyhow::Error::from_boxed)?;
        }
        ChildRole::Node => {
            let mut a = zargs(ZenohMode::Client, set);
            a.connect = vec![endpoint];
            let s = atoc_bus::open(a.to_zenoh_config()?).await?;
            let keys = Keys::new(WORLD)?;
            let node = Id::new("node0")?;
            let _echo = declare_echo(&s).await?;
            let times = Arc::new(Mutex::new(NodeTimes::default()));
            let (pool, _q) = instrumented_pool(&s, keys.nmpc_solve(&node), times.clone())?;
            let _token = s
                .liveliness()
                .declare_token(keys.alive(Role::ComputeNode, &node))
                .await
                .map_err(anyhow::Error::from_boxed)?;
            tokio::task::spawn_blocking(wait_for_stdin_eof).await?;
            pool.shutdown();
            let t = std::mem::take(&mut *times.lock().expect("lock"));
            println!("{} node (every reply, refused ones included):", v.name);
            quantiles("intake → reply fn − solve", t.handoff);
            quantiles("encode reply", t.encode);
            quantiles("reply().wait()", t.reply);
            quantiles("drop(query)", t.drop);
            s.close().await.map_err(anyhow::Error::from_boxed)?;
        }
    }
    Ok(())
}

/// The children of the router scenario; their stdin closes (and they stop) when dropped.
struct Children(Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            drop(c.stdin.take());
        }
        let t0 = Instant::now();
        for c in &mut self.0 {
            while t0.elapsed() < Duration::from_secs(5) {
                if matches!(c.try_wait(), Ok(Some(_))) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn spawn_child(role: &str, port: u16, v: &Variant) -> anyhow::Result<Child> {
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args(["--role", role, "--port", &port.to_string()]);
    let mut spec = v.name.clone();
    if v.express {
        spec.push_str(" express");
    }
    for kv in &v.set {
        spec.push(' ');
        spec.push_str(kv);
    }
    cmd.args(["--variant", &spec]);
    cmd.stdin(Stdio::piped())
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .with_context(|| format!("starting the {role}"))
}

/// One running configuration: the client's session and what keeps the node alive.
struct Setup {
    variant: Variant,
    client: zenoh::Session,
    key: String,
    /// Sessions and node of the in-process scenarios.
    others: Vec<zenoh::Session>,
    stop: Option<tokio::sync::watch::Sender<bool>>,
    _keep: Vec<Box<dyn std::any::Any + Send>>,
    children: Children,
}

impl Setup {
    async fn start(scenario: Scenario, v: Variant) -> anyhow::Result<Self> {
        let port = std::net::TcpListener::bind("127.0.0.1:0")?
            .local_addr()?
            .port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let keys = Keys::new(WORLD)?;
        let node = Id::new("node0")?;
        let key = keys.nmpc_solve(&node);
        let mut children = Children(Vec::new());
        let mut others = Vec::new();
        let mut keep: Vec<Box<dyn std::any::Any + Send>> = Vec::new();
        let mut stop = None;
        let client = match scenario {
            Scenario::Router => {
                children.0.push(spawn_child("router", port, &v)?);
                children.0.push(spawn_child("node", port, &v)?);
                let mut a = zargs(ZenohMode::Client, &v.set);
                a.connect = vec![endpoint];
                atoc_bus::open(a.to_zenoh_config()?).await?
            }
            Scenario::Peer => {
                let mut node_args = zargs(ZenohMode::Peer, &v.set);
                node_args.listen = vec![endpoint.clone()];
                let mut client_args = zargs(ZenohMode::Peer, &v.set);
                client_args.connect = vec![endpoint];
                client_args.set.push("listen/endpoints=[]".into());
                let s_node = atoc_bus::open(node_args.to_zenoh_config()?).await?;
                let client = atoc_bus::open(client_args.to_zenoh_config()?).await?;
                keep.push(Box::new(declare_echo(&s_node).await?));
                let bus = Bus::new(s_node.clone(), keys.clone(), WireFormat::Postcard);
                stop = Some(start_node(bus).await?);
                others.push(s_node);
                client
            }
            Scenario::Inproc => {
                let mut a = ZenohArgs::in_process();
                a.set = v.set.clone();
                let client = atoc_bus::open(a.to_zenoh_config()?).await?;
                keep.push(Box::new(declare_echo(&client).await?));
                let bus = Bus::new(client.clone(), keys.clone(), WireFormat::Postcard);
                stop = Some(start_node(bus).await?);
                client
            }
        };
        let setup = Setup {
            variant: v,
            client,
            key,
            others,
            stop,
            _keep: keep,
            children,
        };
        let bus = Bus::new(setup.client.clone(), keys, WireFormat::Postcard);
        wait_live(&bus, &node).await?;
        Ok(setup)
    }

    async fn stop(mut self) -> anyhow::Result<()> {
        if let Some(stop) = self.stop.take() {
            stop.send(true)?;
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
        self._keep.clear();
        self.client
            .close()
            .await
            .map_err(anyhow::Error::from_boxed)?;
        for s in self.others.drain(..) {
            s.close().await.map_err(anyhow::Error::from_boxed)?;
        }
        drop(self.children); // the node prints its times as it stops
        Ok(())
    }
}

fn main() -> anyhow::Result<()> {
    // The services' zenoh thread layout unless ZENOH_RUNTIME is set (children inherit it).
    atoc_bus::binary::block_on_main(run_main())
}

async fn run_main() -> anyhow::Result<()> {
    atoc_bus::binary::init_tracing(None, atoc_bus::binary::LogFormat::Text)
        .map_err(anyhow::Error::msg)?;
    let args = Args::parse();
    let _ = GAP.set(Duration::from_secs_f64(args.gap_ms.max(0.0) / 1e3));
    let mut variants = args.variant.clone();
    if variants.is_empty() {
        variants.push(Variant {
            name: "default".into(),
            express: false,
            set: args.zenoh_set.clone(),
        });
    }
    if let Some(role) = args.role {
        let v = variants.into_iter().next().expect("one variant");
        return child(role, args.port.context("--port")?, &v).await;
    }
    println!(
        "{:?}: {} samples a row, N = {}, {}, postcard, 1 worker; blocks of {} interleaved",
        args.scenario,
        args.samples,
        args.horizon,
        if args.cold { "cold" } else { "warm" },
        args.block
    );
    let mut setups = Vec::new();
    for v in variants {
        setups.push(Setup::start(args.scenario, v).await?);
    }
    let mut rows: Vec<Rows> = setups.iter().map(|_| Rows::default()).collect();
    let mut warm: Vec<Option<Vec<f64>>> = setups.iter().map(|_| None).collect();
    let rounds = args.samples.div_ceil(args.block);
    for round in 0..=rounds {
        for (i, s) in setups.iter().enumerate() {
            let keep = round > 0; // round 0 warms up
            block(
                &s.client,
                &s.key,
                &s.variant,
                args.block,
                args.horizon,
                args.cold,
                keep,
                &mut rows[i],
                &mut warm[i],
            )
            .await?;
        }
    }
    for (s, r) in setups.iter().zip(rows) {
        println!(
            "{} (express: {}, settings {:?}):",
            s.variant.name, s.variant.express, s.variant.set
        );
        print_rows(r);
    }
    for s in setups {
        s.stop().await?;
    }
    Ok(())
}
