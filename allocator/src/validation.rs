//! Validation of the bank on held-out samples: the empirical risk (MSE, eq. 7.1.9) and its
//! root (Tables 7.3 and 7.4), per horizon and output, plus the (true, predicted) pairs of
//! Figs. 7.7–7.10 (drawn by `atoc-plot`).

use std::fmt::Write as _;

use atoc_gp::{GpBank, GpError, GpKey, GpOutput};
use serde::{Deserialize, Serialize};

use crate::dataset::{Dataset, Split};
use crate::error::AllocatorError;
use crate::features::FeatureSet;
use crate::fit::targets_of;

/// One horizon's errors; arrays in (ω_dr \[rad/s\], ω_dl \[rad/s\], T \[s\]) order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValidationRow {
    pub horizon: u16,
    /// Samples evaluated.
    pub n: usize,
    /// L_s = (1/|S|) Σ (y − GPR(x))² (eq. 7.1.9).
    pub mse: [f64; 3],
    /// √L_s.
    pub rmse: [f64; 3],
    /// max |y − GPR(x)|.
    pub max_abs: [f64; 3],
}

/// Tables 7.3/7.4 and the points behind Figs. 7.7–7.10.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationReport {
    /// Which samples were evaluated.
    pub split: Split,
    /// Ascending horizon.
    pub rows: Vec<ValidationRow>,
    /// Mean time of one `predict_means` of the whole bank, if the caller measured it \[µs\].
    pub predict_means_us: Option<f64>,
    /// (true, predicted) per model, in bank key order (large: not serialized).
    #[serde(skip)]
    pub points: Vec<(GpKey, Vec<(f64, f64)>)>,
}

/// Predicts every sample of `split` (inputs of `set`, which the bank must have been fitted
/// on) with the bank's model of its horizon and output.
/// Horizons without samples in `split` are left out; every horizon that has some must be in
/// the bank.
pub fn validate_bank(
    bank: &GpBank,
    ds: &Dataset,
    set: FeatureSet,
    split: Split,
) -> Result<ValidationReport, AllocatorError> {
    if bank.dim() != set.dim() {
        return Err(AllocatorError::invalid(
            "feature set",
            format!("{set:?} has {} inputs, the bank {}", set.dim(), bank.dim()),
        ));
    }
    let mut ws = bank.workspace();
    let mut rows = Vec::new();
    let mut points = Vec::new();
    for h in ds.horizons() {
        let n = ds.select(h, split).count();
        if n == 0 {
            continue;
        }
        let mut row = ValidationRow {
            horizon: h,
            n,
            mse: [0.0; 3],
            rmse: [0.0; 3],
            max_abs: [0.0; 3],
        };
        for (j, output) in GpOutput::ALL.into_iter().enumerate() {
            let key = GpKey {
                horizon: u32::from(h),
                output,
            };
            let model = bank
                .get(key)
                .ok_or_else(|| GpError::MissingKey(key.to_string()))?;
            let mut pts = Vec::with_capacity(n);
            let (mut sum_sq, mut max_abs) = (0.0, 0.0f64);
            for s in ds.select(h, split) {
                let truth = targets_of(s)[j];
                let pred = model.predict_mean(s.input(set).as_slice(), &mut ws)?;
                let e = truth - pred;
                sum_sq += e * e;
                max_abs = max_abs.max(e.abs());
                pts.push((truth, pred));
            }
            row.mse[j] = sum_sq / n as f64;
            row.rmse[j] = row.mse[j].sqrt();
            row.max_abs[j] = max_abs;
            points.push((key, pts));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(AllocatorError::Empty(format!("{} samples", split.as_str())));
    }
    Ok(ValidationReport {
        split,
        rows,
        predict_means_us: None,
        points,
    })
}

/// Four significant digits, switching to exponent notation outside [1e-3, 1e5).
fn num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if !v.is_finite() || !(1e-3..1e5).contains(&a) {
        format!("{v:.3e}")
    } else {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    }
}

impl ValidationReport {
    /// The points of one model, if it was validated.
    pub fn points_of(&self, key: GpKey) -> Option<&[(f64, f64)]> {
        self.points
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, p)| p.as_slice())
    }

    /// Markdown: Table 7.3 (MSE: rad²/s², s²), Table 7.4 (RMSE: rad/s, ms) and the largest
    /// absolute errors, one row per horizon.
    pub fn markdown_tables(&self) -> String {
        let mut s = String::new();
        let split = self.split.as_str();
        let table = |s: &mut String,
                     caption: &str,
                     head: [&str; 3],
                     vals: &dyn Fn(&ValidationRow) -> [f64; 3]| {
            let _ = writeln!(s, "{caption}\n");
            let _ = writeln!(s, "| N | n | {} | {} | {} |", head[0], head[1], head[2]);
            let _ = writeln!(s, "|:-:|--:|--:|--:|--:|");
            for r in &self.rows {
                let v = vals(r);
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {} |",
                    r.horizon,
                    r.n,
                    num(v[0]),
                    num(v[1]),
                    num(v[2])
                );
            }
            s.push('\n');
        };
        table(
            &mut s,
            &format!("MSE L_s (eq. 7.1.9, Table 7.3 layout), {split} set:"),
            ["L_s,ω_dr [rad²/s²]", "L_s,ω_dl [rad²/s²]", "L_s,T [s²]"],
            &|r| r.mse,
        );
        table(
            &mut s,
            &format!("RMSE σ̂ = √L_s (Table 7.4 layout), {split} set:"),
            ["σ̂_ω_dr [rad/s]", "σ̂_ω_dl [rad/s]", "σ̂_T [ms]"],
            &|r| [r.rmse[0], r.rmse[1], r.rmse[2] * 1e3],
        );
        table(
            &mut s,
            &format!("Largest absolute error, {split} set:"),
            ["ω_dr [rad/s]", "ω_dl [rad/s]", "T [ms]"],
            &|r| [r.max_abs[0], r.max_abs[1], r.max_abs[2] * 1e3],
        );
        if let Some(us) = self.predict_means_us {
            let _ = writeln!(
                s,
                "Mean time of one prediction of the whole bank: {us:.1} µs."
            );
        }
        s
    }
}
