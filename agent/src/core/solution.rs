//! Solutions: the optimal input sequence held across periods, and a fresh one this period.

use atoc_protocol::{Horizon, Placement};

/// An optimal input sequence and the tick it was computed at: element j is meant for the
/// period starting at `origin_ns + j·T_s`.
///
/// After a short plan replaces a longer one (a horizon switch down), the longer one is kept
/// as the `tail`: a later warm start at a larger horizon continues the short plan with the
/// long plan's stages for the same periods, instead of repeating the short plan's last
/// element for the rest of the horizon. A constant tail of tens of stages starts the solve
/// far from the previous period's optimum and can send it to a worse local minimum
/// (docs/allocator.md, the slow-sbc figure_eight basin).
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    pub inputs: Vec<f64>,
    pub origin_ns: u64,
    tail: Option<Box<Sequence>>,
}

impl Sequence {
    /// A plan with no older plan behind it.
    pub fn new(inputs: Vec<f64>, origin_ns: u64) -> Self {
        Self {
            inputs,
            origin_ns,
            tail: None,
        }
    }

    /// The plan `inputs` made at `origin_ns` replacing `prev`: the newest of `prev` and its
    /// tail that still reaches past the new plan's end becomes the new plan's tail.
    pub fn succeeding(
        prev: Option<Sequence>,
        inputs: Vec<f64>,
        origin_ns: u64,
        ts_ns: u64,
    ) -> Self {
        let mut next = Self::new(inputs, origin_ns);
        let end = next.end_ns(ts_ns);
        let mut prev = prev;
        // Tails do not chain: `prev` and its own tail are the only candidates.
        let older = prev.as_mut().and_then(|p| p.tail.take());
        next.tail = [prev.map(Box::new), older]
            .into_iter()
            .flatten()
            .find(|c| c.end_ns(ts_ns) > end);
        next
    }

    /// The older, longer plan this one continues into (warm starts only).
    pub fn tail(&self) -> Option<&Sequence> {
        self.tail.as_deref()
    }

    /// The start of the period after the last element.
    fn end_ns(&self, ts_ns: u64) -> u64 {
        self.origin_ns + (self.inputs.len() / 2) as u64 * ts_ns
    }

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
    /// element k + j (the shift of [`atoc_nmpc::shift_warm_start`], by j periods); past the
    /// end, the tail's element for the same period; past both, the last element repeated.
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
        let own = self.inputs.len() / 2;
        if own == 0 {
            return false;
        }
        let tail = self.tail.as_deref().map(|t| (t, t.index(t_ns, ts_ns)));
        out.extend((0..horizon.steps()).flat_map(|k| {
            let (src, s) = match tail {
                Some((t, jt)) if k + j >= own => (t, (k + jt).min(t.inputs.len() / 2 - 1)),
                _ => (self, (k + j).min(own - 1)),
            };
            [src.inputs[2 * s], src.inputs[2 * s + 1]]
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
