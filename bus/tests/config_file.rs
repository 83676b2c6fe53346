//! The one TOML loader of every binary, and the shared service arguments.

use std::path::Path;

use atoc_bus::{ConfigFileError, ServiceArgs, load_toml, load_toml_or};
use clap::Parser;
use serde::Deserialize;

#[derive(Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct Cfg {
    ts_s: f64,
    name: String,
}

fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("atoc-bus-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn no_file_gives_the_default_and_a_file_its_values() {
    assert_eq!(load_toml::<Cfg>(None).unwrap(), Cfg::default());
    let p = temp_file("ok.toml", "ts_s = 0.04\nname = \"a\"\n");
    let c: Cfg = load_toml(Some(&p)).unwrap();
    assert_eq!((c.ts_s, c.name.as_str()), (0.04, "a"));
}

#[test]
fn errors_name_the_file_and_the_problem() {
    let p = temp_file("bad.toml", "no_such_field = 1\n");
    match load_toml::<Cfg>(Some(&p)) {
        Err(ConfigFileError::Parse { path, reason }) => {
            assert_eq!(path, p);
            assert!(reason.contains("no_such_field"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    let missing = Path::new("/nonexistent/atoc.toml");
    let e = load_toml::<Cfg>(Some(missing)).unwrap_err();
    assert!(matches!(e, ConfigFileError::Read { .. }));
    assert!(e.to_string().contains("/nonexistent/atoc.toml"), "{e}");
}

#[test]
fn the_builtin_applies_only_without_a_file() {
    let c: Cfg = load_toml_or(None, "ts_s = 1.5").unwrap();
    assert_eq!(c.ts_s, 1.5);
    let p = temp_file("file.toml", "ts_s = 2.5\n");
    let c: Cfg = load_toml_or(Some(&p), "ts_s = 1.5").unwrap();
    assert_eq!(c.ts_s, 2.5);
    assert!(matches!(
        load_toml_or::<Cfg>(None, "ts_s = \"x\""),
        Err(ConfigFileError::Parse { .. })
    ));
}

#[derive(Debug, Parser)]
struct Cli {
    #[command(flatten)]
    service: ServiceArgs,
}

#[test]
fn service_args_world_comes_from_the_flag_then_the_config_then_the_default() {
    let cli = Cli::try_parse_from(["x", "--world", "w9", "--format", "json"]).unwrap();
    assert_eq!(cli.service.world_or(Some("cfg")), "w9");
    assert_eq!(cli.service.format, atoc_protocol::WireFormat::Json);
    let cli = Cli::try_parse_from(["x", "--connect", "tcp/127.0.0.1:7447"]).unwrap();
    assert_eq!(cli.service.world_or(Some("cfg")), "cfg");
    assert_eq!(cli.service.world_or(None), atoc_protocol::DEFAULT_WORLD);
    assert_eq!(
        cli.service.zenoh.connect,
        vec!["tcp/127.0.0.1:7447".to_string()]
    );
    assert!(Cli::try_parse_from(["x", "--format", "xml"]).is_err());
}

mod system_file {
    use atoc_bus::system::{AGENT, COMPUTE_NODE, WORLD_SIM, section};
    use toml::Table;

    fn table(text: &str) -> Table {
        toml::from_str(text).unwrap()
    }

    const FILE: &str = r#"
[system]
world_id = "w"
ts_s = 0.05
clock = "realtime"
[system.nmpc.weights]
r_right = 0.1
[system.ddr]
wheel_radius_m = 0.2

[agent]
cpu_factor = 5.0
[agent.nmpc.weights]
q_x = 3.0

[compute_node.nmpc]
max_horizon = 60
"#;

    #[test]
    fn system_values_land_where_each_service_keeps_them() {
        let t = table(FILE);
        let a = section(&t, "agent", AGENT, &[]).unwrap();
        assert_eq!(a["ts_s"].as_float(), Some(0.05));
        assert_eq!(a["clock"].as_str(), Some("realtime"));
        assert_eq!(a["cpu_factor"].as_float(), Some(5.0));
        let w = a["nmpc"]["weights"].as_table().unwrap();
        assert_eq!(w["r_right"].as_float(), Some(0.1), "from [system.nmpc]");
        assert_eq!(w["q_x"].as_float(), Some(3.0), "its own key kept");
        assert_eq!(a["nmpc"]["ts_s"].as_float(), Some(0.05));
        assert_eq!(a["ddr"]["wheel_radius_m"].as_float(), Some(0.2));

        let n = section(&t, "compute_node", COMPUTE_NODE, &[]).unwrap();
        assert_eq!(n["nmpc"]["max_horizon"].as_integer(), Some(60));
        assert_eq!(n["nmpc"]["weights"]["r_right"].as_float(), Some(0.1));
        assert_eq!(n["nmpc"]["ts_s"].as_float(), Some(0.05));
        assert!(n.get("clock").is_none(), "a node has no clock setting");

        let s = section(&t, "world_sim", WORLD_SIM, &[]).unwrap();
        assert_eq!(s["control_period_s"].as_float(), Some(0.05));
        assert_eq!(s["world"]["world_id"].as_str(), Some("w"));
        assert_eq!(atoc_bus::system::world_id(&t).as_deref(), Some("w"));
    }

    #[test]
    fn a_value_set_twice_or_an_unknown_key_is_refused_by_name() {
        let twice = table("[system]\nts_s = 0.04\n[agent]\nts_s = 0.05\n");
        let e = section(&twice, "agent", AGENT, &[]).unwrap_err();
        assert!(e.contains("agent.ts_s") && e.contains("system.ts_s"), "{e}");
        let nested =
            table("[system.nmpc.weights]\nr_left = 1.0\n[agent.nmpc.weights]\nr_left = 2.0\n");
        let e = section(&nested, "agent", AGENT, &[]).unwrap_err();
        assert!(e.contains("agent.nmpc.weights.r_left"), "{e}");
        let unknown = table("[system]\ntsample = 0.04\n");
        let e = section(&unknown, "agent", AGENT, &[]).unwrap_err();
        assert!(e.contains("system.tsample"), "{e}");
        let stray = table("[agnet]\ncpu_factor = 1.0\n");
        let e = section(&stray, "agent", AGENT, &[]).unwrap_err();
        assert!(e.contains("agnet"), "{e}");
        assert!(section(&stray, "agent", AGENT, &["agnet"]).is_ok());
    }

    #[test]
    fn a_service_file_or_the_built_in_system_file() {
        // Only the fields looked at (the shipped file holds many more).
        #[derive(Debug, serde::Deserialize)]
        struct Sim {
            control_period_s: Option<f64>,
            #[serde(default)]
            world: Option<toml::Table>,
        }
        // One service's own file is read as it is.
        let p = super::temp_file("sim.toml", "control_period_s = 0.08\n");
        let (s, world): (Sim, _) =
            atoc_bus::system::load_service(Some(&p), "world_sim", WORLD_SIM).unwrap();
        assert_eq!(
            (s.control_period_s, s.world, world),
            (Some(0.08), None, None)
        );
        // A system file: its table plus [system].
        let p = super::temp_file("sys.toml", "[system]\nts_s = 0.02\nworld_id = \"x\"\n");
        let (s, world): (Sim, _) =
            atoc_bus::system::load_service(Some(&p), "world_sim", WORLD_SIM).unwrap();
        assert_eq!(s.control_period_s, Some(0.02));
        assert_eq!(s.world.unwrap()["world_id"].as_str(), Some("x"));
        assert_eq!(world.as_deref(), Some("x"));
        // No file: the shipped system file.
        let (s, world): (Sim, _) = atoc_bus::system::load_service(None, "world_sim", WORLD_SIM)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.control_period_s, Some(0.04));
        assert_eq!(world.as_deref(), Some("default"));
    }
}
