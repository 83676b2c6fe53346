//! Point layouts: callers pass row-major `n × d` slices; the hot loops want each coordinate
//! contiguous ("SoA", see [`crate::simd`]) and already divided by its length scale.

use faer::MatRef;

use crate::simd::{self, Isa};

/// SoA copy of the rows `idx` of the row-major `x` (`d` columns), coordinate `k` times
/// `scale[k]`.
pub(crate) fn soa_scaled(x: &[f64], d: usize, idx: &[usize], scale: &[f64]) -> Vec<f64> {
    let n = idx.len();
    let mut z = vec![0.0; n * d];
    for (j, &i) in idx.iter().enumerate() {
        let row = &x[i * d..(i + 1) * d];
        for k in 0..d {
            z[k * n + j] = row[k] * scale[k];
        }
    }
    z
}

/// Same as [`soa_scaled`] for all rows.
pub(crate) fn soa_scaled_all(x: &[f64], d: usize, scale: &[f64]) -> Vec<f64> {
    let idx: Vec<usize> = (0..x.len() / d).collect();
    soa_scaled(x, d, &idx, scale)
}

/// Row-major copy of the SoA array `z` of `m` points, coordinate `k` divided by `inv_l[k]`
/// (the inverse of [`soa_scaled_all`] with `scale = inv_l`).
pub(crate) fn soa_to_rows_unscaled(z: &[f64], m: usize, d: usize, inv_l: &[f64]) -> Vec<f64> {
    let mut rows = vec![0.0; m * d];
    for j in 0..m {
        for k in 0..d {
            rows[j * d + k] = z[k * m + j] / inv_l[k];
        }
    }
    rows
}

/// Coordinate `k` of point `j` of an SoA array of `n` points.
#[inline]
pub(crate) fn soa_point(z: &[f64], n: usize, d: usize, j: usize, out: &mut [f64]) {
    for k in 0..d {
        out[k] = z[k * n + j];
    }
}

/// Lower triangle of a square matrix, packed row by row (row `i` holds `i + 1` values).
pub(crate) fn pack_lower(l: MatRef<'_, f64>) -> Vec<f64> {
    let n = l.nrows();
    let mut p = Vec::with_capacity(n * (n + 1) / 2);
    for i in 0..n {
        for j in 0..=i {
            p.push(l[(i, j)]);
        }
    }
    p
}

/// Offset of row `i` in a packed lower triangle.
#[inline]
pub(crate) fn packed_row(i: usize) -> usize {
    i * (i + 1) / 2
}

/// Solves `L u = b` in place by forward substitution, `L` packed by [`pack_lower`].
pub(crate) fn forward_solve_packed(isa: Isa, l: &[f64], u: &mut [f64]) {
    for i in 0..u.len() {
        let row = &l[packed_row(i)..packed_row(i) + i + 1];
        let s = simd::dot(isa, &row[..i], &u[..i]);
        u[i] = (u[i] - s) / row[i];
    }
}
