//! Typed messaging over a zenoh session: every payload is an `atoc_protocol::Message`,
//! encoded in the bus's wire format and tagged with its encoding string so receivers (and
//! zenoh's own tools) can tell postcard from JSON.
//!
//! Bad input never crashes a receiver: a sample that fails to decode or validate is counted
//! in [`BusStats`] under its reason, logged at warn rate-limited ([`Refusals`]), and dropped.
//!
//! An [`Inbox`] holds at most [`INBOX_CAPACITY`] samples; past that the oldest are dropped
//! (and counted), so a loop that falls behind a flood still gets the freshest inputs.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use atoc_protocol::{
    Id, Keys, Message, Payload, Role, WireFormat, decode_with_encoding, encode_checked,
    encoding_for,
};
use tokio::sync::broadcast;
use zenoh::Session;
use zenoh::qos::CongestionControl;
use zenoh::query::ConsolidationMode;

use crate::error::BusError;
use crate::refusals::Refusals;

/// Samples one inbox holds before it drops the oldest: seconds of every input at the
/// services' rates (≤ a few hundred samples/s), so only a flood or a stalled loop fills it.
pub const INBOX_CAPACITY: usize = 4096;

/// The refusal reason under which full queues count what they dropped.
pub const QUEUE_FULL: &str = "queue_full";

/// Counters shared by every handle of one bus.
#[derive(Debug, Default)]
pub struct BusStats {
    pub published: AtomicU64,
    pub received: AtomicU64,
    /// Samples or queries that failed to decode or validate.
    pub rejected: AtomicU64,
    pub query_timeouts: AtomicU64,
    /// Every refusal of this service by reason: the bus's decode failures and wrong types
    /// and whatever the service itself refuses (stale, far-future, wrong robot, …).
    pub refusals: Refusals,
    /// Samples dropped (oldest first) because an inbox was full.
    pub inbox_dropped: AtomicU64,
    /// Most samples waiting in one inbox at once.
    pub inbox_high_water: AtomicU64,
}

impl BusStats {
    pub fn rejected(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
    }
    pub fn inbox_dropped(&self) -> u64 {
        self.inbox_dropped.load(Ordering::Relaxed)
    }
    pub fn inbox_high_water(&self) -> u64 {
        self.inbox_high_water.load(Ordering::Relaxed)
    }
    /// Counts a bus-level refusal (in `rejected` and under `reason`) and logs it rate-limited.
    pub fn reject(&self, reason: &'static str, key: &str, detail: &dyn std::fmt::Display) {
        self.rejected.fetch_add(1, Ordering::Relaxed);
        self.refusals.refuse(reason, key, detail);
    }
}

/// A zenoh session plus the world's keys, the wire format and counters.
#[derive(Clone)]
pub struct Bus {
    session: Session,
    keys: Keys,
    format: WireFormat,
    stats: Arc<BusStats>,
}

/// A decoded message with the key it arrived on.
#[derive(Debug, Clone)]
pub struct Received {
    pub key: String,
    pub msg: Message,
}

/// A subscription delivering decoded messages; undeclared when dropped.
pub struct Inbox {
    rx: BoundedRx<Received>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl Inbox {
    /// Next message, or `None` after `timeout`.
    pub async fn recv_timeout(&mut self, timeout: Duration) -> Option<Received> {
        tokio::time::timeout(timeout, self.rx.recv())
            .await
            .ok()
            .flatten()
    }

    /// Next message, waiting as long as it takes; `None` once the bus is gone.
    pub async fn recv(&mut self) -> Option<Received> {
        self.rx.recv().await
    }

    /// Next message without waiting.
    pub fn try_recv(&mut self) -> Option<Received> {
        self.rx.try_recv()
    }

    /// Samples waiting now.
    pub fn len(&self) -> usize {
        self.rx.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rx.len() == 0
    }
}

/// A bounded queue from a zenoh callback to a service loop that drops its OLDEST items when
/// full (a `broadcast` channel with one receiver: sending never blocks zenoh), counting the
/// drops and the deepest it got into `stats`.
pub fn bounded<T: Clone>(
    capacity: usize,
    stats: Arc<BusStats>,
) -> (broadcast::Sender<T>, BoundedRx<T>) {
    let (tx, rx) = broadcast::channel(capacity);
    (tx, BoundedRx { rx, stats })
}

/// The receiving end of [`bounded`].
pub struct BoundedRx<T> {
    rx: broadcast::Receiver<T>,
    stats: Arc<BusStats>,
}

impl<T: Clone> BoundedRx<T> {
    fn note_depth(&self) {
        let depth = self.rx.len() as u64;
        self.stats
            .inbox_high_water
            .fetch_max(depth, Ordering::Relaxed);
    }

