//! One stage of the backward pass on the structured Jacobians, with plain arrays.
//!
//! `A = ∂f/∂ξ` is the identity on `x, y`; its `θ` column has the pose rows and a one; each
//! wheel column has the pose rows, the heading row `γ` and one 3×3 block of `A_w`. Each
//! column of `B = ∂f/∂u` has the pose rows, `γ` and one wheel's `B_w` column. The stage
//! products `AᵀVA`, `BᵀVA`, `BᵀVB` are written out on that pattern (about a third of the
//! dense 9×9 work), with only the pose-row entries changing from stage to stage.

// Index loops mirror the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

use crate::discrete::{Discretization, NodeVal, StageLin};

/// Symmetric 9×9 stored by columns (`m[c][r]`), kept full.
pub type S9 = [[f64; 9]; 9];

/// The constant parts of the Jacobians for one discretisation.
#[derive(Debug, Clone)]
pub struct Pattern {
    /// Heading row `γ` over `z = [w; u]`.
    gamma: [f64; 8],
    /// Wheel blocks of `A_w` by wheel: `aw[wheel][r][c]`.
    aw: [[[f64; 3]; 3]; 2],
    /// Wheel columns of `B_w`: `bw[wheel][r]`.
    bw: [[f64; 3]; 2],
}

/// Quadratic model of one stage before the stage cost is added.
#[derive(Debug, Clone, Default)]
pub struct StageQ {
    pub qxx: S9,
    /// `Q_ux` by rows: `qux[i][c]`.
    pub qux: [[f64; 9]; 2],
    pub quu: [[f64; 2]; 2],
    pub qx: [f64; 9],
    pub qu: [f64; 2],
}

impl Pattern {
    pub fn new(disc: &Discretization) -> Self {
        let mut aw = [[[0.0; 3]; 3]; 2];
        let mut bw = [[0.0; 3]; 2];
        for wh in 0..2 {
            for r in 0..3 {
                for c in 0..3 {
                    aw[wh][r][c] = disc.a_w[(3 * wh + r, 3 * wh + c)];
                }
                bw[wh][r] = disc.b_w[(3 * wh + r, wh)];
            }
        }
        Self {
            gamma: disc.gamma.into(),
            aw,
            bw,
        }
    }

    /// `Aᵀ m` for a 9-vector `m` (one column of `AᵀM`, or `Aᵀv`).
    #[inline(always)]
    fn at_mul(&self, lin: &StageLin, m: &[f64; 9], out: &mut [f64; 9]) {
        let g = &self.gamma;
        out[0] = m[0];
        out[1] = m[1];
        out[2] = lin.x_th * m[0] + lin.y_th * m[1] + m[2];
        for wh in 0..2 {
            let a = &self.aw[wh];
            let o = 3 * wh;
            for c in 0..3 {
                let z = o + c;
                out[3 + z] = lin.x_z[z] * m[0]
                    + lin.y_z[z] * m[1]
                    + g[z] * m[2]
                    + a[0][c] * m[3 + o]
                    + a[1][c] * m[4 + o]
                    + a[2][c] * m[5 + o];
            }
        }
    }

    /// `b_iᵀ m` for input `i`.
    #[inline(always)]
    fn bt_dot(&self, lin: &StageLin, i: usize, m: &[f64; 9]) -> f64 {
        let b = &self.bw[i];
        let o = 3 + 3 * i;
        lin.x_z[6 + i] * m[0]
            + lin.y_z[6 + i] * m[1]
            + self.gamma[6 + i] * m[2]
            + b[0] * m[o]
            + b[1] * m[o + 1]
            + b[2] * m[o + 2]
    }

