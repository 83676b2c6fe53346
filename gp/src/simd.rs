//! Vectorizable hot loops: the squared-exponential kernel row, dot and axpy.
//!
//! Prediction evaluates `k_j = exp(-½‖q − z_j‖²)` against thousands of stored points `z_j`
//! (length-scaled inputs), so the exponential must vectorize. `std`'s `exp` is a libm call;
//! [`exp_nonpos`] is a branch-free Cody–Waite reduction `x = k·ln2 + r`, `|r| ≤ ln2/2`, a
//! polynomial for `eʳ` and `2ᵏ` built from
//! the exponent bits, so LLVM turns the loops below into packed AVX2/AVX-512 code.
//! The polynomial is a degree-10 near-minimax fit (error 2.2e-16 on the reduced range).
//!
//! The crate is built for the baseline x86-64 target, so the loops are compiled three times
//! (`avx512f`, `avx2+fma`, plain) and [`Isa::detect`] picks one at run time. Results of the
//! paths differ only by rounding (FMA vs separate multiply-add).
//!
//! Points are stored dimension-major ("structure of arrays"): coordinate `k` of all `n`
//! points is the contiguous slice `z[k·n .. (k+1)·n]`.

/// Instruction-set path for the hot loops, detected once and stored in workspaces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// Portable code (2-lane SSE2 on x86-64).
    Scalar,
    /// AVX2 + FMA (4 lanes).
    Avx2,
    /// AVX-512F (8 lanes).
    Avx512,
}

impl Isa {
    /// The widest path this CPU supports.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Isa::Avx2;
            }
        }
        Isa::Scalar
    }
}

/// Block length of the on-stack buffers: fits L1 together with the operands.
pub const BLOCK: usize = 256;

/// `c_j = −½‖z_j‖²` for `n` SoA points of dimension `d`.
pub fn half_sq_norms(z: &[f64], n: usize, d: usize) -> Vec<f64> {
    let mut c = vec![0.0; n];
    for k in 0..d {
        for (cj, zj) in c.iter_mut().zip(&z[k * n..(k + 1) * n]) {
            *cj -= 0.5 * zj * zj;
        }
    }
    c
}

const LOG2E: f64 = std::f64::consts::LOG2_E;
/// 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;
const LN2_HI: f64 = 6.931_471_803_691_238e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
/// Below this the result is < 2.5e-308: clamping keeps 2ᵏ a normal number.
const EXP_MIN_ARG: f64 = -708.0;

#[inline(always)]
fn fmadd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// `exp(x)` for `x ≤ 0` (relative error ~2e-16; arguments below −708 give ≈ 0).
/// Positive `x` up to ~700 also works; the kernel never produces them.
#[inline(always)]
pub fn exp_nonpos<const FMA: bool>(x: f64) -> f64 {
    let x = x.max(EXP_MIN_ARG);
    let t = fmadd::<FMA>(x, LOG2E, ROUND_MAGIC);
    let kf = t - ROUND_MAGIC;
    let r = fmadd::<FMA>(kf, -LN2_HI, x);
    let r = fmadd::<FMA>(kf, -LN2_LO, r);
    // Degree-10 near-minimax (Chebyshev) fit of eʳ on [−ln2/2, ln2/2] (mpmath chebyfit,
    // max error 2.2e-16): three FMAs fewer than the Taylor polynomial of equal accuracy.
    let mut p = 2.762_635_724_144_722_3e-7;
    p = fmadd::<FMA>(p, r, 2.764_018_079_620_985e-6);
    p = fmadd::<FMA>(p, r, 2.480_150_434_699_768_6e-5);
    p = fmadd::<FMA>(p, r, 1.984_117_027_044_006_7e-4);
    p = fmadd::<FMA>(p, r, 1.388_888_893_248_859_9e-3);
    p = fmadd::<FMA>(p, r, 8.333_333_385_667_782e-3);
    p = fmadd::<FMA>(p, r, 4.166_666_666_657_314e-2);
    p = fmadd::<FMA>(p, r, 1.666_666_666_655_440_6e-1);
    p = fmadd::<FMA>(p, r, 5.000_000_000_000_006e-1);
    p = fmadd::<FMA>(p, r, 1.000_000_000_000_006_7);
    p = fmadd::<FMA>(p, r, 1.0);
    // t's bits are ROUND_MAGIC's plus k; the shift keeps (k + 1023) as the exponent field.
    let scale = f64::from_bits(t.to_bits().wrapping_add(1023) << 52);
    p * scale
}

