//! One simulated ground robot: the 9-state DDR (5.1.2) plus its two wheel angles, a queue of
//! wheel commands ordered by the time they take effect, and its encoder noise stream.
//!
//! State `[ξ (9), φ_r, φ_l]` with `φ̇_r = ω_r`, `φ̇_l = ω_l`, integrated with RK4 in the
//! substeps [`DdrModel::substeps_for`] asks. A command takes effect exactly at its effective
//! time: an integration interval that contains it is split there. Until a newer command takes
//! effect the robot holds the last one (zero at start).

use atoc_control::{DdrModel, DdrState, rk4};
use nalgebra::SVector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::RobotConfig;
use crate::encoder::{self, EncoderReading};
use crate::error::WorldError;

/// DDR state plus wheel angles.
pub type RobotVector = SVector<f64, 11>;

/// Pending commands per robot beyond which `apply_command_at` refuses.
pub const COMMAND_QUEUE_CAPACITY: usize = 1024;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Pending {
    effective_ns: u64,
    seq: u64,
    omega_d: [f64; 2],
}

#[derive(Debug, Clone)]
pub struct SimRobot {
    pub id: String,
    model: DdrModel,
    x: RobotVector,
    command: [f64; 2],
    queue: Vec<Pending>,
    seq: u64,
    rng: ChaCha8Rng,
}

impl SimRobot {
    /// `stream` selects this robot's noise stream of the world seed.
    pub fn new(cfg: &RobotConfig, seed: u64, stream: u64) -> Result<Self, WorldError> {
        let model = DdrModel::new(cfg.truth_params())?;
        let mut x = RobotVector::zeros();
        x.fixed_rows_mut::<9>(0).copy_from(&cfg.initial.to_state());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Ok(Self {
            id: cfg.id.clone(),
            model,
            x,
            command: [0.0; 2],
            queue: Vec::new(),
            seq: 0,
            rng,
        })
    }

    pub fn model(&self) -> &DdrModel {
        &self.model
    }
    pub fn state(&self) -> DdrState {
        self.x.fixed_rows::<9>(0).into_owned()
    }
    pub fn wheel_angles_rad(&self) -> [f64; 2] {
        [self.x[9], self.x[10]]
    }
    /// The command in force.
    pub fn command(&self) -> [f64; 2] {
        self.command
    }
    pub fn pending_commands(&self) -> usize {
        self.queue.len()
    }

    /// Queue `omega_d` to take effect at `effective_ns`; among equal times the later call wins.
    pub fn push_command(
        &mut self,
        index: usize,
        effective_ns: u64,
        omega_d: [f64; 2],
    ) -> Result<(), WorldError> {
        if !omega_d.iter().all(|w| w.is_finite()) {
            return Err(WorldError::NonFiniteCommand(omega_d));
        }
        if self.queue.len() >= COMMAND_QUEUE_CAPACITY {
            return Err(WorldError::QueueFull {
                robot: index,
                capacity: COMMAND_QUEUE_CAPACITY,
            });
        }
        let p = Pending {
            effective_ns,
            seq: self.seq,
            omega_d,
        };
        self.seq += 1;
        let at = self
            .queue
            .partition_point(|q| (q.effective_ns, q.seq) <= (p.effective_ns, p.seq));
        self.queue.insert(at, p);
        Ok(())
    }

    fn integrate(&mut self, dt_ns: u64) {
        if dt_ns == 0 {
            return;
        }
        let dt = dt_ns as f64 * 1e-9;
        let u = atoc_control::WheelInput::new(self.command[0], self.command[1]);
        let n = self.model.substeps_for(dt);
        let model = &self.model;
        self.x = rk4::step_substeps(
            |y: &RobotVector| {
                let xi: DdrState = y.fixed_rows::<9>(0).into_owned();
                let d = model.derivative(&xi, &u);
                let mut out = RobotVector::zeros();
                out.fixed_rows_mut::<9>(0).copy_from(&d);
                out[9] = y[atoc_control::ddr::idx::OMEGA_R];
                out[10] = y[atoc_control::ddr::idx::OMEGA_L];
                out
            },
            &self.x,
            dt,
            n,
        );
    }

    /// Advance from `t0_ns` to `t1_ns`, switching commands at their effective times. A command
    /// already due at `t0_ns` (late) takes effect at `t0_ns`; one due at `t1_ns` waits for the
    /// next interval.
    pub fn advance(&mut self, t0_ns: u64, t1_ns: u64) -> bool {
        let mut cur = t0_ns;
        while let Some(front) = self.queue.first().copied() {
            if front.effective_ns >= t1_ns {
                break;
            }
            let te = front.effective_ns.max(cur);
            self.integrate(te - cur);
            cur = te;
            self.command = front.omega_d;
            self.queue.remove(0);
        }
        self.integrate(t1_ns - cur);
        self.x.iter().all(|v| v.is_finite())
    }

    /// An encoder sample at `t_ns` of robot `index`.
    pub fn sample_encoders(
        &mut self,
        index: usize,
        t_ns: u64,
        counts_per_rev: u32,
        noise_std_counts: f64,
    ) -> EncoderReading {
        let mut counts = [0i64; 2];
        for (k, c) in counts.iter_mut().enumerate() {
            let noise = if noise_std_counts > 0.0 {
                noise_std_counts * encoder::standard_normal(&mut self.rng)
            } else {
                0.0
            };
            *c = encoder::quantize(self.x[9 + k], counts_per_rev, noise);
        }
        EncoderReading {
            robot: index,
            t_ns,
            counts,
            angle_rad: counts.map(|c| encoder::count_angle(c, counts_per_rev)),
        }
    }
}
