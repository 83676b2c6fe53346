//! The pure world: the quadrotor flying its scenario and the ground robots, advanced in
//! fixed fine steps of simulated time. No I/O, no clock, no network: time comes in as
//! `advance_to(t_ns)`, commands as `apply_command_at(robot, t_ns, ω_d)`.
//!
//! # Time
//! Simulated time is a `u64` of nanoseconds on the grid `k · fine_step_ns`. `advance_to(t)`
//! moves to the last grid point `≤ t`, so the result never depends on how the caller slices
//! time: one call to 10 s and a thousand calls give bit-identical states. Robot commands are
//! exact in time (the robot's interval is split at the effective time); the quadrotor's
//! reference is a function of time, evaluated at the RK4 stage times.
//!
//! # Encoders
//! Sampled on the grid `k · 10⁹ / rate_hz` (k ≥ 0; t = 0 included) and queued until
//! [`World::take_encoder_readings`]. At most [`MAX_QUEUED_READINGS`] are kept (oldest dropped,
//! counted by [`World::dropped_readings`]).

use std::collections::VecDeque;

use atoc_control::DdrState;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config::WorldConfig;
use crate::encoder::EncoderReading;
use crate::error::WorldError;
use crate::quadrotor::{QuadState, Quadrotor};
use crate::robot::SimRobot;
use crate::scenario::Scenario;
use crate::trajectory::RefSample;

/// Largest number of encoder readings kept between two drains.
pub const MAX_QUEUED_READINGS: usize = 1 << 20;

/// The true quadrotor state at an instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UavTruth {
    pub t_ns: u64,
    pub position_m: [f64; 3],
    /// Roll, pitch, yaw (ZYX) \[rad\].
    pub euler_rad: [f64; 3],
    /// World frame \[m/s\].
    pub velocity_mps: [f64; 3],
    /// Body frame \[rad/s\].
    pub body_rates_radps: [f64; 3],
    /// After saturation \[rad/s\].
    pub rotor_speeds_radps: [f64; 4],
    /// Total thrust produced \[N\].
    pub thrust_n: f64,
}

impl UavTruth {
    /// The exact ground projection 3.2.10 (x_t, y_t, ϑ_t, v_t); ϑ_t = atan2(v_y, v_x) is
    /// meaningless when v_t ≈ 0 (the estimator's 3.2.13 handles that, not the truth).
    pub fn ground_projection(&self) -> [f64; 4] {
        let [vx, vy, _] = self.velocity_mps;
        [
            self.position_m[0],
            self.position_m[1],
            vy.atan2(vx),
            vx.hypot(vy),
        ]
    }
}

/// The true state of one ground robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UgvTruth {
    pub t_ns: u64,
    pub robot: usize,
    /// `[x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l]` (5.1.1).
    pub state: [f64; 9],
    /// Integrated wheel angles `[φ_r, φ_l]` \[rad\].
    pub wheel_angles_rad: [f64; 2],
    /// Wheel speed set-points in force `[ω_dr, ω_dl]` \[rad/s\].
    pub command_radps: [f64; 2],
}

#[derive(Debug, Clone)]
pub struct World {
    config: WorldConfig,
    scenario: Scenario,
    quad: Quadrotor,
    uav: QuadState,
    robots: Vec<SimRobot>,
    t_ns: u64,
    encoder_period_ns: u64,
    next_encoder_ns: u64,
    readings: VecDeque<EncoderReading>,
    dropped: u64,
}

impl World {
    /// A world at t = 0: the quadrotor at rest at the scenario's start, level, at the initial
    /// yaw reference; the robots at their initial states holding a zero command.
    pub fn new(config: WorldConfig, scenario: Scenario) -> Result<Self, WorldError> {
        config.validate()?;
        let quad = Quadrotor::new(&config.quadrotor)?;
        let r0 = scenario.trajectory().sample(0.0);
        let uav = QuadState::at_rest(r0.pos, r0.yaw_rad);
        let robots = config
            .robots
            .iter()
            .enumerate()
            .map(|(i, rc)| SimRobot::new(rc, config.seed, i as u64))
            .collect::<Result<Vec<_>, _>>()?;
        let mut w = Self {
            encoder_period_ns: config.encoder_period_ns(),
            config,
            scenario,
            quad,
            uav,
            robots,
            t_ns: 0,
            next_encoder_ns: 0,
            readings: VecDeque::new(),
            dropped: 0,
        };
        w.sample_encoders_if_due();
        Ok(w)
    }