    /// `AᵀVA, BᵀVA, BᵀVB, Aᵀv, Bᵀv` into `q`.
    #[inline]
    pub fn propagate(&self, lin: &StageLin, v: &S9, vx: &[f64; 9], q: &mut StageQ) {
        let g = &self.gamma;
        // M = V A by columns.
        let mut m = [[0.0; 9]; 9];
        m[0] = v[0];
        m[1] = v[1];
        for r in 0..9 {
            m[2][r] = lin.x_th * v[0][r] + lin.y_th * v[1][r] + v[2][r];
        }
        for wh in 0..2 {
            let a = &self.aw[wh];
            let o = 3 + 3 * wh;
            for c in 0..3 {
                let z = 3 * wh + c;
                let (cx, cy, cg) = (lin.x_z[z], lin.y_z[z], g[z]);
                let (a0, a1, a2) = (a[0][c], a[1][c], a[2][c]);
                let col = &mut m[3 + z];
                for r in 0..9 {
                    col[r] = cx * v[0][r]
                        + cy * v[1][r]
                        + cg * v[2][r]
                        + a0 * v[o][r]
                        + a1 * v[o + 1][r]
                        + a2 * v[o + 2][r];
                }
            }
        }
        for c in 0..9 {
            self.at_mul(lin, &m[c], &mut q.qxx[c]);
        }
        // V B by columns, then BᵀVB; BᵀVA row by row.
        let mut vb = [[0.0; 9]; 2];
        for i in 0..2 {
            let b = &self.bw[i];
            let o = 3 + 3 * i;
            let (cx, cy, cg) = (lin.x_z[6 + i], lin.y_z[6 + i], g[6 + i]);
            for r in 0..9 {
                vb[i][r] = cx * v[0][r]
                    + cy * v[1][r]
                    + cg * v[2][r]
                    + b[0] * v[o][r]
                    + b[1] * v[o + 1][r]
                    + b[2] * v[o + 2][r];
            }
            for c in 0..9 {
                q.qux[i][c] = self.bt_dot(lin, i, &m[c]);
            }
        }
        let q00 = self.bt_dot(lin, 0, &vb[0]);
        let q01 = self.bt_dot(lin, 0, &vb[1]);
        let q11 = self.bt_dot(lin, 1, &vb[1]);
        q.quu = [[q00, q01], [q01, q11]];
        self.at_mul(lin, vx, &mut q.qx);
        q.qu = [self.bt_dot(lin, 0, vx), self.bt_dot(lin, 1, vx)];
    }
}

/// The dynamics curvature `H = λ_x ∂²x⁺ + λ_y ∂²y⁺` of one stage over its variables
/// `(θ, w, u)` (0..7 are states 2..9, 7..9 the inputs), into `h` (symmetric, full).
///
/// Per node `H_j = p_j b̃b̃ᵀ + q_j (ãb̃ᵀ + b̃ãᵀ) = w b̃ᵀ + b̃ wᵀ` with `w = p_j b̃/2 + q_j ã`,
/// so `H = X + Xᵀ`, `X = Σ_j w_j b̃_jᵀ`: one rank-one update per node. It depends on the
/// trajectory and the costate only, so the solver computes it once per linearisation and
/// adds it in every backward pass of that iterate ([`add_curvature_from`]).
#[inline]
pub fn curvature(disc: &Discretization, vals: &[NodeVal], lx: f64, ly: f64, h: &mut S9) {
    // X by columns over the 9 variables (θ, w, u).
    let mut x = [[0.0; 9]; 9];
    for (node, val) in disc.nodes.iter().zip(vals) {
        let p = -node.rho * val.v * (lx * val.c + ly * val.s);
        let qq = node.rho * (ly * val.c - lx * val.s);
        let mut bt = [0.0; 9];
        let mut w = [0.0; 9];
        bt[0] = 1.0;
        w[0] = 0.5 * p;
        for i in 0..8 {
            bt[1 + i] = node.beta[i];
            w[1 + i] = 0.5 * p * node.beta[i] + qq * node.alpha[i];
        }
        for c in 0..9 {
            let bc = bt[c];
            for r in 0..9 {
                x[c][r] += w[r] * bc;
            }
        }
    }
    for c in 0..9 {
        for r in 0..9 {
            h[c][r] = x[c][r] + x[r][c];
        }
    }
}

