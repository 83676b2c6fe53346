//! The system's one configuration file: what every service must agree on once, in `[system]`,
//! and one table per service.
//!
//! ```toml
//! [system]
//! world_id = "default"   # every key under atoc/<world_id>/
//! clock = "lockstep"     # lockstep | realtime: world-sim and the agents
//! ts_s = 0.04            # the control period T_s (Table 3.1)
//! [system.nmpc]          # the NMPC problem: weights, bounds, tolerance, iterations
//! [system.ddr]           # the robot model the agents and the nodes predict and solve with
//!
//! [world_sim]            # world-sim's own settings (its config format)
//! [compute_node]         # a compute node's own settings
//! [agent]                # the agents' own settings
//! ```
//!
//! [`section`] gives a service its table with the `[system]` values placed where that
//! service keeps them ([`Share`]); a value set both in `[system]` and in a service's table is
//! an error, so there is one place for each. `SYSTEM_TOML` (`deploy/config/system.toml`) is
//! every service's default when no `--config` is given, so services started with no file
//! solve one problem on one world.

use std::path::{Path, PathBuf};

use toml::{Table, Value};

use crate::config_file::ConfigFileError;

/// The shipped system file: every service's default.
pub const SYSTEM_TOML: &str = include_str!("../../deploy/config/system.toml");

/// The tables a system file may hold at its top level.
pub const SECTIONS: [&str; 3] = ["world_sim", "compute_node", "agent"];

/// `[system]`'s keys.
pub const SHARED: [&str; 5] = ["world_id", "clock", "ts_s", "nmpc", "ddr"];

/// Where one `[system]` value lands in a service's table (a dotted path).
#[derive(Debug, Clone, Copy)]
pub struct Share {
    pub key: &'static str,
    pub into: &'static [&'static str],
}

const fn share(key: &'static str, into: &'static [&'static str]) -> Share {
    Share { key, into }
}

/// World-sim keeps T_s as `control_period_s` and the world id in `[world]`.
pub const WORLD_SIM: &[Share] = &[
    share("world_id", &["world", "world_id"]),
    share("clock", &["clock"]),
    share("ts_s", &["control_period_s"]),
];

/// A compute node solves the agents' problem (its own `[nmpc]` keeps its capacity only).
pub const COMPUTE_NODE: &[Share] = &[
    share("ts_s", &["nmpc", "ts_s"]),
    share("nmpc", &["nmpc"]),
    share("ddr", &["ddr"]),
];

/// An agent: T_s twice (its period and the NMPC stage), the problem, the model, the clock.
pub const AGENT: &[Share] = &[
    share("clock", &["clock"]),
    share("ts_s", &["ts_s"]),
    share("ts_s", &["nmpc", "ts_s"]),
    share("nmpc", &["nmpc"]),
    share("ddr", &["ddr"]),
];

/// True when `text` is a system file (it has `[system]` or a service's table at the top
/// level) rather than one service's own file.
pub fn is_system_file(table: &Table) -> bool {
    table.contains_key("system") || SECTIONS.iter().any(|s| table.contains_key(*s))
}

/// The world id `[system]` names, if any.
pub fn world_id(table: &Table) -> Option<String> {
    table
        .get("system")?
        .get("world_id")?
        .as_str()
        .map(str::to_string)
}

/// `name`'s table of the system file `table`, with `[system]`'s values placed by `shares`.
/// `extra` top-level keys are allowed besides `[system]` and the sections (the embedded run
/// has its own).
pub fn section(
    table: &Table,
    name: &str,
    shares: &[Share],
    extra: &[&str],
) -> Result<Table, String> {
    for k in table.keys() {
        if k != "system" && !SECTIONS.contains(&k.as_str()) && !extra.contains(&k.as_str()) {
            return Err(format!(
                "unknown table or key `{k}` (expected [system], {})",
                SECTIONS.map(|s| format!("[{s}]")).join(", ")
            ));
        }
    }
    let empty = Table::new();
    let system = match table.get("system") {
        None => &empty,
        Some(Value::Table(t)) => t,
        Some(_) => return Err("`system` must be a table".into()),
    };
    for k in system.keys() {
        if !SHARED.contains(&k.as_str()) {
            return Err(format!(
                "unknown key `system.{k}` (expected one of {})",
                SHARED.join(", ")
            ));
        }
    }
    let mut out = match table.get(name) {
        None => Table::new(),
        Some(Value::Table(t)) => t.clone(),
        Some(_) => return Err(format!("`{name}` must be a table")),
    };
    for share in shares {
        if let Some(v) = system.get(share.key) {
            place(&mut out, share.into, v, name, share.key)?;
        }
    }
    Ok(out)
}

fn place(t: &mut Table, path: &[&str], v: &Value, name: &str, key: &str) -> Result<(), String> {
    let (first, rest) = path.split_first().expect("a share names a path");
    if rest.is_empty() {
        return match (t.get_mut(*first), v) {
            (None, _) => {
                t.insert((*first).to_string(), v.clone());
                Ok(())
            }
            (Some(Value::Table(mine)), Value::Table(shared)) => merge(
                mine,
                shared,
                &format!("{name}.{first}"),
                &format!("system.{key}"),
            ),
            (Some(_), _) => Err(conflict(
                &format!("{name}.{first}"),
                &format!("system.{key}"),
            )),
        };
    }
    let child = t
        .entry((*first).to_string())
        .or_insert_with(|| Value::Table(Table::new()));
    match child {
        Value::Table(c) => place(c, rest, v, name, key),
        _ => Err(format!("`{name}.{first}` must be a table")),
    }
}

/// Adds `shared`'s keys into `mine`; a key in both (a leaf, or a table holding one) is a
/// conflict.
fn merge(mine: &mut Table, shared: &Table, at: &str, from: &str) -> Result<(), String> {
    for (k, v) in shared {
        match (mine.get_mut(k), v) {
            (None, _) => {
                mine.insert(k.clone(), v.clone());
            }
            (Some(Value::Table(m)), Value::Table(s)) => {
                merge(m, s, &format!("{at}.{k}"), &format!("{from}.{k}"))?;
            }
            (Some(_), _) => return Err(conflict(&format!("{at}.{k}"), &format!("{from}.{k}"))),
        }
    }
    Ok(())
}

fn conflict(at: &str, from: &str) -> String {
    format!("`{at}` is also set as `{from}`: set it in one place ([system] is shared)")
}

/// A service's configuration `T`: from `path` (a system file, whose `name` table with
/// `[system]` placed by `shares` is used, or the service's own file), else from
/// [`SYSTEM_TOML`]. Also returns the world id `[system]` names.
pub fn load_service<T: serde::de::DeserializeOwned>(
    path: Option<&Path>,
    name: &str,
    shares: &[Share],
) -> Result<(T, Option<String>), ConfigFileError> {
    let table: Table = crate::config_file::load_toml_or(path, SYSTEM_TOML)?;
    let shown = path.map_or_else(
        || PathBuf::from("<built-in system.toml>"),
        Path::to_path_buf,
    );
    let parse_err = |reason: String| ConfigFileError::Parse {
        path: shown.clone(),
        reason,
    };
    if !is_system_file(&table) {
        let cfg = Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| parse_err(e.to_string()))?;
        return Ok((cfg, None));
    }
    let world = world_id(&table);
    let mine = section(&table, name, shares, &[]).map_err(parse_err)?;
    let cfg = Value::Table(mine)
        .try_into()
        .map_err(|e: toml::de::Error| parse_err(format!("[{name}]: {e}")))?;
    Ok((cfg, world))
}
