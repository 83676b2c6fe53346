//! The camera estimator: one object per camera that, frame by frame, measures every vehicle
//! with the [`TagDetector`], converts the tag poses back to the world frame, runs one filter
//! per vehicle ([`UavEkf`] for the target, a [`UgvEkf`] per robot) and projects the target
//! onto the unicycle space ([`Projection`]).
//!
//! Measurement covariances given to the filters are the detector's, rotated into the world,
//! plus the configured floors: `R_W = R_WC·diag(σ_x², σ_y², σ_z²)·R_WCᵀ + σ_min²·I` for the UAV
//! position; its x-y block and `σ_r² + σ_min,θ²` for the UGV's `[x, y, yaw]` (a tag lying flat
//! sees its yaw perturbed by the z-component of the rotation noise).
//!
//! Times: frames carry `u64` ns; the filters run on seconds counted from the first frame, so
//! absolute (epoch) nanoseconds lose no precision.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::config::CameraConfig;
use super::detector::{DetectOutcome, Detection, Subject, TagDetector};
use super::error::CameraError;
use super::frames::{isometry_from_planar, isometry_from_rpy, yaw_of};
use super::imaging::CameraKind;
use super::motion::PlanarFix;
use super::projection::Projection;
use super::render::GrayImage;
use super::rendered::{RenderedCamera, SceneTag};
use super::uav_ekf::UavEkf;
use super::ugv_ekf::UgvEkf;

/// True pose of the quadrotor at the frame time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UavTruth {
    /// Position in the world frame, m.
    pub position_m: [f64; 3],
    /// Attitude `[roll, pitch, yaw]`, `R = Rz·Ry·Rx`, rad.
    pub rpy_rad: [f64; 3],
}

/// True planar pose of one ground robot at the frame time (on z = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UgvTruth<'a> {
    pub robot_id: &'a str,
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

/// Estimated pose and velocity of a ground robot (the agent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentEstimate {
    pub robot_id: String,
    pub x_m: f64,
    pub y_m: f64,
    /// Heading, unwrapped (continuous across ±π), rad.
    pub yaw_rad: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
    /// When the frame behind this estimate was taken, ns.
    pub stamp_ns: u64,
}

/// The quadrotor (the target) as the camera sees it: its filtered position, projected with
/// its velocity onto the unicycle space (3.2.10–3.2.13), plus its altitude. Named for the
/// vehicle, like [`UavTruth`]: it goes out as `CameraUav`, and the agent's own
/// `TargetEstimate` is what the agent makes of that message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UavEstimate {
    pub x_m: f64,
    pub y_m: f64,
    /// θ_t, unwrapped and low-passed, rad.
    pub theta_rad: f64,
    /// v_t = |v_xy|, m/s.
    pub v_mps: f64,
    /// ω_t, rad/s.
    pub omega_radps: f64,
    /// Altitude, m.
    pub z_m: f64,
    /// The heading exists (speed once above ε_v) and the filter has had `min_updates` fixes.
    pub valid: bool,
    /// When the frame behind this estimate was taken, ns.
    pub stamp_ns: u64,
}

/// One estimate released by [`CameraEstimator::observe`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum CameraOutput {
    Agent(AgentEstimate),
    Target(UavEstimate),
}

/// Counters, for telemetry and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CameraStats {
    /// Calls to `observe`.
    pub frames: u64,
    /// Tags measured and queued.
    pub detections: u64,
    /// Tags lost to dropout (the model) or in view and not found (the rendered camera).
    pub dropped: u64,
    /// Rendered camera: tags found but refused (ambiguous pose, low margin, repeated id).
    pub refused: u64,
    /// Tags behind the camera.
    pub out_of_view: u64,
    /// Truth poses with NaN/infinity (skipped).
    pub nonfinite_inputs: u64,
    /// Measurements a filter or the projection refused.
    pub filter_rejections: u64,
    /// Estimates returned.
    pub outputs: u64,
}

/// Where the tag poses come from: the noise model or rendered frames.
// One per camera, made once: the model's inline size does not matter.
#[allow(clippy::large_enum_variant)]
enum Sensor {
    Model(TagDetector),
    Rendered(Box<RenderedCamera>),
}

impl std::fmt::Debug for Sensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Sensor::Model(d) => f.debug_tuple("Model").field(d).finish(),
            Sensor::Rendered(_) => f.write_str("Rendered"),
        }
    }
}

impl Sensor {
    fn release(&mut self, t_ns: u64) -> Vec<Detection> {
        match self {
            Sensor::Model(d) => d.release(t_ns),
            Sensor::Rendered(r) => r.release(t_ns),
        }
    }

    fn pending(&self) -> usize {
        match self {
            Sensor::Model(d) => d.pending(),
            Sensor::Rendered(r) => r.pending(),
        }
    }
}

