//! `atoc echo [KEYEXPR]`: every sample as one JSON line on stdout (`atoc_inspect::echo`),
//! the counts on stderr at the end.

use anyhow::Context;
use atoc_bus::ZenohArgs;
use atoc_inspect::{EchoOptions, session};
use atoc_protocol::DEFAULT_WORLD;
use clap::Args;

#[derive(Args, Debug)]
pub struct EchoArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The key expression to print [default: `atoc/<world>/**`].
    #[arg(value_name = "KEYEXPR")]
    pub key_expr: Option<String>,
    /// The world of the default key expression.
    #[arg(long, env = "ATOC_WORLD", default_value = DEFAULT_WORLD)]
    pub world: String,
    /// Stop after this many samples.
    #[arg(long)]
    pub count: Option<u64>,
    /// Stop after this many seconds (Ctrl-C stops too).
    #[arg(long)]
    pub duration_s: Option<f64>,
}

pub fn run(args: EchoArgs) -> anyhow::Result<()> {
    let opts = EchoOptions {
        key_expr: args
            .key_expr
            .clone()
            .unwrap_or_else(|| format!("atoc/{}/**", args.world)),
        count: args.count,
        duration: args
            .duration_s
            .map(|s| session::seconds("--duration-s", s))
            .transpose()?,
    };
    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    let counts = rt.block_on(async {
        let s = session::open(&args.zenoh).await?;
        let mut out = std::io::stdout().lock();
        let counts = atoc_inspect::echo(&s, &opts, &mut out, session::until_signal()).await;
        session::close(s).await;
        counts
    });
    let counts = counts.with_context(|| format!("atoc echo {}", opts.key_expr))?;
    eprintln!("atoc echo: {counts}");
    Ok(())
}
