//! `atoc run` in-process: the embedded default parses, the chase works, and with modeled
//! compute times the same seed gives the same run.

use atoc::run::{ChaseArgs, DEFAULT_RUN_TOML, RunArgs, RunConfig, resolve_config, run_chase};
use atoc_protocol::WireFormat;

fn config(scenario: &str, duration_s: f64, seed: u64, modeled: bool) -> RunConfig {
    resolve_config(&RunArgs {
        chase: ChaseArgs {
            scenario: Some(scenario.into()),
            duration_s: Some(duration_s),
            seed: Some(seed),
            modeled_timing: modeled,
            ..ChaseArgs::default()
        },
        ..RunArgs::default()
    })
    .expect("config")
}

/// One in-process chase, under a timeout (shared by the scenario and placement tests).
pub(crate) fn chase(cfg: RunConfig, format: WireFormat) -> atoc::run::RunSummary {
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        tokio::time::timeout(std::time::Duration::from_secs(120), run_chase(cfg, format))
            .await
            .expect("the run finished in time")
            .expect("the run succeeded")
    })
}

#[test]
fn shipped_run_config_parses_and_is_the_default() {
    let _one_at_a_time = crate::common::procs::serial();
    let cfg = RunConfig::from_toml_str(DEFAULT_RUN_TOML).unwrap();
    assert_eq!(cfg.world_sim.world.scenario, "thesis");
    assert_eq!(cfg.agents().len(), 1);
    assert_eq!(cfg.agents()[0].robot, "ugv0");
    assert!(RunConfig::from_toml_str("no_such_field = 1").is_err());
}

#[test]
fn the_robot_chases_the_quadrotor() {
    let _one_at_a_time = crate::common::procs::serial();
    // Modeled solve times: a deadline count must not depend on how loaded the test machine is
    // (a debug build × cpu_factor 5 can miss Ts under load).
    let s = chase(config("hover_line", 15.0, 1, true), WireFormat::Postcard);
    assert_eq!(s.steps, 376, "15 s at Ts = 0.04 s");
    assert_eq!(s.missed_deadlines, 0);
    // One solve per period: onboard, or on the node when the allocator predicts an onboard
    // N = 100 past T_ext (a few periods on pi4).
    assert_eq!(
        s.onboard_solves + s.remote_solves,
        s.steps,
        "one solve per period"
    );
    assert!(s.onboard_solves > s.steps / 2, "pi4 solves mostly onboard");
    assert_eq!(s.rejected_messages, 0);
    assert!(
        s.position_error_rms_m < 0.05,
        "position error {} m",
        s.position_error_rms_m
    );
    // The first 15 s of hover_line move slowly, near the 0.1 m/s below which heading is not
    // scored: its heading RMS spreads over seeds (0–3: 0.28–0.42 rad with the calibrated
    // camera model, 0.26–0.87 with the idealised one); a chase that lost the target is > 1.
    assert!(
        s.heading_error_rms_rad < 0.5,
        "heading error {} rad",
        s.heading_error_rms_rad
    );
}

#[test]
fn the_chase_works_with_measured_solve_times() {
    let _one_at_a_time = crate::common::procs::serial();
    // The measured clock: whatever the machine's load, every period gets a command and the
    // robot keeps up (a missed deadline holds the previous sequence, it does not lose track).
    let s = chase(config("hover_line", 15.0, 1, false), WireFormat::Postcard);
    assert_eq!(s.steps, 376);
    assert_eq!(s.rejected_messages, 0);
    assert!(
        s.missed_deadlines < s.steps / 2,
        "{} missed",
        s.missed_deadlines
    );
    assert!(
        s.position_error_rms_m < 0.1,
        "position error {} m",
        s.position_error_rms_m
    );
}

