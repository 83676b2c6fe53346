//! Recordings: `atoc run --record` read back against the run's own summary, with
//! `atoc_inspect::recording::read` and with the plain `mcap` reader; `atoc record` on a live
//! chase, ended by Ctrl-C. Both are the README's `record` block, run as written.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Stdio;
use std::time::Duration;

use atoc_inspect::recording::{self, Recording};
use atoc_protocol::{KeyKind, MessageKind, parse_key};
use serde_json::Value;

use super::{KillOnDrop, interrupt, scratch, wait};
use crate::common::chase::{ChaseOpts, LiveChase};
use crate::common::readme::{block, shell};

/// Messages per key.
fn per_key(r: &Recording) -> BTreeMap<String, u64> {
    let mut n = BTreeMap::new();
    for m in &r.messages {
        *n.entry(m.key.clone()).or_insert(0) += 1;
    }
    n
}

/// The key of the one channel of `kind` (e.g. `"TruthUav"` for `truth/uav`).
fn key_of(r: &Recording, pred: impl Fn(&KeyKind) -> bool) -> String {
    let keys: BTreeSet<&str> = r
        .messages
        .iter()
        .map(|m| m.key.as_str())
        .filter(|k| pred(&parse_key(k).unwrap().kind))
        .collect();
    assert_eq!(keys.len(), 1, "one such key: {keys:?}");
    keys.into_iter().next().unwrap().to_string()
}

