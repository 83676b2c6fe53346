//! The integration tests of gp, one binary (one link for all of them).
mod alloc;
mod common;
mod errors;
mod exact;
mod serde_bank;
mod solvers;
