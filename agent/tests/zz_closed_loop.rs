//! TEMPORARY probe: real world-sim + perfect fake camera + agent.
use std::time::Duration;
use atoc_agent::{AgentConfig, PlacementMode, TimingMode};
use atoc_bus::{Bus, ZenohArgs};
use atoc_protocol::*;
use tokio::sync::watch;
use tokio::time::timeout;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn closed_loop() {
    let zc = ZenohArgs::in_process().to_zenoh_config().unwrap();
    let session = atoc_bus::open(zc).await.unwrap();
    let keys = Keys::new("w0").unwrap();
    let bus = Bus::new(session, keys.clone(), WireFormat::Postcard);
    let robot = Id::new("r1").unwrap();
    let cam = Id::new("cam0").unwrap();
    let _node_token = bus.declare_alive(Role::ComputeNode, &Id::new("fake").unwrap()).await.unwrap();
    // fake camera
    let mut inbox = bus.subscribe_all(&[&keys.truth_uav(), &keys.truth_ugv(&robot), &keys.clock()]).await.unwrap();
    let cbus = bus.clone();
    let (r2, c2) = (robot.clone(), cam.clone());
    let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::<(u64, f64)>::new()));
    let log2 = log.clone();
    let camera = tokio::spawn(async move {
        let (mut uav, mut ugv): (Option<TruthUav>, Option<TruthUgv>) = (None, None);
        while let Some(r) = inbox.recv().await {
            match r.msg {
                Message::TruthUav(u) => uav = Some(u),
                Message::TruthUgv(g) => ugv = Some(g),
                Message::ClockTick(t) => {
                    let (Some(u), Some(g)) = (&uav, &ugv) else { continue };
                    let k = cbus.keys().clone();
                    let s = g.state;
                    let d = ((u.position_m[0]-s[0]).powi(2)+(u.position_m[1]-s[1]).powi(2)).sqrt();
                    log2.lock().unwrap().push((t.stamp_ns, d));
                    cbus.put(&k.camera_ugv(&c2, &r2), CameraUgv { stamp_ns: t.stamp_ns, cam: c2.clone(), robot: r2.clone(), x_m: s[0], y_m: s[1], theta_rad: s[2], vx_mps: 0.0, vy_mps: 0.0 }).await.unwrap();
                    let (vx, vy) = (u.velocity_mps[0], u.velocity_mps[1]);
                    let v = vx.hypot(vy);
                    let th = if v > 0.02 { vy.atan2(vx) } else { s[2] };
                    cbus.put(&k.camera_uav(&c2), CameraUav { stamp_ns: t.stamp_ns, cam: c2.clone(), x_m: u.position_m[0], y_m: u.position_m[1], theta_rad: th, v_mps: v, omega_radps: 0.0, z_m: u.position_m[2], valid: true }).await.unwrap();
                }
                _ => {}
            }
        }
    });
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut acfg = AgentConfig::default();
    acfg.robot = "r1".into();
    acfg.camera = "cam0".into();
    acfg.policy.placement = PlacementMode::Local;
    acfg.timing = if std::env::var("MODELED").is_ok() { TimingMode::Modeled } else { TimingMode::Measured };
    let mut cmds = bus.subscribe(&keys.wheel_cmd(&robot)).await.unwrap();
    let agent = tokio::spawn(atoc_agent::run(bus.clone(), acfg, stop_rx.clone()));
    let wcfg: atoc_world_sim::service::ServiceConfig = toml::from_str(&std::fs::read_to_string("../deploy/config/world-sim.toml").unwrap().replace("# duration_s = 60.0", "duration_s = 20.0").replace("x_m = 0.0\ny_m = 0.0\ntheta_rad = 0.0", "x_m = -0.6\ny_m = 0.4\ntheta_rad = 2.0").replace("scenario = \"thesis\"", &format!("scenario = \"{}\"", std::env::var("SCEN").unwrap_or("thesis".into())))).unwrap();
    let world = timeout(Duration::from_secs(600), atoc_world_sim::service::run(bus.clone(), wcfg, stop_rx)).await.unwrap().unwrap();
    stop_tx.send(true).unwrap();
    let report = timeout(Duration::from_secs(20), agent).await.unwrap().unwrap().unwrap();
    camera.abort();
    let mut h: u64 = 0;
    while let Some(r) = cmds.try_recv() { if let Message::WheelCmd(c) = r.msg { h = h.wrapping_mul(31).wrapping_add(c.omega_dr_radps.to_bits() ^ c.delay_ns ^ c.omega_dl_radps.to_bits().rotate_left(7)); } }
    println!("cmd hash {h:x}");
    println!("world: {world:?}");
    println!("{report}");
    let log = log.lock().unwrap();
    for (t, d) in log.iter().step_by(25) { println!("t={:.2} d={:.3}", *t as f64*1e-9, d); }
}
