//! Algorithms 2 and 3 (the `generate` module); the CSV format is in `tests/allocator/csv.rs`.

use std::collections::{BTreeMap, HashSet};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use atoc_allocator::csv::write_csv;
use atoc_allocator::dataset::DATASET_VERSION;
use atoc_allocator::features::FeatureSet;
use atoc_allocator::generate::{GeneratorConfig, educated_point_index, generate, plan_groups};
use atoc_allocator::{AllocatorError, Dataset, DatasetMeta, Features, Generator, Sample, Split};
use atoc_control::ddr::idx;
use atoc_control::{DdrModel, DdrParams, DdrState, WheelInput, unicycle};
use atoc_nmpc::{NmpcConfig, NmpcSolver, NoClock, TargetState, WarmStart, shift_warm_start};

use crate::common::{TS_S, ctx, no_progress, small_cfg, trajectory, wall_clock};

fn without_times(ds: &Dataset) -> Vec<Sample> {
    ds.samples
        .iter()
        .map(|s| Sample {
            solve_time_s: 0.0,
            ..s.clone()
        })
        .collect()
}

#[test]
fn deterministic_across_runs_and_workers() {
    let traj = trajectory();
    let clock = wall_clock();
    let cfg = small_cfg();
    let a = generate(&cfg, &ctx(&traj, &clock, 1)).unwrap();
    let b = generate(&cfg, &ctx(&traj, &clock, 1)).unwrap();
    let c = generate(&cfg, &ctx(&traj, &clock, 3)).unwrap();
    assert_eq!(without_times(&a), without_times(&b));
    assert_eq!(without_times(&a), without_times(&c));
    assert_eq!(a.meta, c.meta);
    assert!(a.samples.iter().any(|s| s.solve_time_s > 0.0));
    // A different seed gives different data.
    let d = generate(&GeneratorConfig { seed: 8, ..cfg }, &ctx(&traj, &clock, 2)).unwrap();
    assert_ne!(without_times(&a), without_times(&d));
}

#[test]
fn meta_progress_and_cpu_factor() {
    let traj = trajectory();
    // A deterministic clock: every read advances 1 ms, so with one worker the reads (and
    // the measured times) repeat exactly from run to run.
    let ticks = AtomicU64::new(0);
    let clock = || ticks.fetch_add(1, Ordering::Relaxed) as f64 * 1e-3;
    let cfg = small_cfg();
    let done = AtomicU64::new(0);
    let progress = |n: u64| {
        done.fetch_add(n, Ordering::Relaxed);
    };
    let mut c = ctx(&traj, &clock, 1);
    c.progress = &progress;
    let a = generate(&cfg, &c).unwrap();
    assert_eq!(done.load(Ordering::Relaxed), cfg.total_solves());
    assert_eq!(cfg.total_solves(), 80);
    assert_eq!(a.meta.version, DATASET_VERSION);
    assert_eq!(a.meta.generator, cfg);
    assert_eq!(a.meta.nmpc, NmpcConfig::default());
    assert_eq!(a.meta.ddr, DdrParams::thesis());
    assert_eq!(a.meta.cpu_factor, 1.0);
    assert_eq!(a.meta.notes, "");

    ticks.store(0, Ordering::Relaxed);
    c.cpu_factor = 2.5;
    c.progress = &no_progress;
    let b = generate(&cfg, &c).unwrap();
    assert_eq!(b.meta.cpu_factor, 2.5);
    for (sa, sb) in a.samples.iter().zip(&b.samples) {
        assert!(sa.solve_time_s > 0.9e-3, "{}", sa.solve_time_s);
        assert_eq!(sb.solve_time_s, sa.solve_time_s * 2.5);
    }
}

