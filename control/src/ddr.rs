//! The 9-state differential-drive robot (5.1.1, 5.1.2): pose kinematics (3.1.7) driven by
//! two wheels under PI speed loops (A.1.4).
//!
//! State `ξ = [x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l]`, input `ω_d = [ω_dr, ω_dl]`:
//!
//! ```text
//! ẋ = r (ω_r + ω_l)/2 · cos θ,   ẏ = r (ω_r + ω_l)/2 · sin θ,   θ̇ = r/d · (ω_r − ω_l)   (3.1.7)
//! [i̇_k, ω̇_k, ė_k] = F_k [i_k, ω_k, e_k] + G_k ω_dk,   k ∈ {r, l}                  (A.1.4)
//! ```
//!
//! The Jacobian is block triangular (the pose only integrates the wheel speeds), so its
//! spectrum is three zeros plus the eigenvalues of `F_r` and `F_l`; it does not depend on the
//! state. The RK4 step bound (6.1.10) is therefore a constant of the model.
//!
//! ## Steps past the bound
//! A step `dt ≤ T_max` (6.1.10) is one RK4 step: the thesis's own choice at Ts = 0.04 s
//! (8.2), and what the NMPC predicts with. [`DdrModel::step`] splits a longer step by
//! Algorithm 1 (6.1.11–6.1.12) into `n = ⌈dt / (T_max/2)⌉` equal substeps with the input
//! held. Substeps of exactly `T_max` would be stable but useless for the fastest wheel modes:
//! on Table 3.2 the left wheel's pair gets `|R(hλ)| = 0.95` per substep against the true
//! `|e^{hλ}| = 0.10`, so a set-point jump rings on for dozens of substeps (measured: wheel
//! errors of 57–81 % of the change for dt = 2–4 T_max). At `T_max/2` RK4 tracks `e^{hλ}` to
//! 0.04 per substep (better than the single 0.04 s step, 0.29) and a jump is reproduced to
//! ≈1 % of its change (`tests/control/ddr.rs`). [`DdrModel::step_within`] takes any finer bound.

use nalgebra::{Complex, Matrix3, SVector, Vector2, Vector3};

use crate::error::ModelError;
use crate::params::DdrParams;
use crate::{rk4, wheel};

pub type DdrState = SVector<f64, 9>;
pub type WheelInput = Vector2<f64>;

/// Indices into [`DdrState`].
pub mod idx {
    pub const X: usize = 0;
    pub const Y: usize = 1;
    pub const THETA: usize = 2;
    pub const I_R: usize = 3;
    pub const OMEGA_R: usize = 4;
    pub const E_R: usize = 5;
    pub const I_L: usize = 6;
    pub const OMEGA_L: usize = 7;
    pub const E_L: usize = 8;
}

/// Most substeps [`DdrModel::step`] accepts (a step of ~3 days on Table 3.2); beyond it the
/// step is refused rather than run for minutes.
pub const MAX_SUBSTEPS: usize = 10_000_000;

/// Substep of a split step, as a fraction of the stability bound (module docs).
pub const SPLIT_FRACTION: f64 = 0.5;

/// DDR pose kinematics in the matrix form of 3.1.7: `[ẋ, ẏ, θ̇]` from `[ω_r, ω_l]`.
#[inline]
pub fn pose_derivative(
    pose: &Vector3<f64>,
    omega_r: f64,
    omega_l: f64,
    wheel_radius_m: f64,
    axle_length_m: f64,
) -> Vector3<f64> {
    let (s, c) = pose[2].sin_cos();
    let b = nalgebra::Matrix3x2::new(
        c / 2.0,
        c / 2.0,
        s / 2.0,
        s / 2.0,
        1.0 / axle_length_m,
        -1.0 / axle_length_m,
    );
    b * Vector2::new(omega_r, omega_l) * wheel_radius_m
}

/// The DDR with its matrices precomputed.
#[derive(Debug, Clone)]
pub struct DdrModel {
    pub params: DdrParams,
    f_r: Matrix3<f64>,
    g_r: Vector3<f64>,
    f_l: Matrix3<f64>,
    g_l: Vector3<f64>,
    max_step_s: f64,
}

impl DdrModel {
    pub fn new(params: DdrParams) -> Result<Self, ModelError> {
        if !params.is_valid() {
            return Err(ModelError::BadParams(
                "wheel or geometry parameters not finite or not positive",
            ));
        }
        let mut m = Self {
            params,
            f_r: wheel::state_matrix(&params.right),
            g_r: wheel::input_matrix(&params.right),
            f_l: wheel::state_matrix(&params.left),
            g_l: wheel::input_matrix(&params.left),
            max_step_s: 0.0,
        };
        let ev = m.eigenvalues();
        m.max_step_s = rk4::max_stable_step(&ev).min(rk4::max_stable_step_exact(&ev));
        Ok(m)
    }

    /// Table 3.2.
    pub fn thesis() -> Self {
        Self::new(DdrParams::thesis()).expect("thesis parameters are valid")
    }

    /// Wheel blocks `(F_r, G_r, F_l, G_l)` of A.1.4.
    pub fn wheel_matrices(&self) -> (&Matrix3<f64>, &Vector3<f64>, &Matrix3<f64>, &Vector3<f64>) {
        (&self.f_r, &self.g_r, &self.f_l, &self.g_l)
    }

