//! The state estimate of 5.1.4: ξ̃ = [x̃, ỹ, θ̃ (camera), ĩ_r, ω̃_r, ẽ_r, ĩ_l, ω̃_l, ẽ_l
//! (wheel observer)] and ξ̃_t = [x̃_t, ỹ_t, θ̃_t, ṽ_t, ω̃_t] (camera).
//!
//! The wheel observer (A.1.15, [`atoc_control::WheelObserver`]) runs on the encoder angles.
//! Its input over an interval must be the set-point the wheels really had, which changes
//! mid-interval when a command takes effect at `t_k + delay`. [`CommandSchedule`] records
//! every command at its effective time, and [`Estimator::apply_encoders`] splits each
//! encoder interval `[t₀, t₁]` at those times, with the angle at a split point
//! `ϑ(τ) = ϑ₀ + (ϑ₁ − ϑ₀)(τ − t₀)/(t₁ − t₀)`. That is the observer's own first-order hold,
//! so the split changes nothing but the input; and the integral error it carries,
//! `e_i ← e_i + Σ ω_d Δτ − Δϑ`, telescopes to the exact `∫ω_d dt − (ϑ₁ − ϑ₀)`.
//!
//! The schedule is what the agent sent, at `stamp + delay`: exact in lockstep, where the world
//! waits for every command. In realtime a command reaching the world after its effective time
//! takes effect on arrival, so the observer's input leads the truth by that lateness.
//!
//! A camera pose is older than the tick it is used at (the camera's frame time plus the
//! link's delay); [`Estimator::agent_state_at`] carries it forward to the tick by odometry on
//! the encoder readings since its stamp (the robot's own sensor, on time): over each encoder
//! interval `Δs = r(Δϑ_r + Δϑ_l)/2`, `Δθ = r(Δϑ_r − Δϑ_l)/L`, the position advanced along
//! the mid-interval heading.
//!
//! The camera's θ_t comes out of a low-pass filter, so it lags the target's direction of
//! motion by the filter's group delay, and its ω_t is meaningless where the heading of motion
//! is (a slow target). [`ReferenceConfig`] shapes the estimate into the NMPC's reference
//! ([`Estimator::target`]; [`Estimator::raw_target`] is the camera's):
//! - at `ṽ_t ≥ min_speed_mps`: `θ_ref = θ̃_t + clamp(ω̃_t τ, ±max_heading_advance_rad)`, τ =
//!   `heading_lag_s` (a 2nd-order Butterworth at f_c delays a ramp by `√2 / (2π f_c)`, 0.45 s
//!   at the shipped 0.5 Hz), and `ω_ref = ω̃_t`;
//! - below it: `θ_ref = θ̃_t` (the camera holds the last heading of motion) and `ω_ref = 0`:
//!   the scoring counts no heading there either (5.1.5b with `heading_min_speed_mps`), and a
//!   turn rate from a nearly still target would only curl the predicted path.
//!
//! The first reading is the observer's reference: the robot is taken at rest with zero
//! integral errors (world-sim starts it so). An agent started on a moving robot converges in
//! ω and i within the observer's time constants, but keeps the integrators' offset.

use std::collections::VecDeque;

use atoc_control::time::ns_to_s;
use atoc_control::{DdrParams, DdrState, ObserverConfig, WheelInput, WheelObserver, WheelStates};
use atoc_nmpc::TargetState;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::error::InputError;

/// Encoder readings waiting for the tick they belong to; the oldest is dropped beyond this.
pub const MAX_PENDING_ENCODERS: usize = 100_000;

/// Encoder readings kept for odometry \[ns\]: a pose older than this is carried forward
/// from the oldest kept reading only (the agent stops the robot long before, see
/// `AgentConfig::camera_max_age_s`).
pub const ODOMETRY_HISTORY_NS: u64 = 2_000_000_000;

/// Longest encoder interval integrated \[s\]; past it the observer restarts its angle
/// reference (the robot's motion in between is unknown).
pub const MAX_ENCODER_GAP_S: f64 = 10.0;

