//! `atoc list`: the live services of a world (their liveliness tokens `alive/<role>/<id>`)
//! and every key seen over a window with its message type and rate, like `ros2 topic list`
//! and `ros2 topic hz` together.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use atoc_protocol::{KeyKind, Keys, WireFormat, parse_key};
use serde::Serialize;
use zenoh::Session;

use crate::error::InspectError;
use crate::sample::decode_sample;

/// What to list.
#[derive(Debug, Clone)]
pub struct ListOptions {
    pub world: String,
    /// How long to count samples; the liveliness query gets the same time.
    pub window: Duration,
}

/// A world's services and keys.
#[derive(Debug, Clone, Serialize)]
pub struct Listing {
    pub world: String,
    /// The window the rates are over (s).
    pub window_s: f64,
    /// Sorted by role, then id.
    pub services: Vec<Service>,
    /// Sorted by key.
    pub keys: Vec<KeyStats>,
}

/// A live service.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct Service {
    pub role: String,
    pub id: String,
}

/// One key over the window.
#[derive(Debug, Clone, Serialize)]
pub struct KeyStats {
    pub key: String,
    /// The message type, from the encoding's schema suffix or the first sample that decodes.
    pub kind: Option<String>,
    /// The wire format (`postcard`, `json`), when the encoding is one of ours.
    pub format: Option<String>,
    pub count: u64,
    /// `count` over the window (Hz).
    pub rate_hz: f64,
    /// Mean payload size (bytes).
    pub mean_bytes: f64,
}

#[derive(Default)]
struct Acc {
    kind: Option<String>,
    format: Option<String>,
    count: u64,
    bytes: u64,
}

/// Counts the samples under `atoc/<world>/` for `opts.window` while asking for the world's
/// liveliness tokens (answers within the window).
pub async fn list(session: &Session, opts: &ListOptions) -> Result<Listing, InspectError> {
    let keys = Keys::new(&opts.world).map_err(|e| InspectError::World {
        world: opts.world.clone(),
        reason: e.to_string(),
    })?;
    let seen: Arc<Mutex<BTreeMap<String, Acc>>> = Arc::default();
    let cb_seen = seen.clone();
    let subscriber = session
        .declare_subscriber(crate::session::key_expr(&format!("{}/**", keys.prefix()))?)
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            let mut seen = cb_seen.lock().unwrap_or_else(PoisonError::into_inner);
            let acc = seen.entry(key.to_string()).or_default();
            acc.count += 1;
            acc.bytes += sample.payload().len() as u64;
            if acc.kind.is_none() {
                // Decoded until one sample tells the type: the rest are only counted.
                let encoding = sample.encoding().to_string();
                let payload = sample.payload().to_bytes();
                acc.format = WireFormat::from_encoding(&encoding)
                    .ok()
                    .map(|(f, _)| f.to_string());
                let line = decode_sample(key, &encoding, &payload);
                acc.kind = line.message().map(|m| m.kind().to_string());
            }
        })
        .await
        .map_err(|e| InspectError::Zenoh(e.to_string()))?;
    let started = Instant::now();
    let services = live(session, &keys, opts.window);
    let (services, ()) = tokio::join!(services, tokio::time::sleep(opts.window));
    let window_s = started.elapsed().as_secs_f64();
    drop(subscriber);
    let seen = std::mem::take(&mut *seen.lock().unwrap_or_else(PoisonError::into_inner));
    let keys = seen
        .into_iter()
        .map(|(key, a)| KeyStats {
            key,
            kind: a.kind,
            format: a.format,
            count: a.count,
            rate_hz: a.count as f64 / window_s,
            mean_bytes: a.bytes as f64 / a.count.max(1) as f64,
        })
        .collect();
    Ok(Listing {
        world: opts.world.clone(),
        window_s,
        services: services?,
        keys,
    })
}

/// The world's liveliness tokens, answered within `timeout`.
async fn live(
    session: &Session,
    keys: &Keys,
    timeout: Duration,
) -> Result<Vec<Service>, InspectError> {
    let replies = session
        .liveliness()
        .get(format!("{}/alive/**", keys.prefix()))
        .timeout(timeout)
        .await
        .map_err(|e| InspectError::Zenoh(e.to_string()))?;
    let mut found = Vec::new();
    let collect = async {
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            match parse_key(sample.key_expr().as_str()).map(|p| p.kind) {
                Ok(KeyKind::Alive { role, id }) => found.push(Service {
                    role: role.to_string(),
                    id: id.into_string(),
                }),
                _ => tracing::debug!(key = %sample.key_expr(), "not a service token"),
            }
        }
    };
    // zenoh closes the replies at its timeout; this bounds a stalled runtime too.
    let _ = tokio::time::timeout(timeout + Duration::from_millis(100), collect).await;
    found.sort();
    found.dedup();
    Ok(found)
}

impl Listing {
    /// The listing as text: services, then keys with type, count and rate.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "world {}: {} services", self.world, self.services.len());
        let _ = writeln!(s, "  {:<14} ID", "ROLE");
        for svc in &self.services {
            let _ = writeln!(s, "  {:<14} {}", svc.role, svc.id);
        }
        let width = self
            .keys
            .iter()
            .map(|k| k.key.len())
            .max()
            .unwrap_or(3)
            .max(3);
        let _ = writeln!(s, "{} keys over {:.1} s", self.keys.len(), self.window_s);
        let _ = writeln!(
            s,
            "  {:<width$} {:<15} {:<8} {:>8} {:>9} {:>7}",
            "KEY", "TYPE", "FORMAT", "COUNT", "RATE_HZ", "BYTES"
        );
        for k in &self.keys {
            let _ = writeln!(
                s,
                "  {:<width$} {:<15} {:<8} {:>8} {:>9.1} {:>7.0}",
                k.key,
                k.kind.as_deref().unwrap_or("?"),
                k.format.as_deref().unwrap_or("?"),
                k.count,
                k.rate_hz,
                k.mean_bytes
            );
        }
        s
    }
}
