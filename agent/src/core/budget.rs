//! The onboard solve's budget, from the period's deadline (docs/deadlines.md).
//!
//! A period's command must be ready before the next tick: `lost + t_solve < T_s`, with
//! `lost` the time already spent on a remote attempt and `t_solve` the onboard compute time
//! as the agent counts it (measured × `cpu_factor`, or the modeled time × `cpu_factor`).
//! The solver gets what is left, `T_s − lost − deadline_margin_s`, in the unit its clock or
//! its iteration count measures: measured timing, seconds of this machine's clock
//! (`/ cpu_factor`); modeled timing, the iterations the model allows in that time, so the
//! same seed gives the same run.

use atoc_nmpc::Budget;
use atoc_protocol::Horizon;

use crate::config::{AgentConfig, TimingMode};

/// The slowest recent pace of an onboard iteration per stage on this machine's clock
/// (measured timing), the prior of the next solve's budget: a budget that allows one
/// iteration must know how long one takes before it begins (the timing model's pace is the
/// reference machine's, about half of what a loaded 2-core host shows at N = 100). An
/// iteration's cost is linear in N, so the frequent short solves price a rare long one.
#[derive(Debug, Clone, Default)]
pub(crate) struct Pace {
    per_stage_s: f64,
}

/// Each solve forgets this share of the slowest pace seen (about 20 solves to halve it).
const PACE_DECAY: f64 = 0.965;

impl Pace {
    /// A solve at `horizon` took `measured_s` for `iterations` (its set-up counted as one).
    pub fn record(&mut self, horizon: Horizon, measured_s: f64, iterations: u32) {
        let per = measured_s / ((f64::from(iterations) + 1.0) * f64::from(horizon.get()));
        if per.is_finite() && per >= 0.0 {
            self.per_stage_s = (self.per_stage_s * PACE_DECAY).max(per);
        }
    }

    /// The prior at `horizon`, once a solve was seen.
    pub fn prior_s(&self, horizon: Horizon) -> Option<f64> {
        (self.per_stage_s > 0.0).then(|| self.per_stage_s * f64::from(horizon.get()))
    }
}

/// What is left of the period for an onboard solve after `lost_s`: `T_s − lost −
/// deadline_margin_s`; −∞ for a NaN loss (`f64::max` would turn it into 0, a whole period).
fn time_left_s(cfg: &AgentConfig, lost_s: f64) -> f64 {
    if lost_s.is_nan() {
        return f64::NEG_INFINITY;
    }
    cfg.ts_s - lost_s.max(0.0) - cfg.deadline_margin_s
}

/// The budget of an onboard solve at `horizon` after `lost_s`; `None` when not even a solve
/// without iterations fits (the agent then holds its sequence). `pace_s` is the measured
/// prior of an iteration's time ([`Pace`]); the timing model's stands in without one.
pub(crate) fn onboard(
    cfg: &AgentConfig,
    horizon: Horizon,
    lost_s: f64,
    pace_s: Option<f64>,
) -> Option<Budget> {
    let left_s = time_left_s(cfg, lost_s);
    if left_s <= 0.0 {
        return None;
    }
    let machine_s = left_s / cfg.cpu_factor;
    match cfg.timing {
        TimingMode::Measured => Some(Budget::time_s(machine_s).with_iteration_s(
            pace_s.unwrap_or(cfg.modeled.per_stage_iteration_s * f64::from(horizon.get())),
        )),
        TimingMode::Modeled => {
            let m = &cfg.modeled;
            if m.solve_s(horizon, 0) > machine_s {
                return None;
            }
            let per_iteration_s = m.per_stage_iteration_s * f64::from(horizon.get());
            if per_iteration_s <= 0.0 {
                return Some(Budget::UNLIMITED);
            }
            let fit = ((machine_s - m.solve_s(horizon, 0)) / per_iteration_s).floor();
            let mut it = if fit >= f64::from(u32::MAX) {
                u32::MAX
            } else {
                fit as u32
            };
            // Rounding: the model's own time for `it` iterations must fit.
            while it > 0 && m.solve_s(horizon, it) > machine_s {
                it -= 1;
            }
            Some(Budget::iterations(it))
        }
    }
}

