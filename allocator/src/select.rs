//! The horizon choice of eq. 7.2.1: trade closeness to the longest-horizon input against the
//! predicted compute time and the cost of going to the compute node.
//!
//! For candidates `i` with predicted first input `u_i = (ω_dr, ω_dl)` and predicted solve time
//! `T_i` (one per horizon N_i, from the GP bank):
//!
//! ```text
//! cost_i = (u_i − ũ)ᵀ C_u (u_i − ũ) + c_T (T_i/τ)² + J_ext(T_i)
//! ũ      = u of the candidate with the largest horizon (7.1.2: the N_max solution is the
//!          reference every shorter horizon approximates, so its input term is 0)
//! J_ext  = c_ext if T_i ≥ T_ext (the solve is sent to the compute node), else 0
//! n*     = argmin_i cost_i
//! ```
//!
//! A model that predicts the input term in expectation
//! ([`crate::model_file::InputTargets::SquaredDifference`]) gives `E[(u_i − ũ)²]` per wheel
//! instead of `u_i` ([`Candidate::input_sq_radps2`]); the term is then `C_u · E[(u_i − ũ)²]`.
//!
//! **Time scale τ.** The thesis writes `c_T T_i²` with `T` in seconds and fits `c_T = 50`,
//! `T_ext = 1 s`, `c_ext = 200` (Table 8.4) to Matlab solve times of about a second at
//! N = 100. Here a solve takes ~0.1–30 ms, so with `T` in seconds the time term would vanish
//! (`50·(0.01)² = 0.005` against input terms of order 1–100) and the choice would always be
//! N_max. Times therefore enter in units of `τ = time_scale_s`: with the defaults
//! `T_ext = τ = 0.02 s`, a solve at the external threshold costs `c_T·1² = 50` as the 1 s solve
//! did in the thesis, and `c_T`, `c_ext` keep their Table 8.4 values and meaning.
//! `T_ext = 0.02 s` is half the control period `T_s = 0.04 s`: an onboard solve longer than
//! that leaves no room in the period for everything else the agent does.
//!
//! **Remote availability.** When the compute node is unreachable, external candidates
//! (`T_i ≥ T_ext`) are not eligible (their cost is still reported) — unless every candidate
//! is external, in which case the cheapest is chosen anyway (something must run). Ties go to
//! the smaller horizon (the cheaper solve).
//!
//! **Placement from the measured delay** (Gu, Pezzutto, Schenato, Dey 2025: onboard/edge
//! selection with delay compensation). A candidate may carry `remote_time_s`, the predicted
//! request-to-reply time on the best live node (its measured round-trip transport plus the
//! node's solve). Then each candidate is priced at both places and takes the cheaper one that
//! fits the budget `T_ext`:
//!
//! ```text
//! onboard: (u_i − ũ)ᵀ C_u (u_i − ũ) + c_T (T_i/τ)²            if T_i < T_ext
//! remote:  (u_i − ũ)ᵀ C_u (u_i − ũ) + c_T (R_i/τ)² + c_ext     if R_i < T_ext
//! ```
//!
//! A candidate that fits neither is priced `onboard + c_ext` and is eligible only when no
//! candidate fits (then it runs onboard). Without `remote_time_s` the thesis's rule above
//! holds unchanged.

use serde::{Deserialize, Serialize};

use crate::error::AllocatorError;

/// Parameters of eq. 7.2.1 (Table 8.4, with times in units of [`Self::time_scale_s`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SelectionWeights {
    /// Diagonal of C_u, weights of the (ω_dr, ω_dl) differences \[(rad/s)⁻²\].
    pub c_u: [f64; 2],
    /// c_T, weight of the squared scaled time `(T/τ)²` \[-\].
    pub c_t: f64,
    /// c_ext, the penalty of an external solve \[-\].
    pub c_ext: f64,
    /// T_ext: a predicted time at or above this goes to the compute node \[s\].
    pub t_ext_s: f64,
    /// τ: the unit predicted times are measured in inside the cost \[s\].
    pub time_scale_s: f64,
}