/// `out[j] = exp(-½‖q − z_{start+j}‖²)` for `j < out.len()`, points in SoA layout with
/// `n` points per coordinate slice.
#[inline(always)]
fn kernel_row_generic<const FMA: bool>(
    q: &[f64],
    z: &[f64],
    n: usize,
    start: usize,
    out: &mut [f64],
) {
    let len = out.len();
    out.fill(0.0);
    for (k, &qk) in q.iter().enumerate() {
        let col = &z[k * n + start..k * n + start + len];
        for (o, &c) in out.iter_mut().zip(col) {
            let t = qk - c;
            *o = fmadd::<FMA>(t, t, *o);
        }
    }
    for o in out.iter_mut() {
        *o = exp_nonpos::<FMA>(-0.5 * *o);
    }
}

/// `out[j] = ‖q − z_{start+j}‖²`.
#[inline(always)]
fn sq_dist_row_generic<const FMA: bool>(
    q: &[f64],
    z: &[f64],
    n: usize,
    start: usize,
    out: &mut [f64],
) {
    let len = out.len();
    out.fill(0.0);
    for (k, &qk) in q.iter().enumerate() {
        let col = &z[k * n + start..k * n + start + len];
        for (o, &c) in out.iter_mut().zip(col) {
            let t = qk - c;
            *o = fmadd::<FMA>(t, t, *o);
        }
    }
}

#[inline(always)]
fn dot_generic<const FMA: bool>(a: &[f64], b: &[f64]) -> f64 {
    const L: usize = 16;
    let mut acc = [0.0; L];
    let ca = a.chunks_exact(L);
    let cb = b.chunks_exact(L);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..L {
            acc[l] = fmadd::<FMA>(x[l], y[l], acc[l]);
        }
    }
    let mut s = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        s = fmadd::<FMA>(*x, *y, s);
    }
    // Pairwise reduction of the lanes, fixed order.
    let mut w = L;
    while w > 1 {
        w /= 2;
        for l in 0..w {
            acc[l] += acc[l + w];
        }
    }
    acc[0] + s
}

#[inline(always)]
fn axpy_generic<const FMA: bool>(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi = fmadd::<FMA>(alpha, xi, *yi);
    }
}

/// `Σ_j w_j exp(-½‖q − z_j‖²)` over all `n` points (blocked: row into a stack buffer, then dot).
#[inline(always)]
fn kernel_dot_generic<const FMA: bool>(q: &[f64], z: &[f64], n: usize, w: &[f64]) -> f64 {
    let mut buf = [0.0; BLOCK];
    let mut total = 0.0;
    let mut start = 0;
    while start < n {
        let len = BLOCK.min(n - start);
        let row = &mut buf[..len];
        kernel_row_generic::<FMA>(q, z, n, start, row);
        total += dot_generic::<FMA>(row, &w[start..start + len]);
        start += len;
    }
    total
}

/// Largest input dimension with a specialized (unrolled) kernel loop; above it the
/// generic blocked loop is used.
pub const MAX_UNROLLED_DIM: usize = 8;

/// `out[j] = exp(s + c_j + q·z_j)` for `j` from `start`, with `c_j = −½‖z_j‖²` and
/// `s = −½‖q‖²`: the expansion `−½‖q − z‖² = s + c + q·z` costs one FMA per coordinate, and
/// with `D` known at compile time the coordinate loop unrolls into registers.
#[inline(always)]
fn kernel_row_norm_fixed<const FMA: bool, const D: usize>(
    q: &[f64],
    s: f64,
    z: &[f64],
    c: &[f64],
    n: usize,
    start: usize,
    out: &mut [f64],
) {
    let len = out.len();
    let mut qa = [0.0; D];
    qa.copy_from_slice(&q[..D]);
    let mut cols: [&[f64]; D] = [&[]; D];
    for (k, col) in cols.iter_mut().enumerate() {
        *col = &z[k * n + start..k * n + start + len];
    }
    let c = &c[start..start + len];
    for j in 0..len {
        let mut t = c[j];
        for k in 0..D {
            t = fmadd::<FMA>(qa[k], cols[k][j], t);
        }
        out[j] = exp_nonpos::<FMA>(t + s);
    }
}

