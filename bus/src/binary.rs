//! What every service binary does around its library's `run`: logging and a stop signal.
//! Kept here so the binaries stay thin and alike.

use std::future::Future;

use thiserror::Error;
use tokio::sync::watch;

use crate::{Bus, BusError, ServiceArgs};

/// How log lines are written: `text` for people (colours only on a terminal), `json` for
/// log collectors (one object per line: `timestamp`, `level`, `target`, `fields`, `span`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    #[default]
    Text,
    Json,
}

/// The logging flags of every binary, flattened into its `Cli`.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct LogArgs {
    /// Log lines on stderr: `text`, or `json` (one object per line, for containers).
    #[arg(
        long,
        env = "ATOC_LOG_FORMAT",
        value_enum,
        default_value_t,
        global = true
    )]
    pub log_format: LogFormat,
}

/// Logs to stderr (stdout carries reports) in `format`, filtered by `filter` if given, else
/// `RUST_LOG`, else info. Text has colours only when stderr is a terminal and `NO_COLOR` is
/// unset. Call once, from `main`, before any zenoh session: zenoh's plugins install their
/// own subscriber (with colours) when none is set.
pub fn init_tracing(filter: Option<&str>, format: LogFormat) -> Result<(), String> {
    use std::io::IsTerminal;
    use tracing_subscriber::EnvFilter;
    let filter = match filter {
        Some(f) => EnvFilter::try_new(f).map_err(|e| format!("log filter {f:?}: {e}"))?,
        None => EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
    };
    let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    match format {
        LogFormat::Text => builder
            .with_ansi(std::io::stderr().is_terminal() && !no_color)
            .try_init(),
        LogFormat::Json => builder.json().with_ansi(false).try_init(),
    }
    .map_err(|e| e.to_string())?;
    let _ = LOG_FORMAT.set(format);
    Ok(())
}

/// The format [`init_tracing`] set up, for [`exit_code`].
static LOG_FORMAT: std::sync::OnceLock<LogFormat> = std::sync::OnceLock::new();

/// A binary's exit code, 1 on an error. Under `--log-format json` the error is a log line
/// (`{e:#}`: anyhow's causes on one line) so that stderr stays JSON; else it is printed as
/// `main` returning it would (`Error: {e:?}`).
pub fn exit_code<E: std::fmt::Debug + std::fmt::Display>(
    outcome: Result<(), E>,
) -> std::process::ExitCode {
    let Err(e) = outcome else {
        return std::process::ExitCode::SUCCESS;
    };
    match LOG_FORMAT.get() {
        Some(LogFormat::Json) => tracing::error!(error = %format_args!("{e:#}"), "exiting"),
        _ => eprintln!("Error: {e:?}"),
    }
    std::process::ExitCode::FAILURE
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

/// A service binary's `main` once its flags are parsed: logging as `log` says, `body` through
/// [`block_on_main`], and [`exit_code`].
pub fn run_main<E>(
    log: LogArgs,
    body: impl Future<Output = Result<(), E>>,
) -> std::process::ExitCode
where
    E: std::fmt::Debug + std::fmt::Display + From<std::io::Error>,
{
    if let Err(e) = init_tracing(None, log.log_format) {
        eprintln!("Error: {e}");
        return std::process::ExitCode::FAILURE;
    }
    exit_code(block_on_main(body))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        log: LogArgs,
    }

    #[test]
    fn log_format_flag() {
        let parse = |args: &[&str]| Cli::try_parse_from([&["bin"], args].concat());
        // The environment variable would win over the default: only check when unset.
        if std::env::var_os("ATOC_LOG_FORMAT").is_none() {
            assert_eq!(parse(&[]).unwrap().log.log_format, LogFormat::Text);
        }
        let json = parse(&["--log-format", "json"]).unwrap();
        assert_eq!(json.log.log_format, LogFormat::Json);
        let err = parse(&["--log-format", "xml"]).unwrap_err().to_string();
        assert!(err.contains("text") && err.contains("json"), "{err}");
    }
}