#[test]
fn counts_groups_and_split() {
    let traj = trajectory();
    let clock = NoClock;
    // 37 per horizon, 30 % educated: 11 educated (points of 10 and 1), 26 random (episodes
    // of 10, 10 and 6).
    let cfg = GeneratorConfig {
        samples_per_horizon: 37,
        educated_fraction: 0.3,
        validation_fraction: 0.3,
        ..small_cfg()
    };
    assert_eq!(cfg.educated_samples(), 11);
    assert_eq!(cfg.random_samples(), 26);
    assert_eq!(cfg.random_episodes(), 3);
    assert_eq!(cfg.educated_points(), 2);
    let ds = generate(&cfg, &ctx(&traj, &clock, 2)).unwrap();
    assert_eq!(ds.horizons(), vec![5, 10]);
    let plan = plan_groups(&cfg).unwrap();
    assert_eq!(
        plan.iter().map(|p| p.0).collect::<Vec<_>>(),
        vec![10, 10, 6, 10, 1]
    );
    for &n in &cfg.horizons {
        let of_n: Vec<&Sample> = ds.samples.iter().filter(|s| s.horizon == n).collect();
        assert_eq!(of_n.len(), 37);
        let edu = of_n
            .iter()
            .filter(|s| s.generator == Generator::Educated)
            .count();
        assert_eq!(edu, 11);
        // Group sizes, ids and generators as planned.
        let mut per_group: BTreeMap<u32, (usize, Generator)> = BTreeMap::new();
        for s in &of_n {
            per_group.entry(s.group).or_insert((0, s.generator)).0 += 1;
        }
        let got: Vec<(u32, usize, Generator)> = per_group
            .iter()
            .map(|(&g, &(c, gen_))| (g, c, gen_))
            .collect();
        use Generator::{Educated, Random};
        assert_eq!(
            got,
            vec![
                (0, 10, Random),
                (1, 10, Random),
                (2, 6, Random),
                (3, 10, Educated),
                (4, 1, Educated)
            ]
        );
        // Steps 0.. within a group.
        for g in 0..5u32 {
            let steps: Vec<u32> = of_n
                .iter()
                .filter(|s| s.group == g)
                .map(|s| s.step)
                .collect();
            assert_eq!(steps, (0..steps.len() as u32).collect::<Vec<_>>());
        }
        // As planned, and within one group of the target round(37 · 0.3) = 11.
        let val = ds.select(n, Split::Validation).count();
        let planned: u32 = plan
            .iter()
            .filter(|p| p.1 == Split::Validation)
            .map(|p| p.0)
            .sum();
        assert_eq!(val, planned as usize);
        assert_eq!(cfg.validation_target(), 11);
        assert!((1..=21).contains(&val), "{val}");
        assert_eq!(ds.select(n, Split::Train).count(), 37 - val);
    }
    // Every group on one side only, the same as planned.
    let mut sides: BTreeMap<u32, HashSet<Split>> = BTreeMap::new();
    for s in &ds.samples {
        sides.entry(s.group).or_default().insert(s.split);
    }
    for (g, set) in sides {
        assert_eq!(set.len(), 1, "group {g}");
        assert_eq!(*set.iter().next().unwrap(), plan[g as usize].1);
    }
}

#[test]
fn split_hits_the_fraction() {
    // Thesis-size plan (no solves), half and half: 1336 is not reachable with groups of 10;
    // 1340 is.
    let def = GeneratorConfig {
        educated_fraction: 0.5,
        ..GeneratorConfig::default()
    };
    let plan = plan_groups(&def).unwrap();
    assert_eq!(plan.len(), 668 + 668);
    let val: u32 = plan
        .iter()
        .filter(|p| p.1 == Split::Validation)
        .map(|p| p.0)
        .sum();
    assert_eq!(def.validation_target(), 1336);
    assert_eq!(val, 1340);
    // Groups of 1 reach the target exactly.
    let ones = GeneratorConfig {
        samples_per_horizon: 13360,
        random: atoc_allocator::generate::RandomConfig {
            evolution_steps: 1,
            ..Default::default()
        },
        educated: atoc_allocator::generate::EducatedConfig {
            samples_per_point: 1,
            ..Default::default()
        },
        ..def.clone()
    };
    let val: u32 = plan_groups(&ones)
        .unwrap()
        .iter()
        .filter(|p| p.1 == Split::Validation)
        .map(|p| p.0)
        .sum();
    assert_eq!(val, 1336);
    // Both sides non-empty even when the target is below one group.
    let tiny = GeneratorConfig {
        samples_per_horizon: 20,
        validation_fraction: 0.01,
        ..def.clone()
    };
    let plan = plan_groups(&tiny).unwrap();
    assert_eq!(plan.len(), 2);
    assert_ne!(plan[0].1, plan[1].1);
    // Seeded: another seed draws other groups.
    let other = plan_groups(&GeneratorConfig {
        seed: 1,
        ..def.clone()
    })
    .unwrap();
    assert_ne!(other, plan_groups(&def).unwrap());
}

