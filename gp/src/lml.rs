//! Exact log marginal likelihood and its analytic gradient (Rasmussen & Williams eq. 5.8–5.9):
//!
//! `log p(y|X,θ) = −½ yᵀα − Σ_i ln L_ii − (n/2) ln 2π`, with `K = σ_f² E + σ_n² I = L Lᵀ`,
//! `α = K⁻¹ y`, `E_ij = exp(−½ Σ_k (x_ik − x_jk)²/l_k²)`;
//!
//! `∂ log p/∂θ_j = ½ tr((ααᵀ − K⁻¹) ∂K/∂θ_j)`, with, for `W = ααᵀ − K⁻¹`,
//! - `∂K_ij/∂ln l_k = σ_f² E_ij (x_ik − x_jk)²/l_k²`,
//! - `∂K_ij/∂ln σ_f = 2 σ_f² E_ij`,
//! - `∂K_ii/∂ln ν = 2 ν²` where `σ_n² = σ_floor² + ν²` (the noise floor, see
//!   [`crate::kernel`]).
//!
//! One evaluation costs a Cholesky (n³/3) for the value and an inverse from it (2n³/3) for
//! the gradient; the gradient is only computed for accepted line-search points. Jitter is
//! added to the diagonal (and so to the likelihood) only if the factorization fails.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::triangular_solve;
use faer::{Mat, Par};

use crate::error::GpError;
use crate::points::{soa_point, soa_scaled};
use crate::simd::{self, Isa};

const LN_2PI: f64 = 1.837_877_066_409_345_5;
/// First jitter tried, relative to the diagonal `σ_f² + σ_n²`.
const JITTER_START: f64 = 1e-10;
/// Largest jitter tried, relative to the diagonal.
const JITTER_MAX: f64 = 1e-4;

/// Workspace for repeated likelihood evaluations on one fixed data set.
pub(crate) struct ExactLml {
    n: usize,
    d: usize,
    /// Standardized inputs, SoA.
    x: Vec<f64>,
    y: Vec<f64>,
    /// Inputs divided by the current length scales, SoA.
    z: Vec<f64>,
    e: Mat<f64>,
    l: Mat<f64>,
    kinv: Mat<f64>,
    /// `n × 1`, faer-owned so faer's kernels see the same alignment on every thread.
    alpha: Mat<f64>,
    q: Vec<f64>,
    we: Vec<f64>,
    mem: MemBuffer,
    par: Par,
    isa: Isa,
    floor2: f64,
    sf2: f64,
    nu2: f64,
    jitter: f64,
    valid: bool,
}

