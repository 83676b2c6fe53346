//! The `atoc` command: subcommands over the workspace's libraries.
pub mod bench;
pub mod bench_cmd;
pub mod cli;
pub mod clock;
pub mod instance;
pub mod solve_cmd;
