//! One NMPC problem instance as a JSON file (docs/instance-format.md): the agent state, the
//! target, the horizon and, optionally, a warm start and parameter overrides.
//!
//! Overrides are partial JSON objects merged over the defaults (NMPC: `NmpcConfig::default()`,
//! DDR: Table 3.2) and then read back through the typed structs, so a misspelt key is
//! rejected by their `deny_unknown_fields` with its path in the error.

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use atoc_control::{DdrModel, DdrParams, DdrState};
use atoc_nmpc::{NmpcConfig, TargetState};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// The file as written on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Instance {
    /// Prediction horizon N (stages).
    pub horizon: usize,
    /// Sampling time Ts [s] (Table 8.5: 0.04).
    pub ts_s: f64,
    /// Agent state `[x, y, θ, i_r, ω_r, e_r, i_l, ω_l, e_l]` (5.1.2): 9 numbers (a
    /// `Vec` so that a wrong length gets a message naming the field).
    pub state: Vec<f64>,
    /// Target `[x_t, y_t, θ_t, v_t, ω_t]` (5.1.4): 5 numbers.
    pub target: Vec<f64>,
    /// Initial input sequence, 2N numbers `[ω_dr(0), ω_dl(0), ω_dr(1), ...]`; absent: the
    /// thesis's cold start (every input at the upper bound, 8.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params: Option<ParamOverrides>,
}

/// Partial overrides of the NMPC configuration and of the DDR parameters.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamOverrides {
    /// Fields of `NmpcConfig` (weights, bounds, iteration limit, tolerance, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nmpc: Option<Map<String, Value>>,
    /// Fields of `DdrParams` (Table 3.2: `wheel_radius_m`, `right.kp`, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ddr: Option<Map<String, Value>>,
}

/// An instance with every parameter resolved, ready to solve.
#[derive(Debug, Clone)]
pub struct Problem {
    pub horizon: usize,
    pub model: DdrModel,
    pub config: NmpcConfig,
    pub state: DdrState,
    pub target: TargetState,
    pub warm_start: Option<Vec<f64>>,
}

impl Instance {
    pub fn from_json(text: &str) -> Result<Self> {
        serde_json::from_str(text).context("not a valid instance (see docs/instance-format.md)")
    }

    /// Reads a file, or standard input when `path` is `-`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = if path == Path::new("-") {
            std::io::read_to_string(std::io::stdin()).context("reading the instance from stdin")?
        } else {
            std::fs::read_to_string(path)
                .with_context(|| format!("reading instance file {}", path.display()))?
        };
        Self::from_json(&text).with_context(|| format!("parsing instance {}", path.display()))
    }

    /// Resolves the overrides and checks sizes and values.
    pub fn resolve(&self) -> Result<Problem> {
        let overrides = self.params.clone().unwrap_or_default();
        let mut config: NmpcConfig = merged("params.nmpc", overrides.nmpc.as_ref())?;
        let ddr: DdrParams = merged("params.ddr", overrides.ddr.as_ref())?;

        ensure!(
            self.ts_s.is_finite() && self.ts_s > 0.0,
            "ts_s must be a positive number of seconds, got {}",
            self.ts_s
        );
        if let Some(ts) = overrides.nmpc.as_ref().and_then(|m| m.get("ts_s"))
            && ts.as_f64() != Some(self.ts_s)
        {
            bail!(
                "params.nmpc.ts_s ({ts}) conflicts with ts_s ({})",
                self.ts_s
            );
        }
        config.ts_s = self.ts_s;
        ensure!(
            self.horizon >= 1 && self.horizon <= config.max_horizon,
            "horizon must be in 1..={} (params.nmpc.max_horizon), got {}",
            config.max_horizon,
            self.horizon
        );
        let state: [f64; 9] = self.state.as_slice().try_into().map_err(|_| {
            anyhow::anyhow!(
                "state has {} numbers, expected 9 [x, y, theta, i_r, omega_r, e_r, i_l, \
                 omega_l, e_l]",
                self.state.len()
            )
        })?;
        let target: [f64; 5] = self.target.as_slice().try_into().map_err(|_| {
            anyhow::anyhow!(
                "target has {} numbers, expected 5 [x_t, y_t, theta_t, v_t, omega_t]",
                self.target.len()
            )
        })?;
        if let Some(w) = &self.warm_start {
            ensure!(
                w.len() == 2 * self.horizon,
                "warm_start has {} numbers, expected 2N = {}",
                w.len(),
                2 * self.horizon
            );
            ensure!(
                w.iter().all(|v| v.is_finite()),
                "warm_start has a non-finite entry"
            );
        }
        let model = DdrModel::new(ddr).context("params.ddr")?;
        Ok(Problem {
            horizon: self.horizon,
            model,
            config,
            state: DdrState::from(state),
            target: TargetState::from_array(target),
            warm_start: self.warm_start.clone(),
        })
    }
}