/// How the camera's target estimate becomes the NMPC's reference (module docs). The default
/// passes it through unchanged (the thesis's use of the camera's ξ̃_t).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceConfig {
    /// Below this target speed ω_t is not used and θ_t not advanced \[m/s\] (default 0: off;
    /// the shipped system file sets the scoring's `heading_min_speed_mps`, 0.1).
    pub min_speed_mps: f64,
    /// Lag of the camera's θ_t, made up by `ω_t · heading_lag_s` \[s\] (default 0: off).
    pub heading_lag_s: f64,
    /// Largest advance of θ_t \[rad\] (default 0.5): the lag compensation must not turn a
    /// transient of ω_t into a swing of the reference.
    pub max_heading_advance_rad: f64,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            min_speed_mps: 0.0,
            heading_lag_s: 0.0,
            max_heading_advance_rad: 0.5,
        }
    }
}

impl ReferenceConfig {
    pub fn validate(&self) -> Result<(), atoc_control::check::InvalidValue> {
        use atoc_control::check::non_negative;
        non_negative("reference.min_speed_mps", self.min_speed_mps)?;
        non_negative("reference.heading_lag_s", self.heading_lag_s)?;
        non_negative(
            "reference.max_heading_advance_rad",
            self.max_heading_advance_rad,
        )?;
        Ok(())
    }

    /// The reference made from the camera's target (module docs).
    pub fn apply(&self, t: &TargetState) -> TargetState {
        if t.v_mps < self.min_speed_mps {
            return TargetState {
                omega_radps: 0.0,
                ..*t
            };
        }
        let lim = self.max_heading_advance_rad;
        TargetState {
            theta_rad: t.theta_rad + (t.omega_radps * self.heading_lag_s).clamp(-lim, lim),
            ..*t
        }
    }
}

/// Wheel set-points `[ω_dr, ω_dl]` in force over time, as this agent commanded them.
#[derive(Debug, Clone)]
pub struct CommandSchedule {
    /// `(effective_ns, ω_d)`, sorted by time; the first entry is in force from its time on.
    entries: VecDeque<(u64, [f64; 2])>,
}

impl Default for CommandSchedule {
    fn default() -> Self {
        Self::new()
    }
}

impl CommandSchedule {
    /// Zero set-points from t = 0 (the robot starts still).
    pub fn new() -> Self {
        Self {
            entries: VecDeque::from([(0, [0.0, 0.0])]),
        }
    }

    /// Records `omega_d` in force from `effective_ns`; among equal times the later call wins
    /// (as world-sim applies them).
    pub fn push(&mut self, effective_ns: u64, omega_d: [f64; 2]) {
        let at = self.entries.partition_point(|(t, _)| *t <= effective_ns);
        self.entries.insert(at, (effective_ns, omega_d));
    }

    /// The set-point in force at `t_ns`.
    pub fn at(&self, t_ns: u64) -> [f64; 2] {
        let i = self.entries.partition_point(|(t, _)| *t <= t_ns);
        if i == 0 {
            [0.0, 0.0]
        } else {
            self.entries[i - 1].1
        }
    }

    /// Calls `f(a, b, ω_d)` for each constant piece of `[t0_ns, t1_ns]`, in time order.
    pub fn for_each_piece(&self, t0_ns: u64, t1_ns: u64, mut f: impl FnMut(u64, u64, [f64; 2])) {
        let mut a = t0_ns;
        let mut u = self.at(t0_ns);
        for &(t, next) in &self.entries {
            if t <= t0_ns {
                continue;
            }
            if t >= t1_ns {
                break;
            }
            f(a, t, u);
            a = t;
            u = next;
        }
        if t1_ns > a {
            f(a, t1_ns, u);
        }
    }

    /// Forgets entries superseded before `t_ns` (keeps the one in force then).
    pub fn prune_before(&mut self, t_ns: u64) {
        while self.entries.len() > 1 && self.entries[1].0 <= t_ns {
            self.entries.pop_front();
        }
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// Camera pose of the agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate {
    pub stamp_ns: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

/// Camera estimate of the target (quadrotor projection).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetEstimate {
    pub stamp_ns: u64,
    pub target: TargetState,
    /// False when the camera held it from its last good image.
    pub valid: bool,
}

/// One encoder reading: cumulative wheel angles `[ϑ_r, ϑ_l]` \[rad\] at `stamp_ns`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoders {
    pub stamp_ns: u64,
    pub angles_rad: [f64; 2],
}

