//! The closed-loop chase the warm benchmark runs. The agent plant is the same DDR model the
//! NMPC predicts with, stepped by Ts under the first input of each solution (Algorithm 1).
//! The target flies an arc of fixed centre whose speeds rise at a constant ratio `v_t/ω_t`,
//! the section of the thesis trajectory it names as the hardest (8.2: "the ratio between
//! v_t and ω_t remains the same, fixing the ICR, but the target velocities are
//! increasing"). Speeds are held over each period and the pose advanced in closed form
//! (3.1.1 under constant input), so the target stays exactly on its circle, while the NMPC
//! predicts it at constant speeds (6.3.6) and so always slightly behind.

use atoc_control::unicycle::{exact_motion, uni2ddr};
use atoc_control::wheel::steady_state;
use atoc_control::{DdrModel, DdrParams, DdrState, ModelError, WheelInput};
use atoc_nmpc::TargetState;
use nalgebra::Vector3;

/// Where the chase starts and how the target speeds up.
#[derive(Debug, Clone, PartialEq)]
pub struct ChaseScenario {
    pub name: &'static str,
    /// Agent state at t = 0.
    pub agent: DdrState,
    /// Target `[x_t, y_t, θ_t, v_t, ω_t]` at t = 0.
    pub target: [f64; 5],
    /// Rise of `v_t` per second [m/s²]; `ω_t` rises with it at the fixed ratio.
    pub accel_mps2: f64,
    /// `v_t` stops rising here [m/s].
    pub max_speed_mps: f64,
}

impl ChaseScenario {
    /// The target on an arc of radius 0.8 m, from 0.15 m/s (0.1875 rad/s) rising by
    /// 0.015 m/s² to 0.3 m/s (0.375 rad/s), reached after 10 s: the thesis does not
    /// tabulate its speeds, and these stay inside what the DDR can follow (7.1.1.2 b: at
    /// 0.3 m/s on this arc the outer wheel needs 9.7 of its 10 rad/s). The agent starts
    /// 11 cm behind and 0.1 rad off the target's heading, already rolling at 0.12 m/s
    /// straight ahead (wheels in their PI steady state, A.1.9). (From rest far away, full
    /// throttle straight ahead is a first-order stationary point of 6.3.6, and a chase from
    /// there would replay the cold start until the agent arrives.)
    pub fn arc() -> Self {
        let p = DdrParams::thesis();
        let w = uni2ddr(0.12, 0.0, p.wheel_radius_m, p.axle_length_m);
        let r = steady_state(&p.right, w[0]);
        let l = steady_state(&p.left, w[1]);
        Self {
            name: "arc",
            agent: DdrState::from([0.0, 0.0, -0.1, r[0], r[1], r[2], l[0], l[1], l[2]]),
            // 0.15 m/s and 0.1875 rad/s: radius 0.8 m.
            target: [0.1, 0.05, 0.0, 0.15, 0.1875],
            accel_mps2: 0.015,
            max_speed_mps: 0.3,
        }
    }
}

/// Agent plant and target, advanced one control period at a time.
#[derive(Debug, Clone)]
pub struct Chase {
    model: DdrModel,
    ts_s: f64,
    agent: DdrState,
    target: [f64; 5],
    accel_mps2: f64,
    max_speed_mps: f64,
    time_s: f64,
}

impl Chase {
    pub fn new(model: DdrModel, ts_s: f64, scenario: &ChaseScenario) -> Self {
        Self {
            model,
            ts_s,
            agent: scenario.agent,
            target: scenario.target,
            accel_mps2: scenario.accel_mps2,
            max_speed_mps: scenario.max_speed_mps,
            time_s: 0.0,
        }
    }

    pub fn agent(&self) -> &DdrState {
        &self.agent
    }

    pub fn target(&self) -> TargetState {
        TargetState::from_array(self.target)
    }

    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Planar distance between agent and target [m].
    pub fn distance_m(&self) -> f64 {
        (self.target[0] - self.agent[0]).hypot(self.target[1] - self.agent[1])
    }

