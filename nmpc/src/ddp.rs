//! The solver's core: per iteration an exact-Hessian (or Gauss–Newton) quadratic model, a
//! box-constrained LQ subproblem solved by a primal–dual active-set iteration over Riccati
//! passes, and a DDP forward pass on the nonlinear model with Levenberg–Marquardt damping.
//! See the crate docs for the method and why.

// Index loops mirror the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

use atoc_control::DdrState;
use nalgebra::{Matrix2, Vector2};

use crate::budget::Meter;
use crate::config::{HessianMode, NmpcConfig};
use crate::discrete::{Discretization, NodeVal, StageLin};
use crate::problem::{Problem, StateQuad, Vec9, projected_gradient_inf};
use crate::riccati::{Pattern, S9, StageQ, add_curvature_from, curvature};
use crate::starts::{MULTI_STARTS, extend_held, fill as fill_start};
use crate::status::{ExitReason, SolveStatus, StartKind};

/// Accept a step when the actual decrease is at least this fraction of the model's.
const ETA: f64 = 1e-4;
/// Line-search halvings tried before raising the Levenberg–Marquardt damping.
const BACKTRACKS: usize = 3;
/// Active-set (PDAS) iterations per QP at most.
const PDAS_MAX: usize = 8;
/// Stop the active-set iteration early once the model's predicted decrease changes by less
/// than this fraction between rounds: an inexact QP is enough far from a solution, and near
/// one the active set settles and the iteration stops by itself (measured on random far
/// chases at N = 100, 1.0 needs ~30 % fewer Riccati passes than 0.2 for the same iterations).
const PDAS_SETTLE: f64 = 1.0;
/// First Levenberg–Marquardt damping [cost/(rad/s)²], about 1/20 of the smallest input
/// curvature `2r`; and the damping at which the solve gives up.
const MU_START: f64 = 1e-4;
const MU_MAX: f64 = 1e12;
/// After a rejected step (the cost rose even at the shortest step) the damping grows this
/// much, to at least `MU_REJECTED`: the model was wrong, and doubling from `MU_START` took
/// 3–4 more rejected QPs to reach the 0.1–100 such steps need. On the cold suites of
/// `atoc bench nmpc` (N = 100, seeds 1 and 2; docs/bench-nmpc.md) a fifth fewer Riccati
/// passes per cold solve, with as many multi-start solves as good as IPOPT's or more.
const MU_GROWTH: f64 = 30.0;
const MU_REJECTED: f64 = 1e-2;

/// Status of one input in the QP's active set.
const FREE: u8 = 0;
const AT_LO: u8 = 1;
const AT_HI: u8 = 2;

/// Everything one horizon needs, allocated once.
#[derive(Debug)]
pub struct Workspace {
    pub prob: Problem,
    pub u: Vec<f64>,
    xs: Vec<DdrState>,
    vals: Vec<NodeVal>,
    lin: Vec<StageLin>,
    grad: Vec<f64>,
    lam: Vec<Vec9>,
    u_new: Vec<f64>,
    xs_new: Vec<DdrState>,
    vals_new: Vec<NodeVal>,
    kff: Vec<Vector2<f64>>,
    kfb: Vec<[[f64; 9]; 2]>,
    /// Per-stage `q_u`, `Q_uu + μI`, `Q_ux` of the last backward pass (QP multipliers).
    st_qu: Vec<[f64; 2]>,
    st_h: Vec<[[f64; 2]; 2]>,
    st_qux: Vec<[[f64; 9]; 2]>,
    /// Active set of the QP, and the linearised step it gives.
    act: Vec<[u8; 2]>,
    dxs: Vec<[f64; 9]>,
    dus: Vec<[f64; 2]>,
    pattern: Pattern,
    /// Stage-cost quadratics on the current trajectory (Gauss–Newton heading curvature) and
    /// the exact heading curvature, `k = 0..=N` (entry 0 unused).
    sq: Vec<StateQuad>,
    h_th_exact: Vec<f64>,
    /// Per stage, the dynamics curvature of the current iterate ([`curvature`]), computed
    /// by the first exact backward pass after each linearisation (`curv_fresh`) and reused
    /// by the others: a QP's active-set rounds and a rejected step's retries share it.
    curv: Vec<S9>,
    curv_fresh: bool,
    /// Each multi-start start's iterate after its probe, start-major.
    probe_u: Vec<f64>,
    /// The last `run` stopped at its probe cap.
    probe_capped: bool,
    /// Backward passes of the last solve (diagnostics).
    pub backward_passes: u32,
    pub forward_passes: u32,
}

