//! The README's Python example (`examples/python/chase.py`, eclipse-zenoh from PyPI) against a
//! live chase in JSON: what it prints must be the run's own report. Skipped, saying so, when
//! the machine has no `python3` (`.ci/run` installs the requirement when it has one).

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common::chase::{ChaseOpts, LiveChase};
use crate::common::procs::{Procs, free_port, serial};
use crate::common::readme;

/// The README's endpoint, replaced as one token so that nothing else can match.
const ENDPOINT_PLACEHOLDER: &str = "tcp/ROUTER_ADDR:7447";

/// `python3` on PATH with zenoh importable, installing the requirement with the README's pip
/// line when it is not; `None` (the test skips) without `python3`, or without zenoh and pip.
fn python_ready(pip_line: &str) -> Option<()> {
    let python = |code: &str| {
        Command::new("python3")
            .args(["-c", code])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
    };
    if python("pass").is_err() {
        eprintln!("SKIPPED: no python3 on PATH (the Python example needs Python ≥ 3.9)");
        return None;
    }
    if python("import zenoh").is_ok_and(|s| s.success()) {
        eprintln!("zenoh is importable: the README's pip line is not run ({pip_line})");
        return Some(());
    }
    if python("import pip").is_ok_and(|s| !s.success()) {
        eprintln!("SKIPPED: python3 has neither zenoh nor pip to install it ({pip_line})");
        return None;
    }
    let st = readme::shell(pip_line, &[]).status().expect("running pip");
    assert!(st.success(), "`{pip_line}` failed: {st}");
    Some(())
}

/// The README block: (the pip line, the subscriber's line).
fn readme_lines() -> (String, String) {
    let lines = readme::block("python");
    let find = |pred: &dyn Fn(&str) -> bool, what: &str| {
        let found: Vec<&String> = lines.iter().filter(|l| pred(l)).collect();
        assert_eq!(
            found.len(),
            1,
            "README python block: one {what} line: {lines:?}"
        );
        found[0].clone()
    };
    let pip = find(&|l| l.contains("pip install"), "pip");
    let sub = find(&|l| l.contains("chase.py"), "chase.py");
    assert!(sub.contains(ENDPOINT_PLACEHOLDER), "{sub}");
    (pip, sub)
}

/// A running subscriber: its stdout lines arrive on a channel; killed if the test fails.
struct Subscriber {
    child: Child,
    lines: mpsc::Receiver<String>,
}

