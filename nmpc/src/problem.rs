//! One instance of 6.3.6: model step, target prediction, weights, bounds and the initial
//! state, with the cost, its stage derivatives and the adjoint gradient.

// Index loops mirror the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

use atoc_control::DdrState;
use nalgebra::{SVector, Vector3};

use crate::config::NmpcWeights;
use crate::discrete::{Discretization, Mat99, NodeVal, StageLin};
use crate::target::{TargetState, predict_target};

pub type Vec9 = SVector<f64, 9>;

/// Gradient and (sparse) Hessian of the state part of a stage cost.
#[derive(Debug, Clone, Copy, Default)]
pub struct StateQuad {
    pub g: Vec9,
    /// `∂²/∂x² = ∂²/∂y² = 2 c_d`.
    pub h_pos: f64,
    /// `∂²/∂θ²`.
    pub h_th: f64,
    /// Block on `(ω_r, ω_l)` (state indices 4, 7).
    pub h_w: [[f64; 2]; 2],
}

impl StateQuad {
    pub fn add_to(&self, m: &mut Mat99) {
        m[(0, 0)] += self.h_pos;
        m[(1, 1)] += self.h_pos;
        m[(2, 2)] += self.h_th;
        m[(4, 4)] += self.h_w[0][0];
        m[(4, 7)] += self.h_w[0][1];
        m[(7, 4)] += self.h_w[1][0];
        m[(7, 7)] += self.h_w[1][1];
    }
}

#[derive(Debug, Clone)]
pub struct Problem {
    pub disc: Discretization,
    pub weights: NmpcWeights,
    pub lo: f64,
    pub hi: f64,
    pub horizon: usize,
    pub x0: DdrState,
    /// Predicted target poses `ξ_t(0..=N)`.
    pub target: Vec<Vector3<f64>>,
    pub v_t: f64,
    pub w_t: f64,
}

impl Problem {
    /// Allocates the target table for `horizon`; `set_instance` fills it.
    pub fn new(
        disc: Discretization,
        weights: NmpcWeights,
        lo: f64,
        hi: f64,
        horizon: usize,
    ) -> Self {
        Self {
            disc,
            weights,
            lo,
            hi,
            horizon,
            x0: DdrState::zeros(),
            target: vec![Vector3::zeros(); horizon + 1],
            v_t: 0.0,
            w_t: 0.0,
        }
    }

    /// New initial state and target (no allocation).
    pub fn set_instance(&mut self, x0: &DdrState, target: &TargetState) {
        self.x0 = *x0;
        self.v_t = target.v_mps;
        self.w_t = target.omega_radps;
        predict_target(target, self.disc.ts_s, &mut self.target);
    }

    #[inline]
    pub fn n_nodes(&self) -> usize {
        self.disc.n_nodes()
    }

    /// Residual-type quantities of the state part at stage `k ≥ 1`.
    #[inline]
    fn errors(&self, x: &DdrState, k: usize) -> (f64, f64, f64, f64, f64) {
        let tp = &self.target[k];
        let r = self.disc.wheel_radius_m;
        let d = self.disc.axle_length_m;
        let ex = tp[0] - x[0];
        let ey = tp[1] - x[1];
        let eth = tp[2] - x[2];
        let ev = self.v_t - r * (x[4] + x[7]) / 2.0;
        let ew = self.w_t - r / d * (x[4] - x[7]);
        (ex, ey, eth, ev, ew)
    }

    /// State cost at stage `k ≥ 1`.
    #[inline]
    pub fn state_cost(&self, x: &DdrState, k: usize) -> f64 {
        let w = &self.weights;
        let (ex, ey, eth, ev, ew) = self.errors(x, k);
        let s = eth.sin();
        w.c_d * (ex * ex + ey * ey) + w.c_theta * s * s + w.c_v * ev * ev + w.c_omega * ew * ew
    }

