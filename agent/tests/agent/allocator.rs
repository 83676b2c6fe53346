//! The GP allocator as the agent's policy: its choice is eq. 7.2.1 on the bank's predictions,
//! external choices go to a node only when one is live, a model for another agent is refused,
//! bad features fall back, and the audit's oracle is the argmin of the actual costs.

use atoc_agent::config::{AllocatorApply, PolicyKind, TimingMode};
use atoc_agent::policy::{Outcome, Placed, Ran};
use atoc_agent::{AgentConfig, AllocatorPolicy, DelayEstimator, Features, PlacementMode, Policy};
use atoc_agent::{ConfigError, PolicyContext};
use atoc_allocator::features::FeatureSet;
use atoc_allocator::fit::fit_bank;
use atoc_allocator::generate::GeneratorConfig;
use atoc_allocator::model_file::{AllocatorModel, ModelMeta};
use atoc_allocator::select::{Candidate, select};
use atoc_allocator::{Dataset, DatasetMeta, Generator, Sample, Split};
use atoc_control::{DdrModel, DdrState};
use atoc_gp::{FitConfig, GpConfig, Solver};
use atoc_nmpc::{NmpcSolver, NoClock, TargetState, WarmStart};
use atoc_protocol::Horizon;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const HORIZONS: [u16; 3] = [5, 10, 20];

/// Outputs a smooth function of the features; the time grows with N.
fn truth(h: u16, x: &[f64; 6]) -> [f64; 3] {
    let k = f64::from(h) / 10.0;
    [
        (x[2] + 2.0 * k * x[5]).clamp(-10.0, 10.0),
        (x[3] - 2.0 * k * x[5]).clamp(-10.0, 10.0),
        1e-4 * f64::from(h) * (1.0 + x[0]),
    ]
}

fn model(cfg: &AgentConfig) -> AllocatorModel {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut samples = Vec::new();
    for &h in &HORIZONS {
        for i in 0..150u32 {
            let features = [
                rng.random_range(0.0..0.5),
                rng.random_range(0.0..1.0),
                rng.random_range(-8.0..8.0),
                rng.random_range(-8.0..8.0),
                rng.random_range(-0.2..0.2),
                rng.random_range(-1.0..1.0),
            ];
            let y = truth(h, &features);
            samples.push(Sample {
                group: i,
                generator: Generator::Random,
                split: if i % 10 == 0 {
                    Split::Validation
                } else {
                    Split::Train
                },
                horizon: h,
                step: 0,
                state: [0.0; 9],
                target: [0.0; 5],
                features,
                omega_dr_radps: y[0],
                omega_dl_radps: y[1],
                solve_time_s: y[2],
                iterations: 3,
                converged: true,
            });
        }
    }
    let ds = Dataset {
        meta: DatasetMeta::new(
            GeneratorConfig {
                horizons: HORIZONS.to_vec(),
                ..GeneratorConfig::default()
            },
            cfg.nmpc,
            cfg.ddr,
            cfg.cpu_factor,
        ),
        samples,
    };
    let gp = GpConfig {
        fit: FitConfig {
            subset_size: 100,
            restarts: 1,
            screen_size: 50,
            max_iter: 30,
            ..FitConfig::default()
        },
        solver: Solver::Cholesky,
        ..GpConfig::default()
    };
    let fitted = fit_bank(&ds, FeatureSet::Thesis, &gp, 2, &NoClock).unwrap();
    AllocatorModel::new(
        ModelMeta::for_dataset(&ds, FeatureSet::Thesis, "test"),
        fitted.bank,
    )
    .unwrap()
}

fn agent_config() -> AgentConfig {
    let mut cfg = AgentConfig::default();
    cfg.policy.kind = PolicyKind::Allocator;
    cfg.timing = TimingMode::Modeled;
    cfg
}

