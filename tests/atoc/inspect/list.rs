//! `atoc list` on a realtime chase: the four services and the keys at their configured rates;
//! then the README's `echo` block, run as written against the same chase.

use std::process::{Command, Stdio};
use std::time::Duration;

use serde_json::Value;

use super::{KillOnDrop, Lines, wait};
use crate::common::chase::{ChaseOpts, LiveChase};
use crate::common::procs::bin;
use crate::common::readme::{block, shell};

/// Runs `cmd` to its end (≤ 30 s), its stdout as text; panics on failure.
fn output(mut cmd: Command, what: &str) -> String {
    let mut child = KillOnDrop(
        cmd.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("{what}: {e}")),
    );
    let mut lines = Lines::of(&mut child.0);
    let status = wait(&mut child.0, Duration::from_secs(30));
    lines.drain(Duration::from_secs(5));
    let mut err = String::new();
    std::io::Read::read_to_string(child.0.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{what}: {status}: {err}");
    let out: Vec<&str> = lines.all.iter().map(|(l, _)| l.as_str()).collect();
    out.join("\n")
}

fn rate(listing: &Value, key: &str) -> f64 {
    listing["keys"]
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k["key"] == key)
        .unwrap_or_else(|| panic!("{key} not listed: {listing}"))["rate_hz"]
        .as_f64()
        .unwrap()
}

#[test]
fn list_and_the_readme_echo_block_on_a_realtime_chase() {
    let _one_at_a_time = crate::common::procs::serial();
    let world = "t_list";
    let opts = ChaseOpts {
        clock: "realtime",
        duration_s: 14.0,
        ..ChaseOpts::default()
    };
    let mut chase = LiveChase::start(world, &opts);
    // Let the world start ticking (it waits for the agent first).
    std::thread::sleep(Duration::from_millis(1500));
    let mut list = Command::new(bin("atoc"));
    list.args(["list", "--mode", "client", "--connect", &chase.endpoint])
        .args(["--world", world, "--window-s", "2", "--json"])
        .env("RUST_LOG", "warn");
    let listing: Value = serde_json::from_str(&output(list, "atoc list --json")).unwrap();
    assert!(chase.running(), "the chase ended before the listing");

    let services: Vec<(&str, &str)> = listing["services"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["role"].as_str().unwrap(), s["id"].as_str().unwrap()))
        .collect();
    assert_eq!(
        services,
        [
            ("agent", "ugv0"),
            ("compute-node", "node0"),
            ("router", "router0"),
            ("world-sim", world)
        ]
    );
    // Realtime: truth at 100 Hz, ticks and commands at 1/Ts = 25 Hz (wide bands: a loaded
    // machine delays samples, it does not change their number much over 2 s).
    let key = |k: &str| format!("atoc/{world}/{k}");
    let truth = rate(&listing, &key("truth/uav"));
    let clock = rate(&listing, &key("clock"));
    let cmd = rate(&listing, &key("ugv/ugv0/cmd"));
    println!("rates over 2 s: truth {truth:.1} Hz, clock {clock:.1} Hz, cmd {cmd:.1} Hz");
    assert!((60.0..=140.0).contains(&truth), "truth/uav at {truth} Hz");
    assert!((15.0..=35.0).contains(&clock), "clock at {clock} Hz");
    assert!(
        (truth / clock - 4.0).abs() < 1.0,
        "truth {truth} Hz = 4 x clock {clock} Hz"
    );
    assert!(
        (cmd / clock - 1.0).abs() < 0.25,
        "one command per tick: {cmd} vs {clock}"
    );
    let truth_entry = listing["keys"]
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k["key"] == key("truth/uav").as_str())
        .unwrap();
    assert_eq!(truth_entry["kind"], "TruthUav");
    assert_eq!(truth_entry["format"], "postcard");

    // The README's block, as written, against this chase.
    let addr = chase.endpoint.trim_start_matches("tcp/").to_string();
    let subs = [("ROUTER_ADDR:7447", addr.as_str())];
    for line in block("echo") {
        let mut cmd = shell(&line, &subs);
        cmd.env("ATOC_WORLD", world);
        let out = output(cmd, &line);
        assert!(chase.running(), "the chase ended during {line}");
        if line.contains("atoc list") {
            for want in [
                "agent",
                "ugv0",
                "node0",
                "world-sim",
                "truth/uav",
                "TruthUav",
            ] {
                assert!(out.contains(want), "{line}: no {want} in\n{out}");
            }
        } else if line.contains("--count 5") {
            let lines: Vec<Value> = out
                .lines()
                .map(|l| serde_json::from_str(l).unwrap())
                .collect();
            assert_eq!(lines.len(), 5, "{line}:\n{out}");
            for l in &lines {
                assert!(
                    l["key"]
                        .as_str()
                        .unwrap()
                        .starts_with(&format!("atoc/{world}/"))
                );
                assert!(l["kind"].is_string() && l["message"].is_object(), "{l}");
            }
        } else {
            assert!(
                line.contains("/cmd"),
                "a line this test does not know: {line}"
            );
            let lines: Vec<Value> = out
                .lines()
                .map(|l| serde_json::from_str(l).unwrap())
                .collect();
            assert!(lines.len() >= 20, "{line}: {} commands in 2 s", lines.len());
            assert!(lines.iter().all(|l| l["kind"] == "WheelCmd"), "{out}");
        }
    }
    let _ = chase.report(Duration::from_secs(60));
}
