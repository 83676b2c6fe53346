//! Scenarios: what the quadrotor flies, as TOML.
//!
//! # Format
//! ```toml
//! name = "example"              # required
//! description = "free text"     # optional
//! seed = 7                      # optional (0): default seed of random_waypoints segments
//! blend_s = 2.0                 # optional (2.0): width of the blend at each junction [s]
//!
//! [start]                       # optional, all fields default 0
//! x_m = 0.0
//! y_m = 0.0
//! z_m = 0.0                     # initial altitude (the UAV starts at rest, level)
//! heading_rad = 0.0             # initial ground heading for the first segment
//!
//! [takeoff]                     # required: climb to the cruise altitude, xy held
//! altitude_m = 1.5
//! duration_s = 4.0
//!
//! [yaw]                         # optional (constant 0); one of:
//! kind = "constant"             #   yaw_rad
//! yaw_rad = 0.0
//! # kind = "sine"               #   amplitude_rad, period_s, offset_rad (0)
//! # kind = "spin"               #   rate_radps, ramp_s (2.0), offset_rad (0)
//!
//! [[segment]]                   # zero or more, flown in order at the cruise altitude
//! kind = "hover"                # duration_s
//! duration_s = 2.0
//!
//! [[segment]]
//! kind = "line"                 # duration_s, speed_end_mps,
//! duration_s = 8.0              # speed_start_mps (previous end speed),
//! speed_end_mps = 0.15          # heading_rad (previous end heading)
//!
//! [[segment]]
//! kind = "arc"                  # duration_s, radius_m, turn = "left" | "right",
//! duration_s = 10.0             # speed_end_mps, speed_start_mps (previous end speed)
//! radius_m = 1.0                # v/ω = radius_m throughout; the speed grows from start
//! turn = "left"                 # to end with S (the hardest case of 8.2)
//! speed_end_mps = 0.25
//!
//! [[segment]]
//! kind = "figure_eight"         # length_m (along the heading), width_m, period_s,
//! length_m = 2.0                # loops (1); starts at its crossing, along the heading,
//! width_m = 1.0                 # first lobe to the left; speed at the crossing
//! period_s = 30.0               # (2π/period)·√((length/2)² + width²)
//!
//! [[segment]]
//! kind = "random_waypoints"     # count, half_extent_m (square around the segment
//! count = 4                     # start), speed_max_mps (peak of each rest-to-rest leg),
//! half_extent_m = 1.5           # dwell_s (0) pause at each waypoint, seed (scenario
//! speed_max_mps = 0.2           # seed); legs last max(35/16 · L / speed_max, 1 s)
//!
//! [descent]                     # required: descend at the final xy
//! altitude_m = 0.3
//! duration_s = 4.0
//! ```
//! Every segment also takes an optional `name` used in messages. Unknown fields are errors.
//!
//! # Timeline
//! `[0, T_takeoff)` climb; then each segment for its duration (random_waypoints: the sum of
//! its legs and dwells); then the descent; then the reference holds still. The ground path is
//! assembled from the segments and blended at every junction (see [`crate::trajectory`]), so
//! speeds that do not match at a junction, or a `heading_rad` that turns a corner, are
//! smoothed over `blend_s`. Each segment starts where the previous one nominally ends.
//!
//! # Checks at load
//! Durations, sizes and speeds must be finite and positive (speeds ≥ 0); then the whole
//! reference is checked against the agent's actuation ([`crate::actuation`]); a violation
//! names the segment, the time and the offending speed.

use nalgebra::{Matrix2, Vector2};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::actuation::{self, ActuationLimits, ActuationReport};
use crate::error::ScenarioError;
use crate::smooth::SEPTIC_PEAK_SLOPE;
use crate::trajectory::{Leg, Piece, TimedPiece, Trajectory, Vertical, YawProfile};

fn default_blend() -> f64 {
    2.0
}
fn default_ramp() -> f64 {
    2.0
}
fn default_loops() -> u32 {
    1
}

/// The TOML document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "default_blend")]
    pub blend_s: f64,
    #[serde(default)]
    pub start: StartSpec,
    pub takeoff: AltitudeMove,
    #[serde(default)]
    pub yaw: YawSpec,
    #[serde(default, rename = "segment")]
    pub segments: Vec<SegmentSpec>,
    pub descent: AltitudeMove,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    #[serde(default)]
    pub x_m: f64,
    #[serde(default)]
    pub y_m: f64,
    #[serde(default)]
    pub z_m: f64,
    #[serde(default)]
    pub heading_rad: f64,
}