/// Random agent/target pairs near each other.
fn situations(n: usize) -> Vec<(DdrState, TargetState)> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    (0..n)
        .map(|_| {
            let mut x = DdrState::zeros();
            x[0] = rng.random_range(-0.3..0.3);
            x[1] = rng.random_range(-0.3..0.3);
            x[2] = rng.random_range(-3.0..3.0);
            x[4] = rng.random_range(-6.0..6.0);
            x[7] = rng.random_range(-6.0..6.0);
            let t = TargetState {
                x_m: 0.0,
                y_m: 0.0,
                theta_rad: rng.random_range(-3.0..3.0),
                v_mps: rng.random_range(-0.2..0.2),
                omega_radps: rng.random_range(-1.0..1.0),
            };
            (x, t)
        })
        .collect()
}

fn decide(
    p: &mut dyn Policy,
    cfg: &AgentConfig,
    x: &DdrState,
    t: &TargetState,
    live_nodes: usize,
) -> atoc_agent::Choice {
    let delays = DelayEstimator::new(cfg);
    let ctx = PolicyContext {
        step: 0,
        stamp_ns: 0,
        agent: x,
        target: t,
        features: Features::new(x, t),
        live_nodes,
        delays: &delays,
        ts_s: cfg.ts_s,
        held: None,
    };
    let choice = p.decide(&ctx);
    settle_as_planned(p, &choice);
    choice
}

/// Tells the policy its choice ran as it planned it (the core's part, for the audit).
fn settle_as_planned(p: &mut dyn Policy, choice: &atoc_agent::Choice) {
    let placed = if choice.placement.is_remote() {
        Placed::Node
    } else {
        Placed::Onboard
    };
    p.settle(&Outcome {
        horizon: choice.horizon,
        ran: Ran::Solved(placed),
    });
}

#[test]
fn the_choice_is_eq_7_2_1_on_the_predictions() {
    let cfg = agent_config();
    let m = model(&cfg);
    let mut policy = AllocatorPolicy::new(m.clone(), &cfg).unwrap();
    let mut weights = cfg.policy.allocator.weights.clone();
    // τ from the model: its mean N_max training time.
    let tau = m.mean_solve_time_s(20).unwrap();
    weights.time_scale_s = tau;
    let mut predictor = m.predictor();
    let mut cands: Vec<Candidate> = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for (x, t) in situations(60) {
        let choice = decide(&mut policy, &cfg, &x, &t, 0);
        predictor
            .predict(&m, &Features::new(&x, &t).gp_input(), &mut cands)
            .unwrap();
        let sel = select(&cands, &weights, false).unwrap();
        assert_eq!(choice.horizon.get(), cands[sel.index].horizon);
        assert_eq!(choice.placement, PlacementMode::Onboard);
        assert_eq!(choice.predicted_time_s, Some(cands[sel.index].time_s));
        assert_eq!(choice.predictions.len(), HORIZONS.len());
        for ((p, c), cost) in choice.predictions.iter().zip(&cands).zip(&sel.costs) {
            assert_eq!(p.horizon.get(), c.horizon);
            assert_eq!(p.omega_dr_radps, c.u_radps[0]);
            assert_eq!(p.cost, *cost);
        }
        seen.insert(choice.horizon);
    }
    // The situations are varied enough that the trade-off is not one-sided.
    assert!(seen.len() >= 2, "always {seen:?}");
    let r = policy.allocator_report().unwrap();
    assert_eq!(r.decisions, 60);
    assert_eq!(r.choices.values().sum::<u64>(), 60);
    assert!(r.audit.is_none());
}