    /// Gradient and Hessian of the state cost at stage `k ≥ 1`; `exact` keeps the true
    /// curvature `2 c_θ cos 2e` of the heading term (Gauss–Newton: `2 c_θ cos² e`).
    #[inline]
    pub fn state_quad(&self, x: &DdrState, k: usize, exact: bool) -> StateQuad {
        let w = &self.weights;
        let r = self.disc.wheel_radius_m;
        let d = self.disc.axle_length_m;
        let (ex, ey, eth, ev, ew) = self.errors(x, k);
        let (s, c) = eth.sin_cos();
        let mut g = Vec9::zeros();
        g[0] = -2.0 * w.c_d * ex;
        g[1] = -2.0 * w.c_d * ey;
        g[2] = -2.0 * w.c_theta * s * c;
        let a = -2.0 * w.c_v * ev * (r / 2.0);
        let b = -2.0 * w.c_omega * ew * (r / d);
        g[4] = a + b;
        g[7] = a - b;
        let hv = 2.0 * w.c_v * (r / 2.0) * (r / 2.0);
        let hw = 2.0 * w.c_omega * (r / d) * (r / d);
        StateQuad {
            g,
            h_pos: 2.0 * w.c_d,
            h_th: if exact {
                2.0 * w.c_theta * (c * c - s * s)
            } else {
                2.0 * w.c_theta * c * c
            },
            h_w: [[hv + hw, hv - hw], [hv - hw, hv + hw]],
        }
    }

    #[inline]
    pub fn input_cost(&self, u: &[f64; 2]) -> f64 {
        self.weights.r_right * u[0] * u[0] + self.weights.r_left * u[1] * u[1]
    }

    /// Simulates `u` (2N) from `x0`, filling `xs` (N+1 states) and the node values
    /// (N·n_nodes); returns `J(u)`.
    pub fn rollout(&self, u: &[f64], xs: &mut [DdrState], vals: &mut [NodeVal]) -> f64 {
        let n = self.horizon;
        let nn = self.n_nodes();
        xs[0] = self.x0;
        let mut j = 0.0;
        for k in 0..n {
            let uk = [u[2 * k], u[2 * k + 1]];
            xs[k + 1] = self
                .disc
                .step_cached(&xs[k], &uk, &mut vals[k * nn..(k + 1) * nn]);
            j += self.input_cost(&uk) + self.state_cost(&xs[k + 1], k + 1);
        }
        j
    }

    /// Exact gradient of `J` at `u` by the adjoint recursion on a trajectory produced by
    /// [`Problem::rollout`]; also stores each stage's linearisation in `lin` and, if asked,
    /// the adjoints `λ(k) = ∂J/∂ξ(k)`, `k = 1..=N`.
    pub fn gradient(
        &self,
        u: &[f64],
        xs: &[DdrState],
        vals: &[NodeVal],
        lin: &mut [StageLin],
        grad: &mut [f64],
        mut lam_out: Option<&mut [Vec9]>,
    ) {
        let n = self.horizon;
        let nn = self.n_nodes();
        let disc = &self.disc;
        let w = &self.weights;
        let mut lam = self.state_quad(&xs[n], n, false).g;
        for k in (0..n).rev() {
            if let Some(lo) = lam_out.as_deref_mut() {
                lo[k + 1] = lam;
            }
            let l = disc.linearize(&vals[k * nn..(k + 1) * nn]);
            lin[k] = l;
            let lw = lam.fixed_rows::<6>(3).into_owned();
            let bw = disc.b_w.transpose() * lw;
            let (lx, ly, lth) = (lam[0], lam[1], lam[2]);
            for i in 0..2 {
                let ui = u[2 * k + i];
                let r = if i == 0 { w.r_right } else { w.r_left };
                grad[2 * k + i] = 2.0 * r * ui
                    + lx * l.x_z[6 + i]
                    + ly * l.y_z[6 + i]
                    + lth * disc.gamma[6 + i]
                    + bw[i];
            }
            let aw = disc.a_w.transpose() * lw;
            let mut nl = Vec9::zeros();
            nl[0] = lx;
            nl[1] = ly;
            nl[2] = lx * l.x_th + ly * l.y_th + lth;
            for i in 0..6 {
                nl[3 + i] = lx * l.x_z[i] + ly * l.y_z[i] + lth * disc.gamma[i] + aw[i];
            }
            if k >= 1 {
                nl += self.state_quad(&xs[k], k, false).g;
            }
            lam = nl;
        }
    }
}

/// `‖P(u − g) − u‖∞` for the box `[lo, hi]`: the first-order optimality residual.
pub fn projected_gradient_inf(u: &[f64], g: &[f64], lo: f64, hi: f64) -> f64 {
    u.iter()
        .zip(g)
        .map(|(&ui, &gi)| ((ui - gi).clamp(lo, hi) - ui).abs())
        .fold(0.0, f64::max)
}
