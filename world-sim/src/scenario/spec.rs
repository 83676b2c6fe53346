//! The scenario TOML document, as parsed; [`super::build`] gives it meaning and checks it.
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
//! [descent]                     # required: the landing phase, last in every scenario:
//! altitude_m = 0.3              # descend at the final xy to the robot's deck; it ends at
//! duration_s = 4.0              # touchdown, when the landing is scored (crate::score)
//! ```
//! Every segment also takes an optional `name` used in messages. Unknown fields are errors.

use serde::{Deserialize, Serialize};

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
    pub(crate) fn label(&self, index: usize) -> String {
        match self.name() {
            Some(n) => format!("segment {} ({} {n:?})", index + 1, self.kind()),
            None => format!("segment {} ({})", index + 1, self.kind()),
        }
    }
}