#[test]
fn external_choices_go_to_a_node_only_when_one_is_live() {
    let mut cfg = agent_config();
    // Every predicted time is external, and the input term dominates: N_max is chosen.
    cfg.policy.allocator.weights.t_ext_s = 1e-12;
    let mut policy = AllocatorPolicy::new(model(&cfg), &cfg).unwrap();
    let (x, t) = situations(1)[0];
    let remote = decide(&mut policy, &cfg, &x, &t, 2);
    assert_eq!(remote.placement, PlacementMode::RemoteWithFallback);
    let alone = decide(&mut policy, &cfg, &x, &t, 0);
    assert_eq!(alone.placement, PlacementMode::Onboard);
    assert_eq!(policy.allocator_report().unwrap().external_choices, 2);
}

#[test]
fn a_model_for_another_agent_is_refused() {
    let cfg = agent_config();
    let m = model(&cfg);
    let mut other = cfg.clone();
    other.cpu_factor = 4.0;
    let err = AllocatorPolicy::new(m.clone(), &other).err().unwrap();
    assert!(matches!(&err, ConfigError::Invalid { reason, .. } if reason.contains("cpu_factor")));
    let mut other = cfg.clone();
    other.nmpc.weights.c_d *= 2.0;
    assert!(AllocatorPolicy::new(m.clone(), &other).is_err());
    let mut other = cfg.clone();
    other.nmpc.max_horizon = 10;
    assert!(AllocatorPolicy::new(m, &other).is_err());
    let mut missing = cfg.clone();
    missing.policy.allocator.model = "/nonexistent/model.json".into();
    let err = AllocatorPolicy::from_config(&missing).err().unwrap();
    assert!(err.to_string().contains("atoc train"), "{err}");
}

#[test]
fn non_finite_features_fall_back_and_are_counted() {
    let cfg = agent_config();
    let mut policy = AllocatorPolicy::new(model(&cfg), &cfg).unwrap();
    let (x, mut t) = situations(1)[0];
    t.v_mps = f64::NAN;
    let c = decide(&mut policy, &cfg, &x, &t, 1);
    assert_eq!(c.horizon.steps(), cfg.policy.horizon);
    assert_eq!(c.placement, PlacementMode::Onboard);
    assert!(c.predictions.is_empty());
    assert_eq!(policy.allocator_report().unwrap().prediction_failures, 1);
}

#[test]
fn the_oracle_is_the_argmin_of_the_actual_costs() {
    let mut cfg = agent_config();
    cfg.policy.allocator.apply = AllocatorApply::Oracle;
    let m = model(&cfg);
    let mut policy = AllocatorPolicy::new(m.clone(), &cfg).unwrap();
    let mut weights = cfg.policy.allocator.weights.clone();
    weights.time_scale_s = m.mean_solve_time_s(20).unwrap();
    let (x, t) = situations(1)[0];
    let choice = decide(&mut policy, &cfg, &x, &t, 0);
    // Independently: cold solves (the audit's first step), modeled times × cpu_factor.
    let mut solver = NmpcSolver::new(DdrModel::new(cfg.ddr).unwrap(), cfg.nmpc).unwrap();
    let actual: Vec<Candidate> = HORIZONS
        .iter()
        .map(|&h| {
            let s = solver
                .solve(&x, &t, usize::from(h), WarmStart::Cold, &NoClock)
                .unwrap();
            Candidate::onboard(
                h,
                s.first_input(),
                cfg.cpu_factor
                    * cfg
                        .modeled
                        .solve_s(Horizon::new(h).unwrap(), s.status.iterations),
            )
        })
        .collect();
    let best = select(&actual, &weights, false).unwrap();
    assert_eq!(choice.horizon.get(), actual[best.index].horizon);
    let audit = policy.allocator_report().unwrap().audit.unwrap();
    assert!(audit.applied_oracle);
    assert_eq!(audit.steps, 1);
    assert_eq!(audit.cost_oracle, best.costs[best.index]);
    // The oracle minimizes the actual cost: no choice beats it.
    assert!(audit.cost_allocator >= audit.cost_oracle);
    assert!(audit.regret_fraction >= 0.0);
    // Always choosing one horizon: that horizon's actual cost against the oracle's.
    let o = best.costs[best.index];
    assert_eq!(audit.constant_regret.len(), HORIZONS.len());
    for (i, &h) in HORIZONS.iter().enumerate() {
        let r = audit.constant_regret[&Horizon::new(h).unwrap()];
        assert!((r - (best.costs[i] - o) / o).abs() <= 1e-12, "N = {h}: {r}");
        assert_eq!(r == 0.0, i == best.index);
    }
}

