//! The camera on the bus: a fake world (truth at 100 Hz, a clock tick every 40 ms) against
//! the estimates published on each tick, stamped t_k, extrapolated from the frame time to t_k
//! and close to the truth at t_k with a noise-free detector. First through the
//! [`CameraFeed`] directly, then through `run` on an in-process Zenoh session, in lockstep.

use std::time::Duration;

use atoc_bus::{Bus, ZenohArgs};
use atoc_compute_node::camera::CameraConfig;
use atoc_compute_node::{CameraFeed, ComputeNodeConfig, run};
use atoc_protocol::{
    CameraUav, CameraUgv, ClockTick, Id, Keys, Message, TruthUav, TruthUgv, WireFormat,
};
use tokio::sync::watch;

const TRUTH_NS: u64 = 10_000_000; // 100 Hz
const TICK_NS: u64 = 40_000_000; // Ts = 0.04 s

/// The UAV flies a straight line at 1.5 m/s, heading 0.6 rad, 2 m up (yaw unrelated).
const UAV_V: f64 = 1.5;
const UAV_HEADING: f64 = 0.6;

fn uav_at(t: f64) -> TruthUav {
    let (s, c) = UAV_HEADING.sin_cos();
    TruthUav {
        stamp_ns: (t * 1e9).round() as u64,
        position_m: [-2.0 + UAV_V * c * t, -1.0 + UAV_V * s * t, 2.0],
        attitude_rad: [0.01, -0.02, 0.3 * t],
        velocity_mps: [UAV_V * c, UAV_V * s, 0.0],
        body_rate_radps: [0.0, 0.0, 0.3],
    }
}

/// Robot `r1` drives a circle (v = 0.3 m/s, ω = 0.4 rad/s), `r2` a straight line.
fn ugv_pose(robot: &str, t: f64) -> ([f64; 3], [f64; 2]) {
    match robot {
        "r1" => {
            let (v, w, th0) = (0.3, 0.4, 1.0_f64);
            let th = th0 + w * t;
            let x = 0.5 + v / w * (th.sin() - th0.sin());
            let y = 0.2 - v / w * (th.cos() - th0.cos());
            ([x, y, th], [v * th.cos(), v * th.sin()])
        }
        _ => {
            let (v, th) = (0.2, -2.0_f64);
            let (s, c) = th.sin_cos();
            ([1.0 + v * c * t, 1.0 + v * s * t, th], [v * c, v * s])
        }
    }
}

const ROBOTS: [&str; 2] = ["r1", "r2"];

