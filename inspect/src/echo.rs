//! `atoc echo`: every sample of a key expression as one JSON line ([`crate::sample`]), until
//! a count, a duration or a stop signal.
//!
//! An observer must not slow the system it watches: the subscriber's callback never waits.
//! Samples queue (up to [`QUEUE_CAPACITY`]) for the printing loop; past that they are dropped
//! and counted (an output slower than the traffic, e.g. a paused terminal).

use std::future::Future;
use std::io::{ErrorKind, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use serde::Serialize;
use tokio::sync::mpsc;
use zenoh::Session;

use crate::error::InspectError;
use crate::sample::OwnedSample;

/// Samples waiting to be printed at most.
pub const QUEUE_CAPACITY: usize = 16_384;

/// When to stop (besides the stop future).
#[derive(Debug, Clone, Default)]
pub struct EchoOptions {
    pub key_expr: String,
    /// Stop after this many lines.
    pub count: Option<u64>,
    /// Stop after this long.
    pub duration: Option<Duration>,
}

/// What was printed, and what was not.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct EchoCounts {
    /// Lines printed (decoded plus undecodable).
    pub samples: u64,
    pub decoded: u64,
    pub undecodable: u64,
    /// Samples dropped because the output fell behind.
    pub dropped: u64,
}

impl std::fmt::Display for EchoCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} samples ({} decoded, {} undecodable), {} dropped",
            self.samples, self.decoded, self.undecodable, self.dropped
        )
    }
}

/// Prints the samples of `opts.key_expr` on `session` to `out`, one JSON line each, until
/// `opts` says or `stop` resolves; a closed output (`| head`) ends it too.
pub async fn echo<W: Write>(
    session: &Session,
    opts: &EchoOptions,
    out: &mut W,
    stop: impl Future<Output = ()>,
) -> Result<EchoCounts, InspectError> {
    let ke = crate::session::key_expr(&opts.key_expr)?;
    let (tx, mut rx) = mpsc::channel::<OwnedSample>(QUEUE_CAPACITY);
    let dropped = Arc::new(AtomicU64::new(0));
    let cb_dropped = dropped.clone();
    let subscriber = session
        .declare_subscriber(ke)
        .callback(move |sample| {
            if tx.try_send(OwnedSample::from_zenoh(&sample)).is_err() {
                cb_dropped.fetch_add(1, Ordering::Relaxed);
            }
        })
        .await
        .map_err(|e| InspectError::Zenoh(e.to_string()))?;
    let mut counts = EchoCounts::default();
    let until = async {
        match opts.duration {
            Some(d) => tokio::time::sleep(d).await,
            None => std::future::pending().await,
        }
    };
    tokio::pin!(stop, until);
    let ended = loop {
        if opts.count.is_some_and(|n| counts.samples >= n) {
            break Ok(());
        }
        let sample = tokio::select! {
            biased;
            () = &mut stop => break Ok(()),
            () = &mut until => break Ok(()),
            s = rx.recv() => match s {
                Some(s) => s,
                None => break Ok(()),
            },
        };
        let line = sample.decode();
        match line.message() {
            Some(_) => counts.decoded += 1,
            None => counts.undecodable += 1,
        }
        tracing::trace!(key = sample.key, "sample");
        counts.samples += 1;
        let written = writeln!(out, "{}", line.to_json()).and_then(|()| {
            // Flush when caught up: a line shows at once, a burst goes out in one write.
            if rx.is_empty() { out.flush() } else { Ok(()) }
        });
        if let Err(e) = written {
            break Err(e);
        }
    };
    drop(subscriber);
    counts.dropped = dropped.load(Ordering::Relaxed);
    match ended.and_then(|()| out.flush()) {
        Ok(()) => Ok(counts),
        // The reader went away (`| head`): the end of the output, not a failure.
        Err(e) if e.kind() == ErrorKind::BrokenPipe => Ok(counts),
        Err(e) => Err(e.into()),
    }
}
