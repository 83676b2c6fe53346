//! The service configuration: TOML with defaults, unknown fields refused, bad values refused
//! with the field named; `run` refuses a bad configuration before touching the bus.

use atoc_bus::{Bus, ZenohArgs};
use atoc_compute_node::{ComputeNodeConfig, ConfigError, ServiceError, run};
use atoc_protocol::{Keys, WireFormat};

#[test]
fn defaults_and_a_round_trip() {
    let d = ComputeNodeConfig::from_toml_str("").unwrap();
    assert_eq!(d, ComputeNodeConfig::default());
    assert_eq!((d.node.as_str(), d.camera_id.as_str()), ("node0", "cam0"));
    assert_eq!((d.queue_capacity, d.load_rate_hz, d.seed), (8, 10.0, 0));
    assert!(d.enable_camera && d.enable_pool && d.workers.is_none());
    assert!(d.worker_count() >= 1);

    let text = r#"
        node = "gpu-1"
        camera_id = "top"
        workers = 3
        queue_capacity = 2
        load_rate_hz = 20.0
        enable_camera = false
        seed = 9
        [camera]
        rate_hz = 60.0
        [nmpc]
        max_horizon = 100
        max_time_s = 0.02
        [nmpc.weights]
        c_d = 1000.0
    "#;
    let c = ComputeNodeConfig::from_toml_str(text).unwrap();
    assert_eq!((c.node.as_str(), c.camera_id.as_str()), ("gpu-1", "top"));
    assert_eq!(
        (c.workers, c.worker_count(), c.queue_capacity),
        (Some(3), 3, 2)
    );
    assert!(!c.enable_camera && c.enable_pool);
    assert_eq!(c.camera.rate_hz, 60.0);
    assert_eq!((c.nmpc.max_horizon, c.nmpc.max_time_s), (100, Some(0.02)));
    assert_eq!(c.nmpc.weights.c_d, 1000.0);
    let back = ComputeNodeConfig::from_toml_str(&toml::to_string(&c).unwrap()).unwrap();
    assert_eq!(back, c);
}

#[test]
fn the_shipped_deploy_config_parses() {
    let text = include_str!("../../../deploy/config/compute-node.toml");
    let c = ComputeNodeConfig::from_toml_str(text).unwrap();
    c.validate().unwrap();
    // It says its values are the defaults unless noted: the camera's are.
    let d = atoc_compute_node::camera::CameraConfig::default();
    assert_eq!(
        (
            &c.camera.world_from_camera,
            &c.camera.detector,
            c.camera.kind
        ),
        (&d.world_from_camera, &d.detector, d.kind)
    );
}

#[test]
fn the_system_files_camera_model_is_the_shipped_calibration_of_the_rendered_camera() {
    use atoc_compute_node::camera::calibration::{CalibrationFile, SHIPPED};
    let (system, _): (ComputeNodeConfig, _) =
        atoc_bus::system::load_service(None, "compute_node", atoc_bus::system::COMPUTE_NODE)
            .unwrap();
    let cal = CalibrationFile::from_toml_str(SHIPPED).unwrap();
    assert!(cal.matches(&system.camera), "calibrated for another camera");
    assert_eq!(
        system.camera.detector,
        atoc_compute_node::camera::DetectorConfig {
            latency_s: system.camera.detector.latency_s,
            ..cal.detector
        }
    );
}

