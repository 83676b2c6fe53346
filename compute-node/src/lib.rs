//! atoc's external compute node (thesis chapter 4): a fixed camera that measures the agent and
//! the target, and a pool of NMPC workers. The camera core ([`camera`]) and the pool logic
//! ([`pool`]) do no I/O; [`service`] puts them on Zenoh ([`run`]), and the `compute-node`
//! binary wraps that.

pub mod camera;
pub mod config;
pub mod pool;
pub mod service;

pub use camera::{
    AgentEstimate, CameraConfig, CameraError, CameraEstimator, CameraOutput, CameraStats,
    TargetEstimate, UavTruth, UgvTruth,
};
pub use config::ServiceConfig;
pub use pool::{Busy, Job, Pool, PoolConfig, PoolReport};
pub use service::{CameraFeed, CameraReport, NodeReport, ServiceError, run};
