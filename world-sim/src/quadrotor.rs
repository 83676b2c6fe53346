//! The quadrotor (3.2.9) under its position and yaw controller (A.2.10–A.2.13).
//!
//! # Model (3.2.9)
//! `ṗ = v`, `Ṙ = R[ω]×`, `v̇ = −g e₃ + R f_c / m`, `ω̇ = J⁻¹(−ω × Jω + τ_c)`, with
//! `f_c = [0, 0, T]` and `(T, τ_c)` from the saturated rotor inputs through the wrench map.
//!
//! # Controller (A.2.11–A.2.13), evaluated continuously inside the integrator
//! - `e_p = p_d − p`, `p̈* = p̈_d + K_dp ė_p + K_pp e_p + K_ip ∫e_p` (A.2.11).
//! - `φ* = (s_ψd ẍ* − c_ψd ÿ*)/g`, `ϑ* = (c_ψd ẍ* + s_ψd ÿ*)/g` (A.2.12), clamped to the
//!   tilt limit.
//! - `T = m (g + z̈*)/(c_ϑ c_φ)` (A.2.13a), `τ = K_da(α̇_d − α̇) + K_pa(α_d − α)` (A.2.13b) with
//!   `α = [φ, ϑ, ψ]`, `α̇` from the body rates (ZYX map), the yaw error wrapped to (−π, π].
//! - `α̇_d` is the exact derivative of A.2.12 along the motion:
//!   `p⃛* = p⃛_d + K_dp(p̈_d − v̇) + K_pp(ṗ_d − v) + K_ip e_p` with `v̇` from the commanded
//!   thrust, then `φ̇* = (c_ψd ψ̇_d ẍ* + s_ψd x⃛* + s_ψd ψ̇_d ÿ* − c_ψd y⃛*)/g` and
//!   `ϑ̇* = (−s_ψd ψ̇_d ẍ* + c_ψd x⃛* + c_ψd ψ̇_d ÿ* + s_ψd y⃛*)/g`.
//! - Rotor inputs `Ω = A⁻¹[T, τ]`, each clamped to `[0, ω_max²]`.
//!
//! # State and integration
//! `x = [p (3), R (9, column-major), v (3), ω (3), ∫e_p (3), s (1)]`: 22 entries. `s` is the
//! time since the start of the current RK4 step (ṡ = 1), so the autonomous
//! [`atoc_control::rk4::step`] evaluates the reference at the right stage times. A step is
//! split into substeps no longer than half the RK4 bound (6.1.10) of the attitude loop
//! `J s² + K_da s + K_pa`, and R is pulled back onto SO(3) after each substep.

use atoc_control::angle::wrap_pi;
use atoc_control::rk4;
use nalgebra::{Complex, Matrix3, SVector, Vector3, Vector4};

use crate::attitude::{
    euler_from_rotation, euler_rates, reorthonormalize, rotation_from_euler, skew,
};
use crate::error::WorldError;
use crate::quad_params::{PositionYawGains, QuadParams, QuadrotorConfig, WrenchMap};
use crate::trajectory::RefSample;

/// Length of the integrated state.
pub const QUAD_STATE_LEN: usize = 22;
pub type QuadVector = SVector<f64, QUAD_STATE_LEN>;

/// Offsets into [`QuadVector`].
pub mod qidx {
    pub const P: usize = 0;
    pub const R: usize = 3;
    pub const V: usize = 12;
    pub const W: usize = 15;
    pub const INT: usize = 18;
    pub const S: usize = 21;
}

/// Smallest `c_ϑ c_φ` in A.2.13a (≈ 84°): keeps the thrust finite at extreme tilts.
const MIN_TILT_COS: f64 = 0.1;

/// The quadrotor's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadState(pub QuadVector);

impl QuadState {
    /// At rest at `pos` with yaw `yaw_rad`, level, integral zero.
    pub fn at_rest(pos: Vector3<f64>, yaw_rad: f64) -> Self {
        let mut x = QuadVector::zeros();
        x.fixed_rows_mut::<3>(qidx::P).copy_from(&pos);
        let r = rotation_from_euler(&Vector3::new(0.0, 0.0, yaw_rad));
        x.fixed_rows_mut::<9>(qidx::R).copy_from_slice(r.as_slice());
        Self(x)
    }

