//! The `atoc` command: subcommands over the workspace's libraries.
pub mod bench;
pub mod bench_cmd;
pub mod certs;
pub mod cli;
pub mod echo_cmd;
pub mod evaluate;
pub mod health_cmd;
pub mod instance;
pub mod list_cmd;
pub mod plot_cmd;
pub mod record_cmd;
pub mod router_cache;
pub mod router_cmd;
pub mod router_rest;
pub mod run;
pub mod solve_cmd;
pub mod train;