#[test]
fn features_bounds_and_random_starts() {
    let traj = trajectory();
    let clock = NoClock;
    let cfg = GeneratorConfig {
        samples_per_horizon: 100,
        ..small_cfg()
    };
    let nmpc = NmpcConfig::default();
    let ddr = DdrParams::thesis();
    let ds = generate(&cfg, &ctx(&traj, &clock, 2)).unwrap();
    let (lo, hi) = (nmpc.omega_min_radps, nmpc.omega_max_radps);
    for s in &ds.samples {
        let x = DdrState::from(s.state);
        let t = TargetState::from_array(s.target);
        assert_eq!(s.features, Features::new(&x, &t).gp_input());
        // A sample's inputs are those the agent computes from the same state and target.
        for set in [FeatureSet::Thesis, FeatureSet::BodyFrame] {
            assert_eq!(s.input(set), Features::new(&x, &t).input(set));
        }
        for u in [s.omega_dr_radps, s.omega_dl_radps] {
            assert!((lo..=hi).contains(&u), "{u}");
        }
        assert_eq!(s.solve_time_s, 0.0); // NoClock
        assert!(s.iterations <= nmpc.max_iterations);
    }
    assert!(ds.samples.iter().any(|s| s.converged));
    let starts: Vec<&Sample> = ds
        .samples
        .iter()
        .filter(|s| s.generator == Generator::Random && s.step == 0)
        .collect();
    assert_eq!(starts.len(), 5 * 2);
    let rc = &cfg.random;
    for s in &starts {
        let x = &s.state;
        assert!(x[idx::X].hypot(x[idx::Y]) <= rc.max_distance_m);
        assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&x[idx::THETA]));
        for w in [x[idx::OMEGA_R], x[idx::OMEGA_L]] {
            assert!((lo..=hi).contains(&w));
        }
        for e in [x[idx::E_R], x[idx::E_L]] {
            assert!(e.abs() <= rc.integral_max_rad);
        }
        assert_eq!(&s.target[..3], &[0.0, 0.0, 0.0]);
        let wt = unicycle::uni2ddr(
            s.target[3],
            s.target[4],
            ddr.wheel_radius_m,
            ddr.axle_length_m,
        );
        for w in [wt[0], wt[1]] {
            assert!(w.abs() <= rc.target_speed_fraction * hi + 1e-12, "{w}");
        }
    }
    // Algorithm 3: the same ξ solved at every horizon.
    for s in ds
        .samples
        .iter()
        .filter(|s| s.generator == Generator::Educated)
    {
        let twin = ds
            .samples
            .iter()
            .find(|t| t.group == s.group && t.step == s.step && t.horizon != s.horizon)
            .unwrap();
        assert_eq!(twin.state, s.state);
        assert_eq!(twin.target, s.target);
    }
    // The same start at every horizon.
    for g in 0..5 {
        let at: Vec<&&Sample> = starts.iter().filter(|s| s.group == g).collect();
        assert_eq!(at.len(), 2);
        assert_eq!(at[0].state, at[1].state);
        assert_eq!(at[0].target, at[1].target);
        assert_ne!(at[0].horizon, at[1].horizon);
    }
}

/// Closed form of the unicycle on its circle (or line), written independently of
/// `unicycle::exact_motion`.
fn unicycle_closed_form(t0: &[f64; 5], t_s: f64) -> [f64; 3] {
    let [x, y, th, v, w] = *t0;
    if w.abs() < 1e-6 {
        [x + v * t_s * th.cos(), y + v * t_s * th.sin(), th + w * t_s]
    } else {
        let r = v / w;
        let th1 = th + w * t_s;
        [
            x + r * (th1.sin() - th.sin()),
            y - r * (th1.cos() - th.cos()),
            th1,
        ]
    }
}