    pub fn position(&self) -> Vector3<f64> {
        self.0.fixed_rows::<3>(qidx::P).into_owned()
    }
    pub fn rotation(&self) -> Matrix3<f64> {
        Matrix3::from_column_slice(self.0.fixed_rows::<9>(qidx::R).as_slice())
    }
    /// Roll, pitch, yaw \[rad\] (ZYX, 2.1.5).
    pub fn euler(&self) -> Vector3<f64> {
        euler_from_rotation(&self.rotation())
    }
    /// World-frame velocity \[m/s\].
    pub fn velocity(&self) -> Vector3<f64> {
        self.0.fixed_rows::<3>(qidx::V).into_owned()
    }
    /// Body rates ω \[rad/s\] (body frame).
    pub fn body_rates(&self) -> Vector3<f64> {
        self.0.fixed_rows::<3>(qidx::W).into_owned()
    }
    /// `∫ e_p dt` of A.2.11.
    pub fn position_error_integral(&self) -> Vector3<f64> {
        self.0.fixed_rows::<3>(qidx::INT).into_owned()
    }
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }
}

/// What the controller asks and what the rotors deliver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// T of A.2.13a \[N\].
    pub thrust_cmd_n: f64,
    /// τ of A.2.13b \[N·m\].
    pub torque_cmd_nm: Vector3<f64>,
    /// `α_d = [φ*, ϑ*, ψ_d]`.
    pub attitude_des_rad: Vector3<f64>,
    /// `α̇_d`.
    pub attitude_rate_des_radps: Vector3<f64>,
    /// Rotor speeds after saturation \[rad/s\].
    pub rotor_speeds_radps: Vector4<f64>,
    /// Thrust and torque actually produced.
    pub thrust_n: f64,
    pub torque_nm: Vector3<f64>,
    /// True when some rotor hit a limit.
    pub saturated: bool,
}

/// Model, controller and integrator of the quadrotor.
#[derive(Debug, Clone)]
pub struct Quadrotor {
    params: QuadParams,
    gains: PositionYawGains,
    map: WrenchMap,
    inertia: Vector3<f64>,
    max_substep_s: f64,
}

impl Quadrotor {
    pub fn new(cfg: &QuadrotorConfig) -> Result<Self, WorldError> {
        cfg.params.validate()?;
        cfg.gains.validate()?;
        let map = WrenchMap::new(&cfg.params)?;
        let inertia = Vector3::from(cfg.params.inertia_kg_m2);
        let mut eig = Vec::with_capacity(6);
        for i in 0..3 {
            // Roots of J s² + K_da s + K_pa.
            let (j, kd, kp) = (inertia[i], cfg.gains.kda[i], cfg.gains.kpa[i]);
            let disc = Complex::new(kd * kd - 4.0 * j * kp, 0.0).sqrt();
            eig.push((Complex::new(-kd, 0.0) + disc) / (2.0 * j));
            eig.push((Complex::new(-kd, 0.0) - disc) / (2.0 * j));
        }
        // The position loop s³ + K_dp s² + K_pp s + K_ip is far slower; bound it by K_dp + √K_pp.
        for i in 0..3 {
            eig.push(Complex::new(
                -(cfg.gains.kdp[i] + cfg.gains.kpp[i].sqrt()),
                0.0,
            ));
        }
        let max_substep_s = 0.5 * rk4::max_stable_step(&eig);
        Ok(Self {
            params: cfg.params,
            gains: cfg.gains,
            map,
            inertia,
            max_substep_s,
        })
    }

    /// Table 3.3 / 3.4.
    pub fn thesis() -> Self {
        Self::new(&QuadrotorConfig::default()).expect("thesis parameters are valid")
    }

    pub fn params(&self) -> &QuadParams {
        &self.params
    }
    pub fn gains(&self) -> &PositionYawGains {
        &self.gains
    }
    pub fn wrench_map(&self) -> &WrenchMap {
        &self.map
    }
    /// Longest substep the integrator takes \[s\].
    pub fn max_substep_s(&self) -> f64 {
        self.max_substep_s
    }