    /// Apply `u = [ω_dr, ω_dl]` for one period, move the target along its arc, then raise
    /// its speeds for the next period.
    pub fn advance(&mut self, u: [f64; 2]) -> Result<(), ModelError> {
        self.agent = self
            .model
            .step(&self.agent, &WheelInput::new(u[0], u[1]), self.ts_s)?;
        let [x, y, th, v, om] = self.target;
        let p = exact_motion(&Vector3::new(x, y, th), v, om, self.ts_s);
        let v_next = (v + self.accel_mps2 * self.ts_s).min(self.max_speed_mps.max(v));
        let om_next = if v != 0.0 { om * v_next / v } else { om };
        self.target = [p[0], p[1], p[2], v_next, om_next];
        self.time_s += self.ts_s;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn center(t: &[f64; 5]) -> ([f64; 2], f64) {
        let radius = t[3] / t[4];
        (
            [t[0] - radius * t[2].sin(), t[1] + radius * t[2].cos()],
            radius,
        )
    }

    #[test]
    fn target_closes_its_circle_at_constant_speed() {
        let sc = ChaseScenario {
            accel_mps2: 0.0,
            ..ChaseScenario::arc()
        };
        let om = sc.target[4];
        // One full turn takes 2π/ω; pick a Ts that divides it exactly.
        let turns = 200;
        let ts = 2.0 * std::f64::consts::PI / om / turns as f64;
        let mut c = Chase::new(DdrModel::thesis(), ts, &sc);
        let (ctr, radius) = center(&sc.target);
        for _ in 0..turns {
            c.advance([0.0, 0.0]).unwrap();
            let t = c.target().to_array();
            let r = (t[0] - ctr[0]).hypot(t[1] - ctr[1]);
            assert!((r - radius).abs() < 1e-12, "{r} vs {radius}");
        }
        let t = c.target().to_array();
        assert!((t[0] - sc.target[0]).abs() < 1e-9 && (t[1] - sc.target[1]).abs() < 1e-9);
        assert!((c.time_s() - 2.0 * std::f64::consts::PI / om).abs() < 1e-9);
    }

    #[test]
    fn speeding_up_keeps_the_centre_of_rotation() {
        let sc = ChaseScenario::arc();
        let mut c = Chase::new(DdrModel::thesis(), 0.04, &sc);
        let (ctr, radius) = center(&sc.target);
        let mut path = 0.0;
        for k in 1..=400 {
            let before = c.target().to_array();
            c.advance([0.0, 0.0]).unwrap();
            let t = c.target().to_array();
            let r = (t[0] - ctr[0]).hypot(t[1] - ctr[1]);
            assert!((r - radius).abs() < 1e-9, "step {k}: radius {r}");
            assert!((t[3] / t[4] - radius).abs() < 1e-12);
            let expected_v = (sc.target[3] + sc.accel_mps2 * 0.04 * k as f64).min(0.3);
            assert!((t[3] - expected_v).abs() < 1e-12, "step {k}: v {}", t[3]);
            path += before[3] * 0.04;
        }
        // Arc length swept = Σ v·Ts, and the heading turned by it over the radius.
        let turned = c.target().to_array()[2] - sc.target[2];
        assert!((turned * radius - path).abs() < 1e-9, "{turned} {path}");
    }

    #[test]
    fn agent_follows_the_model_step() {
        let sc = ChaseScenario::arc();
        let m = DdrModel::thesis();
        let mut c = Chase::new(m.clone(), 0.04, &sc);
        let u = [3.0, 2.0];
        let expected = m
            .step(&sc.agent, &WheelInput::new(u[0], u[1]), 0.04)
            .unwrap();
        c.advance(u).unwrap();
        assert_eq!(*c.agent(), expected);
        // Equal wheel commands: the PI loops' integral action brings both wheels to exactly
        // ω_d (A.1.9), after which the heading stops turning and the agent drives straight
        // at r·ω_d.
        let mut c = Chase::new(m, 0.04, &sc);
        for _ in 0..500 {
            c.advance([5.0, 5.0]).unwrap();
        }
        let a = *c.agent();
        assert!(
            (a[4] - 5.0).abs() < 1e-6 && (a[7] - 5.0).abs() < 1e-6,
            "{a}"
        );
        let th = a[2];
        let before = [a[0], a[1]];
        c.advance([5.0, 5.0]).unwrap();
        let a = c.agent();
        assert!((a[2] - th).abs() < 1e-8);
        let dist = (a[0] - before[0]).hypot(a[1] - before[1]);
        assert!((dist - 0.034 * 5.0 * 0.04).abs() < 1e-8, "{dist}");
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let mut c = Chase::new(DdrModel::thesis(), 0.04, &ChaseScenario::arc());
        assert!(c.advance([f64::NAN, 0.0]).is_err());
    }
}
