//! What the figures are drawn from: the truth, commands, decisions and clock of one run, taken
//! from its messages as recorded (`(key, message)`), whatever carried them (a recording, or
//! the bus of `atoc run`).

use std::collections::BTreeMap;

use atoc_protocol::{DecisionOutcome, KeyKind, Message, Placement, parse_key};

/// The quadrotor's true planar position and velocity at one stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavSample {
    pub stamp_ns: u64,
    pub xy_m: [f64; 2],
    pub vxy_mps: [f64; 2],
}

/// One robot's true pose and wheel speeds at one stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UgvSample {
    pub stamp_ns: u64,
    /// `[x m, y m, θ rad]`.
    pub pose: [f64; 3],
    /// Actual wheel speeds `[ω_r, ω_l]` (rad/s).
    pub wheel_radps: [f64; 2],
}

/// One wheel command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandSample {
    /// Stamp of the state it was computed from.
    pub stamp_ns: u64,
    /// When the world applies it (stamp + compute and transport delay).
    pub apply_at_ns: u64,
    /// Set-points `[ω_dr, ω_dl]` (rad/s).
    pub omega_radps: [f64; 2],
}

/// One period's allocation decision.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionSample {
    pub stamp_ns: u64,
    /// N*, `None` when no solve was planned.
    pub horizon: Option<u16>,
    pub placement: Placement,
    pub outcome: DecisionOutcome,
    /// From the period's start to the command being ready (s).
    pub actual_time_s: f64,
    pub predicted_time_s: Option<f64>,
}

/// Everything one robot left in the run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RobotTrace {
    pub truth: Vec<UgvSample>,
    pub commands: Vec<CommandSample>,
    pub decisions: Vec<DecisionSample>,
}

/// How the messages were used.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TraceCounts {
    /// Went into the trace.
    pub used: u64,
    /// Of a kind no figure shows (encoders, camera, loads, solves).
    pub not_plotted: u64,
    /// Of another world than the first one seen.
    pub other_world: u64,
    /// Key not an atoc key, or not the key of this message (kind or robot differ).
    pub mismatched: u64,
}

/// The run as the figures need it; every series sorted by stamp.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChaseTrace {
    /// The world of the first atoc key seen.
    pub world: Option<String>,
    pub uav: Vec<UavSample>,
    /// By robot id.
    pub robots: BTreeMap<String, RobotTrace>,
    /// The control period T_s from the clock ticks (ns).
    pub period_ns: Option<u64>,
    pub counts: TraceCounts,
}

impl ChaseTrace {
    /// The trace of `(key, message)` pairs, in any order.
    pub fn from_messages<K, M>(messages: impl IntoIterator<Item = (K, M)>) -> Self
    where
        K: AsRef<str>,
        M: std::borrow::Borrow<Message>,
    {
        let mut t = Self::default();
        for (k, m) in messages {
            t.push(k.as_ref(), m.borrow());
        }
        t.finish();
        t
    }

    /// Adds one message (call [`Self::finish`] after the last).
    pub fn push(&mut self, key: &str, msg: &Message) {
        let plotted = matches!(
            msg,
            Message::TruthUav(_)
                | Message::TruthUgv(_)
                | Message::WheelCmd(_)
                | Message::Decision(_)
                | Message::ClockTick(_)
        );
        if !plotted {
            self.counts.not_plotted += 1;
            return;
        }
        let Ok(parsed) = parse_key(key) else {
            self.counts.mismatched += 1;
            return;
        };
        let world = self.world.get_or_insert_with(|| parsed.world.to_string());
        if parsed.world.as_str() != world {
            self.counts.other_world += 1;
            return;
        }
        let robot_ok = |robot: &atoc_protocol::Id| match &parsed.kind {
            KeyKind::TruthUgv { robot: r }
            | KeyKind::WheelCmd { robot: r }
            | KeyKind::Decision { robot: r } => r == robot,
            _ => false,
        };
        let fits = parsed.kind.message_kind() == Some(msg.kind())
            && match msg {
                Message::TruthUgv(m) => robot_ok(&m.robot),
                Message::WheelCmd(m) => robot_ok(&m.robot),
                Message::Decision(m) => robot_ok(&m.robot),
                _ => true,
            };
        if !fits {
            self.counts.mismatched += 1;
            return;
        }
        self.counts.used += 1;
        match msg {
            Message::TruthUav(m) => self.uav.push(UavSample {
                stamp_ns: m.stamp_ns,
                xy_m: [m.position_m[0], m.position_m[1]],
                vxy_mps: [m.velocity_mps[0], m.velocity_mps[1]],
            }),
            Message::TruthUgv(m) => self.robot(m.robot.as_str()).truth.push(UgvSample {
                stamp_ns: m.stamp_ns,
                pose: [m.state[0], m.state[1], m.state[2]],
                // The order of atoc_control::ddr: ω_r at 4, ω_l at 7.
                wheel_radps: [m.state[4], m.state[7]],
            }),
            Message::WheelCmd(m) => self.robot(m.robot.as_str()).commands.push(CommandSample {
                stamp_ns: m.stamp_ns,
                apply_at_ns: m.apply_at_ns(),
                omega_radps: [m.omega_dr_radps, m.omega_dl_radps],
            }),
            Message::Decision(m) => self.robot(m.robot.as_str()).decisions.push(DecisionSample {
                stamp_ns: m.stamp_ns,
                horizon: m.horizon.map(|h| h.get()),
                placement: m.placement.clone(),
                outcome: m.outcome,
                actual_time_s: m.actual_time_s,
                predicted_time_s: m.predicted_time_s,
            }),
            Message::ClockTick(m) => {
                self.period_ns.get_or_insert(m.period_ns);
            }
            _ => unreachable!("filtered above"),
        }
    }

    /// Sorts every series by stamp (stable: equal stamps keep their arrival order).
    pub fn finish(&mut self) {
        self.uav.sort_by_key(|s| s.stamp_ns);
        for r in self.robots.values_mut() {
            r.truth.sort_by_key(|s| s.stamp_ns);
            r.commands.sort_by_key(|s| s.stamp_ns);
            r.decisions.sort_by_key(|s| s.stamp_ns);
        }
    }

    fn robot(&mut self, id: &str) -> &mut RobotTrace {
        self.robots.entry(id.to_owned()).or_default()
    }
}
