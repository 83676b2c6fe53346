//! The integration tests of world-sim, one binary (one link for all of them).
mod quadrotor;
mod robots;
mod safety;
mod scenarios;
mod service;
mod world;
