//! Solve `(K + σ² I) α = y` over all `n` training points without forming `K`: preconditioned
//! conjugate gradients (Saad, Alg. 9.1) with the Nyström preconditioner of [`crate::dtc`],
//! started from the SoR solution `α₀ = P⁻¹ y`.
//!
//! The matrix–vector product evaluates the kernel on the fly, once per pair `i < j`
//! (symmetry), row by row in blocks; rows are dealt round-robin to `threads` scoped threads,
//! each with its own accumulator, summed in a fixed order (deterministic for a fixed thread
//! count).

use faer::Mat;

use crate::dtc::Nystrom;
use crate::points::soa_point;
use crate::simd::{self, BLOCK, Isa};

/// `v ↦ (σ_f² E + σ² I) v` for SoA points `z`.
pub(crate) struct KernelOperator<'a> {
    pub z: &'a [f64],
    /// `−½‖z_j‖²`.
    pub c: &'a [f64],
    pub n: usize,
    pub d: usize,
    pub sf2: f64,
    pub noise2: f64,
    pub threads: usize,
    pub isa: Isa,
}

/// Rows per round-robin chunk.
const ROW_CHUNK: usize = 16;

impl KernelOperator<'_> {
    /// Off-diagonal contributions of rows `chunk ≡ t (mod threads)` into `acc`.
    fn partial(&self, t: usize, v: &[f64], acc: &mut [f64]) {
        let (n, d) = (self.n, self.d);
        let mut q = vec![0.0; d];
        let mut buf = [0.0; BLOCK];
        let nchunks = n.div_ceil(ROW_CHUNK);
        for c in (t..nchunks).step_by(self.threads) {
            for i in c * ROW_CHUNK..((c + 1) * ROW_CHUNK).min(n) {
                soa_point(self.z, n, d, i, &mut q);
                let si = self.c[i];
                let vi = v[i];
                let mut s = 0.0;
                let mut start = i + 1;
                while start < n {
                    let len = BLOCK.min(n - start);
                    let row = &mut buf[..len];
                    simd::kernel_row_norm(self.isa, &q, si, self.z, self.c, n, start, row);
                    s += simd::dot(self.isa, row, &v[start..start + len]);
                    simd::axpy(self.isa, vi, row, &mut acc[start..start + len]);
                    start += len;
                }
                acc[i] += s;
            }
        }
    }

    /// `out = (σ_f² E + σ² I) v`; `scratch` holds one length-`n` buffer per extra thread.
    pub fn apply(&self, v: &[f64], out: &mut [f64], scratch: &mut [Vec<f64>]) {
        out.fill(0.0);
        if self.threads <= 1 {
            self.partial(0, v, out);
        } else {
            std::thread::scope(|s| {
                for (t, buf) in scratch.iter_mut().enumerate().take(self.threads - 1) {
                    buf.fill(0.0);
                    s.spawn(move || self.partial(t + 1, v, buf));
                }
                self.partial(0, v, out);
            });
            for buf in scratch.iter().take(self.threads - 1) {
                for (o, b) in out.iter_mut().zip(buf) {
                    *o += b;
                }
            }
        }
        let diag = self.sf2 + self.noise2;
        for (o, vi) in out.iter_mut().zip(v) {
            *o = self.sf2 * *o + diag * vi;
        }
    }
}

