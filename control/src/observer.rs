//! Wheel-state observer from encoder angles (A.1.11–A.1.15).
//!
//! ## Model
//! Adding the wheel angle ϑ to the motor (3.1.8) gives, with `x̄ = [i, ϑ, ω]`,
//!
//! ```text
//!     ⎡ −R/L  0  −KΦ/L ⎤        ⎡ 1/L ⎤
//! F̄ = ⎢   0   0    1   ⎥,   Ḡ = ⎢  0  ⎥,   H̄ = [0 1 0],   ẋ̄ = F̄ x̄ + Ḡ v,  y = H̄ x̄   (A.1.11)
//!     ⎣ KΦ/J  0  −b/J  ⎦        ⎣  0  ⎦
//! ```
//!
//! Observability matrix `𝒪 = [H̄; H̄F̄; H̄F̄²] = [[0,1,0],[0,0,1],[KΦ/J,0,−b/J]]`
//! (A.1.13–A.1.14), `det 𝒪 = KΦ/J`: rank 3 iff KΦ ≠ 0.
//!
//! ## Observer and gain
//! `dx̂/dt = F̄ x̂ + Ḡ v + L (y − H̄ x̂)` (A.1.15); the error `x̄ − x̂` obeys
//! `ε̇ = (F̄ − L H̄) ε`. The gain comes from Ackermann's formula for the dual system,
//! `L = φ(F̄) 𝒪⁻¹ [0 0 1]ᵀ` with `φ(s) = (s − μ₁)(s − μ₂)(s − μ₃)` the requested error
//! polynomial, so `eig(F̄ − L H̄) = {μ₁, μ₂, μ₃}` ([`ackermann_gain`]).
//!
//! ## Two input models
//! * **Voltage known** (A.1.15 as written): the robot's low-level controller reports the
//!   voltage v it applied over the step.
//! * **PI law** (no voltage reported): the voltage is the PI law of 3.1.9,
//!   `v = K_p (ω_d − ω) + K_i e_i = u − K_p ω` with the known part `u = K_p ω_d + K_i e_i`.
//!   The `−K_p ω` term moves into the state matrix, `F̃ = F̄ − Ḡ K_p [0 0 1]`, driven by `u`;
//!   a second gain places `eig(F̃ − L̃ H̄)` at the same poles (𝒪 is the same for F̃).
//!
//! ## Integral error e_i
//! Taken as known, from the encoder: the PI integrates `ω_d − ω` and `∫ω dt = Δϑ`, so over a
//! step with ω_d held, `e_i ← e_i + ω_d Δt − (ϑ_{k+1} − ϑ_k)`. This is the PI's own e_i for the
//! loop of 3.1.9 / 5.1.2 (which feeds back the true speed), exact up to one encoder count
//! that does not accumulate (the sum telescopes). When the low-level controller reports its
//! e_i, [`MotorObserver::set_integral_error`] overrides it.
//!
//! ## Discrete update (RK4 of A.1.15)
//! [`MotorObserver::update`] is called at `t_{k+1}` with the angle measured then. It advances
//! `x̂` from `t_k` with RK4 (6.1.4) in `n = ⌈Δt / step_s⌉` equal substeps, with
//! * the measurement interpolated linearly between `ϑ_k` and `ϑ_{k+1}` (first-order hold:
//!   causal, since both are known at `t_{k+1}`, and second-order accurate for smooth ϑ);
//! * the voltage held over the step (zero-order hold, as a PWM stage applies it), or in the
//!   PI model `u(τ)` built from the interpolated `e_i(τ)`.
//!
//! RK4 on this linear ODE multiplies the error by `R(h(F̄ − LH̄))`, whose eigenvalues are
//! `R(hμᵢ)`: [`ObserverConfig::validate`] checks `|R(step_s μᵢ)| < 1` (6.1.9 in the complex
//! plane) so every substep is stable. Encoder angles are cumulative (multi-turn), in radians.
//!
//! ## Default poles and accuracy
//! The default poles −150, −175, −200 s⁻¹ are ≥ 2.8× the fastest closed-loop wheel pole of
//! Table 3.2 (|λ| = 53.7 s⁻¹, the left wheel's complex pair), ≥ 3.2× the right wheel's
//! fastest (−46.8 s⁻¹) and ≥ 115× the slowest (−1.3 s⁻¹). At the default 1 ms step
//! `h μ ∈ [−0.2, −0.15]`, far inside RK4's interval (the step could grow to 13.9 ms). Faster
//! poles converge sooner but pass more encoder quantization into ω̂ and î (the observer
//! differentiates ϑ).
//!
//! Measured on Table 3.2 (`tests/control/observer.rs`: PI loop tracking a jump to 10 rad/s and a
//! sinusoid, observer started 1 A and 5 rad/s off), after 0.1 s:
//! * 1 kHz updates, 4096 counts/rev: |ω̂ − ω| ≤ 0.10 rad/s, |î − i| ≤ 0.034 A, e_i within one
//!   count; the same with either input model;
//! * 1 kHz, unquantized: ≤ 3e-5 in both (the discretisation floor);
//! * 25 Hz (Ts = 0.04 s), 4096 counts/rev, PI-law model: |ω̂ − ω| ≤ 0.25 rad/s, |î − i| ≤ 0.033 A
//!   (after 0.2 s). The interpolated angle then misses the curvature of ϑ within a step.

