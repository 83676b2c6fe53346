//! The core tells the policy how each choice ran (`Policy::settle`), which is what the audit
//! prices: solved onboard, on a node, onboard after a request that gave nothing, or no fresh
//! solution at all.

use std::sync::{Arc, Mutex};

use atoc_agent::policy::{Choice, Outcome, Placed, Policy, PolicyContext, Ran};
use atoc_agent::{
    AgentConfig, AgentCore, DelayEstimator, FixedPolicy, PlacementMode, RemoteAttempt, TimingMode,
};
use atoc_nmpc::NoClock;
use atoc_protocol::Horizon;

use crate::step::{config, feed_rest, id, solved, tick};

/// The fixed policy choosing among `horizons` (its own N the largest), recording every
/// outcome it is told.
struct Recording {
    inner: FixedPolicy,
    horizons: Vec<Horizon>,
    outcomes: Arc<Mutex<Vec<Outcome>>>,
    /// Every choice after the first is marked as the policy's probe.
    probes: bool,
}

impl Policy for Recording {
    fn decide(&mut self, ctx: &PolicyContext<'_>) -> Choice {
        let mut c = self.inner.decide(ctx);
        c.probe = self.probes && ctx.step > 0;
        c
    }
    fn horizons(&self) -> &[Horizon] {
        &self.horizons
    }
    fn settle(&mut self, outcome: &Outcome) {
        self.outcomes.lock().unwrap().push(*outcome);
    }
}

fn recording(cfg: AgentConfig) -> (AgentCore, Arc<Mutex<Vec<Outcome>>>) {
    recording_among(cfg, &[])
}

fn recording_among(cfg: AgentConfig, shorter: &[u16]) -> (AgentCore, Arc<Mutex<Vec<Outcome>>>) {
    recording_with(cfg, shorter, false)
}

fn recording_with(
    cfg: AgentConfig,
    shorter: &[u16],
    probes: bool,
) -> (AgentCore, Arc<Mutex<Vec<Outcome>>>) {
    let outcomes = Arc::new(Mutex::new(Vec::new()));
    let inner = FixedPolicy::try_from(&cfg.policy).unwrap();
    let mut horizons: Vec<Horizon> = shorter.iter().map(|&h| Horizon::new(h).unwrap()).collect();
    horizons.push(inner.horizon);
    let policy = Recording {
        inner,
        horizons,
        outcomes: outcomes.clone(),
        probes,
    };
    (AgentCore::new(cfg, Box::new(policy)).unwrap(), outcomes)
}

/// One period: `attempt` is what the node did with the request (if one went out).
fn step(c: &mut AgentCore, k: u64, live_nodes: usize, attempt: impl Fn(u64) -> RemoteAttempt) {
    feed_rest(c, k);
    let p = c.prepare(&tick(k), live_nodes).unwrap();
    let a = match c.solve_request(&p) {
        Some(r) if live_nodes > 0 => attempt(r.request_id),
        Some(_) => RemoteAttempt::NoLiveNode,
        None => RemoteAttempt::NotPlanned,
    };
    c.complete(p, a, &NoClock);
}

#[test]
fn the_policy_is_told_how_each_choice_ran() {
    let n10 = Horizon::new(10).unwrap();
    let no_reply = |_| RemoteAttempt::NoReply {
        node: id("n1"),
        waited_s: 0.015,
    };
    let replied = |request_id| RemoteAttempt::Replied {
        node: id("n1"),
        reply: solved(request_id, vec![0.1; 20], 4, 0.002),
        round_trip_s: 0.003,
    };

    let (mut c, seen) = recording(config(PlacementMode::Onboard, TimingMode::Modeled));
    step(&mut c, 0, 1, replied);
    let (mut r, seen_r) = recording(config(
        PlacementMode::RemoteWithFallback,
        TimingMode::Modeled,
    ));
    step(&mut r, 0, 1, replied); // the node's reply applied
    step(&mut r, 1, 1, no_reply); // a fallback after the 15 ms wait
    step(&mut r, 2, 0, no_reply); // no live node: onboard, nothing asked
    let mut strict_cfg = config(PlacementMode::Remote, TimingMode::Modeled);
    strict_cfg.remote_pause_after = 0;
    let (mut s, seen_s) = recording(strict_cfg);
    step(&mut s, 0, 1, replied);
    step(&mut s, 1, 1, no_reply); // no fallback: the held sequence

    assert_eq!(
        *seen.lock().unwrap(),
        [Outcome {
            horizon: n10,
            ran: Ran::Solved(Placed::Onboard)
        }]
    );
    let r = seen_r.lock().unwrap();
    assert_eq!(r.len(), 3);
    assert_eq!(r[0].ran, Ran::Solved(Placed::Node));
    match r[1].ran {
        Ran::Solved(Placed::AfterRemote { lost_s }) => {
            assert!((0.015..0.04).contains(&lost_s), "{lost_s}")
        }
        other => panic!("a fallback, not {other:?}"),
    }
    assert_eq!(r[2].ran, Ran::Solved(Placed::Onboard));
    let s = seen_s.lock().unwrap();
    assert_eq!(s[0].ran, Ran::Solved(Placed::Node));
    match s[1].ran {
        Ran::Held {
            omega_d,
            time_s,
            remote: true,
        } => {
            // The node's sequence, one period on.
            assert_eq!(omega_d, [0.1, 0.1]);
            assert!(time_s >= 0.015, "{time_s}");
        }
        other => panic!("the held input after a request, not {other:?}"),
    }
    assert!(r.iter().chain(s.iter()).all(|o| o.horizon == n10));
}