fn ugv_at(robot: &str, t: f64) -> TruthUgv {
    let (p, _) = ugv_pose(robot, t);
    TruthUgv {
        stamp_ns: (t * 1e9).round() as u64,
        robot: Id::new(robot).unwrap(),
        state: [p[0], p[1], p[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    }
}

/// What world-sim publishes at truth step `i`: truth, then (every 4th) the tick.
fn world_step(i: u64) -> Vec<Message> {
    let t = (i * TRUTH_NS) as f64 * 1e-9;
    let mut out = vec![Message::from(uav_at(t))];
    out.extend(ROBOTS.iter().map(|r| Message::from(ugv_at(r, t))));
    if (i * TRUTH_NS).is_multiple_of(TICK_NS) {
        out.push(Message::from(ClockTick {
            stamp_ns: i * TRUTH_NS,
            step: i * TRUTH_NS / TICK_NS,
            period_ns: TICK_NS,
        }));
    }
    out
}

fn noiseless() -> CameraConfig {
    let mut c = CameraConfig::default();
    c.detector.position_std_m = [0.0; 3];
    c.detector.orientation_std_rad = 0.0;
    c
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

/// Largest errors of the estimates of one tick against the truth at t_k.
#[derive(Debug, Default, Clone, Copy)]
struct Errors {
    /// Ticks with the target flagged invalid.
    invalid: u32,
    uav_pos_m: f64,
    uav_theta_rad: f64,
    uav_v_mps: f64,
    ugv_pos_m: f64,
    ugv_theta_rad: f64,
    ugv_vel_mps: f64,
}

impl Errors {
    fn max(self, o: Errors) -> Errors {
        Errors {
            invalid: self.invalid + o.invalid,
            uav_pos_m: self.uav_pos_m.max(o.uav_pos_m),
            uav_theta_rad: self.uav_theta_rad.max(o.uav_theta_rad),
            uav_v_mps: self.uav_v_mps.max(o.uav_v_mps),
            ugv_pos_m: self.ugv_pos_m.max(o.ugv_pos_m),
            ugv_theta_rad: self.ugv_theta_rad.max(o.ugv_theta_rad),
            ugv_vel_mps: self.ugv_vel_mps.max(o.ugv_vel_mps),
        }
    }
}

/// Checks one tick's estimates (stamps, ids, all robots present) and returns their errors.
fn check_tick(tk: u64, out: &[Message]) -> Errors {
    let t = tk as f64 * 1e-9;
    assert_eq!(out.len(), 1 + ROBOTS.len(), "tick {t}: {out:?}");
    let Message::CameraUav(uav) = &out[0] else {
        panic!("target first: {out:?}")
    };
    assert_eq!((uav.stamp_ns, uav.cam.as_str()), (tk, "cam0"));
    let truth = uav_at(t);
    let mut e = Errors {
        invalid: u32::from(!uav.valid),
        uav_pos_m: (uav.x_m - truth.position_m[0])
            .hypot(uav.y_m - truth.position_m[1])
            .max((uav.z_m - 2.0).abs()),
        uav_theta_rad: wrap(uav.theta_rad - UAV_HEADING).abs(),
        uav_v_mps: (uav.v_mps - UAV_V).abs(),
        ..Errors::default()
    };
    for (msg, robot) in out[1..].iter().zip(ROBOTS) {
        let Message::CameraUgv(g) = msg else {
            panic!("{msg:?}")
        };
        assert_eq!((g.stamp_ns, g.robot.as_str()), (tk, robot));
        let (p, v) = ugv_pose(robot, t);
        e.ugv_pos_m = e.ugv_pos_m.max((g.x_m - p[0]).hypot(g.y_m - p[1]));
        e.ugv_theta_rad = e.ugv_theta_rad.max(wrap(g.theta_rad - p[2]).abs());
        e.ugv_vel_mps = e.ugv_vel_mps.max((g.vx_mps - v[0]).hypot(g.vy_mps - v[1]));
    }
    e
}

/// Runs the fake world for `steps` truth samples through a feed; returns the tick outputs.
fn feed_run(cfg: CameraConfig, steps: u64) -> (CameraFeed, Vec<(u64, Vec<Message>)>) {
    let mut feed = CameraFeed::new(cfg, Id::new("cam0").unwrap(), 3).unwrap();
    let mut ticks = Vec::new();
    for i in 0..steps {
        for m in world_step(i) {
            let out = feed.handle(&m);
            if let Message::ClockTick(t) = &m {
                ticks.push((t.stamp_ns, out));
            } else {
                assert!(out.is_empty());
            }
        }
    }
    (feed, ticks)
}

// Tolerances: the un-extrapolated error would be v·Δ with Δ up to 20 ms between the last frame
// (30 Hz on the 10 ms truth grid) and the tick: 30 mm for the UAV, 6 mm for the robots. The
// noise-free filters on motions they model exactly (constant velocity, constant-(v, ω) arc)
// are far closer once settled.
const UAV_POS_TOL_M: f64 = 1e-3;
const UGV_POS_TOL_M: f64 = 5e-4;

#[test]
fn estimates_on_every_tick_extrapolated_to_the_tick() {
    let steps = 400; // 4 s
    let (feed, ticks) = feed_run(noiseless(), steps);
    assert_eq!(ticks.len(), 100);
    // 30 Hz on 4 s of truth: a frame every 33.3 ms on average.
    let frames = feed.estimator().stats().frames;
    assert!((119..=121).contains(&frames), "{frames} frames");
    let mut worst = Errors::default();
    for (tk, out) in &ticks {
        let e = check_tick(*tk, out);
        if *tk >= 1_500_000_000 {
            worst = worst.max(e);
        }
    }
    println!("{worst:?}");
    assert_eq!(worst.invalid, 0, "valid once settled");
    assert!(worst.uav_pos_m < UAV_POS_TOL_M, "{worst:?}");
    assert!(
        worst.uav_theta_rad < 1e-3 && worst.uav_v_mps < 5e-3,
        "{worst:?}"
    );
    assert!(worst.ugv_pos_m < UGV_POS_TOL_M, "{worst:?}");
    assert!(
        worst.ugv_theta_rad < 5e-3 && worst.ugv_vel_mps < 5e-3,
        "{worst:?}"
    );
    let r = feed.report();
    assert_eq!((r.ticks, r.uav_estimates, r.ugv_estimates), (100, 100, 200));
    assert_eq!(
        (r.out_of_order, r.frame_errors, r.ticks_without_estimate),
        (0, 0, 0)
    );
}

#[test]
fn with_latency_nothing_before_the_first_measurement_then_extrapolated() {
    let mut cfg = noiseless();
    cfg.detector.latency_s = 0.1;
    let (_, ticks) = feed_run(cfg, 400);
    // The frame at 0 is available at 0.1 s: the first tick at or after it is 0.12 s.
    for (tk, out) in &ticks {
        if *tk < 120_000_000 {
            assert!(out.is_empty(), "tick {tk}: {out:?}");
        } else {
            assert_eq!(out.len(), 3, "tick {tk}");
        }
    }
    let mut worst = Errors::default();
    for (tk, out) in ticks.iter().filter(|(tk, _)| *tk >= 1_500_000_000) {
        worst = worst.max(check_tick(*tk, out));
    }
    println!("{worst:?}");
    // Δ is now 100–130 ms: without extrapolation the UAV would be 15–20 cm off.
    assert_eq!(worst.invalid, 0, "valid once settled");
    assert!(worst.uav_pos_m < 2.0 * UAV_POS_TOL_M, "{worst:?}");
    assert!(worst.ugv_pos_m < 2.0 * UGV_POS_TOL_M, "{worst:?}");
}

#[test]
fn a_stale_target_is_flagged_invalid_and_stale_robots_are_withheld() {
    let mut feed = CameraFeed::new(noiseless(), Id::new("cam0").unwrap(), 0).unwrap();
    for i in 0..100 {
        for m in world_step(i) {
            feed.handle(&m);
        }
    }
    // No truth for 1 s (> latency + max_gap_s = 0.5 s), ticks go on.
    let tick = ClockTick {
        stamp_ns: 2_000_000_000,
        step: 50,
        period_ns: TICK_NS,
    };
    let out = feed.on_tick(&tick);
    let Message::CameraUav(uav) = &out[0] else {
        panic!("{out:?}")
    };
    assert_eq!(uav.stamp_ns, 2_000_000_000);
    assert!(!uav.valid);
    assert!(uav.x_m.is_finite());
    // The robots' estimates have no validity flag: past the hold time they are withheld.
    assert_eq!(out.len(), 1, "only the target: {out:?}");
    assert_eq!(feed.report().ugv_withheld, ROBOTS.len() as u64);
    // Within the hold time they are published, extrapolated.
    let recent = ClockTick {
        stamp_ns: 1_300_000_000,
        step: 32,
        period_ns: TICK_NS,
    };
    let mut feed = CameraFeed::new(noiseless(), Id::new("cam0").unwrap(), 0).unwrap();
    for i in 0..100 {
        for m in world_step(i) {
            feed.handle(&m);
        }
    }
    assert_eq!(feed.on_tick(&recent).len(), 1 + ROBOTS.len());
    assert_eq!(feed.report().ugv_withheld, 0);
}

async fn within<F: std::future::Future>(what: &'static str, f: F) -> F::Output {
    tokio::time::timeout(Duration::from_secs(20), f)
        .await
        .unwrap_or_else(|_| panic!("timed out: {what}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_zenoh_in_lockstep() {
    let zcfg = ZenohArgs::in_process().to_zenoh_config().unwrap();
    let session = within("open", atoc_bus::open(zcfg)).await.unwrap();
    let keys = Keys::new("cam1").unwrap();
    let bus = Bus::new(session, keys.clone(), WireFormat::Postcard);
    let mut estimates = within("subscribe", bus.subscribe(&keys.camera_all()))
        .await
        .unwrap();
    let cfg = ComputeNodeConfig {
        camera: noiseless(),
        enable_pool: false,
        ..ComputeNodeConfig::default()
    };
    let (stop, rx) = watch::channel(false);
    let node = tokio::spawn(run(bus.clone(), cfg, rx));
    let publish = |m: Message| {
        let key = match &m {
            Message::TruthUav(_) => keys.truth_uav(),
            Message::TruthUgv(g) => keys.truth_ugv(&g.robot),
            _ => keys.clock(),
        };
        let bus = bus.clone();
        async move { within("put", bus.put(&key, m)).await.unwrap() }
    };
    // Until the node's subscriptions exist, steps are lost, and one subscription may start
    // before another (a tick admitted without its truth refuses that truth as stale, and a
    // repeated tick as out of order): go on stepping until estimates come.
    let mut next = 0;
    within("the first estimates", async {
        loop {
            for m in world_step(next) {
                publish(m).await;
            }
            next += 1;
            if estimates
                .recv_timeout(Duration::from_millis(200))
                .await
                .is_some()
            {
                break;
            }
        }
    })
    .await;
    let warm_up_ns = (next - 1) * TRUTH_NS;
    let ticks = 60; // 2.4 s
    let mut worst = Errors::default();
    let mut stale = 0;
    for i in next..next + ticks * (TICK_NS / TRUTH_NS) {
        for m in world_step(i) {
            let tick = match &m {
                Message::ClockTick(t) => Some(t.stamp_ns),
                _ => None,
            };
            publish(m).await;
            let Some(tk) = tick else { continue };
            // Lockstep, as the agent: wait for the three estimates stamped t_k.
            let mut got = Vec::new();
            while got.len() < 3 {
                let r = within("estimates", estimates.recv()).await.unwrap();
                if r.msg.stamp_ns() == Some(tk) {
                    got.push(r.msg);
                } else {
                    let late = r.msg.stamp_ns().is_some_and(|t| t <= warm_up_ns);
                    assert!(late, "only warm-up estimates come late: {:?}", r.msg);
                    stale += 1;
                }
            }
            let e = check_tick(tk, &got);
            if tk >= 1_500_000_000 {
                worst = worst.max(e);
            }
            assert!(matches!(&got[0], Message::CameraUav(CameraUav { .. })));
            assert!(matches!(&got[1], Message::CameraUgv(CameraUgv { .. })));
        }
    }
    println!("{worst:?}, {stale} late warm-up estimates");
    assert_eq!(worst.invalid, 0, "valid once settled");
    assert!(worst.uav_pos_m < UAV_POS_TOL_M, "{worst:?}");
    assert!(worst.ugv_pos_m < UGV_POS_TOL_M, "{worst:?}");
    stop.send(true).unwrap();
    let report = within("stop", node).await.unwrap().unwrap();
    let cam = report.camera.expect("camera report");
    assert!(cam.ticks > ticks && cam.uav_estimates > ticks, "{cam:?}");
    assert_eq!(cam.frame_errors, 0);
    assert!(report.pool.is_none());
}
