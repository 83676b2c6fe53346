//! The compute allocator of thesis 7.1–7.2 (Problem 5.1.2).
//!
//! Each control period the agent computes the [`Features`] (the thesis's
//! `[‖e_d‖², e_a, ω_r, ω_l, v_t, ω_t]` of 7.1.1.3, or the body-frame set: [`features`]),
//! predicts with one GP per (N, output) the first input `u_i = (ω_dr, ω_dl)` and the
//! compute time `T_i` of every candidate horizon N_i ∈ {10, 30, 60, 100} (7.1.1), and picks
//! (eq. 7.2.1)
//!
//! ```text
//! n* = argmin_i (u_i − ũ)ᵀ C_u (u_i − ũ) + c_T (T_i/τ)² + J_ext(T_i),   ũ = u_{N_max},
//! J_ext = c_ext if T_i ≥ T_ext (the solve goes to the compute node) else 0
//! ```
//!
//! ([`select`]). This crate holds everything that is not the network:
//! - [`dataset`]: training samples from the real NMPC solver, Algorithm 2 (random
//!   configurations evolved for some steps) and Algorithm 3 (educated: around a target
//!   trajectory with the spread of Table 7.1, as independent draws or in closed loop),
//!   generated in parallel and seeded ([`generate`]),
//!   read and written as CSV with a metadata header ([`csv`]);
//! - [`fit`]: the 12 GPs of the bank from a dataset, and [`validation`]: MSE/RMSE in the layout
//!   of Tables 7.3/7.4 and the (true, predicted) pairs of the plots (drawn by `atoc-plot`);
//! - [`model_file`]: the versioned model the agent loads (bank + what it was trained for);
//! - [`calibration`]: the input term's scale and per-horizon offsets, fitted on audited runs.
//!
//! Time comes in as an argument (a [`atoc_nmpc::Clock`] for measuring solve times); files are
//! written through `std::io::Write`.

pub mod calibration;
pub mod csv;
pub mod dataset;
pub mod error;
pub mod features;
pub mod fit;
pub mod generate;
mod generator_config;
pub mod model_file;
pub mod select;
pub mod validation;

pub use dataset::{Dataset, DatasetMeta, Generator, Sample, Split};
pub use error::AllocatorError;
pub use features::Features;
