//! Shared by the integration tests of the `atoc` binary.

use std::process::{Command, Output};

/// Runs the `atoc` binary with warnings-only logs.
pub fn atoc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_atoc"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run atoc")
}

pub mod chase;
pub mod fault_proxy;
pub mod netns;
pub mod procs;
pub mod readme;
