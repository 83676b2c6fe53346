//! What every service binary does around its library's `run`: logging and a stop signal.
//! Kept here so the binaries stay thin and alike.

use std::future::Future;

use thiserror::Error;
use tokio::sync::watch;

use crate::{Bus, BusError, ServiceArgs};

/// Logs to stderr (stdout carries reports), filtered by `filter` if given, else `RUST_LOG`,
/// else info; colours only on a terminal. Call once, from `main`.
pub fn init_tracing(filter: Option<&str>) -> Result<(), String> {
    use std::io::IsTerminal;
    use tracing_subscriber::EnvFilter;
    let filter = match filter {
        Some(f) => EnvFilter::try_new(f).map_err(|e| format!("log filter {f:?}: {e}"))?,
        None => EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
    };
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .try_init()
        .map_err(|e| e.to_string())
}

/// A shutdown flag raised by SIGINT (Ctrl-C) or SIGTERM (`docker stop`). Needs a tokio
/// runtime. A second signal is left to the default handler only after the first was seen.
pub fn stop_on_signals() -> watch::Receiver<bool> {
    let (tx, rx) = watch::channel(false);
    tokio::spawn(async move {
        let wait_term = async {
            #[cfg(unix)]
            {
                use tokio::signal::unix::{SignalKind, signal};
                match signal(SignalKind::terminate()) {
                    Ok(mut s) => {
                        s.recv().await;
                    }
                    Err(_) => std::future::pending::<()>().await,
                }
            }
            #[cfg(not(unix))]
            std::future::pending::<()>().await
        };
        tokio::select! {
            r = tokio::signal::ctrl_c() => {
                if let Err(e) = r {
                    tracing::error!(error = %e, "cannot wait for Ctrl-C");
                    return;
                }
                tracing::info!("SIGINT: stopping");
            }
            () = wait_term => tracing::info!("SIGTERM: stopping"),
        }
        let _ = tx.send(true);
    });
    rx
}

/// Open the session the arguments describe and wrap it as the world's bus.
pub async fn open_bus(
    zenoh: &crate::ZenohArgs,
    world: &str,
    format: atoc_protocol::WireFormat,
) -> Result<crate::Bus, crate::BusError> {
    let keys = atoc_protocol::Keys::new(world).map_err(|e| crate::BusError::Config {
        key: "world".into(),
        reason: e.to_string(),
    })?;
    let session = crate::open(zenoh.to_zenoh_config()?).await?;
    Ok(crate::Bus::new(session, keys, format))
}

/// Close the bus's session (flushes what is queued), failing after [`crate::session::OPEN_TIMEOUT`].
pub async fn close_bus(bus: &crate::Bus) -> Result<(), crate::BusError> {
    match tokio::time::timeout(crate::session::OPEN_TIMEOUT, bus.session().close()).await {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(crate::BusError::Zenoh(e.to_string())),
        Err(_) => Err(crate::BusError::Timeout {
            what: "closing the zenoh session",
            after: crate::session::OPEN_TIMEOUT,
        }),
    }
}

/// Why a service binary stopped with an error.
#[derive(Debug, Error)]
pub enum ServeError<E: std::error::Error + 'static> {
    #[error("opening the zenoh session")]
    Open(#[source] BusError),
    #[error(transparent)]
    Service(E),
    #[error("closing the zenoh session")]
    Close(#[source] BusError),
}

/// A service binary's body: opens the bus `args` describe for `world`, runs `service` with a
/// stop flag raised by SIGINT/SIGTERM, and closes the bus (also after a failed run).
pub async fn serve<R, E, F, Fut>(
    args: &ServiceArgs,
    world: &str,
    service: F,
) -> Result<R, ServeError<E>>
where
    E: std::error::Error + 'static,
    F: FnOnce(Bus, watch::Receiver<bool>) -> Fut,
    Fut: Future<Output = Result<R, E>>,
{
    let bus = open_bus(&args.zenoh, world, args.format)
        .await
        .map_err(ServeError::Open)?;
    let outcome = service(bus.clone(), stop_on_signals()).await;
    let closed = close_bus(&bus).await;
    let out = outcome.map_err(ServeError::Service)?;
    closed.map_err(ServeError::Close)?;
    Ok(out)
}

/// A binary's `main`: [`crate::session::use_default_zenoh_runtime`], then `body` on a
/// multi-thread tokio runtime (what `#[tokio::main]` builds, which would start its threads
/// before the layout is set).
pub fn block_on_main<T, E: From<std::io::Error>>(
    body: impl Future<Output = Result<T, E>>,
) -> Result<T, E> {
    crate::session::use_default_zenoh_runtime();
    tokio::runtime::Runtime::new()?.block_on(body)
}
