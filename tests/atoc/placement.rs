//! Placement follows the measured link (issue 10, part 2): on the `slow-sbc` processor, where
//! the N = 100 solve no longer fits half a period onboard, the allocator sends large horizons
//! to the compute node while the link is fast and keeps them onboard once its measured round
//! trip rises (lockstep, modeled timing with an injected link delay); a late reply falls back
//! onboard at a horizon that fits.

use atoc::run::{ChaseArgs, RunArgs, resolve_config};
use atoc_agent::{CpuProfile, LinkDelay};
use atoc_protocol::WireFormat;

/// Share of the decisions sent to a node over whole seconds `[from, to)`.
fn remote_share(by_second: &[[u64; 2]], from: usize, to: usize) -> f64 {
    let (n, r) = by_second[from..to.min(by_second.len())]
        .iter()
        .fold((0, 0), |(n, r), [d, x]| (n + d, r + x));
    assert!(n > 0, "no decisions in [{from}, {to}) s");
    r as f64 / n as f64
}

#[test]
fn large_horizons_go_to_the_node_on_a_fast_link_and_come_back_when_it_slows() {
    let _one_at_a_time = crate::common::procs::serial();
    let rise_s = 8.0;
    for (scenario, seed) in [("thesis", 3), ("figure_eight", 11)] {
        let mut cfg = resolve_config(&RunArgs {
            chase: ChaseArgs {
                scenario: Some(scenario.into()),
                duration_s: Some(16.0),
                seed: Some(seed),
                modeled_timing: true,
                cpu_profile: Some(CpuProfile::SlowSbc),
                ..ChaseArgs::default()
            },
            ..RunArgs::default()
        })
        .unwrap();
        // 30 ms more per round trip: every remote solve is then over the 20 ms budget.
        cfg.agent.link_delay = LinkDelay {
            schedule: vec![[rise_s, 0.03]],
        };
        // Audited, so that each period is scored as the core ran it.
        cfg.agent.policy.allocator.audit = true;
        let (cfg_ts_s, probe_s) = (cfg.agent.ts_s, cfg.agent.remote_probe_s);
        let s = crate::run::chase(cfg, WireFormat::Postcard);
        let a = s.agents[0].allocator.as_ref().expect("the allocator ran");
        let fast = remote_share(&a.remote_by_second, 1, 8);
        // From 2 s after the rise: the first late reply set the link estimate past the
        // budget; what goes to the node then is the probe, at most one per remote_probe_s.
        let slow = remote_share(&a.remote_by_second, 10, 16);
        let probe_share = cfg_ts_s / probe_s;
        eprintln!("{scenario}: remote share {fast:.3} on the fast link, {slow:.3} after the rise");
        assert!(fast >= 0.15, "{scenario}: fast link, remote share {fast}");
        assert!(
            slow <= 1.05 * probe_share,
            "{scenario}: slow link, remote share {slow}: more than the probes ({probe_share})"
        );
        // Small horizons stayed onboard, and the node did solve.
        let small = a
            .remote_choices
            .get(&atoc_protocol::Horizon::new(10).unwrap());
        assert!(
            small.is_none_or(|&n| n == 0),
            "{scenario}: N = 10 went remote"
        );
        assert!(s.remote_solves > 0, "{scenario}: no remote solve used");
        // The late replies fell back onboard at a horizon that fits what they left (here
        // N = 100 takes longer than a period onboard), and no command was late.
        let r = &s.agents[0];
        assert!(
            r.fallbacks.late > 0,
            "{scenario}: no late reply after the rise"
        );
        assert!(
            r.fallback_shortened > 0,
            "{scenario}: {} late replies, no fallback at a shorter N",
            r.fallbacks.late
        );
        assert_eq!(r.missed_deadlines, 0, "{scenario}");
        // The audit priced every one of those fallbacks as the fallback it was (the late
        // request's wait, the onboard solve, c_ext), not as the remote solve that was planned.
        let au = a.audit.as_ref().expect("audited");
        assert_eq!(au.solver_errors, 0, "{scenario}");
        assert_eq!(au.steps, a.decisions, "{scenario}: every decision scored");
        let fb = &r.fallbacks;
        let requested =
            fb.no_reply + fb.busy + fb.rejected + fb.late + fb.bad_reply + fb.query_error;
        assert_eq!(au.scored_fallbacks, requested, "{scenario}");
        assert_eq!(au.scored_held, 0, "{scenario}");
    }
}
