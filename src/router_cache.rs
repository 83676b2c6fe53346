//! The router's latest-value cache: the last sample of each of the world's published keys,
//! so that a `get` of a data key (a plain REST GET through the router, or any zenoh client's)
//! answers with its latest value. No service answers gets on its data keys; this is the small
//! part of a zenoh storage that inspection needs. Bounded (keys, payload size); every sample
//! it does not keep is counted by reason.
//!
//! Replies are JSON whatever the wire format (`application/json`, the protocol's envelope,
//! which names the message type): zenoh's REST plugin shows a value as JSON only when its
//! encoding is exactly `application/json`, and the services' encodings carry a schema.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, PoisonError};

use anyhow::Context;
use atoc_protocol::{KeyKind, Keys, WireFormat};
use serde::Serialize;
use zenoh::Wait;
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::key_expr::{OwnedKeyExpr, keyexpr};
use zenoh::pubsub::Subscriber;
use zenoh::query::{Query, Queryable};
use zenoh::sample::{Sample, SampleKind};
use zenoh::time::Timestamp;

/// Default bound on the number of keys held (a chase has about ten per robot).
pub const DEFAULT_MAX_KEYS: usize = 1024;
/// Largest payload held (the largest published message is a few hundred bytes).
pub const MAX_PAYLOAD_BYTES: usize = 64 * 1024;

/// The sub-trees of `atoc/<world>/` the cache keeps and answers: every published key, and not
/// `nmpc/solve/*` (the compute nodes' queryables) nor `alive/**` (liveliness tokens). The
/// queryables are declared on these, never on `atoc/<world>/**`, so that solve queries never
/// reach the router. The camera's estimates only: its frames (`camera/<cam>/image`) are large
/// and for watching.
pub const FAMILIES: [&str; 7] = [
    "truth/**",
    "ugv/**",
    "camera/*/ugv/*",
    "camera/*/uav",
    "compute/**",
    "agent/**",
    "clock",
];

/// Is `kind` a published data key, one the cache keeps? (Exhaustive: a new key kind must
/// be decided here.)
pub fn is_cached(kind: &KeyKind) -> bool {
    match kind {
        KeyKind::TruthUav
        | KeyKind::TruthUgv { .. }
        | KeyKind::Encoders { .. }
        | KeyKind::WheelCmd { .. }
        | KeyKind::CameraUgv { .. }
        | KeyKind::CameraUav { .. }
        | KeyKind::ComputeLoad { .. }
        | KeyKind::Decision { .. }
        | KeyKind::Clock => true,
        // Frames are large (past MAX_PAYLOAD_BYTES) and only for watching: not state.
        KeyKind::NmpcSolve { .. } | KeyKind::Alive { .. } | KeyKind::CameraImage { .. } => false,
    }
}

/// What the cache did, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CacheStats {
    /// Samples kept (a new key, or a newer value of a held one).
    pub stored: u64,
    /// Samples older (by timestamp) than the value held, ignored.
    pub stale: u64,
    /// Samples on a new key while `max_keys` keys are held.
    pub refused_full: u64,
    /// Payloads over [`MAX_PAYLOAD_BYTES`].
    pub refused_too_large: u64,
    /// Samples on keys that are not the world's data keys, or with an encoding that is not
    /// the protocol's.
    pub refused_key: u64,
    /// Deletes (the key's entry dropped).
    pub deleted: u64,
    /// Queries served, and values sent in reply.
    pub queries: u64,
    pub replies: u64,
    /// Held payloads that did not decode when asked for (answered with an error).
    pub undecodable: u64,
}

/// One key's latest sample.
#[derive(Debug, Clone)]
pub struct Entry {
    pub key: OwnedKeyExpr,
    pub payload: ZBytes,
    pub encoding: Encoding,
    pub timestamp: Option<Timestamp>,
}

/// The last sample per key of one world, at most `max_keys` keys.
#[derive(Debug)]
pub struct LatestCache {
    keys: Keys,
    max_keys: usize,
    entries: BTreeMap<String, Entry>,
    stats: CacheStats,
}

impl LatestCache {
    pub fn new(keys: Keys, max_keys: usize) -> Self {
        Self {
            keys,
            max_keys,
            entries: BTreeMap::new(),
            stats: CacheStats::default(),
        }
    }

