//! Scenarios embedded in the binary, so `--scenario thesis` works without files.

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
];

/// Names of the shipped scenarios.
pub fn names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// The TOML text of a shipped scenario.
pub fn toml(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}
