//! Solutions: the optimal input sequence held across periods, and a fresh one this period.

use atoc_protocol::{Horizon, Placement};

/// An optimal input sequence and the tick it was computed at: element j is meant for the
/// period starting at `origin_ns + j·T_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    pub inputs: Vec<f64>,
    pub origin_ns: u64,
}

impl Sequence {
    /// Element index for the period at `t_ns`.
    fn index(&self, t_ns: u64, ts_ns: u64) -> usize {
        let elapsed = t_ns.saturating_sub(self.origin_ns);
        ((elapsed + ts_ns / 2) / ts_ns) as usize
    }

    /// `[ω_dr, ω_dl]` for the period at `t_ns`; `None` once the sequence is used up.
    pub fn element(&self, t_ns: u64, ts_ns: u64) -> Option<[f64; 2]> {
        let j = self.index(t_ns, ts_ns);
        (2 * j + 1 < self.inputs.len()).then(|| [self.inputs[2 * j], self.inputs[2 * j + 1]])
    }

    /// The sequence re-timed to `t_ns` as a warm start of `2·horizon` values: stage k takes
    /// element k + j, the last element repeated past the end (the shift of
    /// [`atoc_nmpc::shift_warm_start`], by j periods).
    /// `None` for an empty sequence.
    pub fn warm_start(&self, t_ns: u64, ts_ns: u64, horizon: Horizon) -> Option<Vec<f64>> {
        let mut out = Vec::new();
        self.warm_start_into(t_ns, ts_ns, horizon, &mut out)
            .then_some(out)
    }

    /// [`Self::warm_start`] into `out` (cleared and refilled); `false` for an empty sequence.
    pub fn warm_start_into(
        &self,
        t_ns: u64,
        ts_ns: u64,
        horizon: Horizon,
        out: &mut Vec<f64>,
    ) -> bool {
        out.clear();
        let j = self.index(t_ns, ts_ns);
        let Some(last) = (self.inputs.len() / 2).checked_sub(1) else {
            return false;
        };
        out.extend((0..horizon.steps()).flat_map(|k| {
            let s = (k + j).min(last);
            [self.inputs[2 * s], self.inputs[2 * s + 1]]
        }));
        true
    }
}

/// A solution this period could apply, if it is ready before the next tick.
#[derive(Debug)]
pub(crate) struct FreshSolution {
    pub inputs: Vec<f64>,
    pub cost: f64,
    /// From t_k to the command being ready (lost time + compute + transport) \[s\].
    pub total_s: f64,
    /// Where it was solved.
    pub placement: Placement,
}