    pub fn stats(&self) -> CacheStats {
        self.stats
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Keeps a sample as its key's latest value unless it is refused (counted). A held key
    /// was checked when it came in: its updates cost a lookup and no allocation.
    pub fn put(
        &mut self,
        key: &keyexpr,
        payload: &ZBytes,
        encoding: &Encoding,
        timestamp: Option<Timestamp>,
    ) {
        let protocol_encoding = |e: &Encoding| WireFormat::from_encoding(&e.to_string()).is_ok();
        if payload.len() > MAX_PAYLOAD_BYTES {
            self.stats.refused_too_large += 1;
            return;
        }
        let full = self.entries.len() >= self.max_keys;
        match self.entries.get_mut(key.as_str()) {
            Some(held) => {
                if held.encoding != *encoding && !protocol_encoding(encoding) {
                    self.stats.refused_key += 1;
                    return;
                }
                // Latest wins; by timestamp where both have one (the router stamps what it
                // routes), else by arrival.
                if let (Some(new), Some(old)) = (&timestamp, &held.timestamp)
                    && new < old
                {
                    self.stats.stale += 1;
                    return;
                }
                held.payload = payload.clone();
                if held.encoding != *encoding {
                    held.encoding = encoding.clone();
                }
                held.timestamp = timestamp;
            }
            None if !self.keys.parse(key.as_str()).is_ok_and(|k| is_cached(&k))
                || !protocol_encoding(encoding) =>
            {
                self.stats.refused_key += 1;
                return;
            }
            None if full => {
                self.stats.refused_full += 1;
                return;
            }
            None => {
                let entry = Entry {
                    key: key.to_owned(),
                    payload: payload.clone(),
                    encoding: encoding.clone(),
                    timestamp,
                };
                self.entries.insert(key.as_str().to_owned(), entry);
            }
        }
        self.stats.stored += 1;
    }

    /// Drops `key`'s entry (a delete sample).
    pub fn delete(&mut self, key: &str) {
        if self.entries.remove(key).is_some() {
            self.stats.deleted += 1;
        }
    }

    /// The entries whose key intersects `selector` and lies in `family` (the queryable
    /// asked), in key order; counts the query and its replies.
    pub fn matching(&mut self, selector: &keyexpr, family: &keyexpr) -> Vec<Entry> {
        let found: Vec<Entry> = self
            .entries
            .values()
            .filter(|e| family.includes(&e.key) && selector.intersects(&e.key))
            .cloned()
            .collect();
        self.stats.queries += 1;
        self.stats.replies += found.len() as u64;
        found
    }

    pub fn count_undecodable(&mut self) {
        self.stats.undecodable += 1;
    }
}

/// `entry`'s message as JSON (the protocol's envelope), from whichever format it came in.
pub fn as_json(entry: &Entry) -> Result<Vec<u8>, atoc_protocol::DecodeError> {
    let msg = atoc_protocol::decode_with_encoding(
        &entry.payload.to_bytes(),
        &entry.encoding.to_string(),
    )?;
    Ok(atoc_protocol::encode(&msg, WireFormat::Json))
}

/// The cache live on a session: a subscriber on the world's families and a queryable on
/// each. Undeclared when dropped.
pub struct CacheService {
    cache: Arc<Mutex<LatestCache>>,
    _subscribers: Vec<Subscriber<()>>,
    _queryables: Vec<Queryable<()>>,
}

impl CacheService {
    pub async fn declare(
        session: &zenoh::Session,
        keys: Keys,
        max_keys: usize,
    ) -> anyhow::Result<Self> {
        let prefix = keys.prefix().to_owned();
        let cache = Arc::new(Mutex::new(LatestCache::new(keys, max_keys)));
        let (mut subscribers, mut queryables) = (Vec::new(), Vec::new());
        for family in FAMILIES {
            let family = OwnedKeyExpr::autocanonize(format!("{prefix}/{family}"))
                .map_err(anyhow::Error::from_boxed)
                .with_context(|| format!("cache key expression {prefix}/{family}"))?;
            let c = cache.clone();
            let sub = session
                .declare_subscriber(family.clone())
                .callback(move |s: Sample| on_sample(&c, s))
                .await
                .map_err(anyhow::Error::from_boxed)
                .with_context(|| format!("subscribing to {family}"))?;
            subscribers.push(sub);
            let c = cache.clone();
            let f = family.clone();
            let q = session
                .declare_queryable(family.clone())
                .callback(move |q: Query| on_query(&c, &f, &q))
                .await
                .map_err(anyhow::Error::from_boxed)
                .with_context(|| format!("declaring the cache queryable on {family}"))?;
            queryables.push(q);
        }
        Ok(Self {
            cache,
            _subscribers: subscribers,
            _queryables: queryables,
        })
    }