#[inline]
fn add_state_quad(sq: &StateQuad, m: &mut S9) {
    m[0][0] += sq.h_pos;
    m[1][1] += sq.h_pos;
    m[2][2] += sq.h_th;
    m[4][4] += sq.h_w[0][0];
    m[7][4] += sq.h_w[0][1];
    m[4][7] += sq.h_w[1][0];
    m[7][7] += sq.h_w[1][1];
}

impl Workspace {
    pub fn new(disc: Discretization, cfg: &NmpcConfig, horizon: usize) -> Self {
        let pattern = Pattern::new(&disc);
        let prob = Problem::new(
            disc,
            cfg.weights,
            cfg.omega_min_radps,
            cfg.omega_max_radps,
            horizon,
        );
        let nn = prob.n_nodes();
        let n = horizon;
        Self {
            prob,
            u: vec![0.0; 2 * n],
            xs: vec![DdrState::zeros(); n + 1],
            vals: vec![NodeVal::default(); n * nn],
            lin: vec![StageLin::default(); n],
            grad: vec![0.0; 2 * n],
            lam: vec![Vec9::zeros(); n + 1],
            u_new: vec![0.0; 2 * n],
            xs_new: vec![DdrState::zeros(); n + 1],
            vals_new: vec![NodeVal::default(); n * nn],
            kff: vec![Vector2::zeros(); n],
            kfb: vec![[[0.0; 9]; 2]; n],
            st_qu: vec![[0.0; 2]; n],
            st_h: vec![[[0.0; 2]; 2]; n],
            st_qux: vec![[[0.0; 9]; 2]; n],
            act: vec![[FREE; 2]; n],
            dxs: vec![[0.0; 9]; n + 1],
            dus: vec![[0.0; 2]; n],
            pattern,
            sq: vec![StateQuad::default(); n + 1],
            h_th_exact: vec![0.0; n + 1],
            curv: vec![[[0.0; 9]; 9]; n],
            curv_fresh: false,
            probe_u: vec![0.0; MULTI_STARTS.len() * 2 * n],
            probe_capped: false,
            backward_passes: 0,
            forward_passes: 0,
        }
    }

    fn evaluate_gradient(&mut self) -> f64 {
        self.prob.gradient(
            &self.u,
            &self.xs,
            &self.vals,
            &mut self.lin,
            &mut self.grad,
            Some(&mut self.lam),
        );
        for k in 1..=self.prob.horizon {
            let gn = self.prob.state_quad(&self.xs[k], k, false);
            let ex = self.prob.state_quad(&self.xs[k], k, true);
            self.sq[k] = gn;
            self.h_th_exact[k] = ex.h_th;
        }
        self.curv_fresh = false;
        projected_gradient_inf(&self.u, &self.grad, self.prob.lo, self.prob.hi)
    }

