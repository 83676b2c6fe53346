//! The integration tests of nmpc, one binary (one link for all of them).
mod alloc;
mod common;
mod derivatives;
mod fingerprint;
mod multistart;
mod solver;