use nalgebra::{Complex, Matrix3, RowVector3, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::ddr::{DdrState, WheelInput, idx};
use crate::params::{DdrParams, WheelParams};
use crate::rk4;

/// Estimated wheel states `[i_r, ω_r, e_r, i_l, ω_l, e_l]` (indices 3..9 of ξ̃, 5.1.4).
pub type WheelStates = SVector<f64, 6>;

/// Most RK4 substeps one update accepts (Δt / step_s); beyond it the update is refused.
pub const MAX_SUBSTEPS: usize = 10_000_000;

/// Errors of the observer design and update.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ObserverError {
    #[error("the wheel is not observable from its angle (observability rank {rank} < 3)")]
    Unobservable { rank: usize },
    #[error("bad observer poles: {0}")]
    BadPoles(&'static str),
    #[error("observer step must be positive and finite, got {0} s")]
    BadStep(f64),
    #[error(
        "observer step {step_s} s leaves RK4's stability region for these poles (limit {limit_s} s)"
    )]
    UnstableStep { step_s: f64, limit_s: f64 },
    #[error("{what} is not finite")]
    NonFinite { what: &'static str },
    #[error("invalid wheel parameters: {0}")]
    BadParams(&'static str),
}

/// One pole `re + i·im` [1/s]. A complex pole needs its conjugate in the same set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pole {
    pub re: f64,
    #[serde(default)]
    pub im: f64,
}

impl Pole {
    pub const fn real(re: f64) -> Self {
        Self { re, im: 0.0 }
    }

    pub fn to_complex(self) -> Complex<f64> {
        Complex::new(self.re, self.im)
    }
}

/// Observer design: the error poles (shared by both wheels) and the update step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverConfig {
    /// Eigenvalues of `F̄ − L H̄` [1/s]. Default −150, −175, −200: several times faster than
    /// the Table 3.2 closed-loop wheel poles (fastest |λ| = 53.7 s⁻¹); the thesis gives none.
    pub poles: [Pole; 3],
    /// Nominal encoder sampling period and longest RK4 substep \[s\]. Default 1 ms (a
    /// low-level controller rate); must keep `|R(step_s μ)| < 1` for every pole.
    pub step_s: f64,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        Self {
            poles: [Pole::real(-150.0), Pole::real(-175.0), Pole::real(-200.0)],
            step_s: 1e-3,
        }
    }
}

impl ObserverConfig {
    pub fn poles_complex(&self) -> [Complex<f64>; 3] {
        self.poles.map(Pole::to_complex)
    }

