//! Pure math for atoc: models, integrators, observer and NMPC. No I/O and no clock: every
//! time enters as an argument.
//!
//! Equation numbers refer to the thesis *Nonlinear model predictive control optimization for autonomous mobile robots*.

pub mod angle;
pub mod check;
pub mod clock;
pub mod ddr;
pub mod error;
pub mod observer;
pub mod params;
pub mod rk4;
pub mod stats;
pub mod time;
pub mod unicycle;
pub mod wheel;

pub use check::InvalidValue;
pub use clock::{Clock, NoClock};
pub use ddr::{DdrModel, DdrState, WheelInput};
pub use error::ModelError;
pub use observer::{MotorObserver, ObserverConfig, ObserverError, WheelObserver, WheelStates};
pub use params::{DdrParams, WheelParams};
