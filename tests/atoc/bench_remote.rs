//! `atoc bench remote --quick --json`: its children start, every row gets samples, and the
//! figures are well formed. No timing is asserted (the figures go to docs/bench-remote.md).
//!
//! Needs `compute-node` next to `atoc` (built by `cargo test --workspace`).

use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const TIME_LIMIT: Duration = Duration::from_secs(300);

#[test]
fn bench_remote_quick_json_has_a_sample_in_every_row() {
    let _one_at_a_time = crate::common::procs::serial();
    let atoc = PathBuf::from(env!("CARGO_BIN_EXE_atoc"));
    let node = atoc.with_file_name("compute-node");
    assert!(
        node.exists(),
        "{} not built: run the workspace tests (`cargo test --workspace`)",
        node.display()
    );
    let mut child = Command::new(&atoc)
        .args(["bench", "remote", "--quick", "--json"])
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start atoc bench remote");
    let mut stdout = child.stdout.take().expect("piped stdout");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).map(|_| s)
    });
    let t0 = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("poll the bench") {
            break status;
        }
        if t0.elapsed() > TIME_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("atoc bench remote ran past {TIME_LIMIT:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = reader.join().expect("reader").expect("read stdout");
    assert!(
        status.success(),
        "atoc bench remote failed: {status}\n{out}"
    );

    let rows: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect();
    let what = |r: &serde_json::Value| r["what"].as_str().unwrap_or_default().to_string();
    assert_eq!(what(&rows[0]), "bare_get", "{out}");
    assert!(rows.iter().any(|r| what(r) == "rejected"), "{out}");
    let horizons: Vec<u64> = rows
        .iter()
        .filter(|r| what(r) == "solve")
        .map(|r| r["horizon"].as_u64().expect("a solve row has a horizon"))
        .collect();
    assert_eq!(horizons, [10, 30, 60, 100], "{out}");
    for r in &rows {
        let num = |k: &str| {
            r[k].as_f64()
                .unwrap_or_else(|| panic!("{k} missing or not a number in {r}"))
        };
        assert!(r["samples"].as_u64().unwrap_or(0) > 0, "no samples: {r}");
        for k in [
            "rtt_p50_us",
            "rtt_p99_us",
            "overhead_p50_us",
            "overhead_p99_us",
        ] {
            assert!(num(k).is_finite() && num(k) >= 0.0, "{k} < 0 in {r}");
        }
        assert!(num("rtt_p99_us") >= num("rtt_p50_us"), "{r}");
        assert!(num("overhead_over_floor_p50") > 0.0, "{r}");
        if what(r) == "solve" {
            assert!(num("solve_p50_us") >= 0.0, "{r}");
        }
    }
}
