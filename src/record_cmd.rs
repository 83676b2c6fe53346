//! `atoc record --out FILE.mcap [KEYEXPR]`: every sample into an MCAP file
//! (`atoc_inspect::Recorder`) until `--duration-s` or Ctrl-C, which finish the file.

use std::path::PathBuf;

use anyhow::Context;
use atoc_bus::ZenohArgs;
use atoc_inspect::{Recorder, session};
use atoc_protocol::DEFAULT_WORLD;
use clap::Args;

#[derive(Args, Debug)]
pub struct RecordArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The MCAP file to write (replaced if it exists).
    #[arg(long)]
    pub out: PathBuf,
    /// The key expression to record [default: `atoc/<world>/**`].
    #[arg(value_name = "KEYEXPR")]
    pub key_expr: Option<String>,
    /// The world of the default key expression (the file's `world` metadata).
    #[arg(long, env = "ATOC_WORLD", default_value = DEFAULT_WORLD)]
    pub world: String,
    /// Stop after this many seconds (Ctrl-C stops too).
    #[arg(long)]
    pub duration_s: Option<f64>,
}

pub fn run(args: RecordArgs) -> anyhow::Result<()> {
    let key_expr = args
        .key_expr
        .clone()
        .unwrap_or_else(|| format!("atoc/{}/**", args.world));
    let duration = args
        .duration_s
        .map(|s| session::seconds("--duration-s", s))
        .transpose()?;
    let rt = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    let report = rt.block_on(async {
        let s = session::open(&args.zenoh).await?;
        let recorded = async {
            let recorder = Recorder::start(&s, &key_expr, &args.out, &args.world).await?;
            tokio::select! {
                () = session::until_signal() => {}
                () = sleep_or_forever(duration) => {}
            }
            recorder.finish().await
        };
        let report = recorded.await;
        session::close(s).await;
        anyhow::Ok(report?)
    });
    let r = report.with_context(|| format!("atoc record {key_expr}"))?;
    eprintln!(
        "atoc record: {} messages on {} channels to {} ({} undecodable, {} of another type)",
        r.counts.messages,
        r.counts.channels,
        r.path.display(),
        r.counts.undecodable,
        r.counts.wrong_type
    );
    Ok(())
}

async fn sleep_or_forever(d: Option<std::time::Duration>) {
    match d {
        Some(d) => tokio::time::sleep(d).await,
        None => std::future::pending().await,
    }
}
