use clap::Parser;

fn main() -> anyhow::Result<()> {
    // Before any thread starts; the router, `run` and the benches open zenoh sessions.
    atoc_bus::session::use_default_zenoh_runtime();
    let cli = atoc::cli::Cli::parse();
    atoc_bus::binary::init_tracing(cli.log.as_deref()).map_err(anyhow::Error::msg)?;
    atoc::cli::run(cli)
}
