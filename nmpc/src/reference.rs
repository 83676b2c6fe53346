//! An independent, slow reference solver: spectral projected gradient (Birgin, Martínez
//! and Raydan 2000, SPG2) with a non-monotone Armijo search, using only
//! [`CostFunction`]'s cost and gradient. First-order, so it needs many iterations on this
//! ill-conditioned problem; it exists to check the fast solver in tests.

// Index loops mirror the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

use crate::cost_function::CostFunction;
use crate::error::NmpcError;
use crate::problem::projected_gradient_inf;

#[derive(Debug, Clone, Copy)]
pub struct ReferenceOptions {
    pub max_iterations: usize,
    /// Absolute tolerance on `‖P(u − ∇J) − u‖∞`.
    pub tolerance: f64,
}

impl Default for ReferenceOptions {
    fn default() -> Self {
        Self {
            max_iterations: 200_000,
            tolerance: 1e-9,
        }
    }
}

#[derive(Debug, Clone)]
pub struct ReferenceResult {
    pub inputs: Vec<f64>,
    pub cost: f64,
    pub projected_gradient_inf: f64,
    pub iterations: usize,
    pub converged: bool,
}

/// Minimises `cost` over the box from `u0` (projected onto the box first).
pub fn spectral_projected_gradient(
    cost: &mut CostFunction,
    u0: &[f64],
    opts: ReferenceOptions,
) -> Result<ReferenceResult, NmpcError> {
    let n = cost.dimension();
    if u0.len() != n {
        return Err(NmpcError::WarmStartLength {
            expected: n,
            got: u0.len(),
        });
    }
    if !u0.iter().all(|v| v.is_finite()) {
        return Err(NmpcError::NonFinite {
            what: "reference start",
        });
    }
    let (lo, hi) = cost.bounds();
    const MEMORY: usize = 10;
    const GAMMA: f64 = 1e-4;
    let (lmin, lmax) = (1e-12, 1e12);
    let mut u: Vec<f64> = u0.iter().map(|v| v.clamp(lo, hi)).collect();
    let mut g = vec![0.0; n];
    let mut j = cost.try_cost_and_gradient(&u, &mut g)?;
    let mut hist = [f64::NEG_INFINITY; MEMORY];
    hist[0] = j;
    let mut pg = projected_gradient_inf(&u, &g, lo, hi);
    let mut lam = if pg > 0.0 {
        (1.0 / pg).clamp(lmin, lmax)
    } else {
        1.0
    };
    let (mut d, mut un, mut gn) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut it = 0;
    while it < opts.max_iterations && pg > opts.tolerance {
        it += 1;
        for i in 0..n {
            d[i] = (u[i] - lam * g[i]).clamp(lo, hi) - u[i];
        }
        let gd: f64 = g.iter().zip(&d).map(|(a, b)| a * b).sum();
        let jmax = hist.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut alpha = 1.0;
        let jn = loop {
            for i in 0..n {
                un[i] = (u[i] + alpha * d[i]).clamp(lo, hi);
            }
            let jt = cost.try_cost(&un)?;
            if jt <= jmax + GAMMA * alpha * gd || alpha < 1e-20 {
                break jt;
            }
            let denom = jt - j - alpha * gd;
            let at = if denom > 0.0 {
                -0.5 * alpha * alpha * gd / denom
            } else {
                0.5 * alpha
            };
            alpha = at.clamp(0.1 * alpha, 0.5 * alpha);
        };
        let jn2 = cost.try_cost_and_gradient(&un, &mut gn)?;
        debug_assert!((jn2 - jn).abs() <= 1e-9 * (1.0 + jn.abs()));
        let (mut ss, mut sy) = (0.0, 0.0);
        for i in 0..n {
            let s = un[i] - u[i];
            ss += s * s;
            sy += s * (gn[i] - g[i]);
        }
        lam = if sy <= 0.0 {
            lmax
        } else {
            (ss / sy).clamp(lmin, lmax)
        };
        std::mem::swap(&mut u, &mut un);
        std::mem::swap(&mut g, &mut gn);
        j = jn2;
        hist[it % MEMORY] = j;
        pg = projected_gradient_inf(&u, &g, lo, hi);
        if ss == 0.0 {
            break;
        }
    }
    Ok(ReferenceResult {
        inputs: u,
        cost: j,
        projected_gradient_inf: pg,
        iterations: it,
        converged: pg <= opts.tolerance,
    })
}
