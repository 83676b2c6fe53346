//! When not to ask a node: a remote request that cannot come back by its deadline only costs
//! the period the time of the wait. After `remote_pause_after` consecutive attempts that did
//! not come back in time (no reply, late, query error), or while the running remote delay
//! estimate exceeds the deadline, planned remote solves run onboard instead; one probe request
//! goes out every `remote_probe_s` (simulated time), and a probe back in time resumes them.
//! A remote choice the policy made as a probe of its own ([`crate::policy::Choice::probe`]:
//! priced at the modeled transport to re-measure a slow link) is the probe of the period
//! it comes in, and the next is `remote_probe_s` after it: one probe schedule, not two timers
//! on the same period that can fall apart (a policy probe the gate kept onboard at N_max).
//! `remote_pause_after = 0` turns the gate off (every planned remote solve is asked).

use atoc_control::time::s_to_ns;

use crate::config::AgentConfig;

#[derive(Debug, Clone)]
pub struct RemoteGate {
    pause_after: u32,
    probe_ns: u64,
    /// Consecutive attempts not back in time.
    streak: u32,
    /// While paused: when the next probe may go.
    next_probe_ns: Option<u64>,
}

/// Whether this period may ask a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gate {
    Open,
    Probe,
    Paused,
}

impl RemoteGate {
    pub fn new(cfg: &AgentConfig) -> Self {
        Self {
            pause_after: cfg.remote_pause_after,
            probe_ns: s_to_ns(cfg.remote_probe_s),
            streak: 0,
            next_probe_ns: None,
        }
    }

    /// At tick `t_ns`, with the running remote delay estimate `expected_s` against the
    /// deadline; `policy_probe`: the remote choice is the policy's probe (module docs).
    pub fn check(
        &mut self,
        t_ns: u64,
        expected_s: f64,
        deadline_s: f64,
        policy_probe: bool,
    ) -> Gate {
        if self.pause_after == 0 {
            return Gate::Open;
        }
        let slow_link = expected_s > deadline_s;
        let failing = self.streak >= self.pause_after;
        if !slow_link && !failing {
            self.next_probe_ns = None;
            return Gate::Open;
        }
        let next = *self.next_probe_ns.get_or_insert(t_ns + self.probe_ns);
        if policy_probe || t_ns >= next {
            self.next_probe_ns = Some(t_ns + self.probe_ns);
            Gate::Probe
        } else {
            Gate::Paused
        }
    }

    /// The outcome of an attempt: back in time or not.
    pub fn record(&mut self, in_time: bool) {
        if in_time {
            self.streak = 0;
        } else {
            self.streak = self.streak.saturating_add(1);
        }
    }
}
