//! `atoc plot` on a recording of `atoc run --record`, and `atoc run --plots`: the figures are
//! written, valid, and say what the run's own report says.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common::procs::serial;
use crate::common::{readme, scratch};

const STEMS: [&str; 5] = [
    "paths",
    "errors_ugv0",
    "wheels_ugv0",
    "horizon_ugv0",
    "solve_times_ugv0",
];

/// Runs `cmd` to its end within `limit` (killed past it, failing the test); stdout and stderr
/// go to files in `dir` and come back as text.
fn run_bounded(mut cmd: Command, dir: &Path, name: &str, limit: Duration) -> (String, String) {
    let (out_path, err_path) = (
        dir.join(format!("{name}.out")),
        dir.join(format!("{name}.err")),
    );
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{name} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let read = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
    let (out, err) = (read(&out_path), read(&err_path));
    assert!(status.success(), "{name}: {status}\n{out}\n{err}");
    (out, err)
}

fn atoc(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_atoc"));
    c.args(args).env("RUST_LOG", "warn");
    c
}

/// Every figure in `dir` as a decodable PNG and an SVG that parses; returns each SVG's texts.
fn check_figures(dir: &Path) -> Vec<(String, Vec<String>)> {
    STEMS
        .iter()
        .map(|stem| {
            let png = dir.join(format!("{stem}.png"));
            let file = std::fs::File::open(&png).unwrap_or_else(|e| panic!("{stem}.png: {e}"));
            let info = png::Decoder::new(std::io::BufReader::new(file))
                .read_info()
                .unwrap_or_else(|e| panic!("{stem}.png: {e}"));
            let (w, h) = (info.info().width, info.info().height);
            assert!(w >= 900 && h >= 500, "{stem}.png is {w}x{h}");
            let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
            let doc = roxmltree::Document::parse(&svg)
                .unwrap_or_else(|e| panic!("{stem}.svg is not XML: {e}"));
            let texts = doc
                .descendants()
                .filter(|n| n.has_tag_name("text"))
                .filter_map(|n| n.text())
                .map(|t| t.trim().to_owned())
                .collect();
            (stem.to_string(), texts)
        })
        .collect()
}

fn assert_has(figs: &[(String, Vec<String>)], stem: &str, want: &str) {
    let (_, texts) = figs.iter().find(|(s, _)| s == stem).unwrap();
    assert!(
        texts.iter().any(|t| t.contains(want)),
        "{stem}: no {want:?} in {texts:?}"
    );
}

#[test]
fn plot_of_a_recorded_run_agrees_with_the_runs_report() {
    let _one_at_a_time = serial();
    let dir = scratch("plot-recorded");
    let (rec, summary, out) = (dir.join("run.mcap"), dir.join("s.json"), dir.join("fig"));
    let (rec_s, summary_s, out_s) = (
        rec.to_str().unwrap(),
        summary.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let args = [
        "run",
        "--duration-s",
        "20",
        "--record",
        rec_s,
        "--summary-json",
        summary_s,
    ];
    run_bounded(atoc(&args), &dir, "run", Duration::from_secs(180));
    let (printed, _) = run_bounded(
        atoc(&["plot", rec_s, "--out", out_s]),
        &dir,
        "plot",
        Duration::from_secs(120),
    );
    assert_eq!(printed.lines().count(), 2 * STEMS.len(), "{printed}");
    let figs = check_figures(&out);

    // The figures' numbers are the run's: world-sim's scores, the agent's steps and solves.
    let s: Value = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    let pos_cm = 100.0 * s["position_error_rms_m"].as_f64().unwrap();
    let head = s["heading_error_rms_rad"].as_f64().unwrap();
    assert_has(
        &figs,
        "errors_ugv0",
        &format!("RMS after 5 s: {pos_cm:.2} cm"),
    );
    assert_has(
        &figs,
        "errors_ugv0",
        &format!("RMS after 5 s: {head:.3} rad"),
    );
    let onboard = s["onboard_solves"].as_u64().unwrap();
    assert_has(
        &figs,
        "solve_times_ugv0",
        &format!("onboard: {onboard} solves"),
    );
    assert_has(&figs, "horizon_ugv0", &format!("N* of {onboard} periods"));
    assert_has(&figs, "wheels_ugv0", "= -10, 10 rad/s");
    assert_has(&figs, "wheels_ugv0", "out of bounds: 0 commands");
    assert_has(&figs, "paths", "robot ugv0");

    // The trace scores the recording exactly as world-sim scored the run.
    let recording = atoc_inspect::recording::read(&rec).unwrap();
    let trace =
        atoc_plot::ChaseTrace::from_messages(recording.messages.iter().map(|r| (&r.key, &r.msg)));
    assert_eq!(trace.counts.mismatched + trace.counts.other_world, 0);
    let score = atoc_plot::series::score(
        &trace.uav,
        &trace.robots["ugv0"],
        &atoc_world_sim::ScoreConfig::default(),
    );
    let world = &s["scores"]["ugv0"];
    assert_eq!(score.samples, world["samples"].as_u64().unwrap());
    let rms = world["position_error_rms_m"].as_f64().unwrap();
    assert!((score.position_error_rms_m - rms).abs() <= 1e-12 * rms.max(1.0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_readme_plots_block_runs_as_written() {
    let _one_at_a_time = serial();
    let dir = scratch("plot-readme");
    let (plots, rec) = (dir.join("figures"), dir.join("chase.mcap"));
    let plots_slash = format!("{}/", plots.display());
    let subs = [
        ("figures/", plots_slash.as_str()),
        ("chase.mcap", rec.to_str().unwrap()),
    ];
    let started = std::time::SystemTime::now();
    let lines = readme::block("plots");
    assert!(lines.iter().any(|l| l.contains("--plots")));
    assert!(lines.iter().any(|l| l.contains("atoc plot")));
    for (i, line) in lines.iter().enumerate() {
        let _ = std::fs::remove_dir_all(&plots);
        let cmd = readme::shell(line, &subs);
        run_bounded(cmd, &dir, &format!("line{i}"), Duration::from_secs(300));
        if line.contains("--plots") || line.contains("atoc plot") {
            let figs = check_figures(&plots);
            assert_has(&figs, "errors_ugv0", "RMS after 5 s:");
        }
    }
    // `--plots` without `--record` leaves no recording behind.
    let left: Vec<_> = std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name().to_string_lossy().to_string();
            let new = e
                .metadata()
                .and_then(|m| m.modified())
                .is_ok_and(|t| t >= started);
            n.starts_with("atoc-run-") && n.ends_with(".mcap") && new
        })
        .map(|e| e.file_name())
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plot_of_a_file_that_is_not_a_recording_fails_clearly() {
    let dir = scratch("plot-bad");
    let bad = dir.join("bad.mcap");
    std::fs::write(&bad, b"not an mcap file").unwrap();
    let out = crate::common::atoc(&[
        "plot",
        bad.to_str().unwrap(),
        "--out",
        dir.join("f").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("reading the recording"), "{err}");
    assert!(!dir.join("f").exists(), "no figures from a bad file");
    let _ = std::fs::remove_dir_all(&dir);
}
