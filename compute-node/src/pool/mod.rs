//! The NMPC worker pool, without any network: a bounded FIFO of solve jobs drained by worker
//! threads, each owning one [`NmpcSolver`] (so workspaces are allocated once per worker and
//! horizon), answering through a reply callback.
//!
//! A job carries an opaque context `T` (the Zenoh `Query` in the service, a channel in tests)
//! that the reply callback receives back, once, and then drops. [`Pool::offer`] is the whole
//! intake of a raw request (what the Zenoh callback runs, and it never solves):
//!
//! 1. decode and check ([`parse_request`]): a malformed or out-of-range request is answered
//!    `Rejected{reason}` at once (with its id when the bytes still decode);
//!    A request for another problem (its fingerprint, [`atoc_nmpc::NmpcConfig::problem_fingerprint`],
//!    is not the pool's) is answered `Rejected` too, and counted;
//! 2. enqueue ([`Pool::try_submit`]): a full queue is answered `Busy{queue_len}` at once;
//! 3. a worker takes the oldest job. One that waited past its deadline is answered
//!    `Rejected` ("expired") unsolved; otherwise the time left, capped by the config's
//!    `max_time_s`, becomes the solver's budget ([`clock::BudgetClock`]), and the reply is
//!    `Solved{inputs, cost, status}` with the solve time measured on the pool's clock ([`SharedClock`]).
//!
//! `deadline_ns = 0` means "no deadline": only the cap and the iteration limit apply.

pub mod clock;
mod error;
pub mod request;
pub mod stats;
mod worker;

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;

use atoc_control::{DdrModel, DdrParams};
use atoc_nmpc::{NmpcConfig, NmpcSolver};
use atoc_protocol::{Id, NodeLoad, SolveOutcome, SolveReply, SolveRequest, WireFormat};

pub use clock::{BudgetClock, SharedClock};
pub use error::PoolError;
pub use request::{Refusal, parse_request};
pub use stats::{HorizonStats, PoolReport};

use stats::{Counters, SolveTimes};

/// What a pool needs.
#[derive(Debug, Clone, PartialEq)]
pub struct PoolConfig {
    pub node: Id,
    /// Worker threads (≥ 1).
    pub workers: usize,
    /// Jobs that may wait (≥ 1).
    pub capacity: usize,
    pub nmpc: NmpcConfig,
    pub ddr: DdrParams,
    /// Format for replies to requests whose format is unknown, and for encoding-less requests.
    pub format: WireFormat,
}

/// One accepted request.
#[derive(Debug)]
pub struct Job<T> {
    pub request: SolveRequest,
    /// When the node received it, on the pool's clock \[s\]: the deadline counts from here.
    pub received_s: f64,
    /// Format of the reply.
    pub format: WireFormat,
    pub ctx: T,
}

/// A job refused because the queue was full (or the pool is shutting down); the job comes
/// back so the caller can answer it.
#[derive(Debug)]
pub struct Busy<T> {
    pub job: Job<T>,
    pub queue_len: usize,
}

/// Receives every reply with its job's context and format; called from the worker threads
/// (and from [`Pool::offer`]'s caller for immediate replies). It must not block for long.
pub type ReplyFn<T> = dyn Fn(T, WireFormat, SolveReply) + Send + Sync;

struct Queue<T> {
    jobs: VecDeque<Job<T>>,
    closed: bool,
    /// The most jobs ever waiting at once (the job just queued included).
    depth_max: usize,
}

pub(crate) struct Shared<T> {
    node: Id,
    workers: usize,
    capacity: usize,
    max_horizon: usize,
    /// The fingerprint of the problem the workers solve; requests must carry it.
    problem: u64,
    format: WireFormat,
    budget_cap_s: f64,
    queue: Mutex<Queue<T>>,
    ready: Condvar,
    busy_workers: AtomicU32,
    counters: Counters,
    /// Requests refused before a worker, by reason (logged rate-limited).
    refusals: atoc_bus::Refusals,
    times: Mutex<SolveTimes>,
    last_stamp_ns: AtomicU64,
    reply: Arc<ReplyFn<T>>,
    clock: SharedClock,
}

impl<T> Shared<T> {
    fn lock(&self) -> MutexGuard<'_, Queue<T>> {
        // A worker panicking while holding the lock poisons it; the queue itself is still
        // consistent (pushes and pops are single operations), so keep serving.
        self.queue.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn send(&self, ctx: T, format: WireFormat, request_id: u64, outcome: SolveOutcome) {
        let reply = SolveReply {
            request_id,
            node: self.node.clone(),
            outcome,
        };
        (self.reply)(ctx, format, reply);
    }

