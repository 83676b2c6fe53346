//! The NMPC of thesis 6.3.6: a differential-drive robot (the 9-state model of 5.1.2)
//! chasing a target that moves as a unicycle. No I/O and no clock: time enters through
//! [`Clock`].
//!
//! # The problem
//!
//! Decision variables `u = (ω_d(0), …, ω_d(N−1)) ∈ [ω_min, ω_max]^{2N}` (stage-major:
//! `[ω_dr(0), ω_dl(0), ω_dr(1), …]`). With `ξ(0)` the measured state,
//! `ξ(k+1) = f_k(ξ(k), u(k))` the RK4 step of `DdrModel::derivative` over `T_s`
//! (Algorithm 1: split into equal substeps when `T_s` exceeds the RK4 bound 6.1.10; at
//! Table 3.2 the bound is 0.0466 s, so `T_s = 0.04` is one step), and the target
//! `ξ_t(k)` predicted by RK4 of the unicycle (3.1.1) at the measured, constant
//! `(ṽ_t, ω̃_t)`:
//!
//! ```text
//! J(u) = Σ_{k=1..N} [ c_d ‖p_t(k) − p(k)‖² + c_θ sin²(θ_t(k) − θ(k))
//!                     + c_v (v_t − v(k))² + c_ω (ω_t − ω(k))² ]
//!      + Σ_{k=0..N−1} [ r_r ω_dr(k)² + r_l ω_dl(k)² ]
//! ```
//!
//! with `[v(k), ω(k)] = ddr2uni(ω_r(k), ω_l(k))` (3.1.6) and `1 − cos² = sin²` (6.3.3).
//!
//! **Stage indexing.** 6.3.6 sums the state terms over `k = 0..N−1`; the `k = 0` term is a
//! constant (the measured state), and the last input `u(N−1)` would then only be seen by
//! `R` and be driven to zero. Here the state terms are evaluated on `ξ(1..N)`, so
//! `J = J_6.3.6 − const + (state terms at ξ(N))`: every input affects the state it
//! produces, and `ξ(N)` acts as a terminal cost.
//!
//! The cost is a nonlinear least-squares problem with 7 residuals per stage. It is
//! non-convex with several local minima (driving backwards is allowed, and `sin²` aligns
//! modulo π), so solvers are compared on the final cost they reach, not only on time.
//!
//! # Weights
//!
//! `c_d = 1.2·10⁴ 1/m²`, `c_θ = 5` (Table 8.3). `C_vω` and `R` are illegible in the thesis;
//! [`NmpcWeights`] chooses `C_vω = diag(100 s²/m², 1 s²/rad²)`, `R = 10⁻³·I s²/rad²` by a
//! scale analysis of one stage (a 1 cm position error costs 1.2; a 0.1 m/s speed error and
//! a 1 rad/s yaw-rate error each about the same; a full-scale 10 rad/s input 0.1), all
//! configurable through serde.
//!
//! # The step's structure (module [`discrete`])
//!
//! With `z = [w; u] ∈ ℝ⁸` (six wheel states, two inputs) each RK4 stage is linear in `z`,
//! so one step is exactly `w⁺ = A_w w + B_w u`, `θ⁺ = θ + γᵀz`,
//! `x⁺ = x + Σ_j ρ_j (α_jᵀz) cos(θ + β_jᵀz)` (and `y⁺` with `sin`), with constants computed
//! once per model and `T_s`. Only the position rows are nonlinear; their first and second
//! derivatives are cheap closed forms, checked against finite differences in the tests.
//! The gradient of `J` is exact (adjoint recursion), never finite differences.
//!
//! # The solver (module `ddp`)
//!
//! A second-order method on the shooting formulation whose every iteration costs `O(N)`:
//!
//! 1. **Model.** Around the current (feasible) trajectory, the quadratic model of `J` in
//!    `(δξ, δu)`: exact Hessian of the Lagrangian (the `2 c_θ cos 2e` curvature of the
//!    heading term and the position curvature of the step weighted by the adjoint
//!    `λ = ∂J/∂ξ`), i.e. the Newton model of `J(u)`; if that model is not convex on the free
//!    inputs, the Gauss–Newton model for this iteration. Gauss–Newton alone converges
//!    only linearly (often slowly) when residuals stay large (far chase); exact second order
//!    converges quadratically near a solution.
//! 2. **Box-constrained LQ subproblem.** Solved by a primal–dual active-set iteration
//!    (Hintermüller, Ito and Kunisch 2002) whose every step is one Riccati backward pass
//!    with the active inputs fixed at their bounds (structured 9×9 products, module
//!    `riccati`) plus a linearised rollout; the active set carries over between iterations.
//!    Fixing the active set from the QP itself (instead of clamping each stage's
//!    feed-forward alone, as box-DDP does) keeps the feedback from driving other inputs
//!    into their bounds, which otherwise makes the model's predicted decrease meaningless on
//!    saturated chase trajectories. The iteration stops early once the predicted decrease
//!    settles (an inexact QP suffices far from a solution; near one the set stops changing).
//! 3. **Step.** A DDP forward pass, `u = clamp(ū + α k + K (ξ − ξ̄))`, on the nonlinear
//!    model: every iterate is dynamically feasible and within the bounds exactly. Accepted
//!    when the decrease is at least `10⁻⁴` of the model's; otherwise `α` halves (three
//!    times), and if no step was accepted the Levenberg–Marquardt damping `μ` on `Q_uu`
//!    grows thirtyfold (to at least `10⁻²`) for the next QP. After accepted steps it
//!    follows Nielsen's rule and shrinks back to zero.
//!
//! **Convergence** is declared on the first-order residual
//! `‖P(u − ∇J(u)) − u‖∞ ≤ tolerance · (1 + J(u))`, `P` the projection onto the box, with
//! the exact gradient. The residual has units of `J` per rad/s, so the tolerance is relative
//! to the cost: no single input moved by 1 rad/s could lower `J` by more than a fraction
//! `tolerance` of it (to first order). The default `10⁻⁸` is well above the rounding
//! floor of the gradient (solves converge at `10⁻¹⁰` in the tests) and leaves the first
//! input's error far below anything the wheels could follow.
//!
//! **Starts.** [`WarmStart::Cold`] puts every input at the upper bound (thesis 8.1);
//! [`WarmStart::Sequence`] starts from a given sequence (typically
//! [`shift_warm_start`] of the previous solution), projected onto the bounds.
//! Note that on targets ahead of the robot the cold start is often already a KKT point
//! (full speed ahead is a local minimum), so a cold solve may return after zero iterations.
//! [`WarmStart::MultiStart`] is the cold solve the services use: the five starts of
//! [`starts::MULTI_STARTS`] each descend [`MULTI_START_PROBE`] iterations on the first
//! `M = round(3N/5)` stages (the prefix problem, [`starts::probe_horizon`]), the
//! [`MULTI_START_FINALISTS`] lowest are extended to N stages (last input held) and solved
//! to convergence, and the lowest final cost wins.
//!
//! **Budgets**: `max_iterations` and `max_time_s` (read from the `Clock` once per
//! iteration). **Workspaces** are allocated on the first solve at a horizon and reused
//! (no allocation inside a solve afterwards, with [`NmpcSolver::solve_into`]). Solves are
//! deterministic: the same inputs give bit-identical outputs, whatever was solved before.
//! Bad input gives an [`NmpcError`], never a panic.
//!
//! [`reference::spectral_projected_gradient`] is an independent first-order method on
//! [`CostFunction`], used by the tests to check the solver.

pub use atoc_control::clock;
pub mod budget;
pub mod config;
pub mod cost_function;
mod ddp;
pub mod discrete;
pub mod error;
mod fingerprint;
pub mod problem;
pub mod reference;
mod riccati;
pub mod solver;
pub mod starts;
pub mod status;
pub mod target;
pub mod warm;

pub use atoc_control::{DdrModel, DdrState};
pub use budget::{Budget, PACE_MARGIN};
pub use clock::{Clock, NoClock};
pub use config::{HessianMode, NmpcConfig, NmpcWeights};
pub use cost_function::CostFunction;
pub use error::NmpcError;
pub use solver::{MULTI_START_FINALISTS, MULTI_START_PROBE, NmpcSolver, Solution, WarmStart};
pub use status::{ExitReason, SolveStatus, StartKind};
pub use target::TargetState;
pub use warm::{cold_start, shift_warm_start};
