//! Roll–pitch–yaw (ZYX) attitude helpers: 2.1.5, its inverse, and the Euler-rate map.

use nalgebra::{Matrix3, Vector3};

/// `R(Φ) = R_z(ψ) R_y(ϑ) R_x(φ)` (2.1.5).
pub fn rotation_from_euler(euler_rad: &Vector3<f64>) -> Matrix3<f64> {
    let (sf, cf) = euler_rad[0].sin_cos();
    let (st, ct) = euler_rad[1].sin_cos();
    let (sp, cp) = euler_rad[2].sin_cos();
    Matrix3::new(
        cp * ct,
        -sp * cf + cp * st * sf,
        sp * sf + cp * st * cf,
        sp * ct,
        cp * cf + sp * st * sf,
        -cp * sf + sp * st * cf,
        -st,
        ct * sf,
        ct * cf,
    )
}

/// `Φ = [φ, ϑ, ψ]` of a rotation matrix (inverse of 2.1.5, ϑ ∈ \[−π/2, π/2\], ψ ∈ (−π, π]).
pub fn euler_from_rotation(r: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        r[(2, 1)].atan2(r[(2, 2)]),
        (-r[(2, 0)]).clamp(-1.0, 1.0).asin(),
        r[(1, 0)].atan2(r[(0, 0)]),
    )
}

/// Smallest |cos ϑ| used by [`euler_rates`]: the ZYX map is singular at ϑ = ±π/2, far outside
/// the tilt limit of the controller.
const MIN_COS_PITCH: f64 = 1e-3;

/// `Φ̇` from the body rates `ω = [p, q, r]` (ZYX):
/// `φ̇ = p + (q s_φ + r c_φ) t_ϑ`, `ϑ̇ = q c_φ − r s_φ`, `ψ̇ = (q s_φ + r c_φ)/c_ϑ`.
pub fn euler_rates(euler_rad: &Vector3<f64>, body_rates: &Vector3<f64>) -> Vector3<f64> {
    let (sf, cf) = euler_rad[0].sin_cos();
    let ct = euler_rad[1].cos();
    let ct = if ct.abs() < MIN_COS_PITCH {
        MIN_COS_PITCH.copysign(ct)
    } else {
        ct
    };
    let st = euler_rad[1].sin();
    let (p, q, r) = (body_rates[0], body_rates[1], body_rates[2]);
    let a = q * sf + r * cf;
    Vector3::new(p + a * st / ct, q * cf - r * sf, a / ct)
}

/// `[ω]×`, so that `[ω]× v = ω × v`.
pub fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w[2], w[1], w[2], 0.0, -w[0], -w[1], w[0], 0.0)
}

/// One Newton–Schulz step towards the nearest rotation, `R (3I − RᵀR)/2`. The integrator
/// drifts off SO(3) by round-off-sized amounts per step, which one step per step removes.
pub fn reorthonormalize(r: &Matrix3<f64>) -> Matrix3<f64> {
    r * (Matrix3::identity() * 3.0 - r.transpose() * r) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn euler_round_trip(phi in -1.4f64..1.4, theta in -1.4f64..1.4, psi in -3.1f64..3.1) {
            let e = Vector3::new(phi, theta, psi);
            let r = rotation_from_euler(&e);
            prop_assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
            prop_assert!((euler_from_rotation(&r) - e).norm() < 1e-10);
        }

        /// `Ṙ = R[ω]×` (3.2.9b) moved along a short step must change Φ by `Φ̇ h`.
        #[test]
        fn euler_rates_match_finite_difference(
            phi in -1.0f64..1.0, theta in -1.0f64..1.0, psi in -3.0f64..3.0,
            p in -2.0f64..2.0, q in -2.0f64..2.0, r in -2.0f64..2.0,
        ) {
            let e = Vector3::new(phi, theta, psi);
            let w = Vector3::new(p, q, r);
            let h = 1e-6;
            let rot = rotation_from_euler(&e);
            // Exact body-frame rotation by ω h: R exp([ω]× h), via the Rodrigues formula.
            let step = nalgebra::Rotation3::new(w * h).into_inner();
            let ep = euler_from_rotation(&(rot * step));
            let em = euler_from_rotation(&(rot * step.transpose()));
            let fd = (ep - em) / (2.0 * h);
            prop_assert!((fd - euler_rates(&e, &w)).norm() < 1e-6 * (1.0 + w.norm()));
        }
    }

    #[test]
    fn reorthonormalize_fixes_small_drift() {
        let r = rotation_from_euler(&Vector3::new(0.3, -0.2, 1.0));
        let drifted = r + Matrix3::new(1e-6, 2e-6, 0.0, -1e-6, 0.0, 3e-6, 0.0, 1e-6, -2e-6);
        let err0 = (drifted.transpose() * drifted - Matrix3::identity()).norm();
        let fixed = reorthonormalize(&drifted);
        let err1 = (fixed.transpose() * fixed - Matrix3::identity()).norm();
        assert!(err1 < err0 * 1e-4, "{err0} -> {err1}");
        assert!((fixed - r).norm() < 1e-5);
    }

    #[test]
    fn skew_is_cross_product() {
        let a = Vector3::new(0.3, -1.2, 2.0);
        let b = Vector3::new(-0.7, 0.4, 1.1);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
    }
}