    fn send_rejected(&self, ctx: T, format: WireFormat, request_id: u64, reason: String) {
        Counters::bump(&self.counters.rejected);
        tracing::debug!(node = %self.node, request_id, %reason, "request rejected");
        self.send(ctx, format, request_id, SolveOutcome::Rejected { reason });
    }
}

/// The worker pool. Dropping it stops the workers (see [`Pool::shutdown`]).
pub struct Pool<T: Send + 'static> {
    shared: Arc<Shared<T>>,
    handles: Mutex<Vec<JoinHandle<()>>>,
}

impl<T: Send + 'static> Pool<T> {
    /// Builds one solver per worker (errors in the NMPC or DDR configuration come out here)
    /// and starts the threads, timing on the monotonic wall clock.
    pub fn new(
        cfg: PoolConfig,
        reply: impl Fn(T, WireFormat, SolveReply) + Send + Sync + 'static,
    ) -> Result<Self, PoolError> {
        Self::with_clock(cfg, Arc::new(atoc_bus::MonotonicClock::new()), reply)
    }

    /// [`Pool::new`] on `clock`: queue waits, deadlines, budgets and solve times all read it.
    pub fn with_clock(
        cfg: PoolConfig,
        clock: SharedClock,
        reply: impl Fn(T, WireFormat, SolveReply) + Send + Sync + 'static,
    ) -> Result<Self, PoolError> {
        if cfg.workers == 0 || cfg.capacity == 0 {
            return Err(PoolError::Config {
                field: if cfg.workers == 0 {
                    "workers"
                } else {
                    "queue_capacity"
                },
                reason: "must be at least 1".into(),
            });
        }
        cfg.nmpc.validate()?;
        let model = DdrModel::new(cfg.ddr)?;
        // Budgets are per request: the solvers count time in units of it (see `clock`).
        let solver_cfg = NmpcConfig {
            max_time_s: Some(1.0),
            ..cfg.nmpc
        };
        let solvers = (0..cfg.workers)
            .map(|_| NmpcSolver::new(model.clone(), solver_cfg))
            .collect::<Result<Vec<_>, _>>()?;
        let shared = Arc::new(Shared {
            node: cfg.node.clone(),
            workers: cfg.workers,
            capacity: cfg.capacity,
            max_horizon: cfg.nmpc.max_horizon,
            problem: cfg.nmpc.problem_fingerprint(&cfg.ddr),
            format: cfg.format,
            budget_cap_s: cfg.nmpc.max_time_s.unwrap_or(f64::INFINITY),
            queue: Mutex::new(Queue {
                jobs: VecDeque::with_capacity(cfg.capacity),
                closed: false,
                depth_max: 0,
            }),
            ready: Condvar::new(),
            busy_workers: AtomicU32::new(0),
            counters: Counters::default(),
            refusals: atoc_bus::Refusals::default(),
            times: Mutex::new(SolveTimes::default()),
            last_stamp_ns: AtomicU64::new(0),
            reply: Arc::new(reply),
            clock,
        });
        let pool = Self {
            shared,
            handles: Mutex::new(Vec::with_capacity(cfg.workers)),
        };
        for (i, solver) in solvers.into_iter().enumerate() {
            let shared = pool.shared.clone();
            let handle = std::thread::Builder::new()
                .name(format!("nmpc-{}-{i}", cfg.node))
                .spawn(move || worker::run(shared, solver))
                .map_err(|e| PoolError::Thread(e.to_string()))?;
            pool.handles
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .push(handle);
        }
        Ok(pool)
    }

    /// Enqueues `job`, or hands it back at once if `capacity` jobs are already waiting (or
    /// the pool is closed). A refusal is counted as a `Busy` reply.
    // The large `Err` is the caller's own job handed back to be answered, not an error object.
    #[allow(clippy::result_large_err)]
    pub fn try_submit(&self, job: Job<T>) -> Result<(), Busy<T>> {
        let mut q = self.shared.lock();
        if q.closed || q.jobs.len() >= self.shared.capacity {
            let queue_len = q.jobs.len();
            drop(q);
            Counters::bump(&self.shared.counters.busy);
            return Err(Busy { job, queue_len });
        }
        q.jobs.push_back(job);
        q.depth_max = q.depth_max.max(q.jobs.len());
        drop(q);
        self.shared.ready.notify_one();
        Ok(())
    }

    /// Now on the pool's clock \[s\]: what [`Pool::offer`] takes as the arrival time.
    pub fn now_s(&self) -> f64 {
        self.shared.clock.now_s()
    }

    /// The intake of one raw request (the Zenoh callback): decode, check, enqueue; answers
    /// `Rejected` or `Busy` at once through the reply callback, never solves.
    /// `received_s` is the arrival time on the pool's clock ([`Pool::now_s`]).
    pub fn offer(&self, ctx: T, payload: Option<&[u8]>, encoding: Option<&str>, received_s: f64) {
        match parse_request(
            payload,
            encoding,
            self.shared.format,
            self.shared.max_horizon,
        ) {
            Err(r) => {
                let key = self.shared.node.as_str();
                self.shared.refusals.refuse(r.kind, key, &r.reason);
                self.shared
                    .send_rejected(ctx, r.format, r.request_id, r.reason)
            }
            Ok((request, format)) if request.problem != self.shared.problem => {
                Counters::bump(&self.shared.counters.problem_mismatch);
                let key = self.shared.node.as_str();
                self.shared
                    .refusals
                    .refuse("problem_mismatch", key, &request.problem);
                let reason = format!(
                    "problem fingerprint {:016x} is not this node's {:016x}: the agent and the \
                     node disagree on the NMPC weights, bounds, tolerance, iteration limit, T_s \
                     or robot model",
                    request.problem, self.shared.problem
                );
                self.shared
                    .send_rejected(ctx, format, request.request_id, reason);
            }
            Ok((request, format)) => {
                self.observe_stamp(request.stamp_ns);
                let job = Job {
                    request,
                    received_s,
                    format,
                    ctx,
                };
                if let Err(Busy { job, queue_len }) = self.try_submit(job) {
                    let queue_len = u32::try_from(queue_len).unwrap_or(u32::MAX);
                    self.shared.send(
                        job.ctx,
                        job.format,
                        job.request.request_id,
                        SolveOutcome::Busy { queue_len },
                    );
                }
            }
        }
    }

    /// Answers `Rejected{reason}` (counted) without queueing.
    pub fn reject(&self, ctx: T, format: WireFormat, request_id: u64, reason: String) {
        self.shared.send_rejected(ctx, format, request_id, reason);
    }

    /// Records a simulated time seen by the node (ticks, requests) for `NodeLoad::stamp_ns`.
    pub fn observe_stamp(&self, stamp_ns: u64) {
        self.shared
            .last_stamp_ns
            .fetch_max(stamp_ns, Ordering::Relaxed);
    }

    /// Jobs waiting for a worker.
    pub fn queue_len(&self) -> usize {
        self.shared.lock().jobs.len()
    }

    /// The node's load now.
    pub fn load(&self) -> NodeLoad {
        let s = &self.shared;
        let queue_len = self.queue_len();
        let busy_workers = s.busy_workers.load(Ordering::Relaxed);
        let workers = u32::try_from(s.workers).unwrap_or(u32::MAX);
        NodeLoad {
            stamp_ns: s.last_stamp_ns.load(Ordering::Relaxed),
            node: s.node.clone(),
            queue_len: u32::try_from(queue_len).unwrap_or(u32::MAX),
            capacity: u32::try_from(s.capacity).unwrap_or(u32::MAX),
            workers,
            busy_workers: busy_workers.min(workers),
            solved: Counters::get(&s.counters.solved),
            rejected: Counters::get(&s.counters.rejected),
            busy_replies: Counters::get(&s.counters.busy),
        }
    }

    /// Counters and solve-time statistics so far.
    pub fn report(&self) -> PoolReport {
        let s = &self.shared;
        let c = &s.counters;
        PoolReport {
            workers: s.workers,
            capacity: s.capacity,
            solved: Counters::get(&c.solved),
            busy: Counters::get(&c.busy),
            rejected: Counters::get(&c.rejected),
            expired: Counters::get(&c.expired),
            solver_errors: Counters::get(&c.solver_errors),
            problem_mismatch: Counters::get(&c.problem_mismatch),
            queue_depth_max: s.lock().depth_max,
            refusals: s.refusals.counts(),
            per_horizon: s.times.lock().unwrap_or_else(|p| p.into_inner()).snapshot(),
        }
    }

    /// Stops taking jobs (later offers are answered `Busy`), lets each worker finish its
    /// current solve, answers the jobs still queued `Rejected` ("node shutting down"), joins
    /// the threads and returns the final report. Idempotent; blocks for the running solves.
    pub fn shutdown(&self) -> PoolReport {
        self.close_and_join();
        self.shared.refusals.flush();
        self.report()
    }

    fn close_and_join(&self) {
        let leftover: Vec<Job<T>> = {
            let mut q = self.shared.lock();
            q.closed = true;
            q.jobs.drain(..).collect()
        };
        self.shared.ready.notify_all();
        for job in leftover {
            self.shared.send_rejected(
                job.ctx,
                job.format,
                job.request.request_id,
                "node shutting down".into(),
            );
        }
        let handles: Vec<_> = self
            .handles
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .drain(..)
            .collect();
        for h in handles {
            if h.join().is_err() {
                tracing::error!(node = %self.shared.node, "an NMPC worker panicked");
            }
        }
    }
}

impl<T: Send + 'static> Drop for Pool<T> {
    fn drop(&mut self) {
        self.close_and_join();
    }
}
