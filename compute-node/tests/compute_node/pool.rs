//! The worker pool without any network: replies equal a direct solve bit for bit, a full
//! queue answers Busy at once, bad requests are Rejected (and counted), queued requests past
//! their deadline expire unsolved, a budget reaches the solver, shutdown answers what waits.

use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use atoc_compute_node::pool::{BudgetClock, Job, Pool, PoolConfig, SharedClock};
use atoc_control::{DdrModel, DdrParams};
use atoc_nmpc::{Clock, DdrState, NmpcConfig, NmpcSolver, NoClock, TargetState, WarmStart};
use atoc_protocol::{
    ClockTick, Horizon, Id, Message, SolveExit, SolveOutcome, SolveReply, SolveRequest, WireFormat,
    encode, encoding_for,
};

const WAIT: Duration = Duration::from_secs(30);

fn config(workers: usize, capacity: usize) -> PoolConfig {
    PoolConfig {
        node: Id::new("n1").unwrap(),
        workers,
        capacity,
        nmpc: NmpcConfig::default(),
        ddr: DdrParams::thesis(),
        format: WireFormat::Postcard,
    }
}

fn request(id: u64, horizon: u16) -> SolveRequest {
    SolveRequest {
        request_id: id,
        robot: Id::new("r1").unwrap(),
        stamp_ns: 40_000_000 * id,
        horizon: Horizon::new(horizon).expect("a test horizon is ≥ 1"),
        state: [0.1, -0.2, 0.3, 0.0, 2.0, 0.0, 0.0, 1.5, 0.0],
        target: [1.0, 0.5, 0.4, 0.25, 0.1],
        warm_start: None,
        deadline_ns: 10_000_000_000,
        problem: NmpcConfig::default().problem_fingerprint(&DdrParams::thesis()),
    }
}

type Replies = Receiver<(u64, WireFormat, SolveReply)>;

/// A pool whose replies come out of a channel; the reply to a job with context `gated`
/// waits for one `()` on the gate first (so the worker stays busy as long as the test wants).
fn pool_with_gate(cfg: PoolConfig, gated: Option<u64>) -> (Pool<u64>, Replies, Sender<()>) {
    pool_on_clock(cfg, gated, Arc::new(atoc_bus::MonotonicClock::new()))
}

/// A clock that moves only when the test says so.
#[derive(Default)]
struct ManualClock(AtomicU64);

