//! The compute-node service: the camera (truth in, estimates out on every clock tick) and the
//! NMPC pool (requests on `nmpc/solve/<node>`, load on `compute/<node>/load`) on one bus.
//!
//! [`run`] subscribes to `truth/uav`, `truth/ugv/*` and `clock` through one inbox, so the
//! order of world-sim's publications (every truth sample of a step before its tick) is kept,
//! and feeds them to the [`CameraFeed`]; the pool runs on its own threads behind the
//! queryable ([`SolveServer`]); a timer publishes the pool's `NodeLoad`. It returns when
//! `shutdown` turns true (or its sender is dropped), after the pool has finished its
//! running solves.

pub mod admit;
pub mod camera;
mod error;
pub mod solve;

use std::time::Duration;

use atoc_bus::Bus;
use atoc_protocol::{Id, Message};
use serde::{Deserialize, Serialize};
use tokio::sync::watch;
use tokio::time::MissedTickBehavior;

pub use camera::{CameraFeed, CameraReport};
pub use error::ServiceError;
pub use solve::SolveServer;

use crate::config::ComputeNodeConfig;
use crate::pool::{PoolConfig, PoolReport};

/// What a node did, returned by [`run`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeReport {
    pub node: Id,
    pub camera_id: Id,
    /// Solved/busy/rejected counts and solve-time statistics per horizon; `None` without pool.
    pub pool: Option<PoolReport>,
    /// `None` without camera.
    pub camera: Option<CameraReport>,
    /// Camera estimates and loads published.
    pub published: u64,
    pub publish_errors: u64,
    /// Samples the bus refused to decode (malformed truth or ticks).
    pub bus_rejected: u64,
    /// Every refused sample of the bus and of the node's entry check by reason (solve
    /// requests are in `pool.refusals`).
    #[serde(default)]
    pub refusals: std::collections::BTreeMap<String, u64>,
    /// Samples the full inbox dropped (oldest first).
    #[serde(default)]
    pub inbox_dropped: u64,
    /// Most samples waiting in the inbox at once.
    #[serde(default)]
    pub inbox_high_water: u64,
}

impl PoolConfig {
    /// The pool part of a service configuration (replies default to the bus's format).
    pub fn from_service(cfg: &ComputeNodeConfig, format: atoc_protocol::WireFormat) -> Self {
        Self {
            node: cfg.node.clone(),
            workers: cfg.worker_count(),
            capacity: cfg.queue_capacity,
            nmpc: cfg.nmpc,
            ddr: cfg.ddr,
            format,
        }
    }
}

fn key_of(bus: &Bus, msg: &Message) -> Option<String> {
    let keys = bus.keys();
    match msg {
        Message::CameraUav(m) => Some(keys.camera_uav(&m.cam)),
        Message::CameraUgv(m) => Some(keys.camera_ugv(&m.cam, &m.robot)),
        Message::CameraImage(m) => Some(keys.camera_image(&m.cam)),
        Message::NodeLoad(m) => Some(keys.compute_load(&m.node)),
        _ => None,
    }
}

struct Publisher {
    published: u64,
    errors: u64,
}

impl Publisher {
    async fn put(&mut self, bus: &Bus, msg: Message) {
        let Some(key) = key_of(bus, &msg) else {
            return;
        };
        match bus.put(&key, msg).await {
            Ok(()) => self.published += 1,
            Err(e) => {
                self.errors += 1;
                tracing::warn!(%key, error = %e, "publish failed");
            }
        }
    }
}

/// Runs one compute node on `bus` until `shutdown` is true; see the module docs.
pub async fn run(
    bus: Bus,
    cfg: ComputeNodeConfig,
    mut shutdown: watch::Receiver<bool>,
) -> Result<NodeReport, ServiceError> {
    cfg.validate()?;
    let keys = bus.keys().clone();
    let mut camera = if cfg.enable_camera {
        Some(CameraFeed::new(
            cfg.camera.clone(),
            cfg.camera_id.clone(),
            cfg.seed,
        )?)
    } else {
        None
    };
    let mut inbox = match camera {
        Some(_) => Some(
            bus.subscribe_all(&[&keys.truth_uav(), &keys.truth_ugv_all(), &keys.clock()])
                .await?,
        ),
        None => None,
    };
    let server = if cfg.enable_pool {
        Some(SolveServer::start(&bus, PoolConfig::from_service(&cfg, bus.format())).await?)
    } else {
        None
    };
    let mut load_timer = tokio::time::interval(Duration::from_secs_f64(1.0 / cfg.load_rate_hz));
    load_timer.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut out = Publisher {
        published: 0,
        errors: 0,
    };
    let mut gate = admit::InputGate::new(keys.clone());
    let mut last_tick_at: Option<std::time::Instant> = None;
    tracing::info!(node = %cfg.node, camera = cfg.enable_camera, pool = cfg.enable_pool, "compute node up");

    while !*shutdown.borrow() {
        tokio::select! {
            changed = shutdown.changed() => {
                if changed.is_err() {
                    break; // the sender is gone: nobody can stop us later
                }
            }
            _ = load_timer.tick(), if server.is_some() => {
                if let Some(s) = &server {
                    out.put(&bus, s.pool().load().into()).await;
                }
            }
            received = next(&mut inbox) => {
                let Some(r) = received else {
                    inbox = None; // the bus closed the inbox: stop listening
                    continue;
                };
                let silent = last_tick_at.is_none_or(|at| at.elapsed() >= admit::RESYNC_AFTER);
                if let Err(why) = gate.admit(&r.key, &r.msg, silent) {
                    bus.stats().refusals.refuse(why.reason(), &r.key, &why);
                    continue;
                }
                if matches!(r.msg, Message::ClockTick(_)) {
                    last_tick_at = Some(std::time::Instant::now());
                }
                if let (Message::ClockTick(t), Some(s)) = (&r.msg, &server) {
                    s.pool().observe_stamp(t.stamp_ns);
                }
                if let Some(cam) = camera.as_mut() {
                    for msg in cam.handle(&r.msg) {
                        out.put(&bus, msg).await;
                    }
                }
            }
        }
    }

    drop(inbox);
    let pool = match server {
        Some(s) => Some(s.stop().await),
        None => None,
    };
    let stats = bus.stats();
    stats.refusals.flush();
    Ok(NodeReport {
        node: cfg.node,
        camera_id: cfg.camera_id,
        pool,
        camera: camera.as_ref().map(CameraFeed::report),
        published: out.published,
        publish_errors: out.errors,
        bus_rejected: stats.rejected(),
        refusals: stats.refusals.counts(),
        inbox_dropped: stats.inbox_dropped(),
        inbox_high_water: stats.inbox_high_water(),
    })
}

async fn next(inbox: &mut Option<atoc_bus::Inbox>) -> Option<atoc_bus::Received> {
    match inbox {
        Some(i) => i.recv().await,
        None => std::future::pending().await,
    }
}
