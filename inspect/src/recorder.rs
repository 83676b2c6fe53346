//! A recorder on a zenoh session: subscribes to a key expression and writes every sample to
//! an MCAP file as it arrives ([`crate::recording`] holds the format), until
//! [`Recorder::finish`].
//!
//! Nothing is lost and memory stays bounded: the subscriber's callback decodes and writes
//! each sample itself (the MCAP writer holds one chunk, 1 MiB, then writes it out). On the
//! in-process session of `atoc run` the callback runs in the publisher's own `put`, so the
//! recording holds the simulation back by its own cost rather than queue or drop samples. A
//! writer thread fed through a bounded queue cost twice as much: with a thread wake-up per
//! sample, recording added about 50 % to a lockstep run's CPU time instead of about 25 %.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};

use zenoh::Session;
use zenoh::pubsub::Subscriber;

use crate::recording::{RecordCounts, RecordingError, RecordingWriter};
use crate::sample::wall_ns;

/// The writer, until the first error it meets (kept for [`Recorder::finish`]).
struct State {
    writer: Option<RecordingWriter>,
    failed: Option<RecordingError>,
}

/// A running recorder; [`Recorder::finish`] completes the file. Dropped without `finish`, it
/// still completes the file.
pub struct Recorder {
    path: PathBuf,
    subscriber: Option<Subscriber<()>>,
    state: Arc<Mutex<State>>,
}

/// What [`Recorder::finish`] reports.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct RecorderReport {
    pub path: PathBuf,
    #[serde(flatten)]
    pub counts: RecordCounts,
}

impl Recorder {
    /// Creates `path` and records every sample of `key_expr` on `session` into it, from now
    /// on (start it before the publishers to see their first samples). `world` goes into the
    /// file's `atoc` metadata.
    pub async fn start(
        session: &Session,
        key_expr: &str,
        path: &Path,
        world: &str,
    ) -> Result<Recorder, RecordingError> {
        let ke = zenoh::key_expr::KeyExpr::try_from(key_expr.to_string())
            .map_err(|e| RecordingError::Zenoh(format!("key expression {key_expr:?}: {e}")))?;
        let state = Arc::new(Mutex::new(State {
            writer: Some(RecordingWriter::create(path, world, key_expr)?),
            failed: None,
        }));
        let cb_state = state.clone();
        let declared = session
            .declare_subscriber(ke)
            .callback(move |sample| {
                let received = wall_ns();
                let mut st = cb_state.lock().unwrap_or_else(PoisonError::into_inner);
                let Some(w) = st.writer.as_mut() else {
                    return;
                };
                let written = w.write_sample(
                    sample.key_expr().as_str(),
                    &sample.encoding().to_string(),
                    &sample.payload().to_bytes(),
                    received,
                );
                if let Err(e) = written {
                    tracing::error!(error = %e, "recording stopped");
                    st.writer = None;
                    st.failed = Some(e);
                }
            })
            .await;
        let mut recorder = Recorder {
            path: path.to_path_buf(),
            subscriber: None,
            state,
        };
        match declared {
            Ok(s) => recorder.subscriber = Some(s),
            Err(e) => {
                // Leave a complete (empty) file rather than a truncated one.
                let _ = recorder.finish().await;
                return Err(RecordingError::Zenoh(e.to_string()));
            }
        }
        Ok(recorder)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Stops subscribing, completes the file and reports its counts; the first write error,
    /// if one stopped the recording.
    pub async fn finish(mut self) -> Result<RecorderReport, RecordingError> {
        if let Some(s) = self.subscriber.take() {
            s.undeclare()
                .await
                .map_err(|e| RecordingError::Zenoh(e.to_string()))?;
        }
        let (writer, failed) = {
            let mut st = self.state.lock().unwrap_or_else(PoisonError::into_inner);
            (st.writer.take(), st.failed.take())
        };
        if let Some(e) = failed {
            return Err(e);
        }
        let writer = writer.ok_or(RecordingError::AlreadyFinished)?;
        Ok(RecorderReport {
            path: self.path.clone(),
            counts: writer.finish()?,
        })
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        drop(self.subscriber.take());
        let writer = self
            .state
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .writer
            .take();
        if let Some(w) = writer
            && let Err(e) = w.finish()
        {
            tracing::error!(error = %e, "finishing the recording");
        }
    }
}
