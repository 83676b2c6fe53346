//! The `atoc` command: subcommands over the workspace's libraries.
pub mod bench;
pub mod bench_cmd;
pub mod cli;
pub mod evaluate;
pub mod health_cmd;
pub mod instance;
pub mod router_cmd;
pub mod run;
pub mod solve_cmd;
pub mod train;