impl Default for SelectionWeights {
    fn default() -> Self {
        Self {
            c_u: [10.0, 10.0],
            c_t: 50.0,
            c_ext: 200.0,
            t_ext_s: 0.02,
            time_scale_s: 0.02,
        }
    }
}

impl SelectionWeights {
    /// All finite; `c_u`, `c_t`, `c_ext` ≥ 0; `t_ext_s`, `time_scale_s` > 0.
    pub fn validate(&self) -> Result<(), AllocatorError> {
        let nonneg = |field: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(AllocatorError::invalid(
                    field,
                    format!("{v} (must be finite and ≥ 0)"),
                ))
            }
        };
        let pos = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(AllocatorError::invalid(
                    field,
                    format!("{v} (must be finite and > 0)"),
                ))
            }
        };
        nonneg("c_u", self.c_u[0])?;
        nonneg("c_u", self.c_u[1])?;
        nonneg("c_t", self.c_t)?;
        nonneg("c_ext", self.c_ext)?;
        pos("t_ext_s", self.t_ext_s)?;
        pos("time_scale_s", self.time_scale_s)
    }

    /// Whether a solve of predicted time `time_s` goes to the compute node.
    pub fn is_external(&self, time_s: f64) -> bool {
        time_s >= self.t_ext_s
    }
}

/// One horizon's prediction: the first input and the solve time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub horizon: u16,
    /// Predicted (ω_dr, ω_dl) \[rad/s\].
    pub u_radps: [f64; 2],
    /// Predicted solve time on the agent \[s\], ≥ 0.
    pub time_s: f64,
    /// Predicted request-to-reply time of this solve on the best live node \[s\] (module
    /// docs); `None`: the thesis's rule (external iff `time_s ≥ T_ext`).
    pub remote_time_s: Option<f64>,
    /// The expected squared difference of this candidate's first input from the reference's
    /// per wheel, `E[(u_i − ũ)²]` \[(rad/s)²\], when the model predicts that instead of `u_i`
    /// ([`crate::model_file::InputTargets::SquaredDifference`]); `None`: from `u_radps`.
    pub input_sq_radps2: Option<[f64; 2]>,
    /// The input term enters as `input_scale · term + input_offset` (a model's
    /// [`crate::calibration::InputCalibration`]); 1 and 0 are eq. 7.2.1 as written.
    pub input_scale: f64,
    pub input_offset: f64,
}

impl Candidate {
    /// A candidate without a remote time (the thesis's rule).
    pub fn onboard(horizon: u16, u_radps: [f64; 2], time_s: f64) -> Self {
        Self {
            horizon,
            u_radps,
            time_s,
            remote_time_s: None,
            input_sq_radps2: None,
            input_scale: 1.0,
            input_offset: 0.0,
        }
    }

    /// `(C_u-weighted input term, before calibration)`: `(u − ũ)ᵀ C_u (u − ũ)`, or `C_u ·
    /// E[(u − ũ)²]` from [`Self::input_sq_radps2`].
    pub fn input_term(&self, u_ref: [f64; 2], w: &SelectionWeights) -> f64 {
        let sq = self.input_sq_radps2.unwrap_or_else(|| {
            let du = [self.u_radps[0] - u_ref[0], self.u_radps[1] - u_ref[1]];
            [du[0] * du[0], du[1] * du[1]]
        });
        w.c_u[0] * sq[0] + w.c_u[1] * sq[1]
    }
}

/// How a candidate is priced apart from its input term (eq. 7.2.1, module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pricing {
    /// The cost without the input term: time term, plus `c_ext` where external or fitting
    /// nowhere.
    pub rest: f64,
    /// Solved on a node (or, without remote times, `T_i ≥ T_ext`).
    pub external: bool,
    /// Fits the budget neither onboard nor on a node (runs onboard if chosen).
    pub fits_nowhere: bool,
}

impl Pricing {
    /// Whether the candidate may be chosen while another one is eligible.
    pub fn eligible(&self, remote_available: bool) -> bool {
        !self.fits_nowhere && (!self.external || remote_available)
    }
}

