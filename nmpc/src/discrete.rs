//! The discrete step `ξ(k+1) = f_k(ξ(k), u(k))` of 6.1.5 (RK4 of 5.1.2, substepped per
//! Algorithm 1), rewritten to expose its structure.
//!
//! With `z = [w; u] ∈ ℝ⁸` (the six wheel states and the two inputs), every RK4 stage of
//! the wheel subsystem is linear in `z`, hence so are the stage body speeds
//! `v_j = α_jᵀ z` and the stage headings `θ_j = θ + β_jᵀ z`. The pose integrand does not
//! depend on `x, y`, so one step is exactly
//!
//! ```text
//! x⁺ = x + Σ_j ρ_j v_j cos θ_j        y⁺ = y + Σ_j ρ_j v_j sin θ_j
//! θ⁺ = θ + γᵀ z                        w⁺ = A_w w + B_w u
//! ```
//!
//! over the `4·m` stages `j` of the `m` substeps (`ρ_j = h c_j / 6`, `c = 1,2,2,1`,
//! `h = T_s/m`). `α_j, β_j, γ, A_w, B_w` depend only on the model and `T_s` and are
//! computed once. This is the same arithmetic as `DdrModel::step` up to rounding.

// Index loops mirror the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

use atoc_control::{DdrModel, DdrState};
use nalgebra::{SMatrix, SVector};

pub type Vec8 = SVector<f64, 8>;
pub type Mat66 = SMatrix<f64, 6, 6>;
pub type Mat62 = SMatrix<f64, 6, 2>;
pub type Mat99 = SMatrix<f64, 9, 9>;
pub type Mat92 = SMatrix<f64, 9, 2>;

/// One RK4 stage of the pose integrand.
#[derive(Debug, Clone, Copy)]
pub struct Node {
    pub rho: f64,
    pub alpha: Vec8,
    pub beta: Vec8,
}

/// The structured step for one model and sample time.
#[derive(Debug, Clone)]
pub struct Discretization {
    pub ts_s: f64,
    pub substeps: usize,
    pub nodes: Vec<Node>,
    pub gamma: Vec8,
    pub a_w: Mat66,
    pub b_w: Mat62,
    pub wheel_radius_m: f64,
    pub axle_length_m: f64,
}

/// Per-node values at a point: body speed, cos and sin of the heading.
#[derive(Debug, Clone, Copy, Default)]
pub struct NodeVal {
    pub v: f64,
    pub c: f64,
    pub s: f64,
}

/// First derivatives of the pose rows of one step (the other rows are constant).
#[derive(Debug, Clone, Copy, Default)]
pub struct StageLin {
    pub x_th: f64,
    pub y_th: f64,
    pub x_z: Vec8,
    pub y_z: Vec8,
}

#[inline]
pub fn z_of(x: &DdrState, u: &[f64; 2]) -> Vec8 {
    Vec8::from([x[3], x[4], x[5], x[6], x[7], x[8], u[0], u[1]])
}

impl Discretization {
    pub fn new(model: &DdrModel, ts_s: f64) -> Self {
        let m = model.substeps_for(ts_s).max(1);
        let h = ts_s / m as f64;
        let (f_r, g_r, f_l, g_l) = model.wheel_matrices();
        let mut f6 = Mat66::zeros();
        f6.fixed_view_mut::<3, 3>(0, 0).copy_from(f_r);
        f6.fixed_view_mut::<3, 3>(3, 3).copy_from(f_l);
        let mut g6 = Mat62::zeros();
        g6.fixed_view_mut::<3, 1>(0, 0).copy_from(g_r);
        g6.fixed_view_mut::<3, 1>(3, 1).copy_from(g_l);
        let r = model.params.wheel_radius_m;
        let d = model.params.axle_length_m;
        // Wheel state as a linear map of z (6×8), heading offset as a linear form of z.
        type Map = SMatrix<f64, 6, 8>;
        let deriv = |mm: &Map| -> Map {
            let mut out = f6 * mm;
            let mut ublk = out.fixed_view_mut::<6, 2>(0, 6);
            ublk += g6;
            out
        };
        let speeds = |mm: &Map| -> (Vec8, Vec8) {
            let wr = mm.row(1).transpose();
            let wl = mm.row(4).transpose();
            ((wr + wl) * (r / 2.0), (wr - wl) * (r / d))
        };
        let mut w = Map::zeros();
        w.fixed_view_mut::<6, 6>(0, 0).fill_with_identity();
        let mut t = Vec8::zeros();
        let mut nodes = Vec::with_capacity(4 * m);
        let c = [1.0, 2.0, 2.0, 1.0];
        for _ in 0..m {
            let m1 = w;
            let d1 = deriv(&m1);
            let m2 = w + d1 * (h / 2.0);
            let d2 = deriv(&m2);
            let m3 = w + d2 * (h / 2.0);
            let d3 = deriv(&m3);
            let m4 = w + d3 * h;
            let d4 = deriv(&m4);
            let (v1, e1) = speeds(&m1);
            let (v2, e2) = speeds(&m2);
            let (v3, e3) = speeds(&m3);
            let (v4, e4) = speeds(&m4);
            let b1 = t;
            let b2 = t + e1 * (h / 2.0);
            let b3 = t + e2 * (h / 2.0);
            let b4 = t + e3 * h;
            for (i, (a, b)) in [(v1, b1), (v2, b2), (v3, b3), (v4, b4)]
                .into_iter()
                .enumerate()
            {
                nodes.push(Node {
                    rho: h * c[i] / 6.0,
                    alpha: a,
                    beta: b,
                });
            }
            t += (e1 + e2 * 2.0 + e3 * 2.0 + e4) * (h / 6.0);
            w += (d1 + d2 * 2.0 + d3 * 2.0 + d4) * (h / 6.0);
        }
        Self {
            ts_s,
            substeps: m,
            nodes,
            gamma: t,
            a_w: w.fixed_view::<6, 6>(0, 0).into_owned(),
            b_w: w.fixed_view::<6, 2>(0, 6).into_owned(),
            wheel_radius_m: r,
            axle_length_m: d,
        }
    }

