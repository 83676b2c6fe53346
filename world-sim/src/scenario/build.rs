//! A [`ScenarioSpec`] turned into the [`Trajectory`] the quadrotor flies.
//!
//! # Timeline
//! `[0, T_takeoff)` climb; then each segment for its duration (random_waypoints: the sum of
//! its legs and dwells); then the descent, which ends at touchdown (the scenario's end, when
//! the landing is scored: [`crate::score`]); then the reference holds still. The ground path is
//! assembled from the segments and blended at every junction (see [`crate::trajectory`]), so
//! speeds that do not match at a junction, or a `heading_rad` that turns a corner, are
//! smoothed over `blend_s`. Each segment starts where the previous one nominally ends.
//!
//! # Checks
//! Durations, sizes and speeds must be finite and positive (speeds ≥ 0); a failure names the
//! part of the scenario. The actuation check of the whole reference is the caller's
//! ([`super::Scenario::from_spec`]).

use atoc_control::check::{InvalidValue, finite, non_negative, positive};
use nalgebra::{Matrix2, Vector2};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::spec::{ScenarioSpec, SegmentSpec, Turn, YawSpec};
use crate::error::ScenarioError;
use crate::smooth::SEPTIC_PEAK_SLOPE;
use crate::trajectory::{Leg, Piece, TimedPiece, Trajectory, Vertical, YawProfile};

/// Largest number of random waypoints in one segment.
pub const MAX_WAYPOINTS: u32 = 10_000;
/// [`MAX_WAYPOINTS`] as the check's message says it.
const WAYPOINT_RANGE: &str = "in 1..=10000";
/// Shortest leg between random waypoints \[s\].
pub const MIN_LEG_S: f64 = 1.0;

/// Where the ground path stands at the end of a segment.
#[derive(Debug, Clone, Copy)]
struct Cursor {
    t_s: f64,
    p: Vector2<f64>,
    heading_rad: f64,
    speed_mps: f64,
}

/// Uniform in [0, 1) from the top 53 bits: portable across rand versions.
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A line (κ = 0) or an arc (κ = ±1/ρ) with the speed going from start to end with S.
fn curve(
    label: &str,
    cur: &Cursor,
    duration_s: f64,
    speed_start_mps: Option<f64>,
    speed_end_mps: f64,
    heading0_rad: f64,
    curvature: f64,
) -> Result<(TimedPiece, Cursor), ScenarioError> {
    let at = ScenarioError::at(label);
    let d = positive("duration_s", duration_s).map_err(at)?;
    let v0 =
        non_negative("speed_start_mps", speed_start_mps.unwrap_or(cur.speed_mps)).map_err(at)?;
    let v1 = non_negative("speed_end_mps", speed_end_mps).map_err(at)?;
    let piece = Piece::Curve {
        p0: cur.p,
        heading0_rad,
        curvature,
        v0_mps: v0,
        v1_mps: v1,
        duration_s: d,
    };
    let end = piece.eval(d);
    // ∫S over [0, 1] is 1/2, so the length is the mean of the two speeds times d.
    let length = 0.5 * (v0 + v1) * d;
    let next = Cursor {
        t_s: cur.t_s + d,
        p: end.p,
        heading_rad: heading0_rad + curvature * length,
        speed_mps: v1,
    };
    Ok((
        TimedPiece {
            t0_s: cur.t_s,
            duration_s: d,
            piece,
            label: label.to_string(),
        },
        next,
    ))
}