    /// Checks the poles (finite, in the open left half-plane, closed under conjugation) and
    /// that RK4 at `step_s` is stable for them.
    pub fn validate(&self) -> Result<(), ObserverError> {
        let poles = self.poles_complex();
        if poles
            .iter()
            .any(|p| !(p.re.is_finite() && p.im.is_finite()))
        {
            return Err(ObserverError::BadPoles("not finite"));
        }
        if poles.iter().any(|p| p.re >= 0.0) {
            return Err(ObserverError::BadPoles("not in the open left half-plane"));
        }
        characteristic_coefficients(&poles)?;
        if !(self.step_s.is_finite() && self.step_s > 0.0) {
            return Err(ObserverError::BadStep(self.step_s));
        }
        let limit_s = rk4::max_stable_step_exact(&poles);
        if !rk4::is_stable_step(self.step_s, &poles) || self.step_s > limit_s {
            return Err(ObserverError::UnstableStep {
                step_s: self.step_s,
                limit_s,
            });
        }
        Ok(())
    }
}

/// `F̄` of A.1.11, state `[i, ϑ, ω]`.
pub fn augmented_state_matrix(p: &WheelParams) -> Matrix3<f64> {
    let (r, l, k, b, j) = (
        p.resistance_ohm,
        p.inductance_h,
        p.motor_constant,
        p.friction,
        p.inertia_kg_m2,
    );
    Matrix3::new(-r / l, 0.0, -k / l, 0.0, 0.0, 1.0, k / j, 0.0, -b / j)
}

/// `Ḡ` of A.1.11 (input: motor voltage v).
pub fn augmented_input_matrix(p: &WheelParams) -> Vector3<f64> {
    Vector3::new(1.0 / p.inductance_h, 0.0, 0.0)
}

/// `H̄` of A.1.11: the encoder measures ϑ.
pub fn output_matrix() -> RowVector3<f64> {
    RowVector3::new(0.0, 1.0, 0.0)
}

/// `F̃ = F̄ − Ḡ K_p [0 0 1]`: the motor with the PI's speed feedback inside, driven by the
/// known part of the PI law `u = K_p ω_d + K_i e_i`.
pub fn pi_driven_state_matrix(p: &WheelParams) -> Matrix3<f64> {
    let mut f = augmented_state_matrix(p);
    f[(0, 2)] -= p.kp / p.inductance_h;
    f
}

/// Motor with angle (A.1.11): `d[i, ϑ, ω]/dt` under voltage v. The open-loop plant a
/// simulator integrates.
#[inline]
pub fn augmented_derivative(p: &WheelParams, x: &Vector3<f64>, voltage_v: f64) -> Vector3<f64> {
    augmented_state_matrix(p) * x + augmented_input_matrix(p) * voltage_v
}

/// Observability matrix `[H; HF; HF²]` (A.1.13).
pub fn observability_matrix(f: &Matrix3<f64>, h: &RowVector3<f64>) -> Matrix3<f64> {
    let hf = h * f;
    let hf2 = hf * f;
    Matrix3::from_rows(&[*h, hf, hf2])
}

/// A.1.14 for one wheel.
pub fn wheel_observability_matrix(p: &WheelParams) -> Matrix3<f64> {
    observability_matrix(&augmented_state_matrix(p), &output_matrix())
}

/// Numerical rank: singular values above `1e-12 · σ_max` (0 for a zero or non-finite matrix).
pub fn rank(m: &Matrix3<f64>) -> usize {
    if !m.iter().all(|v| v.is_finite()) {
        return 0;
    }
    let sv = m.singular_values();
    let smax = sv.max();
    if smax == 0.0 {
        return 0;
    }
    sv.iter().filter(|s| **s > 1e-12 * smax).count()
}

/// Real coefficients `[c₂, c₁, c₀]` of `(s − μ₁)(s − μ₂)(s − μ₃) = s³ + c₂s² + c₁s + c₀`;
/// `BadPoles` when the set is not closed under conjugation (complex coefficients).
pub fn characteristic_coefficients(poles: &[Complex<f64>; 3]) -> Result<[f64; 3], ObserverError> {
    let [a, b, c] = *poles;
    let c2 = -(a + b + c);
    let c1 = a * b + a * c + b * c;
    let c0 = -(a * b * c);
    let scale = poles.iter().map(|p| p.norm()).fold(1.0_f64, f64::max);
    let tol = |k: i32| 1e-9 * scale.powi(k);
    if c2.im.abs() > tol(1) || c1.im.abs() > tol(2) || c0.im.abs() > tol(3) {
        return Err(ObserverError::BadPoles(
            "not closed under complex conjugation",
        ));
    }
    Ok([c2.re, c1.re, c0.re])
}