/// ξ̃ and ξ̃_t from the camera estimates, the encoders and the commands sent.
#[derive(Debug, Clone)]
pub struct Estimator {
    observer: WheelObserver,
    schedule: CommandSchedule,
    /// Last reading the observer has consumed.
    last_encoders: Option<Encoders>,
    pending: VecDeque<Encoders>,
    dropped_encoders: u64,
    /// Readings consumed, newest last, for odometry (the last [`ODOMETRY_HISTORY_NS`]).
    odometry: VecDeque<Encoders>,
    wheel_radius_m: f64,
    axle_length_m: f64,
    pose: Option<PoseEstimate>,
    target: Option<TargetEstimate>,
    reference: ReferenceConfig,
}

fn finite(what: &'static str, vals: &[f64]) -> Result<(), InputError> {
    if vals.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(InputError::NonFinite { what })
    }
}

impl Estimator {
    pub fn new(
        ddr: &DdrParams,
        observer: &ObserverConfig,
    ) -> Result<Self, atoc_control::ObserverError> {
        Ok(Self {
            observer: WheelObserver::new(ddr, observer)?,
            schedule: CommandSchedule::new(),
            last_encoders: None,
            pending: VecDeque::new(),
            dropped_encoders: 0,
            odometry: VecDeque::new(),
            wheel_radius_m: ddr.wheel_radius_m,
            axle_length_m: ddr.axle_length_m,
            pose: None,
            target: None,
            reference: ReferenceConfig::default(),
        })
    }

    /// Shapes the target estimates into the reference by `r` from now on (module docs).
    pub fn with_reference(mut self, r: ReferenceConfig) -> Self {
        self.reference = r;
        self
    }

    pub fn schedule(&self) -> &CommandSchedule {
        &self.schedule
    }

    /// Records a command sent, in force from `effective_ns`.
    pub fn record_command(&mut self, effective_ns: u64, omega_d: [f64; 2]) {
        self.schedule.push(effective_ns, omega_d);
    }

    /// Queues a reading (checked now, applied by [`Self::apply_encoders`]).
    pub fn push_encoders(&mut self, e: Encoders) -> Result<(), InputError> {
        finite("encoder angle", &e.angles_rad)?;
        // world-sim publishes readings in time order: an older one is a replay, and queued it
        // would only be refused at the tick after taking the place of a real one.
        let newest = self.pending.back().or(self.last_encoders.as_ref());
        if let Some(last) = newest
            && e.stamp_ns <= last.stamp_ns
        {
            return Err(InputError::OutOfOrder {
                what: "encoder reading",
                stamp_ns: e.stamp_ns,
                last_ns: last.stamp_ns,
            });
        }
        if self.pending.len() >= MAX_PENDING_ENCODERS {
            self.pending.pop_front();
            self.dropped_encoders += 1;
        }
        self.pending.push_back(e);
        Ok(())
    }

    /// Readings dropped from a full queue.
    pub fn dropped_encoders(&self) -> u64 {
        self.dropped_encoders
    }

    /// Feeds the observer every queued reading stamped at or before `upto_ns`, in order.
    /// Readings not after the last one consumed are refused (one error each, the rest go on).
    pub fn apply_encoders(&mut self, upto_ns: u64) -> Vec<InputError> {
        let mut errors = Vec::new();
        while self.pending.front().is_some_and(|e| e.stamp_ns <= upto_ns) {
            let e = self.pending.pop_front().expect("front checked");
            if let Err(err) = self.observe(e) {
                errors.push(err);
            }
        }
        errors
    }

    fn observe(&mut self, e: Encoders) -> Result<(), InputError> {
        let r = self.observe_wheels(e);
        if self.last_encoders == Some(e) {
            if r.is_err() {
                // The angle reference restarted: odometry cannot span the gap.
                self.odometry.clear();
            }
            self.odometry.push_back(e);
            while self
                .odometry
                .front()
                .is_some_and(|o| e.stamp_ns - o.stamp_ns > ODOMETRY_HISTORY_NS)
            {
                self.odometry.pop_front();
            }
        }
        r
    }

