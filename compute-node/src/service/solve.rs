//! The pool on Zenoh: a queryable on `nmpc/solve/<node>` and the token
//! `alive/compute-node/<node>`.
//!
//! The queryable's callback only copies the payload, notes the arrival time and hands the
//! `Query` to [`Pool::offer`] (which may answer `Busy`/`Rejected` at once, never solves). A
//! worker replies with the blocking API (`zenoh::Wait`) on the node's own key, in the
//! request's format, and then drops the `Query`: the final response that ends the caller's
//! `get` is sent when the last handle of a query is dropped (eclipse-zenoh/zenoh#1409).

use std::sync::Arc;

use atoc_bus::Bus;
use atoc_protocol::{
    Message, Role, SolveOutcome, SolveReply, WireFormat, encode_checked, encoding_for,
};
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::query::{Query, Queryable};

use super::error::ServiceError;
use crate::pool::{Pool, PoolConfig, PoolReport};

/// Encodes `reply` (a reply that fails validation becomes `Rejected`), replies, drops `query`.
fn send_reply(key: &str, query: Query, format: WireFormat, reply: SolveReply) {
    let request_id = reply.request_id;
    let mut msg = Message::from(reply);
    let bytes = match encode_checked(&msg, format) {
        Ok(b) => b,
        Err(e) => {
            let Message::SolveReply(r) = &mut msg else {
                unreachable!("built as a SolveReply")
            };
            r.outcome = SolveOutcome::Rejected {
                reason: format!("reply failed validation: {e}"),
            };
            atoc_protocol::encode(&msg, format)
        }
    };
    if let Err(e) = query
        .reply(key, bytes)
        .encoding(encoding_for(&msg, format))
        .wait()
    {
        tracing::warn!(key, request_id, error = %e, "could not send a solve reply");
    }
    drop(query);
}

/// A running pool served on Zenoh.
pub struct SolveServer {
    pool: Arc<Pool<Query>>,
    queryable: Option<Queryable<()>>,
    token: Option<LivelinessToken>,
}

impl SolveServer {
    /// Starts the workers, declares the queryable, then the liveliness token (so a node is
    /// announced only once it can answer).
    pub async fn start(bus: &Bus, cfg: PoolConfig) -> Result<Self, ServiceError> {
        let node = cfg.node.clone();
        let key = bus.keys().nmpc_solve(&node);
        let reply_key = key.clone();
        let pool = Arc::new(Pool::new(cfg, move |q, format, reply| {
            send_reply(&reply_key, q, format, reply)
        })?);
        let intake = pool.clone();
        let queryable = bus
            .session()
            .declare_queryable(key.as_str())
            .complete(true)
            .callback(move |query: Query| {
                let received_s = intake.now_s();
                let payload = query.payload().map(|p| p.to_bytes().into_owned());
                let encoding = query.encoding().map(|e| e.to_string());
                intake.offer(query, payload.as_deref(), encoding.as_deref(), received_s);
            })
            .await
            .map_err(|e| ServiceError::Zenoh(e.to_string()))?;
        let token = bus.declare_alive(Role::ComputeNode, &node).await?;
        tracing::info!(%key, "NMPC pool serving");
        Ok(Self {
            pool,
            queryable: Some(queryable),
            token: Some(token),
        })
    }

    pub fn pool(&self) -> &Pool<Query> {
        &self.pool
    }

    /// Withdraws the token and the queryable, then stops the pool (waiting for the running
    /// solves on a blocking thread) and returns its report.
    pub async fn stop(mut self) -> PoolReport {
        if let Some(t) = self.token.take()
            && let Err(e) = t.undeclare().await
        {
            tracing::warn!(error = %e, "undeclaring the liveliness token");
        }
        if let Some(q) = self.queryable.take()
            && let Err(e) = q.undeclare().await
        {
            tracing::warn!(error = %e, "undeclaring the solve queryable");
        }
        let pool = self.pool.clone();
        match tokio::task::spawn_blocking(move || pool.shutdown()).await {
            Ok(report) => report,
            Err(_) => self.pool.report(),
        }
    }
}
