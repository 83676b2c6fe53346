//! `atoc router`: a zenoh session in router mode, for deployments where no `zenohd` is
//! installed. Services connect to it in client mode. `--rest-http-port` adds zenoh's REST API
//! ([`crate::router_rest`]).

use std::time::Duration;

use anyhow::Context;
use atoc_bus::{ZenohArgs, ZenohMode};
use clap::Args;

use crate::router_cache::DEFAULT_MAX_KEYS;
use crate::router_rest::{RestPort, RouterSession};

#[derive(Args, Debug)]
pub struct RouterArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// World whose liveliness key the router announces.
    #[arg(long, env = "ATOC_WORLD", default_value = "default")]
    pub world: String,
    /// Router id in the liveliness key `alive/router/<id>`.
    #[arg(long, default_value = "router0")]
    pub id: String,
    /// Stop after this many seconds (for tests); default: until Ctrl-C.
    #[arg(long)]
    pub run_for_s: Option<f64>,
    /// zenoh's REST API on this HTTP port (zenohd's flag): a port (every interface),
    /// IPv4:PORT, or `none`. GETs of the world's data keys answer from a latest-value cache.
    #[arg(long, env = "ATOC_REST_HTTP_PORT", default_value = "none")]
    pub rest_http_port: RestPort,
    /// The router's access control: zenoh's `access_control` (JSON5), e.g. the `acl.json5`
    /// that `atoc certs` writes. Subjects are certificate common names, so it needs TLS.
    #[arg(long, env = "ATOC_ACL", requires = "tls_ca")]
    pub acl: Option<std::path::PathBuf>,
    /// Keys the latest-value cache holds at most (with REST on); new keys past it are counted
    /// and not kept.
    #[arg(long, default_value_t = DEFAULT_MAX_KEYS)]
    pub rest_cache_keys: usize,
}

/// Default listen endpoint when none is given.
pub const DEFAULT_LISTEN: &str = "tcp/0.0.0.0:7447";

/// How long tasks still running get to end once the router closed.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(1);

pub fn run(args: RouterArgs) -> anyhow::Result<()> {
    // Multi-threaded: closing the REST server blocks one of its threads (block_in_place).
    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    let result = rt.block_on(async move {
        let mut zargs = args.zenoh.clone();
        zargs.mode = Some(ZenohMode::Router);
        if zargs.listen.is_empty() {
            zargs.listen = vec![DEFAULT_LISTEN.to_string()];
        }
        let mut cfg = zargs.to_zenoh_config().context("router configuration")?;
        if let Some(path) = &args.acl {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            cfg.insert_json5("access_control", &text)
                .map_err(|e| anyhow::anyhow!("{e}"))
                .with_context(|| format!("access control {}", path.display()))?;
        }
        // SIGINT or SIGTERM (a container's stop), watched from before the router opens: one
        // that comes while it starts stops it once up, never by the default action.
        let stop = args
            .run_for_s
            .is_none()
            .then(atoc_bus::binary::stop_on_signals);
        let keys = atoc_protocol::Keys::new(&args.world).context("world id")?;
        let id = atoc_protocol::Id::new(args.id.clone()).context("router id")?;
        let router =
            RouterSession::open(cfg, args.rest_http_port, keys.clone(), args.rest_cache_keys)
                .await?;
        let token = router
            .session
            .liveliness()
            .declare_token(keys.alive(atoc_protocol::Role::Router, &id))
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("declaring the liveliness token")?;
        tracing::info!(listen = ?zargs.listen, zid = %router.session.zid(), "router up");
        match stop {
            Some(mut stop) => {
                let _ = stop.wait_for(|s| *s).await;
            }
            None => {
                let s = args.run_for_s.unwrap_or_default();
                tokio::time::sleep(Duration::from_secs_f64(s)).await
            }
        }
        drop(token);
        router.close().await
    });
    rt.shutdown_timeout(SHUTDOWN_GRACE);
    result
}
