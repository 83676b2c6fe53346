//! What world-sim adds around the world: the chase scored from the truth it publishes, the
//! robots' command watchdog, and robots taken from the live agents.

use std::collections::BTreeSet;
use std::time::Duration;

use atoc_bus::ZenohArgs;
use atoc_protocol::{Id, Message, Role};
use atoc_world_sim::service::WorldSimConfig;
use atoc_world_sim::{ChaseMetrics, ScoreConfig};

use crate::service::{
    MS, ROBOT, bus, cli, config, drain, finish, observe, open, resolve, spawn_sim, start_agent,
    truth_ugvs, within,
};

fn forward_until_step_19(k: u64) -> Option<([f64; 2], u64)> {
    (k < 20).then_some(([5.0, 5.0], 2 * MS))
}

/// Wheel speeds (ω_r, ω_l) at the end of a run whose agent goes silent after step 19.
async fn silent_agent_run(world: &str, command_timeout_s: f64) -> ([f64; 2], u64) {
    let s = open(ZenohArgs::in_process()).await;
    let b = bus(&s, world);
    let mut inbox = observe(&b).await;
    let cfg = WorldSimConfig {
        command_timeout_s,
        lockstep_timeout_s: 0.02, // the silent periods: do not wait long
        ..config(world, 2.0)
    };
    let agent = start_agent(bus(&s, world), 50, Duration::ZERO, forward_until_step_19).await;
    let (h, _stop) = spawn_sim(b, cfg);
    let report = finish(h).await;
    within("agent", agent).await.unwrap();
    let truth = truth_ugvs(&drain(&mut inbox).await);
    let last = &truth.last().unwrap().state;
    s.close().await.unwrap();
    ([last[4], last[7]], report.watchdog_stops[ROBOT])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_watchdog_brings_a_robot_left_without_commands_to_rest() {
    // Commands at 5 rad/s until t = 0.76 s, then none until t = 2 s.
    let (with, stops) = silent_agent_run("dog-on", 0.2).await;
    assert_eq!(
        stops, 1,
        "tripped once, at the first tick 0.2 s after the last command"
    );
    assert!(
        with[0].abs() < 1.0 && with[1].abs() < 1.0,
        "wheels at rest ~1 s after the trip: {with:?}"
    );
    let (without, stops) = silent_agent_run("dog-off", 0.0).await;
    assert_eq!(stops, 0);
    assert!(
        without[0] > 4.0 && without[1] > 4.0,
        "without the watchdog the last command drives on: {without:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_report_scores_every_truth_sample_as_an_observer_would() {
    let s = open(ZenohArgs::in_process()).await;
    let world = "score";
    let b = bus(&s, world);
    let keys = b.keys().clone();
    let mut inbox = within(
        "subscribe",
        b.subscribe_all(&[&keys.truth_uav(), &keys.truth_ugv_all()]),
    )
    .await
    .unwrap();
    let score = ScoreConfig {
        transient_s: 0.2,
        heading_min_speed_mps: 0.05,
    };
    let cfg = WorldSimConfig {
        score,
        ..config(world, 1.0)
    };
    let agent = start_agent(bus(&s, world), 25, Duration::ZERO, |_| {
        Some(([4.0, 2.0], 3 * MS))
    })
    .await;
    let (h, _stop) = spawn_sim(b, cfg);
    let report = finish(h).await;
    within("agent", agent).await.unwrap();

    // The same figures from the published truth, paired by stamp.
    let mut observer = ChaseMetrics::from_config(&score);
    let mut uav = None;
    for (_, m) in drain(&mut inbox).await {
        match m {
            Message::TruthUav(u) => uav = Some(u),
            Message::TruthUgv(g) => {
                let u = uav.as_ref().filter(|u| u.stamp_ns == g.stamp_ns).unwrap();
                let (p, v) = (u.position_m, u.velocity_mps);
                observer.add(
                    g.stamp_ns as f64 * 1e-9,
                    [p[0], p[1]],
                    [v[0], v[1]],
                    [g.state[0], g.state[1], g.state[2]],
                );
            }
            _ => {}
        }
    }
    let expected = observer.score();
    let got = &report.scores[ROBOT];
    assert!(got.samples > 50, "{got:?}");
    assert_eq!(got.samples, expected.samples);
    assert_eq!(got.heading_samples, expected.heading_samples);
    for (a, b) in [
        (got.position_error_rms_m, expected.position_error_rms_m),
        (got.position_error_max_m, expected.position_error_max_m),
        (got.heading_error_rms_rad, expected.heading_error_rms_rad),
    ] {
        // NaN for both when nothing was scored (the heading of a target that does not move).
        let same = (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12 * b.abs().max(1.0);
        assert!(same, "{a} vs {b}");
    }
    assert_eq!(report.position_error_rms_m(), got.position_error_rms_m);
    s.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn auto_robots_simulates_each_live_agent() {
    let s = open(ZenohArgs::in_process()).await;
    let world = "auto";
    let b = bus(&s, world);
    let mut tokens = Vec::new();
    for (role, id) in [
        (Role::Agent, "ugv7"),
        (Role::Agent, "ugv3"),
        (Role::ComputeNode, "node0"),
    ] {
        let id = Id::new(id).unwrap();
        tokens.push(within("token", b.declare_alive(role, &id)).await.unwrap());
    }
    let cfg = WorldSimConfig {
        auto_robots: true,
        startup_wait_s: 10.0,
        lockstep_timeout_s: 0.02,
        ..config(world, 0.12)
    };
    let (h, _stop) = spawn_sim(b.clone(), cfg.clone());
    let report = finish(h).await;
    let robots: BTreeSet<&str> = report.missed_deadlines.keys().map(String::as_str).collect();
    assert_eq!(robots, BTreeSet::from(["ugv3", "ugv7"]));
    assert!(
        report.startup_wall_s >= 1.9,
        "waited for the agents to settle: {}",
        report.startup_wall_s
    );

    // With no agent at all it says so instead of simulating nobody.
    drop(tokens);
    let cfg = WorldSimConfig {
        startup_wait_s: 0.3,
        ..config("auto-empty", 0.12)
    };
    let cfg = WorldSimConfig {
        auto_robots: true,
        ..cfg
    };
    let (h, _stop) = spawn_sim(bus(&s, "auto-empty"), cfg);
    let err = within("the sim", h).await.unwrap().unwrap_err();
    assert!(err.to_string().contains("no agent live"), "{err}");
    s.close().await.unwrap();
}

#[test]
fn robots_from_the_command_line() {
    let cfg = resolve(&cli(&["--robots", "auto"])).unwrap();
    assert!(cfg.auto_robots);
    let cfg = resolve(&cli(&["--robots", "ugv0, ugv1,ugv2"])).unwrap();
    assert!(!cfg.auto_robots);
    let ids: Vec<&str> = cfg.world.robots.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids, ["ugv0", "ugv1", "ugv2"]);
    let default = resolve(&cli(&[])).unwrap();
    assert_eq!(cfg.world.robots[2].scale, default.world.robots[0].scale);
    assert_eq!(default.world.robots.len(), 1);
}
