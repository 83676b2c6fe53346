//! The `atoc` crate's integration tests, one binary (each test binary links zenoh once).
mod bench_remote;
mod cli;
mod common;
mod compose;
mod faults;
mod hosts;
mod processes;
mod run;
mod train;
