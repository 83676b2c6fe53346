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

/// The budget of an onboard solve at `horizon` after `lost_s`; `None` when not even a solve
/// without iterations fits (the agent then holds its sequence).
pub(crate) fn onboard(cfg: &AgentConfig, horizon: Horizon, lost_s: f64) -> Option<Budget> {
    let left_s = cfg.ts_s - lost_s.max(0.0) - cfg.deadline_margin_s;
    if left_s.is_nan() || left_s <= 0.0 {
        return None;
    }
    let machine_s = left_s / cfg.cpu_factor;
    match cfg.timing {
        TimingMode::Measured => Some(Budget::time_s(machine_s)),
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
                }) = onboard(&c, h, lost)
                else {
                    panic!("cpu {cpu} lost {lost}: {:?}", onboard(&c, h, lost));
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
        let b = onboard(&c, h, 0.01).unwrap();
        let want = (0.04 - 0.01 - 0.002) / 4.0;
        assert!((b.time_s.unwrap() - want).abs() < 1e-15);
        assert_eq!(b.iterations, None);
    }

    #[test]
    fn no_budget_when_nothing_fits() {
        let h = Horizon::try_from(100u16).unwrap();
        for t in [TimingMode::Measured, TimingMode::Modeled] {
            assert_eq!(onboard(&cfg(t, 1.0), h, 0.039), None);
            assert_eq!(onboard(&cfg(t, 1.0), h, f64::NAN), None);
        }
        // Modeled: the fixed cost alone over the time left.
        let c = cfg(TimingMode::Modeled, 1e4);
        assert!(1e4 * c.modeled.solve_s(h, 0) > 0.038);
        assert_eq!(onboard(&c, h, 0.0), None);
    }
}