#[test]
fn random_episodes_follow_the_models() {
    let traj = trajectory();
    let clock = NoClock;
    let ds = generate(&small_cfg(), &ctx(&traj, &clock, 2)).unwrap();
    let model = DdrModel::new(DdrParams::thesis()).unwrap();
    let mut checked = 0;
    for pair in ds.samples.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if a.generator != Generator::Random || b.group != a.group || b.horizon != a.horizon {
            continue;
        }
        assert_eq!(b.step, a.step + 1);
        let next = model
            .step(
                &DdrState::from(a.state),
                &WheelInput::new(a.omega_dr_radps, a.omega_dl_radps),
                TS_S,
            )
            .unwrap();
        for (i, (n, s)) in next.iter().zip(&b.state).enumerate() {
            assert!((n - s).abs() <= 1e-12, "{i}: {n} vs {s}");
        }
        checked += 1;
    }
    assert_eq!(checked, 2 * 2 * 9);
    for s in ds
        .samples
        .iter()
        .filter(|s| s.generator == Generator::Random)
    {
        let start = ds
            .samples
            .iter()
            .find(|t| t.group == s.group && t.step == 0)
            .unwrap();
        let p = unicycle_closed_form(&start.target, TS_S * f64::from(s.step));
        let scale = 1.0 + (start.target[3] / start.target[4]).abs().min(1e6);
        for (i, (a, b)) in p.iter().zip(&s.target).enumerate() {
            assert!((a - b).abs() <= 1e-12 * scale, "{i}: {a} vs {b}");
        }
        assert_eq!(&s.target[3..], &start.target[3..]);
    }
}

#[test]
fn stored_inputs_are_real_solves() {
    let traj = trajectory();
    let clock = NoClock;
    let cfg = small_cfg();
    let ds = generate(&cfg, &ctx(&traj, &clock, 2)).unwrap();
    let nmpc = NmpcConfig::default();
    let model = DdrModel::new(DdrParams::thesis()).unwrap();
    let mut solver = NmpcSolver::new(model.clone(), nmpc).unwrap();
    // Algorithm 2: replay each episode at each horizon with a fresh solver and our own
    // evolution; states and inputs must match bit for bit.
    for &n in &cfg.horizons {
        let n_us = usize::from(n);
        for g in 0..2u32 {
            let ep: Vec<&Sample> = ds
                .samples
                .iter()
                .filter(|s| s.group == g && s.horizon == n)
                .collect();
            assert_eq!(ep.len(), 10);
            let mut x = DdrState::from(ep[0].state);
            let mut prev: Vec<f64> = Vec::new();
            for s in &ep {
                assert_eq!(<[f64; 9]>::from(x), s.state);
                let target = TargetState::from_array(s.target);
                let sol = if prev.is_empty() {
                    solver.solve(&x, &target, n_us, WarmStart::Cold, &NoClock)
                } else {
                    let mut w = vec![0.0; 2 * n_us];
                    shift_warm_start(&prev, &mut w);
                    solver.solve(&x, &target, n_us, WarmStart::Sequence(&w), &NoClock)
                }
                .unwrap();
                assert_eq!([s.omega_dr_radps, s.omega_dl_radps], sol.first_input());
                assert_eq!(s.iterations, sol.status.iterations);
                assert_eq!(
                    s.converged,
                    sol.status.exit == atoc_nmpc::ExitReason::Converged
                );
                x = model
                    .step(&x, &WheelInput::new(sol.inputs[0], sol.inputs[1]), TS_S)
                    .unwrap();
                prev = sol.inputs;
            }
        }
    }
    // Algorithm 3: from the constant target-keeping input.
    let ddr = DdrParams::thesis();
    for s in ds
        .samples
        .iter()
        .filter(|s| s.generator == Generator::Educated)
    {
        let target = TargetState::from_array(s.target);
        let w = unicycle::uni2ddr(
            target.v_mps,
            target.omega_radps,
            ddr.wheel_radius_m,
            ddr.axle_length_m,
        );
        let (wr, wl) = (w[0].clamp(-10.0, 10.0), w[1].clamp(-10.0, 10.0));
        let warm: Vec<f64> = (0..s.horizon).flat_map(|_| [wr, wl]).collect();
        let sol = solver
            .solve(
                &DdrState::from(s.state),
                &target,
                usize::from(s.horizon),
                WarmStart::Sequence(&warm),
                &NoClock,
            )
            .unwrap();
        assert_eq!([s.omega_dr_radps, s.omega_dl_radps], sol.first_input());
    }
    // Cold educated starts are cold solves.
    let cold_cfg = GeneratorConfig {
        educated: atoc_allocator::generate::EducatedConfig {
            warm_from_target: false,
            ..Default::default()
        },
        ..cfg
    };
    let cold = generate(&cold_cfg, &ctx(&traj, &clock, 1)).unwrap();
    for s in cold
        .samples
        .iter()
        .filter(|s| s.generator == Generator::Educated)
        .take(6)
    {
        let sol = solver
            .solve(
                &DdrState::from(s.state),
                &TargetState::from_array(s.target),
                usize::from(s.horizon),
                WarmStart::Cold,
                &NoClock,
            )
            .unwrap();
        assert_eq!([s.omega_dr_radps, s.omega_dl_radps], sol.first_input());
    }
}

