//! What a solve reports: why it stopped and where it ended.

/// Why a solve stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ExitReason {
    /// Projected-gradient residual within tolerance.
    Converged,
    /// Iteration budget spent.
    MaxIterations,
    /// Time budget spent (per the `Clock` given to `solve`).
    TimeBudget,
    /// No step decreased the cost (line search failed at the largest regularisation).
    NoProgress,
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolveStatus {
    pub exit: ExitReason,
    /// Backward/forward pass pairs performed.
    pub iterations: u32,
    /// `J(u)` at the returned inputs.
    pub cost: f64,
    /// `‖P(u − ∇J(u)) − u‖∞` at the returned inputs.
    pub projected_gradient_inf: f64,
    /// Time spent, from the `Clock` (0 with `NoClock`).
    pub solve_time_s: f64,
}
