//! Service processes for the multi-process tests: the binaries next to `atoc`, children
//! killed however the test ends, free loopback ports.

use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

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
        self.spawn_with(name, args, stdout, Stdio::inherit());
    }

    /// [`Self::spawn`] with stderr given too.
    pub fn spawn_with(&mut self, name: &str, args: &[&str], stdout: Stdio, stderr: Stdio) {
        let child = Command::new(bin(name))
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(stderr)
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

/// Waits (≤ `timeout`) for `child` to exit; kills and reaps it past that and returns `None`.
pub fn wait_or_kill(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(s) = child.try_wait().expect("child status") {
            return Some(s);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// SIGINT (Ctrl-C) to `child`, or, when it is `sh -c` (a README line), to the command it
/// runs: the shell would not pass it on.
pub fn interrupt(child: &Child) {
    let pid = child.id();
    let children =
        std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children")).unwrap_or_default();
    let target = children
        .split_whitespace()
        .next()
        .map_or(pid.to_string(), str::to_string);
    let ok = std::process::Command::new("kill")
        .args(["-INT", &target])
        .status()
        .expect("kill")
        .success();
    assert!(ok, "kill -INT {target}");
}

/// Waits (≤ `timeout`) for `child` to exit; kills it and panics past that.
pub fn wait(child: &mut Child, timeout: Duration) -> ExitStatus {
    wait_or_kill(child, timeout).unwrap_or_else(|| panic!("still running after {timeout:?}"))
}

/// Kills the child however the test ends.
pub struct KillOnDrop(pub Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let pid = self.0.id();
        // A README line runs under `sh -c`: its command first.
        if let Ok(c) = std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children")) {
            for p in c.split_whitespace() {
                let _ = std::process::Command::new("kill")
                    .args(["-KILL", p])
                    .status();
            }
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
