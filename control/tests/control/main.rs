//! One test binary for the crate (each binary costs a link).
mod ddr;
mod observer;
mod rk4;
mod unicycle;
mod util;
mod wheel;
