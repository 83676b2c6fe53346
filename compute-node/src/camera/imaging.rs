//! Configuration of the rendered camera (`kind = "rendered"`): the image sensor (pinhole
//! intrinsics), the scene it is drawn from (tags, ground), the sensor effects and the AprilTag
//! detector. The thesis gives no camera figures (chapter 4: a fixed camera sees the whole
//! scene, Fig. 4.1; AprilTag gives poses); every default is an assumption stated where defined.

use std::collections::BTreeMap;

use atoc_control::check::{non_negative, positive};
use serde::{Deserialize, Serialize};

use super::error::CameraError;

/// Which camera the compute node has.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraKind {
    /// The fast noise model applied to the true poses ([`super::TagDetector`]); default, so
    /// `atoc run` stays within its time budget.
    #[default]
    Model,
    /// Frames rendered from the true poses and AprilTag 3 detection on them.
    Rendered,
}

/// Pinhole intrinsics (no distortion: the rendered image is made with the same model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Intrinsics {
    /// Default 1280 × 960 (a common 1.2 MP machine-vision sensor).
    pub width_px: u32,
    pub height_px: u32,
    /// Focal lengths, px. Default 1100: 60° × 47° field of view, which covers the arena from
    /// the default placement.
    pub fx_px: f64,
    pub fy_px: f64,
    /// Principal point, px. Default the image centre.
    pub cx_px: f64,
    pub cy_px: f64,
}

impl Default for Intrinsics {
    fn default() -> Self {
        Self {
            width_px: 1280,
            height_px: 960,
            fx_px: 1100.0,
            fy_px: 1100.0,
            cx_px: 639.5,
            cy_px: 479.5,
        }
    }
}

impl Intrinsics {
    /// Projects a point in the camera frame; `None` behind the camera.
    pub fn project(&self, p_c: &nalgebra::Vector3<f64>) -> Option<[f64; 2]> {
        (p_c.z > 1e-9).then(|| {
            [
                self.fx_px * p_c.x / p_c.z + self.cx_px,
                self.fy_px * p_c.y / p_c.z + self.cy_px,
            ]
        })
    }

    pub fn validate(&self) -> Result<(), CameraError> {
        for (field, v) in [
            ("intrinsics.width_px", self.width_px),
            ("intrinsics.height_px", self.height_px),
        ] {
            // 8 px: below that no tag fits; 16384: a typo (and u32 pixel arithmetic stays safe).
            if !(8..=16384).contains(&v) {
                return Err(invalid(field, f64::from(v), "in 8..=16384"));
            }
        }
        positive("intrinsics.fx_px", self.fx_px)?;
        positive("intrinsics.fy_px", self.fy_px)?;
        for (field, v, max) in [
            ("intrinsics.cx_px", self.cx_px, self.width_px),
            ("intrinsics.cy_px", self.cy_px, self.height_px),
        ] {
            if !(v.is_finite() && (0.0..=f64::from(max)).contains(&v)) {
                return Err(invalid(field, v, "inside the image"));
            }
        }
        Ok(())
    }
}

/// The tags on the vehicles (family tag36h11, the AprilTag 3 default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TagsConfig {
    /// Edge of the black square (what AprilTag's pose estimation calls the tag size), m.
    /// Default 0.25 (on a 0.4 m plate: a robot's top, a quadrotor's frame): at the far side of
    /// the arena, 10 m away at 45°, it still has 2.6 px per cell.
    pub size_m: f64,
    /// The quadrotor's tag id. Default 0.
    pub uav_id: u32,
    /// Tag ids of named robots; a robot not listed whose id ends in a number n (`ugv3`) has
    /// tag `1 + n`.
    pub robot_ids: BTreeMap<String, u32>,
    /// Height of a robot's tag above the ground, m. Default 0.1 (on top of the chassis).
    pub robot_tag_height_m: f64,
}

impl Default for TagsConfig {
    fn default() -> Self {
        Self {
            size_m: 0.25,
            uav_id: 0,
            robot_ids: BTreeMap::new(),
            robot_tag_height_m: 0.1,
        }
    }
}

