//! Remote solves: which compute node to ask, and one request with a deadline.
//!
//! Zenoh does not balance queries, so every node serves its own key `nmpc/solve/<node>` and
//! the agent picks one: among the live nodes (liveliness tokens, refreshed periodically by the
//! service) the least loaded by its last `compute/<node>/load`,
//! `(busy_workers + queue_len) / workers`, ties and nodes without a load report served round
//! robin; [`NodeDirectory::pick_fastest`] prefers a node with a free worker whose measured
//! transport is clearly shorter (what the allocator's placement was priced with). A missing
//! reply is "no reply" (zenoh may drop a `get` before routes exist), never an
//! error that stops the agent.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use atoc_bus::Bus;
use atoc_protocol::{Id, NodeLoad, SolveReply, SolveRequest};
use serde::{Deserialize, Serialize};

/// Distinct compute nodes whose loads are kept.
pub const MAX_NODES: usize = 256;

/// Live compute nodes and their last reported loads.
#[derive(Debug, Clone, Default)]
pub struct NodeDirectory {
    live: Vec<Id>,
    loads: HashMap<Id, NodeLoad>,
    next: usize,
}

impl NodeDirectory {
    pub fn new() -> Self {
        Self::default()
    }

    /// Replaces the live set (sorted, deduplicated by the caller or here).
    pub fn set_live(&mut self, mut ids: Vec<Id>) {
        ids.sort();
        ids.dedup();
        self.loads.retain(|id, _| ids.contains(id));
        self.live = ids;
    }

    pub fn live(&self) -> &[Id] {
        &self.live
    }

    /// Keeps a node's latest load; refused past [`MAX_NODES`] distinct nodes (node ids are
    /// free text on the wire: a flood of made-up ones must not grow the map).
    pub fn on_load(&mut self, load: NodeLoad) -> Result<(), crate::error::InputError> {
        if !self.loads.contains_key(&load.node) && self.loads.len() >= MAX_NODES {
            return Err(crate::error::InputError::TooMany {
                what: "compute nodes",
                limit: MAX_NODES,
            });
        }
        self.loads.insert(load.node.clone(), load);
        Ok(())
    }

    /// `(busy_workers + queue_len) / workers`; `None` without a report.
    pub fn load_of(&self, id: &Id) -> Option<f64> {
        self.loads
            .get(id)
            .map(|l| f64::from(l.busy_workers + l.queue_len) / f64::from(l.workers.max(1)))
    }

    /// The node to ask now: least loaded if every live node has reported, else round robin.
    pub fn pick(&mut self) -> Option<Id> {
        let n = self.live.len();
        if n == 0 {
            return None;
        }
        let start = self.next % n;
        self.next = self.next.wrapping_add(1);
        let order = (0..n).map(|i| &self.live[(start + i) % n]);
        let loads: Option<Vec<f64>> = self.live.iter().map(|id| self.load_of(id)).collect();
        if loads.is_none() {
            return Some(self.live[start].clone());
        }
        let mut best: Option<(&Id, f64)> = None;
        for id in order {
            let l = self.load_of(id).expect("every live node has a load");
            if best.is_none_or(|(_, b)| l < b) {
                best = Some((id, l));
            }
        }
        best.map(|(id, _)| id.clone())
    }

    /// [`Self::pick`], unless a live node with a free worker (load < 1 or unreported) has a
    /// transport estimate `link_s` shorter by more than 10 %: then that one.
    pub fn pick_fastest(&mut self, link_s: impl Fn(&Id) -> f64) -> Option<Id> {
        let usual = self.pick()?;
        let free = |id: &&Id| self.load_of(id).is_none_or(|l| l < 1.0);
        let fastest = self
            .live
            .iter()
            .filter(free)
            .min_by(|a, b| link_s(a).total_cmp(&link_s(b)));
        match fastest {
            Some(f) if link_s(f) < 0.9 * link_s(&usual) => Some(f.clone()),
            _ => Some(usual),
        }
    }
}

/// What became of this period's remote request.
#[derive(Debug, Clone, PartialEq)]
pub enum RemoteAttempt {
    /// No remote solve was planned.
    NotPlanned,
    /// Planned, but no compute node is alive.
    NoLiveNode,
    /// A decodable reply (any outcome) after `round_trip_s` of wall time.
    Replied {
        node: Id,
        reply: SolveReply,
        round_trip_s: f64,
    },
    /// No reply within the deadline.
    NoReply { node: Id, waited_s: f64 },
    /// The request could not be sent, or the answer was not a `SolveReply`.
    Failed {
        node: Id,
        error: String,
        waited_s: f64,
    },
}

/// Why this period's planned remote solve was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FallbackReason {
    NoLiveNode,
    NoReply,
    Busy,
    Rejected,
    /// Solved, but past the remote deadline.
    Late,
    /// Wrong request id, wrong length or non-finite values.
    BadReply,
    QueryError,
}

impl FallbackReason {
    pub const fn as_str(self) -> &'static str {
        match self {
            FallbackReason::NoLiveNode => "no live node",
            FallbackReason::NoReply => "no reply",
            FallbackReason::Busy => "busy",
            FallbackReason::Rejected => "rejected",
            FallbackReason::Late => "late",
            FallbackReason::BadReply => "bad reply",
            FallbackReason::QueryError => "query error",
        }
    }
}

impl std::fmt::Display for FallbackReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Sends `req` to `node` and waits at most `timeout` (wall) for its reply.
pub async fn request(bus: &Bus, node: Id, req: SolveRequest, timeout: Duration) -> RemoteAttempt {
    request_delayed(bus, node, req, timeout, Duration::ZERO).await
}

/// [`request`] over a slower link: `injected` ([`crate::delay::LinkDelay`]) is waited for real
/// before the request goes out, within `timeout`; past it the attempt is a `NoReply` after
/// `timeout`.
pub async fn request_delayed(
    bus: &Bus,
    node: Id,
    req: SolveRequest,
    timeout: Duration,
    injected: Duration,
) -> RemoteAttempt {
    let key = bus.keys().nmpc_solve(&node);
    let t0 = Instant::now();
    if injected >= timeout {
        tokio::time::sleep(timeout).await;
        return RemoteAttempt::NoReply {
            node,
            waited_s: t0.elapsed().as_secs_f64(),
        };
    }
    if !injected.is_zero() {
        tokio::time::sleep(injected).await;
    }
    let result = bus.query(&key, req, timeout - injected).await;
    let waited_s = t0.elapsed().as_secs_f64();
    match result {
        Ok(Some(msg)) => match bus.expect::<SolveReply>(&key, msg) {
            Some(reply) => RemoteAttempt::Replied {
                node,
                reply,
                round_trip_s: waited_s,
            },
            None => RemoteAttempt::Failed {
                node,
                error: "the reply is not a SolveReply".into(),
                waited_s,
            },
        },
        Ok(None) => RemoteAttempt::NoReply { node, waited_s },
        Err(e) => RemoteAttempt::Failed {
            node,
            error: e.to_string(),
            waited_s,
        },
    }
}