/// The oracle's actual values are those of choosing each horizon now: a solve from the plan
/// the agent holds, re-timed to this period (as the agent's own solve starts).
#[test]
fn the_oracle_solves_every_candidate_from_the_held_plan() {
    let mut cfg = agent_config();
    cfg.policy.allocator.apply = AllocatorApply::Oracle;
    let m = model(&cfg);
    let mut weights = cfg.policy.allocator.weights.clone();
    weights.time_scale_s = m.mean_solve_time_s(20).unwrap();
    let ts_ns = atoc_control::time::s_to_ns(cfg.ts_s);
    let mut solver = NmpcSolver::new(DdrModel::new(cfg.ddr).unwrap(), cfg.nmpc).unwrap();
    let actual = |solver: &mut NmpcSolver,
                  x: &DdrState,
                  t: &TargetState,
                  warm: &dyn Fn(u16) -> Option<Vec<f64>>| {
        HORIZONS
            .iter()
            .map(|&h| {
                let w = warm(h);
                let start = w.as_deref().map_or(WarmStart::Cold, WarmStart::Sequence);
                let s = solver.solve(x, t, usize::from(h), start, &NoClock).unwrap();
                Candidate::onboard(
                    h,
                    s.first_input(),
                    cfg.cpu_factor
                        * cfg
                            .modeled
                            .solve_s(Horizon::new(h).unwrap(), s.status.iterations),
                )
            })
            .collect::<Vec<_>>()
    };
    let mut differs_from_cold = 0;
    for (k, (x, t)) in situations(6).into_iter().enumerate() {
        // A plan made one period earlier that turns hard one way (shorter than N = 20, so
        // the re-timed warm start also repeats its last element).
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        let held = atoc_agent::core::Sequence::new(
            (0..12)
                .flat_map(|j| [sign * (8.0 - j as f64), -sign * 6.0])
                .collect(),
            0,
        );
        let stamp_ns = ts_ns;
        let mut policy = AllocatorPolicy::new(m.clone(), &cfg).unwrap();
        let delays = DelayEstimator::new(&cfg);
        let choice = policy.decide(&PolicyContext {
            step: 1,
            stamp_ns,
            agent: &x,
            target: &t,
            features: Features::new(&x, &t),
            live_nodes: 0,
            delays: &delays,
            ts_s: cfg.ts_s,
            held: Some(&held),
        });
        settle_as_planned(&mut policy, &choice);
        let from_held = actual(&mut solver, &x, &t, &|h| {
            held.warm_start(stamp_ns, ts_ns, Horizon::new(h).unwrap())
        });
        let best = select(&from_held, &weights, false).unwrap();
        assert_eq!(choice.horizon.get(), from_held[best.index].horizon);
        let audit = policy.allocator_report().unwrap().audit.unwrap();
        assert_eq!(audit.cost_oracle, best.costs[best.index], "situation {k}");
        let cold = actual(&mut solver, &x, &t, &|_| None);
        let cold_best = select(&cold, &weights, false).unwrap();
        differs_from_cold += usize::from(cold_best.costs[cold_best.index] != audit.cost_oracle);
    }
    // The held plan matters: cold solves would have scored differently.
    assert!(differs_from_cold > 0);
}

