//! The starting sequences of a multi-start cold solve ([`crate::WarmStart::MultiStart`]).
//!
//! The problem is non-convex (driving backwards is allowed and `sin²` aligns modulo π), so
//! where a descent starts decides which local minimum it reaches. From the all-upper start of
//! thesis 8.1 the robot first drives straight ahead at full speed, which is the wrong basin
//! whenever the target is behind or beside it. The three constant starts (upper, zero,
//! lower) are the ones a reference solver is usually compared from; the two pursuit starts
//! are geometric guesses: a kinematic unicycle that turns its front (or its back) toward the
//! predicted target and drives at it, then matches the target's heading and speed.
//!
//! Every start is probed on the first [`probe_horizon`] stages only; the best of them are
//! then extended to the whole horizon ([`extend_held`]) and finished.

use std::f64::consts::PI;

use crate::problem::Problem;
use crate::status::StartKind;

/// The starts tried, in order; ties in cost go to the earlier one (the thesis's first).
pub const MULTI_STARTS: [StartKind; 5] = [
    StartKind::Upper,
    StartKind::Zero,
    StartKind::Lower,
    StartKind::TurnForward,
    StartKind::TurnBackward,
];

/// The probe horizon of a multi-start at horizon `n`: `round(3n/5)`, at least 1. The starts
/// are compared on the first three fifths of the horizon, where the turn and the approach
/// are decided; on the suites of `atoc bench nmpc` (docs/bench-nmpc.md) this picks the
/// finalists better than a probe on the whole horizon, and each probe costs 3/5 as much.
pub fn probe_horizon(n: usize) -> usize {
    ((3 * n + 2) / 5).max(1)
}

/// Writes the `m`-stage sequence `short` (2m values) into `out` (2N values, N ≥ m), holding
/// its last input over the stages it does not cover.
pub fn extend_held(short: &[f64], out: &mut [f64]) {
    crate::warm::shifted(short, 0, out);
}

/// Time constant of the pursuit's turn toward the bearing [s]: about 5 periods.
const TURN_S: f64 = 0.2;
/// Time constant of the pursuit's approach [s]: full speed beyond `v_max · CLOSE_S`.
const CLOSE_S: f64 = 0.5;
/// Within this distance of the target the pursuit aligns and matches speed instead [m].
const NEAR_M: f64 = 0.02;

/// `a` wrapped into `(−π, π]`.
fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI { w + 2.0 * PI } else { w }
}

/// `a` wrapped into `(−π/2, π/2]` (alignment modulo π, as `sin²` measures it).
fn wrap_half(a: f64) -> f64 {
    let w = wrap(a);
    if w > PI / 2.0 {
        w - PI
    } else if w <= -PI / 2.0 {
        w + PI
    } else {
        w
    }
}

/// Writes the start `kind` for the problem's instance into `u` (2N values within the
/// bounds). `Given` leaves `u` as it is.
pub fn fill(kind: StartKind, p: &Problem, u: &mut [f64]) {
    match kind {
        StartKind::Given => {}
        StartKind::Upper => u.fill(p.hi),
        StartKind::Lower => u.fill(p.lo),
        StartKind::Zero => u.fill(0.0_f64.clamp(p.lo, p.hi)),
        StartKind::TurnForward => pursuit(p, false, u),
        StartKind::TurnBackward => pursuit(p, true, u),
    }
}

/// The pursuit rollout (module docs). Wheel speeds are assumed reached at once (the wheel
/// dynamics are the solver's business); commands beyond the bounds are scaled down together
/// so the turn keeps its share.
fn pursuit(p: &Problem, backward: bool, u: &mut [f64]) {
    let r = p.disc.wheel_radius_m;
    let d = p.disc.axle_length_m;
    let ts = p.disc.ts_s;
    let wheel_max = p.hi.min(-p.lo).max(0.0);
    let v_max = r * wheel_max;
    let w_max = 2.0 * r * wheel_max / d;
    let sign = if backward { -1.0 } else { 1.0 };
    let (mut x, mut y, mut th) = (p.x0[0], p.x0[1], p.x0[2]);
    for k in 0..p.horizon {
        let tp = &p.target[k + 1];
        let (dx, dy) = (tp[0] - x, tp[1] - y);
        let dist = dx.hypot(dy);
        let (v, w) = if dist < NEAR_M {
            let e = wrap_half(tp[2] - th);
            (p.v_t * (tp[2] - th).cos(), p.w_t + e / TURN_S)
        } else {
            let facing = if backward { th + PI } else { th };
            let e = wrap(dy.atan2(dx) - facing);
            let approach = (dist / (v_max * CLOSE_S).max(f64::MIN_POSITIVE)).min(1.0);
            (sign * v_max * e.cos().max(0.0) * approach, e / TURN_S)
        };
        let w = w.clamp(-w_max, w_max);
        let (mut wr, mut wl) = ((v + w * d / 2.0) / r, (v - w * d / 2.0) / r);
        let over = wr.abs().max(wl.abs()) / wheel_max.max(f64::MIN_POSITIVE);
        if over > 1.0 {
            wr /= over;
            wl /= over;
        }
        wr = wr.clamp(p.lo, p.hi);
        wl = wl.clamp(p.lo, p.hi);
        u[2 * k] = wr;
        u[2 * k + 1] = wl;
        let (vv, ww) = (r * (wr + wl) / 2.0, r * (wr - wl) / d);
        x += vv * th.cos() * ts;
        y += vv * th.sin() * ts;
        th += ww * ts;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_probe_horizon_is_three_fifths_of_the_horizon() {
        assert_eq!(probe_horizon(100), 60);
        assert_eq!(probe_horizon(30), 18);
        assert_eq!(probe_horizon(1), 1);
        assert_eq!(probe_horizon(2), 1);
        for n in 1..=300 {
            let m = probe_horizon(n);
            assert!((1..=n).contains(&m));
            assert!(
                (m as f64 - 0.6 * n as f64).abs() <= 0.5 || m == 1,
                "{n} {m}"
            );
        }
    }

    #[test]
    fn a_short_sequence_is_extended_by_holding_its_last_input() {
        let mut out = [9.0; 8];
        extend_held(&[1.0, 2.0, 3.0, 4.0], &mut out);
        assert_eq!(out, [1.0, 2.0, 3.0, 4.0, 3.0, 4.0, 3.0, 4.0]);
        let mut same = [0.0; 4];
        extend_held(&[5.0, 6.0, 7.0, 8.0], &mut same);
        assert_eq!(same, [5.0, 6.0, 7.0, 8.0]);
    }

    #[test]
    fn wraps() {
        for a in [-7.0, -PI, -1.0, 0.0, 2.0, PI, 9.0] {
            let w = wrap(a);
            assert!(w > -PI - 1e-12 && w <= PI + 1e-12);
            assert!(
                ((a - w) / (2.0 * PI)).fract().abs() < 1e-9
                    || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9
            );
            let h = wrap_half(a);
            assert!(h > -PI / 2.0 - 1e-12 && h <= PI / 2.0 + 1e-12);
            assert!((h - a).sin().abs() < 1e-9, "{a} {h}");
        }
    }
}
