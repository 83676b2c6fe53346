//! The problem's fingerprint: what a remote solve carries so that a compute node never solves
//! another problem than the agent's (other weights, bounds, tolerance, iteration limit, T_s or
//! robot model). The horizon, the time budget and the node's largest horizon are not part of
//! it: they come with each request or are a node's capacity.

use atoc_control::DdrParams;
use serde::Serialize;

use crate::config::{HessianMode, NmpcConfig, NmpcWeights};

/// Everything that decides a solve's result besides the request itself.
#[derive(Serialize)]
struct ProblemIdentity<'a> {
    weights: &'a NmpcWeights,
    omega_min_radps: f64,
    omega_max_radps: f64,
    ts_s: f64,
    max_iterations: u32,
    tolerance: f64,
    hessian: HessianMode,
    ddr: &'a DdrParams,
}

/// FNV-1a (64 bit): small, portable, and stable across Rust versions (unlike `std`'s hasher).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl NmpcConfig {
    /// A 64-bit fingerprint of the problem this configuration and `ddr` define: FNV-1a over
    /// its JSON text (floats print in their shortest exact form, so equal values give equal
    /// text on every platform).
    pub fn problem_fingerprint(&self, ddr: &DdrParams) -> u64 {
        let p = ProblemIdentity {
            weights: &self.weights,
            omega_min_radps: self.omega_min_radps,
            omega_max_radps: self.omega_max_radps,
            ts_s: self.ts_s,
            max_iterations: self.max_iterations,
            tolerance: self.tolerance,
            hessian: self.hessian,
            ddr,
        };
        let text = serde_json::to_string(&p).expect("plain numbers serialize");
        fnv1a(text.as_bytes())
    }
}
