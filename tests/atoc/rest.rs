//! REST on the router: the README's `rest` block run as written against a live chase (the
//! router from the admin space, the event stream of the world's samples, a GET answered by the
//! latest-value cache, during the chase and after it), then a REST port already in use and a
//! SIGTERM with an event stream open.

use std::io::Read;
use std::net::TcpListener;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use atoc_protocol::{KeyKind, Keys, Message, TruthUav, WireFormat};
use serde_json::Value;

use crate::common::chase::{ChaseOpts, LiveChase};
use crate::common::procs::{KillOnDrop, bin, free_port, wait_or_kill};
use crate::common::{procs::serial, readme};

const WORLD: &str = "resttest";
/// Ts (Table 3.1).
const PERIOD_S: f64 = 0.04;

/// Runs a README line (substituted) to its end, killed after `timeout`: exit code, stdout.
fn run_line(line: &str, subs: &[(&str, &str)], timeout: Duration) -> (Option<i32>, String) {
    let mut child = readme::shell(line, subs)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("sh");
    let mut pipe = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = pipe.read_to_string(&mut s);
        s
    });
    let status = wait_or_kill(&mut child, timeout)
        .unwrap_or_else(|| panic!("`{line}` did not end within {timeout:?}"));
    (status.code(), reader.join().unwrap())
}

/// Standard base64 (with padding), as the REST plugin writes payloads.
fn base64_decode(s: &str) -> Vec<u8> {
    const ALPHABET: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0u32);
    for c in s.bytes().filter(|&c| c != b'=') {
        let v = ALPHABET
            .iter()
            .position(|&a| a == c)
            .unwrap_or_else(|| panic!("not base64: {c:?} in {s}")) as u32;
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    out
}

/// The `data:` lines of an event stream, as JSON.
fn events(stream: &str) -> Vec<Value> {
    stream
        .lines()
        .filter_map(|l| l.strip_prefix("data: "))
        .map(|d| serde_json::from_str(d).unwrap_or_else(|e| panic!("event {e}: {d}")))
        .collect()
}

/// The TruthUav in a cache reply: one value, plain JSON encoding, the protocol's envelope.
fn cached_truth(reply: &str, key: &str) -> TruthUav {
    let v: Value = serde_json::from_str(reply).unwrap_or_else(|e| panic!("GET reply {e}: {reply}"));
    let arr = v.as_array().expect("a JSON array of replies");
    assert_eq!(arr.len(), 1, "one value for one key: {reply}");
    assert_eq!(arr[0]["key"], key);
    assert_eq!(arr[0]["encoding"], "application/json");
    assert!(
        arr[0]["value"].is_object(),
        "the value is JSON, not base64: {reply}"
    );
    let bytes = serde_json::to_vec(&arr[0]["value"]).unwrap();
    atoc_protocol::decode_as::<TruthUav>(&bytes, WireFormat::Json)
        .unwrap_or_else(|e| panic!("the cached value is no TruthUav: {e}: {reply}"))
}

