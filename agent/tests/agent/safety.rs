//! Never on blind: a stale camera stops the robot, a pose is carried to the tick by odometry,
//! remote requests that do not come back pause.

use atoc_agent::estimate::{Encoders, Estimator, PoseEstimate};
use atoc_agent::{PlacementMode, RemoteAttempt, TimingMode};
use atoc_control::{DdrParams, ObserverConfig};
use atoc_nmpc::NoClock;
use atoc_protocol::{DecisionOutcome, Placement};

use crate::step::{TARGET, TS_NS, config, core, enc, feed_rest, id, onboard_step, pose, tick, uav};

#[test]
fn a_stale_camera_brings_the_robot_to_rest_and_fresh_estimates_resume_the_chase() {
    let mut cfg = config(PlacementMode::Onboard, TimingMode::Modeled);
    cfg.camera_max_age_s = 0.2;
    let mut c = core(cfg);
    feed_rest(&mut c, 0);
    let out = onboard_step(&mut c, 0, &NoClock);
    assert_eq!(out.decision.outcome, DecisionOutcome::Fresh);
    // Encoders only from now on: the camera is gone. Within 0.2 s the agent goes on.
    let mut stopped_at = None;
    for k in 1..=10 {
        c.on_encoders(&enc(k * TS_NS, 0.0, 0.0)).unwrap();
        let out = onboard_step(&mut c, k, &NoClock);
        let age_s = (k * TS_NS) as f64 * 1e-9;
        if age_s <= 0.2 {
            assert_eq!(out.decision.outcome, DecisionOutcome::Fresh, "k = {k}");
        } else {
            assert_eq!(out.decision.outcome, DecisionOutcome::Stopped, "k = {k}");
            assert_eq!((out.cmd.omega_dr_radps, out.cmd.omega_dl_radps), (0.0, 0.0));
            let why = out.decision.fallback_reason.clone().unwrap();
            assert!(
                why.contains("camera estimates") && why.contains("old"),
                "{why}"
            );
            stopped_at.get_or_insert(k);
        }
    }
    assert_eq!(stopped_at, Some(6), "0.24 s > 0.2 s");
    let r = c.report();
    assert_eq!(r.stopped_stale_camera, 5);
    assert!(
        (r.camera_age_max_s - 0.2).abs() < 1e-9,
        "{}",
        r.camera_age_max_s
    );
    // Fresh estimates: the chase resumes at once.
    feed_rest(&mut c, 11);
    let out = onboard_step(&mut c, 11, &NoClock);
    assert_eq!(out.decision.outcome, DecisionOutcome::Fresh);
}

#[test]
fn remote_requests_pause_after_failures_and_a_probe_resumes_them() {
    let mut cfg = config(PlacementMode::RemoteWithFallback, TimingMode::Modeled);
    cfg.remote_pause_after = 3;
    cfg.remote_probe_s = 0.2; // 5 periods
    let mut c = core(cfg);
    let no_reply = || RemoteAttempt::NoReply {
        node: id("n1"),
        waited_s: 0.02,
    };
    let mut asked = Vec::new();
    for k in 0..12 {
        feed_rest(&mut c, k);
        let p = c.prepare(&tick(k), 1).unwrap();
        let req = c.solve_request(&p);
        asked.push(req.is_some());
        let attempt = match (&req, k) {
            (None, _) => RemoteAttempt::NotPlanned,
            // The probe at k = 8 comes back in time.
            (Some(r), 8) => RemoteAttempt::Replied {
                node: id("n1"),
                reply: crate::step::solved(r.request_id, vec![0.1; 20], 4, 0.002),
                round_trip_s: 0.003,
            },
            (Some(_), _) => no_reply(),
        };
        let out = c.complete(p, attempt, &NoClock);
        if req.is_none() {
            assert_eq!(out.decision.placement, Placement::Onboard);
            assert_eq!(
                out.decision.outcome,
                DecisionOutcome::Fresh,
                "solved onboard"
            );
            let why = out.decision.fallback_reason.unwrap();
            assert!(why.contains("remote paused"), "{why}");
        }
    }
    // Asked at 0, 1, 2 (failures), paused at 3 (probe due at 3 + 5 = 8), probe at 8 in
    // time, then asked again.
    let expected = [
        true, true, true, false, false, false, false, false, true, true, true, true,
    ];
    assert_eq!(asked, expected);
    let r = c.report();
    assert_eq!(r.remote_paused, 5);
    assert_eq!(r.remote_requests, 7);
}

fn estimator() -> Estimator {
    Estimator::new(&DdrParams::thesis(), &ObserverConfig::default()).unwrap()
}