/// Adds a stage's [`curvature`] `h` to its model.
#[inline]
pub fn add_curvature_from(h: &S9, q: &mut StageQ) {
    for c in 0..7 {
        for r in 0..7 {
            q.qxx[2 + c][2 + r] += h[c][r];
        }
        for i in 0..2 {
            q.qux[i][2 + c] += h[c][7 + i];
        }
    }
    for i in 0..2 {
        for j in 0..2 {
            q.quu[i][j] += h[7 + j][7 + i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discrete::Mat99;
    use atoc_control::{DdrModel, DdrState};
    use nalgebra::{SMatrix, SVector};
    use rand::{Rng, SeedableRng};

    /// The structured products equal the dense ones `AᵀVA, BᵀVA, BᵀVB, Aᵀv, Bᵀv`, and the
    /// curvature lands where `pose_curvature` puts it.
    #[test]
    fn structured_stage_matches_dense_products() {
        let model = DdrModel::thesis();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for &ts in &[0.04, 0.1] {
            let disc = Discretization::new(&model, ts);
            let pat = Pattern::new(&disc);
            let mut vals = vec![NodeVal::default(); disc.n_nodes()];
            for _ in 0..30 {
                let x = DdrState::from_fn(|_, _| rng.random_range(-3.0..3.0));
                let u = [rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0)];
                disc.step_cached(&x, &u, &mut vals);
                let lin = disc.linearize(&vals);
                let (a, b) = disc.dense_jacobians(&lin);
                let m = Mat99::from_fn(|_, _| rng.random_range(-5.0..5.0));
                let vd = m * m.transpose();
                let vxd = SVector::<f64, 9>::from_fn(|_, _| rng.random_range(-5.0..5.0));
                let mut v: S9 = [[0.0; 9]; 9];
                for c in 0..9 {
                    for r in 0..9 {
                        v[c][r] = vd[(r, c)];
                    }
                }
                let mut q = StageQ::default();
                pat.propagate(&lin, &v, &vxd.into(), &mut q);
                let qxx = a.transpose() * vd * a;
                let qux: SMatrix<f64, 2, 9> = b.transpose() * vd * a;
                let quu = b.transpose() * vd * b;
                let scale = 1.0 + qxx.amax();
                for c in 0..9 {
                    for r in 0..9 {
                        assert!((q.qxx[c][r] - qxx[(r, c)]).abs() <= 1e-12 * scale);
                    }
                    for i in 0..2 {
                        assert!((q.qux[i][c] - qux[(i, c)]).abs() <= 1e-12 * scale);
                    }
                }
                for i in 0..2 {
                    for j in 0..2 {
                        assert!((q.quu[i][j] - quu[(i, j)]).abs() <= 1e-12 * scale);
                    }
                }
                let qx = a.transpose() * vxd;
                let qu = b.transpose() * vxd;
                for r in 0..9 {
                    assert!((q.qx[r] - qx[r]).abs() <= 1e-12 * (1.0 + qx.amax()));
                }
                assert!(
                    (q.qu[0] - qu[0]).abs() + (q.qu[1] - qu[1]).abs() <= 1e-12 * (1.0 + qu.amax())
                );

                let (lx, ly) = (rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0));
                let before = (q.qxx, q.qux, q.quu);
                let mut h: S9 = [[0.0; 9]; 9];
                curvature(&disc, &vals, lx, ly, &mut h);
                add_curvature_from(&h, &mut q);
                let hc = disc.pose_curvature(&vals, lx, ly);
                let hs = 1.0 + hc.amax();
                for c in 0..7 {
                    for r in 0..7 {
                        let d = q.qxx[2 + c][2 + r] - before.0[2 + c][2 + r];
                        assert!((d - hc[(r, c)]).abs() <= 1e-11 * hs);
                    }
                    for i in 0..2 {
                        let d = q.qux[i][2 + c] - before.1[i][2 + c];
                        assert!((d - hc[(7 + i, c)]).abs() <= 1e-11 * hs);
                    }
                }
                for i in 0..2 {
                    for j in 0..2 {
                        let d = q.quu[i][j] - before.2[i][j];
                        assert!((d - hc[(7 + i, 7 + j)]).abs() <= 1e-11 * hs);
                    }
                }
            }
        }
    }
}
