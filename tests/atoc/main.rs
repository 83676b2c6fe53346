//! The `atoc` crate's integration tests, one binary (each test binary links zenoh once).
mod bench_remote;
mod camera;
mod cli;
mod common;
mod compose;
mod faults;
mod hostile;
mod hosts;
mod inspect;
mod logs;
mod plot;
mod processes;
mod python;
mod rest;
mod run;
mod security;
mod train;
