//! Round-trip overhead of a remote solve: the wall time of a `get` on `nmpc/solve/<node>`
//! minus the solve time the node reports, in-process (one session) and over loopback TCP
//! (two peer sessions, explicit endpoints, no scouting). Also the round trip of a request the
//! node rejects at intake (horizon 0: no worker involved).
//!
//! `cargo run --release -p atoc-compute-node --example rtt -- [samples] [horizon] [port]`
//! (default 500 samples, N = 10, a free port).

use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use atoc_bus::{Bus, ZenohArgs, ZenohMode};
use atoc_compute_node::{ServiceConfig, run};
use atoc_protocol::{Id, Keys, Message, Role, SolveOutcome, SolveRequest, WireFormat};
use zenoh::query::ConsolidationMode;

fn request(id: u64, horizon: u16) -> SolveRequest {
    SolveRequest {
        request_id: id,
        robot: Id::new("r1").expect("id"),
        stamp_ns: 0,
        horizon,
        state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        target: [-0.5, 0.2, 3.0, 0.2, 0.1], // behind the robot: a few iterations
        warm_start: None,
        deadline_ns: 1_000_000_000,
    }
}

fn quantiles(mut v: Vec<f64>) -> String {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize] * 1e6;
    format!(
        "median {:7.1} µs  p10 {:7.1}  p90 {:7.1}  max {:8.1}",
        q(0.5),
        q(0.1),
        q(0.9),
        q(1.0)
    )
}

async fn measure(client: &Bus, node: &Id, samples: usize, horizon: u16) -> anyhow::Result<()> {
    let key = client.keys().nmpc_solve(node);
    let t_out = Duration::from_secs(2);
    let (mut overhead, mut solve, mut rejected) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..(samples + samples / 10) as u64 {
        let warm = i < (samples / 10) as u64; // discarded warm-up
        let t0 = Instant::now();
        let reply = client.query(&key, request(i, horizon), t_out).await?;
        let rtt = t0.elapsed().as_secs_f64();
        let Some(Message::SolveReply(r)) = reply else {
            bail!("no reply to request {i}");
        };
        let SolveOutcome::Solved { status, .. } = r.outcome else {
            bail!("request {i}: {:?}", r.outcome);
        };
        // A horizon-0 request is rejected at intake: transport + codec only.
        let mut bad = request(i, 1);
        bad.horizon = 0;
        let bytes = atoc_protocol::encode(&Message::from(bad.clone()), WireFormat::Postcard);
        let t1 = Instant::now();
        let replies = client
            .session()
            .get(key.as_str())
            .payload(bytes)
            .encoding(atoc_protocol::encoding_for(
                &Message::from(bad),
                WireFormat::Postcard,
            ))
            .consolidation(ConsolidationMode::None)
            .timeout(t_out)
            .await
            .map_err(anyhow::Error::from_boxed)?;
        let first = replies
            .recv_async()
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("a rejected reply")?;
        let rej = t1.elapsed().as_secs_f64();
        drop(first);
        if !warm {
            overhead.push(rtt - status.solve_time_s);
            solve.push(status.solve_time_s);
            rejected.push(rej);
        }
    }
    println!("  solve (node)        {}", quantiles(solve));
    println!("  rtt − solve         {}", quantiles(overhead));
    println!("  rejected round trip {}", quantiles(rejected));
    Ok(())
}

async fn start_node(bus: Bus) -> anyhow::Result<tokio::sync::watch::Sender<bool>> {
    let cfg = ServiceConfig {
        workers: Some(1),
        enable_camera: false,
        ..ServiceConfig::default()
    };
    let (tx, rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        if let Err(e) = run(bus, cfg, rx).await {
            eprintln!("node: {e}");
        }
    });
    Ok(tx)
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

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    atoc_bus::binary::init_tracing();
    let args: Vec<String> = std::env::args().collect();
    let samples: usize = args.get(1).map_or(Ok(500), |s| s.parse())?;
    let horizon: u16 = args.get(2).map_or(Ok(10), |s| s.parse())?;
    let port: u16 = match args.get(3) {
        Some(p) => p.parse()?,
        None => std::net::TcpListener::bind("127.0.0.1:0")?
            .local_addr()?
            .port(),
    };
    let keys = Keys::new("rtt")?;
    let node = Id::new("node0")?;
    println!("{samples} samples, N = {horizon}, postcard, 1 worker");

    // Loopback TCP: two peers, the node listening, the client connecting.
    let endpoint = format!("tcp/127.0.0.1:{port}");
    // Not `..ZenohArgs::in_process()`: its `listen/endpoints=[]` override would win.
    let node_args = ZenohArgs {
        mode: Some(ZenohMode::Peer),
        listen: vec![endpoint.clone()],
        ..ZenohArgs::default()
    };
    let client_args = ZenohArgs {
        mode: Some(ZenohMode::Peer),
        connect: vec![endpoint],
        set: vec!["listen/endpoints=[]".into()],
        ..ZenohArgs::default()
    };
    let s_node = atoc_bus::open(node_args.to_zenoh_config()?).await?;
    let s_client = atoc_bus::open(client_args.to_zenoh_config()?).await?;
    let t0 = Instant::now();
    while s_client.info().peers_zid().await.count() == 0 {
        if t0.elapsed() > Duration::from_secs(20) {
            bail!("the client did not connect to {port}");
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let node_bus = Bus::new(s_node.clone(), keys.clone(), WireFormat::Postcard);
    let client = Bus::new(s_client.clone(), keys.clone(), WireFormat::Postcard);
    let stop = start_node(node_bus).await?;
    wait_live(&client, &node).await?;
    println!("loopback TCP (two peer sessions):");
    measure(&client, &node, samples, horizon).await?;
    stop.send(true)?;
    tokio::time::sleep(Duration::from_millis(200)).await;
    s_client.close().await.map_err(anyhow::Error::from_boxed)?;
    s_node.close().await.map_err(anyhow::Error::from_boxed)?;
    // In-process: the node and the client share one session.
    let session = atoc_bus::open(ZenohArgs::in_process().to_zenoh_config()?).await?;
    let bus = Bus::new(session.clone(), keys.clone(), WireFormat::Postcard);
    let stop = start_node(bus.clone()).await?;
    wait_live(&bus, &node).await?;
    println!("in-process (one session):");
    measure(&bus, &node, samples, horizon).await?;
    stop.send(true)?;
    tokio::time::sleep(Duration::from_millis(200)).await;
    session.close().await.map_err(anyhow::Error::from_boxed)?;

    Ok(())
}
