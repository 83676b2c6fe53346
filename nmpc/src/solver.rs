//! [`NmpcSolver`]: the public solve entry point, input checks and per-horizon workspaces.

use atoc_control::{DdrModel, DdrState};

use crate::budget::{Budget, Meter};
use crate::clock::Clock;
use crate::config::NmpcConfig;
use crate::cost_function::check_state;
use crate::ddp::Workspace;
use crate::discrete::Discretization;
use crate::error::NmpcError;
use crate::status::{SolveStatus, StartKind};
use crate::target::TargetState;

/// Where a solve starts.
#[derive(Debug, Clone, Copy)]
pub enum WarmStart<'a> {
    /// Every input at the upper bound (thesis 8.1).
    Cold,
    /// A given sequence of 2N inputs (e.g. [`crate::warm::shift_warm_start`] of the previous
    /// solution); values outside the bounds are projected onto them.
    Sequence(&'a [f64]),
    /// A cold solve from several starts ([`crate::starts::MULTI_STARTS`]): each descends a
    /// few iterations ([`MULTI_START_PROBE`]) on the first three fifths of the horizon
    /// ([`crate::starts::probe_horizon`]), the best [`MULTI_START_FINALISTS`] are extended
    /// to the whole horizon and finished, and the lowest cost wins. The status names the
    /// winner.
    MultiStart,
}

/// Iterations each start of a [`WarmStart::MultiStart`] gets on the probe horizon before
/// the finalists are chosen (default of [`NmpcSolver::set_multistart`]).
pub const MULTI_START_PROBE: u32 = 2;
/// Starts of a [`WarmStart::MultiStart`] run to the end (default).
pub const MULTI_START_FINALISTS: usize = 2;

#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// `[ω_dr(0), ω_dl(0), ω_dr(1), ω_dl(1), …]`, 2N values within the bounds.
    pub inputs: Vec<f64>,
    pub status: SolveStatus,
}

impl Solution {
    /// The input to apply now, `ω_d*(0)`.
    pub fn first_input(&self) -> [f64; 2] {
        [self.inputs[0], self.inputs[1]]
    }
}

/// The NMPC solver of 6.3.6. Workspaces are allocated on the first solve at a horizon and
/// reused by every later solve at that horizon.
#[derive(Debug)]
pub struct NmpcSolver {
    model: DdrModel,
    config: NmpcConfig,
    disc: Discretization,
    workspaces: Vec<Option<Box<Workspace>>>,
    multistart: (u32, usize),
}

impl NmpcSolver {
    pub fn new(model: DdrModel, config: NmpcConfig) -> Result<Self, NmpcError> {
        config.validate()?;
        config.check_model(&model)?;
        let disc = Discretization::new(&model, config.ts_s);
        let workspaces = (0..=config.max_horizon).map(|_| None).collect();
        Ok(Self {
            model,
            config,
            disc,
            workspaces,
            multistart: (MULTI_START_PROBE, MULTI_START_FINALISTS),
        })
    }

    /// A [`WarmStart::MultiStart`]'s probe iterations per start and the number of
    /// finalists run to the end (1..=5).
    pub fn set_multistart(&mut self, probe: u32, finalists: usize) {
        self.multistart = (probe, finalists.clamp(1, crate::starts::MULTI_STARTS.len()));
    }

    pub fn config(&self) -> &NmpcConfig {
        &self.config
    }

    /// Backward and forward passes of the last solve at `horizon` (diagnostics; a
    /// multi-start's probes also leave theirs in the probe horizon's workspace).
    pub fn last_passes(&self, horizon: usize) -> Option<(u32, u32)> {
        self.workspaces
            .get(horizon)?
            .as_ref()
            .map(|w| (w.backward_passes, w.forward_passes))
    }

    pub fn model(&self) -> &DdrModel {
        &self.model
    }

    /// Solve 6.3.6 for the measured agent state and target; see the crate docs.
    pub fn solve(
        &mut self,
        state: &DdrState,
        target: &TargetState,
        horizon: usize,
        warm: WarmStart<'_>,
        clock: &dyn Clock,
    ) -> Result<Solution, NmpcError> {
        let mut inputs = vec![0.0; 2 * horizon.min(self.config.max_horizon)];
        let status = self.solve_into(state, target, horizon, warm, clock, &mut inputs)?;
        Ok(Solution { inputs, status })
    }

    /// As [`NmpcSolver::solve`] within a per-solve [`Budget`]; see
    /// [`NmpcSolver::solve_budgeted_into`].
    pub fn solve_budgeted(
        &mut self,
        state: &DdrState,
        target: &TargetState,
        horizon: usize,
        warm: WarmStart<'_>,
        budget: Budget,
        clock: &dyn Clock,
    ) -> Result<Solution, NmpcError> {
        let mut inputs = vec![0.0; 2 * horizon.min(self.config.max_horizon)];
        let status =
            self.solve_budgeted_into(state, target, horizon, warm, budget, clock, &mut inputs)?;
        Ok(Solution { inputs, status })
    }

