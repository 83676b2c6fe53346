//! The rendered camera live: a lockstep chase of the thesis scenario across processes with the
//! compute node's camera rendering frames and detecting the tags with AprilTag 3 reaches a
//! position RMS ≤ 3 cm, and the node publishes its decimated frames on `camera/cam0/image`.
//! The node's report holds the camera's figures (frame time, detections, the tracker's share
//! of pixels searched), printed beside the same chase with the model camera.
//!
//! The agent's solve times are modeled: measured ones (× `cpu_factor` 5) would put the
//! rendering's CPU load into the robot's computation delay, and the score would vary from run
//! to run with the machine's load (1.6–4.9 cm measured) instead of with the camera.

use std::process::Stdio;
use std::time::{Duration, Instant};

use atoc_protocol::{CameraImage, Keys, Message, decode_with_encoding};

use crate::common::chase::{ChaseOpts, LiveChase};
use crate::common::procs::{KillOnDrop, interrupt, wait};
use crate::common::readme::{block, shell};
use crate::common::{client, scratch};

const WORLD: &str = "camlive";

#[test]
fn the_chase_with_the_rendered_camera_tracks_within_3_cm() {
    let _one_at_a_time = crate::common::procs::serial();
    let dir = scratch("camera");
    let system = dir.join("system.toml");
    std::fs::write(
        &system,
        atoc_bus::system::SYSTEM_TOML.replacen("[agent]\n", "[agent]\ntiming = \"modeled\"\n", 1),
    )
    .unwrap();
    let agent_args = vec!["--config".to_string(), system.display().to_string()];
    let opts = ChaseOpts {
        duration_s: 60.0,
        node_args: vec!["--camera-kind".into(), "rendered".into()],
        log_dir: Some(dir.clone()),
        agent_args: agent_args.clone(),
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
    // The README's recorder beside it: the frames go into the file as foxglove.RawImage.
    let mcap = dir.join("camera.mcap");
    let line = block("record")
        .into_iter()
        .find(|l| l.contains("atoc record"))
        .expect("an atoc record line");
    let addr = chase.endpoint.trim_start_matches("tcp/").to_string();
    let mcap_s = mcap.display().to_string();
    let mut rec = KillOnDrop(
        shell(
            &line,
            &[("ROUTER_ADDR:7447", &addr), ("chase.mcap", &mcap_s)],
        )
        .env("ATOC_WORLD", WORLD)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap(),
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    while !mcap.exists() {
        assert!(Instant::now() < deadline, "{line}: no file");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(700));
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
    let agent = chase.stop("agent", Duration::from_secs(10));
    eprintln!(
        "camera live: agent outcomes {}, fallbacks {}, camera waits out {}",
        agent["outcomes"], agent["fallbacks"], agent["stale_inputs"]["camera_wait_timeouts"]
    );
    let node = chase.stop("compute-node", Duration::from_secs(10));
    let cam = &node["camera"];
    eprintln!(
        "camera live: frame time {}, searched share {}, robot estimates withheld {}, estimator {}",
        cam["frame_time"], cam["searched_share"], cam["ugv_withheld"], cam["estimator"]
    );
    assert!(rms <= 0.03, "position RMS {rms} m");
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
    interrupt(&rec.0);
    assert!(
        wait(&mut rec.0, Duration::from_secs(20)).success(),
        "{line}"
    );
    let recorded = atoc_inspect::recording::read(&mcap).expect("a complete recording");
    let images: Vec<&CameraImage> = recorded
        .messages
        .iter()
        .filter_map(|m| match &m.msg {
            Message::CameraImage(f) if m.key == key => Some(f),
            _ => None,
        })
        .collect();
    assert_eq!(images.len(), frames.len(), "every published frame recorded");
    assert_eq!(images[0], f, "recorded as published");
    drop(chase);
    // The same chase with the model camera, for the figures (the model's own tests bound it).
    let model_opts = ChaseOpts {
        duration_s: 60.0,
        agent_args,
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