/// The horizon of an onboard fallback after `lost_s` spent on a remote attempt: the largest
/// of the policy's `candidates` up to the `planned` one (itself included) whose expected
/// onboard time `expected_s` fits in what is left of the period; with none, the smallest of
/// them. A fallback at the planned N would be stopped by its budget after a few iterations
/// (on a slow core N = 100 does not fit in a whole period), while a shorter horizon that
/// fits converges.
pub(crate) fn fallback_horizon(
    cfg: &AgentConfig,
    planned: Horizon,
    candidates: &[Horizon],
    lost_s: f64,
    expected_s: impl Fn(Horizon) -> f64,
) -> Horizon {
    let left_s = time_left_s(cfg, lost_s);
    let usable = || {
        candidates
            .iter()
            .copied()
            .filter(move |&h| h <= planned)
            .chain(std::iter::once(planned))
    };
    usable()
        .filter(|&h| expected_s(h) <= left_s)
        .max()
        .or_else(|| usable().min())
        .unwrap_or(planned)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(timing: TimingMode, cpu_factor: f64) -> AgentConfig {
        AgentConfig {
            timing,
            cpu_factor,
            ..AgentConfig::default()
        }
    }

    #[test]
    fn modeled_budget_is_the_most_iterations_that_fit() {
        let h = Horizon::try_from(100u16).unwrap();
        for cpu in [1.0, 5.0, 40.0] {
            for lost in [0.0, 0.005, 0.02, 0.03] {
                let c = cfg(TimingMode::Modeled, cpu);
                let left = c.ts_s - lost - c.deadline_margin_s;
                let Some(Budget {
                    iterations: Some(it),
                    time_s: None,
                    ..
                }) = onboard(&c, h, lost, None)
                else {
                    panic!("cpu {cpu} lost {lost}: {:?}", onboard(&c, h, lost, None));
                };
                assert!(cpu * c.modeled.solve_s(h, it) <= left, "{cpu} {lost} {it}");
                assert!(
                    cpu * c.modeled.solve_s(h, it + 1) > left,
                    "{cpu} {lost} {it}"
                );
            }
        }
    }

    #[test]
    fn measured_budget_is_the_time_left_on_this_machine() {
        let h = Horizon::try_from(30u16).unwrap();
        let c = cfg(TimingMode::Measured, 4.0);
        let b = onboard(&c, h, 0.01, None).unwrap();
        let want = (0.04 - 0.01 - 0.002) / 4.0;
        assert!((b.time_s.unwrap() - want).abs() < 1e-15);
        assert_eq!(b.iterations, None);
        let prior = b.iteration_s.unwrap();
        assert!((prior - 30.0 * c.modeled.per_stage_iteration_s).abs() < 1e-18);
    }

    #[test]
    fn no_budget_when_nothing_fits() {
        let h = Horizon::try_from(100u16).unwrap();
        for t in [TimingMode::Measured, TimingMode::Modeled] {
            assert_eq!(onboard(&cfg(t, 1.0), h, 0.039, None), None);
            assert_eq!(onboard(&cfg(t, 1.0), h, f64::NAN, None), None);
        }
        // Modeled: the fixed cost alone over the time left.
        let c = cfg(TimingMode::Modeled, 1e4);
        assert!(1e4 * c.modeled.solve_s(h, 0) > 0.038);
        assert_eq!(onboard(&c, h, 0.0, None), None);
    }

    fn hs(ns: &[u16]) -> Vec<Horizon> {
        ns.iter().map(|&n| Horizon::try_from(n).unwrap()).collect()
    }

    /// The fallback takes the largest candidate that fits what is left, never one above the
    /// plan, and the smallest when none fits; the time left is `T_s − lost − margin`.
    #[test]
    fn the_fallback_is_the_largest_horizon_that_fits() {
        let c = cfg(TimingMode::Measured, 60.0);
        let cands = hs(&[10, 30, 60, 100]);
        // 1 ms per 10 stages: N = 10, 30, 60, 100 take 1, 3, 6, 10 ms.
        let t = |h: Horizon| 1e-4 * f64::from(h.get());
        let left = |lost: f64| c.ts_s - lost - c.deadline_margin_s;
        let h100 = cands[3];
        for lost in [
            0.0, 0.0279, 0.028, 0.0319, 0.032, 0.0349, 0.036, 0.0379, 0.039,
        ] {
            let got = fallback_horizon(&c, h100, &cands, lost, t);
            let fits: Vec<_> = cands.iter().filter(|&&h| t(h) <= left(lost)).collect();
            match fits.last() {
                Some(&&want) => assert_eq!(got, want, "lost {lost}"),
                None => assert_eq!(got, cands[0], "lost {lost}: nothing fits"),
            }
        }
        assert_eq!(fallback_horizon(&c, h100, &cands, 0.027, t), cands[3]);
        assert_eq!(fallback_horizon(&c, h100, &cands, 0.031, t), cands[2]);
        assert_eq!(fallback_horizon(&c, h100, &cands, 0.0345, t), cands[1]);
        // Never above the plan, and the plan itself counts when it is not a candidate.
        assert_eq!(fallback_horizon(&c, cands[1], &cands, 0.0, t), cands[1]);
        let h45 = Horizon::try_from(45u16).unwrap();
        assert_eq!(fallback_horizon(&c, h45, &cands, 0.0, t), h45);
        assert_eq!(fallback_horizon(&c, h45, &[], 0.039, t), h45);
        // A NaN loss fits nothing: the smallest.
        assert_eq!(fallback_horizon(&c, h100, &cands, f64::NAN, t), cands[0]);
    }

    #[test]
    fn the_measured_pace_is_the_prior_and_fades() {
        let h = Horizon::try_from(100u16).unwrap();
        let h30 = Horizon::try_from(30u16).unwrap();
        let c = cfg(TimingMode::Measured, 60.0);
        let mut pace = Pace::default();
        assert_eq!(pace.prior_s(h), None, "nothing seen yet");
        // N = 30, 0.27 ms for 2 iterations: 0.09 ms each with the set-up, 3 µs per stage.
        pace.record(h30, 2.7e-4, 2);
        let p = pace.prior_s(h).unwrap();
        assert!((p - 3e-4).abs() < 1e-15, "N = 100 priced from N = 30: {p}");
        let b = onboard(&c, h, 0.02, pace.prior_s(h)).unwrap();
        assert_eq!(b.iteration_s, Some(p));
        // A faster solve does not lower it at once; the slow one fades.
        pace.record(h, 1e-4, 1);
        assert!(pace.prior_s(h).unwrap() > 2.8e-4);
        for _ in 0..200 {
            pace.record(h, 1e-4, 1);
        }
        assert!((pace.prior_s(h).unwrap() - 5e-5).abs() < 1e-12);
        pace.record(h, f64::NAN, 0);
        pace.record(h, -1.0, 0);
        assert!(
            (pace.prior_s(h).unwrap() - 5e-5).abs() < 1e-12,
            "bad readings ignored"
        );
    }
}