/// Takeoff or descent: reach `altitude_m` in `duration_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AltitudeMove {
    pub altitude_m: f64,
    pub duration_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum YawSpec {
    Constant {
        yaw_rad: f64,
    },
    Sine {
        amplitude_rad: f64,
        period_s: f64,
        #[serde(default)]
        offset_rad: f64,
    },
    Spin {
        rate_radps: f64,
        #[serde(default = "default_ramp")]
        ramp_s: f64,
        #[serde(default)]
        offset_rad: f64,
    },
}

impl Default for YawSpec {
    fn default() -> Self {
        YawSpec::Constant { yaw_rad: 0.0 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Turn {
    Left,
    Right,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SegmentSpec {
    Hover {
        #[serde(default)]
        name: Option<String>,
        duration_s: f64,
    },
    Line {
        #[serde(default)]
        name: Option<String>,
        duration_s: f64,
        #[serde(default)]
        speed_start_mps: Option<f64>,
        speed_end_mps: f64,
        #[serde(default)]
        heading_rad: Option<f64>,
    },
    Arc {
        #[serde(default)]
        name: Option<String>,
        duration_s: f64,
        radius_m: f64,
        turn: Turn,
        #[serde(default)]
        speed_start_mps: Option<f64>,
        speed_end_mps: f64,
    },
    FigureEight {
        #[serde(default)]
        name: Option<String>,
        length_m: f64,
        width_m: f64,
        period_s: f64,
        #[serde(default = "default_loops")]
        loops: u32,
    },
    RandomWaypoints {
        #[serde(default)]
        name: Option<String>,
        count: u32,
        half_extent_m: f64,
        speed_max_mps: f64,
        #[serde(default)]
        dwell_s: f64,
        #[serde(default)]
        seed: Option<u64>,
    },
}

impl SegmentSpec {
    fn kind(&self) -> &'static str {
        match self {
            SegmentSpec::Hover { .. } => "hover",
            SegmentSpec::Line { .. } => "line",
            SegmentSpec::Arc { .. } => "arc",
            SegmentSpec::FigureEight { .. } => "figure_eight",
            SegmentSpec::RandomWaypoints { .. } => "random_waypoints",
        }
    }
    fn name(&self) -> Option<&str> {
        match self {
            SegmentSpec::Hover { name, .. }
            | SegmentSpec::Line { name, .. }
            | SegmentSpec::Arc { name, .. }
            | SegmentSpec::FigureEight { name, .. }
            | SegmentSpec::RandomWaypoints { name, .. } => name.as_deref(),
        }
    }
    /// `segment 3 (arc "fast")`, numbered from 1 in file order.
    fn label(&self, index: usize) -> String {
        match self.name() {
            Some(n) => format!("segment {} ({} {n:?})", index + 1, self.kind()),
            None => format!("segment {} ({})", index + 1, self.kind()),
        }
    }
}

/// Largest number of random waypoints in one segment.
pub const MAX_WAYPOINTS: u32 = 10_000;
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

fn positive(what: &str, name: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ScenarioError::invalid(
            what,
            format!("{name} must be positive and finite, got {v}"),
        ))
    }
}
fn non_negative(what: &str, name: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ScenarioError::invalid(
            what,
            format!("{name} must be finite and ≥ 0, got {v}"),
        ))
    }
}
fn finite(what: &str, name: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ScenarioError::invalid(
            what,
            format!("{name} must be finite, got {v}"),
        ))
    }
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
    let d = positive(label, "duration_s", duration_s)?;
    let v0 = non_negative(
        label,
        "speed_start_mps",
        speed_start_mps.unwrap_or(cur.speed_mps),
    )?;
    let v1 = non_negative(label, "speed_end_mps", speed_end_mps)?;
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
    let make = |duration_s: f64, piece: Piece| TimedPiece {
        t0_s: cur.t_s,
        duration_s,
        piece,
        label: label.to_string(),
    };
    Ok(match seg {
        SegmentSpec::Hover { duration_s, .. } => {
            let d = positive(label, "duration_s", *duration_s)?;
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
                Some(h) => finite(label, "heading_rad", *h)?,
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
            let r = positive(label, "radius_m", *radius_m)?;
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
            let a = 0.5 * positive(label, "length_m", *length_m)?;
            let w = positive(label, "width_m", *width_m)?;
            let period = positive(label, "period_s", *period_s)?;
            if *loops == 0 {
                return Err(ScenarioError::invalid(label, "loops must be ≥ 1"));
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
                return Err(ScenarioError::invalid(
                    label,
                    format!("count must be in 1..={MAX_WAYPOINTS}, got {count}"),
                ));
            }
            let half = positive(label, "half_extent_m", *half_extent_m)?;
            let vmax = positive(label, "speed_max_mps", *speed_max_mps)?;
            let dwell = non_negative(label, "dwell_s", *dwell_s)?;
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
    let blend = non_negative("blend_s", "blend_s", spec.blend_s)?;
    let st = &spec.start;
    for (n, v) in [
        ("x_m", st.x_m),
        ("y_m", st.y_m),
        ("z_m", st.z_m),
        ("heading_rad", st.heading_rad),
    ] {
        finite("start", n, v)?;
    }
    let t_up = positive("takeoff", "duration_s", spec.takeoff.duration_s)?;
    let cruise = finite("takeoff", "altitude_m", spec.takeoff.altitude_m)?;
    let t_down = positive("descent", "duration_s", spec.descent.duration_s)?;
    let end_z = finite("descent", "altitude_m", spec.descent.altitude_m)?;
    let yaw = match spec.yaw {
        YawSpec::Constant { yaw_rad } => YawProfile::Constant {
            yaw_rad: finite("yaw", "yaw_rad", yaw_rad)?,
        },
        YawSpec::Sine {
            amplitude_rad,
            period_s,
            offset_rad,
        } => YawProfile::Sine {
            offset_rad: finite("yaw", "offset_rad", offset_rad)?,
            amplitude_rad: finite("yaw", "amplitude_rad", amplitude_rad)?,
            period_s: positive("yaw", "period_s", period_s)?,
        },
        YawSpec::Spin {
            rate_radps,
            ramp_s,
            offset_rad,
        } => YawProfile::Spin {
            offset_rad: finite("yaw", "offset_rad", offset_rad)?,
            rate_radps: finite("yaw", "rate_radps", rate_radps)?,
            ramp_s: positive("yaw", "ramp_s", ramp_s)?,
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

/// A parsed, built and checked scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    spec: ScenarioSpec,
    trajectory: Trajectory,
    actuation: ActuationReport,
}

impl Scenario {
    /// Parse TOML and check it against the thesis agent ([`ActuationLimits::thesis`]).
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        Self::from_toml_str_with(text, &ActuationLimits::thesis())
    }

    /// Parse TOML and check it against `limits`.
    pub fn from_toml_str_with(text: &str, limits: &ActuationLimits) -> Result<Self, ScenarioError> {
        let spec: ScenarioSpec =
            toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        Self::from_spec(spec, limits)
    }

    /// Build and check a spec.
    pub fn from_spec(spec: ScenarioSpec, limits: &ActuationLimits) -> Result<Self, ScenarioError> {
        let trajectory = build_trajectory(&spec)?;
        let actuation = actuation::check(&trajectory, limits)?;
        Ok(Self {
            spec,
            trajectory,
            actuation,
        })
    }

    /// A scenario shipped in the binary, by name (see [`crate::builtin`]).
    pub fn builtin(name: &str) -> Result<Self, ScenarioError> {
        match crate::builtin::toml(name) {
            Some(text) => Self::from_toml_str(text),
            None => Err(ScenarioError::UnknownBuiltin {
                name: name.to_string(),
                known: crate::builtin::names().join(", "),
            }),
        }
    }

    pub fn name(&self) -> &str {
        &self.spec.name
    }
    pub fn spec(&self) -> &ScenarioSpec {
        &self.spec
    }
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }
    /// End of the descent \[s\].
    pub fn duration_s(&self) -> f64 {
        self.trajectory.end_s()
    }
    /// Peak ground speeds found by the check.
    pub fn actuation(&self) -> &ActuationReport {
        &self.actuation
    }
}
