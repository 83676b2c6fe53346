//! Compute node load, for the agent's choice of node.

use serde::{Deserialize, Serialize};

use crate::id::Id;
use crate::kind::MessageKind;
use crate::validate::{Checker, ValidationError};

/// A compute node's queue and worker pool, published periodically.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeLoad {
    /// Simulated time of the latest tick or request the node has seen (ns) (0 before any).
    pub stamp_ns: u64,
    pub node: Id,
    /// Requests waiting (not yet being solved).
    pub queue_len: u32,
    /// Most requests that may wait; a request past it gets `Busy`.
    pub capacity: u32,
    pub workers: u32,
    /// Workers solving right now (≤ `workers`).
    pub busy_workers: u32,
    /// Requests answered `Solved` since start.
    pub solved: u64,
    /// Requests answered `Rejected` since start.
    pub rejected: u64,
    /// Requests answered `Busy` since start.
    pub busy_replies: u64,
}

impl NodeLoad {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let c = Checker(MessageKind::NodeLoad);
        if self.busy_workers > self.workers {
            return Err(c.range(
                "busy_workers",
                format!("{} > workers {}", self.busy_workers, self.workers),
            ));
        }
        if self.queue_len > self.capacity {
            return Err(c.range(
                "queue_len",
                format!("{} > capacity {}", self.queue_len, self.capacity),
            ));
        }
        Ok(())
    }
}