#[test]
fn educated_spread_matches_table_7_1() {
    let traj = trajectory();
    let clock = NoClock;
    let cfg = GeneratorConfig {
        horizons: vec![1],
        samples_per_horizon: 4000,
        educated_fraction: 1.0,
        ..small_cfg()
    };
    let ds = generate(&cfg, &ctx(&traj, &clock, 4)).unwrap();
    assert!(
        ds.samples
            .iter()
            .all(|s| s.generator == Generator::Educated)
    );
    let ddr = DdrParams::thesis();
    let n_points = cfg.educated_points();
    assert_eq!(n_points, 400);
    let mut res: Vec<[f64; 9]> = Vec::new();
    for s in &ds.samples {
        // Each point sits at its evenly spread trajectory index.
        let p = s.group; // no random episodes: educated groups start at 0
        let t = traj[educated_point_index(p, n_points, traj.len())];
        assert_eq!(s.target, t.to_array());
        assert_eq!(
            educated_point_index(p, n_points, traj.len()),
            (p as usize * 50) / 400
        );
        let w = unicycle::uni2ddr(
            t.v_mps,
            t.omega_radps,
            ddr.wheel_radius_m,
            ddr.axle_length_m,
        );
        let nominal = [
            t.x_m,
            t.y_m,
            t.theta_rad,
            w[0] * ddr.right.friction / ddr.right.motor_constant,
            w[0],
            0.0,
            w[1] * ddr.left.friction / ddr.left.motor_constant,
            w[1],
            0.0,
        ];
        res.push(std::array::from_fn(|i| s.state[i] - nominal[i]));
    }
    let n = res.len() as f64;
    let var = cfg.educated.sigma.map(|s| s * s);
    for i in 0..9 {
        let mean = res.iter().map(|r| r[i]).sum::<f64>() / n;
        let v = res.iter().map(|r| (r[i] - mean).powi(2)).sum::<f64>() / (n - 1.0);
        // 5 standard errors: mean σ/√n, variance σ²·√(2/n).
        assert!(mean.abs() < 5.0 * (var[i] / n).sqrt(), "{i}: mean {mean}");
        assert!(
            (v - var[i]).abs() < 5.0 * var[i] * (2.0 / n).sqrt(),
            "{i}: variance {v} vs {}",
            var[i]
        );
    }
    // Components are independent (diagonal covariance): x–y correlation near 0.
    let cov = res.iter().map(|r| r[0] * r[1]).sum::<f64>() / n;
    assert!(cov.abs() < 5.0 * (var[0] * var[1] / n).sqrt(), "{cov}");
    // Zero variance gives exactly the nominal state.
    let exact = GeneratorConfig {
        samples_per_horizon: 20,
        educated: atoc_allocator::generate::EducatedConfig {
            sigma: [0.0; 9],
            ..Default::default()
        },
        ..cfg
    };
    let ds = generate(&exact, &ctx(&traj, &clock, 1)).unwrap();
    for s in &ds.samples {
        let t = TargetState::from_array(s.target);
        assert_eq!(
            s.state,
            atoc_allocator::generate::educated_nominal(&ddr, &t)
        );
        assert_eq!(s.state[idx::E_R], 0.0);
    }
}

