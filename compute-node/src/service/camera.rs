//! The camera on the bus, without the bus: truth samples in, one set of estimates per clock
//! tick out.
//!
//! # Frames
//! The camera takes a frame from the truth samples: the first UAV truth sample whose stamp
//! reaches the next frame time `t_f` starts a frame at its own stamp `s`; the frame grid then
//! advances by whole periods `1/rate_hz` past `s` (so the mean rate is the camera's; with truth
//! at 100 Hz and the camera at 30 Hz the frames fall on the 10 ms truth grid, 30–40 ms apart).
//! The UGVs in the frame are those whose latest truth has the frame's stamp. The frame is
//! handed to [`CameraEstimator::observe`] once it is complete: when a message with a later
//! stamp arrives, or the clock tick of that stamp (world-sim publishes every truth sample of
//! a step before its tick).
//!
//! # Ticks
//! On tick `k` (stamp `t_k`) the estimator first releases the measurements whose latency has
//! elapsed by `t_k`; then the latest estimate of the target and of each robot seen is
//! published stamped `t_k`, extrapolated from its frame time `t_f` over `Δ = t_k − t_f` with
//! the estimated velocity:
//!
//! * robot: the unicycle EKF's own prediction at constant `(v, ω)`
//!   ([`unicycle_transition`]): `x, y` along the arc, `θ + ωΔ`, `[v_x, v_y] = v[cos θ, sin θ]`;
//! * target: the constant-velocity filter's `p + vΔ` for `x, y, z`, `θ_t + ω_tΔ`, with
//!   `v_t, ω_t` held; `valid` is the estimator's flag, cleared when the frame is older than
//!   the detector latency plus the projection's `max_gap_s` (the estimate is then held).
//!
//! With no latency and a frame at every tick, `Δ = 0` and the estimate is the filter's.
//! Nothing is published before the first estimate exists; after it, every tick.
//!
//! # Frames out
//! With the rendered camera, one frame in `rendered.publish.every_frames` is also returned as a
//! [`CameraImage`] (downscaled by `rendered.publish.downscale`), with the next message handled,
//! for `camera/<cam>/image`.

use std::collections::BTreeMap;

use atoc_control::stats::Samples;
use atoc_protocol::{
    CameraImage, CameraUav, CameraUgv, ClockTick, Id, MONO8, Message, TruthUav, TruthUgv,
};
use nalgebra::Vector5;
use serde::{Deserialize, Serialize};

use crate::camera::ugv_ekf::unicycle_transition;
use crate::camera::{
    AgentEstimate, CameraConfig, CameraError, CameraEstimator, CameraOutput, CameraStats,
    UavEstimate, UavTruth, UgvTruth,
};

/// Camera counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CameraReport {
    /// The estimator's own counters (frames, detections, dropouts, rejections).
    pub estimator: CameraStats,
    pub truth_samples: u64,
    pub ticks: u64,
    /// Truth samples older than the frame being assembled (dropped).
    pub out_of_order: u64,
    /// Frames the estimator refused (time going back).
    pub frame_errors: u64,
    pub uav_estimates: u64,
    pub ugv_estimates: u64,
    /// Ticks on which there was no estimate to publish yet.
    pub ticks_without_estimate: u64,
    /// Robot estimates not published: the robot's last measurement older than the detector
    /// latency plus `projection.max_gap_s` (its tag hidden, or lost).
    #[serde(default)]
    pub ugv_withheld: u64,
    /// Rendered frames returned for publication.
    pub images: u64,
    /// Wall time to take one frame (render, detect, filter; for the model, draw and filter).
    #[serde(default)]
    pub frame_time: Option<FrameTimes>,
    /// Rendered camera: the mean share of each frame's pixels rendered and searched (1 without
    /// the tracker's windows).
    #[serde(default)]
    pub searched_share: Option<f64>,
}

/// Wall time per frame \[ms\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameTimes {
    pub count: u64,
    pub mean_ms: f64,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

struct Pending {
    t_ns: u64,
    uav: UavTruth,
}

/// Frame assembly, the estimator, and the latest estimates.
pub struct CameraFeed {
    cam: Id,
    estimator: CameraEstimator,
    period_ns: u64,
    hold_after_ns: u64,
    next_frame_ns: Option<u64>,
    pending: Option<Pending>,
    ugv_truth: BTreeMap<Id, (u64, [f64; 3])>,
    uav: Option<UavEstimate>,
    ugvs: BTreeMap<Id, AgentEstimate>,
    report: CameraReport,
    images: Vec<Message>,
    frame_times: Samples,
}