    /// The sequence a multi-start's start `kind` begins from on this instance (2N values
    /// into `out`; `Given` leaves `out` unchanged).
    pub fn start_sequence(
        &mut self,
        kind: StartKind,
        state: &DdrState,
        target: &TargetState,
        horizon: usize,
        out: &mut [f64],
    ) -> Result<(), NmpcError> {
        self.config.check_horizon(horizon)?;
        check_state(state)?;
        target.check()?;
        if out.len() != 2 * horizon {
            return Err(NmpcError::BufferLength {
                what: "start sequence",
                expected: 2 * horizon,
                got: out.len(),
            });
        }
        let cfg = self.config;
        let disc = &self.disc;
        let ws = self.workspaces[horizon]
            .get_or_insert_with(|| Box::new(Workspace::new(disc.clone(), &cfg, horizon)));
        ws.prob.set_instance(state, target);
        crate::starts::fill(kind, &ws.prob, out);
        Ok(())
    }

    /// As [`NmpcSolver::solve`], writing the 2N inputs into `out`: no allocation after the
    /// first solve at this horizon.
    pub fn solve_into(
        &mut self,
        state: &DdrState,
        target: &TargetState,
        horizon: usize,
        warm: WarmStart<'_>,
        clock: &dyn Clock,
        out: &mut [f64],
    ) -> Result<SolveStatus, NmpcError> {
        self.solve_budgeted_into(state, target, horizon, warm, Budget::UNLIMITED, clock, out)
    }

    /// As [`NmpcSolver::solve_into`] within a per-solve [`Budget`] (the time or iterations
    /// left before the caller's deadline): it returns, with
    /// [`crate::ExitReason::BudgetExhausted`] and the best iterate, when the budget runs out.
    #[allow(clippy::too_many_arguments)]
    pub fn solve_budgeted_into(
        &mut self,
        state: &DdrState,
        target: &TargetState,
        horizon: usize,
        warm: WarmStart<'_>,
        budget: Budget,
        clock: &dyn Clock,
        out: &mut [f64],
    ) -> Result<SolveStatus, NmpcError> {
        budget.validate()?;
        self.config.check_horizon(horizon)?;
        check_state(state)?;
        target.check()?;
        if let WarmStart::Sequence(s) = warm {
            if s.len() != 2 * horizon {
                return Err(NmpcError::WarmStartLength {
                    expected: 2 * horizon,
                    got: s.len(),
                });
            }
            if !s.iter().all(|v| v.is_finite()) {
                return Err(NmpcError::NonFinite { what: "warm start" });
            }
        }
        if out.len() != 2 * horizon {
            return Err(NmpcError::BufferLength {
                what: "solution output",
                expected: 2 * horizon,
                got: out.len(),
            });
        }
        let t0 = clock.now_s();
        let cfg = self.config;
        let disc = &self.disc;
        let probe_h = match warm {
            WarmStart::MultiStart => crate::starts::probe_horizon(horizon),
            _ => horizon,
        };
        for h in [probe_h, horizon] {
            self.workspaces[h]
                .get_or_insert_with(|| Box::new(Workspace::new(disc.clone(), &cfg, h)));
        }
        // The probe's workspace is a shorter horizon's (its own once that one solves).
        let (shorter, rest) = self.workspaces.split_at_mut(horizon);
        let ws = rest[0].as_deref_mut().expect("made above");
        let mut probe_ws =
            (probe_h < horizon).then(|| shorter[probe_h].as_deref_mut().expect("made above"));
        ws.prob.set_instance(state, target);
        ws.backward_passes = 0;
        ws.forward_passes = 0;
        if let Some(p) = probe_ws.as_deref_mut() {
            p.prob.set_instance(state, target);
            p.backward_passes = 0;
            p.forward_passes = 0;
        }
        let mut meter = Meter::new(&cfg, budget, clock, t0);
        let mut status = match warm {
            WarmStart::Cold => {
                ws.u.fill(cfg.omega_max_radps);
                let mut st = ws.run(&cfg, &mut meter, None);
                st.start = StartKind::Upper;
                st
            }
            WarmStart::Sequence(s) => {
                for (d, v) in ws.u.iter_mut().zip(s) {
                    *d = v.clamp(cfg.omega_min_radps, cfg.omega_max_radps);
                }
                ws.run(&cfg, &mut meter, None)
            }
            WarmStart::MultiStart => {
                let (probe, finalists) = self.multistart;
                let st =
                    ws.run_multistart(probe_ws.as_deref_mut(), &cfg, &mut meter, probe, finalists);
                if let Some(p) = probe_ws {
                    ws.backward_passes += p.backward_passes;
                    ws.forward_passes += p.forward_passes;
                }
                st
            }
        };
        out.copy_from_slice(&ws.u);
        status.solve_time_s = clock.now_s() - t0;
        Ok(status)
    }
}