#[test]
fn validate_rejects_bad_configs() {
    assert!(GeneratorConfig::default().validate().is_ok());
    type Edit = fn(&mut GeneratorConfig);
    let edits: [(&str, Edit); 20] = [
        ("no horizons", |c| c.horizons.clear()),
        ("horizon 0", |c| c.horizons = vec![0, 10]),
        ("horizon 201", |c| c.horizons = vec![201]),
        ("duplicate horizon", |c| c.horizons = vec![10, 30, 10]),
        ("no samples", |c| c.samples_per_horizon = 0),
        ("validation 0", |c| c.validation_fraction = 0.0),
        ("validation 1", |c| c.validation_fraction = 1.0),
        ("validation < 0", |c| c.validation_fraction = -0.1),
        ("validation NaN", |c| c.validation_fraction = f64::NAN),
        ("educated < 0", |c| c.educated_fraction = -0.1),
        ("educated > 1", |c| c.educated_fraction = 1.1),
        ("educated NaN", |c| c.educated_fraction = f64::NAN),
        ("steps", |c| c.random.evolution_steps = 0),
        ("distance", |c| c.random.max_distance_m = f64::INFINITY),
        ("speed fraction", |c| c.random.target_speed_fraction = 1.5),
        ("sigma", |c| c.random.current_sigma_a = -1.0),
        ("integral", |c| c.random.integral_max_rad = f64::NAN),
        ("per point", |c| c.educated.samples_per_point = 0),
        ("sigma", |c| c.educated.sigma[4] = -1e-3),
        ("target sigma", |c| c.educated.target_sigma[1] = f64::NAN),
    ];
    let bad = edits.map(|(what, edit)| {
        let mut c = GeneratorConfig::default();
        edit(&mut c);
        (what, c)
    });
    for (what, c) in bad {
        assert!(
            matches!(c.validate(), Err(AllocatorError::Invalid { .. })),
            "{what}"
        );
        assert!(plan_groups(&c).is_err(), "{what}");
    }
    // Edge values that are fine.
    let ok = GeneratorConfig {
        horizons: vec![1, 200],
        educated_fraction: 1.0,
        ..GeneratorConfig::default()
    };
    assert!(ok.validate().is_ok());
}

#[test]
fn bad_context_is_an_error() {
    let traj = trajectory();
    let clock = NoClock;
    let cfg = small_cfg();
    let mut c = ctx(&traj, &clock, 0);
    assert!(matches!(
        generate(&cfg, &c),
        Err(AllocatorError::Invalid {
            field: "workers",
            ..
        })
    ));
    c.workers = 1;
    c.cpu_factor = 0.0;
    assert!(matches!(
        generate(&cfg, &c),
        Err(AllocatorError::Invalid {
            field: "cpu_factor",
            ..
        })
    ));
    c.cpu_factor = 1.0;
    c.trajectory = &[];
    assert!(matches!(
        generate(&cfg, &c),
        Err(AllocatorError::Invalid {
            field: "trajectory",
            ..
        })
    ));
    // No educated samples: an empty trajectory is fine.
    let random_only = GeneratorConfig {
        educated_fraction: 0.0,
        samples_per_horizon: 10,
        ..cfg.clone()
    };
    assert_eq!(generate(&random_only, &c).unwrap().samples.len(), 20);
    let nan = [TargetState::from_array([0.0, f64::NAN, 0.0, 0.0, 0.0])];
    c.trajectory = &nan;
    assert!(matches!(
        generate(&cfg, &c),
        Err(AllocatorError::Invalid {
            field: "trajectory",
            ..
        })
    ));
    c.trajectory = &traj;
    c.nmpc.max_horizon = 8;
    assert!(matches!(generate(&cfg, &c), Err(AllocatorError::Nmpc(_))));
    c.nmpc = NmpcConfig::default();
    c.ddr.wheel_radius_m = -1.0;
    assert!(matches!(generate(&cfg, &c), Err(AllocatorError::Model(_))));
}

/// Solve rate at the thesis horizons (prints; no assertion on time). Run with
/// `--release --nocapture` for a figure.
#[test]
fn generation_rate() {
    let traj = trajectory();
    let clock = wall_clock();
    let workers = 1;
    let cfg = GeneratorConfig {
        samples_per_horizon: 40,
        ..GeneratorConfig::default()
    };
    let t0 = Instant::now();
    let ds = generate(&cfg, &ctx(&traj, &clock, workers)).unwrap();
    let wall_s = t0.elapsed().as_secs_f64();
    assert_eq!(ds.samples.len(), 160);
    let mut line = String::new();
    for &n in &cfg.horizons {
        let of_n: Vec<&Sample> = ds.samples.iter().filter(|s| s.horizon == n).collect();
        let mean_ms = of_n.iter().map(|s| s.solve_time_s).sum::<f64>() / of_n.len() as f64 * 1e3;
        let conv = of_n.iter().filter(|s| s.converged).count();
        line += &format!(
            " N={n}: {mean_ms:.3} ms/solve, {conv}/{} converged;",
            of_n.len()
        );
    }
    let per_sample_s = wall_s / ds.samples.len() as f64;
    let default_s = per_sample_s * GeneratorConfig::default().total_solves() as f64;
    println!(
        "generation: {} solves in {wall_s:.2} s ({:.0} solves/s, {workers} worker);{line} \
         default size (4 x 13360 solves) ~ {default_s:.0} s on one worker",
        ds.samples.len(),
        1.0 / per_sample_s
    );
}