fn dt_s(from_ns: u64, to_ns: u64) -> f64 {
    (to_ns as f64 - from_ns as f64) * 1e-9
}

impl CameraFeed {
    pub fn new(cfg: CameraConfig, cam: Id, seed: u64) -> Result<Self, CameraError> {
        let hold_after_s = cfg.detector.latency_s + cfg.projection.max_gap_s;
        let estimator = CameraEstimator::new(cfg, seed)?;
        Ok(Self {
            cam,
            period_ns: estimator.frame_period_ns().max(1),
            hold_after_ns: (hold_after_s * 1e9).round() as u64,
            estimator,
            next_frame_ns: None,
            pending: None,
            ugv_truth: BTreeMap::new(),
            uav: None,
            ugvs: BTreeMap::new(),
            report: CameraReport::default(),
            images: Vec::new(),
            frame_times: Samples::default(),
        })
    }

    pub fn report(&self) -> CameraReport {
        let frame_time =
            self.frame_times
                .summary(1e3)
                .map(|(count, mean_ms, p50_ms, p99_ms, max_ms)| FrameTimes {
                    count,
                    mean_ms,
                    p50_ms,
                    p99_ms,
                    max_ms,
                });
        CameraReport {
            estimator: self.estimator.stats(),
            frame_time,
            searched_share: self.estimator.rendered().map(|r| r.searched_share().1),
            ..self.report
        }
    }

    pub fn estimator(&self) -> &CameraEstimator {
        &self.estimator
    }

    /// Routes one bus message; returns the estimates to publish (on ticks) and the frames
    /// taken for publication since the last call.
    pub fn handle(&mut self, msg: &Message) -> Vec<Message> {
        let mut out = self.route(msg);
        out.append(&mut self.images);
        out
    }

    fn route(&mut self, msg: &Message) -> Vec<Message> {
        match msg {
            Message::TruthUav(m) => {
                self.on_truth_uav(m);
                Vec::new()
            }
            Message::TruthUgv(m) => {
                self.on_truth_ugv(m);
                Vec::new()
            }
            Message::ClockTick(t) => self.on_tick(t),
            _ => Vec::new(),
        }
    }

    /// Takes the pending frame if a message stamped `stamp_ns` proves it complete.
    fn flush_before(&mut self, stamp_ns: u64, inclusive: bool) {
        let complete = self
            .pending
            .as_ref()
            .is_some_and(|p| p.t_ns < stamp_ns || (inclusive && p.t_ns == stamp_ns));
        if complete && let Some(p) = self.pending.take() {
            self.take_frame(p);
        }
    }

    pub fn on_truth_uav(&mut self, m: &TruthUav) {
        self.report.truth_samples += 1;
        let s = m.stamp_ns;
        if self.pending.as_ref().is_some_and(|p| s < p.t_ns) {
            self.report.out_of_order += 1;
            return;
        }
        self.flush_before(s, false);
        let uav = UavTruth {
            position_m: m.position_m,
            rpy_rad: m.attitude_rad,
        };
        if let Some(p) = self.pending.as_mut().filter(|p| p.t_ns == s) {
            p.uav = uav; // a repeated sample: keep the newest
            return;
        }
        if self.next_frame_ns.is_none_or(|next| s >= next) {
            self.pending = Some(Pending { t_ns: s, uav });
            let next = self.next_frame_ns.unwrap_or(s);
            let periods = (s - next.min(s)) / self.period_ns + 1;
            self.next_frame_ns = Some(next.saturating_add(periods.saturating_mul(self.period_ns)));
        }
    }

    pub fn on_truth_ugv(&mut self, m: &TruthUgv) {
        self.report.truth_samples += 1;
        let s = m.stamp_ns;
        if self.pending.as_ref().is_some_and(|p| s < p.t_ns) {
            self.report.out_of_order += 1;
            return;
        }
        self.flush_before(s, false);
        self.ugv_truth
            .insert(m.robot.clone(), (s, [m.state[0], m.state[1], m.state[2]]));
    }

