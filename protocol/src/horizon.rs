//! The prediction horizon N, one type from the allocator's choice to the worker's solver.

use std::fmt;

use serde::{Deserialize, Serialize};

/// A horizon N ≥ 1 (NMPC steps). On the wire a plain integer; 0 is refused when decoding.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "u16", into = "u16")]
pub struct Horizon(u16);

/// A number that is not a horizon.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("horizon {0} is out of range: must be 1..={max}", max = u16::MAX)]
pub struct HorizonError(pub u64);

impl Horizon {
    /// The largest horizon the wire can carry.
    pub const MAX: Horizon = Horizon(u16::MAX);

    /// `n` as a horizon, `None` for 0.
    pub const fn new(n: u16) -> Option<Self> {
        if n == 0 { None } else { Some(Self(n)) }
    }

    /// N as a step count.
    pub const fn steps(self) -> usize {
        self.0 as usize
    }

    /// N as on the wire.
    pub const fn get(self) -> u16 {
        self.0
    }
}

impl TryFrom<u16> for Horizon {
    type Error = HorizonError;
    fn try_from(n: u16) -> Result<Self, Self::Error> {
        Self::new(n).ok_or(HorizonError(0))
    }
}

impl TryFrom<usize> for Horizon {
    type Error = HorizonError;
    fn try_from(n: usize) -> Result<Self, Self::Error> {
        u16::try_from(n)
            .ok()
            .and_then(Self::new)
            .ok_or(HorizonError(n as u64))
    }
}

impl From<Horizon> for u16 {
    fn from(h: Horizon) -> u16 {
        h.0
    }
}

impl From<Horizon> for usize {
    fn from(h: Horizon) -> usize {
        h.steps()
    }
}

impl fmt::Display for Horizon {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}