    fn observe_wheels(&mut self, e: Encoders) -> Result<(), InputError> {
        let y1 = Vector2::from(e.angles_rad);
        let Some(last) = self.last_encoders else {
            self.observer.reset(&WheelStates::zeros(), &y1);
            self.last_encoders = Some(e);
            return Ok(());
        };
        if e.stamp_ns <= last.stamp_ns {
            return Err(InputError::OutOfOrder {
                what: "encoder reading",
                stamp_ns: e.stamp_ns,
                last_ns: last.stamp_ns,
            });
        }
        let (t0, t1) = (last.stamp_ns, e.stamp_ns);
        let span_s = ns_to_s(t1 - t0);
        if span_s > MAX_ENCODER_GAP_S {
            // Lost track: keep the wheel estimate, restart the angle reference here.
            let w = self.observer.wheel_states();
            self.observer.reset(&w, &y1);
            self.last_encoders = Some(e);
            self.schedule.prune_before(t1);
            return Err(InputError::EncoderGap { gap_s: span_s });
        }
        let y0 = Vector2::from(last.angles_rad);
        let span = (t1 - t0) as f64;
        let observer = &mut self.observer;
        let mut err = None;
        self.schedule.for_each_piece(t0, t1, |a, b, u| {
            if err.is_some() {
                return;
            }
            let y = if b == t1 {
                y1
            } else {
                y0 + (y1 - y0) * ((b - t0) as f64 / span)
            };
            let dt_s = ns_to_s(b - a);
            if let Err(e) = observer.update(&y, &WheelInput::from(u), None, dt_s) {
                err = Some(e);
            }
        });
        self.last_encoders = Some(e);
        self.schedule.prune_before(t1);
        match err {
            // Unreachable with checked inputs (finite angles and set-points, bounded gap).
            Some(e) => Err(InputError::Observer(e)),
            None => Ok(()),
        }
    }

    /// Stamp of the last reading the observer consumed.
    pub fn encoders_stamp_ns(&self) -> Option<u64> {
        self.last_encoders.map(|e| e.stamp_ns)
    }

    /// Accepts a camera pose of this robot (finite, not older than the current one).
    pub fn set_pose(&mut self, p: PoseEstimate) -> Result<(), InputError> {
        finite("camera pose", &[p.x_m, p.y_m, p.theta_rad])?;
        if let Some(last) = self.pose
            && p.stamp_ns < last.stamp_ns
        {
            return Err(InputError::OutOfOrder {
                what: "camera pose",
                stamp_ns: p.stamp_ns,
                last_ns: last.stamp_ns,
            });
        }
        self.pose = Some(p);
        Ok(())
    }

    /// Accepts a camera target estimate (finite, not older than the current one).
    pub fn set_target(&mut self, t: TargetEstimate) -> Result<(), InputError> {
        finite("camera target", &t.target.to_array())?;
        if let Some(last) = self.target
            && t.stamp_ns < last.stamp_ns
        {
            return Err(InputError::OutOfOrder {
                what: "camera target",
                stamp_ns: t.stamp_ns,
                last_ns: last.stamp_ns,
            });
        }
        self.target = Some(t);
        Ok(())
    }

    pub fn pose(&self) -> Option<PoseEstimate> {
        self.pose
    }

    /// The target as the NMPC's reference: the camera's, shaped by [`ReferenceConfig`].
    pub fn target(&self) -> Option<TargetEstimate> {
        self.target.map(|t| TargetEstimate {
            target: self.reference.apply(&t.target),
            ..t
        })
    }

    /// The camera's target estimate as it came.
    pub fn raw_target(&self) -> Option<TargetEstimate> {
        self.target
    }

    /// Observer wheel states `[i_r, ω_r, e_r, i_l, ω_l, e_l]`.
    pub fn wheel_states(&self) -> WheelStates {
        self.observer.wheel_states()
    }

    /// ξ̃ (5.1.4): the camera pose with the observer's wheel states; `None` before the first
    /// camera pose.
    pub fn agent_state(&self) -> Option<DdrState> {
        self.state_from(self.pose?)
    }

    /// ξ̃ at `t_ns`: the camera pose carried forward by odometry from its stamp to the newest
    /// encoder reading at or before `t_ns` (module docs), with the observer's wheel states.
    pub fn agent_state_at(&self, t_ns: u64) -> Option<DdrState> {
        self.state_from(self.dead_reckoned(self.pose?, t_ns))
    }

