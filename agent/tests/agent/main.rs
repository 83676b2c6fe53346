//! The integration tests of agent, one binary (one link for all of them).
mod allocator;
mod config;
mod gate;
mod outcome;
mod placement;
mod safety;
mod service;
mod step;
