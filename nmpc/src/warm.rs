//! Starting points: the thesis's cold start and the shifted warm start.

/// Shift a solution by one stage for the next period's warm start: stage `k` of `out` is
/// stage `k + 1` of `prev`, the last stage repeated. If the lengths differ (a horizon
/// change) the shifted sequence is truncated or padded with `prev`'s last stage. Lengths
/// count stages of two inputs (a trailing odd value is ignored); an empty `prev` leaves
/// `out` unchanged.
pub fn shift_warm_start(prev: &[f64], out: &mut [f64]) {
    shifted(prev, 1, out);
}

/// Stage `k` of `out` is stage `k + by` of `prev`, its last stage held past its end (the
/// rules of [`shift_warm_start`]; `by = 0` extends a shorter sequence, as a multi-start's
/// probe is extended to the whole horizon).
pub(crate) fn shifted(prev: &[f64], by: usize, out: &mut [f64]) {
    let np = prev.len() / 2;
    let no = out.len() / 2;
    if np == 0 {
        return;
    }
    for k in 0..no {
        let src = (k + by).min(np - 1);
        out[2 * k] = prev[2 * src];
        out[2 * k + 1] = prev[2 * src + 1];
    }
}

/// Every input at the upper bound (thesis 8.1: "always set to the input upper bound").
pub fn cold_start(horizon: usize, omega_max_radps: f64) -> Vec<f64> {
    vec![omega_max_radps; 2 * horizon]
}