/// Dimension dispatch for [`kernel_row_norm_fixed`], falling back to the two-pass loop.
#[inline(always)]
fn kernel_row_norm_generic<const FMA: bool>(
    q: &[f64],
    s: f64,
    z: &[f64],
    c: &[f64],
    n: usize,
    start: usize,
    out: &mut [f64],
) {
    match q.len() {
        1 => kernel_row_norm_fixed::<FMA, 1>(q, s, z, c, n, start, out),
        2 => kernel_row_norm_fixed::<FMA, 2>(q, s, z, c, n, start, out),
        3 => kernel_row_norm_fixed::<FMA, 3>(q, s, z, c, n, start, out),
        4 => kernel_row_norm_fixed::<FMA, 4>(q, s, z, c, n, start, out),
        5 => kernel_row_norm_fixed::<FMA, 5>(q, s, z, c, n, start, out),
        6 => kernel_row_norm_fixed::<FMA, 6>(q, s, z, c, n, start, out),
        7 => kernel_row_norm_fixed::<FMA, 7>(q, s, z, c, n, start, out),
        8 => kernel_row_norm_fixed::<FMA, 8>(q, s, z, c, n, start, out),
        _ => kernel_row_generic::<FMA>(q, z, n, start, out),
    }
}

/// `Σ_j w_j exp(−½‖q − z_j‖²)` via the norm expansion, in blocks.
#[inline(always)]
fn kernel_dot_norm_generic<const FMA: bool>(
    q: &[f64],
    s: f64,
    z: &[f64],
    c: &[f64],
    n: usize,
    w: &[f64],
) -> f64 {
    let mut buf = [0.0; BLOCK];
    let mut total = 0.0;
    let mut start = 0;
    while start < n {
        let len = BLOCK.min(n - start);
        let row = &mut buf[..len];
        kernel_row_norm_generic::<FMA>(q, s, z, c, n, start, row);
        total += dot_generic::<FMA>(row, &w[start..start + len]);
        start += len;
    }
    total
}