#[test]
fn same_seed_same_run_in_lockstep_with_modeled_timing() {
    let _one_at_a_time = crate::common::procs::serial();
    let a = chase(config("figure_eight", 8.0, 7, true), WireFormat::Postcard);
    let b = chase(config("figure_eight", 8.0, 7, true), WireFormat::Json);
    assert_eq!(a.steps, b.steps);
    // Bit-identical scores: same truth, same camera noise, same solves, whatever the format.
    assert_eq!(a.scores, b.scores);
    let c = chase(config("figure_eight", 8.0, 8, true), WireFormat::Postcard);
    assert_ne!(
        a.scores, c.scores,
        "another seed gives another camera noise"
    );
}

/// One NMPC problem: the system file's `[system.nmpc]` (R = 0.1, not the library's 1e-3)
/// reaches the agent and the node alike, and every remote solve is accepted and solved.
#[test]
fn the_compute_node_solves_the_agents_problem() {
    let _one_at_a_time = crate::common::procs::serial();
    let raw = RunConfig::from_toml_str(DEFAULT_RUN_TOML).unwrap();
    assert_eq!(
        raw.compute_node.problem_fingerprint(),
        raw.agent.nmpc.problem_fingerprint(&raw.agent.ddr),
        "[system.nmpc] is both sides' problem"
    );
    assert_eq!(raw.agent.nmpc.weights.r_right, 0.1);
    assert_ne!(
        raw.agent.nmpc.problem_fingerprint(&raw.agent.ddr),
        atoc_nmpc::NmpcConfig::default().problem_fingerprint(&raw.agent.ddr),
        "the shipped problem is not the library default"
    );
    // Each service binary started without --config reads the same file.
    let (node, _): (atoc_compute_node::ComputeNodeConfig, _) =
        atoc_bus::system::load_service(None, "compute_node", atoc_bus::system::COMPUTE_NODE)
            .unwrap();
    let (agent, world): (atoc_agent::AgentConfig, _) =
        atoc_bus::system::load_service(None, "agent", atoc_bus::system::AGENT).unwrap();
    let (sim, _): (atoc_world_sim::WorldSimConfig, _) =
        atoc_bus::system::load_service(None, "world_sim", atoc_bus::system::WORLD_SIM).unwrap();
    assert_eq!(
        node.problem_fingerprint(),
        raw.compute_node.problem_fingerprint()
    );
    assert_eq!(agent, raw.agent);
    assert_eq!(sim, raw.world_sim);
    assert_eq!(agent.ts_s, sim.control_period_s);
    assert_eq!(world.as_deref(), Some(sim.world.world_id.as_str()));
    let cfg = raw.clone().with_one_problem();
    assert_eq!(
        cfg.compute_node.problem_fingerprint(),
        cfg.agent.nmpc.problem_fingerprint(&cfg.agent.ddr)
    );
    assert_eq!(
        cfg.compute_node.nmpc.max_horizon,
        raw.compute_node.nmpc.max_horizon
    );

    let mut cfg = config("hover_line", 4.0, 3, true);
    cfg.agent.policy.kind = atoc_agent::PolicyKind::Fixed;
    cfg.agent.policy.placement = atoc_agent::PlacementMode::RemoteWithFallback;
    let s = chase(cfg, WireFormat::Postcard);
    let pool = s.compute_node.pool.as_ref().expect("a pool report");
    assert_eq!(pool.problem_mismatch, 0);
    assert!(
        s.remote_solves > 0 && pool.solved >= s.remote_solves,
        "{s:?}"
    );
}

/// The example configs of the multi-process deployment describe one problem.
#[test]
fn the_example_agent_and_node_configs_agree_on_the_problem() {
    let _one_at_a_time = crate::common::procs::serial();
    let agent =
        atoc_agent::AgentConfig::from_toml_str(include_str!("../../deploy/config/agent.toml"))
            .unwrap();
    let node = atoc_compute_node::ComputeNodeConfig::from_toml_str(include_str!(
        "../../deploy/config/compute-node.toml"
    ))
    .unwrap();
    assert_eq!(
        agent.nmpc.problem_fingerprint(&agent.ddr),
        node.problem_fingerprint()
    );
}
