//! `atoc echo` against a live chase, postcard and JSON: every line decodes to the values the
//! services sent, garbage put by the test is printed as undecodable and counted while echo
//! goes on; and the latency from put to print (a figure, printed, not asserted).

use std::process::{Command, Stdio};
use std::time::Duration;

use atoc_protocol::{ClockTick, Message, WireFormat, encode, encoding_for};
use serde_json::Value;

use super::{KillOnDrop, Lines, client, interrupt, wait};
use crate::common::chase::{ChaseOpts, LiveChase};
use crate::common::procs::{Procs, bin, free_port};

/// `atoc echo` as a client of `endpoint`, output piped.
fn echo(endpoint: &str, args: &[&str]) -> KillOnDrop {
    KillOnDrop(
        Command::new(bin("atoc"))
            .args(["echo", "--mode", "client", "--connect", endpoint])
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting atoc echo"),
    )
}

/// Garbage on `key`: a bad postcard payload, JSON of no message, and a foreign encoding.
async fn put_garbage(session: &zenoh::Session, key: &str) {
    let junk: [(&[u8], &str); 3] = [
        (&[0xff, 0xff, 0xff, 0x01], "application/postcard"),
        (
            br#"{"version":2,"message":{"NoSuchType":{}}}"#,
            "application/json",
        ),
        (b"hello", "text/plain"),
    ];
    for (bytes, encoding) in junk {
        session
            .put(key, bytes.to_vec())
            .encoding(encoding)
            .await
            .expect("put garbage");
    }
}

fn echo_live_chase(format: &'static str, world: &str) {
    let _one_at_a_time = crate::common::procs::serial();
    let opts = ChaseOpts {
        format,
        duration_s: 4.0,
        ..ChaseOpts::default()
    };
    let mut chase = LiveChase::services(world, &opts);
    let mut e = echo(&chase.endpoint, &[&format!("atoc/{world}/**")]);
    let mut lines = Lines::of(&mut e.0);
    // The node publishes its load before the world starts: echo is subscribed once it shows.
    assert!(
        lines.wait_for(Duration::from_secs(20), |l| l.contains("/load")),
        "echo printed no node load"
    );
    chase.start_world(&opts);
    let junk_key = format!("atoc/{world}/junk");
    let rt = tokio::runtime::Runtime::new().unwrap();
    let session = rt.block_on(client(&chase.endpoint));
    assert!(
        lines.wait_for(Duration::from_secs(30), |l| l.contains("/cmd")),
        "no command printed"
    );
    rt.block_on(put_garbage(&session, &junk_key));
    let report = chase.report(Duration::from_secs(120));
    std::thread::sleep(Duration::from_millis(300));
    rt.block_on(async {
        let _ = session.close().await;
    });
    interrupt(&e.0);
    let status = wait(&mut e.0, Duration::from_secs(15));
    lines.drain(Duration::from_secs(5));
    let mut err = String::new();
    std::io::Read::read_to_string(e.0.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "echo: {status}: {err}");

    let json = lines.json();
    let of = |suffix: &str| -> Vec<&Value> {
        let key = format!("atoc/{world}/{suffix}");
        json.iter().filter(|v| v["key"] == key.as_str()).collect()
    };
    // Every command decodes, from ugv0, in order, in the chase's format.
    let cmds = of("ugv/ugv0/cmd");
    let want_encoding = format!("application/{format};WheelCmd");
    for c in &cmds {
        assert_eq!(c["kind"], "WheelCmd", "{c}");
        assert_eq!(c["encoding"], want_encoding.as_str(), "{c}");
        assert_eq!(c["message"]["robot"], "ugv0", "{c}");
        assert!(c["message"]["omega_dr_radps"].as_f64().unwrap().is_finite());
    }
    let seqs: Vec<u64> = cmds
        .iter()
        .map(|c| c["message"]["seq"].as_u64().unwrap())
        .collect();
    assert!(
        seqs.windows(2).all(|w| w[1] > w[0]),
        "seq increases: {seqs:?}"
    );
    let steps = report["steps"].as_u64().unwrap();
    assert!(
        cmds.len() as u64 >= steps - 1,
        "{} commands for {steps} ticks",
        cmds.len()
    );
    // Every truth sample and tick, with the values world-sim sent.
    let truth = of("truth/uav");
    assert_eq!(
        truth.len() as u64,
        report["truth_samples"].as_u64().unwrap()
    );
    let ticks = of("clock");
    assert_eq!(ticks.len() as u64, steps);
    let tick_steps: Vec<u64> = ticks
        .iter()
        .map(|t| t["message"]["step"].as_u64().unwrap())
        .collect();
    assert_eq!(tick_steps, (0..steps).collect::<Vec<_>>(), "ticks 0, 1, …");
    // The garbage: printed as such, counted, and echo went on printing commands after it.
    let junk = of("junk");
    assert_eq!(junk.len(), 3, "{junk:?}");
    for j in &junk {
        assert!(j["error"].as_str().is_some_and(|e| !e.is_empty()), "{j}");
        assert!(
            j["bytes"].as_u64().unwrap() > 0 && j.get("message").is_none(),
            "{j}"
        );
    }
    assert_eq!(junk[2]["base64"], "aGVsbG8=", "the payload, base64");
    let pos = |pred: &dyn Fn(&Value) -> bool| json.iter().rposition(pred).unwrap();
    let last_junk = pos(&|v| v["key"] == junk_key.as_str());
    let last_cmd = pos(&|v| v["kind"] == "WheelCmd");
    assert!(last_cmd > last_junk, "echo kept going after the garbage");
    let undecodable = json.iter().filter(|v| v.get("error").is_some()).count();
    assert_eq!(undecodable, 3, "only the garbage is undecodable");
    assert!(
        err.contains(&format!("{} samples", json.len())) && err.contains("3 undecodable"),
        "counts on stderr: {err}"
    );
}

