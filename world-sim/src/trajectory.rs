//! The reference trajectory the quadrotor's controller follows, with the derivatives it needs.
//!
//! The reference is `p_d(t) = [x_d, y_d, z_d]` with its first three derivatives (the attitude
//! rate feed-forward differentiates A.2.12, which contains `p̈_d`) and `ψ_d`, `ψ̇_d`.
//!
//! # Ground part
//! A chain of *pieces*, each defined for all times (it extrapolates before and after its own
//! interval) and C³ on its own:
//! - `Hold`: a fixed point.
//! - `Curve`: speed `v(τ) = v₀ + (v₁ − v₀) S(τ/T)` along a path of constant curvature κ
//!   (κ = 0: a line; κ = ±1/ρ: an arc with the fixed ratio `v/ω = ρ`). Arc length
//!   `s(τ) = v₀ τ + (v₁ − v₀) T ∫S`, heading `ϑ = ϑ₀ + κ s`, and with `t̂ = [c_ϑ, s_ϑ]`,
//!   `n̂ = [−s_ϑ, c_ϑ]`: `ṗ = v t̂`, `p̈ = v̇ t̂ + κ v² n̂`, `p⃛ = (v̈ − κ² v³) t̂ + 3 κ v v̇ n̂`.
//! - `Eight`: `R(φ) [a sin Ωτ, (w/2) sin 2Ωτ]`, rotated so that it starts along the heading.
//! - `Legs`: rest-to-rest straight moves between waypoints, `p = p_i + (p_{i+1} − p_i) S(τ/T_i)`.
//!
//! Consecutive pieces are joined by a blend over a window of half-width `w` centred on the
//! junction: `p = p_a + S(u)(p_b − p_a)`, `u` going 0 → 1 across the window, differentiated by
//! the product rule. `w = min(blend_s/2, T_a/2, T_b/2)` so windows never overlap. Since S is
//! C³, velocity, acceleration and jerk are continuous everywhere.
//!
//! # Vertical part and yaw
//! `z_d` climbs with S from the start altitude during the takeoff, stays at the cruise
//! altitude, and descends with S at the end. The yaw reference is independent of the path.

use nalgebra::{Matrix2, Vector2, Vector3};

use crate::smooth::{septic, septic_integral};

/// One sample of the reference.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefSample {
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    pub acc: Vector3<f64>,
    pub jerk: Vector3<f64>,
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
}

impl RefSample {
    /// A fixed point with a fixed yaw.
    pub fn hover(pos: Vector3<f64>, yaw_rad: f64) -> Self {
        Self {
            pos,
            yaw_rad,
            ..Self::default()
        }
    }
}

/// A planar sample: position and three derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Planar {
    pub p: Vector2<f64>,
    pub v: Vector2<f64>,
    pub a: Vector2<f64>,
    pub j: Vector2<f64>,
}

impl Planar {
    fn at_rest(p: Vector2<f64>) -> Self {
        Self {
            p,
            ..Self::default()
        }
    }
}

/// `S(u)`-blend of two samples over a window of width `width_s` (see the module docs).
fn blend(a: &Planar, b: &Planar, u: f64, width_s: f64) -> Planar {
    let [s, s1, s2, s3] = septic(u);
    let (s1, s2, s3) = (s1 / width_s, s2 / width_s.powi(2), s3 / width_s.powi(3));
    let (dp, dv, da, dj) = (b.p - a.p, b.v - a.v, b.a - a.a, b.j - a.j);
    Planar {
        p: a.p + dp * s,
        v: a.v + dp * s1 + dv * s,
        a: a.a + dp * s2 + dv * (2.0 * s1) + da * s,
        j: a.j + dp * s3 + dv * (3.0 * s2) + da * (3.0 * s1) + dj * s,
    }
}

/// A rest-to-rest straight move inside a `Legs` piece, times relative to the piece start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    pub t0_s: f64,
    pub duration_s: f64,
    pub from: Vector2<f64>,
    pub to: Vector2<f64>,
}

