//! Inducing-point (Nyström) algebra, shared by the sparse DTC model and the preconditioner
//! of the iterative full solve (Quiñonero-Candela & Rasmussen 2005; R&W §8.3).
//!
//! With `m` inducing points `Z`, `K_mm = L_m L_mᵀ` (plus jitter), `V = L_m⁻¹ K_mn` and
//! `A = σ² I + V Vᵀ = L_A L_Aᵀ`:
//! - DTC/SoR predictive mean: `μ(x) = k_m(x)ᵀ w`, `w = L_m⁻ᵀ L_A⁻ᵀ L_A⁻¹ V y`
//!   (equal to `k_mᵀ (σ² K_mm + K_mn K_nm)⁻¹ K_mn y`);
//! - DTC predictive variance: `σ_f² − ‖L_m⁻¹ k_m‖² + σ² ‖L_A⁻¹ L_m⁻¹ k_m‖²`;
//! - Nyström preconditioner for `K + σ² I`: `P = σ² I + VᵀV` with, by Woodbury,
//!   `P⁻¹ r = σ⁻² (r − Vᵀ A⁻¹ V r)`.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::BlockStructure;
use faer::linalg::triangular_solve as tri;
use faer::{Accum, Mat, Par};

use crate::error::GpError;
use crate::points::soa_point;
use crate::simd::{self, Isa};

/// Jitter on `K_mm`, relative to `σ_f²`: first try and limit.
const KMM_JITTER_START: f64 = 1e-8;
const KMM_JITTER_MAX: f64 = 1e-2;

