//! Logs fit their place: no ANSI escapes when stderr is not a terminal, and `--log-format json`
//! (or `ATOC_LOG_FORMAT=json`) makes every stderr line of every binary a JSON object.

use std::fs::File;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common::procs::{Procs, bin, free_port, serial, wait_or_kill};
use crate::common::scratch;

const ESC: u8 = 0x1b;

/// Starts `name` with stdout/stderr into `dir/<label>.{out,err}` and the given environment.
fn spawn_logged(procs: &mut Procs, dir: &Path, label: &str, args: &[&str], env: &[(&str, &str)]) {
    let file = |ext: &str| File::create(dir.join(format!("{label}.{ext}"))).unwrap();
    let name = label.split(':').next().unwrap();
    let child = Command::new(bin(name))
        .args(args)
        .envs(env.iter().copied())
        .env_remove("NO_COLOR")
        .env("TERM", "xterm-256color")
        .stdin(Stdio::null())
        .stdout(file("out"))
        .stderr(file("err"))
        .spawn()
        .unwrap_or_else(|e| panic!("starting {name}: {e}"));
    procs.0.push((label.to_string(), child));
}

/// SIGTERM to child `label` (its shutdown logs), SIGKILL after 10 s; reaped.
fn terminate(procs: &mut Procs, label: &str) {
    let i = procs.0.iter().position(|(n, _)| n == label).unwrap();
    let (_, mut c) = procs.0.remove(i);
    let _ = Command::new("kill")
        .args(["-TERM", &c.id().to_string()])
        .status();
    if wait_or_kill(&mut c, Duration::from_secs(10)).is_none() {
        panic!("{label} did not stop on SIGTERM within 10 s");
    }
}

