//! Frames of the rendered camera, decimated, for watching and recording (not for estimation:
//! the estimates travel as [`super::CameraUgv`] / [`super::CameraUav`]). The fields are those
//! of Foxglove's `foxglove.RawImage`, so a recording shows them as an image.

use serde::{Deserialize, Serialize};

use crate::id::Id;
use crate::kind::MessageKind;
use crate::validate::{Checker, ValidationError};

/// The one pixel encoding: 8-bit grey, `step = width`.
pub const MONO8: &str = "mono8";
/// Largest accepted frame side, px (a typo or a hostile payload otherwise asks for gigabytes).
pub const MAX_IMAGE_SIDE_PX: u32 = 8192;

/// One grey frame of a camera.
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraImage {
    /// Simulated time the frame was taken (ns).
    pub stamp_ns: u64,
    pub cam: Id,
    pub width: u32,
    pub height: u32,
    /// Pixel encoding; only [`MONO8`].
    pub encoding: String,
    /// Bytes per row (`width` for mono8).
    pub step: u32,
    /// Rows top to bottom, `step × height` bytes.
    pub data: Vec<u8>,
}

impl CameraImage {
    pub fn validate(&self) -> Result<(), ValidationError> {
        let c = Checker(MessageKind::CameraImage);
        if self.encoding != MONO8 {
            return Err(c.range("encoding", format!("{:?} is not \"mono8\"", self.encoding)));
        }
        for (field, v) in [("width", self.width), ("height", self.height)] {
            if !(1..=MAX_IMAGE_SIDE_PX).contains(&v) {
                return Err(c.range(field, format!("{v} not in 1..={MAX_IMAGE_SIDE_PX}")));
            }
        }
        if self.step != self.width {
            return Err(c.range(
                "step",
                format!("{} is not the width {}", self.step, self.width),
            ));
        }
        let expected = self.step as usize * self.height as usize;
        if self.data.len() != expected {
            return Err(c.range(
                "data",
                format!(
                    "{} bytes, expected step × height = {expected}",
                    self.data.len()
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> CameraImage {
        CameraImage {
            stamp_ns: 1,
            cam: Id::new("c").unwrap(),
            width: 3,
            height: 2,
            encoding: MONO8.into(),
            step: 3,
            data: vec![0; 6],
        }
    }

    #[test]
    fn a_consistent_frame_passes_and_each_inconsistency_is_named() {
        assert_eq!(frame().validate(), Ok(()));
        type Spoil = fn(&mut CameraImage);
        let cases: [(Spoil, &str); 5] = [
            (|f| f.encoding = "rgb8".into(), "encoding"),
            (|f| f.width = 0, "width"),
            (|f| f.height = MAX_IMAGE_SIDE_PX + 1, "height"),
            (|f| f.step = 4, "step"),
            (|f| f.data.push(0), "data"),
        ];
        for (spoil, field) in cases {
            let mut f = frame();
            spoil(&mut f);
            match f.validate() {
                Err(ValidationError::OutOfRange { field: got, .. }) => assert_eq!(got, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }
}
