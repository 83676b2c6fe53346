//! The 9-state differential-drive robot (5.1.1, 5.1.2): pose kinematics (3.1.7) driven by
//! two wheels under PI speed loops (A.1.4).
//!
//! State `ξ = [x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l]`, input `ω_d = [ω_dr, ω_dl]`.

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
        m.max_step_s = rk4::max_stable_step(&m.eigenvalues());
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

    /// 6.1.10: the largest RK4 step that keeps the wheel modes stable.
    pub fn max_stable_step_s(&self) -> f64 {
        self.max_step_s
    }

    /// Substeps Algorithm 1 uses for a step of `dt_s`.
    pub fn substeps_for(&self, dt_s: f64) -> usize {
        rk4::substeps_for(dt_s, self.max_step_s)
    }

    /// Advance by `dt_s` with the input held (Algorithm 1). A step past the bound of 6.1.10
    /// is split into the fewest equal substeps within it, so any positive step is accurate.
    pub fn step(&self, x: &DdrState, u: &WheelInput, dt_s: f64) -> Result<DdrState, ModelError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ModelError::BadStep(dt_s));
        }
        if !x.iter().all(|v| v.is_finite()) {
            return Err(ModelError::NonFinite { what: "DDR state" });
        }
        if !u.iter().all(|v| v.is_finite()) {
            return Err(ModelError::NonFinite { what: "wheel input" });
        }
        Ok(self.step_unchecked(x, u, dt_s, self.substeps_for(dt_s)))
    }

    /// Algorithm 1 with a given number of substeps, without input checks (hot paths that
    /// validated their inputs once).
    #[inline]
    pub fn step_unchecked(&self, x: &DdrState, u: &WheelInput, dt_s: f64, substeps: usize) -> DdrState {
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