    /// `f(ξ, ω_d)` of 5.1.2.
    #[inline]
    pub fn derivative(&self, x: &DdrState, u: &WheelInput) -> DdrState {
        let r = self.params.wheel_radius_m;
        let d = self.params.axle_length_m;
        let (s, c) = x[idx::THETA].sin_cos();
        let (wr, wl) = (x[idx::OMEGA_R], x[idx::OMEGA_L]);
        let v = r * (wr + wl) / 2.0;
        let om = r / d * (wr - wl);
        let xr = Vector3::new(x[idx::I_R], x[idx::OMEGA_R], x[idx::E_R]);
        let xl = Vector3::new(x[idx::I_L], x[idx::OMEGA_L], x[idx::E_L]);
        let dr = self.f_r * xr + self.g_r * u[0];
        let dl = self.f_l * xl + self.g_l * u[1];
        DdrState::from([v * c, v * s, om, dr[0], dr[1], dr[2], dl[0], dl[1], dl[2]])
    }

    /// Eigenvalues of the state Jacobian. The pose block only integrates the wheel speeds,
    /// so the spectrum is the two wheels' eigenvalues plus three zeros.
    pub fn eigenvalues(&self) -> Vec<Complex<f64>> {
        let mut ev = vec![Complex::new(0.0, 0.0); 3];
        ev.extend(self.f_r.complex_eigenvalues().iter());
        ev.extend(self.f_l.complex_eigenvalues().iter());
        ev
    }

    /// 6.1.10: the largest RK4 step that keeps the wheel modes stable, `2.785 / max|λ|`,
    /// lowered to the exact complex-eigenvalue limit when that is smaller (never the case for
    /// Table 3.2, where it is 0.05186 s against an exact 0.05238 s).
    pub fn max_stable_step_s(&self) -> f64 {
        self.max_step_s
    }

    /// Exact RK4 stability limit of the wheel modes (`|R(hλ)| ≤ 1` for each eigenvalue).
    pub fn max_stable_step_exact_s(&self) -> f64 {
        rk4::max_stable_step_exact(&self.eigenvalues())
    }

    /// Substeps [`step`](Self::step) uses for `dt_s`: 1 within the bound, else
    /// `⌈dt / (T_max/2)⌉` (see the module docs).
    pub fn substeps_for(&self, dt_s: f64) -> usize {
        if dt_s <= self.max_step_s {
            1
        } else {
            rk4::substeps_for(dt_s, SPLIT_FRACTION * self.max_step_s)
        }
    }

    /// Advance by `dt_s` with the input held (Algorithm 1). A step past the bound of 6.1.10
    /// is split into equal substeps of at most `T_max/2` (see the module docs), so any
    /// positive step stays stable and accurate. Errors: a non-positive, non-finite or
    /// absurdly long step (more than [`MAX_SUBSTEPS`] substeps) is `BadStep`; a non-finite
    /// state or input is `NonFinite`.
    pub fn step(&self, x: &DdrState, u: &WheelInput, dt_s: f64) -> Result<DdrState, ModelError> {
        self.check(x, u, dt_s)?;
        Ok(self.step_unchecked(x, u, dt_s, self.substeps_for(dt_s)))
    }

    /// Advance by `dt_s` in equal substeps no longer than `max_substep_s` (nor than the
    /// stability bound): for callers that want a set accuracy, e.g. a ground-truth simulator.
    pub fn step_within(
        &self,
        x: &DdrState,
        u: &WheelInput,
        dt_s: f64,
        max_substep_s: f64,
    ) -> Result<DdrState, ModelError> {
        if !(max_substep_s.is_finite() && max_substep_s > 0.0) {
            return Err(ModelError::BadStep(max_substep_s));
        }
        let h = max_substep_s.min(self.max_step_s);
        if dt_s.is_finite() && dt_s / h > MAX_SUBSTEPS as f64 {
            return Err(ModelError::BadStep(dt_s));
        }
        self.check(x, u, dt_s)?;
        Ok(self.step_unchecked(x, u, dt_s, rk4::substeps_for(dt_s, h)))
    }

    fn check(&self, x: &DdrState, u: &WheelInput, dt_s: f64) -> Result<(), ModelError> {
        let limit = MAX_SUBSTEPS as f64 * SPLIT_FRACTION * self.max_step_s;
        if !(dt_s.is_finite() && dt_s > 0.0) || dt_s > limit {
            return Err(ModelError::BadStep(dt_s));
        }
        if !x.iter().all(|v| v.is_finite()) {
            return Err(ModelError::NonFinite { what: "DDR state" });
        }
        if !u.iter().all(|v| v.is_finite()) {
            return Err(ModelError::NonFinite {
                what: "wheel input",
            });
        }
        Ok(())
    }

    /// Algorithm 1 with a given number of substeps, without input checks (hot paths that
    /// validated their inputs once).
    #[inline]
    pub fn step_unchecked(
        &self,
        x: &DdrState,
        u: &WheelInput,
        dt_s: f64,
        substeps: usize,
    ) -> DdrState {
        rk4::step_substeps(|y| self.derivative(y, u), x, dt_s, substeps)
    }

    /// Body speeds `[v, ω]` of a state (3.1.6).
    pub fn body_speeds(&self, x: &DdrState) -> Vector2<f64> {
        crate::unicycle::ddr2uni(
            x[idx::OMEGA_R],
            x[idx::OMEGA_L],
            self.params.wheel_radius_m,
            self.params.axle_length_m,
        )
    }
}