/// Camera, detector and filters of one compute node.
#[derive(Debug)]
pub struct CameraEstimator {
    cfg: CameraConfig,
    detector: Sensor,
    uav: UavEkf,
    projection: Projection,
    ugv_template: UgvEkf,
    ugvs: BTreeMap<String, UgvEkf>,
    r_uav: Matrix3<f64>,
    r_ugv: Matrix3<f64>,
    epoch_ns: Option<u64>,
    last_t_ns: Option<u64>,
    stats: CameraStats,
}

impl CameraEstimator {
    /// Validates `cfg` and builds the pipeline; `seed` drives all detector noise.
    pub fn new(cfg: CameraConfig, seed: u64) -> Result<Self, CameraError> {
        cfg.validate()?;
        let world_from_camera = cfg.world_from_camera.isometry();
        let rot = world_from_camera.rotation.to_rotation_matrix().into_inner();
        let s = Vector3::from(cfg.detector.position_std_m);
        let cov_c = Matrix3::from_diagonal(&s.component_mul(&s));
        let cov_w = rot * cov_c * rot.transpose();
        let r_uav = cov_w + Matrix3::identity() * cfg.uav_filter.min_position_std_m.powi(2);
        let mut r_ugv = Matrix3::zeros();
        r_ugv
            .fixed_view_mut::<2, 2>(0, 0)
            .copy_from(&cov_w.fixed_view::<2, 2>(0, 0));
        for i in 0..2 {
            r_ugv[(i, i)] += cfg.ugv_filter.min_position_std_m.powi(2);
        }
        r_ugv[(2, 2)] =
            cfg.detector.orientation_std_rad.powi(2) + cfg.ugv_filter.min_yaw_std_rad.powi(2);
        Ok(Self {
            detector: match cfg.kind {
                CameraKind::Model => {
                    Sensor::Model(TagDetector::new(&cfg.detector, world_from_camera, seed)?)
                }
                CameraKind::Rendered => {
                    Sensor::Rendered(Box::new(RenderedCamera::new(&cfg, seed)?))
                }
            },
            uav: UavEkf::new(&cfg.uav_filter)?,
            projection: Projection::new(&cfg.projection, cfg.rate_hz)?,
            ugv_template: UgvEkf::new(&cfg.ugv_filter)?,
            ugvs: BTreeMap::new(),
            r_uav,
            r_ugv,
            epoch_ns: None,
            last_t_ns: None,
            stats: CameraStats::default(),
            cfg,
        })
    }

