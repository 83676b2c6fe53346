//! Shared by the integration tests of the `atoc` binary.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::time::Duration;

use atoc_bus::{ZenohArgs, ZenohMode};

/// Runs the `atoc` binary with warnings-only logs.
pub fn atoc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_atoc"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run atoc")
}

/// A zenoh client of the router at `endpoint`, opened within 30 s.
pub async fn client(endpoint: &str) -> zenoh::Session {
    let z = ZenohArgs {
        mode: Some(ZenohMode::Client),
        connect: vec![endpoint.to_string()],
        ..ZenohArgs::default()
    };
    tokio::time::timeout(
        Duration::from_secs(30),
        atoc_bus::open(z.to_zenoh_config().unwrap()),
    )
    .await
    .expect("open timed out")
    .expect("open")
}

/// A fresh directory for one test's files.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("atoc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub mod chase;
pub mod fault_proxy;
pub mod netns;
pub mod procs;
pub mod readme;