    fn dropped(&self, n: u64) {
        self.stats.inbox_dropped.fetch_add(n, Ordering::Relaxed);
        let detail = format!("inbox full ({} samples): oldest dropped", self.rx.len());
        self.stats.refusals.refuse_n(QUEUE_FULL, n, "-", &detail);
    }

    /// Next item; `None` once every sender is gone.
    pub async fn recv(&mut self) -> Option<T> {
        self.note_depth();
        loop {
            match self.rx.recv().await {
                Ok(v) => return Some(v),
                Err(broadcast::error::RecvError::Lagged(n)) => self.dropped(n),
                Err(broadcast::error::RecvError::Closed) => return None,
            }
        }
    }

    /// Next item without waiting.
    pub fn try_recv(&mut self) -> Option<T> {
        self.note_depth();
        loop {
            match self.rx.try_recv() {
                Ok(v) => return Some(v),
                Err(broadcast::error::TryRecvError::Lagged(n)) => self.dropped(n),
                Err(_) => return None,
            }
        }
    }

    pub fn len(&self) -> usize {
        self.rx.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rx.is_empty()
    }
}

/// Decode one sample's bytes; counts failures under their reason and logs them rate-limited.
pub fn decode_counted(
    stats: &BusStats,
    key: &str,
    bytes: &[u8],
    encoding: &str,
) -> Option<Message> {
    match decode_with_encoding(bytes, encoding) {
        Ok(m) => {
            stats.received.fetch_add(1, Ordering::Relaxed);
            Some(m)
        }
        Err(e) => {
            stats.reject(e.reason(), key, &e);
            None
        }
    }
}

impl Bus {
    pub fn new(session: Session, keys: Keys, format: WireFormat) -> Self {
        Self {
            session,
            keys,
            format,
            stats: Arc::new(BusStats::default()),
        }
    }

    pub fn session(&self) -> &Session {
        &self.session
    }
    pub fn keys(&self) -> &Keys {
        &self.keys
    }
    pub fn format(&self) -> WireFormat {
        self.format
    }
    pub fn stats(&self) -> &Arc<BusStats> {
        &self.stats
    }

    /// Encode (refusing invalid values) and publish.
    pub async fn put(&self, key: &str, msg: impl Into<Message>) -> Result<(), BusError> {
        let msg = msg.into();
        let bytes = encode_checked(&msg, self.format).map_err(BusError::Invalid)?;
        let encoding = encoding_for(&msg, self.format);
        self.session
            .put(key, bytes)
            .encoding(encoding)
            // Lockstep relies on every tick and truth sample arriving: block, never drop.
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| BusError::Zenoh(e.to_string()))?;
        self.stats.published.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// Subscribe to a key expression; decoded messages arrive in the returned inbox.
    pub async fn subscribe(&self, key_expr: &str) -> Result<Inbox, BusError> {
        self.subscribe_all(&[key_expr]).await
    }

    /// Subscribe to several key expressions through one inbox. Samples from one publisher
    /// keep their order across the keys (e.g. truth before the clock tick that follows it),
    /// which separate inboxes would not.
    pub async fn subscribe_all(&self, key_exprs: &[&str]) -> Result<Inbox, BusError> {
        let (tx, rx) = bounded(INBOX_CAPACITY, self.stats.clone());
        let mut subs = Vec::with_capacity(key_exprs.len());
        for key_expr in key_exprs {
            let stats = self.stats.clone();
            let tx = tx.clone();
            let sub = self
                .session
                .declare_subscriber(key_expr.to_string())
                .callback(move |sample| {
                    let key = sample.key_expr().as_str().to_string();
                    let encoding = sample.encoding().to_string();
                    let bytes = sample.payload().to_bytes();
                    if let Some(msg) = decode_counted(&stats, &key, &bytes, &encoding) {
                        let _ = tx.send(Received { key, msg });
                    }
                })
                .await
                .map_err(|e| BusError::Zenoh(e.to_string()))?;
            subs.push(sub);
        }
        Ok(Inbox { rx, _subs: subs })
    }

