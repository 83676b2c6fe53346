//! Scoring a chase from the truth streams: planar distance between the quadrotor's ground
//! projection and the robot, and heading alignment modulo π (Problem 5.1.1: 5.1.5a, 5.1.5b).

use serde::Serialize;

/// Heading alignment error modulo π, in [−π/2, π/2): 0 when the robot is aligned with the
/// target's direction of motion either way round (5.1.5b).
pub fn alignment_error_rad(theta_target_rad: f64, theta_robot_rad: f64) -> f64 {
    let half = std::f64::consts::FRAC_PI_2;
    let pi = std::f64::consts::PI;
    (theta_target_rad - theta_robot_rad + half).rem_euclid(pi) - half
}

/// Accumulates the errors of one robot after a transient.
#[derive(Debug, Clone)]
pub struct ChaseMetrics {
    transient_s: f64,
    /// Below this planar target speed the heading of motion is undefined (3.2.13's ε_v).
    min_speed_mps: f64,
    pos_sq_sum: f64,
    pos_max: f64,
    pos_n: u64,
    head_sq_sum: f64,
    head_n: u64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ChaseScore {
    pub position_error_rms_m: f64,
    pub position_error_max_m: f64,
    pub heading_error_rms_rad: f64,
    pub samples: u64,
    pub heading_samples: u64,
}

impl ChaseMetrics {
    pub fn new(transient_s: f64, min_speed_mps: f64) -> Self {
        Self {
            transient_s,
            min_speed_mps,
            pos_sq_sum: 0.0,
            pos_max: 0.0,
            pos_n: 0,
            head_sq_sum: 0.0,
            head_n: 0,
        }
    }

    /// One sample: the UAV's position and world velocity, the robot's pose, at time `t_s`.
    pub fn add(&mut self, t_s: f64, uav_xy: [f64; 2], uav_vxy: [f64; 2], ugv_pose: [f64; 3]) {
        if t_s < self.transient_s {
            return;
        }
        let values = [
            uav_xy[0],
            uav_xy[1],
            uav_vxy[0],
            uav_vxy[1],
            ugv_pose[0],
            ugv_pose[1],
            ugv_pose[2],
        ];
        if !values.iter().all(|v| v.is_finite()) {
            return;
        }
        let d = (uav_xy[0] - ugv_pose[0]).hypot(uav_xy[1] - ugv_pose[1]);
        self.pos_sq_sum += d * d;
        self.pos_max = self.pos_max.max(d);
        self.pos_n += 1;
        if uav_vxy[0].hypot(uav_vxy[1]) >= self.min_speed_mps {
            let e = alignment_error_rad(uav_vxy[1].atan2(uav_vxy[0]), ugv_pose[2]);
            self.head_sq_sum += e * e;
            self.head_n += 1;
        }
    }

    pub fn score(&self) -> ChaseScore {
        let rms = |s: f64, n: u64| {
            if n == 0 {
                f64::NAN
            } else {
                (s / n as f64).sqrt()
            }
        };
        ChaseScore {
            position_error_rms_m: rms(self.pos_sq_sum, self.pos_n),
            position_error_max_m: self.pos_max,
            heading_error_rms_rad: rms(self.head_sq_sum, self.head_n),
            samples: self.pos_n,
            heading_samples: self.head_n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn alignment_is_modulo_pi() {
        for base in [-3.0, -1.0, 0.0, 0.5, 2.0] {
            assert!(alignment_error_rad(base, base).abs() < 1e-12);
            assert!(alignment_error_rad(base + PI, base).abs() < 1e-12);
            assert!(alignment_error_rad(base - 3.0 * PI, base).abs() < 1e-9);
            assert!((alignment_error_rad(base + 0.3, base) - 0.3).abs() < 1e-12);
            assert!((alignment_error_rad(base + PI - 0.3, base) + 0.3).abs() < 1e-12);
        }
    }

    #[test]
    fn rms_over_samples_after_transient() {
        let mut m = ChaseMetrics::new(1.0, 0.05);
        // Before the transient: ignored however large.
        m.add(0.5, [10.0, 0.0], [1.0, 0.0], [0.0, 0.0, 0.0]);
        // Errors of 0.3 and 0.4 m: RMS = sqrt((0.09 + 0.16) / 2).
        m.add(1.0, [0.3, 0.0], [1.0, 0.0], [0.0, 0.0, 0.1]);
        m.add(2.0, [0.0, 0.4], [0.0, 0.0], [0.0, 0.0, 0.0]);
        let s = m.score();
        assert_eq!(s.samples, 2);
        assert!((s.position_error_rms_m - (0.125f64).sqrt()).abs() < 1e-12);
        assert!((s.position_error_max_m - 0.4).abs() < 1e-12);
        // Heading counted only while the target moves.
        assert_eq!(s.heading_samples, 1);
        assert!((s.heading_error_rms_rad - 0.1).abs() < 1e-12);
    }
}
