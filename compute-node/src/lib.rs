//! atoc's external compute node (thesis chapter 4): a fixed camera that measures the agent and
//! the target, and (later) a pool of NMPC workers. This crate holds the pure parts: no I/O, no
//! network, no clock (time enters as arguments).

pub mod camera;

pub use camera::{
    AgentEstimate, CameraConfig, CameraError, CameraEstimator, CameraOutput, CameraStats,
    TargetEstimate, UavTruth, UgvTruth,
};
