//! The entry: this robot's encoder readings and camera estimates, checked and counted, into
//! the [`Estimator`].

use atoc_control::DdrState;
use atoc_nmpc::TargetState;
use atoc_protocol::{CameraUav, CameraUgv, EncoderReading, Id};

use crate::error::InputError;
use crate::estimate::{Encoders, Estimator, PoseEstimate, TargetEstimate};
use crate::report::AgentReport;

/// The inputs of one robot, from one camera or any.
pub(crate) struct Inputs {
    pub robot: Id,
    camera: Option<Id>,
    pub est: Estimator,
    /// Readings the observer refused at a tick, for the service to count by reason and log.
    pub refused: Vec<InputError>,
}

impl Inputs {
    pub fn new(robot: Id, camera: Option<Id>, est: Estimator) -> Self {
        Self {
            robot,
            camera,
            est,
            refused: Vec::new(),
        }
    }

    /// Queues an encoder reading for the tick it belongs to.
    pub fn encoders(
        &mut self,
        r: &EncoderReading,
        report: &mut AgentReport,
    ) -> Result<(), InputError> {
        let res = self
            .check_robot("encoder reading", &r.robot)
            .and_then(|()| {
                self.est.push_encoders(Encoders {
                    stamp_ns: r.stamp_ns,
                    angles_rad: [r.angle_r_rad, r.angle_l_rad],
                })
            });
        report.bad_inputs.encoders += u64::from(res.is_err());
        res
    }

    /// A camera pose; `Ok(false)` when it is another camera's.
    pub fn camera_ugv(
        &mut self,
        m: &CameraUgv,
        report: &mut AgentReport,
    ) -> Result<bool, InputError> {
        if !self.is_our_camera(&m.cam) {
            return Ok(false);
        }
        let res = self.check_robot("camera pose", &m.robot).and_then(|()| {
            self.est.set_pose(PoseEstimate {
                stamp_ns: m.stamp_ns,
                x_m: m.x_m,
                y_m: m.y_m,
                theta_rad: m.theta_rad,
            })
        });
        report.bad_inputs.camera_ugv += u64::from(res.is_err());
        res.map(|()| true)
    }

    /// A camera target estimate; `Ok(false)` when it is another camera's.
    pub fn camera_uav(
        &mut self,
        m: &CameraUav,
        report: &mut AgentReport,
    ) -> Result<bool, InputError> {
        if !self.is_our_camera(&m.cam) {
            return Ok(false);
        }
        let res = self.est.set_target(TargetEstimate {
            stamp_ns: m.stamp_ns,
            target: TargetState::from_array(m.target()),
            valid: m.valid,
        });
        report.bad_inputs.camera_uav += u64::from(res.is_err());
        res.map(|()| true)
    }

    /// Both camera estimates are stamped at or after `t_ns`.
    pub fn camera_ready(&self, t_ns: u64) -> bool {
        let pose = self.est.pose().is_some_and(|p| p.stamp_ns >= t_ns);
        let target = self.est.target().is_some_and(|t| t.stamp_ns >= t_ns);
        pose && target
    }

    /// Feeds the observer the encoders up to `t_k` and returns ξ̃(t_k) and ξ̃_t, counting
    /// what was refused and what is older than the tick; `None` before the first camera
    /// estimates.
    pub fn at_tick(
        &mut self,
        t_k: u64,
        report: &mut AgentReport,
    ) -> Option<(DdrState, TargetEstimate)> {
        for e in self.est.apply_encoders(t_k) {
            report.bad_inputs.encoders += 1;
            self.refused.push(e);
        }
        report.bad_inputs.encoders_dropped = self.est.dropped_encoders();
        let (state, pose, target) = (
            self.est.agent_state_at(t_k)?,
            self.est.pose()?,
            self.est.target()?,
        );
        let stale = &mut report.stale_inputs;
        stale.camera_ugv += u64::from(pose.stamp_ns < t_k);
        stale.camera_uav += u64::from(target.stamp_ns < t_k);
        stale.encoders += u64::from(self.est.encoders_stamp_ns().is_none_or(|s| s < t_k));
        stale.target_held_by_camera += u64::from(!target.valid);
        Some((state, target))
    }

    /// Age at `t_ns` of the older of the two camera estimates \[s\] (infinite without one).
    pub fn camera_age_s(&self, t_ns: u64) -> f64 {
        let stamp = match (self.est.pose(), self.est.target()) {
            (Some(p), Some(t)) => p.stamp_ns.min(t.stamp_ns),
            _ => return f64::INFINITY,
        };
        atoc_control::time::ns_to_s(t_ns.saturating_sub(stamp))
    }

    fn is_our_camera(&self, cam: &Id) -> bool {
        self.camera.as_ref().is_none_or(|c| c == cam)
    }

    fn check_robot(&self, what: &'static str, robot: &Id) -> Result<(), InputError> {
        if *robot == self.robot {
            Ok(())
        } else {
            Err(InputError::WrongRobot {
                what,
                expected: self.robot.to_string(),
                got: robot.to_string(),
            })
        }
    }
}
