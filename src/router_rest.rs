//! The REST API of `atoc router`: zenoh's REST plugin (crate `zenoh-plugin-rest`, linked in
//! as a static plugin, never loaded from a library) on the router's own runtime, as
//! `zenohd --rest-http-port` runs it, with the admin space on (read only) so that
//! `GET /@/*/router` shows the router, and the latest-value cache ([`crate::router_cache`])
//! so that a GET of a data key answers.
//!
//! zenohd lets `zenoh::open` build its runtime, which loads plugins from libraries; here the
//! runtime is built with a static-only plugin manager, the REST plugin is declared in it and
//! started on a tokio runtime of its own, and the router's session is made on the runtime
//! (`zenoh::session::init`, as zenoh's plugin tests do).

use std::fmt;
use std::net::{Ipv6Addr, SocketAddr, SocketAddrV4};
use std::str::FromStr;
use std::time::Duration;

use anyhow::{Context, bail};
use atoc_bus::session::OPEN_TIMEOUT;
use atoc_protocol::Keys;
use zenoh::Session;
use zenoh::internal::plugins::PluginsManager;
use zenoh::internal::runtime::{Runtime, RuntimeBuilder};

use crate::router_cache::CacheService;

/// The plugin's id: its configuration is `plugins/rest` and its admin-space status
/// `@/<zid>/router/plugins/rest`.
const PLUGIN_ID: &str = "rest";

/// `--rest-http-port`: `none` (off), a port (every interface, IPv6 and IPv4, as zenohd), or
/// `IPv4:PORT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestPort {
    Off,
    Port(u16),
    Addr(SocketAddrV4),
}

impl FromStr for RestPort {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || format!("{s:?}: expected a port, IPv4:PORT or `none`");
        let port = if s.eq_ignore_ascii_case("none") {
            return Ok(RestPort::Off);
        } else if let Ok(p) = s.parse::<u16>() {
            RestPort::Port(p)
        } else if let Ok(a) = s.parse::<SocketAddrV4>() {
            RestPort::Addr(a)
        } else {
            return Err(bad());
        };
        // Port 0 would listen on a port nobody is told.
        match port.addr() {
            Some(a) if a.port() == 0 => Err(format!("{s:?}: the port must be 1–65535")),
            _ => Ok(port),
        }
    }
}

impl fmt::Display for RestPort {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RestPort::Off => f.write_str("none"),
            RestPort::Port(p) => write!(f, "{p}"),
            RestPort::Addr(a) => write!(f, "{a}"),
        }
    }
}

impl RestPort {
    /// The address the HTTP server binds, `None` when off.
    pub fn addr(self) -> Option<SocketAddr> {
        match self {
            RestPort::Off => None,
            RestPort::Port(p) => Some(SocketAddr::new(Ipv6Addr::UNSPECIFIED.into(), p)),
            RestPort::Addr(a) => Some(a.into()),
        }
    }
}

/// How long the REST server's tasks (open event streams included) get to end at close.
const HTTP_SHUTDOWN_GRACE: Duration = Duration::from_secs(1);

/// The router's session, and with REST on, what serves it.
pub struct RouterSession {
    pub session: Session,
    rest: Option<Rest>,
}

/// What REST adds: the router's runtime (a session made on it leaves it open at close), the
/// HTTP server's tokio runtime and the cache.
struct Rest {
    runtime: Runtime,
    http: HttpRuntime,
    cache: CacheService,
}

impl RouterSession {
    /// A router session on `cfg`; with `port` on, the REST plugin and the cache of `keys`'s
    /// world (at most `cache_keys` keys) too. A REST address already in use is an error.
    pub async fn open(
        mut cfg: zenoh::Config,
        port: RestPort,
        keys: Keys,
        cache_keys: usize,
    ) -> anyhow::Result<Self> {
        let Some(addr) = port.addr() else {
            let session = atoc_bus::open(cfg)
                .await
                .context("opening the router session")?;
            return Ok(Self {
                session,
                rest: None,
            });
        };
        // The plugin binds in a task of its own and only logs a failure that comes after its
        // first millisecond: try the address first for a clear error (another process could
        // still take it in between; then the log says so and GETs are refused).
        std::net::TcpListener::bind(addr).with_context(|| {
            format!("REST port {port}: cannot listen on {addr} (choose another --rest-http-port)")
        })?;
        let set = |cfg: &mut zenoh::Config, k: &str, v: &str| {
            cfg.insert_json5(k, v)
                .map_err(|e| anyhow::anyhow!("zenoh setting {k}: {e}"))
        };
        set(&mut cfg, "plugins/rest/http_port", &format!("\"{port}\""))?;
        set(&mut cfg, "adminspace/enabled", "true")?;
        let http = HttpRuntime::new()?;
        let open = async {
            // No plugin at build (and no library loading): the REST plugin starts below.
            let mut runtime = RuntimeBuilder::new(cfg)
                .plugins_manager(PluginsManager::static_plugins_only())
                .build()
                .await
                .map_err(anyhow::Error::from_boxed)
                .context("building the router runtime")?;
            start_plugin(&runtime, &http)?;
            let session = zenoh::session::init(runtime.clone().into())
                .await
                .map_err(anyhow::Error::from_boxed)
                .context("the router session")?;
            runtime
                .start()
                .await
                .map_err(anyhow::Error::from_boxed)
                .context("starting the router (listening)")?;
            anyhow::Ok((runtime, session))
        };
        // On an error the process ends: the runtime is left to it, unclosed (closing it before
        // the plugin's session is dropped would panic).
        let (runtime, session) = tokio::time::timeout(OPEN_TIMEOUT, open)
            .await
            .with_context(|| format!("opening the router took over {OPEN_TIMEOUT:?}"))??;
        let cache = CacheService::declare(&session, keys, cache_keys).await?;
        tracing::info!(%addr, "REST API up (zenoh REST plugin, latest-value cache)");
        Ok(Self {
            session,
            rest: Some(Rest {
                runtime,
                http,
                cache,
            }),
        })
    }

