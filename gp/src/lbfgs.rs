//! A small L-BFGS minimizer (Nocedal & Wright, Alg. 7.4–7.5) with a projected backtracking
//! Armijo line search inside a box.
//!
//! The objective splits value and gradient so a rejected trial point costs only the value
//! (for the GP: one Cholesky instead of Cholesky + inverse). The box keeps log
//! hyperparameters in a range where the kernel matrix stays representable; trial points
//! are clipped to it and the Armijo test uses the clipped step.

/// A function to minimize.
pub(crate) trait Objective {
    /// `f(θ)`, or `None` where it is undefined (the line search then backtracks).
    fn value(&mut self, theta: &[f64]) -> Option<f64>;
    /// `∇f` at the `θ` of the last successful [`Objective::value`] call.
    fn gradient(&mut self, grad: &mut [f64]);
}

/// Stopping rules and box.
#[derive(Clone, Debug)]
pub(crate) struct LbfgsOptions {
    /// Stored correction pairs.
    pub memory: usize,
    /// Iteration limit.
    pub max_iter: usize,
    /// Stop when the projected gradient's largest component is below this.
    pub grad_tol: f64,
    /// Stop when an iteration decreases `f` by less than `rel_tol·max(1, |f|)`.
    pub rel_tol: f64,
    /// Lower bounds of `θ`.
    pub lower: Vec<f64>,
    /// Upper bounds of `θ`.
    pub upper: Vec<f64>,
}

/// Outcome of [`minimize`].
#[derive(Clone, Debug)]
pub(crate) struct LbfgsResult {
    pub theta: Vec<f64>,
    pub f: f64,
    pub iterations: usize,
    pub evaluations: usize,
}

const ARMIJO_C1: f64 = 1e-4;
const MAX_BACKTRACKS: usize = 30;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Largest component of the gradient projected on the box (zero where a bound blocks it).
fn projected_grad_norm(theta: &[f64], g: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    theta
        .iter()
        .zip(g)
        .zip(lo.iter().zip(hi))
        .map(|((&t, &gi), (&l, &h))| {
            if (t <= l && gi > 0.0) || (t >= h && gi < 0.0) {
                0.0
            } else {
                gi.abs()
            }
        })
        .fold(0.0, f64::max)
}