/// The full default generation (4 × 13360 solves), timed: `cargo test --release -p
/// atoc-allocator --test dataset -- --ignored --nocapture default_size_generation`.
#[test]
#[ignore = "about a minute in release; prints the figure for the report"]
fn default_size_generation() {
    let traj = trajectory();
    let clock = wall_clock();
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cfg = GeneratorConfig::default();
    let t0 = Instant::now();
    let ds = generate(&cfg, &ctx(&traj, &clock, workers)).unwrap();
    let wall_s = t0.elapsed().as_secs_f64();
    assert_eq!(ds.samples.len() as u64, cfg.total_solves());
    let mut line = String::new();
    for &n in &cfg.horizons {
        let of_n: Vec<&Sample> = ds.samples.iter().filter(|s| s.horizon == n).collect();
        let mean_ms = of_n.iter().map(|s| s.solve_time_s).sum::<f64>() / of_n.len() as f64 * 1e3;
        let max_ms = of_n.iter().map(|s| s.solve_time_s).fold(0.0, f64::max) * 1e3;
        let conv = of_n.iter().filter(|s| s.converged).count();
        let val = ds.select(n, Split::Validation).count();
        line += &format!(
            "\n  N={n}: mean {mean_ms:.3} ms, max {max_ms:.1} ms, {conv}/{} converged, {val} validation",
            of_n.len()
        );
    }
    let mut buf = Vec::new();
    write_csv(&ds, &mut buf).unwrap();
    println!(
        "default generation: {} solves in {wall_s:.1} s on {workers} workers; CSV {} MB{line}",
        ds.samples.len(),
        buf.len() / 1_000_000
    );
}

fn closed_loop_cfg(target_sigma: [f64; 5]) -> GeneratorConfig {
    GeneratorConfig {
        educated_fraction: 1.0,
        samples_per_horizon: 30,
        educated: atoc_allocator::generate::EducatedConfig {
            samples_per_point: 6,
            closed_loop: true,
            target_sigma,
            ..Default::default()
        },
        ..small_cfg()
    }
}

#[test]
fn closed_loop_points_are_a_replayable_chase() {
    let traj = trajectory();
    let clock = NoClock;
    let cfg = closed_loop_cfg([0.0; 5]);
    let ds = generate(&cfg, &ctx(&traj, &clock, 2)).unwrap();
    let again = generate(&cfg, &ctx(&traj, &clock, 1)).unwrap();
    assert_eq!(without_times(&ds), without_times(&again));
    let model = DdrModel::new(DdrParams::thesis()).unwrap();
    let mut solver = NmpcSolver::new(model.clone(), NmpcConfig::default()).unwrap();
    let points = cfg.educated_points();
    assert_eq!(points, 5);
    for p in 0..points {
        let at = |h: u16| -> Vec<&Sample> {
            ds.samples
                .iter()
                .filter(|s| s.group == p && s.horizon == h)
                .collect()
        };
        let (a, b) = (at(5), at(10));
        assert_eq!((a.len(), b.len()), (6, 6));
        let ti = educated_point_index(p, points, traj.len());
        let mut prev: [Vec<f64>; 2] = Default::default();
        for j in 0..6 {
            let (sa, sb) = (a[j], b[j]);
            assert_eq!(sa.generator, Generator::ClosedLoop);
            // One robot: both horizons are solved at the same state and target.
            assert_eq!((sa.state, sa.target), (sb.state, sb.target));
            assert_eq!(sa.target, traj[ti + j].to_array(), "no target noise");
            let x = DdrState::from(sa.state);
            let target = TargetState::from_array(sa.target);
            let mut next = Vec::new();
            for (k, s) in [sa, sb].into_iter().enumerate() {
                let n = usize::from(s.horizon);
                let warm: Vec<f64> = if j == 0 {
                    // The first solve starts from the input that keeps pace with the target.
                    let ddr = DdrParams::thesis();
                    let w = unicycle::uni2ddr(
                        traj[ti].v_mps,
                        traj[ti].omega_radps,
                        ddr.wheel_radius_m,
                        ddr.axle_length_m,
                    );
                    (0..n)
                        .flat_map(|_| [w[0].clamp(-10.0, 10.0), w[1].clamp(-10.0, 10.0)])
                        .collect()
                } else {
                    let mut w = vec![0.0; 2 * n];
                    shift_warm_start(&prev[k], &mut w);
                    w
                };
                let sol = solver
                    .solve(&x, &target, n, WarmStart::Sequence(&warm), &NoClock)
                    .unwrap();
                assert_eq!([s.omega_dr_radps, s.omega_dl_radps], sol.first_input());
                next.push(
                    model
                        .step(&x, &WheelInput::new(sol.inputs[0], sol.inputs[1]), TS_S)
                        .unwrap(),
                );
                prev[k] = sol.inputs;
            }
            // The robot moved on with the first input of one of the two horizons.
            if j + 1 < 6 {
                let x1 = DdrState::from(a[j + 1].state);
                assert!(next.contains(&x1), "step {j} of point {p}");
            }
        }
    }
    // With target noise the solver sees a perturbed target, still the same for all horizons.
    let noisy = generate(
        &closed_loop_cfg([0.01, 0.01, 0.02, 0.02, 0.1]),
        &ctx(&traj, &clock, 2),
    )
    .unwrap();
    let first = noisy
        .samples
        .iter()
        .find(|s| s.group == 0 && s.step == 0)
        .unwrap();
    assert_ne!(first.target, traj[0].to_array());
    assert!(
        first
            .target
            .iter()
            .zip(traj[0].to_array())
            .all(|(a, b)| (a - b).abs() < 0.6)
    );
}

