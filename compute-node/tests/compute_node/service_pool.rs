//! The NMPC pool on an in-process Zenoh session (peer mode, no endpoints): solves equal a
//! direct solve, bad requests get Rejected replies and are counted, a flooded node answers
//! Busy, every query's reply stream ends (the Query is dropped after replying), the node's
//! liveliness token and load are visible, several nodes serve their own keys.

use std::future::{Future, IntoFuture};
use std::time::Duration;

use atoc_bus::{Bus, ZenohArgs};
use atoc_compute_node::{ComputeNodeConfig, NodeReport, run};
use atoc_control::DdrModel;
use atoc_nmpc::{DdrState, NmpcConfig, NmpcSolver, NoClock, TargetState, WarmStart};
use atoc_protocol::{
    Horizon, Id, Keys, Message, NodeLoad, Role, SolveOutcome, SolveReply, SolveRequest, WireFormat,
    decode_with_encoding, encode, encoding_for,
};
use tokio::sync::watch;
use tokio::task::JoinHandle;
use zenoh::query::ConsolidationMode;

const T: Duration = Duration::from_secs(20);

async fn within<F: Future>(what: &str, f: F) -> F::Output {
    tokio::time::timeout(T, f)
        .await
        .unwrap_or_else(|_| panic!("timed out: {what}"))
}

async fn bus(world: &str) -> Bus {
    let cfg = ZenohArgs::in_process().to_zenoh_config().unwrap();
    let session = within("open", atoc_bus::open(cfg)).await.unwrap();
    Bus::new(session, Keys::new(world).unwrap(), WireFormat::Postcard)
}

fn node_cfg(node: &str, workers: usize, capacity: usize) -> ComputeNodeConfig {
    ComputeNodeConfig {
        node: Id::new(node).unwrap(),
        workers: Some(workers),
        queue_capacity: capacity,
        enable_camera: false,
        load_rate_hz: 50.0,
        ..ComputeNodeConfig::default()
    }
}

struct Node {
    stop: watch::Sender<bool>,
    task: JoinHandle<Result<NodeReport, atoc_compute_node::ServiceError>>,
}

impl Node {
    async fn start(bus: &Bus, cfg: ComputeNodeConfig) -> Self {
        let id = cfg.node.clone();
        let (stop, rx) = watch::channel(false);
        let task = tokio::spawn(run(bus.clone(), cfg, rx));
        within("liveliness token", async {
            while !bus
                .live(Role::ComputeNode, Duration::from_millis(200))
                .await
                .unwrap()
                .contains(&id)
            {}
        })
        .await;
        Self { stop, task }
    }

    async fn stop(self) -> NodeReport {
        self.stop.send(true).unwrap();
        within("node stop", self.task).await.unwrap().unwrap()
    }
}

fn request(id: u64, horizon: u16) -> SolveRequest {
    SolveRequest {
        request_id: id,
        robot: Id::new("r1").unwrap(),
        stamp_ns: 0,
        horizon: Horizon::new(horizon).expect("a test horizon is ≥ 1"),
        state: [0.1, -0.2, 0.3, 0.0, 2.0, 0.0, 0.0, 1.5, 0.0],
        target: [-1.5, 0.3, 3.0, 0.2, 0.0],
        warm_start: None,
        deadline_ns: 10_000_000_000,
        problem: ComputeNodeConfig::default().problem_fingerprint(),
    }
}

/// A `get` with raw bytes: every reply until the stream ends (it ends only when the node
/// drops the query, long before zenoh's own 15 s timeout).
async fn raw_get(bus: &Bus, key: &str, payload: Option<Vec<u8>>, enc: &str) -> Vec<SolveReply> {
    let mut get = bus
        .session()
        .get(key)
        .consolidation(ConsolidationMode::None)
        .timeout(Duration::from_secs(15));
    if let Some(p) = payload {
        get = get.payload(p).encoding(enc.to_owned());
    }
    let replies = within("get", get.into_future()).await.unwrap();
    let mut out = Vec::new();
    within("the reply stream to end", async {
        while let Ok(reply) = replies.recv_async().await {
            let sample = reply.result().expect("an ok reply");
            let msg =
                decode_with_encoding(&sample.payload().to_bytes(), &sample.encoding().to_string())
                    .unwrap();
            match msg {
                Message::SolveReply(r) => out.push(r),
                other => panic!("{other:?}"),
            }
        }
    })
    .await;
    out
}