#[test]
fn bad_values_name_their_field() {
    let cases = [
        ("workers = 0", "workers"),
        ("queue_capacity = 0", "queue_capacity"),
        ("load_rate_hz = 0.0", "load_rate_hz"),
        ("load_rate_hz = nan", "load_rate_hz"),
        ("load_rate_hz = inf", "load_rate_hz"),
        (
            "[ddr]\nwheel_radius_m = -1.0\naxle_length_m = 0.1\n[ddr.right]\nresistance_ohm = 2.0\ninductance_h = 0.03\nmotor_constant = 0.5\nfriction = 0.0\ninertia_kg_m2 = 0.01\nkp = 0.1\nki = 2.0\n[ddr.left]\nresistance_ohm = 2.0\ninductance_h = 0.03\nmotor_constant = 0.5\nfriction = 0.0\ninertia_kg_m2 = 0.01\nkp = 0.1\nki = 2.0",
            "ddr",
        ),
    ];
    for (text, field) in cases {
        match ComputeNodeConfig::from_toml_str(text) {
            Err(ConfigError::Invalid { field: f, .. }) => assert_eq!(f, field, "{text}"),
            other => panic!("{text}: {other:?}"),
        }
    }
    // Errors of the nested configurations keep their own types.
    assert!(matches!(
        ComputeNodeConfig::from_toml_str("[camera]\nrate_hz = -30.0"),
        Err(ConfigError::Camera(_))
    ));
    for text in ["[nmpc]\nts_s = 0.0", "[nmpc]\nmax_horizon = 70000"] {
        assert!(
            matches!(
                ComputeNodeConfig::from_toml_str(text),
                Err(ConfigError::Nmpc(_))
            ),
            "{text}"
        );
    }
    for text in [
        "nodes = \"x\"",
        "[camera]\nfps = 30.0",
        "node = \"a/b\"",
        "node = \"\"",
        "workers = -1",
        "[nmpc]\nhorizon = 3",
    ] {
        assert!(
            matches!(
                ComputeNodeConfig::from_toml_str(text),
                Err(ConfigError::Toml(_))
            ),
            "{text}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn run_refuses_a_bad_config() {
    let zcfg = ZenohArgs::in_process().to_zenoh_config().unwrap();
    let session = tokio::time::timeout(std::time::Duration::from_secs(20), atoc_bus::open(zcfg))
        .await
        .unwrap()
        .unwrap();
    let bus = Bus::new(session, Keys::new("cfg").unwrap(), WireFormat::Postcard);
    let cfg = ComputeNodeConfig {
        queue_capacity: 0,
        ..ComputeNodeConfig::default()
    };
    let (_stop, rx) = tokio::sync::watch::channel(false);
    let r = tokio::time::timeout(std::time::Duration::from_secs(20), run(bus, cfg, rx))
        .await
        .unwrap();
    assert!(matches!(
        r,
        Err(ServiceError::Config {
            field: "queue_capacity",
            ..
        })
    ));
}

/// The binary's command line, as `src/main.rs` declares it.
#[derive(clap::Parser)]
struct Cli {
    #[command(flatten)]
    service: atoc_bus::ServiceArgs,
    #[command(flatten)]
    overrides: atoc_compute_node::ComputeNodeOverrides,
}

fn resolve(args: &[&str]) -> Result<ComputeNodeConfig, ConfigError> {
    use clap::Parser;
    let cli =
        Cli::try_parse_from(std::iter::once("compute-node").chain(args.iter().copied())).unwrap();
    ComputeNodeConfig::resolve(&cli.service, &cli.overrides)
}

#[test]
fn the_command_line_overrides_the_config_file() {
    // Without a file: the built-in system file's [compute_node] with [system] (its problem).
    let (system, _): (ComputeNodeConfig, _) =
        atoc_bus::system::load_service(None, "compute_node", atoc_bus::system::COMPUTE_NODE)
            .unwrap();
    assert_eq!(resolve(&[]).unwrap(), system);
    assert_eq!(system.nmpc.weights.r_right, 0.1);

    let dir = std::env::temp_dir().join(format!("atoc-compute-node-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("compute-node.toml");
    // workers = 0 is refused, but only after the command line had its say.
    std::fs::write(&path, "node = \"gpu-1\"\nworkers = 0\nseed = 4\n").unwrap();
    let file = path.to_str().unwrap();
    let c = resolve(&["--config", file, "--workers", "3"]).unwrap();
    assert_eq!((c.node.as_str(), c.workers, c.seed), ("gpu-1", Some(3), 4));
    assert!(c.enable_camera);
    let c = resolve(&[
        "--config",
        file,
        "--node",
        "n2",
        "--workers",
        "2",
        "--no-camera",
        "--report",
        "r.json",
    ])
    .unwrap();
    assert_eq!((c.node.as_str(), c.workers), ("n2", Some(2)));
    assert!(!c.enable_camera && c.enable_pool);

    assert!(matches!(
        resolve(&["--config", file]),
        Err(ConfigError::Invalid {
            field: "workers",
            ..
        })
    ));
    assert!(matches!(
        resolve(&["--config", file, "--workers", "1", "--node", "a/b"]),
        Err(ConfigError::Invalid { field: "node", .. })
    ));
    let missing = dir.join("missing.toml");
    assert!(matches!(
        resolve(&["--config", missing.to_str().unwrap()]),
        Err(ConfigError::File(atoc_bus::ConfigFileError::Read { .. }))
    ));
    std::fs::write(&path, "nodes = \"x\"\n").unwrap();
    assert!(matches!(
        resolve(&["--config", file]),
        Err(ConfigError::File(atoc_bus::ConfigFileError::Parse { .. }))
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}
