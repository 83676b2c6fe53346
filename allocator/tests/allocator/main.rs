//! The integration tests of allocator, one binary (one link for all of them).
mod calibration;
mod common;
mod csv;
mod dataset;
mod features;
mod fit;
mod model_file;
mod select;