/// tag36h11 has 587 codes.
pub const TAG36H11_CODES: u32 = 587;

impl TagsConfig {
    /// The tag id of a robot, if it has one.
    pub fn robot_tag(&self, robot_id: &str) -> Option<u32> {
        if let Some(id) = self.robot_ids.get(robot_id) {
            return Some(*id);
        }
        let digits = robot_id.len()
            - robot_id
                .trim_end_matches(|c: char| c.is_ascii_digit())
                .len();
        let n: u32 = robot_id[robot_id.len() - digits..].parse().ok()?;
        n.checked_add(1).filter(|id| *id < TAG36H11_CODES)
    }

    pub fn validate(&self) -> Result<(), CameraError> {
        positive("tags.size_m", self.size_m)?;
        non_negative("tags.robot_tag_height_m", self.robot_tag_height_m)?;
        for id in std::iter::once(&self.uav_id).chain(self.robot_ids.values()) {
            if *id >= TAG36H11_CODES {
                return Err(invalid("tags id", f64::from(*id), "below 587 (tag36h11)"));
            }
        }
        if self.robot_ids.values().any(|id| *id == self.uav_id) {
            return Err(invalid(
                "tags.robot_ids",
                f64::from(self.uav_id),
                "not the UAV's id",
            ));
        }
        Ok(())
    }
}

/// What the scene and the sensor add to the ideal image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Gain on the scene's radiance (1 = the nominal exposure; 2 saturates the white). Default 1.
    pub exposure: f64,
    /// Standard deviation of additive Gaussian read noise, grey levels (of 255). Default 2.
    pub noise_std: f64,
    /// Gaussian blur (defocus, motion) standard deviation, px; 0 = none. Default 0.5.
    pub blur_sigma_px: f64,
    /// Samples per pixel side in the tags (anti-aliasing: a pixel on a tag edge takes the mean
    /// of the area it covers, which is what gives the detector sub-pixel edges). Default 3.
    pub supersampling: u32,
    /// Ground tiles (a grey floor of two tones with a fine random texture), m. Default 0.5.
    pub ground_tile_m: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            exposure: 1.0,
            noise_std: 2.0,
            blur_sigma_px: 0.5,
            supersampling: 3,
            ground_tile_m: 0.5,
        }
    }
}

impl SensorConfig {
    pub fn validate(&self) -> Result<(), CameraError> {
        positive("sensor.exposure", self.exposure)?;
        non_negative("sensor.noise_std", self.noise_std)?;
        non_negative("sensor.blur_sigma_px", self.blur_sigma_px)?;
        if self.blur_sigma_px > 10.0 {
            return Err(invalid(
                "sensor.blur_sigma_px",
                self.blur_sigma_px,
                "at most 10 px",
            ));
        }
        if !(1..=8).contains(&self.supersampling) {
            return Err(invalid(
                "sensor.supersampling",
                f64::from(self.supersampling),
                "in 1..=8",
            ));
        }
        positive("sensor.ground_tile_m", self.ground_tile_m)?;
        Ok(())
    }
}

/// The AprilTag 3 detector and the checks on what it returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AprilTagConfig {
    /// `quad_decimate`: quads are found on an image this many times smaller (the code is still
    /// read at full resolution). Default 2, the library's.
    pub decimate: f32,
    /// `quad_sigma`: Gaussian blur before quad finding, px. Default 0 (the library's).
    pub sigma_px: f32,
    /// Detector threads. Default 1 (the node's cores are for the NMPC pool).
    pub threads: u8,
    /// Bit errors corrected. Default 1: fewer false ids than the library's 2.
    pub max_hamming: u32,
    /// A detection whose `decision_margin` is lower is refused. Default 30.
    pub min_decision_margin: f32,
    /// Orthogonal-iteration steps of the pose estimation. Default 50.
    pub pose_iterations: u32,
    /// A pose is ambiguous (refused) when the second solution of the planar ambiguity has an
    /// object-space error below this multiple of the best one's. Default 1.5: the two
    /// solutions explain the corners about as well, the flip between them is a guess.
    pub ambiguity_ratio: f64,
    /// With the world's up known (the rendered camera: every tag lies about flat, a robot's
    /// exactly, the quadrotor's within its tilt), the planar ambiguity is settled by it: of
    /// the solutions whose object-space error is within this multiple of the best one's, the
    /// one whose normal is nearest up is taken. Default 10: at 8 m a 25 cm tag's flipped
    /// solution often fits better than the true one (the noise decides).
    pub up_prior_ratio: f64,
    /// ... and refused as ambiguous if even that normal is farther from up than this, rad.
    /// Default 0.35 (20°: the quadrotor tilts by less).
    pub up_prior_max_tilt_rad: f64,
}