macro_rules! dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident / $generic:ident ( $($arg:ident : $ty:ty),* ) $(-> $ret:ty)?) => {
        $(#[$m])*
        #[inline]
        #[allow(clippy::too_many_arguments)]
        $vis fn $name(isa: Isa, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2,fma")]
                unsafe fn avx512($($arg: $ty),*) $(-> $ret)? { $generic::<true>($($arg),*) }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2($($arg: $ty),*) $(-> $ret)? { $generic::<true>($($arg),*) }
                match isa {
                    // SAFETY: `Isa::Avx512`/`Isa::Avx2` are only produced by `Isa::detect`
                    // after the CPU reported these features.
                    Isa::Avx512 => return unsafe { avx512($($arg),*) },
                    Isa::Avx2 => return unsafe { avx2($($arg),*) },
                    Isa::Scalar => {}
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            let _ = isa;
            $generic::<false>($($arg),*)
        }
    };
}

dispatch!(
    /// `out[j] = exp(-½‖q − z_{start+j}‖²)`; `z` holds `n` points per coordinate slice.
    pub fn kernel_row / kernel_row_generic(q: &[f64], z: &[f64], n: usize, start: usize, out: &mut [f64])
);
dispatch!(
    /// `out[j] = ‖q − z_{start+j}‖²`; `z` holds `n` points per coordinate slice.
    pub fn sq_dist_row / sq_dist_row_generic(q: &[f64], z: &[f64], n: usize, start: usize, out: &mut [f64])
);
dispatch!(
    /// `Σ_j w_j exp(-½‖q − z_j‖²)` over the `n` SoA points `z`.
    pub fn kernel_dot / kernel_dot_generic(q: &[f64], z: &[f64], n: usize, w: &[f64]) -> f64
);
dispatch!(
    /// `out[j] = exp(−½‖q − z_{start+j}‖²)` computed as `exp(s + c + q·z)` from
    /// `c = −½‖z‖²` ([`half_sq_norms`]) and `s = −½‖q‖²` (faster; exponent error
    /// `~ε(‖q‖² + ‖z‖²)`). For `d > MAX_UNROLLED_DIM` it ignores `s, c` and uses [`kernel_row`].
    pub fn kernel_row_norm / kernel_row_norm_generic(q: &[f64], s: f64, z: &[f64], c: &[f64], n: usize, start: usize, out: &mut [f64])
);
dispatch!(
    /// `Σ_j w_j exp(−½‖q − z_j‖²)` by the expansion of [`kernel_row_norm`].
    pub fn kernel_dot_norm / kernel_dot_norm_generic(q: &[f64], s: f64, z: &[f64], c: &[f64], n: usize, w: &[f64]) -> f64
);
dispatch!(
    /// `Σ a_i b_i` with 16 partial sums (fixed reduction order: deterministic).
    pub fn dot / dot_generic(a: &[f64], b: &[f64]) -> f64
);
dispatch!(
    /// `y += alpha·x`.
    pub fn axpy / axpy_generic(alpha: f64, x: &[f64], y: &mut [f64])
);

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn all_isas() -> Vec<Isa> {
        let mut v = vec![Isa::Scalar];
        match Isa::detect() {
            Isa::Avx512 => v.extend([Isa::Avx2, Isa::Avx512]),
            Isa::Avx2 => v.push(Isa::Avx2),
            Isa::Scalar => {}
        }
        v
    }

    #[test]
    fn exp_matches_std_over_range() {
        let mut worst: f64 = 0.0;
        for i in 0..=200_000 {
            let x = -700.0 * (i as f64 / 200_000.0);
            let rel = ((exp_nonpos::<false>(x) - x.exp()) / x.exp()).abs();
            let rel_fma = ((exp_nonpos::<true>(x) - x.exp()) / x.exp()).abs();
            worst = worst.max(rel).max(rel_fma);
        }
        assert!(worst < 1e-15, "worst relative error {worst:e}");
        assert_eq!(exp_nonpos::<false>(0.0), 1.0);
        assert!(exp_nonpos::<false>(-1e300) < 1e-300);
        assert!(exp_nonpos::<false>(f64::NEG_INFINITY) < 1e-300);
    }

    proptest! {
        #[test]
        fn kernel_row_and_dot_match_reference(
            n in 1usize..700,
            d in 1usize..11,
            seed in 0u64..1000,
        ) {
            use rand::{Rng, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let z: Vec<f64> = (0..n * d).map(|_| rng.random_range(-3.0..3.0)).collect();
            let w: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let q: Vec<f64> = (0..d).map(|_| rng.random_range(-3.0..3.0)).collect();
            let r2s: Vec<f64> = (0..n)
                .map(|j| (0..d).map(|k| (q[k] - z[k * n + j]).powi(2)).sum())
                .collect();
            let reference: Vec<f64> = r2s.iter().map(|r2| (-0.5 * r2).exp()).collect();
            let ref_dot: f64 = reference.iter().zip(&w).map(|(a, b)| a * b).sum();
            let abs_sum: f64 = reference.iter().zip(&w).map(|(a, b)| (a * b).abs()).sum();
            for isa in all_isas() {
                let start = n / 3;
                let mut out = vec![0.0; n - start];
                kernel_row(isa, &q, &z, n, start, &mut out);
                // exp amplifies the rounding of the argument: relative error ~ ε·(1 + |x|).
                for ((o, r), r2) in out.iter().zip(&reference[start..]).zip(&r2s[start..]) {
                    let tol = 1e-15 * (2.0 + 0.5 * r2) * r.abs() + 1e-300;
                    prop_assert!((o - r).abs() <= tol, "{} vs {} (r2 {})", o, r, r2);
                }
                let c = half_sq_norms(&z, n, d);
                let s = -0.5 * q.iter().map(|v| v * v).sum::<f64>();
                let mut out_n = vec![0.0; n - start];
                kernel_row_norm(isa, &q, s, &z, &c, n, start, &mut out_n);
                // The expansion loses ~ε(‖q‖² + ‖z‖²) in the exponent.
                for ((o, r), r2) in out_n.iter().zip(&reference[start..]).zip(&r2s[start..]) {
                    let tol = 1e-15 * (4.0 + 2.0 * r2 + 4.0 * 9.0 * d as f64) * r.abs() + 1e-300;
                    prop_assert!((o - r).abs() <= tol, "norm: {} vs {} (r2 {})", o, r, r2);
                }
                let kdn = kernel_dot_norm(isa, &q, s, &z, &c, n, &w);
                prop_assert!((kdn - ref_dot).abs() <= 1e-13 * abs_sum.max(1e-300));
                let kd = kernel_dot(isa, &q, &z, n, &w);
                prop_assert!((kd - ref_dot).abs() <= 1e-13 * abs_sum.max(1e-300));
                let dd = dot(isa, &w, &reference);
                prop_assert!((dd - ref_dot).abs() <= 1e-14 * abs_sum.max(1e-300));
                let mut y = reference.clone();
                axpy(isa, 0.5, &w, &mut y);
                for j in 0..n {
                    prop_assert!((y[j] - (reference[j] + 0.5 * w[j])).abs() <= 1e-15);
                }
            }
        }
    }
}
