//! The integration tests of agent, one binary (one link for all of them).
mod allocator;
mod config;
mod service;
mod step;