#[test]
fn echo_decodes_a_live_postcard_chase() {
    echo_live_chase("postcard", "t_echo_pc");
}

#[test]
fn echo_decodes_a_live_json_chase() {
    echo_live_chase("json", "t_echo_json");
}

/// Put (stamped with wall time) to line read from echo's stdout, through a router, p50.
#[test]
fn echo_latency_put_to_print() {
    let _one_at_a_time = crate::common::procs::serial();
    let world = "t_echo_lat";
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs::default();
    procs.spawn_router(&endpoint, world);
    let key = format!("atoc/{world}/clock");
    const N: u64 = 400;
    let mut e = echo(&endpoint, &[&key]);
    let mut lines = Lines::of(&mut e.0);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let session = rt.block_on(client(&endpoint));
    let tick = |step: u64| {
        Message::from(ClockTick {
            stamp_ns: atoc_inspect::sample::wall_ns(),
            step,
            period_ns: 1,
        })
    };
    // Until echo shows the first (its subscription has reached the router), then N paced.
    let mut seen = false;
    for _ in 0..100 {
        let m = tick(u64::MAX);
        let bytes = encode(&m, WireFormat::Postcard);
        rt.block_on(async {
            session
                .put(&key, bytes)
                .encoding(encoding_for(&m, WireFormat::Postcard))
                .await
                .unwrap()
        });
        if lines.wait_for(Duration::from_millis(200), |_| true) {
            seen = true;
            break;
        }
    }
    assert!(seen, "echo printed nothing");
    lines.all.clear();
    for step in 0..N {
        let m = tick(step);
        let bytes = encode(&m, WireFormat::Postcard);
        rt.block_on(async {
            session
                .put(&key, bytes)
                .encoding(encoding_for(&m, WireFormat::Postcard))
                .await
                .unwrap();
            tokio::time::sleep(Duration::from_millis(5)).await;
        });
    }
    std::thread::sleep(Duration::from_millis(300));
    interrupt(&e.0);
    let status = wait(&mut e.0, Duration::from_secs(15));
    assert!(status.success(), "{status}");
    lines.drain(Duration::from_secs(5));
    rt.block_on(async {
        let _ = session.close().await;
    });
    let mut lat_us: Vec<f64> = lines
        .all
        .iter()
        .filter_map(|(l, read_ns)| {
            let v: Value = serde_json::from_str(l).unwrap();
            let step = v["message"]["step"].as_u64()?;
            (step != u64::MAX)
                .then(|| (*read_ns as f64 - v["message"]["stamp_ns"].as_f64().unwrap()) / 1e3)
        })
        .collect();
    assert_eq!(lat_us.len() as u64, N, "every sample printed");
    lat_us.sort_by(f64::total_cmp);
    let p = |q: f64| lat_us[((lat_us.len() - 1) as f64 * q).round() as usize];
    println!(
        "atoc echo latency, put -> line read, through a router on loopback, {} samples: \
         p50 {:.0} us, p90 {:.0} us, p99 {:.0} us, max {:.0} us",
        lat_us.len(),
        p(0.5),
        p(0.9),
        p(0.99),
        p(1.0)
    );
}
