//! Bench results: per-job outcomes, their summary rows (one per solver, horizon and mode),
//! the ratios against ours, and the text table / JSON lines printed.

use serde::Serialize;

use super::Mode;

/// What one solver did on one job (a cold instance repeated, or one warm chase step).
#[derive(Debug, Clone, PartialEq)]
pub struct JobOutcome {
    /// Wall time of each repeat [ms].
    pub times_ms: Vec<f64>,
    pub iterations: u32,
    /// Final cost J(u) of 6.3.6.
    pub cost: f64,
    pub converged: bool,
}

/// Nearest-rank, as the CasADi script computes it.
pub use atoc_control::stats::percentile;

/// Relative tolerance under which two final costs count as equal.
pub const COST_TIE_REL: f64 = 1e-9;

/// One line of the report.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub solver: String,
    pub horizon: usize,
    pub mode: Mode,
    /// Timed solves (jobs × repeats).
    pub samples: usize,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub iterations_p50: f64,
    /// Median over jobs of the final cost.
    pub cost_p50: f64,
    pub jobs: usize,
    pub converged: usize,
    /// This solver's p50 over ours (absent on our own rows).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio_p50_vs_ours: Option<f64>,
    /// Jobs where our final cost ≤ theirs (within `COST_TIE_REL`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ours_cost_le_theirs: Option<usize>,
    /// Median over jobs of `(J_theirs − J_ours) / |J_ours|` (positive: ours is lower).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost_rel_diff_p50: Option<f64>,
    /// Smallest such difference (the job where they beat us most, if negative).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost_rel_diff_min: Option<f64>,
    /// IPOPT's own wall time `t_wall_total` p50 [ms].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_wall_p50_ms: Option<f64>,
    /// Largest `|J_casadi(u_ours) − J_ours| / |J_ours|`: the independent cost check.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ours_cost_check_rel_max: Option<f64>,
}

impl Row {
    /// Summarise one solver's outcomes on the jobs of one (horizon, mode); `ours` holds our
    /// outcomes on the same jobs, in the same order, when this row is a peer's.
    pub fn summarize(
        solver: &str,
        horizon: usize,
        mode: Mode,
        outcomes: &[JobOutcome],
        ours: Option<&[JobOutcome]>,
    ) -> Self {
        let times: Vec<f64> = outcomes
            .iter()
            .flat_map(|o| o.times_ms.iter().copied())
            .collect();
        let iters: Vec<f64> = outcomes.iter().map(|o| o.iterations as f64).collect();
        let costs: Vec<f64> = outcomes.iter().map(|o| o.cost).collect();
        let mut row = Row {
            solver: solver.to_string(),
            horizon,
            mode,
            samples: times.len(),
            p50_ms: percentile(&times, 0.5),
            p99_ms: percentile(&times, 0.99),
            iterations_p50: percentile(&iters, 0.5),
            cost_p50: percentile(&costs, 0.5),
            jobs: outcomes.len(),
            converged: outcomes.iter().filter(|o| o.converged).count(),
            ratio_p50_vs_ours: None,
            ours_cost_le_theirs: None,
            cost_rel_diff_p50: None,
            cost_rel_diff_min: None,
            t_wall_p50_ms: None,
            ours_cost_check_rel_max: None,
        };
        if let Some(ours) = ours {
            assert_eq!(ours.len(), outcomes.len(), "same jobs for every solver");
            let our_times: Vec<f64> = ours
                .iter()
                .flat_map(|o| o.times_ms.iter().copied())
                .collect();
            row.ratio_p50_vs_ours = Some(row.p50_ms / percentile(&our_times, 0.5));
            let rel: Vec<f64> = ours
                .iter()
                .zip(outcomes)
                .map(|(o, t)| (t.cost - o.cost) / o.cost.abs().max(f64::MIN_POSITIVE))
                .collect();
            row.ours_cost_le_theirs = Some(rel.iter().filter(|r| **r >= -COST_TIE_REL).count());
            row.cost_rel_diff_p50 = Some(percentile(&rel, 0.5));
            row.cost_rel_diff_min = Some(rel.iter().copied().fold(f64::INFINITY, f64::min));
        }
        row
    }
}

/// The text table.
pub fn table(rows: &[Row]) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{:<6} {:>4} {:<5} {:>6} {:>10} {:>10} {:>7} {:>12} {:>7} {:>9} {:>9} {:>10} {:>10}\n",
        "solver",
        "N",
        "mode",
        "n",
        "p50_ms",
        "p99_ms",
        "iters",
        "cost_p50",
        "conv",
        "x_ours",
        "ours<=",
        "dJ_p50",
        "dJ_min"
    ));
    for r in rows {
        let opt =
            |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map(f).unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "{:<6} {:>4} {:<5} {:>6} {:>10.4} {:>10.4} {:>7.0} {:>12.6e} {:>7} {:>9} {:>9} {:>10} {:>10}\n",
            r.solver,
            r.horizon,
            r.mode.as_str(),
            r.samples,
            r.p50_ms,
            r.p99_ms,
            r.iterations_p50,
            r.cost_p50,
            format!("{}/{}", r.converged, r.jobs),
            opt(r.ratio_p50_vs_ours, &|v| format!("{v:.1}")),
            r.ours_cost_le_theirs
                .map(|k| format!("{k}/{}", r.jobs))
                .unwrap_or_else(|| "-".into()),
            opt(r.cost_rel_diff_p50, &|v| format!("{v:.1e}")),
            opt(r.cost_rel_diff_min, &|v| format!("{v:.1e}")),
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(t: &[f64], cost: f64, it: u32) -> JobOutcome {
        JobOutcome {
            times_ms: t.to_vec(),
            iterations: it,
            cost,
            converged: it < 10,
        }
    }

    #[test]
    fn peer_row_compares_against_ours() {
        let ours = [outcome(&[1.0, 1.0, 3.0], 10.0, 5), outcome(&[2.0], 20.0, 6)];
        let theirs = [
            outcome(&[10.0, 30.0, 50.0], 11.0, 50),
            outcome(&[20.0], 19.0, 7),
        ];
        let r = Row::summarize("panoc", 30, Mode::Warm, &theirs, Some(&ours));
        assert_eq!(r.samples, 4);
        assert_eq!(r.p50_ms, 20.0);
        assert_eq!(r.ratio_p50_vs_ours, Some(20.0 / 1.0));
        assert_eq!(r.converged, 1);
        assert_eq!(r.ours_cost_le_theirs, Some(1));
        assert!((r.cost_rel_diff_min.unwrap() + 0.05).abs() < 1e-12);
        assert!((r.cost_rel_diff_p50.unwrap() + 0.05).abs() < 1e-12);
        let own = Row::summarize("ours", 30, Mode::Warm, &ours, None);
        assert!(own.ratio_p50_vs_ours.is_none());
        let line = serde_json::to_string(&own).unwrap();
        for key in [
            "solver",
            "horizon",
            "mode",
            "p50_ms",
            "p99_ms",
            "iterations_p50",
            "cost_p50",
        ] {
            assert!(line.contains(&format!("\"{key}\"")), "{line}");
        }
        assert!(line.contains("\"mode\":\"warm\""), "{line}");
        assert!(table(&[own, r]).lines().count() == 3);
    }
}