/// Minimizes `obj` from `theta0` (clipped into the box). `None` if `f(θ0)` is undefined.
pub(crate) fn minimize(
    obj: &mut dyn Objective,
    theta0: &[f64],
    opt: &LbfgsOptions,
) -> Option<LbfgsResult> {
    let n = theta0.len();
    let clip = |t: &mut [f64]| {
        for ((v, l), h) in t.iter_mut().zip(&opt.lower).zip(&opt.upper) {
            *v = v.clamp(*l, *h);
        }
    };
    let mut x = theta0.to_vec();
    clip(&mut x);
    let mut f = obj.value(&x)?;
    let mut evaluations = 1;
    let mut g = vec![0.0; n];
    obj.gradient(&mut g);
    let mut s_hist: Vec<Vec<f64>> = Vec::new();
    let mut y_hist: Vec<Vec<f64>> = Vec::new();
    let mut rho_hist: Vec<f64> = Vec::new();
    let mut p = vec![0.0; n];
    let mut xt = vec![0.0; n];
    let mut gt = vec![0.0; n];
    let mut alpha_buf = vec![0.0; opt.memory];
    let mut iterations = 0;
    while iterations < opt.max_iter {
        if projected_grad_norm(&x, &g, &opt.lower, &opt.upper) <= opt.grad_tol {
            break;
        }
        iterations += 1;
        // Two-loop recursion: p = −H g.
        p.copy_from_slice(&g);
        let m = s_hist.len();
        for i in (0..m).rev() {
            alpha_buf[i] = rho_hist[i] * dot(&s_hist[i], &p);
            for (pk, yk) in p.iter_mut().zip(&y_hist[i]) {
                *pk -= alpha_buf[i] * yk;
            }
        }
        let gamma = if m > 0 {
            dot(&s_hist[m - 1], &y_hist[m - 1]) / dot(&y_hist[m - 1], &y_hist[m - 1])
        } else {
            // First step: at most 1 in the largest log-coordinate.
            1.0 / g.iter().fold(0.0f64, |a, b| a.max(b.abs())).max(1e-300)
        };
        p.iter_mut().for_each(|v| *v *= gamma);
        for i in 0..m {
            let beta = rho_hist[i] * dot(&y_hist[i], &p);
            for (pk, sk) in p.iter_mut().zip(&s_hist[i]) {
                *pk += (alpha_buf[i] - beta) * sk;
            }
        }
        p.iter_mut().for_each(|v| *v = -*v);
        if dot(&p, &g) >= 0.0 {
            // Not a descent direction (bad curvature): restart from steepest descent.
            s_hist.clear();
            y_hist.clear();
            rho_hist.clear();
            let scale = 1.0 / g.iter().fold(0.0f64, |a, b| a.max(b.abs())).max(1e-300);
            for (pk, gk) in p.iter_mut().zip(&g) {
                *pk = -gk * scale;
            }
        }
        // Projected backtracking line search.
        let mut step = 1.0;
        let mut accepted = None;
        for _ in 0..MAX_BACKTRACKS {
            for ((t, xi), pi) in xt.iter_mut().zip(&x).zip(&p) {
                *t = xi + step * pi;
            }
            clip(&mut xt);
            let dir_deriv: f64 = g
                .iter()
                .zip(xt.iter().zip(&x))
                .map(|(gi, (a, b))| gi * (a - b))
                .sum();
            if dir_deriv >= 0.0 {
                break; // clipping removed all descent
            }
            evaluations += 1;
            match obj.value(&xt) {
                Some(ft) if ft <= f + ARMIJO_C1 * dir_deriv => {
                    accepted = Some(ft);
                    break;
                }
                _ => {}
            }
            step *= 0.5;
        }
        let Some(ft) = accepted else {
            if s_hist.is_empty() {
                break;
            }
            // Retry this iteration from steepest descent. The objective's state is at a
            // rejected point; re-evaluate the current one so `gradient` stays consistent.
            s_hist.clear();
            y_hist.clear();
            rho_hist.clear();
            obj.value(&x)?;
            evaluations += 1;
            continue;
        };
        obj.gradient(&mut gt);
        let decrease = f - ft;
        let s: Vec<f64> = xt.iter().zip(&x).map(|(a, b)| a - b).collect();
        let y: Vec<f64> = gt.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy = dot(&s, &y);
        x.copy_from_slice(&xt);
        g.copy_from_slice(&gt);
        f = ft;
        if sy > 1e-12 * dot(&y, &y).sqrt() * dot(&s, &s).sqrt() && sy > 0.0 {
            if s_hist.len() == opt.memory {
                s_hist.remove(0);
                y_hist.remove(0);
                rho_hist.remove(0);
            }
            rho_hist.push(1.0 / sy);
            s_hist.push(s);
            y_hist.push(y);
        }
        if decrease <= opt.rel_tol * f.abs().max(1.0) {
            break;
        }
    }
    Some(LbfgsResult {
        theta: x,
        f,
        iterations,
        evaluations,
    })
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    /// Rosenbrock in `n` dimensions: minimum 0 at all ones.
    struct Rosen {
        last: Vec<f64>,
    }
    impl Objective for Rosen {
        fn value(&mut self, t: &[f64]) -> Option<f64> {
            self.last = t.to_vec();
            Some(
                t.windows(2)
                    .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
                    .sum(),
            )
        }
        fn gradient(&mut self, g: &mut [f64]) {
            let t = &self.last;
            g.fill(0.0);
            for i in 0..t.len() - 1 {
                g[i] += -400.0 * t[i] * (t[i + 1] - t[i] * t[i]) - 2.0 * (1.0 - t[i]);
                g[i + 1] += 200.0 * (t[i + 1] - t[i] * t[i]);
            }
        }
    }

    fn opts(n: usize, lo: f64, hi: f64) -> LbfgsOptions {
        LbfgsOptions {
            memory: 8,
            max_iter: 500,
            grad_tol: 1e-8,
            rel_tol: 0.0,
            lower: vec![lo; n],
            upper: vec![hi; n],
        }
    }

    #[test]
    fn minimizes_rosenbrock() {
        let mut o = Rosen { last: vec![] };
        let r = minimize(&mut o, &[-1.2, 1.0, -0.5, 0.3], &opts(4, -10.0, 10.0)).unwrap();
        for v in &r.theta {
            assert!((v - 1.0).abs() < 1e-5, "{:?}", r.theta);
        }
        assert!(r.f < 1e-10);
    }

    #[test]
    fn respects_box() {
        // Unconstrained minimum at 1 is outside [-2, 0.5] in the first coordinate: the
        // constrained minimum of the 2-D Rosenbrock then lies on the bound x0 = 0.5,
        // x1 = 0.25.
        let mut o = Rosen { last: vec![] };
        let mut op = opts(2, -2.0, 2.0);
        op.upper[0] = 0.5;
        let r = minimize(&mut o, &[-1.0, 1.0], &op).unwrap();
        assert!((r.theta[0] - 0.5).abs() < 1e-9, "{:?}", r.theta);
        assert!((r.theta[1] - 0.25).abs() < 1e-5, "{:?}", r.theta);
    }
}