/// Samples of two horizons at the same (group, step); `state_x` sets the state so that a
/// pair can be made not to match.
fn paired(horizon: u16, group: u32, step: u32, state_x: f64, u: [f64; 2]) -> Sample {
    let mut state = [0.0; 9];
    state[0] = state_x;
    Sample {
        group,
        generator: Generator::ClosedLoop,
        split: Split::Train,
        horizon,
        step,
        state,
        target: [0.1, 0.2, 0.3, 0.4, 0.5],
        features: [0.0; 6],
        omega_dr_radps: u[0],
        omega_dl_radps: u[1],
        solve_time_s: 1e-3,
        iterations: 4,
        converged: true,
    }
}

#[test]
fn paired_targets_are_differences_to_n_max_of_the_same_state() {
    let samples = vec![
        paired(10, 0, 0, 0.0, [1.0, -2.0]),
        paired(10, 0, 1, 0.0, [3.0, 0.5]),
        // Same (group, step) as an N = 100 sample but another state: no pair, dropped.
        paired(10, 1, 0, 0.7, [9.0, 9.0]),
        // No N = 100 sample at (2, 0): dropped.
        paired(10, 2, 0, 0.0, [9.0, 9.0]),
        paired(100, 0, 0, 0.0, [0.5, 1.0]),
        paired(100, 0, 1, 0.0, [4.0, -1.5]),
        paired(100, 1, 0, 0.0, [2.0, 2.0]),
    ];
    let ds = Dataset {
        meta: DatasetMeta::new(
            GeneratorConfig::default(),
            NmpcConfig::default(),
            DdrParams::thesis(),
            1.0,
        ),
        samples,
    };
    let inputs = |d: &Dataset, h: u16| -> Vec<[f64; 2]> {
        d.samples
            .iter()
            .filter(|s| s.horizon == h)
            .map(|s| [s.omega_dr_radps, s.omega_dl_radps])
            .collect()
    };
    let diff = ds.with_difference_targets();
    assert_eq!(inputs(&diff, 10), [[0.5, -3.0], [-1.0, 2.0]]);
    assert_eq!(inputs(&diff, 100), inputs(&ds, 100), "N_max is unchanged");
    let sq = ds.with_squared_difference_targets();
    assert_eq!(inputs(&sq, 10), [[0.25, 9.0], [1.0, 4.0]]);
    assert_eq!(inputs(&sq, 100), inputs(&ds, 100));
    // Everything but the two outputs is the sample's own.
    for (a, b) in sq.samples.iter().zip(diff.samples.iter()) {
        assert_eq!(
            (a.group, a.step, a.state, a.solve_time_s),
            (b.group, b.step, b.state, b.solve_time_s)
        );
    }
}