impl Problem {
    /// The instance with every parameter written out: what the CasADi peer reads, since it
    /// keeps no copy of the Rust defaults.
    pub fn to_resolved_instance(&self) -> Result<Instance> {
        Ok(Instance {
            horizon: self.horizon,
            ts_s: self.config.ts_s,
            state: self.state.iter().copied().collect(),
            target: self.target.to_array().to_vec(),
            warm_start: self.warm_start.clone(),
            params: Some(ParamOverrides {
                nmpc: Some(as_object(&self.config)?),
                ddr: Some(as_object(&self.model.params)?),
            }),
        })
    }
}

fn as_object<T: Serialize>(v: &T) -> Result<Map<String, Value>> {
    match serde_json::to_value(v)? {
        Value::Object(m) => Ok(m),
        other => bail!("expected a JSON object, got {other}"),
    }
}

/// `T::default()` with `over` merged in, read back through `T`'s own serde checks.
fn merged<T>(what: &str, over: Option<&Map<String, Value>>) -> Result<T>
where
    T: Default + Serialize + for<'de> Deserialize<'de>,
{
    let mut base = serde_json::to_value(T::default())?;
    if let Some(over) = over {
        merge(&mut base, &Value::Object(over.clone()));
    }
    serde_json::from_value(base).with_context(|| format!("bad {what}"))
}

/// Recursive merge: objects merge key by key, anything else replaces.
fn merge(base: &mut Value, over: &Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"{"horizon": 10, "ts_s": 0.04,
        "state": [0,0,0,0,0,0,0,0,0], "target": [1, 0.5, 0.3, 0.2, 0.1]}"#;

    fn with_params(params: &str) -> String {
        MINIMAL.replace("0.1]}", &format!("0.1], \"params\": {params}}}"))
    }

    #[test]
    fn minimal_instance_takes_defaults() {
        let p = Instance::from_json(MINIMAL).unwrap().resolve().unwrap();
        assert_eq!(p.horizon, 10);
        assert_eq!(p.model.params, DdrParams::thesis());
        let d = NmpcConfig::default();
        assert_eq!(p.config.weights.c_d, d.weights.c_d);
        assert_eq!(p.config.omega_max_radps, d.omega_max_radps);
        assert_eq!(p.target.to_array(), [1.0, 0.5, 0.3, 0.2, 0.1]);
        assert!(p.warm_start.is_none());
    }

    #[test]
    fn partial_overrides_merge_over_defaults() {
        let text = with_params(
            r#"{"nmpc": {"weights": {"c_d": 7.0}, "omega_max_radps": 5.0},
                "ddr": {"wheel_radius_m": 0.05, "left": {"kp": 0.3}}}"#,
        );
        let p = Instance::from_json(&text).unwrap().resolve().unwrap();
        let d = NmpcConfig::default();
        assert_eq!(p.config.weights.c_d, 7.0);
        assert_eq!(p.config.weights.c_theta, d.weights.c_theta);
        assert_eq!(p.config.omega_max_radps, 5.0);
        assert_eq!(p.model.params.wheel_radius_m, 0.05);
        assert_eq!(p.model.params.left.kp, 0.3);
        assert_eq!(p.model.params.left.ki, DdrParams::thesis().left.ki);
        assert_eq!(p.model.params.right, DdrParams::thesis().right);
    }

    #[test]
    fn resolved_instance_round_trips() {
        let text = with_params(r#"{"nmpc": {"weights": {"c_theta": 3.0}}}"#);
        let p = Instance::from_json(&text).unwrap().resolve().unwrap();
        let full = p.to_resolved_instance().unwrap();
        let again = Instance::from_json(&serde_json::to_string(&full).unwrap())
            .unwrap()
            .resolve()
            .unwrap();
        assert_eq!(again.config.weights.c_theta, 3.0);
        assert_eq!(again.model.params, p.model.params);
        assert_eq!(again.state, p.state);
    }

    #[test]
    fn bad_files_are_rejected_with_the_reason() {
        let cases: Vec<(String, &str)> = vec![
            (MINIMAL.replace("\"horizon\"", "\"horizn\""), "horizn"),
            (MINIMAL.replace("[0,0,0,0,0,0,0,0,0]", "[0,0,0]"), "state"),
            (MINIMAL.replace("0.04", "-0.04"), "ts_s"),
            (MINIMAL.replace("10,", "0,"), "horizon"),
            (MINIMAL.replace("10,", "100000,"), "horizon"),
            (with_params(r#"{"nmpc": {"weights": {"c_x": 1.0}}}"#), "c_x"),
            (
                with_params(r#"{"ddr": {"wheel_radius": 0.05}}"#),
                "wheel_radius",
            ),
            (
                with_params(r#"{"ddr": {"wheel_radius_m": -1.0}}"#),
                "params.ddr",
            ),
            (with_params(r#"{"gains": {}}"#), "gains"),
            (with_params(r#"{"nmpc": {"ts_s": 0.05}}"#), "conflicts"),
            (
                MINIMAL.replace("0.1]}", "0.1], \"warm_start\": [1, 2, 3]}"),
                "warm_start",
            ),
            ("{".to_string(), "EOF"),
        ];
        for (text, needle) in cases {
            let err = Instance::from_json(&text).and_then(|i| i.resolve().map(|_| ()));
            let msg = format!("{:#}", err.expect_err(&text));
            assert!(msg.contains(needle), "{text}\n -> {msg} (wanted {needle})");
        }
    }
}