/// N = 100 on a processor where it takes several periods onboard; one request without a
/// reply pauses remote requests, and the gate's own probe is 10 s away.
fn paused_after_one_failure() -> AgentConfig {
    let mut cfg = config(PlacementMode::RemoteWithFallback, TimingMode::Modeled);
    cfg.policy.horizon = 100;
    cfg.cpu_factor = 200.0;
    cfg.remote_pause_after = 1;
    cfg.remote_probe_s = 10.0;
    cfg
}

/// A remote choice the gate keeps onboard (replies not back in time) runs at the horizon a
/// fallback would: on a processor where the planned N = 100 takes several periods onboard,
/// the largest candidate expected to fit.
#[test]
fn a_paused_remote_choice_runs_onboard_at_a_horizon_that_fits() {
    let cfg = paused_after_one_failure();
    // Before any onboard solve, N = 100 is expected not to fit a whole period there, N = 10
    // to fit what a fallback leaves.
    let d = DelayEstimator::new(&cfg);
    let left_s = cfg.ts_s - cfg.deadline_margin_s;
    assert!(d.expected_onboard_s(Horizon::new(100).unwrap()) > left_s);
    assert!(d.expected_onboard_s(Horizon::new(10).unwrap()) < left_s - 0.02);
    let (mut c, seen) = recording_among(cfg, &[10, 30]);
    let no_reply = |_| RemoteAttempt::NoReply {
        node: id("n1"),
        waited_s: 0.015,
    };
    step(&mut c, 0, 1, no_reply); // asked, no reply: the gate pauses
    step(&mut c, 1, 1, no_reply); // paused: onboard
    let r = c.report();
    assert_eq!(r.remote_paused, 1);
    assert_eq!(r.paused_shortened, 1);
    assert_eq!(r.missed_deadlines, 0);
    let seen = seen.lock().unwrap();
    let paused = seen[1];
    assert_eq!(paused.ran, Ran::Solved(Placed::Onboard));
    assert!(
        paused.horizon < Horizon::new(100).unwrap(),
        "{:?}",
        paused.horizon
    );
    // The fallback after the first request was shortened too, and both fit in the period.
    assert!(seen[0].horizon < Horizon::new(100).unwrap());
    assert_eq!(r.fallback_shortened, 1);
}

/// The same pause, but the second choice is the policy's probe: it goes out to the node
/// (the gate does not keep it onboard), and its lost wait is priced as such.
#[test]
fn a_policy_probe_is_not_paused_by_the_gate() {
    let (mut c, outcomes) = recording_with(paused_after_one_failure(), &[10], true);
    let no_reply = |_| RemoteAttempt::NoReply {
        node: id("n1"),
        waited_s: 0.015,
    };
    step(&mut c, 0, 1, no_reply); // asked, no reply: the gate pauses
    step(&mut c, 1, 1, no_reply); // the policy's probe: asked again
    let r = c.report();
    assert_eq!(r.remote_paused, 0);
    assert_eq!(r.missed_deadlines, 0);
    let seen = outcomes.lock().unwrap();
    for o in seen.iter() {
        assert!(
            matches!(o.ran, Ran::Solved(Placed::AfterRemote { .. })),
            "{o:?}"
        );
    }
    assert_eq!(seen.len(), 2);
}
