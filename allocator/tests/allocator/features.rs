//! The two feature sets: closed-form body-frame values, invariance under rigid motions of the
//! world, the heading-error wrap, and the mirror image the thesis set cannot tell apart.

use std::f64::consts::PI;

use approx::assert_relative_eq;
use atoc_allocator::Features;
use atoc_allocator::features::{BODY_FRAME_NAMES, FEATURE_NAMES, FeatureSet};
use atoc_control::DdrState;
use atoc_nmpc::TargetState;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn pose(x: f64, y: f64, theta: f64, omega_r: f64, omega_l: f64) -> DdrState {
    let mut s = DdrState::zeros();
    s[0] = x;
    s[1] = y;
    s[2] = theta;
    s[4] = omega_r;
    s[7] = omega_l;
    s
}

fn target(x: f64, y: f64, theta: f64) -> TargetState {
    TargetState {
        x_m: x,
        y_m: y,
        theta_rad: theta,
        v_mps: 0.3,
        omega_radps: -0.2,
    }
}

#[test]
fn names_match_dimensions() {
    assert_eq!(FeatureSet::Thesis.names(), FEATURE_NAMES);
    assert_eq!(FeatureSet::BodyFrame.names(), BODY_FRAME_NAMES);
    let f = Features::new(&pose(0.0, 0.0, 0.0, 1.0, 2.0), &target(1.0, 0.0, 0.0));
    for set in [FeatureSet::Thesis, FeatureSet::BodyFrame] {
        assert_eq!(f.input(set).as_slice().len(), set.dim());
    }
    assert_eq!(f.input(FeatureSet::Thesis).as_slice(), f.gp_input());
}

#[test]
fn body_frame_is_the_target_seen_from_the_robot() {
    // Robot at (1, 2) facing +y: a target 1 m further along +y is dead ahead, one at
    // smaller x is on its left.
    let robot = pose(1.0, 2.0, PI / 2.0, 3.0, -4.0);
    let ahead = Features::new(&robot, &target(1.0, 3.0, PI / 2.0));
    let x = ahead.input(FeatureSet::BodyFrame);
    let want = [1.0, 0.0, 0.0, 1.0, 3.0, -4.0, 0.3, -0.2];
    for (a, b) in x.as_slice().iter().zip(want) {
        assert_relative_eq!(*a, b, epsilon = 1e-12);
    }
    let left = Features::new(&robot, &target(0.5, 2.0, PI)).input(FeatureSet::BodyFrame);
    let left = left.as_slice();
    assert_relative_eq!(left[0], 0.0, epsilon = 1e-12);
    assert_relative_eq!(left[1], 0.5, epsilon = 1e-12);
    // δ = π − π/2 = π/2: the target heads to the robot's left.
    assert_relative_eq!(left[2], 1.0, epsilon = 1e-12);
    assert_relative_eq!(left[3], 0.0, epsilon = 1e-12);
}

#[test]
fn heading_error_wraps_into_minus_pi_pi() {
    let robot = pose(0.0, 0.0, -PI, 0.0, 0.0);
    // θ_t − θ = 3π/2 is δ = −π/2.
    let f = Features::new(&robot, &target(0.0, 0.0, PI / 2.0));
    assert_relative_eq!(f.heading_error_rad, -PI / 2.0, epsilon = 1e-12);
    assert_relative_eq!(f.alignment, 1.0, epsilon = 1e-12);
}

#[test]
fn both_sets_are_invariant_under_rigid_motions_of_the_world() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..200 {
        let r = pose(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-PI..PI),
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
        );
        let t = target(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-PI..PI),
        );
        let (phi, ox, oy): (f64, f64, f64) = (
            rng.random_range(-PI..PI),
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
        );
        let (s, c) = phi.sin_cos();
        let mv = |x: f64, y: f64| (c * x - s * y + ox, s * x + c * y + oy);
        let (rx, ry) = mv(r[0], r[1]);
        let (tx, ty) = mv(t.x_m, t.y_m);
        let mut r2 = r;
        (r2[0], r2[1], r2[2]) = (rx, ry, r[2] + phi);
        let t2 = TargetState {
            x_m: tx,
            y_m: ty,
            theta_rad: t.theta_rad + phi,
            ..t
        };
        for set in [FeatureSet::Thesis, FeatureSet::BodyFrame] {
            let a = Features::new(&r, &t).input(set);
            let b = Features::new(&r2, &t2).input(set);
            for (x, y) in a.as_slice().iter().zip(b.as_slice()) {
                assert_relative_eq!(*x, *y, epsilon = 1e-9, max_relative = 1e-9);
            }
        }
    }
}

#[test]
fn the_thesis_set_cannot_tell_a_target_on_the_left_from_one_on_the_right() {
    let robot = pose(0.0, 0.0, 0.0, 2.0, 2.0);
    let left = Features::new(&robot, &target(0.01, 0.01, 0.1));
    let right = Features::new(&robot, &target(0.01, -0.01, -0.1));
    assert_eq!(
        left.input(FeatureSet::Thesis),
        right.input(FeatureSet::Thesis)
    );
    let (l, r) = (
        left.input(FeatureSet::BodyFrame),
        right.input(FeatureSet::BodyFrame),
    );
    assert_relative_eq!(l.as_slice()[1], -r.as_slice()[1], epsilon = 1e-15);
    assert!(l.as_slice()[1] > 0.0 && l.as_slice()[2] > 0.0);
}
