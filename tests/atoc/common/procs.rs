//! Service processes for the multi-process tests: the binaries next to `atoc`, children
//! killed however the test ends, free loopback ports.

use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

/// A workspace binary next to `atoc` (built by `cargo test --workspace`).
pub fn bin(name: &str) -> PathBuf {
    let atoc = PathBuf::from(env!("CARGO_BIN_EXE_atoc"));
    let p = atoc.with_file_name(name);
    assert!(
        p.exists(),
        "{} not built: run the workspace tests (`cargo test --workspace`)",
        p.display()
    );
    p
}

/// Kills its children when the test ends, however it ends.
#[derive(Default)]
pub struct Procs(pub Vec<(String, Child)>);

impl Procs {
    /// Starts `name` (a workspace binary) with warnings-only logs.
    pub fn spawn(&mut self, name: &str, args: &[&str], stdout: Stdio) {
        let child = Command::new(bin(name))
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name}: {e}"));
        self.0.push((name.to_string(), child));
    }

    /// Starts `atoc router` listening on `endpoint` for `world` (it stops by itself after 120 s
    /// should the test hang).
    pub fn spawn_router(&mut self, endpoint: &str, world: &str) {
        let args = [
            "router",
            "--listen",
            endpoint,
            "--world",
            world,
            "--run-for-s",
            "120",
        ];
        self.spawn("atoc", &args, Stdio::null());
    }

    /// Kills (SIGKILL) and reaps the first child named `name`; false when there is none.
    pub fn kill(&mut self, name: &str) -> bool {
        let Some(i) = self.0.iter().position(|(n, _)| n == name) else {
            return false;
        };
        let (_, mut c) = self.0.remove(i);
        let _ = c.kill();
        let _ = c.wait();
        true
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        for (_, c) in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A loopback port free now (the OS may hand it out again later: use it at once).
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Held by every test that runs a chase across processes on the realtime clock (or that
/// must not share the two cores with one): such tests run one at a time.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}
