//! `atoc train` end to end on a tiny configuration, then a chase with its model (audited), and
//! the shipped train config.

use atoc::train::{DEFAULT_TRAIN_TOML, TrainConfig};
use serde_json::Value;

use crate::common::atoc;

const TINY: &str = r#"
scenarios = ["thesis"]
workers = 2
[generator]
horizons = [5, 10]
samples_per_horizon = 80
validation_fraction = 0.25
[generator.random]
evolution_steps = 4
[generator.educated]
samples_per_point = 4
[gp.fit]
subset_size = 60
restarts = 1
screen_size = 20
max_iter = 20
[gp.solver]
kind = "cholesky"
"#;

#[test]
fn the_shipped_train_config_parses_and_spells_out_the_defaults() {
    let _one_at_a_time = crate::common::procs::serial();
    let cfg = TrainConfig::from_toml_str(DEFAULT_TRAIN_TOML).unwrap();
    assert_eq!(cfg, TrainConfig::default());
    cfg.generator.validate().unwrap();
    assert!(TrainConfig::from_toml_str("[generator]\nsamples = 3").is_err());
}

#[test]
fn train_then_chase_with_the_model() {
    let _one_at_a_time = crate::common::procs::serial();
    let dir = std::env::temp_dir().join(format!("atoc-train-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("train.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let out_dir = dir.join("out");
    let (c, o) = (cfg.to_str().unwrap(), out_dir.to_str().unwrap());
    let out = atoc(&["train", "--config", c, "--out", o, "--no-progress"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "dataset.csv",
        "allocator-model.json",
        "validation.json",
        "validation.md",
        "validation_N5.svg",
        "validation_N10.svg",
        "validation_N5.png",
        "validation_N10.png",
    ] {
        assert!(out_dir.join(f).is_file(), "{f} missing");
    }
    let report: Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("validation.json")).unwrap()).unwrap();
    let rows = report["validation"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for r in rows {
        let mse = r["mse"].as_array().unwrap();
        let rmse = r["rmse"].as_array().unwrap();
        for (m, s) in mse.iter().zip(rmse) {
            let (m, s) = (m.as_f64().unwrap(), s.as_f64().unwrap());
            assert!(m.is_finite() && m >= 0.0);
            assert!((s * s - m).abs() <= 1e-12 * m.max(1.0));
        }
    }
    assert_eq!(report["dataset_reused"], Value::Bool(false));

    // A second run reuses the dataset.
    let out = atoc(&["train", "--config", c, "--out", o, "--no-progress"]);
    assert!(out.status.success());
    let report: Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("validation.json")).unwrap()).unwrap();
    assert_eq!(report["dataset_reused"], Value::Bool(true));

    let model = out_dir.join("allocator-model.json");
    let summary = dir.join("summary.json");
    let out = atoc(&[
        "run",
        "--model",
        model.to_str().unwrap(),
        "--audit",
        "--duration-s",
        "3",
        "--modeled-timing",
        "--summary-json",
        summary.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: Value = serde_json::from_slice(&std::fs::read(&summary).unwrap()).unwrap();
    assert_eq!(s["policy"], "allocator");
    let a = &s["agents"][0]["allocator"];
    let decisions = a["decisions"].as_u64().unwrap();
    assert!(decisions > 50, "{a}");
    let chosen: u64 = a["choices"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(n, c)| {
            assert!(n == "5" || n == "10", "horizon {n} is not the model's");
            c.as_u64().unwrap()
        })
        .sum();
    assert_eq!(chosen, decisions);
    let audit = &a["audit"];
    assert_eq!(audit["steps"].as_u64().unwrap(), decisions);
    assert!(audit["regret_fraction"].as_f64().unwrap() >= 0.0);

    // Calibrating the input term on audited runs writes it into a copy of the model, which
    // then runs.
    let calibrated = dir.join("calibrated.json");
    let out = atoc(&[
        "calibrate",
        "--model",
        model.to_str().unwrap(),
        "--scenarios",
        "thesis,hover_line",
        "--duration-s",
        "3",
        "--write",
        calibrated.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("hover_line") && stdout.contains("pooled"),
        "{stdout}"
    );
    let m: Value = serde_json::from_slice(&std::fs::read(&calibrated).unwrap()).unwrap();
    let cal = &m["meta"]["calibration"];
    assert_eq!(cal["input_offset"].as_array().unwrap().len(), 2, "{cal}");
    assert_eq!(cal["input_offset"][1], 0.0, "N_max's offset is 0");
    assert!(cal["input_scale"].as_f64().unwrap() >= 0.0);
    // One time floor per horizon, from the audited solve times (each took some time).
    let floors = cal["time_floor_s"].as_array().unwrap();
    assert_eq!(floors.len(), 2, "{cal}");
    assert!(floors.iter().all(|f| f.as_f64().unwrap() > 0.0), "{cal}");
    assert!(
        cal["fitted_on"].as_str().unwrap().contains("--seed 101"),
        "{cal}"
    );
    let out = atoc(&[
        "run",
        "--model",
        calibrated.to_str().unwrap(),
        "--duration-s",
        "2",
        "--modeled-timing",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // A model trained for another CPU factor or other NMPC weights is refused, clearly.
    let shipped = atoc::run::DEFAULT_RUN_TOML;
    assert!(shipped.contains("cpu_factor = 5.0") && shipped.contains("r_right = 0.1"));
    for (edit, why) in [
        (
            shipped.replace("cpu_factor = 5.0", "cpu_factor = 2.0"),
            "cpu_factor",
        ),
        (
            shipped.replace("r_right = 0.1", "r_right = 0.2"),
            "NMPC settings",
        ),
    ] {
        let run_cfg = dir.join("run.toml");
        std::fs::write(&run_cfg, edit).unwrap();
        let out = atoc(&[
            "run",
            "--config",
            run_cfg.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
            "--duration-s",
            "1",
        ]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(why), "{why}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