/// One ground piece (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub enum Piece {
    Hold {
        p: Vector2<f64>,
    },
    Curve {
        p0: Vector2<f64>,
        heading0_rad: f64,
        /// Signed curvature \[1/m\] (positive: left turn).
        curvature: f64,
        v0_mps: f64,
        v1_mps: f64,
        duration_s: f64,
    },
    Eight {
        p0: Vector2<f64>,
        rotation: Matrix2<f64>,
        half_length_m: f64,
        width_m: f64,
        rate_radps: f64,
    },
    Legs {
        legs: Vec<Leg>,
    },
}

impl Piece {
    /// The piece at local time `τ` (any real).
    pub fn eval(&self, tau: f64) -> Planar {
        match self {
            Piece::Hold { p } => Planar::at_rest(*p),
            Piece::Curve {
                p0,
                heading0_rad,
                curvature,
                v0_mps,
                v1_mps,
                duration_s,
            } => {
                let (k, t) = (*curvature, *duration_s);
                let dv = v1_mps - v0_mps;
                let u = tau / t;
                let [sg, s1, s2, _] = septic(u);
                let v = v0_mps + dv * sg;
                let a = dv * s1 / t;
                let adot = dv * s2 / (t * t);
                let s = v0_mps * tau + dv * t * septic_integral(u);
                let th = heading0_rad + k * s;
                let (sn, cs) = th.sin_cos();
                let tn = Vector2::new(cs, sn);
                let nn = Vector2::new(-sn, cs);
                let p = if k == 0.0 {
                    p0 + tn * s
                } else {
                    let (s0, c0) = heading0_rad.sin_cos();
                    p0 + Vector2::new(sn - s0, -(cs - c0)) / k
                };
                Planar {
                    p,
                    v: tn * v,
                    a: tn * a + nn * (k * v * v),
                    j: tn * (adot - k * k * v * v * v) + nn * (3.0 * k * v * a),
                }
            }
            Piece::Eight {
                p0,
                rotation,
                half_length_m,
                width_m,
                rate_radps,
            } => {
                let (a, w, om) = (*half_length_m, *width_m, *rate_radps);
                let c = om * tau;
                let (s1, c1) = c.sin_cos();
                let (s2, c2) = (2.0 * c).sin_cos();
                let local = |x: f64, y: f64| rotation * Vector2::new(x, y);
                Planar {
                    p: p0 + local(a * s1, 0.5 * w * s2),
                    v: local(a * om * c1, w * om * c2),
                    a: local(-a * om * om * s1, -2.0 * w * om * om * s2),
                    j: local(-a * om.powi(3) * c1, -4.0 * w * om.powi(3) * c2),
                }
            }
            Piece::Legs { legs } => {
                let Some(first) = legs.first() else {
                    return Planar::default();
                };
                if tau <= first.t0_s {
                    return Planar::at_rest(first.from);
                }
                // Last leg that has started.
                let i = legs.partition_point(|l| l.t0_s <= tau) - 1;
                let l = &legs[i];
                let u = (tau - l.t0_s) / l.duration_s;
                if u >= 1.0 {
                    return Planar::at_rest(l.to);
                }
                let [s, s1, s2, s3] = septic(u);
                let d = l.to - l.from;
                let t = l.duration_s;
                Planar {
                    p: l.from + d * s,
                    v: d * (s1 / t),
                    a: d * (s2 / (t * t)),
                    j: d * (s3 / (t * t * t)),
                }
            }
        }
    }
}

/// A piece placed in time, with the label used in messages.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedPiece {
    pub t0_s: f64,
    /// Nominal duration (`f64::INFINITY` for the final hold).
    pub duration_s: f64,
    pub piece: Piece,
    pub label: String,
}

/// The yaw reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YawProfile {
    Constant {
        yaw_rad: f64,
    },
    /// `ψ₀ + A sin(2π t / P)`.
    Sine {
        offset_rad: f64,
        amplitude_rad: f64,
        period_s: f64,
    },
    /// Rate ramped in with S over `ramp_s`, then constant.
    Spin {
        offset_rad: f64,
        rate_radps: f64,
        ramp_s: f64,
    },
}