fn feed_encoders(e: &mut Estimator, readings: &[(u64, [f64; 2])]) {
    for &(stamp_ns, angles_rad) in readings {
        e.push_encoders(Encoders {
            stamp_ns,
            angles_rad,
        })
        .unwrap();
    }
    e.apply_encoders(u64::MAX);
}

#[test]
fn odometry_carries_the_pose_to_the_tick() {
    let ddr = DdrParams::thesis();
    let (r, axle) = (ddr.wheel_radius_m, ddr.axle_length_m);
    let ms = 1_000_000;
    let p = PoseEstimate {
        stamp_ns: 10 * ms,
        x_m: 1.0,
        y_m: 2.0,
        theta_rad: 0.3,
    };

    // Straight: both wheels turn 2 rad over (10, 40] ms (reading at 0 ms: the pose's
    // stamp falls at a quarter of the first interval, angle 0.5 there).
    let mut e = estimator();
    feed_encoders(&mut e, &[(0, [0.0, 0.0]), (40 * ms, [2.0, 2.0])]);
    let q = e.dead_reckoned(p, 40 * ms);
    let ds = r * 1.5;
    assert!((q.x_m - (1.0 + ds * 0.3f64.cos())).abs() < 1e-12, "{q:?}");
    assert!((q.y_m - (2.0 + ds * 0.3f64.sin())).abs() < 1e-12, "{q:?}");
    assert!((q.theta_rad - 0.3).abs() < 1e-12);
    assert_eq!(q.stamp_ns, 40 * ms);
    // Up to a time before the next reading: the pose stays where the readings end.
    assert_eq!(e.dead_reckoned(p, 39 * ms), p);
    // A pose as new as the readings is unchanged.
    let fresh = PoseEstimate {
        stamp_ns: 40 * ms,
        ..p
    };
    assert_eq!(e.dead_reckoned(fresh, 40 * ms), fresh);

    // Turning in place: the position stays, θ turns by 2rΔϑ/L.
    let mut e = estimator();
    feed_encoders(
        &mut e,
        &[
            (10 * ms, [0.0, 0.0]),
            (20 * ms, [0.5, -0.5]),
            (30 * ms, [1.0, -1.0]),
        ],
    );
    let q = e.dead_reckoned(p, 30 * ms);
    assert!(
        (q.x_m - 1.0).abs() < 1e-12 && (q.y_m - 2.0).abs() < 1e-12,
        "{q:?}"
    );
    assert!(
        (q.theta_rad - (0.3 + 2.0 * r / axle)).abs() < 1e-12,
        "{q:?}"
    );

    // An arc at constant wheel speeds, in many small steps: the exact circle.
    let (w_r, w_l) = (6.0, 4.0);
    let steps = 400u64;
    let readings: Vec<(u64, [f64; 2])> = (0..=steps)
        .map(|i| {
            let t = 10 * ms + i * ms;
            let s = (i * ms) as f64 * 1e-9;
            (t, [w_r * s, w_l * s])
        })
        .collect();
    let mut e = estimator();
    feed_encoders(&mut e, &readings);
    let q = e.dead_reckoned(p, 10 * ms + steps * ms);
    let t = steps as f64 * 1e-3;
    let v = r * (w_r + w_l) / 2.0;
    let w = r * (w_r - w_l) / axle;
    let th1 = 0.3 + w * t;
    let x1 = 1.0 + v / w * (th1.sin() - 0.3f64.sin());
    let y1 = 2.0 - v / w * (th1.cos() - 0.3f64.cos());
    let scale = v * t;
    assert!((q.theta_rad - th1).abs() < 1e-12);
    assert!(
        (q.x_m - x1).abs() < 1e-6 * scale && (q.y_m - y1).abs() < 1e-6 * scale,
        "{q:?} vs ({x1}, {y1})"
    );
}

#[test]
fn the_agent_state_at_a_tick_uses_the_carried_pose() {
    let mut cfg = config(PlacementMode::Onboard, TimingMode::Modeled);
    cfg.camera_max_age_s = 1.0;
    let mut c = core(cfg);
    c.on_encoders(&enc(0, 0.0, 0.0)).unwrap();
    c.on_camera_ugv(&pose(0, 0.0, 0.0, 0.0)).unwrap();
    c.on_camera_uav(&uav(0, TARGET)).unwrap();
    onboard_step(&mut c, 0, &NoClock);
    // One period later the encoders say 0.4 rad on both wheels; the camera is silent.
    c.on_encoders(&enc(TS_NS, 0.4, 0.4)).unwrap();
    let p = c.prepare(&tick(1), 0).unwrap();
    let plan = p.plan.unwrap();
    let r = DdrParams::thesis().wheel_radius_m;
    assert!(
        (plan.state[0] - 0.4 * r).abs() < 1e-12,
        "x = {}",
        plan.state[0]
    );
    assert_eq!(plan.state[1], 0.0);
}
