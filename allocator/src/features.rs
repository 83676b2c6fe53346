//! The allocator's inputs (7.1.1.3, 7.2, Figure 7.11), from ξ̃ and ξ̃_t.

use atoc_control::DdrState;
use atoc_control::ddr::idx;
use atoc_nmpc::TargetState;

/// Names of [`Features::gp_input`]'s entries, in order (CSV columns, report labels).
pub const FEATURE_NAMES: [&str; 6] = [
    "e_d_sq_m2",
    "e_a",
    "omega_r_radps",
    "omega_l_radps",
    "v_t_mps",
    "omega_t_radps",
];

/// `[‖e_d‖, e_a, ω_r, ω_l, v_t, ω_t]` of one agent/target pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Features {
    /// ‖e_d‖ = ‖p_t − p‖ \[m\] (the GP of 7.1 takes its square: [`Features::distance_sq_m2`]).
    pub distance_m: f64,
    /// e_a = 1 − cos²(θ_t − θ) (6.3.3): 0 when aligned either way (5.1.5b).
    pub alignment: f64,
    pub omega_r_radps: f64,
    pub omega_l_radps: f64,
    pub v_t_mps: f64,
    pub omega_t_radps: f64,
}

impl Features {
    pub fn new(agent: &DdrState, target: &TargetState) -> Self {
        let (dx, dy) = (target.x_m - agent[idx::X], target.y_m - agent[idx::Y]);
        let c = (target.theta_rad - agent[idx::THETA]).cos();
        Self {
            distance_m: dx.hypot(dy),
            alignment: 1.0 - c * c,
            omega_r_radps: agent[idx::OMEGA_R],
            omega_l_radps: agent[idx::OMEGA_L],
            v_t_mps: target.v_mps,
            omega_t_radps: target.omega_radps,
        }
    }

    pub fn distance_sq_m2(&self) -> f64 {
        self.distance_m * self.distance_m
    }

    /// `[‖e_d‖², e_a, ω_r, ω_l, v_t, ω_t]`, the GP input order of 7.1 ([`FEATURE_NAMES`]).
    pub fn gp_input(&self) -> [f64; 6] {
        [
            self.distance_sq_m2(),
            self.alignment,
            self.omega_r_radps,
            self.omega_l_radps,
            self.v_t_mps,
            self.omega_t_radps,
        ]
    }
}