fn count(n: &BTreeMap<String, u64>, key: &str) -> u64 {
    n.get(key).copied().unwrap_or(0)
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

#[test]
fn run_record_reads_back_against_the_run_summary() {
    let _one_at_a_time = crate::common::procs::serial();
    let dir = scratch("run-record");
    let (mcap_path, summary_path) = (dir.join("chase.mcap"), dir.join("summary.json"));
    let lines = block("record");
    let line = &lines[0];
    assert!(line.contains("atoc run"), "{line}");
    let (m, s) = (
        mcap_path.display().to_string(),
        summary_path.display().to_string(),
    );
    let started_ns = atoc_inspect::sample::wall_ns();
    let mut child = shell(line, &[("chase.mcap", &m), ("summary.json", &s)])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let status = wait(&mut child, Duration::from_secs(300));
    assert!(status.success(), "{line}: {status}");
    let ended_ns = atoc_inspect::sample::wall_ns();
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(&summary_path).unwrap())
        .expect("summary JSON");

    let r = recording::read(&mcap_path).expect("the recording reads back");
    assert_eq!(r.world, "default");
    let n = per_key(&r);
    // One channel per key the run publishes: every message key but the solve queries.
    let mut kinds: Vec<&str> = n
        .keys()
        .map(|k| match parse_key(k).unwrap().kind {
            KeyKind::TruthUav => "truth/uav",
            KeyKind::TruthUgv { .. } => "truth/ugv",
            KeyKind::Encoders { .. } => "encoders",
            KeyKind::WheelCmd { .. } => "cmd",
            KeyKind::CameraUgv { .. } => "camera/ugv",
            KeyKind::CameraUav { .. } => "camera/uav",
            KeyKind::ComputeLoad { .. } => "load",
            KeyKind::Decision { .. } => "decision",
            KeyKind::Clock => "clock",
            other => panic!("unexpected key {k}: {other:?}"),
        })
        .collect();
    kinds.sort_unstable();
    assert_eq!(
        kinds,
        [
            "camera/uav",
            "camera/ugv",
            "clock",
            "cmd",
            "decision",
            "encoders",
            "load",
            "truth/uav",
            "truth/ugv"
        ]
    );

    // Message counts against the summary: nothing lost in lockstep.
    let world = &summary["world"];
    let agent = &summary["agents"][0];
    let key = |p: fn(&KeyKind) -> bool| count(&n, &key_of(&r, p));
    assert_eq!(key(|k| *k == KeyKind::Clock), u(&summary["steps"]), "ticks");
    assert_eq!(
        key(|k| *k == KeyKind::TruthUav),
        u(&world["truth_samples"]),
        "truth samples"
    );
    assert_eq!(
        key(|k| matches!(k, KeyKind::TruthUgv { .. })),
        u(&world["truth_samples"]),
        "one robot truth per truth sample"
    );
    assert_eq!(
        key(|k| matches!(k, KeyKind::Encoders { .. })),
        u(&world["encoder_readings"])
    );
    let decisions = key(|k| matches!(k, KeyKind::Decision { .. }));
    assert_eq!(
        decisions,
        u(&agent["steps"]),
        "one decision per period served"
    );
    let cmds = key(|k| matches!(k, KeyKind::WheelCmd { .. }));
    assert_eq!(cmds, decisions, "one command per decision");
    assert_eq!(cmds, u(&summary["steps"]), "a command per tick");
    // The world ends at its last tick without waiting for that tick's command.
    assert_eq!(
        u(&world["commands_applied"]) + u(&world["rejected_commands"]),
        cmds - 1,
        "the world took every recorded command but the last"
    );
    let node_published = key(|k| matches!(k, KeyKind::CameraUgv { .. }))
        + key(|k| matches!(k, KeyKind::CameraUav { .. }))
        + key(|k| matches!(k, KeyKind::ComputeLoad { .. }));
    assert_eq!(node_published, u(&summary["compute_node"]["published"]));

    // Time order: simulated log times never go back on a channel; publish times are wall
    // times of this run.
    let mut last: BTreeMap<&str, u64> = BTreeMap::new();
    for m in &r.messages {
        let prev = last.insert(&m.key, m.log_time_ns).unwrap_or(0);
        assert!(
            m.log_time_ns >= prev,
            "{}: {} after {prev}",
            m.key,
            m.log_time_ns
        );
        assert_eq!(
            Some(m.log_time_ns),
            m.msg.stamp_ns(),
            "{}: log time = stamp",
            m.key
        );
        assert!(
            (started_ns..=ended_ns).contains(&m.publish_time_ns),
            "{}",
            m.key
        );
    }
    let sim_end_ns = (summary["sim_time_s"].as_f64().unwrap() * 1e9).round() as u64;
    assert_eq!(
        last[key_of(&r, |k| *k == KeyKind::Clock).as_str()],
        sim_end_ns
    );

    // The plain MCAP reader: the contract's encodings, schemas that are JSON Schemas of
    // objects naming every field, messages that deserialize into their protocol struct.
    let bytes = std::fs::read(&mcap_path).unwrap();
    let summary_rec = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary_rec.channels.len(), n.len(), "one channel per key");
    let mut plain = 0u64;
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        let schema = msg
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(msg.channel.message_encoding, "json");
        assert_eq!(schema.encoding, "jsonschema");
        let kind: MessageKind = schema.name.parse().expect("schema name is a message type");
        let js: Value = serde_json::from_slice(&schema.data).expect("schema is JSON");
        assert_eq!(js["type"], "object", "{}", schema.name);
        let props = js["properties"].as_object().expect("properties");
        let value: Value = serde_json::from_slice(&msg.data).unwrap();
        let fields = value.as_object().expect("a message is an object");
        for f in fields.keys() {
            assert!(
                props.contains_key(f),
                "{}: {f} not in its schema",
                schema.name
            );
        }
        for req in js["required"].as_array().into_iter().flatten() {
            assert!(
                fields.contains_key(req.as_str().unwrap()),
                "{}: {req}",
                schema.name
            );
        }
        let typed = atoc_inspect::kinds::from_json(kind, &msg.data).expect("its struct");
        assert_eq!(typed.kind(), kind);
        plain += 1;
    }
    assert_eq!(plain, r.messages.len() as u64);
    let meta = &summary_rec.metadata_indexes;
    assert!(
        meta.iter().any(|m| m.name == "atoc"),
        "atoc metadata indexed"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn record_a_live_chase_until_ctrl_c() {
    let _one_at_a_time = crate::common::procs::serial();
    let world = "t_record_live";
    let dir = scratch("record-live");
    let path = dir.join("chase.mcap");
    let opts = ChaseOpts {
        duration_s: 6.0,
        ..ChaseOpts::default()
    };
    let mut chase = LiveChase::services(world, &opts);
    let addr = chase.endpoint.trim_start_matches("tcp/").to_string();
    let lines = block("record");
    let line = lines
        .iter()
        .find(|l| l.contains("atoc record"))
        .expect("an atoc record line");
    let p = path.display().to_string();
    let mut rec = KillOnDrop(
        shell(line, &[("ROUTER_ADDR:7447", &addr), ("chase.mcap", &p)])
            .env("ATOC_WORLD", world)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    // The file is created before the subscriber is declared: give that time to reach the
    // router, then start the world.
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while !path.exists() {
        assert!(std::time::Instant::now() < deadline, "{line}: no file");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(700));
    chase.start_world(&opts);
    let report = chase.report(Duration::from_secs(120));
    std::thread::sleep(Duration::from_millis(300));
    interrupt(&rec.0);
    let status = wait(&mut rec.0, Duration::from_secs(20));
    let mut err = String::new();
    std::io::Read::read_to_string(rec.0.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{line}: {status}: {err}");
    assert!(err.contains("atoc record: "), "{err}");

    let r = recording::read(&path).expect("a complete recording after Ctrl-C");
    assert_eq!(r.world, world);
    let n = per_key(&r);
    let truth = count(&n, &format!("atoc/{world}/truth/uav"));
    let ticks = count(&n, &format!("atoc/{world}/clock"));
    println!("recorded {} messages: {n:?}", r.messages.len());
    assert_eq!(truth, u(&report["truth_samples"]), "every truth sample");
    assert_eq!(ticks, u(&report["steps"]), "every tick");
    assert!(count(&n, &format!("atoc/{world}/ugv/ugv0/cmd")) >= ticks - 1);
    std::fs::remove_dir_all(&dir).unwrap();
}