/// Outcome of [`solve`].
pub(crate) struct PcgResult {
    pub x: Vec<f64>,
    pub iterations: usize,
    /// True relative residual `‖y − A x‖ / ‖y‖` at exit.
    pub rel_residual: f64,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// PCG on `op x = y` until the recursive residual drops below `rel_tol·‖y‖` or `max_iter`.
pub(crate) fn solve(
    op: &KernelOperator<'_>,
    pre: &Nystrom,
    y: &[f64],
    rel_tol: f64,
    max_iter: usize,
) -> PcgResult {
    let n = y.len();
    let mut scratch: Vec<Vec<f64>> = (1..op.threads.max(1)).map(|_| vec![0.0; n]).collect();
    let mut tmp = Mat::zeros(pre.m(), 1);
    let ynorm = dot(y, y).sqrt();
    if ynorm == 0.0 {
        return PcgResult {
            x: vec![0.0; n],
            iterations: 0,
            rel_residual: 0.0,
        };
    }
    // Vectors that meet faer are faer-owned (alignment-independent results).
    let ym = Mat::from_fn(n, 1, |i, _| y[i]);
    let mut xm = Mat::zeros(n, 1);
    pre.precondition(&ym, &mut xm, &mut tmp);
    let mut x = xm.col_as_slice(0).to_vec();
    let mut ap = vec![0.0; n];
    op.apply(&x, &mut ap, &mut scratch);
    let mut r = Mat::from_fn(n, 1, |i, _| y[i] - ap[i]);
    let mut z = Mat::zeros(n, 1);
    pre.precondition(&r, &mut z, &mut tmp);
    let mut p = z.col_as_slice(0).to_vec();
    let mut rz = dot(r.col_as_slice(0), z.col_as_slice(0));
    let mut iterations = 0;
    while iterations < max_iter
        && dot(r.col_as_slice(0), r.col_as_slice(0)).sqrt() > rel_tol * ynorm
    {
        iterations += 1;
        op.apply(&p, &mut ap, &mut scratch);
        let pap = dot(&p, &ap);
        if pap.is_nan() || pap <= 0.0 {
            break;
        }
        let a = rz / pap;
        let rs = r.col_as_slice_mut(0);
        for i in 0..n {
            x[i] += a * p[i];
            rs[i] -= a * ap[i];
        }
        pre.precondition(&r, &mut z, &mut tmp);
        let rz_new = dot(r.col_as_slice(0), z.col_as_slice(0));
        let beta = rz_new / rz;
        rz = rz_new;
        for (pi, zi) in p.iter_mut().zip(z.col_as_slice(0)) {
            *pi = zi + beta * *pi;
        }
    }
    op.apply(&x, &mut ap, &mut scratch);
    let res: f64 = y
        .iter()
        .zip(&ap)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    PcgResult {
        x,
        iterations,
        rel_residual: res / ynorm,
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::dtc::kernel_square;
    use crate::points::soa_scaled_all;
    use faer::Par;
    use rand::{Rng, SeedableRng};

    #[test]
    fn operator_matches_dense_and_pcg_solves() {
        let (n, d) = (700, 3);
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let x: Vec<f64> = (0..n * d).map(|_| r.random_range(-2.0..2.0)).collect();
        let y: Vec<f64> = (0..n).map(|i| x[i * d].sin() + x[i * d + 1]).collect();
        let z = soa_scaled_all(&x, d, &[1.0, 0.5, 2.0]);
        let c = simd::half_sq_norms(&z, n, d);
        let (sf2, noise2) = (1.2, 0.01);
        let isa = Isa::detect();
        let kd = kernel_square(&z, n, d, sf2, isa);
        let v: Vec<f64> = (0..n).map(|i| (i as f64 * 0.1).cos()).collect();
        let dense: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| kd[(i, j)] * v[j]).sum::<f64>() + noise2 * v[i])
            .collect();
        for threads in [1, 2, 3] {
            let op = KernelOperator {
                z: &z,
                c: &c,
                n,
                d,
                sf2,
                noise2,
                threads,
                isa,
            };
            let mut out = vec![0.0; n];
            let mut scratch = vec![vec![0.0; n]; threads - 1];
            op.apply(&v, &mut out, &mut scratch);
            for i in 0..n {
                assert!((out[i] - dense[i]).abs() < 1e-11 * (1.0 + dense[i].abs()));
            }
        }
        let zi = crate::inducing::select(
            &z,
            n,
            d,
            60,
            crate::InducingSelection::RandomSubset,
            &mut crate::rng::rng(2, 3),
            isa,
        );
        let ny = Nystrom::new(&z, n, &zi, 60, d, sf2, noise2, Par::Seq, isa).unwrap();
        let op = KernelOperator {
            z: &z,
            c: &c,
            n,
            d,
            sf2,
            noise2,
            threads: 2,
            isa,
        };
        let res = solve(&op, &ny, &y, 1e-10, 500);
        assert!(res.rel_residual < 1e-9, "residual {}", res.rel_residual);
        assert!(res.iterations > 0);
        let mut kk = kd.clone();
        for i in 0..n {
            kk[(i, i)] += noise2;
        }
        let exact = faer::linalg::solvers::Solve::solve(
            &kk.as_ref().llt(faer::Side::Lower).unwrap(),
            &faer::Mat::from_fn(n, 1, |i, _| y[i]),
        );
        let scale = (0..n).map(|i| exact[(i, 0)].abs()).fold(0.0, f64::max);
        for i in 0..n {
            assert!((res.x[i] - exact[(i, 0)]).abs() < 1e-5 * scale);
        }
    }
}
