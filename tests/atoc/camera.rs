//! The rendered camera live: a lockstep chase of the thesis scenario across processes with the
//! compute node's camera rendering frames and detecting the tags with AprilTag 3 reaches a
//! position RMS ≤ 3 cm, and the node publishes its decimated frames on `camera/cam0/image`.
//! The node's report holds the camera's figures (frame time, detections, the tracker's share
//! of pixels searched), printed beside the same chase with the model camera.

use std::time::Duration;

use atoc_protocol::{Keys, Message, decode_with_encoding};

use crate::common::chase::{ChaseOpts, LiveChase};
use crate::common::{client, scratch};

const WORLD: &str = "camlive";

#[test]
fn the_chase_with_the_rendered_camera_tracks_within_3_cm() {
    let _one_at_a_time = crate::common::procs::serial();
    let dir = scratch("camera");
    let opts = ChaseOpts {
        duration_s: 60.0,
        node_args: vec!["--camera-kind".into(), "rendered".into()],
        log_dir: Some(dir.clone()),
        ..ChaseOpts::default()
    };
    let mut chase = LiveChase::services(WORLD, &opts);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let session = rt.block_on(client(&chase.endpoint));
    let key = Keys::new(WORLD)
        .unwrap()
        .camera_image(&atoc_protocol::Id::new("cam0").unwrap());
    let sub = rt
        .block_on(async { session.declare_subscriber(key.as_str()).await })
        .expect("subscriber");
    chase.start_world(&opts);
    let report = chase.report(Duration::from_secs(900));
    let rms = report["scores"]["ugv0"]["position_error_rms_m"]
        .as_f64()
        .unwrap_or_else(|| panic!("no score: {report}"));
    eprintln!(
        "camera live: rendered camera, thesis 60 s, position RMS {:.2} cm, heading RMS {:.3} rad",
        rms * 100.0,
        report["scores"]["ugv0"]["heading_error_rms_rad"]
            .as_f64()
            .unwrap_or(f64::NAN)
    );
    assert!(rms <= 0.03, "position RMS {rms} m");
    let node = chase.stop("compute-node", Duration::from_secs(10));
    let cam = &node["camera"];
    eprintln!(
        "camera live: frame time {}, searched share {}, estimator {}",
        cam["frame_time"], cam["searched_share"], cam["estimator"]
    );
    let est = &cam["estimator"];
    let frames = est["frames"].as_u64().unwrap();
    // 60 s at 30 fps: about 1800 frames, two tags each, nearly all measured.
    assert!((1700..=1900).contains(&frames), "{frames} frames");
    let detections = est["detections"].as_u64().unwrap();
    assert!(detections as f64 >= 0.9 * 2.0 * frames as f64, "{est}");
    assert!(cam["searched_share"].as_f64().unwrap() < 0.2, "{cam}");
    let mut frames = Vec::new();
    while let Ok(Some(s)) = sub.try_recv() {
        let enc = s.encoding().to_string();
        let msg = decode_with_encoding(&s.payload().to_bytes(), &enc).expect("a frame decodes");
        frames.push(msg);
    }
    // 60 s at 30 fps, one frame in 30 published: about 60.
    assert!((50..=70).contains(&frames.len()), "{} frames", frames.len());
    let Message::CameraImage(f) = &frames[0] else {
        panic!("{:?}", frames[0].kind())
    };
    assert_eq!(
        (f.width, f.height, f.encoding.as_str()),
        (640, 480, "mono8")
    );
    let (min, max) = f
        .data
        .iter()
        .fold((255u8, 0u8), |(a, b), p| (a.min(*p), b.max(*p)));
    assert!(
        max - min > 100,
        "a frame with tags has black and white: {min}..{max}"
    );
    drop(sub);
    rt.block_on(async { session.close().await }).ok();
    drop(chase);
    // The same chase with the model camera, for the figures (the model's own tests bound it).
    let model_opts = ChaseOpts {
        duration_s: 60.0,
        ..ChaseOpts::default()
    };
    let mut chase = LiveChase::services("cammodel", &model_opts);
    chase.start_world(&model_opts);
    let report = chase.report(Duration::from_secs(300));
    let score = |k: &str| report["scores"]["ugv0"][k].as_f64().unwrap_or(f64::NAN);
    eprintln!(
        "camera live: model camera, thesis 60 s, position RMS {:.2} cm, heading RMS {:.3} rad",
        score("position_error_rms_m") * 100.0,
        score("heading_error_rms_rad")
    );
    let _ = std::fs::remove_dir_all(dir);
}
