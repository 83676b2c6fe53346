//! Time enters the math as an argument: these crates read no clock themselves.

/// A source of monotonic time in seconds (any origin).
pub trait Clock {
    fn now_s(&self) -> f64;
}

/// A clock that never advances: budgets are then by iterations only, and a solve reports
/// zero time. Used by tests and by deterministic replays.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn now_s(&self) -> f64 {
        0.0
    }
}

impl<F: Fn() -> f64> Clock for F {
    fn now_s(&self) -> f64 {
        self()
    }
}