    pub fn config(&self) -> &WorldConfig {
        &self.config
    }
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }
    pub fn quadrotor(&self) -> &Quadrotor {
        &self.quad
    }
    /// Current simulated time \[ns\].
    pub fn time_ns(&self) -> u64 {
        self.t_ns
    }
    pub fn fine_step_ns(&self) -> u64 {
        self.config.fine_step_ns
    }
    pub fn encoder_period_ns(&self) -> u64 {
        self.encoder_period_ns
    }
    /// Robot ids in config order (the index is the `robot` argument elsewhere).
    pub fn robot_ids(&self) -> Vec<&str> {
        self.robots.iter().map(|r| r.id.as_str()).collect()
    }
    pub fn robot_index(&self, id: &str) -> Option<usize> {
        self.robots.iter().position(|r| r.id == id)
    }
    pub fn robot(&self, index: usize) -> Option<&SimRobot> {
        self.robots.get(index)
    }

    /// Advance to the last grid point at or before `t_ns`.
    pub fn advance_to(&mut self, t_ns: u64) -> Result<(), WorldError> {
        if t_ns < self.t_ns {
            return Err(WorldError::TimeBackwards {
                now_ns: self.t_ns,
                requested_ns: t_ns,
            });
        }
        let step = self.config.fine_step_ns;
        while t_ns - self.t_ns >= step {
            self.step_once()?;
        }
        Ok(())
    }

    fn step_once(&mut self) -> Result<(), WorldError> {
        let step = self.config.fine_step_ns;
        let (t0, t1) = (self.t_ns, self.t_ns + step);
        let traj = self.scenario.trajectory();
        let next = self
            .quad
            .step(&self.uav, t0 as f64 * 1e-9, step as f64 * 1e-9, &|t| {
                traj.sample(t)
            });
        if !next.is_finite() {
            return Err(WorldError::Diverged {
                what: "quadrotor",
                t_ns: t1,
            });
        }
        self.uav = next;
        for r in &mut self.robots {
            if !r.advance(t0, t1) {
                return Err(WorldError::Diverged {
                    what: "ground robot",
                    t_ns: t1,
                });
            }
        }
        self.t_ns = t1;
        self.sample_encoders_if_due();
        Ok(())
    }

    fn sample_encoders_if_due(&mut self) {
        if self.t_ns != self.next_encoder_ns {
            return;
        }
        let enc = self.config.encoder;
        for (i, r) in self.robots.iter_mut().enumerate() {
            if self.readings.len() >= MAX_QUEUED_READINGS {
                self.readings.pop_front();
                self.dropped += 1;
            }
            let reading = r.sample_encoders(i, self.t_ns, enc.counts_per_rev, enc.noise_std_counts);
            self.readings.push_back(reading);
        }
        self.next_encoder_ns += self.encoder_period_ns;
    }

    /// Queue wheel speed set-points `[ω_dr, ω_dl]` for robot `robot`, effective at
    /// `effective_ns` (the service passes stamp + delay). A time already past takes effect at
    /// once (at the start of the next step); until then the robot holds its last command.
    pub fn apply_command_at(
        &mut self,
        robot: usize,
        effective_ns: u64,
        omega_d_radps: [f64; 2],
    ) -> Result<(), WorldError> {
        self.robots
            .get_mut(robot)
            .ok_or(WorldError::UnknownRobot(robot))?
            .push_command(robot, effective_ns, omega_d_radps)
    }

    /// Encoder readings sampled since the last call, in time order (robots in index order).
    pub fn take_encoder_readings(&mut self) -> Vec<EncoderReading> {
        self.readings.drain(..).collect()
    }

    /// Readings lost because nobody drained the queue.
    pub fn dropped_readings(&self) -> u64 {
        self.dropped
    }

    /// The full quadrotor state.
    pub fn uav_state(&self) -> &QuadState {
        &self.uav
    }

    /// The reference the quadrotor follows, now.
    pub fn reference(&self) -> RefSample {
        self.scenario.trajectory().sample(self.t_ns as f64 * 1e-9)
    }

    /// The true quadrotor state, now.
    pub fn uav(&self) -> UavTruth {
        let u = self.quad.control(&self.uav, &self.reference());
        let arr = |v: Vector3<f64>| [v[0], v[1], v[2]];
        let w = u.rotor_speeds_radps;
        UavTruth {
            t_ns: self.t_ns,
            position_m: arr(self.uav.position()),
            euler_rad: arr(self.uav.euler()),
            velocity_mps: arr(self.uav.velocity()),
            body_rates_radps: arr(self.uav.body_rates()),
            rotor_speeds_radps: [w[0], w[1], w[2], w[3]],
            thrust_n: u.thrust_n,
        }
    }

    /// The true 9-state of robot `robot`.
    pub fn ugv_state(&self, robot: usize) -> Option<DdrState> {
        self.robots.get(robot).map(|r| r.state())
    }

    /// The true state of robot `robot`, now.
    pub fn ugv(&self, robot: usize) -> Option<UgvTruth> {
        let r = self.robots.get(robot)?;
        let s = r.state();
        let mut state = [0.0; 9];
        state.copy_from_slice(s.as_slice());
        Some(UgvTruth {
            t_ns: self.t_ns,
            robot,
            state,
            wheel_angles_rad: r.wheel_angles_rad(),
            command_radps: r.command(),
        })
    }

    /// All robots, now.
    pub fn ugvs(&self) -> Vec<UgvTruth> {
        (0..self.robots.len()).filter_map(|i| self.ugv(i)).collect()
    }
}