#[test]
fn placement_follows_the_measured_link_and_probes_it_again() {
    let mut cfg = agent_config();
    // A processor 10× slower than the node; N = 20 (≈ 2–3 ms onboard) does not fit the 1.5 ms
    // budget onboard, N = 10 (≈ 1–1.3 ms) does; an offload costs c_ext = 5.
    cfg.cpu_factor = 10.0;
    cfg.policy.allocator.weights.t_ext_s = 1.5e-3;
    cfg.policy.allocator.weights.c_ext = 5.0;
    let mut policy = AllocatorPolicy::new(model(&cfg), &cfg).unwrap();
    // ω_t = 0.8 rad/s: the horizons' inputs differ by 1.6 rad/s per 10 steps, so N = 20's
    // input is worth far more than c_ext.
    let x = DdrState::zeros();
    let t = TargetState {
        x_m: 0.1,
        y_m: 0.0,
        theta_rad: 0.0,
        v_mps: 0.1,
        omega_radps: 0.8,
    };
    let node = atoc_protocol::Id::new("node0").unwrap();
    let mut delays = DelayEstimator::new(&cfg);
    delays.set_live(std::slice::from_ref(&node));
    let at = |p: &mut AllocatorPolicy, d: &DelayEstimator, stamp_s: f64| {
        p.decide(&PolicyContext {
            step: 0,
            stamp_ns: (stamp_s * 1e9) as u64,
            agent: &x,
            target: &t,
            features: Features::new(&x, &t),
            live_nodes: 1,
            delays: d,
            ts_s: cfg.ts_s,
            held: None,
        })
    };
    // A fast link (0.1 ms): N = 20 on the node.
    delays.record_link(&node, 1e-4);
    let fast = at(&mut policy, &delays, 0.0);
    assert_eq!(fast.horizon.get(), 20);
    assert_eq!(fast.placement, PlacementMode::RemoteWithFallback);
    assert!(!fast.probe, "priced at the measured link");
    // The link slows to 10 ms (measured): nothing remote fits; the best onboard horizon.
    for _ in 0..30 {
        delays.record_link(&node, 0.01);
    }
    let slow = at(&mut policy, &delays, 0.5);
    assert_eq!(slow.placement, PlacementMode::Onboard);
    assert_eq!(slow.horizon.get(), 10);
    // A second after the last remote choice, one probe is priced at the modeled transport.
    let probe = at(&mut policy, &delays, 1.2);
    assert_eq!(probe.placement, PlacementMode::RemoteWithFallback);
    assert!(probe.probe, "marked, so the core's gate lets it go");
    assert!(!slow.probe);
    let after = at(&mut policy, &delays, 1.24);
    assert_eq!(
        after.placement,
        PlacementMode::Onboard,
        "one probe, not a return"
    );
    // The probes' fast replies bring the estimate down to 1.4 ms: under the 1.5 ms budget by
    // itself, over it with the node's solve added. Nothing remote fits, and the estimate
    // moves only when a request goes out, so the probe still comes a second later.
    for _ in 0..30 {
        delays.record_link(&node, 1.4e-3);
    }
    assert!(delays.best_link_s().unwrap() < cfg.policy.allocator.weights.t_ext_s);
    let stale = at(&mut policy, &delays, 1.3);
    assert_eq!(stale.placement, PlacementMode::Onboard);
    let probe = at(&mut policy, &delays, 2.2);
    assert_eq!(probe.placement, PlacementMode::RemoteWithFallback);
    assert!(probe.probe && !stale.probe && !after.probe);
    let r = policy.allocator_report().unwrap();
    let twenty = Horizon::new(20).unwrap();
    assert_eq!(r.remote_choices.get(&twenty), Some(&3));
    assert_eq!(r.remote_by_second, vec![[2, 1], [3, 1], [1, 1]]);
}

