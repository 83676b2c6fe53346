//! Scenarios embedded in the binary, so `--scenario thesis` works without files.
//!
//! - `thesis`: lines and arcs with growing speed at fixed v/ω (8.2, Fig. 8.1), about 60 s.
//! - `hover_line`: hover, straight lines with one blended corner, hover.
//! - `figure_eight`: one 2.4 m × 1 m figure-eight with a swinging (sine) yaw.
//! - `random_waypoints`: five seeded rest-to-rest legs, 1 s dwells, a slowly spinning yaw.
//! - `arc_spiral`: tight arcs whose speed keeps growing (the hardest case of 8.2).
//! - `waypoint_dwells`: eight seeded rest-to-rest legs with a 3 s dwell at each waypoint.
//! - `sharp_corners`: a zig-zag with 90° and 135° corners taken at 0.04 m/s.
//! - `spinning_yaw`: the thesis path with the yaw spinning at 1 rad/s.

/// `(name, TOML)` of every shipped scenario (the files in `world-sim/scenarios/`).
pub const BUILTIN: &[(&str, &str)] = &[
    ("thesis", include_str!("../../scenarios/thesis.toml")),
    (
        "hover_line",
        include_str!("../../scenarios/hover_line.toml"),
    ),
    (
        "figure_eight",
        include_str!("../../scenarios/figure_eight.toml"),
    ),
    (
        "random_waypoints",
        include_str!("../../scenarios/random_waypoints.toml"),
    ),
    (
        "arc_spiral",
        include_str!("../../scenarios/arc_spiral.toml"),
    ),
    (
        "waypoint_dwells",
        include_str!("../../scenarios/waypoint_dwells.toml"),
    ),
    (
        "sharp_corners",
        include_str!("../../scenarios/sharp_corners.toml"),
    ),
    (
        "spinning_yaw",
        include_str!("../../scenarios/spinning_yaw.toml"),
    ),
];

/// Names of the shipped scenarios.
pub fn names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// The TOML text of a shipped scenario.
pub fn toml(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}