#[test]
fn rest_block_shows_the_router_streams_the_chase_and_answers_gets_from_the_cache() {
    let _serial = serial();
    let lines = readme::block("rest");
    assert_eq!(
        lines.len(),
        4,
        "router, admin space, stream, GET: {lines:?}"
    );
    // The router line is the hosts block's (which tests/atoc/hosts.rs runs) plus the flag.
    let hosts_router = readme::block("hosts")
        .into_iter()
        .find(|l| l.contains("atoc router"))
        .expect("the hosts block starts a router");
    assert_eq!(lines[0], format!("{hosts_router} --rest-http-port 8000"));
    let port = free_port().to_string();
    let opts = ChaseOpts {
        format: "json",
        clock: "realtime",
        duration_s: 12.0,
        router_args: vec!["--rest-http-port".into(), port.clone()],
        ..ChaseOpts::default()
    };
    let mut chase = LiveChase::services(WORLD, &opts);
    let addr = format!("127.0.0.1:{port}");
    let world_path = format!("/atoc/{WORLD}/");
    let subs = [
        ("ROUTER_ADDR:8000", addr.as_str()),
        ("/atoc/default/", world_path.as_str()),
    ];
    for l in &lines[1..] {
        assert!(l.contains("ROUTER_ADDR:8000"), "`{l}` names the router");
    }
    let t = Duration::from_secs(20);

    // The router, with its links to the node and the agent.
    let (code, out) = run_line(&lines[1], &subs, t);
    assert_eq!(code, Some(0), "{out}");
    let v: Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("admin space {e}: {out}"));
    let router = &v[0];
    let zid = router["value"]["zid"].as_str().expect("the router's zid");
    assert_eq!(router["key"], format!("@/{zid}/router"));
    assert!(router["value"]["plugins"]["rest"].is_object(), "{out}");
    let locators = router["value"]["locators"].as_array().unwrap();
    assert!(locators.iter().any(|l| *l == chase.endpoint), "{out}");
    let sessions = router["value"]["sessions"].as_array().unwrap();
    assert!(sessions.len() >= 2, "node and agent connected: {out}");
    eprintln!("rest: router {zid}, {} sessions", sessions.len());

    // The chase runs once the cache holds a truth.
    chase.start_world(&opts);
    let truth_key = Keys::new(WORLD).unwrap().truth_uav();
    let deadline = Instant::now() + Duration::from_secs(30);
    let first = loop {
        let (code, out) = run_line(&lines[3], &subs, t);
        assert_eq!(code, Some(0));
        if out.trim() != "[]" {
            break cached_truth(&out, &truth_key);
        }
        assert!(Instant::now() < deadline, "no truth cached after 30 s");
        std::thread::sleep(Duration::from_millis(200));
    };

    // The stream: every sample of the world, the payload base64 of the JSON message.
    let (code, out) = run_line(&lines[2], &subs, t);
    assert_eq!(code, Some(28), "curl's --max-time ends the stream");
    let evs = events(&out);
    let keys = Keys::new(WORLD).unwrap();
    let (mut stamps, mut kinds) = (Vec::new(), std::collections::BTreeSet::new());
    for e in &evs {
        let key = e["key"].as_str().unwrap();
        let encoding = e["encoding"].as_str().unwrap();
        let bytes = base64_decode(e["value"].as_str().expect("base64 value"));
        let json: Value = serde_json::from_slice(&bytes).expect("the payload is JSON");
        assert!(json["message"].is_object(), "{json}");
        // Decodes as the type the encoding names, and the key carries that type.
        let msg = atoc_protocol::decode_with_encoding(&bytes, encoding)
            .unwrap_or_else(|err| panic!("{key} ({encoding}): {err}"));
        let kind = keys.parse(key).unwrap_or_else(|err| panic!("{key}: {err}"));
        assert_eq!(kind.message_kind(), Some(msg.kind()), "{key}");
        if let (KeyKind::TruthUav, Message::TruthUav(t)) = (&kind, &msg) {
            stamps.push(t.stamp_ns);
        }
        kinds.insert(msg.kind().as_str());
    }
    // 2 s at 25 Hz: about 50 periods of truth, encoders, commands, camera, decisions, ticks.
    assert!(evs.len() >= 100, "{} events in 2 s", evs.len());
    assert!(stamps.len() >= 25, "{} truths in 2 s", stamps.len());
    assert!(
        stamps.windows(2).all(|w| w[0] < w[1]),
        "truth stamps increase"
    );
    assert!(
        stamps[0] > first.stamp_ns,
        "the stream follows the first GET"
    );
    for k in [
        "TruthUav",
        "TruthUgv",
        "EncoderReading",
        "WheelCmd",
        "Decision",
        "ClockTick",
    ] {
        assert!(kinds.contains(k), "no {k} in the stream: {kinds:?}");
    }
    eprintln!(
        "rest: {} events in 2 s ({} truths, stamps {:.2}–{:.2} s), types {kinds:?}",
        evs.len(),
        stamps.len(),
        stamps[0] as f64 / 1e9,
        stamps[stamps.len() - 1] as f64 / 1e9
    );

    // The latest value: at least as new as the stream's last.
    let (code, out) = run_line(&lines[3], &subs, t);
    assert_eq!(code, Some(0));
    let latest = cached_truth(&out, &truth_key);
    assert!(latest.stamp_ns >= *stamps.last().unwrap(), "{out}");

    // After the chase the cache holds the last tick's truth.
    let report = chase.report(Duration::from_secs(60));
    let (code, out) = run_line(&lines[3], &subs, t);
    assert_eq!(code, Some(0));
    let last = cached_truth(&out, &truth_key);
    let steps = report["steps"].as_u64().unwrap();
    let final_s = (steps - 1) as f64 * PERIOD_S;
    assert!(
        (last.stamp_ns as f64 / 1e9 - final_s).abs() < 1e-6,
        "cached truth at {} ns, last tick at {final_s} s",
        last.stamp_ns
    );
}