    /// The controller of A.2.11–A.2.13 at state `x` for reference `r`.
    pub fn control(&self, x: &QuadState, r: &RefSample) -> ControlOutput {
        let (g, m) = (self.params.gravity_mps2, self.params.mass_kg);
        let gn = &self.gains;
        let kpp = Vector3::from(gn.kpp);
        let kip = Vector3::from(gn.kip);
        let kdp = Vector3::from(gn.kdp);
        let (p, v, rot) = (x.position(), x.velocity(), x.rotation());
        let integral = x.position_error_integral();
        let e = r.pos - p;
        let ed = r.vel - v;
        let acc_cmd =
            r.acc + kdp.component_mul(&ed) + kpp.component_mul(&e) + kip.component_mul(&integral);

        let euler = euler_from_rotation(&rot);
        let cf = euler[0].cos();
        let ct = euler[1].cos();
        let tilt_cos = (ct * cf).max(MIN_TILT_COS);
        let thrust_cmd = (m * (g + acc_cmd[2]) / tilt_cos).max(0.0);

        // v̇ under the commanded thrust, for the feed-forward derivative.
        let vdot = Vector3::new(0.0, 0.0, -g) + rot.column(2) * (thrust_cmd / m);
        let jerk_cmd = r.jerk
            + kdp.component_mul(&(r.acc - vdot))
            + kpp.component_mul(&ed)
            + kip.component_mul(&e);

        let (sp, cp) = r.yaw_rad.sin_cos();
        let wd = r.yaw_rate_radps;
        let (ax, ay) = (acc_cmd[0], acc_cmd[1]);
        let (jx, jy) = (jerk_cmd[0], jerk_cmd[1]);
        let lim = gn.max_tilt_rad;
        let phi_raw = (sp * ax - cp * ay) / g;
        let theta_raw = (cp * ax + sp * ay) / g;
        let phi_rate = (cp * wd * ax + sp * jx + sp * wd * ay - cp * jy) / g;
        let theta_rate = (-sp * wd * ax + cp * jx + cp * wd * ay + sp * jy) / g;
        let clamp = |raw: f64, rate: f64| {
            if raw.abs() > lim {
                (lim.copysign(raw), 0.0)
            } else {
                (raw, rate)
            }
        };
        let (phi_d, phi_rate) = clamp(phi_raw, phi_rate);
        let (theta_d, theta_rate) = clamp(theta_raw, theta_rate);

        let att_d = Vector3::new(phi_d, theta_d, r.yaw_rad);
        let att_rate_d = Vector3::new(phi_rate, theta_rate, wd);
        let att_rate = euler_rates(&euler, &x.body_rates());
        let att_err = Vector3::new(
            phi_d - euler[0],
            theta_d - euler[1],
            wrap_pi(r.yaw_rad - euler[2]),
        );
        let torque_cmd = Vector3::from(gn.kda).component_mul(&(att_rate_d - att_rate))
            + Vector3::from(gn.kpa).component_mul(&att_err);

        let raw = self.map.rotor_inputs(thrust_cmd, &torque_cmd);
        let max_sq = self.params.rotor_speed_max_radps.powi(2);
        let sat = raw.map(|o| o.clamp(0.0, max_sq));
        let saturated = raw != sat;
        let (thrust, torque) = self.map.wrench(&sat);
        ControlOutput {
            thrust_cmd_n: thrust_cmd,
            torque_cmd_nm: torque_cmd,
            attitude_des_rad: att_d,
            attitude_rate_des_radps: att_rate_d,
            rotor_speeds_radps: sat.map(f64::sqrt),
            thrust_n: thrust,
            torque_nm: torque,
            saturated,
        }
    }

    /// `ẋ` of the closed loop (3.2.9 with A.2.11–A.2.13) for the reference `r` at this instant.
    pub fn derivative(&self, x: &QuadState, r: &RefSample) -> QuadVector {
        let u = self.control(x, r);
        let (g, m) = (self.params.gravity_mps2, self.params.mass_kg);
        let rot = x.rotation();
        let v = x.velocity();
        let w = x.body_rates();
        let rdot = rot * skew(&w);
        let vdot = Vector3::new(0.0, 0.0, -g) + rot.column(2) * (u.thrust_n / m);
        let jw = self.inertia.component_mul(&w);
        let wdot = (u.torque_nm - w.cross(&jw)).component_div(&self.inertia);
        let mut d = QuadVector::zeros();
        d.fixed_rows_mut::<3>(qidx::P).copy_from(&v);
        d.fixed_rows_mut::<9>(qidx::R)
            .copy_from_slice(rdot.as_slice());
        d.fixed_rows_mut::<3>(qidx::V).copy_from(&vdot);
        d.fixed_rows_mut::<3>(qidx::W).copy_from(&wdot);
        d.fixed_rows_mut::<3>(qidx::INT)
            .copy_from(&(r.pos - x.position()));
        d[qidx::S] = 1.0;
        d
    }

    /// Substeps used for a step of `dt_s`.
    pub fn substeps_for(&self, dt_s: f64) -> usize {
        rk4::substeps_for(dt_s, self.max_substep_s)
    }

    /// Advance from `t_s` by `dt_s`, the reference given as a function of absolute time.
    pub fn step(
        &self,
        x: &QuadState,
        t_s: f64,
        dt_s: f64,
        reference: &impl Fn(f64) -> RefSample,
    ) -> QuadState {
        let n = self.substeps_for(dt_s);
        let h = dt_s / n as f64;
        let mut y = x.0;
        for k in 0..n {
            let t0 = t_s + k as f64 * h;
            y[qidx::S] = 0.0;
            y = rk4::step(
                |z| self.derivative(&QuadState(*z), &reference(t0 + z[qidx::S])),
                &y,
                h,
            );
            let r = reorthonormalize(&Matrix3::from_column_slice(
                y.fixed_rows::<9>(qidx::R).as_slice(),
            ));
            y.fixed_rows_mut::<9>(qidx::R).copy_from_slice(r.as_slice());
        }
        y[qidx::S] = 0.0;
        QuadState(y)
    }
}
