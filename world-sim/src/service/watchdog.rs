//! The robots' motor-controller watchdog: a robot that has been commanded, and then gets no
//! command stamped within the timeout, brings its wheels to rest (set-points zero) until the
//! next command. It stands for the robot's own safety loop, so it runs on simulated time.

/// Per-robot watchdog state.
#[derive(Debug, Clone)]
pub(crate) struct Watchdog {
    timeout_ns: u64,
    /// Stamp of the newest command admitted, per robot (`None` before the first).
    last_stamp_ns: Vec<Option<u64>>,
    tripped: Vec<bool>,
    /// Times each robot's watchdog brought it to rest.
    pub stops: Vec<u64>,
}

impl Watchdog {
    /// `timeout_ns` 0: never trips.
    pub fn new(robots: usize, timeout_ns: u64) -> Self {
        Self {
            timeout_ns,
            last_stamp_ns: vec![None; robots],
            tripped: vec![false; robots],
            stops: vec![0; robots],
        }
    }

    /// A command stamped `stamp_ns` was admitted for robot `i`.
    pub fn fed(&mut self, i: usize, stamp_ns: u64) {
        let last = &mut self.last_stamp_ns[i];
        *last = Some(last.map_or(stamp_ns, |l| l.max(stamp_ns)));
        self.tripped[i] = false;
    }

    /// The robots whose watchdog trips at `t_ns` (each once per silence).
    pub fn trips(&mut self, t_ns: u64) -> Vec<usize> {
        if self.timeout_ns == 0 {
            return Vec::new();
        }
        let mut out = Vec::new();
        for i in 0..self.last_stamp_ns.len() {
            let Some(last) = self.last_stamp_ns[i] else {
                continue;
            };
            if !self.tripped[i] && t_ns.saturating_sub(last) > self.timeout_ns {
                self.tripped[i] = true;
                self.stops[i] += 1;
                out.push(i);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trips_once_per_silence_and_rearms_on_a_command() {
        let mut w = Watchdog::new(2, 200);
        assert!(w.trips(1_000).is_empty(), "never commanded: not armed");
        w.fed(0, 1_000);
        w.fed(1, 1_000);
        assert!(
            w.trips(1_200).is_empty(),
            "exactly the timeout is still fresh"
        );
        w.fed(1, 1_160);
        assert_eq!(w.trips(1_240), vec![0]);
        assert!(w.trips(1_280).is_empty(), "robot 0 already at rest");
        assert_eq!(w.trips(1_400), vec![1]);
        w.fed(0, 1_400);
        assert!(w.trips(1_600).is_empty());
        assert_eq!(w.trips(1_601), vec![0]);
        assert_eq!(w.stops, vec![2, 1]);
        // An older stamp does not refresh it.
        w.fed(1, 100);
        assert_eq!(w.trips(1_800), vec![1]);
    }

    #[test]
    fn zero_timeout_never_trips() {
        let mut w = Watchdog::new(1, 0);
        w.fed(0, 0);
        assert!(w.trips(u64::MAX).is_empty());
    }
}
