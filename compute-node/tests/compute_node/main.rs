//! The integration tests of compute-node, one binary (one link for all of them).
mod camera_ekf;
mod camera_estimator;
mod camera_motion;
mod camera_projection;
mod camera_rendered;
mod camera_tracking;
mod pool;
mod service_camera;
mod service_config;
mod service_pool;