    /// `p` advanced by the encoder odometry over `(p.stamp_ns, t_ns]`.
    pub fn dead_reckoned(&self, p: PoseEstimate, t_ns: u64) -> PoseEstimate {
        let (r, axle) = (self.wheel_radius_m, self.axle_length_m);
        let mut out = p;
        let mut from: Option<(u64, [f64; 2])> = None;
        let readings = self.odometry.iter().take_while(|e| e.stamp_ns <= t_ns);
        for (prev, e) in std::iter::once(None)
            .chain(self.odometry.iter().map(Some))
            .zip(readings)
        {
            if e.stamp_ns <= p.stamp_ns {
                continue;
            }
            let start = match (from, prev) {
                (Some(f), _) => f,
                // The angles at the pose's stamp, on the encoders' first-order hold.
                (None, Some(a)) if a.stamp_ns <= p.stamp_ns => {
                    let f = (p.stamp_ns - a.stamp_ns) as f64 / (e.stamp_ns - a.stamp_ns) as f64;
                    let at = |i: usize| a.angles_rad[i] + f * (e.angles_rad[i] - a.angles_rad[i]);
                    (p.stamp_ns, [at(0), at(1)])
                }
                // No reading before the pose: from the oldest one kept.
                _ => {
                    from = Some((e.stamp_ns, e.angles_rad));
                    continue;
                }
            };
            let d_r = e.angles_rad[0] - start.1[0];
            let d_l = e.angles_rad[1] - start.1[1];
            let ds = r * (d_r + d_l) / 2.0;
            let dth = r * (d_r - d_l) / axle;
            let mid = out.theta_rad + dth / 2.0;
            out.x_m += ds * mid.cos();
            out.y_m += ds * mid.sin();
            out.theta_rad += dth;
            out.stamp_ns = e.stamp_ns;
            from = Some((e.stamp_ns, e.angles_rad));
        }
        out
    }

    fn state_from(&self, p: PoseEstimate) -> Option<DdrState> {
        let mut xi = DdrState::zeros();
        xi[0] = p.x_m;
        xi[1] = p.y_m;
        xi[2] = p.theta_rad;
        self.observer.write_agent_state(&mut xi);
        Some(xi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(theta_rad: f64, v_mps: f64, omega_radps: f64) -> TargetState {
        TargetState {
            x_m: 1.0,
            y_m: -2.0,
            theta_rad,
            v_mps,
            omega_radps,
        }
    }

    #[test]
    fn the_default_reference_is_the_camera_estimate() {
        let t = target(0.3, 0.01, 2.0);
        assert_eq!(ReferenceConfig::default().apply(&t), t);
    }

    /// A target on a circle at rate ω seen through a lag τ: θ̃ = θ(t − τ), so θ̃ + ω τ is the
    /// heading now; the advance is clamped, and a slow target keeps its heading with ω = 0.
    #[test]
    fn the_reference_makes_up_the_lag_and_drops_a_slow_targets_turn_rate() {
        let r = ReferenceConfig {
            min_speed_mps: 0.1,
            heading_lag_s: 0.45,
            max_heading_advance_rad: 0.5,
        };
        let (omega, tau, t_now) = (0.3, 0.45, 7.0);
        let seen = target(omega * (t_now - tau), 0.2, omega);
        let got = r.apply(&seen);
        assert!((got.theta_rad - omega * t_now).abs() < 1e-12);
        assert_eq!((got.x_m, got.y_m, got.v_mps), (1.0, -2.0, 0.2));
        assert_eq!(got.omega_radps, omega);
        // 3 rad/s × 0.45 s = 1.35 rad: clamped to 0.5 either way.
        assert!((r.apply(&target(0.0, 0.2, 3.0)).theta_rad - 0.5).abs() < 1e-12);
        assert!((r.apply(&target(0.0, 0.2, -3.0)).theta_rad + 0.5).abs() < 1e-12);
        let slow = r.apply(&target(1.2, 0.05, 0.8));
        assert_eq!((slow.theta_rad, slow.omega_radps), (1.2, 0.0));
        let bad = ReferenceConfig {
            heading_lag_s: -1.0,
            ..r
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn the_estimator_hands_out_the_shaped_target_and_keeps_the_raw_one() {
        let r = ReferenceConfig {
            min_speed_mps: 0.1,
            heading_lag_s: 0.5,
            max_heading_advance_rad: 1.0,
        };
        let mut est = Estimator::new(&DdrParams::thesis(), &ObserverConfig::default())
            .unwrap()
            .with_reference(r);
        assert!(est.target().is_none());
        let raw = target(0.2, 0.3, 0.4);
        est.set_target(TargetEstimate {
            stamp_ns: 5,
            target: raw,
            valid: true,
        })
        .unwrap();
        assert_eq!(est.raw_target().unwrap().target, raw);
        let shaped = est.target().unwrap();
        assert_eq!(shaped.stamp_ns, 5);
        assert!((shaped.target.theta_rad - 0.4).abs() < 1e-12);
    }
}
