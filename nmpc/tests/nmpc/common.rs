//! Shared helpers for the integration tests: seeded random instances.

use atoc_nmpc::{DdrState, TargetState};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random agent state: pose anywhere near the origin, wheels in a plausible range.
pub fn random_state(r: &mut ChaCha8Rng) -> DdrState {
    DdrState::from([
        r.random_range(-0.5..0.5),
        r.random_range(-0.5..0.5),
        r.random_range(-3.0..3.0),
        r.random_range(-0.5..0.5),
        r.random_range(-10.0..10.0),
        r.random_range(-5.0..5.0),
        r.random_range(-0.5..0.5),
        r.random_range(-10.0..10.0),
        r.random_range(-5.0..5.0),
    ])
}

/// A random target within `dist` of the origin.
pub fn random_target(r: &mut ChaCha8Rng, dist: f64) -> TargetState {
    TargetState::from_array([
        r.random_range(-dist..dist),
        r.random_range(-dist..dist),
        r.random_range(-3.0..3.0),
        r.random_range(0.0..0.3),
        r.random_range(-0.5..0.5),
    ])
}

/// A tracking instance: the agent close to the target, aligned and already moving with it
/// (wheels near the target's speeds), as in a converged closed loop.
pub fn tracking_instance(r: &mut ChaCha8Rng) -> (DdrState, TargetState) {
    let th: f64 = r.random_range(-3.0..3.0);
    let v: f64 = r.random_range(0.05..0.25);
    let om: f64 = r.random_range(-0.4..0.4);
    let (rw, d) = (0.034, 0.165);
    let wr = v / rw + d * om / (2.0 * rw);
    let wl = v / rw - d * om / (2.0 * rw);
    let x = DdrState::from([
        r.random_range(-0.03..0.03),
        r.random_range(-0.03..0.03),
        th + r.random_range(-0.1..0.1),
        0.0,
        wr + r.random_range(-0.5..0.5),
        0.0,
        0.0,
        wl + r.random_range(-0.5..0.5),
        0.0,
    ]);
    let t = TargetState::from_array([0.0, 0.0, th, v, om]);
    (x, t)
}

pub fn random_inputs(r: &mut ChaCha8Rng, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..2 * n).map(|_| r.random_range(lo..hi)).collect()
}

/// A cold instance of the suite: the robot at the origin with a random heading and
/// its wheels spinning steadily at up to ±8 rad/s each, the target up to 1.5 m away in any
/// direction, with any heading and a chase-like speed.
pub fn cold_suite_instance(r: &mut ChaCha8Rng) -> (DdrState, TargetState) {
    let p = atoc_nmpc::DdrModel::thesis().params;
    let wr = atoc_control::wheel::steady_state(&p.right, r.random_range(-8.0..8.0));
    let wl = atoc_control::wheel::steady_state(&p.left, r.random_range(-8.0..8.0));
    let th: f64 = r.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let x = DdrState::from([0.0, 0.0, th, wr[0], wr[1], wr[2], wl[0], wl[1], wl[2]]);
    let dist: f64 = 1.5 * r.random_range(0.0f64..1.0).sqrt();
    let bearing: f64 = r.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let t = TargetState::from_array([
        dist * bearing.cos(),
        dist * bearing.sin(),
        r.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        r.random_range(0.0..0.3),
        r.random_range(-0.5..0.5),
    ]);
    (x, t)
}