async fn get_msg(bus: &Bus, key: &str, msg: impl Into<Message>) -> SolveReply {
    let msg = msg.into();
    let enc = encoding_for(&msg, WireFormat::Postcard);
    let mut r = raw_get(bus, key, Some(encode(&msg, WireFormat::Postcard)), &enc).await;
    assert_eq!(r.len(), 1, "{r:?}");
    r.pop().unwrap()
}

fn direct(req: &SolveRequest) -> Vec<f64> {
    let mut s = NmpcSolver::new(DdrModel::thesis(), NmpcConfig::default()).unwrap();
    s.solve(
        &DdrState::from(req.state),
        &TargetState::from_array(req.target),
        usize::from(req.horizon),
        WarmStart::MultiStart,
        &NoClock,
    )
    .unwrap()
    .inputs
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn rejected(r: &SolveReply) -> &str {
    match &r.outcome {
        SolveOutcome::Rejected { reason } => reason,
        other => panic!("expected Rejected, got {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serves_solves_rejects_bad_requests_and_keeps_running() {
    let bus = bus("pool1").await;
    let node = Id::new("n1").unwrap();
    let key = bus.keys().nmpc_solve(&node);
    let mut loads = within("subscribe", bus.subscribe(&bus.keys().compute_load(&node)))
        .await
        .unwrap();
    let n = Node::start(&bus, node_cfg("n1", 2, 4)).await;

    // Through the bus's typed query, as the agent does.
    let good = request(7, 30);
    let reply = within("query", bus.query(&key, good.clone(), T))
        .await
        .unwrap()
        .expect("a reply");
    let Message::SolveReply(reply) = reply else {
        panic!("{reply:?}")
    };
    assert_eq!((reply.request_id, reply.node.as_str()), (7, "n1"));
    match reply.outcome {
        SolveOutcome::Solved { inputs, status, .. } => {
            assert_eq!(bits(&inputs), bits(&direct(&good)));
            assert!(status.solve_time_s > 0.0);
        }
        other => panic!("{other:?}"),
    }

    // Malformed bytes, NaN, horizon 0 and 201: each a Rejected reply, ids kept when readable.
    let garbage = raw_get(&bus, &key, Some(vec![1, 200, 3]), "application/postcard").await;
    assert_eq!(garbage.len(), 1);
    assert_eq!(garbage[0].request_id, 0);
    assert!(rejected(&garbage[0]).contains("undecodable"));
    let mut nan = request(8, 10);
    nan.target[0] = f64::NAN;
    assert!(rejected(&get_msg(&bus, &key, nan).await).contains("not finite"));
    // N = 0 cannot be built; on the wire it is undecodable, and the reason names the field.
    let json = String::from_utf8(encode(&Message::from(request(9, 1)), WireFormat::Json)).unwrap();
    let zero = json.replacen("\"horizon\":1,", "\"horizon\":0,", 1);
    let r0 = raw_get(&bus, &key, Some(zero.into_bytes()), "application/json").await;
    assert_eq!(r0.len(), 1);
    assert!(rejected(&r0[0]).contains("horizon"));
    let r201 = get_msg(&bus, &key, request(10, 201)).await;
    assert_eq!(r201.request_id, 10);
    assert!(rejected(&r201).contains("maximum 200"));
    let empty = raw_get(&bus, &key, None, "application/postcard").await;
    assert!(rejected(&empty[0]).contains("without payload"));

    // Still serving.
    let again = get_msg(&bus, &key, request(11, 12)).await;
    assert_eq!(again.request_id, 11);
    assert!(matches!(again.outcome, SolveOutcome::Solved { .. }));

    // The load shows the counts.
    let load: NodeLoad = within("a load with the counts", async {
        loop {
            let r = loads.recv().await.expect("load inbox open");
            let l = bus.expect::<NodeLoad>(&r.key, r.msg).unwrap();
            if l.rejected == 5 && l.solved == 2 {
                break l;
            }
        }
    })
    .await;
    assert_eq!(
        (load.workers, load.capacity, load.node.as_str()),
        (2, 4, "n1")
    );

    let report = n.stop().await;
    let pool = report.pool.expect("pool report");
    assert_eq!((pool.solved, pool.rejected, pool.busy), (2, 5, 0));
    assert!(report.camera.is_none());
    assert!(report.published >= 1 && report.publish_errors == 0);
    let live = within(
        "liveliness",
        bus.live(Role::ComputeNode, Duration::from_millis(300)),
    )
    .await
    .unwrap();
    assert!(!live.contains(&node), "token withdrawn at stop: {live:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flooded_node_answers_busy_and_every_query_gets_one_reply() {
    let bus = bus("pool2").await;
    let n = Node::start(&bus, node_cfg("n1", 1, 1)).await;
    let key = bus.keys().nmpc_solve(&Id::new("n1").unwrap());
    let sent = 12;
    let gets = (0..sent).map(|i| {
        let bus = bus.clone();
        let key = key.clone();
        async move { get_msg(&bus, &key, request(i, 200)).await }
    });
    let replies = within("flood", futures_join_all(gets)).await;
    let busy = replies
        .iter()
        .filter(|r| matches!(r.outcome, SolveOutcome::Busy { queue_len: 1 }))
        .count() as u64;
    let solved = replies
        .iter()
        .filter(|r| matches!(r.outcome, SolveOutcome::Solved { .. }))
        .count() as u64;
    assert!(
        busy >= 1,
        "capacity 1 + 1 worker cannot hold {sent} at once"
    );
    assert!(solved >= 1);
    assert_eq!(busy + solved, sent, "{replies:?}");
    let mut ids: Vec<_> = replies.iter().map(|r| r.request_id).collect();
    ids.sort();
    assert_eq!(ids, (0..sent).collect::<Vec<_>>());
    let pool = n.stop().await.pool.unwrap();
    assert_eq!((pool.busy, pool.solved, pool.rejected), (busy, solved, 0));
    assert_eq!(pool.per_horizon[0].horizon, 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_nodes_serve_their_own_keys() {
    let bus = bus("pool3").await;
    let a = Node::start(&bus, node_cfg("a", 1, 2)).await;
    let b = Node::start(&bus, node_cfg("b", 1, 2)).await;
    let live = within(
        "live",
        bus.live(Role::ComputeNode, Duration::from_millis(300)),
    )
    .await
    .unwrap();
    assert_eq!(live, vec![Id::new("a").unwrap(), Id::new("b").unwrap()]);
    for (node, id) in [("a", 1), ("b", 2), ("a", 3)] {
        let key = bus.keys().nmpc_solve(&Id::new(node).unwrap());
        let r = get_msg(&bus, &key, request(id, 10)).await;
        assert_eq!((r.node.as_str(), r.request_id), (node, id));
        assert!(matches!(r.outcome, SolveOutcome::Solved { .. }));
    }
    assert_eq!(a.stop().await.pool.unwrap().solved, 2);
    assert_eq!(b.stop().await.pool.unwrap().solved, 1);
}

/// `join_all` without the futures crate: spawn each and await in order.
async fn futures_join_all<F>(futs: impl Iterator<Item = F>) -> Vec<F::Output>
where
    F: Future + Send + 'static,
    F::Output: Send + 'static,
{
    let handles: Vec<_> = futs.map(tokio::spawn).collect();
    let mut out = Vec::with_capacity(handles.len());
    for h in handles {
        out.push(h.await.unwrap());
    }
    out
}

/// A node solves exactly the agent's problem: with the agent's (non-default) weights on both
/// sides the remote inputs equal an onboard solve's bit for bit, and a request for another
/// problem is refused with the reason and counted.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_node_solves_only_the_problem_the_agent_asked_for() {
    let bus = bus("svc-problem").await;
    let mut cfg = node_cfg("np", 1, 4);
    cfg.nmpc.weights.r_right = 0.1;
    cfg.nmpc.weights.r_left = 0.1;
    let node = Node::start(&bus, cfg.clone()).await;
    let key = bus.keys().nmpc_solve(&cfg.node);

    let mut req = request(1, 30);
    req.problem = cfg.problem_fingerprint();
    let reply = get_msg(&bus, &key, req.clone()).await;
    let SolveOutcome::Solved { inputs, .. } = reply.outcome else {
        panic!("{reply:?}")
    };
    let mut onboard = NmpcSolver::new(DdrModel::new(cfg.ddr).unwrap(), cfg.nmpc).unwrap();
    let want = onboard
        .solve(
            &DdrState::from(req.state),
            &TargetState::from_array(req.target),
            req.horizon.steps(),
            WarmStart::MultiStart,
            &NoClock,
        )
        .unwrap()
        .inputs;
    assert_eq!(bits(&inputs), bits(&want), "remote = onboard, bit for bit");
    assert_ne!(
        bits(&inputs),
        bits(&direct(&req)),
        "the weights matter: the default problem solves differently"
    );

    let other = request(2, 30); // the default problem's fingerprint
    assert_ne!(other.problem, req.problem);
    let r = get_msg(&bus, &key, other).await;
    assert_eq!(r.request_id, 2);
    assert!(rejected(&r).contains("fingerprint"), "{}", rejected(&r));

    let report = node.stop().await;
    let pool = report.pool.expect("a pool report");
    assert_eq!((pool.solved, pool.problem_mismatch), (1, 1));
}
