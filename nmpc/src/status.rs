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
    /// The caller's per-solve [`crate::Budget`] (iterations or time left before the
    /// period's deadline) ran out first: the inputs are the best iterate reached.
    BudgetExhausted,
}

/// The start a solve's returned inputs descend from.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Default,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum StartKind {
    /// The caller's sequence ([`crate::WarmStart::Sequence`]).
    #[default]
    Given,
    /// Every input at the upper bound (thesis 8.1, [`crate::WarmStart::Cold`]).
    Upper,
    /// Every input zero.
    Zero,
    /// Every input at the lower bound.
    Lower,
    /// A pursuit rollout that turns the front toward the target and drives at it.
    TurnForward,
    /// The same with the back toward the target, driving in reverse.
    TurnBackward,
}

impl StartKind {
    pub fn as_str(self) -> &'static str {
        match self {
            StartKind::Given => "given",
            StartKind::Upper => "upper",
            StartKind::Zero => "zero",
            StartKind::Lower => "lower",
            StartKind::TurnForward => "turn_forward",
            StartKind::TurnBackward => "turn_backward",
        }
    }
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
    /// Which start the returned inputs descend from (the winner of a multi-start).
    #[serde(default)]
    pub start: StartKind,
}
