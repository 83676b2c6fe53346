//! The run's figures as files: valid PNG and SVG, with their titles and series.

use atoc_plot::{ChaseTrace, FigureConfig, run_figures, write_run_figures};

use crate::common::{png_size, svg_texts, synthetic, temp_dir};

const STEMS: [&str; 5] = [
    "paths",
    "errors_r1",
    "wheels_r1",
    "horizon_r1",
    "solve_times_r1",
];

#[test]
fn every_figure_is_written_as_png_and_svg() {
    let dir = temp_dir("figures");
    let trace = ChaseTrace::from_messages(synthetic(3.0));
    let mut cfg = FigureConfig::default();
    cfg.score.transient_s = 2.0;
    let files = write_run_figures(&trace, &cfg, &dir.join("out")).unwrap();
    assert_eq!(files.len(), 2 * STEMS.len());
    let sizes: Vec<(u32, u32)> = run_figures(&trace, &cfg)
        .iter()
        .map(atoc_plot::Figure::size)
        .collect();
    for (stem, size) in STEMS.iter().zip(sizes) {
        let png = dir.join("out").join(format!("{stem}.png"));
        assert_eq!(png_size(&png), size, "{stem}");
        let texts = svg_texts(&dir.join("out").join(format!("{stem}.svg")));
        assert!(!texts.is_empty(), "{stem}: no text");
    }
    let texts = |stem: &str| svg_texts(&dir.join("out").join(format!("{stem}.svg")));
    let has = |stem: &str, want: &str| {
        let t = texts(stem);
        assert!(
            t.iter().any(|s| s.contains(want)),
            "{stem}: no {want:?} in {t:?}"
        );
    };
    has("paths", "x–y paths of the target and the robot");
    has("paths", "target (the quadrotor's");
    has("paths", "robot r1");
    has("paths", "x [m]");
    has("errors_r1", "Tracking errors of r1");
    // The synthetic robot trails by 10 cm and is turned by 0.2 rad.
    has("errors_r1", "RMS after 2 s: 10.00 cm");
    has("errors_r1", "max after 2 s: 10.00 cm");
    has("errors_r1", "RMS after 2 s: 0.200 rad");
    has("errors_r1", "end of the transient");
    has("errors_r1", "heading alignment error modulo π");
    has("wheels_r1", "= -10, 10 rad/s");
    has("wheels_r1", "out of bounds: 1 commands");
    has("wheels_r1", "out of bounds: 0 commands");
    has("horizon_r1", "N* of 76 periods");
    has("horizon_r1", "(none planned in 0)");
    has("horizon_r1", "fallback onboard (1)");
    has("horizon_r1", "held previous (1)");
    has("horizon_r1", "n1");
    has("solve_times_r1", "period T_s = 40 ms");
    has("solve_times_r1", "n1: 49 solves");
    has("solve_times_r1", "p50 12.00 ms, p95 12.00 ms");
    has("solve_times_r1", "onboard: 26 solves");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_empty_trace_still_gives_the_paths_figure_saying_no_data() {
    let dir = temp_dir("empty");
    let trace = ChaseTrace::default();
    let files = write_run_figures(&trace, &FigureConfig::default(), &dir).unwrap();
    assert_eq!(files.len(), 2);
    let size = atoc_plot::Figure::size(&run_figures(&trace, &FigureConfig::default())[0]);
    assert_eq!(png_size(&dir.join("paths.png")), size);
    let texts = svg_texts(&dir.join("paths.svg"));
    assert!(texts.iter().any(|t| t.contains("x–y paths")));
    assert!(texts.iter().any(|t| t == "no data"), "{texts:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_robot_without_decisions_gets_no_data_panels() {
    let dir = temp_dir("nodata");
    let msgs: Vec<_> = synthetic(1.0)
        .into_iter()
        .filter(|(_, m)| !matches!(m, atoc_protocol::Message::Decision(_)))
        .collect();
    let trace = ChaseTrace::from_messages(msgs);
    write_run_figures(&trace, &FigureConfig::default(), &dir).unwrap();
    for stem in ["horizon_r1", "solve_times_r1"] {
        let texts = svg_texts(&dir.join(format!("{stem}.svg")));
        assert!(texts.iter().any(|t| t == "no data"), "{stem}: {texts:?}");
    }
    let texts = svg_texts(&dir.join("errors_r1.svg"));
    assert!(!texts.iter().any(|t| t == "no data"), "{texts:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