/// Ackermann's formula for an observer gain (3×3, one output): `L = φ(F) 𝒪⁻¹ [0 0 1]ᵀ`, so
/// that `eig(F − L H) = poles`.
pub fn ackermann_gain(
    f: &Matrix3<f64>,
    h: &RowVector3<f64>,
    poles: &[Complex<f64>; 3],
) -> Result<Vector3<f64>, ObserverError> {
    if poles
        .iter()
        .any(|p| !(p.re.is_finite() && p.im.is_finite()))
    {
        return Err(ObserverError::BadPoles("not finite"));
    }
    let [c2, c1, c0] = characteristic_coefficients(poles)?;
    let o = observability_matrix(f, h);
    let r = rank(&o);
    if r < 3 {
        return Err(ObserverError::Unobservable { rank: r });
    }
    let q = o
        .lu()
        .solve(&Vector3::new(0.0, 0.0, 1.0))
        .ok_or(ObserverError::Unobservable { rank: 2 })?;
    let f2 = f * f;
    let phi = f2 * f + f2 * c2 + f * c1 + Matrix3::identity() * c0;
    Ok(phi * q)
}

/// Observer of one wheel: `x̂ = [i, ϑ, ω]` plus the PI integral error e_i.
#[derive(Debug, Clone)]
pub struct MotorObserver {
    kp: f64,
    ki: f64,
    g: Vector3<f64>,
    /// Voltage-input error matrix `F̄ − L H̄` and gain L.
    a_v: Matrix3<f64>,
    l_v: Vector3<f64>,
    /// PI-law error matrix `F̃ − L̃ H̄` and gain L̃.
    a_pi: Matrix3<f64>,
    l_pi: Vector3<f64>,
    poles: [Complex<f64>; 3],
    step_s: f64,
    x: Vector3<f64>,
    e_i: f64,
    last_theta: Option<f64>,
}

impl MotorObserver {
    /// Designs both gains. Starts at rest with e_i = 0 and no encoder reference: the first
    /// [`update`](Self::update) takes its angle as the reference (see there).
    pub fn new(p: &WheelParams, cfg: &ObserverConfig) -> Result<Self, ObserverError> {
        if !p.is_valid() {
            return Err(ObserverError::BadParams(
                "wheel parameters not finite or not positive",
            ));
        }
        cfg.validate()?;
        let poles = cfg.poles_complex();
        let h = output_matrix();
        let f_v = augmented_state_matrix(p);
        let f_pi = pi_driven_state_matrix(p);
        let l_v = ackermann_gain(&f_v, &h, &poles)?;
        let l_pi = ackermann_gain(&f_pi, &h, &poles)?;
        Ok(Self {
            kp: p.kp,
            ki: p.ki,
            g: augmented_input_matrix(p),
            a_v: f_v - l_v * h,
            l_v,
            a_pi: f_pi - l_pi * h,
            l_pi,
            poles,
            step_s: cfg.step_s,
            x: Vector3::zeros(),
            e_i: 0.0,
            last_theta: None,
        })
    }

    /// Sets the estimate `[i, ϑ, ω]`, e_i and the encoder angle read at this instant (the
    /// start of the next update's interpolation and of the e_i increment).
    pub fn reset(&mut self, estimate: &Vector3<f64>, integral_error: f64, theta_meas_rad: f64) {
        self.x = *estimate;
        self.e_i = integral_error;
        self.last_theta = Some(theta_meas_rad);
    }

    /// `[i, ϑ, ω]`.
    pub fn estimate(&self) -> Vector3<f64> {
        self.x
    }

    /// `[i, ω, e_i]`: the wheel block of ξ̃ (A.1.4 order).
    pub fn wheel_state(&self) -> Vector3<f64> {
        Vector3::new(self.x[0], self.x[2], self.e_i)
    }

    pub fn integral_error(&self) -> f64 {
        self.e_i
    }

