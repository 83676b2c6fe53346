//! `atoc echo`, `atoc list`, `atoc record` and `atoc run --record`, against live chases and
//! in-process runs; helpers for watching a command's output as it comes.

mod cli;
mod echo;
mod list;
mod record;

use std::io::{BufRead, BufReader};

use std::process::Child;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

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

pub use crate::common::procs::{KillOnDrop, interrupt, wait};
pub use crate::common::{client, scratch};
