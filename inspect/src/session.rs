//! The observers' zenoh session: the shared connection flags, with the connection attempts of
//! a client bounded (a service's client retries its router forever; a tool must give up).

use std::time::Duration;

use atoc_bus::{ZenohArgs, ZenohMode};
use zenoh::Session;

use crate::error::InspectError;

/// How long a client tries to reach its router before the command fails.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);

/// Opens the session `zenoh` describes; a client gives up after [`CONNECT_TIMEOUT`].
pub async fn open(zenoh: &ZenohArgs) -> Result<Session, InspectError> {
    let mut cfg = zenoh
        .to_zenoh_config()
        .map_err(|e| InspectError::Config(e.to_string()))?;
    if zenoh.mode == Some(ZenohMode::Client) {
        cfg.insert_json5(
            "connect/timeout_ms",
            &CONNECT_TIMEOUT.as_millis().to_string(),
        )
        .map_err(|e| InspectError::Config(format!("connect/timeout_ms: {e}")))?;
    }
    atoc_bus::open(cfg).await.map_err(|e| {
        InspectError::Zenoh(format!(
            "opening the session (is the router reachable? --connect {:?}): {e}",
            zenoh.connect
        ))
    })
}

/// `key_expr` as a zenoh key expression, or a clear error.
pub fn key_expr(key_expr: &str) -> Result<zenoh::key_expr::KeyExpr<'static>, InspectError> {
    zenoh::key_expr::KeyExpr::try_from(key_expr.to_string()).map_err(|e| InspectError::KeyExpr {
        key_expr: key_expr.to_string(),
        reason: e.to_string(),
    })
}

/// How long closing a session may take before the command exits anyway.
pub const CLOSE_TIMEOUT: Duration = Duration::from_secs(2);

/// Closes `session`, giving up after [`CLOSE_TIMEOUT`] (the router is told, time permitting).
pub async fn close(session: Session) {
    if tokio::time::timeout(CLOSE_TIMEOUT, session.close())
        .await
        .is_err()
    {
        tracing::warn!("closing the zenoh session timed out");
    }
}

/// Resolves at SIGINT (Ctrl-C) or SIGTERM; never, if the signals cannot be waited for. Needs
/// a tokio runtime.
pub async fn until_signal() {
    let mut stop = atoc_bus::binary::stop_on_signals();
    if stop.wait_for(|s| *s).await.is_err() {
        std::future::pending::<()>().await;
    }
}

/// Longest `--duration-s` / `--window-s` accepted (one day).
pub const MAX_SECONDS: f64 = 86_400.0;

/// A command-line number of seconds (`flag` names it in the error) as a duration.
pub fn seconds(flag: &'static str, s: f64) -> Result<Duration, InspectError> {
    if s.is_finite() && s > 0.0 && s <= MAX_SECONDS {
        Ok(Duration::from_secs_f64(s))
    } else {
        Err(InspectError::Seconds {
            flag,
            got: s,
            max: MAX_SECONDS,
        })
    }
}