    fn take_frame(&mut self, p: Pending) {
        let ugvs: Vec<UgvTruth<'_>> = self
            .ugv_truth
            .iter()
            .filter(|(_, (s, _))| *s == p.t_ns)
            .map(|(id, (_, pose))| UgvTruth {
                robot_id: id.as_str(),
                x_m: pose[0],
                y_m: pose[1],
                yaw_rad: pose[2],
            })
            .collect();
        let started = std::time::Instant::now();
        let observed = self.estimator.observe(p.t_ns, &p.uav, &ugvs);
        self.frame_times.push(started.elapsed().as_secs_f64());
        match observed {
            Ok(out) => {
                self.absorb(out);
                self.take_image(p.t_ns);
            }
            Err(e) => {
                self.report.frame_errors += 1;
                tracing::warn!(cam = %self.cam, error = %e, "frame refused");
            }
        }
    }

    /// Keeps one rendered frame in `every_frames` for publication.
    fn take_image(&mut self, t_ns: u64) {
        let Some(cam) = self.estimator.rendered() else {
            return;
        };
        let Some(frame) = cam.published_frame() else {
            return;
        };
        let small = frame.downscaled(cam.config().publish.downscale);
        self.report.images += 1;
        self.images.push(Message::from(CameraImage {
            stamp_ns: t_ns,
            cam: self.cam.clone(),
            width: small.width,
            height: small.height,
            encoding: MONO8.to_owned(),
            step: small.width,
            data: small.pixels,
        }));
    }

    fn absorb(&mut self, out: Vec<CameraOutput>) {
        for o in out {
            match o {
                CameraOutput::Target(t) => self.uav = Some(t),
                CameraOutput::Agent(a) => match Id::new(a.robot_id.clone()) {
                    Ok(id) => {
                        self.ugvs.insert(id, a);
                    }
                    Err(_) => self.report.frame_errors += 1,
                },
            }
        }
    }

    /// Completes the pending frame, releases what is available at `t_k`, and returns the
    /// estimates stamped `t_k`: the target first, then each robot in id order.
    pub fn on_tick(&mut self, tick: &ClockTick) -> Vec<Message> {
        self.report.ticks += 1;
        let tk = tick.stamp_ns;
        self.flush_before(tk, true);
        let released = self.estimator.release(tk);
        self.absorb(released);
        let mut out = Vec::with_capacity(1 + self.ugvs.len());
        if let Some(t) = &self.uav {
            out.push(Message::from(self.target_at(t, tk)));
            self.report.uav_estimates += 1;
        }
        for (robot, a) in &self.ugvs {
            // A robot's estimate carries no validity flag: past the hold time it is not
            // published (its agent stops on a stale camera rather than drive on a guess).
            if tk.saturating_sub(a.stamp_ns) > self.hold_after_ns {
                self.report.ugv_withheld += 1;
                continue;
            }
            out.push(Message::from(self.agent_at(robot, a, tk)));
            self.report.ugv_estimates += 1;
        }
        if out.is_empty() {
            self.report.ticks_without_estimate += 1;
        }
        out
    }

    fn target_at(&self, t: &UavEstimate, tk: u64) -> CameraUav {
        let dt = dt_s(t.stamp_ns, tk).max(0.0);
        let v = self.estimator.uav_filter().velocity();
        let age_ns = tk.saturating_sub(t.stamp_ns);
        CameraUav {
            stamp_ns: tk,
            cam: self.cam.clone(),
            x_m: t.x_m + v.x * dt,
            y_m: t.y_m + v.y * dt,
            theta_rad: t.theta_rad + t.omega_radps * dt,
            v_mps: t.v_mps,
            omega_radps: t.omega_radps,
            z_m: t.z_m + v.z * dt,
            valid: t.valid && age_ns <= self.hold_after_ns,
        }
    }

    fn agent_at(&self, robot: &Id, a: &AgentEstimate, tk: u64) -> CameraUgv {
        let dt = dt_s(a.stamp_ns, tk).max(0.0);
        let x = self
            .estimator
            .ugv_filter(robot.as_str())
            .map(|f| f.state())
            // The estimate came from this filter; without it, hold the pose (v = ω = 0).
            .unwrap_or_else(|| Vector5::new(a.x_m, a.y_m, a.yaw_rad, 0.0, 0.0));
        let (xk, _) = unicycle_transition(&x, dt);
        let (s, c) = xk[2].sin_cos();
        CameraUgv {
            stamp_ns: tk,
            cam: self.cam.clone(),
            robot: robot.clone(),
            x_m: xk[0],
            y_m: xk[1],
            theta_rad: xk[2],
            vx_mps: xk[3] * c,
            vy_mps: xk[3] * s,
        }
    }
}
