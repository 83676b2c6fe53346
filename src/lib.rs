//! The `atoc` command: subcommands over the workspace's libraries.
pub mod cli;