/// `c_T (T/τ)²`, the time term of eq. 7.2.1.
fn time_term(time_s: f64, w: &SelectionWeights) -> f64 {
    let t = time_s / w.time_scale_s;
    w.c_t * t * t
}

/// The rest of an onboard solve of `time_s`: the time term, plus `J_ext = c_ext` when it
/// reaches `T_ext` (the thesis's rule, and the price of running onboard what fits nowhere).
fn onboard_rest(time_s: f64, w: &SelectionWeights) -> f64 {
    time_term(time_s, w) + if w.is_external(time_s) { w.c_ext } else { 0.0 }
}

/// The pricing of `c` (module docs): where it runs and what that costs besides the input term.
pub fn price(c: &Candidate, w: &SelectionWeights, remote_available: bool) -> Pricing {
    let time = |s: f64| time_term(s, w);
    let onboard = time(c.time_s);
    match c.remote_time_s {
        None => Pricing {
            rest: onboard_rest(c.time_s, w),
            external: w.is_external(c.time_s),
            fits_nowhere: false,
        },
        Some(r) => {
            let on_fits = !w.is_external(c.time_s);
            let remote = (remote_available && r.is_finite() && r >= 0.0 && !w.is_external(r))
                .then(|| time(r) + w.c_ext);
            let (rest, external, fits_nowhere) = match remote {
                Some(rc) if !on_fits || rc < onboard => (rc, true, false),
                // Onboard; one that does not fit runs there only if chosen (nothing better
                // exists), priced as external.
                _ => (onboard_rest(c.time_s, w), false, !on_fits),
            };
            Pricing {
                rest,
                external,
                fits_nowhere,
            }
        }
    }
}

/// Where a chosen candidate ran, as the agent's core carried it out (for [`price_as_placed`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Placed {
    /// Solved onboard: planned so, or a remote choice the core kept onboard.
    Onboard,
    /// Solved on a node, its reply applied.
    Node,
    /// A request went out and came back with nothing usable after `lost_s`; then solved
    /// onboard (a fallback, possibly at a shorter horizon).
    AfterRemote { lost_s: f64 },
}

/// The rest of the cost of `c` (as [`Pricing::rest`]) where it ran, whether or not it fits
/// there: on a node `c_T (R_i/τ)² + c_ext`; onboard `c_T (T_i/τ)²` plus `c_ext` when
/// `T_i ≥ T_ext` (7.2.1's `J_ext`); after a remote attempt `c_T ((lost + T_i)/τ)² + c_ext`,
/// the wait and the onboard solve both spent, and the request paid for. The audit prices the
/// allocator's own choice so, by what the run did: a remote solve whose actual time lands
/// just over the budget was still a remote solve, not the onboard one [`price`] assumes for a
/// candidate that fits nowhere.
pub fn price_as_placed(c: &Candidate, w: &SelectionWeights, placed: Placed) -> f64 {
    match (placed, c.remote_time_s) {
        (Placed::Node, Some(r)) if r.is_finite() && r >= 0.0 => time_term(r, w) + w.c_ext,
        (Placed::AfterRemote { lost_s }, _) => time_term(lost_s + c.time_s, w) + w.c_ext,
        // Onboard, or the thesis's rule (no remote time: external iff T_i ≥ T_ext).
        _ => onboard_rest(c.time_s, w),
    }
}

/// The index of the smallest of `costs` among those `eligible` flags allow (all of them
/// when none is eligible); ties go to the smaller horizon.
pub fn argmin_eligible(
    costs: &[f64],
    eligible: impl Fn(usize) -> bool,
    horizon: impl Fn(usize) -> u16,
) -> Option<usize> {
    let none_eligible = !(0..costs.len()).any(&eligible);
    let mut best: Option<usize> = None;
    for i in 0..costs.len() {
        if !eligible(i) && !none_eligible {
            continue;
        }
        best = match best {
            Some(b) if costs[b] < costs[i] || (costs[b] == costs[i] && horizon(b) < horizon(i)) => {
                Some(b)
            }
            _ => Some(i),
        };
    }
    best
}