impl Subscriber {
    fn start(mut cmd: Command) -> Subscriber {
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("starting the Python subscriber");
        let (tx, lines) = mpsc::channel();
        let out = BufReader::new(child.stdout.take().unwrap());
        std::thread::spawn(move || {
            for line in out.lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Subscriber { child, lines }
    }

    /// Waits (≤ 30 s) for the `ready:` line (subscriptions declared).
    fn wait_ready(&mut self) {
        let line = self
            .lines
            .recv_timeout(Duration::from_secs(30))
            .expect("no `ready:` line from the Python subscriber within 30 s");
        assert!(line.starts_with("ready: eclipse-zenoh 1.10.2"), "{line}");
    }

    /// Waits (≤ `timeout`) for it to exit by itself, successfully; its remaining lines.
    fn finish(mut self, timeout: Duration) -> Vec<String> {
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            assert!(
                Instant::now() < deadline,
                "the Python subscriber did not stop within {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(50));
        };
        assert!(status.success(), "the Python subscriber failed: {status}");
        // The reader thread ends at EOF, which follows the exit.
        self.lines.iter().collect()
    }
}

impl Drop for Subscriber {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The `summary: {json}` line.
fn summary(lines: &[String]) -> Value {
    let s = lines
        .iter()
        .find_map(|l| l.strip_prefix("summary: "))
        .unwrap_or_else(|| panic!("no summary line in {lines:#?}"));
    serde_json::from_str(s).unwrap_or_else(|e| panic!("summary {e}: {s}"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn the_python_subscriber_prints_the_chase_the_world_reports() {
    let (pip, line) = readme_lines();
    if python_ready(&pip).is_none() {
        return;
    }
    let _serial = serial();
    let world = "python-chase";
    let opts = ChaseOpts {
        format: "json",
        duration_s: 8.0,
        seed: 11,
        ..ChaseOpts::default()
    };
    let mut chase = LiveChase::services(world, &opts);
    let mut cmd = readme::shell(&line, &[(ENDPOINT_PLACEHOLDER, &chase.endpoint)]);
    cmd.env("ATOC_WORLD", world);
    let mut sub = Subscriber::start(cmd);
    sub.wait_ready();
    chase.start_world(&opts);
    let report = chase.report(Duration::from_secs(120));
    // It stops by itself once the world's liveliness token is gone.
    let lines = sub.finish(Duration::from_secs(20));
    let s = summary(&lines);
    eprintln!("world-sim report: {report:#}\nPython summary: {s:#}");

    // Every tick (k = 0..=K) was a printed line, the last one at the end of the run.
    let ticks: Vec<&String> = lines.iter().filter(|l| l.starts_with("t=")).collect();
    let steps = report["steps"].as_u64().unwrap();
    assert!(steps > 100, "{report}");
    assert_eq!(s["periods"].as_u64(), Some(steps));
    assert_eq!(ticks.len() as u64, steps);
    let sim_time_s = f(&report["sim_time_s"]);
    let last_t: f64 = ticks.last().unwrap()[2..]
        .split('s')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (last_t - sim_time_s).abs() < 1e-3,
        "{last_t} vs {sim_time_s}"
    );
    assert!((f(&s["last_truth_s"]) - sim_time_s).abs() < 1e-9, "{s}");
    assert_eq!(s["truth_uav"], report["truth_samples"]);
    assert_eq!(s["undecodable"].as_u64(), Some(0));
    // Each tick line shows the target and the robot with its command (after the first period).
    assert!(
        ticks.last().unwrap().contains("target=("),
        "{}",
        ticks.last().unwrap()
    );
    assert!(
        ticks.last().unwrap().contains("ugv0=("),
        "{}",
        ticks.last().unwrap()
    );
    assert!(
        ticks.last().unwrap().contains("cmd=("),
        "{}",
        ticks.last().unwrap()
    );

    // World-sim applied or rejected every command Python saw but, perhaps, the agent's answer
    // to the last tick, sent after the world stopped listening (one per robot).
    let applied = report["commands_applied"].as_u64().unwrap();
    let rejected = report["rejected_commands"].as_u64().unwrap();
    let seen = s["commands"].as_u64().unwrap();
    assert!(
        applied + rejected <= seen && seen <= applied + rejected + 1,
        "Python saw {seen} commands, world-sim applied {applied} and rejected {rejected}"
    );

    // The position error RMS recomputed from the truth it printed: the same samples and
    // formula as world-sim's score, so equal but for rounding (hypot may differ by an ulp).
    let (mine, theirs) = (&s["robots"]["ugv0"], &report["scores"]["ugv0"]);
    assert_eq!(mine["samples"], theirs["samples"], "{mine} vs {theirs}");
    let (rms, rms_world) = (
        f(&mine["position_error_rms_m"]),
        f(&theirs["position_error_rms_m"]),
    );
    assert!(
        (rms - rms_world).abs() <= 1e-9 * rms_world,
        "position error RMS: Python {rms} m, world-sim {rms_world} m"
    );
}

/// Payloads it cannot read (postcard, bad JSON, another protocol version) are counted and
/// skipped; the next good message is printed.
#[test]
fn the_python_subscriber_counts_what_it_cannot_decode() {
    let (pip, _) = readme_lines();
    if python_ready(&pip).is_none() {
        return;
    }
    let world = "python-bad-input";
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs::default();
    procs.spawn_router(&endpoint, world);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/python/chase.py");
    let mut cmd = Command::new("python3");
    cmd.args([script, "--connect", &endpoint, "--world", world])
        .args(["--count", "1", "--duration-s", "60"]);
    let mut sub = Subscriber::start(cmd);
    sub.wait_ready();
    // One session publishes, in order: three unreadable payloads, then a good tick.
    let publish = format!(
        r#"
import zenoh, json
c = zenoh.Config()
c.insert_json5("mode", '"client"')
c.insert_json5("connect/endpoints", json.dumps(["{endpoint}"]))
s = zenoh.open(c)
key = "atoc/{world}/clock"
s.put(key, b"\x01\x02\x03", encoding="application/postcard")
s.put(key, b"{{not json", encoding="application/json;ClockTick")
s.put(key, json.dumps({{"version": 1, "message": {{}}}}), encoding="application/json")
tick = {{"version": 2, "message": {{"ClockTick": {{"stamp_ns": 40000000, "step": 1, "period_ns": 40000000}}}}}}
s.put(key, json.dumps(tick), encoding="application/json;ClockTick")
s.close()
"#
    );
    let st = Command::new("python3")
        .args(["-c", &publish])
        .status()
        .expect("python3 publisher");
    assert!(st.success(), "publisher: {st}");
    let lines = sub.finish(Duration::from_secs(30));
    let s = summary(&lines);
    assert_eq!(s["undecodable"].as_u64(), Some(3), "{s}");
    assert_eq!(s["periods"].as_u64(), Some(1), "{s}");
    assert!(
        lines.iter().any(|l| l.starts_with("t=0.040s")),
        "{lines:#?}"
    );
}