impl ManualClock {
    fn advance_s(&self, dt_s: f64) {
        self.0.fetch_add((dt_s * 1e9) as u64, Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now_s(&self) -> f64 {
        self.0.load(Ordering::SeqCst) as f64 * 1e-9
    }
}

/// [`pool_with_gate`] timing on `clock`.
fn pool_on_clock(
    cfg: PoolConfig,
    gated: Option<u64>,
    clock: SharedClock,
) -> (Pool<u64>, Replies, Sender<()>) {
    let (tx, rx) = channel();
    let (gate_tx, gate_rx) = channel::<()>();
    let gate = Mutex::new(gate_rx);
    let tx = Mutex::new(tx);
    let pool = Pool::with_clock(cfg, clock, move |ctx: u64, format, reply| {
        if Some(ctx) == gated {
            let _ = gate.lock().unwrap().recv_timeout(WAIT);
        }
        let _ = tx.lock().unwrap().send((ctx, format, reply));
    })
    .unwrap();
    (pool, rx, gate_tx)
}

fn job(pool: &Pool<u64>, ctx: u64, request: SolveRequest) -> Job<u64> {
    Job {
        request,
        received_s: pool.now_s(),
        format: WireFormat::Postcard,
        ctx,
    }
}

fn postcard(msg: impl Into<Message>) -> (Vec<u8>, String) {
    let msg = msg.into();
    (
        encode(&msg, WireFormat::Postcard),
        encoding_for(&msg, WireFormat::Postcard),
    )
}

fn offer(pool: &Pool<u64>, ctx: u64, msg: impl Into<Message>) {
    let (bytes, enc) = postcard(msg);
    pool.offer(ctx, Some(&bytes), Some(&enc), pool.now_s());
}

fn recv(rx: &Replies) -> (u64, WireFormat, SolveReply) {
    rx.recv_timeout(WAIT).expect("a reply")
}

/// Polls `f` until true (the worker picking a job up happens on another thread).
fn until(mut f: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !f() {
        assert!(t0.elapsed() < WAIT, "condition not reached");
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn direct(req: &SolveRequest) -> atoc_nmpc::Solution {
    let mut solver = NmpcSolver::new(DdrModel::thesis(), NmpcConfig::default()).unwrap();
    let warm = match &req.warm_start {
        Some(w) => WarmStart::Sequence(w),
        None => WarmStart::MultiStart,
    };
    solver
        .solve(
            &DdrState::from(req.state),
            &TargetState::from_array(req.target),
            usize::from(req.horizon),
            warm,
            &NoClock,
        )
        .unwrap()
}

#[test]
fn replies_equal_a_direct_solve_bit_for_bit() {
    let (pool, rx, _gate) = pool_with_gate(config(2, 8), None);
    let mut cold = request(1, 30);
    cold.target = [-1.5, 0.3, 3.0, 0.2, 0.0];
    let mut warm = request(2, 12);
    warm.warm_start = Some((0..24).map(|i| 3.0 - 0.25 * i as f64).collect());
    let mut no_deadline = request(3, 7);
    no_deadline.deadline_ns = 0;
    no_deadline.target = [-0.8, -0.6, -2.0, 0.1, -0.2];
    let reqs = [cold, warm, no_deadline];
    for (i, r) in reqs.iter().enumerate() {
        offer(&pool, i as u64, r.clone());
    }
    let mut got: Vec<_> = (0..reqs.len()).map(|_| recv(&rx)).collect();
    got.sort_by_key(|(ctx, _, _)| *ctx);
    for ((ctx, format, reply), req) in got.into_iter().zip(&reqs) {
        assert_eq!(format, WireFormat::Postcard);
        assert_eq!(reply.request_id, req.request_id, "ctx {ctx}");
        assert_eq!(reply.node, "n1");
        let want = direct(req);
        assert!(
            want.status.iterations > 0,
            "request {}: trivial",
            req.request_id
        );
        let SolveOutcome::Solved {
            inputs,
            cost,
            status,
        } = reply.outcome
        else {
            panic!("not solved: {:?}", reply.outcome)
        };
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&inputs),
            bits(&want.inputs),
            "request {}",
            req.request_id
        );
        assert_eq!(cost.to_bits(), want.status.cost.to_bits());
        assert_eq!(status.iterations, want.status.iterations);
        assert_eq!(
            status.residual.to_bits(),
            want.status.projected_gradient_inf.to_bits()
        );
        assert_ne!(status.exit, SolveExit::TimeBudget);
        assert!(status.solve_time_s > 0.0 && status.solve_time_s.is_finite());
    }
    let report = pool.shutdown();
    assert_eq!((report.solved, report.busy, report.rejected), (3, 0, 0));
    let horizons: Vec<_> = report
        .per_horizon
        .iter()
        .map(|h| (h.horizon, h.solves))
        .collect();
    assert_eq!(horizons, vec![(7, 1), (12, 1), (30, 1)]);
    for h in &report.per_horizon {
        assert!(h.min_s <= h.mean_s && h.mean_s <= h.max_s && h.std_s == 0.0);
    }
}

#[test]
fn a_full_queue_answers_busy_at_once_and_load_shows_it() {
    let (pool, rx, gate) = pool_with_gate(config(1, 1), Some(0));
    offer(&pool, 0, request(10, 10));
    // The worker takes job 0 (and then blocks in its reply): the queue is empty again.
    until(|| pool.load().busy_workers == 1 && pool.queue_len() == 0);
    offer(&pool, 1, request(11, 10));
    assert_eq!(pool.queue_len(), 1);
    for k in 0..20u64 {
        offer(&pool, 100 + k, request(100 + k, 10));
        // Busy replies are sent from the offering thread, before `offer` returns.
        let (ctx, _, reply) = rx.try_recv().expect("Busy answered at once");
        assert_eq!(ctx, 100 + k);
        assert_eq!(reply.request_id, 100 + k);
        assert_eq!(reply.outcome, SolveOutcome::Busy { queue_len: 1 });
    }
    let load = pool.load();
    load.validate().unwrap();
    assert_eq!(
        (
            load.queue_len,
            load.capacity,
            load.workers,
            load.busy_workers
        ),
        (1, 1, 1, 1)
    );
    assert_eq!((load.solved, load.busy_replies, load.rejected), (1, 20, 0));
    assert_eq!(load.stamp_ns, 40_000_000 * 119, "latest request stamp");
    gate.send(()).unwrap();
    let mut solved: Vec<_> = (0..2).map(|_| recv(&rx)).collect();
    solved.sort_by_key(|(c, _, _)| *c);
    assert_eq!(solved[0].0, 0);
    assert_eq!(solved[1].0, 1);
    for (_, _, r) in &solved {
        assert!(matches!(r.outcome, SolveOutcome::Solved { .. }), "{r:?}");
    }
    let report = pool.shutdown();
    assert_eq!((report.solved, report.busy, report.rejected), (2, 20, 0));
    assert_eq!(
        report.queue_depth_max, 1,
        "one waiting at a time, the refused never queued"
    );
}

#[test]
fn malformed_and_out_of_range_requests_are_rejected_and_counted() {
    let (pool, rx, _gate) = pool_with_gate(config(1, 4), None);
    let mut expect = Vec::new(); // (ctx, request_id, reason contains)

    pool.offer(
        1,
        Some(&[0xff, 0x00, 0x13]),
        Some("application/postcard"),
        pool.now_s(),
    );
    expect.push((1, 0, "undecodable"));
    pool.offer(2, None, None, pool.now_s());
    expect.push((2, 0, "without payload"));
    offer(
        &pool,
        3,
        ClockTick {
            stamp_ns: 0,
            step: 0,
            period_ns: 40_000_000,
        },
    );
    expect.push((3, 0, "expected a SolveRequest"));
    let mut nan = request(44, 10);
    nan.state[4] = f64::NAN;
    offer(&pool, 4, nan);
    expect.push((4, 44, "not finite"));
    let mut inf_target = request(45, 10);
    inf_target.target[3] = f64::INFINITY;
    offer(&pool, 5, inf_target);
    expect.push((5, 45, "not finite"));
    // N = 0 cannot be built; on the wire it is refused as undecodable, naming the field.
    let zero = horizon_zero_json(request(46, 1));
    pool.offer(6, Some(&zero), Some("application/json"), pool.now_s());
    expect.push((6, 0, "horizon"));
    offer(&pool, 7, request(47, 201));
    expect.push((7, 47, "above this node's maximum 200"));
    let mut short = request(48, 10);
    short.warm_start = Some(vec![1.0; 19]);
    offer(&pool, 8, short);
    expect.push((8, 48, "warm_start"));
    // A valid request announced under another message type's schema.
    let (bytes, _) = postcard(request(49, 10));
    pool.offer(
        9,
        Some(&bytes),
        Some("application/postcard;ClockTick"),
        pool.now_s(),
    );
    expect.push((9, 0, "announces a ClockTick"));
    // JSON bytes read as postcard (no encoding given: the node's format).
    let json = encode(&Message::from(request(50, 10)), WireFormat::Json);
    pool.offer(10, Some(&json), None, pool.now_s());
    expect.push((10, 0, "undecodable"));

    for (ctx, id, needle) in &expect {
        let (c, _, reply) = rx.try_recv().expect("rejections are answered at once");
        assert_eq!(c, *ctx);
        assert_eq!(reply.request_id, *id, "ctx {ctx}");
        match &reply.outcome {
            SolveOutcome::Rejected { reason } => {
                assert!(
                    reason.contains(needle),
                    "ctx {ctx}: {reason:?} lacks {needle:?}"
                )
            }
            other => panic!("ctx {ctx}: {other:?}"),
        }
    }
    assert_eq!(pool.report().rejected, expect.len() as u64);

    // Still serving: a good request (in JSON this time) is solved and answered in JSON.
    let good = Message::from(request(51, 10));
    let bytes = encode(&good, WireFormat::Json);
    pool.offer(
        11,
        Some(&bytes),
        Some(&encoding_for(&good, WireFormat::Json)),
        pool.now_s(),
    );
    let (ctx, format, reply) = recv(&rx);
    assert_eq!((ctx, format, reply.request_id), (11, WireFormat::Json, 51));
    assert!(matches!(reply.outcome, SolveOutcome::Solved { .. }));
    let report = pool.shutdown();
    assert_eq!((report.solved, report.rejected, report.busy), (1, 10, 0));
}

#[test]
fn a_request_that_waited_past_its_deadline_expires_unsolved() {
    let clock = Arc::new(ManualClock::default());
    let (pool, rx, gate) = pool_on_clock(config(1, 4), Some(0), clock.clone());
    pool.try_submit(job(&pool, 0, request(1, 10))).unwrap();
    until(|| pool.load().busy_workers == 1 && pool.queue_len() == 0);
    let mut short = request(2, 10);
    short.deadline_ns = 1_000_000; // 1 ms
    pool.try_submit(job(&pool, 1, short)).unwrap();
    clock.advance_s(0.020);
    gate.send(()).unwrap();
    let (c0, _, r0) = recv(&rx);
    let (c1, _, r1) = recv(&rx);
    assert_eq!((c0, c1), (0, 1));
    assert!(matches!(r0.outcome, SolveOutcome::Solved { .. }));
    match r1.outcome {
        SolveOutcome::Rejected { reason } => assert!(reason.starts_with("expired"), "{reason}"),
        other => panic!("{other:?}"),
    }
    let report = pool.shutdown();
    assert_eq!((report.solved, report.rejected, report.expired), (1, 1, 1));
    assert_eq!(report.per_horizon.len(), 1);
    assert_eq!(report.per_horizon[0].solves, 1);
}

/// A clock the test moves by hand.
struct Manual(Cell<f64>);
impl Clock for Manual {
    fn now_s(&self) -> f64 {
        self.0.get()
    }
}

#[test]
fn budget_clock_counts_in_units_of_the_budget() {
    let m = Manual(Cell::new(0.0));
    let c = BudgetClock::new(&m, 0.004);
    for t in [0.0, 0.001, 0.004, 0.01] {
        m.0.set(t);
        assert!((c.now_s() - t / 0.004).abs() <= 1e-12 * (1.0 + t / 0.004));
    }
    let forever = BudgetClock::new(&m, f64::INFINITY);
    m.0.set(1e6);
    assert_eq!(forever.now_s(), 0.0);
    // Degenerate budgets are raised to the minimum: finite, already spent after 1 ns.
    for bad in [0.0, -1.0, f64::NAN] {
        let c = BudgetClock::new(&m, bad);
        m.0.set(2e-9);
        assert!(c.now_s().is_finite() && c.now_s() >= 1.0, "{bad}");
    }
}

#[test]
fn the_configured_time_cap_reaches_the_solver() {
    let mut cfg = config(1, 2);
    cfg.nmpc.max_time_s = Some(1e-9);
    let (pool, rx, _gate) = pool_with_gate(cfg, None);
    // A target behind the robot: the cold start (full speed ahead) is far from optimal.
    let mut behind = request(1, 60);
    behind.target = [-1.5, 0.3, 3.0, 0.2, 0.0];
    assert!(direct(&behind).status.iterations > 0);
    pool.try_submit(job(&pool, 0, behind)).unwrap();
    let (_, _, reply) = recv(&rx);
    match reply.outcome {
        SolveOutcome::Solved { inputs, status, .. } => {
            // Stopped before the first iteration: the cold start (every input at ω_max).
            assert_eq!(status.exit, SolveExit::TimeBudget);
            assert_eq!(status.iterations, 0);
            assert!(inputs.iter().all(|&u| u == 10.0));
        }
        other => panic!("{other:?}"),
    }
    let report = pool.shutdown();
    assert_eq!(report.per_horizon[0].time_budget_exits, 1);
}

#[test]
fn a_short_deadline_expires_or_stops_the_solve_on_time() {
    let mut cfg = config(1, 2);
    cfg.nmpc.max_iterations = 100_000;
    cfg.nmpc.tolerance = 1e-300;
    let (pool, rx, _gate) = pool_with_gate(cfg, None);
    let mut r = request(1, 200);
    r.deadline_ns = 50_000; // 50 µs: far less than a 200-stage solve needs
    pool.try_submit(job(&pool, 0, r)).unwrap();
    let (_, _, reply) = recv(&rx);
    match reply.outcome {
        SolveOutcome::Solved { status, .. } => assert_eq!(status.exit, SolveExit::TimeBudget),
        SolveOutcome::Rejected { reason } => assert!(reason.starts_with("expired"), "{reason}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn shutdown_answers_the_queued_jobs_and_refuses_new_ones() {
    let (pool, rx, gate) = pool_with_gate(config(1, 4), Some(0));
    let pool = Arc::new(pool);
    pool.try_submit(job(&pool, 0, request(1, 10))).unwrap();
    until(|| pool.load().busy_workers == 1);
    pool.try_submit(job(&pool, 1, request(2, 10))).unwrap();
    pool.try_submit(job(&pool, 2, request(3, 10))).unwrap();
    let p = pool.clone();
    let stopper = std::thread::spawn(move || p.shutdown());
    // The queued jobs are answered before the running solve ends.
    let mut first: Vec<_> = (0..2).map(|_| recv(&rx)).collect();
    first.sort_by_key(|(c, _, _)| *c);
    for ((c, _, r), want) in first.iter().zip([1, 2]) {
        assert_eq!(*c, want);
        assert_eq!(
            r.outcome,
            SolveOutcome::Rejected {
                reason: "node shutting down".into()
            }
        );
    }
    gate.send(()).unwrap();
    let (c, _, r) = recv(&rx);
    assert_eq!(c, 0);
    assert!(matches!(r.outcome, SolveOutcome::Solved { .. }));
    let report = stopper.join().unwrap();
    assert_eq!((report.solved, report.rejected), (1, 2));
    assert!(pool.try_submit(job(&pool, 9, request(9, 10))).is_err());
}

#[test]
fn a_pool_refuses_zero_workers_or_capacity() {
    for (w, c) in [(0, 1), (1, 0)] {
        assert!(Pool::<u64>::new(config(w, c), |_, _, _| {}).is_err());
    }
    let mut bad = config(1, 1);
    bad.nmpc.max_horizon = 0;
    assert!(Pool::<u64>::new(bad, |_, _, _| {}).is_err());
}

/// `req` in JSON with its horizon set to 0 (which no `Horizon` can hold).
fn horizon_zero_json(req: SolveRequest) -> Vec<u8> {
    let json = String::from_utf8(encode(&Message::from(req), WireFormat::Json)).unwrap();
    let zero = json.replacen("\"horizon\":1,", "\"horizon\":0,", 1);
    assert_ne!(zero, json);
    zero.into_bytes()
}
