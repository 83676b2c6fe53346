//! The integration tests of atoc-plot, one binary.
mod common;
mod figures;
mod scatter;
mod series;
mod trace;
