//! The problem fingerprint: equal problems agree, any change of the problem changes it, and
//! what is not the problem (horizon cap, time budget) does not.

use atoc_control::DdrParams;
use atoc_nmpc::NmpcConfig;
use atoc_nmpc::config::HessianMode;

#[test]
fn the_fingerprint_follows_the_problem_and_only_the_problem() {
    let ddr = DdrParams::thesis();
    let base = NmpcConfig::default();
    let f0 = base.problem_fingerprint(&ddr);
    assert_eq!(
        f0,
        NmpcConfig::default().problem_fingerprint(&DdrParams::thesis())
    );

    let changes: Vec<(&str, NmpcConfig, DdrParams)> = vec![
        (
            "r_right",
            NmpcConfig {
                weights: atoc_nmpc::NmpcWeights {
                    r_right: 0.1,
                    ..base.weights
                },
                ..base
            },
            ddr,
        ),
        (
            "c_d",
            NmpcConfig {
                weights: atoc_nmpc::NmpcWeights {
                    c_d: base.weights.c_d * (1.0 + 1e-15),
                    ..base.weights
                },
                ..base
            },
            ddr,
        ),
        (
            "omega_max",
            NmpcConfig {
                omega_max_radps: base.omega_max_radps - 1.0,
                ..base
            },
            ddr,
        ),
        (
            "omega_min",
            NmpcConfig {
                omega_min_radps: base.omega_min_radps + 1.0,
                ..base
            },
            ddr,
        ),
        ("ts_s", NmpcConfig { ts_s: 0.05, ..base }, ddr),
        (
            "max_iterations",
            NmpcConfig {
                max_iterations: base.max_iterations + 1,
                ..base
            },
            ddr,
        ),
        (
            "tolerance",
            NmpcConfig {
                tolerance: base.tolerance * 2.0,
                ..base
            },
            ddr,
        ),
        (
            "hessian",
            NmpcConfig {
                hessian: HessianMode::GaussNewton,
                ..base
            },
            ddr,
        ),
        (
            "wheel radius",
            base,
            DdrParams {
                wheel_radius_m: ddr.wheel_radius_m * 1.01,
                ..ddr
            },
        ),
    ];
    let mut seen = vec![f0];
    for (what, cfg, model) in changes {
        let f = cfg.problem_fingerprint(&model);
        assert!(!seen.contains(&f), "{what} did not change the fingerprint");
        seen.push(f);
    }

    let capacity = NmpcConfig {
        max_horizon: 17,
        max_time_s: Some(0.003),
        ..base
    };
    assert_eq!(
        capacity.problem_fingerprint(&ddr),
        f0,
        "capacity is not the problem"
    );
}