    pub fn n_nodes(&self) -> usize {
        self.nodes.len()
    }

    /// One step; stores the per-node values in `vals` (length `n_nodes`) for the
    /// derivatives.
    #[inline]
    pub fn step_cached(&self, x: &DdrState, u: &[f64; 2], vals: &mut [NodeVal]) -> DdrState {
        let z = z_of(x, u);
        let th = x[2];
        let (mut px, mut py) = (x[0], x[1]);
        for (node, val) in self.nodes.iter().zip(vals.iter_mut()) {
            let v = node.alpha.dot(&z);
            let (s, c) = (th + node.beta.dot(&z)).sin_cos();
            px += node.rho * v * c;
            py += node.rho * v * s;
            *val = NodeVal { v, c, s };
        }
        let w = SVector::<f64, 6>::from([x[3], x[4], x[5], x[6], x[7], x[8]]);
        let wn = self.a_w * w + self.b_w * nalgebra::Vector2::new(u[0], u[1]);
        DdrState::from([
            px,
            py,
            th + self.gamma.dot(&z),
            wn[0],
            wn[1],
            wn[2],
            wn[3],
            wn[4],
            wn[5],
        ])
    }

    /// One step without keeping node values.
    pub fn step(&self, x: &DdrState, u: &[f64; 2]) -> DdrState {
        let mut vals = [NodeVal::default(); 64];
        if self.nodes.len() <= 64 {
            self.step_cached(x, u, &mut vals[..self.nodes.len()])
        } else {
            let mut v = vec![NodeVal::default(); self.nodes.len()];
            self.step_cached(x, u, &mut v)
        }
    }

    /// First derivatives of the pose rows from the node values of a step.
    #[inline]
    pub fn linearize(&self, vals: &[NodeVal]) -> StageLin {
        let mut l = StageLin::default();
        for (node, val) in self.nodes.iter().zip(vals) {
            let rv = node.rho * val.v;
            l.x_th -= rv * val.s;
            l.y_th += rv * val.c;
            l.x_z += node.alpha * (node.rho * val.c) - node.beta * (rv * val.s);
            l.y_z += node.alpha * (node.rho * val.s) + node.beta * (rv * val.c);
        }
        l
    }

    /// Dense Jacobians `(∂f/∂ξ, ∂f/∂u)` of a step from its linearisation.
    pub fn dense_jacobians(&self, lin: &StageLin) -> (Mat99, Mat92) {
        let mut a = Mat99::zeros();
        let mut b = Mat92::zeros();
        a[(0, 0)] = 1.0;
        a[(1, 1)] = 1.0;
        a[(2, 2)] = 1.0;
        a[(0, 2)] = lin.x_th;
        a[(1, 2)] = lin.y_th;
        for j in 0..6 {
            a[(0, 3 + j)] = lin.x_z[j];
            a[(1, 3 + j)] = lin.y_z[j];
            a[(2, 3 + j)] = self.gamma[j];
        }
        for j in 0..2 {
            b[(0, j)] = lin.x_z[6 + j];
            b[(1, j)] = lin.y_z[6 + j];
            b[(2, j)] = self.gamma[6 + j];
        }
        a.fixed_view_mut::<6, 6>(3, 3).copy_from(&self.a_w);
        b.fixed_view_mut::<6, 2>(3, 0).copy_from(&self.b_w);
        (a, b)
    }

    /// Second derivatives of `λ_x x⁺ + λ_y y⁺` with respect to `(θ, z)` (9×9, order
    /// `θ, w₀..w₅, u₀, u₁`): `Σ_j ρ_j [−v_j(λ_x c_j + λ_y s_j) b̃ b̃ᵀ
    /// + (λ_y c_j − λ_x s_j)(ã b̃ᵀ + b̃ ãᵀ)]`, `b̃ = [1; β_j]`, `ã = [0; α_j]`.
    pub fn pose_curvature(&self, vals: &[NodeVal], lx: f64, ly: f64) -> Mat99 {
        let mut hm = Mat99::zeros();
        for (node, val) in self.nodes.iter().zip(vals) {
            let p = -node.rho * val.v * (lx * val.c + ly * val.s);
            let q = node.rho * (ly * val.c - lx * val.s);
            let mut bt = SVector::<f64, 9>::zeros();
            let mut at = SVector::<f64, 9>::zeros();
            bt[0] = 1.0;
            for i in 0..8 {
                bt[1 + i] = node.beta[i];
                at[1 + i] = node.alpha[i];
            }
            // p b bᵀ + q (a bᵀ + b aᵀ) = b (p b + q a)ᵀ + q a bᵀ
            let pb_qa = bt * p + at * q;
            hm += bt * pb_qa.transpose() + at * (bt * q).transpose();
        }
        hm
    }
}
