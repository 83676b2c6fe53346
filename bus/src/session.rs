//! Building a zenoh configuration from [`ZenohArgs`], zenoh's thread layout, and opening a
//! session with a timeout.

use std::time::Duration;

use crate::args::{ZenohArgs, ZenohMode};
use crate::error::BusError;

/// The environment variable zenoh reads its thread layout from (RON), once, at first use.
pub const ZENOH_RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// The thread layout the services use unless [`ZENOH_RUNTIME_ENV`] is set: one receiving
/// thread that also runs zenoh's timers, accept loop and application tasks, and a sending
/// thread. Zenoh's default (two receiving threads, and a thread each for timers, accepting and
/// application tasks) wakes more threads per message: a `get` through a router took ~39
/// context switches on a 2-core machine, against ~20 here, and its p50 dropped by about a third
/// (docs/bench-remote.md). Sending keeps its own thread: a receiving thread blocked on a full
/// send queue must not be the one that drains it. `ZENOH_RUNTIME='()'` restores zenoh's default.
pub const DEFAULT_ZENOH_RUNTIME: &str =
    "(rx: (worker_threads: 1), net: (handover: rx), app: (handover: rx), acc: (handover: rx))";

/// Sets [`ZENOH_RUNTIME_ENV`] to [`DEFAULT_ZENOH_RUNTIME`] unless it is set. Call first thing
/// in `main`, before any thread starts (a tokio runtime included): the environment is only
/// changed while the process has a single thread; otherwise zenoh's own default applies.
pub fn use_default_zenoh_runtime() {
    if std::env::var_os(ZENOH_RUNTIME_ENV).is_some() || thread_count() != Some(1) {
        return;
    }
    // SAFETY: this process has one thread (counted just above, and only this thread can start
    // another), so nothing reads or writes the environment concurrently.
    unsafe { std::env::set_var(ZENOH_RUNTIME_ENV, DEFAULT_ZENOH_RUNTIME) };
}

/// Threads of this process, where the OS tells (Linux).
fn thread_count() -> Option<usize> {
    std::fs::read_dir("/proc/self/task").ok().map(|d| d.count())
}

/// How long `open` may take before it is reported as a failure.
pub const OPEN_TIMEOUT: Duration = Duration::from_secs(20);

fn set(cfg: &mut zenoh::Config, key: &str, json5: &str) -> Result<(), BusError> {
    cfg.insert_json5(key, json5).map_err(|e| BusError::Config {
        key: key.to_string(),
        reason: e.to_string(),
    })
}

fn json_str(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| json_str(s)).collect();
    format!("[{}]", quoted.join(","))
}

impl ZenohArgs {
    /// The zenoh configuration these arguments describe. Order: the file, then the named
    /// options, then each `--zenoh-set`.
    pub fn to_zenoh_config(&self) -> Result<zenoh::Config, BusError> {
        let mut cfg = match &self.zenoh_config {
            Some(path) => zenoh::Config::from_file(path).map_err(|e| BusError::Config {
                key: path.display().to_string(),
                reason: e.to_string(),
            })?,
            None => zenoh::Config::default(),
        };
        let mode = self.mode.unwrap_or(ZenohMode::Peer);
        set(&mut cfg, "mode", &format!("\"{}\"", mode.as_str()))?;
        if self.isolated {
            // A peer listens on an ephemeral TCP port by default; an isolated session must not.
            set(&mut cfg, "listen/endpoints", "[]")?;
        }
        if !self.connect.is_empty() {
            set(&mut cfg, "connect/endpoints", &json_list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set(&mut cfg, "listen/endpoints", &json_list(&self.listen))?;
        }
        if mode == ZenohMode::Client {
            // Retry forever: services may start before their router (compose, systemd).
            set(&mut cfg, "connect/timeout_ms", "-1")?;
            // And soon after a lost router comes back: zenoh's default (1 s, then doubling)
            // left a chase 2 s without commands after a 1 s router restart; 0.1 s doubling to
            // 0.4 s resumed it in 0.1 s (the router-restart fault test).
            set(
                &mut cfg,
                "connect/retry",
                "{period_init_ms: 100, period_max_ms: 400, period_increase_factor: 2}",
            )?;
        }
        set(
            &mut cfg,
            "scouting/multicast/enabled",
            if self.multicast_scouting {
                "true"
            } else {
                "false"
            },
        )?;
        self.apply_tls(&mut cfg)?;
        for kv in &self.set {
            let (k, v) = kv.split_once('=').ok_or_else(|| BusError::Config {
                key: kv.clone(),
                reason: "expected KEY=JSON5".into(),
            })?;
            set(&mut cfg, k.trim(), v.trim())?;
        }
        Ok(cfg)
    }

    /// Mutual TLS from `--tls-ca/--tls-cert/--tls-key`: the same files serve the listening
    /// side (a router) and the connecting side (a client), and plain links are off, so a
    /// `tcp/` endpoint is refused rather than used without authentication.
    fn apply_tls(&self, cfg: &mut zenoh::Config) -> Result<(), BusError> {
        let Some(ca) = &self.tls_ca else {
            return Ok(());
        };
        let missing = |what: &str| BusError::Config {
            key: format!("--tls-{what}"),
            reason: "required with --tls-ca".into(),
        };
        let cert = self.tls_cert.as_ref().ok_or_else(|| missing("cert"))?;
        let key = self.tls_key.as_ref().ok_or_else(|| missing("key"))?;
        for path in [ca, cert, key] {
            // zenoh reads the files when a link opens; a typo is reported here, at start.
            std::fs::metadata(path).map_err(|e| BusError::Config {
                key: path.display().to_string(),
                reason: e.to_string(),
            })?;
        }
        let one = |p: &std::path::Path| json_str(&p.display().to_string());
        set(cfg, "transport/link/protocols", "[\"tls\"]")?;
        let tls = "transport/link/tls";
        set(cfg, &format!("{tls}/root_ca_certificate"), &one(ca))?;
        set(cfg, &format!("{tls}/listen_certificate"), &one(cert))?;
        set(cfg, &format!("{tls}/listen_private_key"), &one(key))?;
        set(cfg, &format!("{tls}/connect_certificate"), &one(cert))?;
        set(cfg, &format!("{tls}/connect_private_key"), &one(key))?;
        set(cfg, &format!("{tls}/enable_mtls"), "true")?;
        // A certificate that expires ends its links, instead of running on.
        set(cfg, &format!("{tls}/close_link_on_expiration"), "true")
    }

    /// An isolated in-process session: peer mode, no endpoints, no scouting. Every service
    /// of the embedded run shares one such session, so messages never leave the process.
    pub fn in_process() -> Self {
        Self {
            mode: Some(ZenohMode::Peer),
            isolated: true,
            ..Self::default()
        }
    }
}

/// Open a session, failing after [`OPEN_TIMEOUT`].
pub async fn open(cfg: zenoh::Config) -> Result<zenoh::Session, BusError> {
    match tokio::time::timeout(OPEN_TIMEOUT, zenoh::open(cfg)).await {
        Ok(Ok(s)) => Ok(s),
        Ok(Err(e)) => Err(BusError::Zenoh(e.to_string())),
        Err(_) => Err(BusError::Timeout {
            what: "opening the zenoh session",
            after: OPEN_TIMEOUT,
        }),
    }
}
