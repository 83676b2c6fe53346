//! Gaussian-process regression. Filled by the GP work.