    /// The counters and the number of keys held.
    pub fn stats(&self) -> (CacheStats, usize) {
        let c = lock(&self.cache);
        (c.stats(), c.len())
    }
}

fn lock(cache: &Mutex<LatestCache>) -> std::sync::MutexGuard<'_, LatestCache> {
    // A panic elsewhere cannot leave the map half-written: every update is one statement.
    cache.lock().unwrap_or_else(PoisonError::into_inner)
}

fn on_sample(cache: &Mutex<LatestCache>, s: Sample) {
    tracing::trace!(key = %s.key_expr(), "cache sample");
    let key = s.key_expr().as_keyexpr();
    match s.kind() {
        SampleKind::Delete => lock(cache).delete(key.as_str()),
        SampleKind::Put => lock(cache).put(key, s.payload(), s.encoding(), s.timestamp().copied()),
    }
}

fn on_query(cache: &Mutex<LatestCache>, family: &keyexpr, q: &Query) {
    let found = lock(cache).matching(q.key_expr(), family);
    for e in found {
        let sent = match as_json(&e) {
            Ok(json) => q
                .reply(e.key.clone(), json)
                .encoding(Encoding::APPLICATION_JSON)
                .timestamp(e.timestamp)
                .wait(),
            Err(err) => {
                lock(cache).count_undecodable();
                tracing::debug!(key = %e.key, error = %err, "cached payload does not decode");
                q.reply_err(format!(
                    "{}: the latest payload does not decode: {err}",
                    e.key
                ))
                .wait()
            }
        };
        if let Err(err) = sent {
            tracing::debug!(key = %e.key, error = %err, "cache reply not sent");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use atoc_protocol::{Id, Message, TruthUav, encode, encoding_for};
    use zenoh::time::{NTP64, TimestampId};

    fn keys() -> Keys {
        Keys::new("w").unwrap()
    }

    fn ts(t: u64) -> Timestamp {
        Timestamp::new(NTP64(t), TimestampId::try_from([1u8]).unwrap())
    }

    fn entry(key: &str, bytes: Vec<u8>, encoding: &str, t: Option<u64>) -> Entry {
        Entry {
            key: OwnedKeyExpr::new(key).unwrap(),
            payload: ZBytes::from(bytes),
            encoding: Encoding::from(encoding),
            timestamp: t.map(ts),
        }
    }

    fn truth(stamp_ns: u64) -> Message {
        Message::from(TruthUav {
            stamp_ns,
            position_m: [1.0, 2.0, 3.0],
            attitude_rad: [0.0; 3],
            velocity_mps: [0.0; 3],
            body_rate_radps: [0.0; 3],
        })
    }

    fn truth_entry(stamp_ns: u64, format: WireFormat, t: Option<u64>) -> Entry {
        let m = truth(stamp_ns);
        entry(
            "atoc/w/truth/uav",
            encode(&m, format),
            &encoding_for(&m, format),
            t,
        )
    }

    fn stamp_of(e: &Entry) -> u64 {
        match atoc_protocol::decode(&as_json(e).unwrap(), WireFormat::Json).unwrap() {
            Message::TruthUav(t) => t.stamp_ns,
            other => panic!("not a TruthUav: {other:?}"),
        }
    }

    /// `LatestCache::put` of an entry's parts.
    fn put(c: &mut LatestCache, e: Entry) {
        c.put(&e.key, &e.payload, &e.encoding, e.timestamp);
    }

    fn all() -> OwnedKeyExpr {
        OwnedKeyExpr::new("atoc/w/**").unwrap()
    }

    #[test]
    fn latest_wins_by_timestamp_else_by_arrival() {
        let mut c = LatestCache::new(keys(), 8);
        put(&mut c, truth_entry(1, WireFormat::Postcard, Some(10)));
        put(&mut c, truth_entry(3, WireFormat::Postcard, Some(30)));
        put(&mut c, truth_entry(2, WireFormat::Postcard, Some(20)));
        let found = c.matching(&all(), &all());
        assert_eq!(found.len(), 1);
        assert_eq!(
            stamp_of(&found[0]),
            3,
            "an older timestamp does not replace a newer one"
        );
        // Without timestamps, the last to arrive wins.
        put(&mut c, truth_entry(5, WireFormat::Json, None));
        put(&mut c, truth_entry(4, WireFormat::Json, None));
        assert_eq!(stamp_of(&c.matching(&all(), &all())[0]), 4);
        let s = c.stats();
        assert_eq!((s.stored, s.stale, s.queries, s.replies), (4, 1, 2, 2));
        assert_eq!(c.len(), 1);
    }

    #[test]
    fn bounded_in_keys_and_payload_size_and_counted() {
        let mut c = LatestCache::new(keys(), 2);
        let m = truth(1);
        let (bytes, enc) = (
            encode(&m, WireFormat::Postcard),
            encoding_for(&m, WireFormat::Postcard),
        );
        for robot in ["a", "b", "c", "d"] {
            let key = keys().truth_ugv(&Id::new(robot).unwrap());
            put(&mut c, entry(&key, bytes.clone(), &enc, None));
        }
        assert_eq!(c.len(), 2, "never more than max_keys keys");
        // A held key still updates when full.
        put(
            &mut c,
            entry("atoc/w/truth/ugv/a", bytes.clone(), &enc, None),
        );
        put(
            &mut c,
            entry("atoc/w/clock", vec![0; MAX_PAYLOAD_BYTES + 1], &enc, None),
        );
        let s = c.stats();
        assert_eq!((s.stored, s.refused_full, s.refused_too_large), (3, 2, 1));
        c.delete("atoc/w/truth/ugv/a");
        c.delete("atoc/w/truth/ugv/a");
        assert_eq!((c.len(), c.stats().deleted), (1, 1));
    }

    #[test]
    fn keeps_only_the_worlds_published_keys_with_a_protocol_encoding() {
        let mut c = LatestCache::new(keys(), 16);
        let m = truth(1);
        let (bytes, enc) = (
            encode(&m, WireFormat::Json),
            encoding_for(&m, WireFormat::Json),
        );
        for key in [
            "atoc/w/nmpc/solve/node0",
            "atoc/w/alive/agent/ugv0",
            "atoc/other/truth/uav",
            "atoc/w/truth/nothing",
        ] {
            put(&mut c, entry(key, bytes.clone(), &enc, None));
        }
        put(
            &mut c,
            entry("atoc/w/truth/uav", bytes.clone(), "text/plain", None),
        );
        assert!(c.is_empty());
        assert_eq!(c.stats().refused_key, 5);
        // A held key's update with a foreign encoding is refused too; the value stays.
        put(&mut c, entry("atoc/w/truth/uav", bytes.clone(), &enc, None));
        put(
            &mut c,
            entry("atoc/w/truth/uav", b"hi".to_vec(), "text/plain", None),
        );
        assert_eq!(
            (c.len(), c.stats().refused_key, c.stats().stored),
            (1, 6, 1)
        );
        assert_eq!(stamp_of(&c.matching(&all(), &all())[0]), 1);
    }

    #[test]
    fn a_query_gets_the_intersecting_keys_of_its_family_as_json() {
        let mut c = LatestCache::new(keys(), 16);
        put(&mut c, truth_entry(7, WireFormat::Postcard, None));
        let m = truth(1);
        let ugv = keys().truth_ugv(&Id::new("ugv0").unwrap());
        // A postcard payload that does not decode is held (the cache does not decode on the
        // hot path) and reported when asked for.
        put(
            &mut c,
            entry(
                &ugv,
                vec![0xff; 3],
                &encoding_for(&m, WireFormat::Postcard),
                None,
            ),
        );
        let truth_family = OwnedKeyExpr::new("atoc/w/truth/**").unwrap();
        let clock_family = OwnedKeyExpr::new("atoc/w/clock").unwrap();
        let uav = OwnedKeyExpr::new("atoc/w/truth/uav").unwrap();
        let found = c.matching(&uav, &truth_family);
        assert_eq!(found.len(), 1);
        assert_eq!(stamp_of(&found[0]), 7, "postcard in, JSON out");
        assert_eq!(c.matching(&all(), &truth_family).len(), 2);
        assert!(c.matching(&all(), &clock_family).is_empty());
        let bad = c.matching(&OwnedKeyExpr::new(ugv).unwrap(), &truth_family);
        assert!(as_json(&bad[0]).is_err());
    }

    #[test]
    fn the_families_cover_every_cached_key_and_no_other() {
        let k = keys();
        let kinds = KeyKind::examples();
        for kind in &kinds {
            let key = OwnedKeyExpr::new(k.key(kind)).unwrap();
            let covering = FAMILIES
                .iter()
                .filter(|f| {
                    OwnedKeyExpr::new(format!("{}/{f}", k.prefix()))
                        .unwrap()
                        .intersects(&key)
                })
                .count();
            let want = usize::from(is_cached(kind));
            assert_eq!(covering, want, "{key}: {covering} families");
        }
    }
}