    /// Runs the solver from `self.u` (already within the bounds), counting on `meter`;
    /// `probe` caps this descent's iterations (a multi-start's probe), stopping it with
    /// `MaxIterations`.
    pub fn run(
        &mut self,
        cfg: &NmpcConfig,
        meter: &mut Meter<'_>,
        probe: Option<u32>,
    ) -> SolveStatus {
        let exact = cfg.hessian == HessianMode::Exact;
        self.probe_capped = false;
        let mut j = self.prob.rollout(&self.u, &mut self.xs, &mut self.vals);
        let mut pg = self.evaluate_gradient();
        let mut mu = 0.0_f64;
        self.init_active_set();
        let mut it = 0u32;

        let exit = loop {
            if pg <= cfg.tolerance * (1.0 + j) {
                break ExitReason::Converged;
            }
            if !(j.is_finite() && pg.is_finite()) {
                break ExitReason::NoProgress;
            }
            if probe.is_some_and(|p| it >= p) {
                self.probe_capped = true;
                break ExitReason::MaxIterations;
            }
            if let Some(why) = meter.stop_before_iteration() {
                break why;
            }
            if mu > MU_MAX {
                break ExitReason::NoProgress;
            }
            it += 1;
            meter.count_iteration();
            let Some((dv1, dv2)) = self.solve_qp(exact, mu) else {
                break ExitReason::NoProgress;
            };
            let mut accepted = None;
            let mut alpha = 1.0;
            let mut rho = 0.0;
            for _ in 0..=BACKTRACKS {
                let jn = self.forward(alpha);
                let expected = -(alpha * dv1 + alpha * alpha * dv2);
                let actual = j - jn;
                rho = if expected > 0.0 {
                    actual / expected
                } else {
                    -1.0
                };
                if jn.is_finite() && actual > 0.0 && rho >= ETA {
                    accepted = Some(jn);
                    break;
                }
                alpha *= 0.5;
            }
            // Levenberg–Marquardt update from the step's quality: a steep rise after a
            // rejected step, else Nielsen's (1999) rule.
            if accepted.is_none() {
                mu = (mu * MU_GROWTH).max(MU_REJECTED);
            } else if alpha < 1.0 {
                mu = (mu * 2.0).max(MU_START);
            } else {
                let f = (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                mu = if mu * f < MU_START * 1e-2 {
                    0.0
                } else {
                    mu * f
                };
            }
            if let Some(jn) = accepted {
                std::mem::swap(&mut self.u, &mut self.u_new);
                std::mem::swap(&mut self.xs, &mut self.xs_new);
                std::mem::swap(&mut self.vals, &mut self.vals_new);
                j = jn;
                pg = self.evaluate_gradient();
            }
        };
        SolveStatus {
            exit,
            iterations: it,
            cost: j,
            projected_gradient_inf: pg,
            solve_time_s: 0.0,
            start: StartKind::Given,
        }
    }

    /// Multi-start (crate docs, [`crate::starts`]). Every start of [`MULTI_STARTS`]
    /// descends for at most `probe` iterations on the probe horizon's problem (`probe_ws`,
    /// the first [`crate::starts::probe_horizon`] stages; `None` when that is this horizon),
    /// the `finalists` lowest after their probe are extended to this horizon (their last
    /// input held, [`crate::starts::extend_held`]) and run to the end, and the lowest final
    /// cost wins. When the budget runs out the best iterate so far is returned.
    pub fn run_multistart(
        &mut self,
        mut probe_ws: Option<&mut Workspace>,
        cfg: &NmpcConfig,
        meter: &mut Meter<'_>,
        probe: u32,
        finalists: usize,
    ) -> SolveStatus {
        let n2 = 2 * self.prob.horizon;
        let mut probe_cost = [f64::INFINITY; MULTI_STARTS.len()];
        // Converged on this horizon already (possible only without a shorter probe).
        let mut done: [Option<SolveStatus>; MULTI_STARTS.len()] = [None; MULTI_STARTS.len()];
        let mut stopped = None;
        for (i, &kind) in MULTI_STARTS.iter().enumerate() {
            meter.restart_pace();
            let (st, capped) = match probe_ws.as_deref_mut() {
                Some(p) => {
                    fill_start(kind, &p.prob, &mut p.u);
                    let st = p.run(cfg, meter, Some(probe));
                    extend_held(&p.u, &mut self.probe_u[i * n2..(i + 1) * n2]);
                    (st, p.probe_capped)
                }
                None => {
                    fill_start(kind, &self.prob, &mut self.u);
                    let st = self.run(cfg, meter, Some(probe));
                    self.probe_u[i * n2..(i + 1) * n2].copy_from_slice(&self.u);
                    if !self.probe_capped {
                        done[i] = Some(SolveStatus { start: kind, ..st });
                    }
                    (st, self.probe_capped)
                }
            };
            probe_cost[i] = st.cost;
            if !capped && !matches!(st.exit, ExitReason::Converged | ExitReason::NoProgress) {
                // The meter stopped it: no time or iterations left for other starts.
                stopped = Some(st.exit);
                break;
            }
        }
        // Starts by probe cost, lowest first (ties: the earlier start).
        let mut order: [usize; MULTI_STARTS.len()] = std::array::from_fn(|k| k);
        order.sort_by(|a, b| probe_cost[*a].total_cmp(&probe_cost[*b]).then(a.cmp(b)));
        let mut best: Option<(usize, SolveStatus)> = None;
        for &i in order.iter().take(finalists.max(1)) {
            if probe_cost[i].is_infinite() {
                break; // not probed: the meter stopped first
            }
            self.u.copy_from_slice(&self.probe_u[i * n2..(i + 1) * n2]);
            let st = match (done[i], stopped) {
                (Some(st), _) => st,
                (None, Some(why)) => {
                    // Out of budget: the iterate as it is, at this horizon's cost.
                    let st = self.run(cfg, meter, Some(0));
                    SolveStatus { exit: why, ..st }
                }
                (None, None) => {
                    meter.restart_pace();
                    let st = self.run(cfg, meter, None);
                    if !matches!(st.exit, ExitReason::Converged | ExitReason::NoProgress) {
                        stopped = Some(st.exit);
                    }
                    st
                }
            };
            self.probe_u[i * n2..(i + 1) * n2].copy_from_slice(&self.u);
            let st = SolveStatus {
                start: MULTI_STARTS[i],
                ..st
            };
            if best.is_none_or(|b| st.cost < b.1.cost) {
                best = Some((i, st));
            }
            if stopped.is_some() && done[i].is_none() {
                break; // one evaluation at this horizon once the budget is gone
            }
        }
        let (i, mut st) = best.expect("the first start is always probed");
        self.u.copy_from_slice(&self.probe_u[i * n2..(i + 1) * n2]);
        st.iterations = meter.iterations;
        st
    }

    #[inline]
    fn stage_quad(&self, k: usize, exact: bool) -> StateQuad {
        let mut sq = self.sq[k];
        if exact {
            sq.h_th = self.h_th_exact[k];
        }
        sq
    }

    /// The stage model at stage `k` (dynamics propagation, stage cost, curvature).
    #[inline]
    fn stage_model(&self, k: usize, v: &S9, vx: &[f64; 9], exact: bool, q: &mut StageQ) {
        let p = &self.prob;
        let w = &p.weights;
        self.pattern.propagate(&self.lin[k], v, vx, q);
        let r2 = [2.0 * w.r_right, 2.0 * w.r_left];
        q.quu[0][0] += r2[0];
        q.quu[1][1] += r2[1];
        q.qu[0] += r2[0] * self.u[2 * k];
        q.qu[1] += r2[1] * self.u[2 * k + 1];
        if k >= 1 {
            let sq = self.stage_quad(k, exact);
            add_state_quad(&sq, &mut q.qxx);
            for (qi, gi) in q.qx.iter_mut().zip(sq.g.iter()) {
                *qi += gi;
            }
        }
        if exact {
            add_curvature_from(&self.curv[k], q);
        }
    }

    /// Inputs at a bound whose gradient pushes outward start in the active set.
    fn init_active_set(&mut self) {
        let (lo, hi) = (self.prob.lo, self.prob.hi);
        for k in 0..self.prob.horizon {
            for i in 0..2 {
                let (ui, gi) = (self.u[2 * k + i], self.grad[2 * k + i]);
                self.act[k][i] = if ui <= lo && gi > 0.0 {
                    AT_LO
                } else if ui >= hi && gi < 0.0 {
                    AT_HI
                } else {
                    FREE
                };
            }
        }
    }

    /// The box-constrained LQ subproblem around the current trajectory, solved by a
    /// primal–dual active-set iteration (Hintermüller, Ito and Kunisch 2002) whose every
    /// step is a Riccati pass with the active inputs fixed at their bounds. Exact second
    /// order first; Gauss–Newton when the exact model is not convex on the free inputs.
    /// Returns the expected-decrease coefficients of the final policy.
    fn solve_qp(&mut self, exact: bool, mu: f64) -> Option<(f64, f64)> {
        let mut use_exact = exact;
        let mut dv = (0.0, 0.0);
        let mut last_pred = f64::NAN;
        for t in 0..PDAS_MAX {
            dv = match self.backward(use_exact, mu) {
                Some(d) => d,
                None => {
                    // Gauss–Newton stage models are positive definite (`V ⪰ 0`, `R ≻ 0`);
                    // only non-finite data can fail here.
                    use_exact = false;
                    self.backward(false, mu)?
                }
            };
            self.linear_rollout();
            let changed = self.update_active_set();
            if !changed {
                break;
            }
            // The model's decrease has settled: a further exact QP solve buys little.
            let pred = -(dv.0 + dv.1);
            if t > 0 && (pred - last_pred).abs() <= PDAS_SETTLE * pred.abs() {
                break;
            }
            last_pred = pred;
        }
        Some(dv)
    }

    /// Backward pass with the active inputs fixed at their bounds; gains go to `kff`,
    /// `kfb`. Returns `None` if a free block of `Q_uu + μI` is not positive definite, else
    /// the model's expected-decrease coefficients `(Σ kᵀq_u, ½ Σ kᵀQ_uu k)`.
    fn backward(&mut self, exact: bool, mu: f64) -> Option<(f64, f64)> {
        self.backward_passes += 1;
        let n = self.prob.horizon;
        let (lo, hi) = (self.prob.lo, self.prob.hi);
        if exact && !self.curv_fresh {
            let nn = self.prob.n_nodes();
            for k in 0..n {
                let lam = &self.lam[k + 1];
                let vals = &self.vals[k * nn..(k + 1) * nn];
                curvature(&self.prob.disc, vals, lam[0], lam[1], &mut self.curv[k]);
            }
            self.curv_fresh = true;
        }
        let mut v: S9 = [[0.0; 9]; 9];
        let tq = self.stage_quad(n, exact);
        add_state_quad(&tq, &mut v);
        let mut vx: [f64; 9] = tq.g.into();
        let mut q = StageQ::default();
        let (mut dv1, mut dv2) = (0.0, 0.0);
        for k in (0..n).rev() {
            self.stage_model(k, &v, &vx, exact, &mut q);
            let quu = Matrix2::new(q.quu[0][0], q.quu[0][1], q.quu[1][0], q.quu[1][1]);
            let hreg = quu + Matrix2::identity() * mu;
            let qu = Vector2::new(q.qu[0], q.qu[1]);
            let mut fixed = [None; 2];
            for i in 0..2 {
                let ui = self.u[2 * k + i];
                fixed[i] = match self.act[k][i] {
                    AT_LO => Some(lo - ui),
                    AT_HI => Some(hi - ui),
                    _ => None,
                };
            }
            let (kf, kb) = stage_policy(&hreg, &qu, &q.qux, fixed)?;
            self.kff[k] = kf;
            self.kfb[k] = kb;
            self.st_qu[k] = q.qu;
            self.st_h[k] = [[hreg[(0, 0)], hreg[(0, 1)]], [hreg[(1, 0)], hreg[(1, 1)]]];
            self.st_qux[k] = q.qux;
            let quk = quu * kf;
            dv1 += kf.dot(&qu);
            dv2 += 0.5 * kf.dot(&quk);
            // V = Q_xx + Kᵀ(Q_uu K + Q_ux) + Q_uxᵀ K, v = q_x + Kᵀ(Q_uu k + q_u) + Q_uxᵀ k:
            // the model's value under the affine policy (exact for any k, K).
            let mut g = [[0.0; 9]; 2];
            for c in 0..9 {
                g[0][c] = quu[(0, 0)] * kb[0][c] + quu[(0, 1)] * kb[1][c] + q.qux[0][c];
                g[1][c] = quu[(1, 0)] * kb[0][c] + quu[(1, 1)] * kb[1][c] + q.qux[1][c];
            }
            for c in 0..9 {
                for r in 0..=c {
                    let val = q.qxx[c][r]
                        + kb[0][r] * g[0][c]
                        + kb[1][r] * g[1][c]
                        + q.qux[0][r] * kb[0][c]
                        + q.qux[1][r] * kb[1][c];
                    v[c][r] = val;
                    v[r][c] = val;
                }
            }
            let s0 = quk[0] + qu[0];
            let s1 = quk[1] + qu[1];
            for r in 0..9 {
                vx[r] = q.qx[r]
                    + kb[0][r] * s0
                    + kb[1][r] * s1
                    + q.qux[0][r] * kf[0]
                    + q.qux[1][r] * kf[1];
            }
        }
        Some((dv1, dv2))
    }

    /// The QP step along the linearised dynamics: `δu = k + K δξ`, `δξ⁺ = A δξ + B δu`.
    fn linear_rollout(&mut self) {
        let p = &self.prob;
        let disc = &p.disc;
        let mut dx = [0.0; 9];
        for k in 0..p.horizon {
            self.dxs[k] = dx;
            let kb = &self.kfb[k];
            let mut du = [self.kff[k][0], self.kff[k][1]];
            for r in 0..9 {
                du[0] += kb[0][r] * dx[r];
                du[1] += kb[1][r] * dx[r];
            }
            self.dus[k] = du;
            let l = &self.lin[k];
            let dz = [dx[3], dx[4], dx[5], dx[6], dx[7], dx[8], du[0], du[1]];
            let (mut ax, mut ay, mut ath) = (0.0, 0.0, 0.0);
            for i in 0..8 {
                ax += l.x_z[i] * dz[i];
                ay += l.y_z[i] * dz[i];
                ath += disc.gamma[i] * dz[i];
            }
            let mut nx = [0.0; 9];
            nx[0] = dx[0] + l.x_th * dx[2] + ax;
            nx[1] = dx[1] + l.y_th * dx[2] + ay;
            nx[2] = dx[2] + ath;
            for r in 0..6 {
                let mut acc = disc.b_w[(r, 0)] * du[0] + disc.b_w[(r, 1)] * du[1];
                for c in 0..6 {
                    acc += disc.a_w[(r, c)] * dz[c];
                }
                nx[3 + r] = acc;
            }
            dx = nx;
        }
        self.dxs[p.horizon] = dx;
    }

    /// One primal–dual active-set update from the QP step: a free input whose step leaves
    /// the box joins the active set at that bound; an active input whose multiplier has the
    /// wrong sign (the model would decrease by moving it inward) leaves. Returns whether
    /// the set changed.
    fn update_active_set(&mut self) -> bool {
        let (lo, hi) = (self.prob.lo, self.prob.hi);
        let tol = 1e-12 * (hi - lo);
        let mut changed = false;
        for k in 0..self.prob.horizon {
            let (du, dx) = (&self.dus[k], &self.dxs[k]);
            for i in 0..2 {
                let h = &self.st_h[k][i];
                let mut m = self.st_qu[k][i] + h[0] * du[0] + h[1] * du[1];
                for r in 0..9 {
                    m += self.st_qux[k][i][r] * dx[r];
                }
                let un = self.u[2 * k + i] + du[i];
                let next = match self.act[k][i] {
                    AT_LO if m < 0.0 => FREE,
                    AT_HI if m > 0.0 => FREE,
                    FREE if un < lo - tol => AT_LO,
                    FREE if un > hi + tol => AT_HI,
                    s => s,
                };
                if next != self.act[k][i] {
                    self.act[k][i] = next;
                    changed = true;
                }
            }
        }
        changed
    }

    /// Forward pass with feed-forward step `alpha` into the `_new` buffers, inputs clamped
    /// to the bounds and the trust region; returns the cost.
    fn forward(&mut self, alpha: f64) -> f64 {
        self.forward_passes += 1;
        let p = &self.prob;
        let n = p.horizon;
        let nn = p.n_nodes();
        self.xs_new[0] = p.x0;
        let mut j = 0.0;
        for k in 0..n {
            let dx = self.xs_new[k] - self.xs[k];
            let kb = &self.kfb[k];
            let mut du = self.kff[k] * alpha;
            for r in 0..9 {
                du[0] += kb[0][r] * dx[r];
                du[1] += kb[1][r] * dx[r];
            }
            let mut uk = [0.0; 2];
            for i in 0..2 {
                let ui = self.u[2 * k + i];
                uk[i] = (ui + du[i]).clamp(p.lo, p.hi);
                self.u_new[2 * k + i] = uk[i];
            }
            self.xs_new[k + 1] = p.disc.step_cached(
                &self.xs_new[k],
                &uk,
                &mut self.vals_new[k * nn..(k + 1) * nn],
            );
            j += p.input_cost(&uk) + p.state_cost(&self.xs_new[k + 1], k + 1);
        }
        j
    }
}

/// The stage policy `δu = k + K δξ` with the fixed inputs at their given steps and the free
/// ones minimising the stage model: `k_f = −H_ff⁻¹(q_f + H_fc c)`, `K_f = −H_ff⁻¹ Q_ux,f`,
/// `K = 0` on fixed inputs. `None` when `H_ff` is not positive definite.
#[inline]
fn stage_policy(
    h: &Matrix2<f64>,
    g: &Vector2<f64>,
    qux: &[[f64; 9]; 2],
    fixed: [Option<f64>; 2],
) -> Option<(Vector2<f64>, [[f64; 9]; 2])> {
    let mut kb = [[0.0; 9]; 2];
    match fixed {
        [None, None] => {
            let det = h[(0, 0)] * h[(1, 1)] - h[(0, 1)] * h[(1, 0)];
            if !(h[(0, 0)] > 0.0 && det > 0.0) {
                return None;
            }
            let (i00, i01, i11) = (h[(1, 1)] / det, -h[(0, 1)] / det, h[(0, 0)] / det);
            for c in 0..9 {
                kb[0][c] = -(i00 * qux[0][c] + i01 * qux[1][c]);
                kb[1][c] = -(i01 * qux[0][c] + i11 * qux[1][c]);
            }
            let kf = Vector2::new(-(i00 * g[0] + i01 * g[1]), -(i01 * g[0] + i11 * g[1]));
            Some((kf, kb))
        }
        [Some(c0), Some(c1)] => Some((Vector2::new(c0, c1), kb)),
        [Some(c), None] | [None, Some(c)] => {
            let (fi, ci) = if fixed[0].is_some() { (1, 0) } else { (0, 1) };
            let hff = h[(fi, fi)];
            if hff.is_nan() || hff <= 0.0 {
                return None;
            }
            let mut kf = Vector2::zeros();
            kf[ci] = c;
            kf[fi] = -(g[fi] + h[(fi, ci)] * c) / hff;
            for col in 0..9 {
                kb[fi][col] = -qux[fi][col] / hff;
            }
            Some((kf, kb))
        }
    }
}
