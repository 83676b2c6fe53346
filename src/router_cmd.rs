//! `atoc router`: a zenoh session in router mode, for deployments where no `zenohd` is
//! installed. Services connect to it in client mode.

use anyhow::Context;
use atoc_bus::{ZenohArgs, ZenohMode};
use clap::Args;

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
}

/// Default listen endpoint when none is given.
pub const DEFAULT_LISTEN: &str = "tcp/0.0.0.0:7447";

pub fn run(args: RouterArgs) -> anyhow::Result<()> {
    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    rt.block_on(async move {
        let mut zargs = args.zenoh.clone();
        zargs.mode = Some(ZenohMode::Router);
        if zargs.listen.is_empty() {
            zargs.listen = vec![DEFAULT_LISTEN.to_string()];
        }
        let cfg = zargs.to_zenoh_config().context("router configuration")?;
        let session = atoc_bus::open(cfg)
            .await
            .context("opening the router session")?;
        let keys = atoc_protocol::Keys::new(&args.world).context("world id")?;
        let id = atoc_protocol::Id::new(args.id.clone()).context("router id")?;
        let _token = session
            .liveliness()
            .declare_token(keys.alive(atoc_protocol::Role::Router, &id))
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("declaring the liveliness token")?;
        tracing::info!(listen = ?zargs.listen, zid = %session.zid(), "router up");
        match args.run_for_s {
            Some(s) => tokio::time::sleep(std::time::Duration::from_secs_f64(s)).await,
            // SIGINT or SIGTERM (a container's stop).
            None => {
                let mut stop = atoc_bus::binary::stop_on_signals();
                let _ = stop.wait_for(|s| *s).await;
            }
        }
        session
            .close()
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("closing the router session")?;
        Ok(())
    })
}
