//! `atoc echo`, `atoc list`, `atoc record` and `atoc run --record`, against live chases and
//! in-process runs; helpers for watching a command's output as it comes.

mod cli;
mod echo;
mod list;
mod record;

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, ExitStatus};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use atoc_bus::{ZenohArgs, ZenohMode};

/// Reads a child's stdout line by line on a thread, each line with the wall time it was
/// read (ns since the UNIX epoch).
pub struct Lines {
    rx: Receiver<(String, u64)>,
    pub all: Vec<(String, u64)>,
}

impl Lines {
    pub fn of(child: &mut Child) -> Lines {
        let out = child.stdout.take().expect("stdout piped");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines() {
                let Ok(line) = line else { break };
                if tx.send((line, atoc_inspect::sample::wall_ns())).is_err() {
                    break;
                }
            }
        });
        Lines {
            rx,
            all: Vec::new(),
        }
    }

    /// Waits (≤ `timeout`) for a line satisfying `pred`; true when one came.
    pub fn wait_for(&mut self, timeout: Duration, pred: impl Fn(&str) -> bool) -> bool {
        let deadline = Instant::now() + timeout;
        if self.all.iter().any(|(l, _)| pred(l)) {
            return true;
        }
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(l) => {
                    let hit = pred(&l.0);
                    self.all.push(l);
                    if hit {
                        return true;
                    }
                }
                Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => return false,
            }
        }
    }

    /// Everything until the output closes (≤ `timeout`).
    pub fn drain(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(l) => self.all.push(l),
                Err(RecvTimeoutError::Disconnected) => return,
                Err(RecvTimeoutError::Timeout) => panic!("output still open after {timeout:?}"),
            }
        }
    }

    /// The lines parsed as JSON (every line must be).
    pub fn json(&self) -> Vec<serde_json::Value> {
        self.all
            .iter()
            .map(|(l, _)| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
            .collect()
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
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(s) = child.try_wait().expect("child status") {
            return s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("still running after {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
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
    let d = std::env::temp_dir().join(format!("atoc-inspect-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