impl ExactLml {
    /// Rows `idx` of the row-major `x` (`d` columns) and the matching `y`.
    pub fn new(x: &[f64], d: usize, idx: &[usize], y: &[f64], floor2: f64, par: Par) -> Self {
        let n = idx.len();
        let ones = vec![1.0; d];
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(n, par, Default::default()),
            llt::inverse::inverse_scratch::<f64>(n, par),
        ]);
        Self {
            n,
            d,
            x: soa_scaled(x, d, idx, &ones),
            y: idx.iter().map(|&i| y[i]).collect(),
            z: vec![0.0; n * d],
            e: Mat::zeros(n, n),
            l: Mat::zeros(n, n),
            kinv: Mat::zeros(n, n),
            alpha: Mat::zeros(n, 1),
            q: vec![0.0; d],
            we: vec![0.0; n],
            mem: MemBuffer::new(req),
            par,
            isa: Isa::detect(),
            floor2,
            sf2: 0.0,
            nu2: 0.0,
            jitter: 0.0,
            valid: false,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Jitter used by the last successful [`Self::value`].
    pub fn jitter(&self) -> f64 {
        self.jitter
    }

    /// The Cholesky factor (lower triangle) of the last successful [`Self::value`].
    #[cfg(test)]
    pub fn cholesky(&self) -> faer::MatRef<'_, f64> {
        self.l.as_ref()
    }

    /// `α = K⁻¹ y` of the last successful [`Self::value`].
    #[cfg(test)]
    pub fn alpha(&self) -> &[f64] {
        self.alpha.col_as_slice(0)
    }

    /// Log marginal likelihood at `θ = [ln l…, ln σ_f, ln ν]`.
    pub fn value(&mut self, theta: &[f64]) -> Result<f64, GpError> {
        self.valid = false;
        let (n, d) = (self.n, self.d);
        if theta.len() != d + 2 || theta.iter().any(|t| !t.is_finite()) {
            return Err(GpError::InvalidHyperparams(format!("theta {theta:?}")));
        }
        self.sf2 = (2.0 * theta[d]).exp();
        self.nu2 = (2.0 * theta[d + 1]).exp();
        let noise2 = self.floor2 + self.nu2;
        if !(self.sf2.is_finite() && self.sf2 > 0.0 && noise2.is_finite() && noise2 > 0.0) {
            return Err(GpError::InvalidHyperparams(format!("theta {theta:?}")));
        }
        for k in 0..d {
            let s = (-theta[k]).exp();
            if !s.is_finite() {
                return Err(GpError::InvalidHyperparams(format!("theta {theta:?}")));
            }
            for (zi, xi) in self.z[k * n..(k + 1) * n]
                .iter_mut()
                .zip(&self.x[k * n..(k + 1) * n])
            {
                *zi = xi * s;
            }
        }
        for j in 0..n {
            soa_point(&self.z, n, d, j, &mut self.q);
            let col = &mut self.e.col_as_slice_mut(j)[j..];
            simd::kernel_row(self.isa, &self.q, &self.z, n, j, col);
        }
        let diag = self.sf2 + noise2;
        let mut jitter = 0.0;
        loop {
            if self.factor(noise2 + jitter) {
                break;
            }
            jitter = if jitter == 0.0 {
                JITTER_START * diag
            } else {
                10.0 * jitter
            };
            if jitter > JITTER_MAX * diag {
                return Err(GpError::NotPositiveDefinite {
                    n,
                    jitter: jitter / 10.0,
                });
            }
        }
        self.jitter = jitter;
        self.alpha.col_as_slice_mut(0).copy_from_slice(&self.y);
        triangular_solve::solve_lower_triangular_in_place(
            self.l.as_ref(),
            self.alpha.as_mut(),
            self.par,
        );
        triangular_solve::solve_upper_triangular_in_place(
            self.l.as_ref().transpose(),
            self.alpha.as_mut(),
            self.par,
        );
        let fit = simd::dot(self.isa, &self.y, self.alpha.col_as_slice(0));
        let logdet_half: f64 = (0..n).map(|i| self.l[(i, i)].ln()).sum();
        let v = -0.5 * fit - logdet_half - 0.5 * n as f64 * LN_2PI;
        if !v.is_finite() {
            return Err(GpError::NotPositiveDefinite { n, jitter });
        }
        self.valid = true;
        Ok(v)
    }

    /// Fills `L` with `σ_f² E + diag·I` and factors it in place; false if not positive definite.
    fn factor(&mut self, diag_add: f64) -> bool {
        let n = self.n;
        let sf2 = self.sf2;
        for j in 0..n {
            let src = &self.e.col_as_slice(j)[j..];
            let dst = &mut self.l.col_as_slice_mut(j)[j..];
            for (o, e) in dst.iter_mut().zip(src) {
                *o = sf2 * e;
            }
            dst[0] += diag_add;
        }
        let stack = MemStack::new(&mut self.mem);
        let ok = llt::factor::cholesky_in_place(
            self.l.as_mut(),
            Default::default(),
            self.par,
            stack,
            Default::default(),
        )
        .is_ok();
        if ok {
            for j in 1..n {
                self.l.col_as_slice_mut(j)[..j].fill(0.0);
            }
        }
        ok
    }

    /// Gradient of the log marginal likelihood with respect to `θ` at the point of the last
    /// successful [`Self::value`] (panics in debug builds if there was none).
    pub fn gradient(&mut self, grad: &mut [f64]) {
        debug_assert!(self.valid, "gradient without a successful value()");
        let (n, d) = (self.n, self.d);
        {
            let stack = MemStack::new(&mut self.mem);
            llt::inverse::inverse(self.kinv.as_mut(), self.l.as_ref(), self.par, stack);
        }
        // W_ij E_ij for i > j, column by column, reusing the column buffer.
        let mut s_off = 0.0;
        let mut s_diag = 0.0;
        grad[..d].fill(0.0);
        let we = &mut self.we;
        let alpha = self.alpha.col_as_slice(0);
        for j in 0..n {
            let aj = alpha[j];
            let kinv_col = &self.kinv.col_as_slice(j)[j..];
            let e_col = &self.e.col_as_slice(j)[j..];
            s_diag += aj * aj - kinv_col[0];
            let m = n - j - 1;
            if m == 0 {
                continue;
            }
            let w = &mut we[..m];
            for (((wi, ai), ki), ei) in w
                .iter_mut()
                .zip(&alpha[j + 1..])
                .zip(&kinv_col[1..])
                .zip(&e_col[1..])
            {
                *wi = (ai * aj - ki) * ei;
            }
            s_off += w.iter().sum::<f64>();
            for (k, tk) in grad[..d].iter_mut().enumerate() {
                let zk = &self.z[k * n + j + 1..(k + 1) * n];
                let c = self.z[k * n + j];
                let mut acc = 0.0;
                for (wi, zi) in w.iter().zip(zk) {
                    let dz = zi - c;
                    acc += wi * dz * dz;
                }
                *tk += acc;
            }
        }
        for g in &mut grad[..d] {
            *g *= self.sf2;
        }
        grad[d] = self.sf2 * (2.0 * s_off + s_diag);
        grad[d + 1] = self.nu2 * s_diag;
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::kernel::{Hyperparams, LogParams};
    use rand::{Rng, SeedableRng};

    fn data(n: usize, d: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let x: Vec<f64> = (0..n * d).map(|_| r.random_range(-2.0..2.0)).collect();
        let y: Vec<f64> = (0..n)
            .map(|i| (x[i * d]).sin() + 0.3 * r.random_range(-1.0..1.0))
            .collect();
        (x, y)
    }

    #[test]
    fn factor_reproduces_kernel_matrix() {
        let (n, d) = (60, 3);
        let (x, y) = data(n, d, 1);
        let h = Hyperparams {
            length_scales: vec![0.7, 1.3, 2.0],
            signal_std: 1.4,
            noise_std: 0.2,
        };
        let floor2 = 0.01;
        let lp = LogParams {
            noise_floor2: floor2,
        };
        let idx: Vec<usize> = (0..n).collect();
        let mut w = ExactLml::new(&x, d, &idx, &y, floor2, Par::Seq);
        w.value(&lp.to_theta(&h)).unwrap();
        assert_eq!(w.jitter(), 0.0);
        let l = w.cholesky();
        let h2 = lp.to_hyper(&lp.to_theta(&h));
        for i in 0..n {
            for j in 0..n {
                let llt: f64 = (0..n).map(|k| l[(i, k)] * l[(j, k)]).sum();
                let mut k = h2.covariance(&x[i * d..(i + 1) * d], &x[j * d..(j + 1) * d]);
                if i == j {
                    k += h2.noise_std * h2.noise_std;
                }
                assert!((llt - k).abs() < 1e-12 * 2.0, "({i},{j}) {llt} vs {k}");
                if j > i {
                    assert_eq!(l[(i, j)], 0.0);
                }
            }
        }
        // α solves K α = y.
        let a = w.alpha();
        for i in 0..n {
            let mut s = h2.noise_std * h2.noise_std * a[i];
            for j in 0..n {
                s += h2.covariance(&x[i * d..(i + 1) * d], &x[j * d..(j + 1) * d]) * a[j];
            }
            assert!((s - y[i]).abs() < 1e-9, "{s} vs {}", y[i]);
        }
    }

    #[test]
    fn gradient_with_noise_floor_matches_finite_differences() {
        let (n, d) = (40, 2);
        let (x, y) = data(n, d, 2);
        let idx: Vec<usize> = (0..n).collect();
        let floor2 = 0.05f64.powi(2);
        let mut w = ExactLml::new(&x, d, &idx, &y, floor2, Par::Seq);
        let theta = [0.3f64.ln(), 1.7f64.ln(), 0.9f64.ln(), 0.15f64.ln()];
        w.value(&theta).unwrap();
        let mut g = vec![0.0; d + 2];
        w.gradient(&mut g);
        for k in 0..d + 2 {
            let h = 1e-5;
            let mut tp = theta;
            tp[k] += h;
            let mut tm = theta;
            tm[k] -= h;
            let fd = (w.value(&tp).unwrap() - w.value(&tm).unwrap()) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 1e-6 * (1.0 + fd.abs()),
                "θ{k}: fd {fd} vs {}",
                g[k]
            );
        }
    }

    #[test]
    fn duplicate_points_without_noise_need_jitter() {
        // Identical rows make K singular when the noise is negligible: the jitter path.
        let d = 1;
        let x = vec![0.5; 10];
        let y = vec![1.0; 10];
        let idx: Vec<usize> = (0..10).collect();
        let mut w = ExactLml::new(&x, d, &idx, &y, 0.0, Par::Seq);
        let theta = [0.0, 0.0, (1e-9f64).ln()];
        let v = w.value(&theta).unwrap();
        assert!(v.is_finite());
        assert!(w.jitter() > 0.0);
    }
}
