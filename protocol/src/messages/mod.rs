//! The message structs, one file per topic family. Field order is the postcard wire order:
//! reordering fields is a protocol change (the golden-bytes tests fail on it).

mod camera;
mod clock;
mod decision;
mod image;
mod load;
mod nmpc;
mod truth;
mod ugv;

pub use camera::{CameraUav, CameraUgv};
pub use clock::{ClockMode, ClockTick};
pub use decision::{Decision, DecisionCounters, DecisionOutcome, HorizonPrediction, Placement};
pub use image::{CameraImage, MAX_IMAGE_SIDE_PX, MONO8};
pub use load::NodeLoad;
pub use nmpc::{SolveExit, SolveOutcome, SolveReply, SolveRequest, SolveStatus, TARGET_LEN};
pub use truth::{TruthUav, TruthUgv, UGV_STATE_LEN};
pub use ugv::{EncoderReading, WheelCmd};
