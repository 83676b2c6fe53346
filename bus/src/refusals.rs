//! Refused input, counted by reason and logged rate-limited: a flood of bad samples must not
//! flood the log. Each reason's first refusal is logged at warn at once; later ones are
//! summed and logged at most once per interval, as the count since the previous line (with
//! the latest refusal's detail). [`Refusals::flush`] logs what is still pending, so every
//! refusal is in a log line's count, and [`Refusals::counts`] always holds the totals.

use std::collections::BTreeMap;
use std::fmt;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Default interval between two log lines of one reason.
pub const DEFAULT_LOG_INTERVAL: Duration = Duration::from_secs(5);

#[derive(Debug, Default, Clone, Copy)]
struct Reason {
    total: u64,
    /// Refusals not yet in a log line.
    pending: u64,
    last_log_ns: Option<u64>,
}

/// A log line that is due: `count` refusals of `reason` since the previous line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Due {
    pub reason: &'static str,
    pub count: u64,
}

/// Per-reason refusal counters of one service, shared by its threads.
#[derive(Debug)]
pub struct Refusals {
    interval_ns: u64,
    origin: Instant,
    reasons: Mutex<BTreeMap<&'static str, Reason>>,
}

impl Default for Refusals {
    fn default() -> Self {
        Self::new(DEFAULT_LOG_INTERVAL)
    }
}

impl Refusals {
    pub fn new(interval: Duration) -> Self {
        Self {
            interval_ns: u64::try_from(interval.as_nanos()).unwrap_or(u64::MAX),
            origin: Instant::now(),
            reasons: Mutex::new(BTreeMap::new()),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<&'static str, Reason>> {
        // A panic elsewhere must not stop the counting: the map stays consistent per update.
        self.reasons
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Counts one refusal of `reason` at `now_ns` (any monotonic origin); returns the log
    /// line that is due, if one is.
    pub fn note_at(&self, reason: &'static str, now_ns: u64) -> Option<Due> {
        self.note_n_at(reason, 1, now_ns)
    }

    /// [`Self::note_at`] for `n` refusals at once (e.g. samples a full queue dropped).
    pub fn note_n_at(&self, reason: &'static str, n: u64, now_ns: u64) -> Option<Due> {
        let mut map = self.lock();
        let r = map.entry(reason).or_default();
        r.total += n;
        r.pending += n;
        let due = r
            .last_log_ns
            .is_none_or(|last| now_ns.saturating_sub(last) >= self.interval_ns);
        if !due {
            return None;
        }
        let count = std::mem::take(&mut r.pending);
        r.last_log_ns = Some(now_ns);
        Some(Due { reason, count })
    }

    /// Counts one refusal of `reason` now and logs it at warn when a line is due.
    pub fn refuse(&self, reason: &'static str, key: &str, detail: &dyn fmt::Display) {
        self.refuse_n(reason, 1, key, detail);
    }

    /// [`Self::refuse`] for `n` at once.
    pub fn refuse_n(&self, reason: &'static str, n: u64, key: &str, detail: &dyn fmt::Display) {
        let now_ns = u64::try_from(self.origin.elapsed().as_nanos()).unwrap_or(u64::MAX);
        if let Some(due) = self.note_n_at(reason, n, now_ns) {
            log(due, key, detail, self.interval_ns);
        }
    }

    /// The refusals not yet in a log line, per reason; they count as logged afterwards.
    pub fn take_pending(&self) -> Vec<Due> {
        let mut map = self.lock();
        map.iter_mut()
            .filter(|(_, r)| r.pending > 0)
            .map(|(reason, r)| Due {
                reason,
                count: std::mem::take(&mut r.pending),
            })
            .collect()
    }

    /// Logs (warn) every reason's pending count; call when the service stops.
    pub fn flush(&self) {
        for due in self.take_pending() {
            log(due, "-", &"at shutdown", self.interval_ns);
        }
    }

    /// Total refusals per reason since the start.
    pub fn counts(&self) -> BTreeMap<String, u64> {
        self.lock()
            .iter()
            .map(|(k, r)| ((*k).to_string(), r.total))
            .collect()
    }

    pub fn count(&self, reason: &str) -> u64 {
        self.lock().get(reason).map_or(0, |r| r.total)
    }

    pub fn total(&self) -> u64 {
        self.lock().values().map(|r| r.total).sum()
    }
}

fn log(due: Due, key: &str, detail: &dyn fmt::Display, interval_ns: u64) {
    tracing::warn!(
        reason = due.reason,
        count = due.count,
        interval_s = interval_ns as f64 * 1e-9,
        last_key = key,
        last = %detail,
        "refused input"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_burst_within_an_interval_is_one_line_after_the_first() {
        let r = Refusals::new(Duration::from_secs(1));
        let first = r.note_at("malformed", 0);
        assert_eq!(
            first,
            Some(Due {
                reason: "malformed",
                count: 1
            })
        );
        let n = 250;
        for i in 0..n {
            assert_eq!(r.note_at("malformed", 1 + i * (S / 1000)), None);
        }
        // The next refusal past the interval logs the burst and itself.
        assert_eq!(
            r.note_at("malformed", S),
            Some(Due {
                reason: "malformed",
                count: n + 1
            })
        );
        assert_eq!(r.count("malformed"), n + 2);
    }

    #[test]
    fn reasons_are_limited_independently() {
        let r = Refusals::new(Duration::from_secs(1));
        assert!(r.note_at("stale", 0).is_some());
        assert!(r.note_at("far_future", 10).is_some());
        assert!(r.note_at("stale", 20).is_none());
        assert_eq!(r.counts().get("stale"), Some(&2));
        assert_eq!(r.counts().get("far_future"), Some(&1));
        assert_eq!(r.total(), 3);
    }

    #[test]
    fn counts_are_never_lost_lines_sum_to_the_total() {
        let r = Refusals::new(Duration::from_millis(100));
        let mut logged = 0;
        let mut lines = 0;
        // 10 000 refusals of 3 reasons over 2.5 s of irregular times.
        let mut t = 0u64;
        for i in 0..10_000u64 {
            t += (i * 7919) % 500_000;
            let reason = ["a", "b", "c"][(i % 3) as usize];
            if let Some(d) = r.note_at(reason, t) {
                logged += d.count;
                lines += 1;
            }
        }
        logged += r.take_pending().iter().map(|d| d.count).sum::<u64>();
        assert_eq!(logged, 10_000);
        assert_eq!(r.total(), 10_000);
        // At most one line per reason per interval, plus each reason's first.
        let bound = 3 * (t / 100_000_000 + 1);
        assert!(lines <= bound, "{lines} lines > {bound}");
        assert!(r.take_pending().is_empty());
    }
}
