//! The agent's TOML: the example in deploy/config, defaults, refusals; the command line's
//! overrides over it.

use atoc_agent::{
    AgentConfig, AgentError, AgentOverrides, ConfigError, PlacementMode, PolicyKind,
    PolicyOverrides, TimingMode,
};
use atoc_bus::{ConfigFileError, ServiceArgs, ZenohArgs};
use atoc_protocol::{ClockMode, WireFormat};
use clap::Parser;

const EXAMPLE: &str = include_str!("../../../deploy/config/agent.toml");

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
    assert_eq!(cfg.policy.placement, PlacementMode::Onboard);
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
        Err(ConfigError::Value(v)) => v.field,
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

fn service_args(config: Option<std::path::PathBuf>) -> ServiceArgs {
    ServiceArgs {
        config,
        zenoh: ZenohArgs::default(),
        world: None,
        format: WireFormat::Postcard,
    }
}

/// A file of this test process, removed when dropped.
struct TempFile(std::path::PathBuf);

impl TempFile {
    fn new(name: &str, text: &str) -> Self {
        let path = std::env::temp_dir().join(format!("atoc-agent-{}-{name}", std::process::id()));
        std::fs::write(&path, text).unwrap();
        Self(path)
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

#[test]
fn the_command_line_overrides_the_file_and_the_result_is_checked() {
    let file = TempFile::new(
        "overrides.toml",
        "robot = \"r7\"\n[policy]\nhorizon = 60\nplacement = \"remote\"\n",
    );
    let args = service_args(Some(file.0.clone()));
    // The file alone.
    let cfg = AgentConfig::resolve(&args, &AgentOverrides::default()).unwrap();
    assert_eq!(
        (cfg.robot.as_str(), cfg.policy.horizon, cfg.policy.placement),
        ("r7", 60, PlacementMode::Remote)
    );
    // Overrides win over it; what they leave alone stays the file's.
    let overrides = AgentOverrides {
        clock: None,
        robot: Some("ugv-9".into()),
        policy: PolicyOverrides {
            placement: None,
            horizon: Some(20),
        },
    };
    let cfg = AgentConfig::resolve(&args, &overrides).unwrap();
    assert_eq!(
        (cfg.robot.as_str(), cfg.policy.horizon, cfg.policy.placement),
        ("ugv-9", 20, PlacementMode::Remote)
    );
    // Without a file: the built-in system file's [agent] with [system], overridden.
    let overrides = AgentOverrides {
        clock: Some(atoc_protocol::ClockMode::Realtime),
        policy: PolicyOverrides {
            placement: Some(PlacementMode::RemoteWithFallback),
            ..PolicyOverrides::default()
        },
        ..AgentOverrides::default()
    };
    let cfg = AgentConfig::resolve(&service_args(None), &overrides).unwrap();
    let (mut expected, _): (AgentConfig, _) =
        atoc_bus::system::load_service(None, "agent", atoc_bus::system::AGENT).unwrap();
    assert_eq!(
        expected.nmpc.weights.r_right, 0.1,
        "the system file's problem"
    );
    assert_eq!(expected.cpu_factor, 5.0, "the system file's robot");
    assert_eq!(
        expected.policy.kind,
        PolicyKind::Allocator,
        "the system file's policy"
    );
    expected.policy.placement = PlacementMode::RemoteWithFallback;
    // A placement on the command line is the fixed policy's.
    expected.policy.kind = PolicyKind::Fixed;
    expected.clock = atoc_protocol::ClockMode::Realtime;
    assert_eq!(cfg, expected);
    // An override the config refuses is refused with its field named.
    for bad in [0, 201] {
        let overrides = AgentOverrides {
            clock: None,
            policy: PolicyOverrides {
                horizon: Some(bad),
                ..PolicyOverrides::default()
            },
            ..AgentOverrides::default()
        };
        let err = AgentConfig::resolve(&args, &overrides).unwrap_err();
        assert!(
            matches!(
                err,
                AgentError::Config(ConfigError::Invalid {
                    field: "policy.horizon",
                    ..
                })
            ),
            "{err}"
        );
    }
    let overrides = AgentOverrides {
        clock: None,
        robot: Some("a/b".into()),
        ..AgentOverrides::default()
    };
    assert!(matches!(
        AgentConfig::resolve(&args, &overrides),
        Err(AgentError::Config(ConfigError::Invalid {
            field: "robot",
            ..
        }))
    ));
}

#[test]
fn a_missing_or_malformed_config_file_is_refused() {
    let missing = std::env::temp_dir().join("atoc-agent-no-such-config.toml");
    let err =
        AgentConfig::resolve(&service_args(Some(missing)), &AgentOverrides::default()).unwrap_err();
    assert!(
        matches!(err, AgentError::ConfigFile(ConfigFileError::Read { .. })),
        "{err}"
    );
    let file = TempFile::new("malformed.toml", "robots = \"r1\"\n");
    let err = AgentConfig::resolve(
        &service_args(Some(file.0.clone())),
        &AgentOverrides::default(),
    )
    .unwrap_err();
    assert!(
        matches!(err, AgentError::ConfigFile(ConfigFileError::Parse { .. })),
        "{err}"
    );
}

#[test]
fn the_override_flags_parse() {
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        overrides: AgentOverrides,
    }
    let o = Cli::try_parse_from([
        "agent",
        "--robot",
        "r2",
        "--placement",
        "remote-with-fallback",
        "--horizon",
        "60",
    ])
    .unwrap()
    .overrides;
    assert_eq!(
        (o.robot.as_deref(), o.policy.placement, o.policy.horizon),
        (
            Some("r2"),
            Some(PlacementMode::RemoteWithFallback),
            Some(60)
        )
    );
    let o = Cli::try_parse_from(["agent", "--placement", "local"])
        .unwrap()
        .overrides;
    assert_eq!(o.policy.placement, Some(PlacementMode::Onboard));
    assert!(Cli::try_parse_from(["agent", "--placement", "cloud"]).is_err());
}