impl YawProfile {
    /// `(ψ_d, ψ̇_d)` at `t`.
    pub fn eval(&self, t_s: f64) -> (f64, f64) {
        match *self {
            YawProfile::Constant { yaw_rad } => (yaw_rad, 0.0),
            YawProfile::Sine {
                offset_rad,
                amplitude_rad,
                period_s,
            } => {
                let w = std::f64::consts::TAU / period_s;
                let (s, c) = (w * t_s).sin_cos();
                (offset_rad + amplitude_rad * s, amplitude_rad * w * c)
            }
            YawProfile::Spin {
                offset_rad,
                rate_radps,
                ramp_s,
            } => {
                let u = t_s / ramp_s;
                (
                    offset_rad + rate_radps * ramp_s * septic_integral(u),
                    rate_radps * septic(u)[0],
                )
            }
        }
    }
}

/// The altitude profile: climb, cruise, descend, hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vertical {
    pub start_m: f64,
    pub cruise_m: f64,
    pub takeoff_s: f64,
    pub descent_start_s: f64,
    pub descent_s: f64,
    pub end_m: f64,
}

impl Vertical {
    /// `[z, ż, z̈, z⃛]` at `t`.
    pub fn eval(&self, t_s: f64) -> [f64; 4] {
        let (from, to, t0, dur) = if t_s < self.descent_start_s {
            (self.start_m, self.cruise_m, 0.0, self.takeoff_s)
        } else {
            (
                self.cruise_m,
                self.end_m,
                self.descent_start_s,
                self.descent_s,
            )
        };
        let [s, s1, s2, s3] = septic((t_s - t0) / dur);
        let d = to - from;
        [
            from + d * s,
            d * s1 / dur,
            d * s2 / dur.powi(2),
            d * s3 / dur.powi(3),
        ]
    }
}

/// The whole reference: ground pieces, altitude, yaw.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pieces: Vec<TimedPiece>,
    /// `half_widths[k]`: half-width of the blend between pieces k−1 and k (`[0]` unused).
    half_widths: Vec<f64>,
    vertical: Vertical,
    yaw: YawProfile,
    end_s: f64,
}

impl Trajectory {
    /// Assemble a trajectory. `pieces` must start at t = 0 and follow each other
    /// (`t0[k] = t0[k−1] + duration[k−1]`); the scenario builder guarantees that.
    pub fn new(
        pieces: Vec<TimedPiece>,
        blend_s: f64,
        vertical: Vertical,
        yaw: YawProfile,
        end_s: f64,
    ) -> Self {
        let mut half_widths = vec![0.0; pieces.len()];
        for k in 1..pieces.len() {
            half_widths[k] = (0.5 * blend_s)
                .min(0.5 * pieces[k - 1].duration_s)
                .min(0.5 * pieces[k].duration_s)
                .max(0.0);
        }
        Self {
            pieces,
            half_widths,
            vertical,
            yaw,
            end_s,
        }
    }

    /// End of the scenario \[s\] (after the descent). The reference holds still afterwards.
    pub fn end_s(&self) -> f64 {
        self.end_s
    }

    pub fn pieces(&self) -> &[TimedPiece] {
        &self.pieces
    }

    pub fn yaw_profile(&self) -> &YawProfile {
        &self.yaw
    }

    /// Index of the piece whose nominal interval holds `t`.
    pub fn piece_index_at(&self, t_s: f64) -> usize {
        self.pieces
            .partition_point(|p| p.t0_s <= t_s)
            .saturating_sub(1)
    }

    /// Label of the scenario part flown at `t` (for messages).
    pub fn label_at(&self, t_s: f64) -> &str {
        self.pieces
            .get(self.piece_index_at(t_s))
            .map(|p| p.label.as_str())
            .unwrap_or("")
    }

    fn local(&self, k: usize, t_s: f64) -> Planar {
        let p = &self.pieces[k];
        p.piece.eval(t_s - p.t0_s)
    }

