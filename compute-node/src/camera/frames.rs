//! Frames: the world frame W (z up), the fixed camera frame C and a tag frame T on each
//! vehicle. A pose is an isometry `a_from_b` mapping b-coordinates to a-coordinates, so
//! `camera_from_tag = world_from_camera⁻¹ · world_from_tag` and back
//! `world_from_tag = world_from_camera · camera_from_tag`.
//!
//! Orientations are roll-pitch-yaw, `R = Rz(ψ)·Ry(θ)·Rx(φ)` (ZYX), as nalgebra's
//! `from_euler_angles(roll, pitch, yaw)`; the yaw of a rotation is `atan2(R₁₀, R₀₀)`.

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// `R = Rz(yaw)·Ry(pitch)·Rx(roll)` from `[roll, pitch, yaw]`.
#[inline]
pub fn rotation_from_rpy(rpy_rad: [f64; 3]) -> Rotation3<f64> {
    Rotation3::from_euler_angles(rpy_rad[0], rpy_rad[1], rpy_rad[2])
}

/// The isometry with the given position and roll-pitch-yaw.
pub fn isometry_from_rpy(position_m: [f64; 3], rpy_rad: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(Vector3::from(position_m)),
        UnitQuaternion::from_rotation_matrix(&rotation_from_rpy(rpy_rad)),
    )
}

/// Pose of a planar vehicle `[x, y, θ]` on z = 0 (its tag frame is its body frame).
pub fn isometry_from_planar(x_m: f64, y_m: f64, yaw_rad: f64) -> Isometry3<f64> {
    isometry_from_rpy([x_m, y_m, 0.0], [0.0, 0.0, yaw_rad])
}

/// Yaw (rotation about world z, ZYX convention) of an orientation, in (−π, π].
#[inline]
pub fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    let r = q.to_rotation_matrix();
    r[(1, 0)].atan2(r[(0, 0)])
}

/// World → camera: the tag pose as the camera sees it.
#[inline]
pub fn camera_from_tag(
    world_from_camera: &Isometry3<f64>,
    world_from_tag: &Isometry3<f64>,
) -> Isometry3<f64> {
    world_from_camera.inv_mul(world_from_tag)
}

/// Camera → world: a tag pose measured in the camera frame, expressed in the world frame.
#[inline]
pub fn world_from_tag(
    world_from_camera: &Isometry3<f64>,
    camera_from_tag: &Isometry3<f64>,
) -> Isometry3<f64> {
    world_from_camera * camera_from_tag
}
