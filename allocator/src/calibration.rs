//! Calibrating the predicted input term of eq. 7.2.1 against audited runs.
//!
//! The GPs predict each horizon's first input with an error of the same order as the
//! differences between horizons (docs/allocator.md), so `(û_i − û_ref)ᵀ C_u (û_i − û_ref)`
//! taken at face value sends the choice the wrong way about as often as not. A calibration
//! replaces it, per candidate horizon i, by
//!
//! ```text
//! s · (û_i − û_ref)ᵀ C_u (û_i − û_ref) + b_i
//! ```
//!
//! with one scale `s ≥ 0` and one offset `b_i` per horizon (`b_{N_max}` is 0: its term is 0).
//! `s = 1, b = 0` is the thesis's rule; `s → 0` chooses from the predicted times and the
//! offsets alone, i.e. from what each horizon costs on average. `s` and `b` are fitted to
//! minimize the regret `Σ_k J_k(chosen) / Σ_k J_k(oracle) − 1` on audited periods
//! ([`CalibrationSet`]: for each, the predicted input terms, the rest of each candidate's
//! predicted cost, and the actual costs the oracle knows), by a search over a fixed grid
//! ([`fit`]). The identity is on the grid and wins ties, so a fit never scores worse on its
//! own data than the uncalibrated rule.
//!
//! **Time floors.** A GP mean can dip far below any time the horizon ever took (the `slow-sbc`
//! time GP predicts N = 100 at ≈ 0 s in a few periods per run, where every audited solve took
//! 14 ms or more): the candidate then looks as if it fits onboard when it does not. The
//! calibration also stores, per horizon, the [`TIME_FLOOR_QUANTILE`] quantile of the actual
//! solve times on the audited periods ([`CalibrationSet::time_floors`]), and a calibrated
//! allocator raises each predicted time to its horizon's floor. The replay of [`fit`] uses the
//! predictions as recorded (before any floor): the floor binds in about 1 % of the periods.
//!
//! The fit replays the choice on recorded periods: it does not see how another choice would
//! have moved the robot. The closed-loop figures come from running with the calibration
//! (`atoc evaluate`), on seeds other than the one it was fitted on.

use serde::{Deserialize, Serialize};

use crate::error::AllocatorError;
use crate::select::argmin_eligible;

/// A fitted calibration of the input term (module docs), stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputCalibration {
    /// `s`, applied to every candidate's predicted input term \[-\].
    pub input_scale: f64,
    /// `b_i`, one per model horizon, ascending like them (cost units of eq. 7.2.1).
    pub input_offset: Vec<f64>,
    /// What it was fitted on (command, seeds, scenarios, periods) and its offline regret.
    pub fitted_on: String,
    /// Per model horizon, ascending: the least predicted solve time the allocator uses
    /// (module docs) \[s\]; empty: no floor (files from before 2026-12-22).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub time_floor_s: Vec<f64>,
}

/// The quantile of the audited solve times a horizon's floor is set at (module docs).
pub const TIME_FLOOR_QUANTILE: f64 = 0.01;

impl InputCalibration {
    /// The identity: eq. 7.2.1 as written, for `k` horizons.
    pub fn identity(k: usize) -> Self {
        Self {
            input_scale: 1.0,
            input_offset: vec![0.0; k],
            fitted_on: String::new(),
            time_floor_s: Vec::new(),
        }
    }

    /// `input_scale` finite and ≥ 0; one finite offset per horizon (`k`).
    pub fn validate(&self, k: usize) -> Result<(), AllocatorError> {
        if !(self.input_scale.is_finite() && self.input_scale >= 0.0) {
            return Err(AllocatorError::invalid(
                "calibration.input_scale",
                format!("{} (must be finite and ≥ 0)", self.input_scale),
            ));
        }
        if self.input_offset.len() != k || !self.input_offset.iter().all(|b| b.is_finite()) {
            return Err(AllocatorError::invalid(
                "calibration.input_offset",
                format!(
                    "{:?} (need {k} finite values, one per model horizon)",
                    self.input_offset
                ),
            ));
        }
        if !(self.time_floor_s.is_empty()
            || (self.time_floor_s.len() == k
                && self.time_floor_s.iter().all(|t| t.is_finite() && *t >= 0.0)))
        {
            return Err(AllocatorError::invalid(
                "calibration.time_floor_s",
                format!(
                    "{:?} (need none, or {k} finite values ≥ 0, one per model horizon)",
                    self.time_floor_s
                ),
            ));
        }
        Ok(())
    }

    /// `time_s` raised to horizon `i`'s floor (unchanged without floors).
    pub fn floor_time(&self, i: usize, time_s: f64) -> f64 {
        self.time_floor_s.get(i).map_or(time_s, |&f| time_s.max(f))
    }
}

/// Audited periods of one or more runs, for [`fit`]: per period and candidate (horizons
/// ascending), the predicted input term before calibration, the rest of the predicted cost,
/// whether the candidate was eligible, its actual cost and its actual solve time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CalibrationSet {
    k: usize,
    input: Vec<f64>,
    rest: Vec<f64>,
    eligible: Vec<bool>,
    actual: Vec<f64>,
    time_s: Vec<f64>,
}

impl CalibrationSet {
    pub fn new(k: usize) -> Self {
        Self {
            k,
            ..Self::default()
        }
    }

    /// Candidates per period.
    pub fn horizons(&self) -> usize {
        self.k
    }