    /// Overrides e_i with the low-level controller's own value.
    pub fn set_integral_error(&mut self, e_i: f64) {
        self.e_i = e_i;
    }

    /// Voltage the PI law applies with the estimated speed: `K_p (ω_d − ω̂) + K_i e_i`.
    pub fn pi_voltage(&self, omega_d: f64) -> f64 {
        self.kp * (omega_d - self.x[2]) + self.ki * self.e_i
    }

    /// Gain L of the voltage-input observer (A.1.15).
    pub fn gain(&self) -> Vector3<f64> {
        self.l_v
    }

    /// Gain L̃ of the PI-law observer.
    pub fn gain_pi(&self) -> Vector3<f64> {
        self.l_pi
    }

    /// `F̄ − L H̄`: its eigenvalues are the requested poles.
    pub fn error_matrix(&self) -> Matrix3<f64> {
        self.a_v
    }

    /// `F̃ − L̃ H̄`: the same poles.
    pub fn error_matrix_pi(&self) -> Matrix3<f64> {
        self.a_pi
    }

    pub fn poles(&self) -> [Complex<f64>; 3] {
        self.poles
    }

    /// RK4 substeps used for an update of `dt_s`.
    pub fn substeps_for(&self, dt_s: f64) -> usize {
        rk4::substeps_for(dt_s, self.step_s)
    }

    fn check(
        &self,
        theta: f64,
        omega_d: f64,
        voltage: Option<f64>,
        dt_s: f64,
    ) -> Result<(), ObserverError> {
        if !(dt_s.is_finite() && dt_s > 0.0) || dt_s / self.step_s > MAX_SUBSTEPS as f64 {
            return Err(ObserverError::BadStep(dt_s));
        }
        if !theta.is_finite() {
            return Err(ObserverError::NonFinite {
                what: "encoder angle",
            });
        }
        if !omega_d.is_finite() {
            return Err(ObserverError::NonFinite {
                what: "wheel speed set-point",
            });
        }
        if voltage.is_some_and(|v| !v.is_finite()) {
            return Err(ObserverError::NonFinite { what: "voltage" });
        }
        Ok(())
    }

    /// Advances the estimate over `dt_s` to the time the cumulative encoder angle
    /// `theta_meas_rad` was read, with the set-point `omega_d_radps` held over the step and
    /// `voltage_v` the voltage applied over it (`None`: modelled by the PI law, see module
    /// docs). The first update after [`new`](Self::new) has no previous angle: it takes this
    /// one as the reference (ϑ̂ is set to it) and assumes no motion over the step.
    pub fn update(
        &mut self,
        theta_meas_rad: f64,
        omega_d_radps: f64,
        voltage_v: Option<f64>,
        dt_s: f64,
    ) -> Result<(), ObserverError> {
        self.check(theta_meas_rad, omega_d_radps, voltage_v, dt_s)?;
        self.advance(theta_meas_rad, omega_d_radps, voltage_v, dt_s);
        Ok(())
    }

    /// [`update`](Self::update) after validation.
    fn advance(&mut self, y1: f64, omega_d: f64, voltage: Option<f64>, dt_s: f64) {
        let y0 = match self.last_theta {
            Some(y) => y,
            None => {
                self.x[1] = y1;
                y1
            }
        };
        let slope = (y1 - y0) / dt_s;
        let e0 = self.e_i;
        let (a, l) = match voltage {
            Some(_) => (self.a_v, self.l_v),
            None => (self.a_pi, self.l_pi),
        };
        let (g, kp, ki) = (self.g, self.kp, self.ki);
        // Known input at time τ into the step: the held voltage, or the PI's known part with
        // e_i(τ) = e_0 + (ω_d − ϑ̇_FOH) τ.
        let input = move |tau: f64| match voltage {
            Some(v) => v,
            None => kp * omega_d + ki * (e0 + (omega_d - slope) * tau),
        };
        let rhs = |tau: f64, x: &Vector3<f64>| a * x + g * input(tau) + l * (y0 + slope * tau);
        let n = self.substeps_for(dt_s);
        let h = dt_s / n as f64;
        let mut x = self.x;
        for j in 0..n {
            x = rk4::step_time(rhs, j as f64 * h, &x, h);
        }
        self.x = x;
        self.e_i = e0 + omega_d * dt_s - (y1 - y0);
        self.last_theta = Some(y1);
    }
}

