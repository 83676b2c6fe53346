//! The wall clock handed to the NMPC solver by the binary (the math crates read no clock).

use std::time::Instant;

/// Seconds since this clock was made, from a monotonic `Instant`.
#[derive(Debug, Clone, Copy)]
pub struct WallClock(Instant);

impl WallClock {
    pub fn new() -> Self {
        Self(Instant::now())
    }
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

impl atoc_nmpc::Clock for WallClock {
    fn now_s(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}
