//! Placement from the measured link: per-node transport estimates, the injected link delay,
//! the CPU profiles.

use atoc_agent::config::TimingMode;
use atoc_agent::{AgentConfig, CpuProfile, DelayEstimator, LinkDelay, TimingModel};
use atoc_protocol::{Horizon, Id};

fn id(s: &str) -> Id {
    Id::new(s).unwrap()
}

#[test]
fn link_estimates_are_an_ewma_per_live_node() {
    let cfg = AgentConfig {
        delay_smoothing: 0.5,
        ..AgentConfig::default()
    };
    let prior = cfg.modeled.transport_s;
    let mut d = DelayEstimator::new(&cfg);
    assert_eq!(d.best_link_s(), None, "no live node");
    d.set_live(&[id("a"), id("b")]);
    assert_eq!(d.best_link_s(), Some(prior), "the prior before any sample");
    d.record_link(&id("a"), 0.004);
    d.record_link(&id("a"), 0.002);
    // First sample as is, then (1 − α)·0.004 + α·0.002.
    assert!((d.link_s(&id("a")) - 0.003).abs() < 1e-15);
    d.record_link(&id("b"), 0.001);
    assert_eq!(d.best_link_s(), Some(0.001));
    assert_eq!(d.fastest_live(), Some(&id("b")));
    // b leaves: the best live link is a's.
    d.set_live(&[id("a")]);
    assert!((d.best_link_s().unwrap() - 0.003).abs() < 1e-15);
    // Non-finite or negative samples are ignored.
    d.record_link(&id("a"), f64::NAN);
    d.record_link(&id("a"), -1.0);
    assert!((d.link_s(&id("a")) - 0.003).abs() < 1e-15);
}

#[test]
fn a_late_reply_sets_the_link_estimate_at_once_and_a_fast_one_brings_it_down_gradually() {
    let cfg = AgentConfig::default();
    let alpha = cfg.delay_smoothing;
    let mut d = DelayEstimator::new(&cfg);
    d.set_live(&[id("a")]);
    d.record_link(&id("a"), 0.001);
    // Late: at least the late transport at once (an EWMA step would give 1 ms + α·29 ms).
    d.record_link_late(&id("a"), 0.030);
    assert_eq!(d.link_s(&id("a")), 0.030);
    // A late sample below the estimate is folded like any other.
    d.record_link_late(&id("a"), 0.020);
    let folded = (1.0 - alpha) * 0.030 + alpha * 0.020;
    assert!((d.link_s(&id("a")) - folded).abs() < 1e-15);
    // Replies in time fold it back down, one EWMA step each.
    d.record_link(&id("a"), 0.001);
    let down = (1.0 - alpha) * folded + alpha * 0.001;
    assert!((d.link_s(&id("a")) - down).abs() < 1e-15);
    // The first sample of a node, late, is taken as is; NaN is ignored.
    d.record_link_late(&id("b"), 0.025);
    d.record_link_late(&id("b"), f64::NAN);
    assert_eq!(d.link_s(&id("b")), 0.025);
}

#[test]
fn the_injected_delay_is_a_step_schedule_in_simulated_time() {
    let l = LinkDelay {
        schedule: vec![[1.0, 0.01], [2.5, 0.03]],
    };
    l.validate().unwrap();
    let at = |s: f64| l.extra_s_at((s * 1e9) as u64);
    assert_eq!(at(0.0), 0.0);
    assert_eq!(at(0.999), 0.0);
    assert_eq!(at(1.0), 0.01);
    assert_eq!(at(2.4), 0.01);
    assert_eq!(at(2.5), 0.03);
    assert_eq!(at(100.0), 0.03);
    for bad in [
        vec![[1.0, 0.01], [1.0, 0.02]],
        vec![[0.0, -0.01]],
        vec![[f64::NAN, 0.0]],
    ] {
        assert!(LinkDelay { schedule: bad }.validate().is_err());
    }
    // Modeled timing adds it to the transport; measured timing has waited it for real.
    let mut t = TimingModel::new(&AgentConfig {
        timing: TimingMode::Modeled,
        ..AgentConfig::default()
    });
    let h = Horizon::new(30).unwrap();
    let base = t.remote_s(0.0, 0.0, h, 3);
    t.link_extra_s = 0.03;
    assert!((t.remote_s(0.0, 0.0, h, 3) - base - 0.03).abs() < 1e-15);
    t.mode = TimingMode::Measured;
    assert_eq!(t.remote_s(0.05, 0.001, h, 3), 0.05);
}

#[test]
fn a_cpu_profile_sets_the_cpu_factor_and_refuses_a_contradiction() {
    let cfg = AgentConfig::from_toml_str("cpu_profile = \"slow-sbc\"").unwrap();
    assert_eq!(cfg.cpu_factor, CpuProfile::SlowSbc.cpu_factor());
    // Its offload penalty too, as `--cpu-profile` sets it; one the file sets is kept.
    assert_eq!(
        cfg.policy.allocator.weights.c_ext,
        CpuProfile::SlowSbc.c_ext()
    );
    let own = AgentConfig::from_toml_str(
        "cpu_profile = \"slow-sbc\"\n[policy.allocator.weights]\nc_ext = 40.0",
    )
    .unwrap();
    assert_eq!(own.policy.allocator.weights.c_ext, 40.0);
    // The command line's profile overrides both, the file's own c_ext too.
    let mut overridden = own.clone();
    overridden.set_cpu_profile(CpuProfile::Pi4);
    assert_eq!(overridden.cpu_profile, Some(CpuProfile::Pi4));
    assert_eq!(overridden.cpu_factor, CpuProfile::Pi4.cpu_factor());
    assert_eq!(
        overridden.policy.allocator.weights.c_ext,
        CpuProfile::Pi4.c_ext()
    );
    let same = format!(
        "cpu_profile = \"pi4\"\ncpu_factor = {:?}",
        CpuProfile::Pi4.cpu_factor()
    );
    assert_eq!(AgentConfig::from_toml_str(&same).unwrap().cpu_factor, 5.0);
    let err = AgentConfig::from_toml_str("cpu_profile = \"pi4\"\ncpu_factor = 7.0").unwrap_err();
    assert!(err.to_string().contains("cpu_profile"), "{err}");
    assert!(AgentConfig::from_toml_str("cpu_profile = \"cray\"").is_err());
    let err = AgentConfig::from_toml_str("[link_delay]\nschedule = [[0.0, -1.0]]").unwrap_err();
    assert!(err.to_string().contains("link_delay"), "{err}");
}