fn build_segment(
    seg: &SegmentSpec,
    label: &str,
    cur: &Cursor,
    scenario_seed: u64,
) -> Result<(TimedPiece, Cursor), ScenarioError> {
    let at = ScenarioError::at(label);
    let make = |duration_s: f64, piece: Piece| TimedPiece {
        t0_s: cur.t_s,
        duration_s,
        piece,
        label: label.to_string(),
    };
    Ok(match seg {
        SegmentSpec::Hover { duration_s, .. } => {
            let d = positive("duration_s", *duration_s).map_err(at)?;
            (
                make(d, Piece::Hold { p: cur.p }),
                Cursor {
                    t_s: cur.t_s + d,
                    speed_mps: 0.0,
                    ..*cur
                },
            )
        }
        SegmentSpec::Line {
            duration_s,
            speed_start_mps,
            speed_end_mps,
            heading_rad,
            ..
        } => {
            let heading = match heading_rad {
                Some(h) => finite("heading_rad", *h).map_err(at)?,
                None => cur.heading_rad,
            };
            curve(
                label,
                cur,
                *duration_s,
                *speed_start_mps,
                *speed_end_mps,
                heading,
                0.0,
            )?
        }
        SegmentSpec::Arc {
            duration_s,
            radius_m,
            turn,
            speed_start_mps,
            speed_end_mps,
            ..
        } => {
            let r = positive("radius_m", *radius_m).map_err(at)?;
            let k = if *turn == Turn::Left {
                1.0 / r
            } else {
                -1.0 / r
            };
            curve(
                label,
                cur,
                *duration_s,
                *speed_start_mps,
                *speed_end_mps,
                cur.heading_rad,
                k,
            )?
        }
        SegmentSpec::FigureEight {
            length_m,
            width_m,
            period_s,
            loops,
            ..
        } => {
            let a = 0.5 * positive("length_m", *length_m).map_err(at)?;
            let w = positive("width_m", *width_m).map_err(at)?;
            let period = positive("period_s", *period_s).map_err(at)?;
            if *loops == 0 {
                return Err(at(InvalidValue {
                    field: "loops".into(),
                    value: 0.0,
                    expected: "at least 1",
                }));
            }
            let om = std::f64::consts::TAU / period;
            let phi = cur.heading_rad - w.atan2(a);
            let (s, c) = phi.sin_cos();
            let d = period * *loops as f64;
            (
                make(
                    d,
                    Piece::Eight {
                        p0: cur.p,
                        rotation: Matrix2::new(c, -s, s, c),
                        half_length_m: a,
                        width_m: w,
                        rate_radps: om,
                    },
                ),
                Cursor {
                    t_s: cur.t_s + d,
                    speed_mps: om * (a * a + w * w).sqrt(),
                    ..*cur
                },
            )
        }
        SegmentSpec::RandomWaypoints {
            count,
            half_extent_m,
            speed_max_mps,
            dwell_s,
            seed,
            ..
        } => {
            if *count == 0 || *count > MAX_WAYPOINTS {
                return Err(at(InvalidValue {
                    field: "count".into(),
                    value: f64::from(*count),
                    expected: WAYPOINT_RANGE,
                }));
            }
            let half = positive("half_extent_m", *half_extent_m).map_err(at)?;
            let vmax = positive("speed_max_mps", *speed_max_mps).map_err(at)?;
            let dwell = non_negative("dwell_s", *dwell_s).map_err(at)?;
            let mut rng = ChaCha8Rng::seed_from_u64(seed.unwrap_or(scenario_seed));
            let mut legs = Vec::with_capacity(*count as usize);
            let (mut from, mut t, mut heading) = (cur.p, 0.0, cur.heading_rad);
            for _ in 0..*count {
                let to = cur.p
                    + Vector2::new(
                        half * (2.0 * unit(&mut rng) - 1.0),
                        half * (2.0 * unit(&mut rng) - 1.0),
                    );
                let len = (to - from).norm();
                let dur = (SEPTIC_PEAK_SLOPE * len / vmax).max(MIN_LEG_S);
                legs.push(Leg {
                    t0_s: t,
                    duration_s: dur,
                    from,
                    to,
                });
                if len > 1e-9 {
                    heading = (to[1] - from[1]).atan2(to[0] - from[0]);
                }
                t += dur + dwell;
                from = to;
            }
            (
                make(t, Piece::Legs { legs }),
                Cursor {
                    t_s: cur.t_s + t,
                    p: from,
                    heading_rad: heading,
                    speed_mps: 0.0,
                },
            )
        }
    })
}

/// Build the trajectory of a spec (no actuation check).
pub fn build_trajectory(spec: &ScenarioSpec) -> Result<Trajectory, ScenarioError> {
    let blend = non_negative("blend_s", spec.blend_s).map_err(ScenarioError::at("blend_s"))?;
    let st = &spec.start;
    for (n, v) in [
        ("x_m", st.x_m),
        ("y_m", st.y_m),
        ("z_m", st.z_m),
        ("heading_rad", st.heading_rad),
    ] {
        finite(n, v).map_err(ScenarioError::at("start"))?;
    }
    let (takeoff, descent) = (ScenarioError::at("takeoff"), ScenarioError::at("descent"));
    let t_up = positive("duration_s", spec.takeoff.duration_s).map_err(takeoff)?;
    let cruise = finite("altitude_m", spec.takeoff.altitude_m).map_err(takeoff)?;
    let t_down = positive("duration_s", spec.descent.duration_s).map_err(descent)?;
    let end_z = finite("altitude_m", spec.descent.altitude_m).map_err(descent)?;
    let at = ScenarioError::at("yaw");
    let yaw = match spec.yaw {
        YawSpec::Constant { yaw_rad } => YawProfile::Constant {
            yaw_rad: finite("yaw_rad", yaw_rad).map_err(at)?,
        },
        YawSpec::Sine {
            amplitude_rad,
            period_s,
            offset_rad,
        } => YawProfile::Sine {
            offset_rad: finite("offset_rad", offset_rad).map_err(at)?,
            amplitude_rad: finite("amplitude_rad", amplitude_rad).map_err(at)?,
            period_s: positive("period_s", period_s).map_err(at)?,
        },
        YawSpec::Spin {
            rate_radps,
            ramp_s,
            offset_rad,
        } => YawProfile::Spin {
            offset_rad: finite("offset_rad", offset_rad).map_err(at)?,
            rate_radps: finite("rate_radps", rate_radps).map_err(at)?,
            ramp_s: positive("ramp_s", ramp_s).map_err(at)?,
        },
    };

    let start = Vector2::new(st.x_m, st.y_m);
    let mut pieces = vec![TimedPiece {
        t0_s: 0.0,
        duration_s: t_up,
        piece: Piece::Hold { p: start },
        label: "takeoff".into(),
    }];
    let mut cur = Cursor {
        t_s: t_up,
        p: start,
        heading_rad: st.heading_rad,
        speed_mps: 0.0,
    };
    for (i, seg) in spec.segments.iter().enumerate() {
        let (piece, next) = build_segment(seg, &seg.label(i), &cur, spec.seed)?;
        pieces.push(piece);
        cur = next;
    }
    pieces.push(TimedPiece {
        t0_s: cur.t_s,
        duration_s: f64::INFINITY,
        piece: Piece::Hold { p: cur.p },
        label: "descent".into(),
    });
    let vertical = Vertical {
        start_m: st.z_m,
        cruise_m: cruise,
        takeoff_s: t_up,
        descent_start_s: cur.t_s,
        descent_s: t_down,
        end_m: end_z,
    };
    Ok(Trajectory::new(
        pieces,
        blend,
        vertical,
        yaw,
        cur.t_s + t_down,
    ))
}