    /// Send a query carrying `msg` and return the first reply that decodes, or `None` when
    /// no reply came within `timeout` (no route yet, node gone, deadline missed).
    pub async fn query(
        &self,
        key: &str,
        msg: impl Into<Message>,
        timeout: Duration,
    ) -> Result<Option<Message>, BusError> {
        let msg = msg.into();
        let bytes = encode_checked(&msg, self.format).map_err(BusError::Invalid)?;
        let replies = self
            .session
            .get(key)
            .payload(bytes)
            .encoding(encoding_for(&msg, self.format))
            .consolidation(ConsolidationMode::None)
            .timeout(timeout)
            .await
            .map_err(|e| BusError::Zenoh(e.to_string()))?;
        let wait = async {
            while let Ok(reply) = replies.recv_async().await {
                match reply.result() {
                    Ok(sample) => {
                        let encoding = sample.encoding().to_string();
                        let bytes = sample.payload().to_bytes();
                        if let Some(m) = decode_counted(&self.stats, key, &bytes, &encoding) {
                            return Some(m);
                        }
                    }
                    Err(err) => {
                        tracing::debug!(key, payload = ?err.payload().to_bytes(), "error reply");
                    }
                }
            }
            None
        };
        // The zenoh timeout closes the channel; this guard covers a stalled runtime too.
        match tokio::time::timeout(timeout + Duration::from_millis(50), wait).await {
            Ok(Some(m)) => Ok(Some(m)),
            _ => {
                self.stats.query_timeouts.fetch_add(1, Ordering::Relaxed);
                Ok(None)
            }
        }
    }

    /// Announce this service: `alive/<role>/<id>`, withdrawn when the token is dropped.
    pub async fn declare_alive(
        &self,
        role: Role,
        id: &Id,
    ) -> Result<zenoh::liveliness::LivelinessToken, BusError> {
        self.session
            .liveliness()
            .declare_token(self.keys.alive(role, id))
            .await
            .map_err(|e| BusError::Zenoh(e.to_string()))
    }

    /// Ids of the live services of one role, as their liveliness tokens say; waits at most
    /// `timeout` for the answers.
    pub async fn live(&self, role: Role, timeout: Duration) -> Result<Vec<Id>, BusError> {
        let found = self.live_at(&self.keys.alive_role(role), timeout).await?;
        Ok(found.into_iter().map(|(_, id)| id).collect())
    }

    /// `role`'s live services on every world, as `(world, id)`, sorted.
    pub async fn live_any_world(
        &self,
        role: Role,
        timeout: Duration,
    ) -> Result<Vec<(Id, Id)>, BusError> {
        self.live_at(&Keys::alive_role_any_world(role), timeout)
            .await
    }

    async fn live_at(&self, selector: &str, timeout: Duration) -> Result<Vec<(Id, Id)>, BusError> {
        let replies = self
            .session
            .liveliness()
            .get(selector)
            .timeout(timeout)
            .await
            .map_err(|e| BusError::Zenoh(e.to_string()))?;
        let mut found = Vec::new();
        let collect = async {
            while let Ok(reply) = replies.recv_async().await {
                if let Ok(sample) = reply.result()
                    && let Ok(parsed) = atoc_protocol::parse_key(sample.key_expr().as_str())
                    && let atoc_protocol::KeyKind::Alive { id, .. } = parsed.kind
                {
                    found.push((parsed.world, id));
                }
            }
        };
        let _ = tokio::time::timeout(timeout + Duration::from_millis(50), collect).await;
        found.sort();
        found.dedup();
        Ok(found)
    }

    /// Decode a typed message, counting a wrong type as a rejection.
    pub fn expect<T: Payload>(&self, key: &str, msg: Message) -> Option<T> {
        match T::from_message(msg) {
            Ok(v) => Some(v),
            Err(got) => {
                let detail = format!("expected {}, got {}", T::KIND, got.kind());
                self.stats.reject("wrong_type", key, &detail);
                None
            }
        }
    }
}
