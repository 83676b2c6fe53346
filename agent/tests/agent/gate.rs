//! The remote gate: when the agent stops asking nodes and when it asks again.

use atoc_agent::AgentConfig;
use atoc_agent::core::{Gate, RemoteGate};

fn gate() -> RemoteGate {
    RemoteGate::new(&AgentConfig {
        remote_pause_after: 3,
        remote_probe_s: 1.0,
        ..AgentConfig::default()
    })
}

const S: u64 = 1_000_000_000;

#[test]
fn pauses_after_failures_probes_each_second_and_resumes_on_success() {
    let mut g = gate();
    for k in 0..3 {
        assert_eq!(g.check(k * S / 25, 0.001, 0.02, false), Gate::Open);
        g.record(false);
    }
    assert_eq!(g.check(S, 0.001, 0.02, false), Gate::Paused);

    assert_eq!(g.check(S + S / 2, 0.001, 0.02, false), Gate::Paused);
    assert_eq!(g.check(2 * S, 0.001, 0.02, false), Gate::Probe);
    g.record(false);
    assert_eq!(g.check(2 * S + 1, 0.001, 0.02, false), Gate::Paused);
    assert_eq!(g.check(3 * S, 0.001, 0.02, false), Gate::Probe);
    g.record(true);
    assert_eq!(g.check(3 * S + 1, 0.001, 0.02, false), Gate::Open);
}

#[test]
fn a_delay_estimate_past_the_deadline_pauses_too() {
    let mut g = gate();
    assert_eq!(g.check(0, 0.05, 0.02, false), Gate::Paused);
    assert_eq!(g.check(S, 0.05, 0.02, false), Gate::Probe);
    assert_eq!(g.check(S + 1, 0.01, 0.02, false), Gate::Open);
}

#[test]
fn two_failures_do_not_pause() {
    let mut g = gate();
    g.record(false);
    g.record(false);
    assert_eq!(g.check(0, 0.001, 0.02, false), Gate::Open);
    g.record(true);
    g.record(false);
    g.record(false);
    assert_eq!(g.check(1, 0.001, 0.02, false), Gate::Open);
}

/// A remote choice the policy made as a probe goes out while paused, whatever the gate's own
/// schedule said, and the gate's next probe is a probe period after it: one schedule.
#[test]
fn a_policy_probe_goes_out_while_paused_and_moves_the_next_probe() {
    let mut g = gate();
    for _ in 0..3 {
        g.record(false);
    }
    assert_eq!(g.check(S, 0.001, 0.02, false), Gate::Paused); // next probe at 2 S
    assert_eq!(g.check(S + S / 4, 0.001, 0.02, true), Gate::Probe);
    g.record(false);
    assert_eq!(g.check(2 * S, 0.001, 0.02, false), Gate::Paused);
    assert_eq!(g.check(2 * S + S / 4, 0.001, 0.02, false), Gate::Probe);
    // Open, a policy probe is just a remote choice.
    let mut open = gate();
    assert_eq!(open.check(0, 0.001, 0.02, true), Gate::Open);
}