/// Lower Cholesky factor of `a` (lower triangle read), adding `jitter·I` with growing jitter
/// on failure. Returns the factor (strict upper zeroed) and the jitter used.
pub(crate) fn cholesky_jitter(
    a: &Mat<f64>,
    jitter_start: f64,
    jitter_max: f64,
    par: Par,
) -> Result<(Mat<f64>, f64), GpError> {
    let n = a.nrows();
    let mut mem = MemBuffer::new(llt::factor::cholesky_in_place_scratch::<f64>(
        n,
        par,
        Default::default(),
    ));
    let mut jitter = 0.0;
    loop {
        let mut l = a.clone();
        for i in 0..n {
            l[(i, i)] += jitter;
        }
        let ok = llt::factor::cholesky_in_place(
            l.as_mut(),
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .is_ok();
        if ok {
            for j in 1..n {
                l.col_as_slice_mut(j)[..j].fill(0.0);
            }
            return Ok((l, jitter));
        }
        jitter = if jitter == 0.0 {
            jitter_start
        } else {
            jitter * 10.0
        };
        if jitter > jitter_max {
            return Err(GpError::NotPositiveDefinite {
                n,
                jitter: jitter / 10.0,
            });
        }
    }
}

/// `σ_f² E(Z, Z)` (full square) for SoA points `z` (`m` of them, dimension `d`).
pub(crate) fn kernel_square(z: &[f64], m: usize, d: usize, sf2: f64, isa: Isa) -> Mat<f64> {
    let mut k = Mat::zeros(m, m);
    let mut q = vec![0.0; d];
    for j in 0..m {
        soa_point(z, m, d, j, &mut q);
        let col = k.col_as_slice_mut(j);
        simd::kernel_row(isa, &q, z, m, 0, col);
        col.iter_mut().for_each(|v| *v *= sf2);
    }
    k
}

/// Factors of the Nyström approximation for one set of inducing points.
pub(crate) struct Nystrom {
    /// `Vᵀ = K_nm L_m⁻ᵀ`, `n × m`.
    vt: Mat<f64>,
    /// Cholesky factor of `K_mm + jitter·I`.
    pub l_m: Mat<f64>,
    /// Cholesky factor of `A = σ² I + V Vᵀ`.
    pub l_a: Mat<f64>,
    noise2: f64,
    /// Jitter added to `K_mm`.
    pub jitter: f64,
    par: Par,
}

impl Nystrom {
    /// `z_train`: `n` SoA training points, `z_ind`: `m` SoA inducing points, both divided by
    /// the length scales.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        z_train: &[f64],
        n: usize,
        z_ind: &[f64],
        m: usize,
        d: usize,
        sf2: f64,
        noise2: f64,
        par: Par,
        isa: Isa,
    ) -> Result<Self, GpError> {
        let kmm = kernel_square(z_ind, m, d, sf2, isa);
        let (l_m, jitter) =
            cholesky_jitter(&kmm, KMM_JITTER_START * sf2, KMM_JITTER_MAX * sf2, par)?;
        drop(kmm);
        let mut vt = Mat::<f64>::zeros(n, m);
        let mut q = vec![0.0; d];
        let c_train = simd::half_sq_norms(z_train, n, d);
        for i in 0..m {
            soa_point(z_ind, m, d, i, &mut q);
            let s = -0.5 * q.iter().map(|v| v * v).sum::<f64>();
            let col = vt.col_as_slice_mut(i);
            simd::kernel_row_norm(isa, &q, s, z_train, &c_train, n, 0, col);
            col.iter_mut().for_each(|v| *v *= sf2);
        }
        // V = L_m⁻¹ K_mn, computed in place on Vᵀ's transpose view.
        tri::solve_lower_triangular_in_place(l_m.as_ref(), vt.as_mut().transpose_mut(), par);
        // Only the lower triangle of A is needed (and read by the Cholesky): half the flops.
        let mut a = Mat::<f64>::zeros(m, m);
        faer::linalg::matmul::triangular::matmul(
            a.as_mut(),
            BlockStructure::TriangularLower,
            Accum::Replace,
            vt.as_ref().transpose(),
            BlockStructure::Rectangular,
            vt.as_ref(),
            BlockStructure::Rectangular,
            1.0,
            par,
        );
        for i in 0..m {
            a[(i, i)] += noise2;
        }
        // A ⪰ σ² I: no jitter needed unless rounding breaks it.
        let (l_a, _) = cholesky_jitter(&a, 1e-12 * noise2, 1e-6 * noise2.max(1e-300), par)?;
        Ok(Self {
            vt,
            l_m,
            l_a,
            noise2,
            jitter,
            par,
        })
    }

    /// Number of inducing points.
    pub fn m(&self) -> usize {
        self.l_m.nrows()
    }

    /// DTC weights `w` with `μ(x) = Σ_i w_i k(x, z_i)` (`k` including `σ_f²`).
    pub fn dtc_weights(&self, y: &[f64]) -> Vec<f64> {
        let m = self.m();
        let ym = Mat::from_fn(y.len(), 1, |i, _| y[i]);
        let mut w = Mat::<f64>::zeros(m, 1);
        matmul(
            w.as_mut(),
            Accum::Replace,
            self.vt.as_ref().transpose(),
            ym.as_ref(),
            1.0,
            self.par,
        );
        tri::solve_lower_triangular_in_place(self.l_a.as_ref(), w.as_mut(), self.par);
        tri::solve_upper_triangular_in_place(self.l_a.as_ref().transpose(), w.as_mut(), self.par);
        tri::solve_upper_triangular_in_place(self.l_m.as_ref().transpose(), w.as_mut(), self.par);
        w.col_as_slice(0).to_vec()
    }

    /// `out = P⁻¹ r` with `P = σ² I + VᵀV`; all `… × 1`, `tmp` of `m` rows. Vectors are
    /// faer-owned so results do not depend on the alignment of caller memory.
    pub fn precondition(&self, r: &Mat<f64>, out: &mut Mat<f64>, tmp: &mut Mat<f64>) {
        matmul(
            tmp.as_mut(),
            Accum::Replace,
            self.vt.as_ref().transpose(),
            r.as_ref(),
            1.0,
            self.par,
        );
        tri::solve_lower_triangular_in_place(self.l_a.as_ref(), tmp.as_mut(), self.par);
        tri::solve_upper_triangular_in_place(self.l_a.as_ref().transpose(), tmp.as_mut(), self.par);
        out.col_as_slice_mut(0).copy_from_slice(r.col_as_slice(0));
        matmul(
            out.as_mut(),
            Accum::Add,
            self.vt.as_ref(),
            tmp.as_ref(),
            -1.0,
            self.par,
        );
        let s = 1.0 / self.noise2;
        out.col_as_slice_mut(0).iter_mut().for_each(|v| *v *= s);
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::points::soa_scaled_all;
    use rand::{Rng, SeedableRng};

    fn setup(n: usize, d: usize) -> (Vec<f64>, Vec<f64>) {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let x: Vec<f64> = (0..n * d).map(|_| r.random_range(-2.0..2.0)).collect();
        let y: Vec<f64> = (0..n)
            .map(|i| x[i * d].cos() + 0.1 * r.random_range(-1.0..1.0))
            .collect();
        (soa_scaled_all(&x, d, &vec![1.0 / 0.8; d]), y)
    }

    /// Dense `σ_f² E + σ² I`.
    fn dense(z: &[f64], n: usize, d: usize, sf2: f64, noise2: f64) -> Mat<f64> {
        let mut k = kernel_square(z, n, d, sf2, Isa::detect());
        for i in 0..n {
            k[(i, i)] += noise2;
        }
        k
    }

    #[test]
    fn preconditioner_inverts_nystrom_matrix() {
        let (n, d, m) = (80, 2, 15);
        let (z, _) = setup(n, d);
        let zi = crate::inducing::select(
            &z,
            n,
            d,
            m,
            crate::InducingSelection::RandomSubset,
            &mut crate::rng::rng(1, 1),
            Isa::detect(),
        );
        let (sf2, noise2) = (1.3, 0.04);
        let ny = Nystrom::new(&z, n, &zi, m, d, sf2, noise2, Par::Seq, Isa::detect()).unwrap();
        // P = σ²I + VᵀV, applied densely, then P⁻¹ by Woodbury must give back v.
        let v: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut pv = vec![0.0; n];
        for i in 0..n {
            let mut s = noise2 * v[i];
            for j in 0..n {
                let q: f64 = (0..m).map(|k| ny.vt[(i, k)] * ny.vt[(j, k)]).sum();
                s += q * v[j];
            }
            pv[i] = s;
        }
        let pvm = Mat::from_fn(n, 1, |i, _| pv[i]);
        let mut back = Mat::zeros(n, 1);
        let mut tmp = Mat::zeros(m, 1);
        ny.precondition(&pvm, &mut back, &mut tmp);
        for i in 0..n {
            assert!(
                (back[(i, 0)] - v[i]).abs() < 1e-9,
                "{i}: {} vs {}",
                back[(i, 0)],
                v[i]
            );
        }
        // VᵀV equals K_nm K_mm⁻¹ K_mn: check one entry against a direct solve.
        let kmm = kernel_square(&zi, m, d, sf2, Isa::detect());
        let kin = |i: usize, a: usize| {
            let r2: f64 = (0..d).map(|k| (z[k * n + i] - zi[k * m + a]).powi(2)).sum();
            sf2 * (-0.5 * r2).exp()
        };
        let b: Vec<f64> = (0..m).map(|a| kin(3, a)).collect();
        let sol = kmm.as_ref().llt(faer::Side::Lower).unwrap();
        let bm = faer::Mat::from_fn(m, 1, |a, _| b[a]);
        let x = faer::linalg::solvers::Solve::solve(&sol, &bm);
        let direct: f64 = (0..m).map(|a| kin(5, a) * x[(a, 0)]).sum();
        let via_v: f64 = (0..m).map(|k| ny.vt[(3, k)] * ny.vt[(5, k)]).sum();
        assert!(
            (direct - via_v).abs() < 1e-6 * (1.0 + direct.abs()),
            "{direct} vs {via_v}"
        );
    }

    #[test]
    fn dtc_with_all_points_is_the_exact_mean() {
        let (n, d) = (50, 2);
        let (z, y) = setup(n, d);
        let (sf2, noise2) = (0.9, 0.02);
        let ny = Nystrom::new(&z, n, &z, n, d, sf2, noise2, Par::Seq, Isa::detect()).unwrap();
        let w = ny.dtc_weights(&y);
        let k = dense(&z, n, d, sf2, noise2);
        let alpha = faer::linalg::solvers::Solve::solve(
            &k.as_ref().llt(faer::Side::Lower).unwrap(),
            &faer::Mat::from_fn(n, 1, |i, _| y[i]),
        );
        // Means at the training points: Σ_j w_j k(x_i, x_j) vs Σ_j α_j k(x_i, x_j).
        let kf = kernel_square(&z, n, d, sf2, Isa::detect());
        for i in 0..n {
            let a: f64 = (0..n).map(|j| kf[(i, j)] * w[j]).sum();
            let b: f64 = (0..n).map(|j| kf[(i, j)] * alpha[(j, 0)]).sum();
            // K_mm jitter (relative 1e-8 at most) perturbs the weights slightly.
            assert!((a - b).abs() < 1e-5, "{i}: {a} vs {b}");
        }
    }

    #[test]
    fn jitter_rescues_a_singular_matrix() {
        let mut a = Mat::<f64>::zeros(3, 3);
        for i in 0..3 {
            for j in 0..3 {
                a[(i, j)] = 1.0;
            }
        }
        let (l, jitter) = cholesky_jitter(&a, 1e-10, 1e-2, Par::Seq).unwrap();
        assert!(jitter > 0.0);
        for i in 0..3 {
            for j in 0..3 {
                let v: f64 = (0..3).map(|k| l[(i, k)] * l[(j, k)]).sum();
                let want = 1.0 + if i == j { jitter } else { 0.0 };
                assert!((v - want).abs() < 1e-12);
            }
        }
        let mut neg = Mat::<f64>::zeros(2, 2);
        neg[(0, 0)] = -1.0;
        neg[(1, 1)] = 1.0;
        assert!(matches!(
            cholesky_jitter(&neg, 1e-10, 1e-2, Par::Seq),
            Err(GpError::NotPositiveDefinite { .. })
        ));
    }
}
