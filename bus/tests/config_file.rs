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
