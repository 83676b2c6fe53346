//! The `atoc` binary on the shipped instances and on bad files.

use std::path::{Path, PathBuf};

use atoc::instance::Instance;
use atoc_nmpc::CostFunction;
use serde_json::Value;

use crate::common::atoc;

fn shipped_instances() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("instances");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("instances/ exists")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    v.sort();
    v
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}

#[test]
fn every_shipped_instance_solves_to_a_valid_solution() {
    let files = shipped_instances();
    assert!(
        files.len() >= 4,
        "expected the shipped instances, found {files:?}"
    );
    let mut horizons = std::collections::BTreeSet::new();
    for path in files {
        let out = atoc(&["solve", "--instance", path.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{}: {stderr}", path.display());
        let v: Value = serde_json::from_slice(&out.stdout)
            .unwrap_or_else(|e| panic!("{}: output is not JSON ({e})", path.display()));

        let problem = Instance::read(&path).unwrap().resolve().unwrap();
        let n = problem.horizon;
        horizons.insert(n);
        assert_eq!(v["horizon"].as_u64(), Some(n as u64));
        let u: Vec<f64> = v["inputs"]
            .as_array()
            .expect("inputs")
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect();
        assert_eq!(u.len(), 2 * n, "{}", path.display());
        let (lo, hi) = (
            problem.config.omega_min_radps,
            problem.config.omega_max_radps,
        );
        assert!(
            u.iter().all(|x| *x >= lo && *x <= hi),
            "{}: out of bounds",
            path.display()
        );
        assert_eq!(v["first_input"][0].as_f64(), Some(u[0]));
        assert_eq!(v["first_input"][1].as_f64(), Some(u[1]));

        let st = &v["status"];
        for key in [
            "exit",
            "converged",
            "iterations",
            "projected_gradient_inf",
            "solve_time_s",
        ] {
            assert!(
                !st[key].is_null(),
                "{}: status.{key} missing in {st}",
                path.display()
            );
        }
        assert!(
            st["converged"].as_bool().unwrap(),
            "{}: did not converge: {st}",
            path.display()
        );
        assert_eq!(st["exit"], "converged");

        // The reported cost is J at the printed inputs (recomputed here), and it is no
        // higher than J at the starting point.
        let cost = num(&v, "cost");
        assert!(cost.is_finite() && cost >= 0.0);
        let mut j = CostFunction::new(
            &problem.model,
            &problem.config,
            n,
            &problem.state,
            &problem.target,
        )
        .unwrap();
        let again = j.cost(&u);
        assert!(
            (again - cost).abs() <= 1e-9 * cost.abs().max(1.0),
            "{}: printed cost {cost}, J(u) = {again}",
            path.display()
        );
        let start = problem
            .warm_start
            .clone()
            .unwrap_or_else(|| vec![hi; 2 * n]);
        assert!(
            cost <= j.cost(&start),
            "{}: cost rose from the start",
            path.display()
        );

        // First-order optimality on the box, independently of the solver's own report.
        let mut g = vec![0.0; 2 * n];
        j.cost_and_gradient(&u, &mut g);
        let pg = u
            .iter()
            .zip(&g)
            .map(|(x, gi)| ((x - gi).clamp(lo, hi) - x).abs())
            .fold(0.0, f64::max);
        let tol = problem.config.tolerance * (1.0 + cost);
        assert!(
            pg <= 10.0 * tol,
            "{}: projected gradient {pg} > {tol}",
            path.display()
        );
    }
    for n in [10, 30, 60, 100] {
        assert!(horizons.contains(&n), "no shipped instance with N = {n}");
    }
}

fn temp_dir() -> PathBuf {
    std::env::temp_dir().join(format!("atoc-cli-test-{}", std::process::id()))
}

fn write_temp(name: &str, text: &str) -> PathBuf {
    let dir = temp_dir();
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn bad_instances_fail_with_a_clear_error() {
    let good = r#"{"horizon": 10, "ts_s": 0.04, "state": [0,0,0,0,0,0,0,0,0],
                   "target": [1, 0, 0, 0.1, 0]}"#;
    let cases = [
        ("missing.json", None, "missing.json"),
        (
            "typo.json",
            Some(good.replace("\"target\"", "\"targt\"")),
            "targt",
        ),
        (
            "short.json",
            Some(good.replace("[1, 0, 0, 0.1, 0]", "[1, 0]")),
            "target",
        ),
        (
            "weights.json",
            Some(good.replace(
                "0]}",
                "0], \"params\": {\"nmpc\": {\"weights\": {\"cd\": 1}}}}",
            )),
            "cd",
        ),
        (
            "warm.json",
            Some(good.replace("0]}", "0], \"warm_start\": [1, 2]}")),
            "warm_start",
        ),
        (
            "garbage.json",
            Some("not json".to_string()),
            "parsing instance",
        ),
    ];
    for (name, text, needle) in cases {
        let path = match text {
            Some(t) => write_temp(name, &t),
            None => std::env::temp_dir().join("atoc-cli-test-none").join(name),
        };
        let out = atoc(&["solve", "--instance", path.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name} was accepted");
        assert!(out.stdout.is_empty(), "{name}: printed a solution");
        assert!(
            stderr.contains(needle),
            "{name}: stderr lacks `{needle}`:\n{stderr}"
        );
    }
    std::fs::remove_dir_all(temp_dir()).ok();
}

#[test]
fn bench_rejects_an_unknown_peer() {
    let out = atoc(&["bench", "nmpc", "--peers", "ours,fmincon"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("fmincon"));
}

#[test]
fn bench_json_lines_have_the_documented_fields() {
    // A tiny run (not a timing): N = 10, a 3-step chase, PANOC in-process, and the CasADi
    // peer pointed at a missing interpreter, which must be skipped with a note.
    let out = atoc(&[
        "bench",
        "nmpc",
        "--json",
        "--horizons",
        "10",
        "--steps",
        "3",
        "--repeats",
        "2",
        "--python",
        "/nonexistent/python3",
        "--suite-count",
        "3",
        "--suite-repeats",
        "1",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("ipopt skipped"), "{stderr}");
    let all: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON object per line"))
        .collect();
    // The cold-start suite's rows: our single and multi start, and the reference's best of
    // three starts, each over the 3 instances.
    let (suite, rows): (Vec<Value>, Vec<Value>) =
        all.into_iter().partition(|r| r.get("starts").is_some());
    let starts: Vec<&str> = suite
        .iter()
        .map(|r| r["starts"].as_str().unwrap())
        .collect();
    assert_eq!(starts, ["single", "multi", "best3"], "{suite:?}");
    let no_worse = |r: &Value| r["no_worse"].as_u64().unwrap();
    for r in &suite {
        assert_eq!(r["instances"], 3, "{r}");
        assert_eq!(r["horizon"], 100, "{r}");
        assert!(no_worse(r) <= 3, "{r}");
        assert!(num(r, "p50_ms") <= num(r, "p99_ms") && num(r, "p99_ms") <= num(r, "max_ms"));
    }
    // The multi-start names a winning start for each instance.
    let won: u64 = suite[1]["winners"]
        .as_array()
        .expect("the multi row lists its winners")
        .iter()
        .map(|w| w[1].as_u64().unwrap())
        .sum();
    assert_eq!(won, 3, "{suite:?}");
    assert_eq!(no_worse(&suite[2]), 3, "the reference is its own best");
    // ours and panoc, cold and warm.
    assert_eq!(rows.len(), 4, "{rows:?}");
    for r in &rows {
        for key in ["p50_ms", "p99_ms", "iterations_p50", "cost_p50"] {
            assert!(num(r, key).is_finite(), "{key} in {r}");
        }
        assert_eq!(r["horizon"], 10);
        let mode = r["mode"].as_str().unwrap();
        let samples = r["samples"].as_u64().unwrap();
        assert_eq!(samples, if mode == "cold" { 2 } else { 3 }, "{r}");
        assert!(num(r, "p50_ms") <= num(r, "p99_ms"));
        if r["solver"] == "panoc" {
            assert!(num(r, "ratio_p50_vs_ours") > 0.0);
            assert!(r["ours_cost_le_theirs"].as_u64().unwrap() <= r["jobs"].as_u64().unwrap());
        } else {
            assert_eq!(r["solver"], "ours");
        }
    }
}

#[test]
fn shipped_arc_start_is_the_bench_cold_instance() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("instances/arc-start-n100.json");
    let p = Instance::read(&path).unwrap().resolve().unwrap();
    let sc = atoc::bench::chase::ChaseScenario::arc();
    for (a, b) in p.state.iter().zip(sc.agent.iter()) {
        assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0), "{a} vs {b}");
    }
    assert_eq!(p.target.to_array(), sc.target);
}