    /// Closes the session, and with REST on, in this order: the cache, the HTTP server (its
    /// tasks hold the plugin's own session, which must go while the router still runs:
    /// zenoh panics on a session dropped after its runtime closed), the router's runtime
    /// (its links: clients see the router leave at once). Each step within [`OPEN_TIMEOUT`].
    pub async fn close(self) -> anyhow::Result<()> {
        let Some(rest) = self.rest else {
            return close_session(self.session).await;
        };
        let (stats, keys) = rest.cache.stats();
        tracing::info!(keys, ?stats, "latest-value cache");
        drop(rest.cache);
        let closed = close_session(self.session).await;
        rest.http.shut_down();
        let runtime = match tokio::time::timeout(OPEN_TIMEOUT, rest.runtime.close()).await {
            Ok(r) => r
                .map_err(anyhow::Error::from_boxed)
                .context("closing the router runtime"),
            Err(_) => Err(anyhow::anyhow!(
                "closing the router runtime took over {OPEN_TIMEOUT:?}"
            )),
        };
        closed.and(runtime)
    }
}

async fn close_session(session: Session) -> anyhow::Result<()> {
    match tokio::time::timeout(OPEN_TIMEOUT, session.close()).await {
        Ok(r) => r
            .map_err(anyhow::Error::from_boxed)
            .context("closing the router session"),
        Err(_) => bail!("closing the router session took over {OPEN_TIMEOUT:?}"),
    }
}

/// Declares the REST plugin in the runtime's plugin manager (where the admin space lists it)
/// and starts it with `http` as the current tokio runtime: the plugin spawns its server on
/// whichever runtime is current.
fn start_plugin(runtime: &Runtime, http: &HttpRuntime) -> anyhow::Result<()> {
    let mut plugins = runtime.plugins_manager();
    plugins.declare_static_plugin::<zenoh_plugin_rest::RestPlugin, _>(PLUGIN_ID, true);
    let plugin = plugins
        .plugin_mut(PLUGIN_ID)
        .and_then(|p| p.loaded_mut())
        .context("the REST plugin, just declared, is missing")?;
    let _current = http.handle().enter();
    plugin
        .start(&runtime.clone().into())
        .map_err(anyhow::Error::from_boxed)
        .context("starting zenoh's REST plugin")?;
    Ok(())
}

/// The HTTP server's tokio runtime, apart from the router's (whose reactor serves the
/// router's links), so that the server can be stopped first. Dropped unstopped (an error
/// path), it is shut down in the background.
struct HttpRuntime(Option<tokio::runtime::Runtime>);

impl HttpRuntime {
    fn new() -> anyhow::Result<Self> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("atoc-rest-http")
            .enable_all()
            .build()
            .context("the REST server's tokio runtime")?;
        Ok(Self(Some(rt)))
    }

    fn handle(&self) -> &tokio::runtime::Handle {
        self.0.as_ref().expect("present until shut down").handle()
    }

    /// Ends the server's tasks (at most [`HTTP_SHUTDOWN_GRACE`]); from async code on a
    /// multi-threaded runtime, whose thread it blocks meanwhile.
    fn shut_down(mut self) {
        if let Some(rt) = self.0.take() {
            tokio::task::block_in_place(|| rt.shutdown_timeout(HTTP_SHUTDOWN_GRACE));
        }
    }
}

impl Drop for HttpRuntime {
    fn drop(&mut self) {
        if let Some(rt) = self.0.take() {
            rt.shutdown_background();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_port_parses_like_zenohd() {
        assert_eq!("none".parse(), Ok(RestPort::Off));
        assert_eq!("NONE".parse(), Ok(RestPort::Off));
        assert_eq!("8000".parse(), Ok(RestPort::Port(8000)));
        assert_eq!(
            "127.0.0.1:8080".parse::<RestPort>().unwrap().addr(),
            Some("127.0.0.1:8080".parse().unwrap())
        );
        assert_eq!(
            RestPort::Port(8000).addr(),
            Some("[::]:8000".parse().unwrap())
        );
        for bad in [
            "",
            "0",
            "127.0.0.1:0",
            "70000",
            "[::1]:8000",
            "localhost:8000",
            "off",
        ] {
            assert!(bad.parse::<RestPort>().is_err(), "{bad:?} accepted");
        }
        for s in ["none", "8000", "10.0.0.2:80"] {
            assert_eq!(s.parse::<RestPort>().unwrap().to_string(), s);
        }
    }
}