/// Observers of both wheels: the six wheel states of ξ̃ (5.1.4) from the two encoders.
#[derive(Debug, Clone)]
pub struct WheelObserver {
    right: MotorObserver,
    left: MotorObserver,
}

impl WheelObserver {
    pub fn new(p: &DdrParams, cfg: &ObserverConfig) -> Result<Self, ObserverError> {
        Ok(Self {
            right: MotorObserver::new(&p.right, cfg)?,
            left: MotorObserver::new(&p.left, cfg)?,
        })
    }

    /// Table 3.2 with the default design.
    pub fn thesis() -> Self {
        Self::new(&DdrParams::thesis(), &ObserverConfig::default())
            .expect("Table 3.2 wheels are observable and the default design is valid")
    }

    pub fn right(&self) -> &MotorObserver {
        &self.right
    }

    pub fn left(&self) -> &MotorObserver {
        &self.left
    }

    /// Sets the estimate from wheel states `[i_r, ω_r, e_r, i_l, ω_l, e_l]` and the current
    /// encoder angles `[ϑ_r, ϑ_l]`.
    pub fn reset(&mut self, states: &WheelStates, theta_rad: &Vector2<f64>) {
        self.right.reset(
            &Vector3::new(states[0], theta_rad[0], states[1]),
            states[2],
            theta_rad[0],
        );
        self.left.reset(
            &Vector3::new(states[3], theta_rad[1], states[4]),
            states[5],
            theta_rad[1],
        );
    }

    /// One step of both observers (see [`MotorObserver::update`]): encoder angles
    /// `[ϑ_r, ϑ_l]` read now, set-points `[ω_dr, ω_dl]` held over the step, and the voltages
    /// `[v_r, v_l]` applied over it if the low-level controller reports them. All inputs are
    /// checked before either wheel moves.
    pub fn update(
        &mut self,
        theta_rad: &Vector2<f64>,
        omega_d: &WheelInput,
        voltage_v: Option<&Vector2<f64>>,
        dt_s: f64,
    ) -> Result<(), ObserverError> {
        let v = |k: usize| voltage_v.map(|v| v[k]);
        self.right.check(theta_rad[0], omega_d[0], v(0), dt_s)?;
        self.left.check(theta_rad[1], omega_d[1], v(1), dt_s)?;
        self.right.advance(theta_rad[0], omega_d[0], v(0), dt_s);
        self.left.advance(theta_rad[1], omega_d[1], v(1), dt_s);
        Ok(())
    }

    /// Overrides `[e_r, e_l]` with the low-level controllers' values.
    pub fn set_integral_errors(&mut self, e: &Vector2<f64>) {
        self.right.set_integral_error(e[0]);
        self.left.set_integral_error(e[1]);
    }

    /// `[i_r, ω_r, e_r, i_l, ω_l, e_l]`.
    pub fn wheel_states(&self) -> WheelStates {
        let (r, l) = (self.right.wheel_state(), self.left.wheel_state());
        WheelStates::from([r[0], r[1], r[2], l[0], l[1], l[2]])
    }

    /// Estimated angles `[ϑ̂_r, ϑ̂_l]`.
    pub fn angles(&self) -> Vector2<f64> {
        Vector2::new(self.right.estimate()[1], self.left.estimate()[1])
    }

    /// PI voltages with the estimated speeds, `[v_r, v_l]`.
    pub fn pi_voltages(&self, omega_d: &WheelInput) -> Vector2<f64> {
        Vector2::new(
            self.right.pi_voltage(omega_d[0]),
            self.left.pi_voltage(omega_d[1]),
        )
    }

    /// Writes the wheel states into indices 3..9 of an agent state ξ̃ (5.1.4), leaving the
    /// pose (from the camera) untouched.
    pub fn write_agent_state(&self, xi: &mut DdrState) {
        let w = self.wheel_states();
        for (k, v) in w.iter().enumerate() {
            xi[idx::I_R + k] = *v;
        }
    }
}