    /// Recorded periods.
    pub fn len(&self) -> usize {
        self.input.len().checked_div(self.k).unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// One period; every slice has one value per candidate and every value is finite, or
    /// the period is refused.
    pub fn push(
        &mut self,
        input: &[f64],
        rest: &[f64],
        eligible: &[bool],
        actual: &[f64],
        time_s: &[f64],
    ) -> Result<(), AllocatorError> {
        let k = self.k;
        let lens = [
            input.len(),
            rest.len(),
            eligible.len(),
            actual.len(),
            time_s.len(),
        ];
        if k == 0 || lens != [k; 5] {
            return Err(AllocatorError::invalid(
                "calibration period",
                format!("need {k} values per candidate list"),
            ));
        }
        if !input
            .iter()
            .chain(rest)
            .chain(actual)
            .all(|v| v.is_finite())
            || !time_s.iter().all(|t| t.is_finite() && *t >= 0.0)
        {
            return Err(AllocatorError::invalid(
                "calibration period",
                "a non-finite cost",
            ));
        }
        self.input.extend_from_slice(input);
        self.rest.extend_from_slice(rest);
        self.eligible.extend_from_slice(eligible);
        self.actual.extend_from_slice(actual);
        self.time_s.extend_from_slice(time_s);
        Ok(())
    }

    /// Per candidate horizon: the `q` quantile (nearest rank, `q` in \[0, 1\]) of its actual
    /// solve times over the periods; empty when there are none.
    pub fn time_floors(&self, q: f64) -> Vec<f64> {
        let n = self.len();
        if n == 0 {
            return Vec::new();
        }
        let rank = ((q.clamp(0.0, 1.0) * (n - 1) as f64).round() as usize).min(n - 1);
        let mut col = Vec::with_capacity(n);
        (0..self.k)
            .map(|i| {
                col.clear();
                col.extend(self.time_s.iter().skip(i).step_by(self.k).copied());
                col.select_nth_unstable_by(rank, f64::total_cmp);
                col[rank]
            })
            .collect()
    }

    /// Appends `other`'s periods (same candidate count).
    pub fn extend(&mut self, other: &CalibrationSet) -> Result<(), AllocatorError> {
        if self.k != other.k {
            return Err(AllocatorError::invalid(
                "calibration set",
                format!("{} candidates per period, not {}", other.k, self.k),
            ));
        }
        self.input.extend_from_slice(&other.input);
        self.rest.extend_from_slice(&other.rest);
        self.eligible.extend_from_slice(&other.eligible);
        self.actual.extend_from_slice(&other.actual);
        self.time_s.extend_from_slice(&other.time_s);
        Ok(())
    }

    /// The regret of choosing with scale `s` and offsets `b` on these periods (0 when the
    /// oracle's total is 0).
    pub fn regret(&self, s: f64, b: &[f64]) -> f64 {
        let k = self.k;
        let (mut chosen, mut oracle) = (0.0, 0.0);
        let mut cost = vec![0.0; k];
        for p in 0..self.len() {
            let r = p * k..(p + 1) * k;
            let (input, rest, elig, actual) = (
                &self.input[r.clone()],
                &self.rest[r.clone()],
                &self.eligible[r.clone()],
                &self.actual[r],
            );
            for i in 0..k {
                cost[i] = s * input[i] + b[i] + rest[i];
            }
            // Horizons ascend: a smaller index is a smaller horizon.
            let Some(c) = argmin_eligible(&cost, |i| elig[i], |i| i as u16) else {
                continue;
            };
            chosen += actual[c];
            oracle += actual.iter().copied().fold(f64::INFINITY, f64::min);
        }
        if oracle > 0.0 {
            (chosen - oracle) / oracle
        } else {
            0.0
        }
    }
}

/// Scales tried by [`fit`], identity first (it wins ties).
pub const SCALES: [f64; 10] = [1.0, 0.7, 0.5, 0.3, 0.2, 0.15, 0.1, 0.05, 0.02, 0.0];
/// Offsets tried by [`fit`] for each horizon but the largest, smallest magnitude first.
pub const OFFSETS: [f64; 15] = [
    0.0, 5.0, -5.0, 10.0, -10.0, 20.0, -20.0, 40.0, -40.0, 60.0, -60.0, 80.0, -80.0, 160.0, -160.0,
];

/// The calibration of least regret on `set` over the grid [`SCALES`] × [`OFFSETS`]^(k−1)
/// (the largest horizon's offset stays 0), and that regret. Ties go to the earlier grid
/// point, so the identity is kept unless something does strictly better.
pub fn fit(set: &CalibrationSet) -> Result<(InputCalibration, f64), AllocatorError> {
    let k = set.horizons();
    if set.is_empty() {
        return Err(AllocatorError::Empty("calibration periods".into()));
    }
    let free = k - 1;
    let combos = OFFSETS
        .len()
        .checked_pow(free as u32)
        .filter(|&c| c <= 1 << 20);
    let Some(combos) = combos else {
        return Err(AllocatorError::invalid(
            "calibration",
            format!("{k} horizons: the offset grid would be too large (at most 6)"),
        ));
    };
    let mut best = (
        InputCalibration::identity(k),
        set.regret(1.0, &vec![0.0; k]),
    );
    let mut b = vec![0.0; k];
    for &s in &SCALES {
        for combo in 0..combos {
            let mut c = combo;
            for bi in b.iter_mut().take(free) {
                *bi = OFFSETS[c % OFFSETS.len()];
                c /= OFFSETS.len();
            }
            let g = set.regret(s, &b);
            if g < best.1 {
                best = (
                    InputCalibration {
                        input_scale: s,
                        input_offset: b.clone(),
                        fitted_on: String::new(),
                        time_floor_s: Vec::new(),
                    },
                    g,
                );
            }
        }
    }
    Ok(best)
}