    /// The ground (xy) reference at `t`.
    pub fn ground(&self, t_s: f64) -> Planar {
        if self.pieces.is_empty() {
            return Planar::default();
        }
        let t_s = t_s.max(0.0);
        let k = self.piece_index_at(t_s);
        let t0 = self.pieces[k].t0_s;
        if k > 0 {
            let w = self.half_widths[k];
            if w > 0.0 && t_s < t0 + w {
                let u = (t_s - (t0 - w)) / (2.0 * w);
                return blend(&self.local(k - 1, t_s), &self.local(k, t_s), u, 2.0 * w);
            }
        }
        if k + 1 < self.pieces.len() {
            let w = self.half_widths[k + 1];
            let t1 = self.pieces[k + 1].t0_s;
            if w > 0.0 && t_s > t1 - w {
                let u = (t_s - (t1 - w)) / (2.0 * w);
                return blend(&self.local(k, t_s), &self.local(k + 1, t_s), u, 2.0 * w);
            }
        }
        self.local(k, t_s)
    }

    /// The full reference at `t` (clamped to t ≥ 0).
    pub fn sample(&self, t_s: f64) -> RefSample {
        let t_s = t_s.max(0.0);
        let g = self.ground(t_s);
        let [z, zd, zdd, zddd] = self.vertical.eval(t_s);
        let (yaw, yaw_rate) = self.yaw.eval(t_s);
        RefSample {
            pos: Vector3::new(g.p[0], g.p[1], z),
            vel: Vector3::new(g.v[0], g.v[1], zd),
            acc: Vector3::new(g.a[0], g.a[1], zdd),
            jerk: Vector3::new(g.j[0], g.j[1], zddd),
            yaw_rad: yaw,
            yaw_rate_radps: yaw_rate,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(f: impl Fn(f64) -> Planar, t: f64, tol: f64) {
        let h = 1e-5;
        let (a, b) = (f(t - h), f(t + h));
        let scale = |x: &Vector2<f64>| 1.0 + x.norm();
        let c = f(t);
        assert!(
            ((b.p - a.p) / (2.0 * h) - c.v).norm() < tol * scale(&c.v),
            "v at {t}"
        );
        assert!(
            ((b.v - a.v) / (2.0 * h) - c.a).norm() < tol * scale(&c.a),
            "a at {t}"
        );
        assert!(
            ((b.a - a.a) / (2.0 * h) - c.j).norm() < tol * scale(&c.j),
            "j at {t}"
        );
    }

    #[test]
    fn pieces_are_differentiated_correctly() {
        let arc = Piece::Curve {
            p0: Vector2::new(1.0, -2.0),
            heading0_rad: 0.7,
            curvature: -1.3,
            v0_mps: 0.1,
            v1_mps: 0.3,
            duration_s: 4.0,
        };
        let eight = Piece::Eight {
            p0: Vector2::new(0.5, 0.5),
            rotation: Matrix2::new(0.6, -0.8, 0.8, 0.6),
            half_length_m: 1.5,
            width_m: 1.0,
            rate_radps: 0.4,
        };
        let legs = Piece::Legs {
            legs: vec![
                Leg {
                    t0_s: 0.0,
                    duration_s: 3.0,
                    from: Vector2::zeros(),
                    to: Vector2::new(1.0, 2.0),
                },
                Leg {
                    t0_s: 3.5,
                    duration_s: 2.0,
                    from: Vector2::new(1.0, 2.0),
                    to: Vector2::new(-1.0, 0.0),
                },
            ],
        };
        for k in 0..60 {
            let t = -0.5 + k as f64 * 0.1 + 0.013;
            fd_check(|t| arc.eval(t), t, 1e-6);
            fd_check(|t| eight.eval(t), t, 1e-6);
            fd_check(|t| legs.eval(t), t, 1e-5);
        }
    }

    #[test]
    fn arc_is_a_circle_with_fixed_v_over_omega() {
        let rho = 0.8;
        let arc = Piece::Curve {
            p0: Vector2::zeros(),
            heading0_rad: 0.0,
            curvature: 1.0 / rho,
            v0_mps: 0.05,
            v1_mps: 0.25,
            duration_s: 10.0,
        };
        let centre = Vector2::new(0.0, rho);
        for k in 0..=20 {
            let s = arc.eval(k as f64 * 0.5);
            assert!(((s.p - centre).norm() - rho).abs() < 1e-12);
            // ω_t of 3.2.12 over v_t is the curvature.
            let omega = (s.v[0] * s.a[1] - s.v[1] * s.a[0]) / s.v.norm_squared();
            assert!((s.v.norm() / omega - rho).abs() < 1e-9);
        }
        // Same unicycle motion as control's closed form at constant speed.
        let flat = Piece::Curve {
            p0: Vector2::zeros(),
            heading0_rad: 0.3,
            curvature: 1.0 / rho,
            v0_mps: 0.2,
            v1_mps: 0.2,
            duration_s: 5.0,
        };
        let exact =
            atoc_control::unicycle::exact_motion(&Vector3::new(0.0, 0.0, 0.3), 0.2, 0.2 / rho, 3.0);
        assert!((flat.eval(3.0).p - exact.xy()).norm() < 1e-12);
    }

    #[test]
    fn blends_are_continuous_and_differentiable() {
        let pieces = vec![
            TimedPiece {
                t0_s: 0.0,
                duration_s: 3.0,
                piece: Piece::Hold {
                    p: Vector2::zeros(),
                },
                label: "a".into(),
            },
            TimedPiece {
                t0_s: 3.0,
                duration_s: 5.0,
                piece: Piece::Curve {
                    p0: Vector2::zeros(),
                    heading0_rad: 0.0,
                    curvature: 0.0,
                    v0_mps: 0.2,
                    v1_mps: 0.2,
                    duration_s: 5.0,
                },
                label: "b".into(),
            },
            TimedPiece {
                t0_s: 8.0,
                duration_s: f64::INFINITY,
                piece: Piece::Hold {
                    p: Vector2::new(1.0, 0.0),
                },
                label: "c".into(),
            },
        ];
        let v = Vertical {
            start_m: 0.0,
            cruise_m: 1.0,
            takeoff_s: 3.0,
            descent_start_s: 8.0,
            descent_s: 2.0,
            end_m: 0.2,
        };
        let traj = Trajectory::new(pieces, 2.0, v, YawProfile::Constant { yaw_rad: 0.0 }, 10.0);
        let mut t = 0.0;
        while t < 12.0 {
            fd_check(|t| traj.ground(t), t + 0.0123, 1e-5);
            t += 0.05;
        }
        // Across window edges and junctions there are no jumps.
        for edge in [2.0, 3.0, 4.0, 7.0, 8.0, 9.0] {
            let (a, b) = (traj.ground(edge - 1e-9), traj.ground(edge + 1e-9));
            assert!(
                (a.p - b.p).norm() < 1e-8 && (a.v - b.v).norm() < 1e-7 && (a.a - b.a).norm() < 1e-6
            );
            assert!((a.j - b.j).norm() < 1e-5, "jerk jump at {edge}");
        }
        assert_eq!(traj.label_at(5.0), "b");
        assert_eq!(traj.label_at(100.0), "c");
        let s = traj.sample(20.0);
        assert!((s.pos - Vector3::new(1.0, 0.0, 0.2)).norm() < 1e-12);
    }

    #[test]
    fn yaw_profiles_are_differentiated_correctly() {
        let profiles = [
            YawProfile::Constant { yaw_rad: 0.4 },
            YawProfile::Sine {
                offset_rad: 0.1,
                amplitude_rad: 0.8,
                period_s: 7.0,
            },
            YawProfile::Spin {
                offset_rad: -0.2,
                rate_radps: 0.5,
                ramp_s: 2.0,
            },
        ];
        let h = 1e-6;
        for p in profiles {
            for k in 0..40 {
                let t = k as f64 * 0.25 + 0.01;
                let fd = (p.eval(t + h).0 - p.eval(t - h).0) / (2.0 * h);
                assert!((fd - p.eval(t).1).abs() < 1e-7, "{p:?} at {t}");
            }
        }
    }
}
