//! The agent's TOML: the example in deploy/config, defaults, refusals.

use atoc_agent::{AgentConfig, ClockMode, ConfigError, PlacementMode, TimingMode};

const EXAMPLE: &str = include_str!("../../deploy/config/agent.toml");

#[test]
fn the_deploy_example_parses_and_spells_out_the_defaults() {
    let cfg = AgentConfig::from_toml_str(EXAMPLE).unwrap();
    assert_eq!(cfg.policy.placement, PlacementMode::RemoteWithFallback);
    // Everything else in the example is the default, written out.
    let mut expected = AgentConfig::default();
    expected.policy.placement = PlacementMode::RemoteWithFallback;
    assert_eq!(cfg, expected);
    assert_eq!((cfg.robot.as_str(), cfg.camera.as_str()), ("r1", "*"));
    assert_eq!(cfg.camera_id().unwrap(), None);
}

#[test]
fn documented_defaults() {
    let cfg = AgentConfig::from_toml_str("").unwrap();
    assert_eq!(cfg.ts_s, 0.04);
    assert_eq!(cfg.policy.horizon, 30);
    assert_eq!(cfg.policy.placement, PlacementMode::Local);
    assert_eq!(cfg.remote_deadline_s, 0.02);
    assert_eq!(cfg.cpu_factor, 1.0);
    assert_eq!(cfg.timing, TimingMode::Measured);
    assert_eq!(cfg.clock, ClockMode::Lockstep);
    assert_eq!(cfg.camera_wait_s, 0.5);
    assert_eq!(cfg.nmpc.weights.c_d, 1.2e4);
    assert_eq!(cfg.ddr.wheel_radius_m, 0.034);
    let cfg = AgentConfig::from_toml_str(
        "robot = \"ugv-2\"\ncamera = \"cam0\"\ntiming = \"modeled\"\n[policy]\nhorizon = 100\nplacement = \"remote\"\n",
    )
    .unwrap();
    assert_eq!(cfg.robot_id().unwrap().as_str(), "ugv-2");
    assert_eq!(cfg.camera_id().unwrap().unwrap().as_str(), "cam0");
    assert_eq!(
        (cfg.policy.horizon, cfg.policy.placement),
        (100, PlacementMode::Remote)
    );
    assert_eq!(cfg.timing, TimingMode::Modeled);
    assert_eq!(
        "remote-with-fallback".parse(),
        Ok(PlacementMode::RemoteWithFallback)
    );
    assert!("elsewhere".parse::<PlacementMode>().is_err());
}

#[test]
fn bad_configs_are_refused_with_the_field_named() {
    let field = |s: &str| match AgentConfig::from_toml_str(s) {
        Err(ConfigError::Invalid { field, .. }) => field.to_string(),
        Err(ConfigError::Toml(m)) => format!("toml: {m}"),
        Err(e) => format!("{e}"),
        Ok(_) => "accepted".into(),
    };
    assert!(field("robots = \"r1\"").starts_with("toml:"));
    assert!(field("[policy]\nhorizon = 30\nwhere = \"x\"").starts_with("toml:"));
    assert!(field("[policy]\nplacement = \"cloud\"").starts_with("toml:"));
    assert_eq!(field("robot = \"a/b\""), "robot");
    assert_eq!(field("camera = \"c*\""), "camera");
    assert_eq!(field("ts_s = 0.05"), "nmpc.ts_s");
    assert_eq!(field("ts_s = 0.05\n[nmpc]\nts_s = 0.05"), "accepted");
    assert_eq!(field("[policy]\nhorizon = 0"), "policy.horizon");
    assert_eq!(field("[policy]\nhorizon = 201"), "policy.horizon");
    assert_eq!(field("remote_deadline_s = -1.0"), "remote_deadline_s");
    assert_eq!(field("cpu_factor = 0.0"), "cpu_factor");
    assert_eq!(field("camera_wait_s = nan"), "camera_wait_s");
    assert_eq!(field("delay_smoothing = 1.5"), "delay_smoothing");
    assert_eq!(
        field("[modeled]\ntransport_s = -1e-6"),
        "modeled.transport_s"
    );
    // [ddr] is all or nothing (DdrParams has no per-field defaults).
    assert!(field("[ddr]\nwheel_radius_m = 0.034").starts_with("toml:"));
    let flat = EXAMPLE.replace("wheel_radius_m = 0.034", "wheel_radius_m = 0.0");
    assert_eq!(field(&flat), "ddr");
    assert!(matches!(
        AgentConfig::from_toml_str("[observer]\nstep_s = 1.0"),
        Err(ConfigError::Observer(_))
    ));
    assert!(matches!(
        AgentConfig::from_toml_str("[nmpc]\nmax_iterations = 0"),
        Err(ConfigError::Nmpc(_))
    ));
}
