//! The `atoc` command: subcommands over the workspace's libraries.
pub mod bench;
pub mod bench_cmd;
pub mod chase_metrics;
pub mod cli;
pub mod evaluate;
pub mod instance;
pub mod router_cmd;
pub mod run;
pub mod solve_cmd;
pub mod train;
