//! Synthetic runs whose figures are known in advance, and checks of the written files.

use std::path::{Path, PathBuf};

use atoc_protocol::*;

pub const WORLD: &str = "w";
pub const PERIOD_NS: u64 = 40_000_000;
pub const TRUTH_NS: u64 = 10_000_000;
/// The robot trails the target by this much in x.
pub const OFFSET_M: f64 = 0.1;
/// The robot's heading is the target's, reversed, plus this (alignment error modulo π).
pub const HEADING_OFFSET_RAD: f64 = 0.2;

pub fn keys() -> Keys {
    Keys::new(WORLD).unwrap()
}

pub fn id(s: &str) -> Id {
    Id::new(s).unwrap()
}

/// The target on a circle of radius 2 m at 0.5 m/s for `secs` (still for the first second:
/// no heading to score), a robot `OFFSET_M` behind it, its commands (one past the bounds at
/// 1.0 s) and decisions (N = 30 onboard, then N = 60 on node `n1`, one fallback, one held).
pub fn synthetic(secs: f64) -> Vec<(String, Message)> {
    let k = keys();
    let r = id("r1");
    let mut out: Vec<(String, Message)> = Vec::new();
    let end_ns = (secs * 1e9) as u64;
    let (radius, speed) = (2.0, 0.5);
    let mut t = 0;
    while t <= end_ns {
        let ts = t as f64 * 1e-9;
        let moving = ts >= 1.0;
        let phase = if moving {
            speed * (ts - 1.0) / radius
        } else {
            0.0
        };
        let (x, y) = (radius * phase.cos(), radius * phase.sin());
        let v = if moving { speed } else { 0.0 };
        let (vx, vy) = (-v * phase.sin(), v * phase.cos());
        out.push((
            k.truth_uav(),
            TruthUav {
                stamp_ns: t,
                position_m: [x, y, 1.0],
                attitude_rad: [0.0; 3],
                velocity_mps: [vx, vy, 0.0],
                body_rate_radps: [0.0; 3],
            }
            .into(),
        ));
        let heading = (phase + std::f64::consts::FRAC_PI_2) + std::f64::consts::PI;
        out.push((
            k.truth_ugv(&r),
            TruthUgv {
                stamp_ns: t,
                robot: r.clone(),
                state: [
                    x - OFFSET_M,
                    y,
                    heading + HEADING_OFFSET_RAD,
                    0.0,
                    4.0,
                    0.0,
                    0.0,
                    -3.0,
                    0.0,
                ],
            }
            .into(),
        ));
        if t.is_multiple_of(PERIOD_NS) {
            let step = t / PERIOD_NS;
            out.push((
                k.clock(),
                ClockTick {
                    stamp_ns: t,
                    step,
                    period_ns: PERIOD_NS,
                }
                .into(),
            ));
            let right = if t == 1_000_000_000 { 12.5 } else { 4.0 };
            out.push((
                k.wheel_cmd(&r),
                WheelCmd {
                    robot: r.clone(),
                    seq: step,
                    stamp_ns: t,
                    omega_dr_radps: right,
                    omega_dl_radps: -3.0,
                    delay_ns: 5_000_000,
                }
                .into(),
            ));
            out.push((k.decision(&r), decision(&r, step, t).into()));
        }
        t += TRUTH_NS;
    }
    out
}

/// The decision of period `step`: 30 onboard before 1 s, 60 on `n1` after; step 30 falls back,
/// step 31 holds.
pub fn decision(r: &Id, step: u64, t: u64) -> Decision {
    let remote = t >= 1_000_000_000;
    let outcome = match step {
        30 => DecisionOutcome::FallbackOnboard,
        31 => DecisionOutcome::HeldPrevious,
        _ => DecisionOutcome::Fresh,
    };
    Decision {
        stamp_ns: t,
        robot: r.clone(),
        cmd_seq: step,
        horizon: Horizon::new(if remote { 60 } else { 30 }),
        placement: if remote {
            Placement::Remote { node: id("n1") }
        } else {
            Placement::Onboard
        },
        outcome,
        predicted_time_s: None,
        actual_time_s: if remote { 0.012 } else { 0.020 },
        cost: Some(1.0),
        predictions: vec![],
        fallback_reason: None,
        counters: DecisionCounters::default(),
    }
}

pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("atoc-plot-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Width and height of a PNG, decoded (an invalid file fails the test).
pub fn png_size(path: &Path) -> (u32, u32) {
    let file = std::fs::File::open(path).unwrap();
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    (info.width, info.height)
}

/// Every text of an SVG (which must parse as XML), trimmed.
pub fn svg_texts(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{}: not XML: {e}", path.display()));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .map(|t| t.trim().to_owned())
        .collect()
}