/// The choice and what it was made from (for telemetry).
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// Index into the candidate slice.
    pub index: usize,
    /// cost_i of every candidate, in slice order.
    pub costs: Vec<f64>,
    /// T_i ≥ T_ext for every candidate, in slice order.
    pub external: Vec<bool>,
}

/// Eq. 7.2.1 over `cands` (any order, distinct horizons); see the module docs.
pub fn select(
    cands: &[Candidate],
    w: &SelectionWeights,
    remote_available: bool,
) -> Result<Selection, AllocatorError> {
    let mut costs = vec![0.0; cands.len()];
    let mut external = vec![false; cands.len()];
    let index = select_into(cands, w, remote_available, &mut costs, &mut external)?;
    Ok(Selection {
        index,
        costs,
        external,
    })
}

/// [`select`] without allocating: `costs` and `external` (each `cands.len()` long) are
/// overwritten; returns the chosen index.
pub fn select_into(
    cands: &[Candidate],
    w: &SelectionWeights,
    remote_available: bool,
    costs: &mut [f64],
    external: &mut [bool],
) -> Result<usize, AllocatorError> {
    w.validate()?;
    if cands.is_empty() {
        return Err(AllocatorError::Empty("candidates".into()));
    }
    if costs.len() != cands.len() || external.len() != cands.len() {
        return Err(AllocatorError::invalid(
            "select buffers",
            format!(
                "{} costs and {} flags for {} candidates",
                costs.len(),
                external.len(),
                cands.len()
            ),
        ));
    }
    let mut reference = 0;
    for (i, c) in cands.iter().enumerate() {
        if !(c.u_radps.iter().all(|u| u.is_finite()) && c.time_s.is_finite() && c.time_s >= 0.0) {
            return Err(AllocatorError::invalid(
                "candidate",
                format!(
                    "N={}: u = {:?}, T = {} s (need finite u and finite T ≥ 0)",
                    c.horizon, c.u_radps, c.time_s
                ),
            ));
        }
        if let Some(sq) = c.input_sq_radps2
            && !sq.iter().all(|e| e.is_finite() && *e >= 0.0)
        {
            return Err(AllocatorError::invalid(
                "candidate",
                format!(
                    "N={}: expected squared input difference {sq:?} (need finite, ≥ 0)",
                    c.horizon
                ),
            ));
        }
        if cands[..i].iter().any(|p| p.horizon == c.horizon) {
            return Err(AllocatorError::invalid(
                "candidate",
                format!("horizon {} appears twice", c.horizon),
            ));
        }
        if c.horizon > cands[reference].horizon {
            reference = i;
        }
    }
    let u_ref = cands[reference].u_radps;
    for ((c, cost), ext) in cands.iter().zip(costs.iter_mut()).zip(external.iter_mut()) {
        if !(c.input_scale.is_finite() && c.input_scale >= 0.0 && c.input_offset.is_finite()) {
            return Err(AllocatorError::invalid(
                "candidate",
                format!(
                    "N={}: input calibration {} · term + {} (need a finite scale ≥ 0 and a \
                     finite offset)",
                    c.horizon, c.input_scale, c.input_offset
                ),
            ));
        }
        let p = price(c, w, remote_available);
        *ext = p.external;
        *cost = c.input_scale * c.input_term(u_ref, w) + c.input_offset + p.rest;
    }
    // Large but finite inputs can still overflow the squares.
    if let Some(i) = costs.iter().position(|c| !c.is_finite()) {
        return Err(AllocatorError::invalid(
            "candidate",
            format!("N={}: cost overflows", cands[i].horizon),
        ));
    }
    // Ineligible: needs a node that is not there, or fits no budget at all ([`Pricing`]).
    let eligible = |i: usize| price(&cands[i], w, remote_available).eligible(remote_available);
    let best = argmin_eligible(costs, eligible, |i| cands[i].horizon);
    // At least one candidate is eligible: an internal one, or all of them.
    best.ok_or_else(|| AllocatorError::Empty("eligible candidates".into()))
}
