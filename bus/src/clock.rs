//! The services' clock: monotonic wall time for solve budgets and timings. The math crates
//! take time as an argument ([`atoc_control::Clock`]); this is where it is read.

use std::time::Instant;

use atoc_control::Clock;

/// Seconds since construction, from `std::time::Instant` (monotonic).
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    origin: Instant,
}

impl MonotonicClock {
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now_s(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }
}
