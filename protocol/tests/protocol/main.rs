//! Integration tests of atoc-protocol, one binary (one link) for all of them.

mod golden;
mod keys;
mod malformed;
mod roundtrip;
mod strategies;