/// A router with REST on port `rest` (and zenoh on a free port), stderr to `log`.
fn router(rest: &str, log: &std::path::Path) -> Command {
    let mut c = Command::new(bin("atoc"));
    c.args(["router", "--listen"])
        .arg(format!("tcp/127.0.0.1:{}", free_port()))
        .args(["--rest-http-port", rest])
        .env("RUST_LOG", "warn")
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap());
    c
}

#[test]
fn a_rest_port_in_use_is_an_error_and_sigterm_stops_the_router_with_a_stream_open() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let log = dir.join(format!("rest-router-{}.log", std::process::id()));

    // The port is taken: an error at once, no panic.
    let held = TcpListener::bind("127.0.0.1:0").unwrap();
    let taken = held.local_addr().unwrap().to_string();
    let t0 = Instant::now();
    let mut c = KillOnDrop(
        router(&taken, &log)
            .args(["--run-for-s", "30"])
            .spawn()
            .unwrap(),
    );
    let status = wait_or_kill(&mut c.0, Duration::from_secs(20)).expect("the router exits");
    let err = std::fs::read_to_string(&log).unwrap();
    assert!(!status.success());
    assert!(
        err.contains(&format!("REST port {taken}")) && err.contains("in use"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    eprintln!(
        "rest: port in use refused in {:?}: {}",
        t0.elapsed(),
        err.lines().next().unwrap()
    );
    drop(held);

    // SIGTERM while a client holds an event stream: a clean exit, the stream ends.
    let port = free_port();
    let mut r = KillOnDrop(router(&port.to_string(), &log).spawn().unwrap());
    let url = format!("http://127.0.0.1:{port}");
    let deadline = Instant::now() + Duration::from_secs(20);
    while !Command::new("curl")
        .args(["-sf", "-o", "/dev/null", "--max-time", "2"])
        .arg(format!("{url}/@/*/router"))
        .status()
        .unwrap()
        .success()
    {
        assert!(Instant::now() < deadline, "REST not up after 20 s");
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut stream = KillOnDrop(
        Command::new("curl")
            .args(["-sN", "-H", "Accept: text/event-stream"])
            .arg(format!("{url}/atoc/default/**"))
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    let term = Command::new("kill")
        .args(["-TERM", &r.0.id().to_string()])
        .status()
        .unwrap();
    assert!(term.success());
    let status = wait_or_kill(&mut r.0, Duration::from_secs(10)).expect("stopped within 10 s");
    let stopped = t0.elapsed();
    assert!(status.success(), "router exit {status}");
    let err = std::fs::read_to_string(&log).unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        wait_or_kill(&mut stream.0, Duration::from_secs(5)).is_some(),
        "the event stream did not end with the router"
    );
    eprintln!("rest: SIGTERM with a stream open: router stopped in {stopped:?}");
    let _ = std::fs::remove_file(&log);
}