    /// Takes one frame at `t_ns` (call it once per camera period, times not decreasing) of the
    /// UAV and the UGVs, and returns, oldest first, the estimates whose measurements are
    /// available at `t_ns` (taken at least `latency` earlier). Each estimate is stamped with
    /// its frame time. A vehicle whose truth is not finite is skipped and counted.
    pub fn observe(
        &mut self,
        t_ns: u64,
        uav: &UavTruth,
        ugvs: &[UgvTruth<'_>],
    ) -> Result<Vec<CameraOutput>, CameraError> {
        if let Some(last) = self.last_t_ns.filter(|last| t_ns < *last) {
            return Err(CameraError::TimeWentBack {
                last_s: last as f64 * 1e-9,
                t_s: t_ns as f64 * 1e-9,
            });
        }
        self.last_t_ns = Some(t_ns);
        self.epoch_ns.get_or_insert(t_ns);
        self.stats.frames += 1;

        let world_from_uav = isometry_from_rpy(uav.position_m, uav.rpy_rad);
        match &mut self.detector {
            Sensor::Model(det) => {
                let mut outcomes = vec![det.detect(t_ns, Subject::Uav, &world_from_uav)];
                for g in ugvs {
                    let pose = isometry_from_planar(g.x_m, g.y_m, g.yaw_rad);
                    outcomes.push(det.detect(t_ns, Subject::Ugv(g.robot_id.to_owned()), &pose));
                }
                outcomes.into_iter().for_each(|o| self.count(o));
            }
            Sensor::Rendered(cam) => {
                let mut scene = vec![SceneTag {
                    subject: Subject::Uav,
                    world_from_tag: world_from_uav,
                }];
                for g in ugvs {
                    let planar = isometry_from_planar(g.x_m, g.y_m, g.yaw_rad);
                    scene.push(SceneTag {
                        subject: Subject::Ugv(g.robot_id.to_owned()),
                        world_from_tag: cam.robot_tag_pose(&planar),
                    });
                }
                let outcomes = cam.frame(t_ns, &scene)?;
                outcomes.into_iter().for_each(|o| self.count(o));
            }
        }

        let mut out = Vec::new();
        for d in self.detector.release(t_ns) {
            if let Some(o) = self.fuse(d) {
                out.push(o);
            }
        }
        self.stats.outputs += out.len() as u64;
        Ok(out)
    }

    /// Releases, without taking a frame, the estimates whose measurements are available at
    /// `t_ns` (oldest first, as [`Self::observe`] does): for a reader between frames, e.g. on
    /// a clock tick, when the detector has latency. Additive: `observe` is unchanged.
    pub fn release(&mut self, t_ns: u64) -> Vec<CameraOutput> {
        let mut out = Vec::new();
        for d in self.detector.release(t_ns) {
            if let Some(o) = self.fuse(d) {
                out.push(o);
            }
        }
        self.stats.outputs += out.len() as u64;
        out
    }

    fn count(&mut self, outcome: DetectOutcome) {
        let c = match outcome {
            DetectOutcome::Queued => &mut self.stats.detections,
            DetectOutcome::Dropped => &mut self.stats.dropped,
            DetectOutcome::OutOfView => &mut self.stats.out_of_view,
            DetectOutcome::NonFinite => &mut self.stats.nonfinite_inputs,
            DetectOutcome::Refused => &mut self.stats.refused,
        };
        *c += 1;
    }

    fn fuse(&mut self, d: Detection) -> Option<CameraOutput> {
        let epoch = self.epoch_ns.unwrap_or(d.taken_ns);
        let t_s = d.taken_ns.saturating_sub(epoch) as f64 * 1e-9;
        let world: Isometry3<f64> = d.world_from_tag;
        let p = world.translation.vector;
        match d.subject {
            Subject::Uav => {
                if self.uav.update(t_s, &p, &self.r_uav).is_err() {
                    self.stats.filter_rejections += 1;
                    return None;
                }
                let pos = self.uav.position();
                let vel = self.uav.velocity();
                let fix = PlanarFix {
                    p_m: pos.xy(),
                    cov_m2: self.uav.covariance().fixed_view::<2, 2>(0, 0).into_owned(),
                };
                let Ok(proj) = self.projection.update_at(t_s, vel.x, vel.y, Some(fix)) else {
                    self.stats.filter_rejections += 1;
                    return None;
                };
                Some(CameraOutput::Target(UavEstimate {
                    x_m: pos.x,
                    y_m: pos.y,
                    theta_rad: proj.theta_rad,
                    v_mps: proj.v_mps,
                    omega_radps: proj.omega_radps,
                    z_m: pos.z,
                    valid: proj.heading_valid
                        && self.uav.updates() >= u64::from(self.cfg.projection.min_updates),
                    stamp_ns: d.taken_ns,
                }))
            }
            Subject::Ugv(robot_id) => {
                let z = Vector3::new(p.x, p.y, yaw_of(&world.rotation));
                let filter = self
                    .ugvs
                    .entry(robot_id.clone())
                    .or_insert_with(|| self.ugv_template.clone());
                if filter.update(t_s, &z, &self.r_ugv).is_err() {
                    self.stats.filter_rejections += 1;
                    return None;
                }
                let x = filter.state();
                let v = filter.velocity_xy();
                Some(CameraOutput::Agent(AgentEstimate {
                    robot_id,
                    x_m: x[0],
                    y_m: x[1],
                    yaw_rad: x[2],
                    vx_mps: v.x,
                    vy_mps: v.y,
                    stamp_ns: d.taken_ns,
                }))
            }
        }
    }

    pub fn config(&self) -> &CameraConfig {
        &self.cfg
    }

    pub fn stats(&self) -> CameraStats {
        self.stats
    }

    /// Nominal time between frames, ns (`1e9 / rate_hz`, rounded).
    pub fn frame_period_ns(&self) -> u64 {
        (1e9 / self.cfg.rate_hz).round() as u64
    }

    /// Detections waiting for their latency.
    pub fn pending(&self) -> usize {
        self.detector.pending()
    }

    /// The last rendered frame (the rendered camera only).
    pub fn last_image(&self) -> Option<&GrayImage> {
        match &self.detector {
            Sensor::Model(_) => None,
            Sensor::Rendered(cam) => Some(cam.image()),
        }
    }

    /// The rendered camera, if this is one.
    pub fn rendered(&self) -> Option<&RenderedCamera> {
        match &self.detector {
            Sensor::Model(_) => None,
            Sensor::Rendered(cam) => Some(cam),
        }
    }

    /// The target's filter (its time base is seconds since the first frame).
    pub fn uav_filter(&self) -> &UavEkf {
        &self.uav
    }

    /// A robot's filter, once it has been seen.
    pub fn ugv_filter(&self, robot_id: &str) -> Option<&UgvEkf> {
        self.ugvs.get(robot_id)
    }

    /// World-frame measurement covariances given to the filters: UAV position, UGV
    /// `[x, y, yaw]`.
    pub fn measurement_covariances(&self) -> (Matrix3<f64>, Matrix3<f64>) {
        (self.r_uav, self.r_ugv)
    }
}