/// Polls `dir/<label>.err` until it holds `needle`; panics after 30 s.
fn wait_for_log(dir: &Path, label: &str, needle: &str) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while !String::from_utf8_lossy(&read(dir, label, "err")).contains(needle) {
        assert!(
            Instant::now() < deadline,
            "{label}: no `{needle}` in its log within 30 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn read(dir: &Path, label: &str, ext: &str) -> Vec<u8> {
    std::fs::read(dir.join(format!("{label}.{ext}"))).unwrap()
}

/// Every line of `stderr` a JSON object with `timestamp`, a level, `target` and `fields`; the
/// targets seen.
fn json_lines(label: &str, stderr: &[u8]) -> Vec<String> {
    let text = String::from_utf8_lossy(stderr);
    assert!(!text.trim().is_empty(), "{label}: no log line");
    let mut targets = Vec::new();
    for line in text.lines() {
        let v: Value = serde_json::from_str(line)
            .unwrap_or_else(|e| panic!("{label}: not a JSON line ({e}): {line}"));
        let level = v["level"].as_str().unwrap_or_default();
        assert!(
            ["TRACE", "DEBUG", "INFO", "WARN", "ERROR"].contains(&level),
            "{label}: level in {line}"
        );
        assert!(v["timestamp"].is_string(), "{label}: timestamp in {line}");
        assert!(v["fields"].is_object(), "{label}: fields in {line}");
        targets.push(v["target"].as_str().expect("target").to_string());
    }
    targets
}

/// `atoc run` (every service in one process) and the service binaries, stderr into files and
/// debug logs on: not one escape byte, though TERM says the terminal could show colours.
#[test]
fn text_logs_off_a_terminal_have_no_escape_codes() {
    let _serial = serial();
    let dir = scratch("logs-text");
    let mut procs = Procs::default();
    let debug = [("RUST_LOG", "debug,zenoh=info")];
    let run = [
        "run",
        "--duration-s",
        "2",
        "--placement",
        "remote_with_fallback",
    ];
    spawn_logged(&mut procs, &dir, "atoc", &run, &debug);
    let (_, c) = procs.0.last_mut().unwrap();
    let st = wait_or_kill(c, Duration::from_secs(120)).expect("atoc run within 120 s");
    assert!(st.success(), "atoc run: {st}");
    // The binaries on their own (nothing to serve): start-up and SIGTERM shutdown logs.
    let peer = [
        "--mode",
        "peer",
        "--listen",
        "tcp/127.0.0.1:0",
        "--world",
        "logs-text",
    ];
    for name in ["compute-node", "agent"] {
        spawn_logged(&mut procs, &dir, name, &peer, &debug);
    }
    std::thread::sleep(Duration::from_secs(2));
    for name in ["compute-node", "agent"] {
        terminate(&mut procs, name);
    }
    for label in ["atoc", "compute-node", "agent"] {
        let (out, err) = (read(&dir, label, "out"), read(&dir, label, "err"));
        let text = String::from_utf8_lossy(&err);
        assert!(text.contains(" INFO "), "{label}: no info line:\n{text}");
        assert!(
            !err.contains(&ESC),
            "{label}: escape codes on stderr:\n{text}"
        );
        assert!(!out.contains(&ESC), "{label}: escape codes on stdout");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A chase across processes with JSON logs, through the flag (router, world-sim) and the
/// environment variable (compute node, agent); the router runs zenoh's REST plugin, which
/// would install zenoh's own (coloured, text) logger were ours not first. A failure exits
/// with a JSON line too.
#[test]
fn json_logs_are_one_object_per_line_in_every_binary() {
    let _serial = serial();
    let dir = scratch("logs-json");
    let world = "logs-json";
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let rest = format!("127.0.0.1:{}", free_port());
    let info = ("RUST_LOG", "info");
    let json_env = [info, ("ATOC_LOG_FORMAT", "json")];
    let mut procs = Procs::default();
    let router = [
        "router",
        "--log-format",
        "json",
        "--listen",
        &endpoint,
        "--world",
        world,
        "--rest-http-port",
        &rest,
        "--run-for-s",
        "120",
    ];
    spawn_logged(&mut procs, &dir, "atoc", &router, &[info]);
    // The REST plugin has started (and had its chance to install a logger) once it says so.
    wait_for_log(&dir, "atoc", "REST API up");
    let client = ["--mode", "client", "--connect", &endpoint, "--world", world];
    let mut node = client.to_vec();
    node.extend(["--node", "node0"]);
    spawn_logged(&mut procs, &dir, "compute-node", &node, &json_env);
    let mut agent = client.to_vec();
    agent.extend(["--robot", "ugv0", "--placement", "remote_with_fallback"]);
    spawn_logged(&mut procs, &dir, "agent", &agent, &json_env);
    let mut world_sim = client.to_vec();
    world_sim.extend(["--log-format", "json", "--duration-s", "2"]);
    spawn_logged(&mut procs, &dir, "world-sim", &world_sim, &[info]);
    let i = procs.0.iter().position(|(n, _)| n == "world-sim").unwrap();
    let st = wait_or_kill(&mut procs.0[i].1, Duration::from_secs(90)).expect("world-sim ends");
    assert!(st.success(), "world-sim: {st}");
    for label in ["agent", "compute-node", "atoc"] {
        terminate(&mut procs, label);
    }
    // A binary that fails logs its error as JSON too.
    let bad = ["--log-format", "json", "--scenario", "no-such-scenario"];
    spawn_logged(&mut procs, &dir, "world-sim:bad", &bad, &[info]);
    let (_, c) = procs.0.last_mut().unwrap();
    let st = wait_or_kill(c, Duration::from_secs(30)).expect("world-sim fails at once");
    assert!(!st.success());

    for (label, own) in [
        ("atoc", "atoc::"),
        ("compute-node", "atoc_compute_node"),
        ("agent", "atoc_agent"),
        ("world-sim", "atoc_world_sim"),
    ] {
        let targets = json_lines(label, &read(&dir, label, "err"));
        assert!(
            targets.iter().any(|t| t.starts_with(own)),
            "{label}: no line of its own ({own}): {targets:?}"
        );
    }
    let err = read(&dir, "world-sim:bad", "err");
    json_lines("world-sim:bad", &err);
    let last: Value =
        serde_json::from_slice(err.trim_ascii_end().rsplit(|b| *b == b'\n').next().unwrap())
            .unwrap();
    assert_eq!(last["level"], "ERROR", "{last}");
    assert!(
        last["fields"]["error"]
            .as_str()
            .unwrap()
            .contains("no-such-scenario"),
        "{last}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
