use clap::Parser;

fn main() -> std::process::ExitCode {
    // Before any thread starts; the router, `run` and the benches open zenoh sessions.
    atoc_bus::session::use_default_zenoh_runtime();
    let cli = atoc::cli::Cli::parse();
    let format = cli.logging.log_format;
    let outcome = atoc_bus::binary::init_tracing(cli.log.as_deref(), format)
        .map_err(anyhow::Error::msg)
        .and_then(|()| atoc::cli::run(cli));
    atoc_bus::binary::exit_code(outcome)
}
