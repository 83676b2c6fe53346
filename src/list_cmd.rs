//! `atoc list`: a world's live services and its keys with their rates
//! (`atoc_inspect::list`), as a table or JSON.

use anyhow::Context;
use atoc_bus::ZenohArgs;
use atoc_inspect::{ListOptions, session};
use atoc_protocol::DEFAULT_WORLD;
use clap::Args;

#[derive(Args, Debug)]
pub struct ListArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The world to list.
    #[arg(long, env = "ATOC_WORLD", default_value = DEFAULT_WORLD)]
    pub world: String,
    /// Seconds to count samples over.
    #[arg(long, default_value_t = 2.0)]
    pub window_s: f64,
    /// JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: ListArgs) -> anyhow::Result<()> {
    let opts = ListOptions {
        world: args.world.clone(),
        window: session::seconds("--window-s", args.window_s)?,
    };
    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    let listing = rt.block_on(async {
        let s = session::open(&args.zenoh).await?;
        let listing = atoc_inspect::list(&s, &opts).await;
        session::close(s).await;
        listing
    });
    let listing = listing.with_context(|| format!("atoc list --world {}", args.world))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&listing)?);
    } else {
        print!("{}", listing.table());
    }
    Ok(())
}
