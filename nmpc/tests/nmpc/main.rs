//! The integration tests of nmpc, one binary (one link for all of them).
mod common;
mod derivatives;
mod fingerprint;
mod solver;
