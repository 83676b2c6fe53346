//! [`CostFunction`]: `J(u)` of 6.3.6 and its exact (adjoint) gradient, for the tests, the
//! reference solver and other solvers (OpEn/PANOC peers).

use atoc_control::{DdrModel, DdrState};

use crate::config::NmpcConfig;
use crate::discrete::{Discretization, NodeVal, StageLin};
use crate::error::NmpcError;
use crate::problem::{Problem, projected_gradient_inf};
use crate::target::TargetState;

/// The single-shooting cost `J(u)`, `u = [ω_dr(0), ω_dl(0), ω_dr(1), …]` (2N values).
#[derive(Debug, Clone)]
pub struct CostFunction {
    pub(crate) prob: Problem,
    xs: Vec<DdrState>,
    vals: Vec<NodeVal>,
    lin: Vec<StageLin>,
}

pub(crate) fn check_state(state: &DdrState) -> Result<(), NmpcError> {
    if state.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(NmpcError::NonFinite {
            what: "agent state",
        })
    }
}

impl CostFunction {
    pub fn new(
        model: &DdrModel,
        config: &NmpcConfig,
        horizon: usize,
        state: &DdrState,
        target: &TargetState,
    ) -> Result<Self, NmpcError> {
        config.validate()?;
        config.check_model(model)?;
        config.check_horizon(horizon)?;
        check_state(state)?;
        target.check()?;
        let disc = Discretization::new(model, config.ts_s);
        let mut prob = Problem::new(
            disc,
            config.weights,
            config.omega_min_radps,
            config.omega_max_radps,
            horizon,
        );
        prob.set_instance(state, target);
        let nn = prob.n_nodes();
        Ok(Self {
            prob,
            xs: vec![DdrState::zeros(); horizon + 1],
            vals: vec![NodeVal::default(); horizon * nn],
            lin: vec![StageLin::default(); horizon],
        })
    }

    pub fn horizon(&self) -> usize {
        self.prob.horizon
    }

    /// Number of decision variables, `2N`.
    pub fn dimension(&self) -> usize {
        2 * self.prob.horizon
    }

    /// Input bounds `(ω_min, ω_max)` [rad/s], the same for every input.
    pub fn bounds(&self) -> (f64, f64) {
        (self.prob.lo, self.prob.hi)
    }

    /// `J(u)`; NaN when `u` has the wrong length (see [`CostFunction::try_cost`]).
    pub fn cost(&mut self, u: &[f64]) -> f64 {
        self.try_cost(u).unwrap_or(f64::NAN)
    }

    /// `J(u)` and `∇J(u)` into `grad`; NaN (and `grad` untouched) on a length mismatch.
    pub fn cost_and_gradient(&mut self, u: &[f64], grad: &mut [f64]) -> f64 {
        self.try_cost_and_gradient(u, grad).unwrap_or(f64::NAN)
    }

    pub fn try_cost(&mut self, u: &[f64]) -> Result<f64, NmpcError> {
        self.check_len("u", u.len())?;
        Ok(self.prob.rollout(u, &mut self.xs, &mut self.vals))
    }

    pub fn try_cost_and_gradient(&mut self, u: &[f64], grad: &mut [f64]) -> Result<f64, NmpcError> {
        self.check_len("u", u.len())?;
        self.check_len("grad", grad.len())?;
        let j = self.prob.rollout(u, &mut self.xs, &mut self.vals);
        self.prob
            .gradient(u, &self.xs, &self.vals, &mut self.lin, grad, None);
        Ok(j)
    }

    /// `‖P(u − ∇J(u)) − u‖∞` at `u` (uses `grad` as scratch); NaN on a length mismatch.
    pub fn projected_gradient_inf(&mut self, u: &[f64], grad: &mut [f64]) -> f64 {
        if self.try_cost_and_gradient(u, grad).is_err() {
            return f64::NAN;
        }
        projected_gradient_inf(u, grad, self.prob.lo, self.prob.hi)
    }

    /// Predicted agent states `ξ(0..=N)` of the last evaluation.
    pub fn predicted_states(&self) -> &[DdrState] {
        &self.xs
    }

    /// Predicted target poses `[x_t, y_t, θ_t](0..=N)`.
    pub fn target_poses(&self) -> &[nalgebra::Vector3<f64>] {
        &self.prob.target
    }

    fn check_len(&self, what: &'static str, got: usize) -> Result<(), NmpcError> {
        let expected = 2 * self.prob.horizon;
        if got == expected {
            Ok(())
        } else {
            Err(NmpcError::BufferLength {
                what,
                expected,
                got,
            })
        }
    }
}