/// The model's calibration enters the choice as `s · input term + b_i`, `calibrated = false`
/// ignores it, and the audit records the periods so that replaying them with the calibration
/// gives the choices the policy made.
#[test]
fn the_calibration_weighs_the_predicted_input_term() {
    use atoc_allocator::calibration::InputCalibration;
    let mut cfg = agent_config();
    cfg.policy.allocator.audit = true;
    let mut m = model(&cfg);
    let weights = {
        let mut w = cfg.policy.allocator.weights.clone();
        w.time_scale_s = m.mean_solve_time_s(20).unwrap();
        w
    };
    let cal = InputCalibration {
        input_scale: 0.3,
        input_offset: vec![4.0, -2.0, 0.0],
        fitted_on: "test".into(),
        time_floor_s: Vec::new(),
    };
    m.meta.calibration = Some(cal.clone());
    let mut calibrated = AllocatorPolicy::new(m.clone(), &cfg).unwrap();
    let mut raw_cfg = cfg.clone();
    raw_cfg.policy.allocator.calibrated = false;
    let mut raw = AllocatorPolicy::new(m.clone(), &raw_cfg).unwrap();
    let mut predictor = m.predictor();
    let mut cands: Vec<Candidate> = Vec::new();
    let (mut differ, mut chosen) = (0, Vec::new());
    for (x, t) in situations(60) {
        let c = decide(&mut calibrated, &cfg, &x, &t, 0);
        let r = decide(&mut raw, &raw_cfg, &x, &t, 0);
        predictor
            .predict(&m, &Features::new(&x, &t).gp_input(), &mut cands)
            .unwrap();
        assert_eq!(
            r.horizon.get(),
            cands[select(&cands, &weights, false).unwrap().index].horizon
        );
        for (k, &b) in cands.iter_mut().zip(&cal.input_offset) {
            k.input_scale = cal.input_scale;
            k.input_offset = b;
        }
        let sel = select(&cands, &weights, false).unwrap();
        assert_eq!(c.horizon.get(), cands[sel.index].horizon);
        differ += usize::from(c.horizon != r.horizon);
        chosen.push(sel.index);
    }
    assert!(differ > 0, "the calibration changed no choice");
    // The audit's record replays to the same choices: its regret with the calibration is
    // the regret the policy's own choices scored.
    let audit = calibrated.allocator_report().unwrap().audit.unwrap();
    assert_eq!(audit.calibration.len(), 60);
    let replayed = audit.calibration.regret(cal.input_scale, &cal.input_offset);
    assert!(
        (replayed - audit.regret_fraction).abs() <= 1e-9 * audit.regret_fraction.max(1.0),
        "replay {replayed} vs audit {}",
        audit.regret_fraction
    );
    // Time floors raise each predicted time to its horizon's floor, never lower it: a 1 s
    // floor on N = 20 makes it external, so with no live node it is never chosen.
    let policy_with = |floors: Vec<f64>| {
        let mut mm = m.clone();
        mm.meta.calibration = Some(InputCalibration {
            time_floor_s: floors,
            ..InputCalibration::identity(3)
        });
        AllocatorPolicy::new(mm, &cfg).unwrap()
    };
    let mut plain = policy_with(Vec::new());
    let mut fp = policy_with(vec![0.0, 0.0, 1.0]);
    let mut twenty = 0;
    for (x, t) in situations(60) {
        let p = decide(&mut plain, &cfg, &x, &t, 0);
        let c = decide(&mut fp, &cfg, &x, &t, 0);
        twenty += usize::from(p.horizon.get() == 20);
        assert_ne!(c.horizon.get(), 20);
        assert_eq!(c.predictions[2].time_s, 1.0);
        assert!(p.predictions[2].time_s < 1.0);
        for i in 0..2 {
            assert_eq!(c.predictions[i].time_s, p.predictions[i].time_s);
        }
    }
    assert!(twenty > 0, "N = 20 was never chosen without the floor");
    // An invalid calibration is refused when the model is made.
    let mut bad = m.meta.clone();
    bad.calibration = Some(InputCalibration {
        input_offset: vec![0.0; 2],
        ..cal
    });
    assert!(AllocatorModel::new(bad, m.bank.clone()).is_err());
}
