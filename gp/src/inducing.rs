//! Choice of the `m` inducing points of the sparse (DTC) model and of the Nyström
//! preconditioner: a seeded random subset of the training points, or seeded k-means
//! (k-means++ seeding, then Lloyd iterations) in the kernel's own metric, i.e. on inputs
//! divided by the fitted length scales.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::rng::subset;
use crate::simd::{self, Isa};

/// How inducing points are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case", tag = "kind")]
pub enum InducingSelection {
    /// A seeded random subset of the training points.
    RandomSubset,
    /// Centres of seeded k-means (k-means++ seeding, `iterations` Lloyd steps).
    KMeans {
        /// Lloyd iterations after seeding.
        iterations: usize,
    },
}

impl Default for InducingSelection {
    fn default() -> Self {
        InducingSelection::KMeans { iterations: 10 }
    }
}

/// Returns `m` points (SoA, in the scaled space of `z`) chosen among/around the `n` SoA
/// points `z` of dimension `d`. If `m ≥ n`, all points.
pub(crate) fn select(
    z: &[f64],
    n: usize,
    d: usize,
    m: usize,
    how: InducingSelection,
    rng: &mut ChaCha8Rng,
    isa: Isa,
) -> Vec<f64> {
    if m >= n {
        return z.to_vec();
    }
    match how {
        InducingSelection::RandomSubset => gather(z, n, d, &subset(n, m, rng)),
        InducingSelection::KMeans { iterations } => kmeans(z, n, d, m, iterations, rng, isa),
    }
}

fn gather(z: &[f64], n: usize, d: usize, idx: &[usize]) -> Vec<f64> {
    let m = idx.len();
    let mut c = vec![0.0; m * d];
    for (j, &i) in idx.iter().enumerate() {
        for k in 0..d {
            c[k * m + j] = z[k * n + i];
        }
    }
    c
}

fn point(z: &[f64], n: usize, d: usize, i: usize, out: &mut [f64]) {
    for k in 0..d {
        out[k] = z[k * n + i];
    }
}

/// k-means++ seeding (D² sampling) followed by Lloyd iterations; empty clusters keep their
/// centre.
fn kmeans(
    z: &[f64],
    n: usize,
    d: usize,
    m: usize,
    iterations: usize,
    rng: &mut ChaCha8Rng,
    isa: Isa,
) -> Vec<f64> {
    let mut q = vec![0.0; d];
    let mut chosen = Vec::with_capacity(m);
    let mut taken = vec![false; n];
    let first = rng.random_range(0..n);
    chosen.push(first);
    taken[first] = true;
    let mut mind = vec![0.0; n];
    point(z, n, d, first, &mut q);
    simd::sq_dist_row(isa, &q, z, n, 0, &mut mind);
    let mut dist = vec![0.0; n];
    while chosen.len() < m {
        let total: f64 = mind.iter().sum();
        let next = if total > 0.0 {
            let mut u = rng.random::<f64>() * total;
            let mut pick = None;
            for (i, &w) in mind.iter().enumerate() {
                if w > 0.0 && !taken[i] {
                    if u < w {
                        pick = Some(i);
                        break;
                    }
                    u -= w;
                }
            }
            // Rounding can run past the end: take the last untaken point with weight.
            pick.or_else(|| (0..n).rev().find(|&i| !taken[i] && mind[i] > 0.0))
        } else {
            None
        };
        let next = match next {
            Some(i) => i,
            // All remaining points coincide with centres: any untaken point.
            None => match (0..n).find(|&i| !taken[i]) {
                Some(i) => i,
                None => break,
            },
        };
        taken[next] = true;
        chosen.push(next);
        point(z, n, d, next, &mut q);
        simd::sq_dist_row(isa, &q, z, n, 0, &mut dist);
        for (a, b) in mind.iter_mut().zip(&dist) {
            *a = a.min(*b);
        }
    }
    let m = chosen.len();
    let mut c = gather(z, n, d, &chosen);
    let mut row = vec![0.0; m];
    let mut sums = vec![0.0; m * d];
    let mut counts = vec![0usize; m];
    for _ in 0..iterations {
        sums.fill(0.0);
        counts.fill(0);
        for i in 0..n {
            point(z, n, d, i, &mut q);
            simd::sq_dist_row(isa, &q, &c, m, 0, &mut row);
            let mut best = 0;
            for (j, &v) in row.iter().enumerate() {
                if v < row[best] {
                    best = j;
                }
            }
            counts[best] += 1;
            for k in 0..d {
                sums[k * m + best] += q[k];
            }
        }
        for j in 0..m {
            if counts[j] > 0 {
                for k in 0..d {
                    c[k * m + j] = sums[k * m + j] / counts[j] as f64;
                }
            }
        }
    }
    c
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::rng::rng;
    use rand::Rng;

    fn objective(z: &[f64], n: usize, c: &[f64], m: usize, d: usize) -> f64 {
        (0..n)
            .map(|i| {
                (0..m)
                    .map(|j| {
                        (0..d)
                            .map(|k| (z[k * n + i] - c[k * m + j]).powi(2))
                            .sum::<f64>()
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .sum()
    }

    #[test]
    fn kmeans_finds_separated_clusters() {
        // Four tight clusters at the corners of a square.
        let (d, per) = (2, 50);
        let centres = [(-5.0, -5.0), (-5.0, 5.0), (5.0, -5.0), (5.0, 5.0)];
        let n = per * centres.len();
        let mut r = rng(9, 0);
        let mut z = vec![0.0; n * d];
        for (c, &(cx, cy)) in centres.iter().enumerate() {
            for p in 0..per {
                let i = c * per + p;
                z[i] = cx + r.random_range(-0.3..0.3);
                z[n + i] = cy + r.random_range(-0.3..0.3);
            }
        }
        let isa = Isa::detect();
        let c = select(
            &z,
            n,
            d,
            4,
            InducingSelection::KMeans { iterations: 10 },
            &mut rng(1, 2),
            isa,
        );
        for &(cx, cy) in &centres {
            let near = (0..4).any(|j| (c[j] - cx).abs() < 0.2 && (c[4 + j] - cy).abs() < 0.2);
            assert!(near, "no centre near ({cx}, {cy}): {c:?}");
        }
        // Lloyd iterations never increase the k-means objective.
        let z2: Vec<f64> = (0..n * d).map(|_| r.random_range(-1.0..1.0)).collect();
        let c0 = select(
            &z2,
            n,
            d,
            12,
            InducingSelection::KMeans { iterations: 0 },
            &mut rng(3, 2),
            isa,
        );
        let c5 = select(
            &z2,
            n,
            d,
            12,
            InducingSelection::KMeans { iterations: 5 },
            &mut rng(3, 2),
            isa,
        );
        assert!(objective(&z2, n, &c5, 12, d) <= objective(&z2, n, &c0, 12, d));
        // A random subset consists of training points.
        let s = select(
            &z2,
            n,
            d,
            7,
            InducingSelection::RandomSubset,
            &mut rng(4, 2),
            isa,
        );
        for j in 0..7 {
            assert!((0..n).any(|i| z2[i] == s[j] && z2[n + i] == s[7 + j]));
        }
        // m ≥ n: all points.
        assert_eq!(
            select(
                &z2,
                n,
                d,
                n + 5,
                InducingSelection::RandomSubset,
                &mut rng(4, 2),
                isa
            ),
            z2
        );
    }
}