impl Default for AprilTagConfig {
    fn default() -> Self {
        Self {
            decimate: 2.0,
            sigma_px: 0.0,
            threads: 1,
            max_hamming: 1,
            min_decision_margin: 30.0,
            pose_iterations: 50,
            ambiguity_ratio: 1.5,
            up_prior_ratio: 10.0,
            up_prior_max_tilt_rad: 0.35,
        }
    }
}

impl AprilTagConfig {
    pub fn validate(&self) -> Result<(), CameraError> {
        if !(self.decimate.is_finite() && (1.0..=8.0).contains(&self.decimate)) {
            return Err(invalid(
                "apriltag.decimate",
                f64::from(self.decimate),
                "in [1, 8]",
            ));
        }
        non_negative("apriltag.sigma_px", f64::from(self.sigma_px))?;
        if self.threads == 0 {
            return Err(invalid("apriltag.threads", 0.0, "at least 1"));
        }
        if self.max_hamming > 3 {
            return Err(invalid(
                "apriltag.max_hamming",
                f64::from(self.max_hamming),
                "at most 3",
            ));
        }
        non_negative(
            "apriltag.min_decision_margin",
            f64::from(self.min_decision_margin),
        )?;
        if !(1..=1000).contains(&self.pose_iterations) {
            return Err(invalid(
                "apriltag.pose_iterations",
                f64::from(self.pose_iterations),
                "in 1..=1000",
            ));
        }
        for (field, v) in [
            ("apriltag.ambiguity_ratio", self.ambiguity_ratio),
            ("apriltag.up_prior_ratio", self.up_prior_ratio),
        ] {
            if !(v.is_finite() && v >= 1.0) {
                return Err(invalid(field, v, "at least 1"));
            }
        }
        positive("apriltag.up_prior_max_tilt_rad", self.up_prior_max_tilt_rad)?;
        Ok(())
    }
}

/// The frames published for watching and recording (`camera/<cam>/image`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PublishConfig {
    /// Publish one frame in this many; 0 = none. Default 30 (1 Hz at 30 fps).
    pub every_frames: u32,
    /// Downscale factor of the published frame (box filter). Default 2 (640 × 480).
    pub downscale: u32,
}

impl Default for PublishConfig {
    fn default() -> Self {
        Self {
            every_frames: 30,
            downscale: 2,
        }
    }
}

impl PublishConfig {
    pub fn validate(&self) -> Result<(), CameraError> {
        if !(1..=16).contains(&self.downscale) {
            return Err(invalid(
                "publish.downscale",
                f64::from(self.downscale),
                "in 1..=16",
            ));
        }
        Ok(())
    }
}

/// Everything of the rendered camera.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderedConfig {
    pub intrinsics: Intrinsics,
    pub tags: TagsConfig,
    pub sensor: SensorConfig,
    pub apriltag: AprilTagConfig,
    pub publish: PublishConfig,
    pub tracking: super::tracking::TrackingConfig,
}

impl RenderedConfig {
    pub fn validate(&self) -> Result<(), CameraError> {
        self.intrinsics.validate()?;
        self.tags.validate()?;
        self.sensor.validate()?;
        self.apriltag.validate()?;
        self.tracking.validate()?;
        self.publish.validate()
    }
}

fn invalid(field: &str, value: f64, expected: &'static str) -> CameraError {
    CameraError::InvalidConfig(atoc_control::check::InvalidValue {
        field: field.to_string(),
        value,
        expected,
    })
}
