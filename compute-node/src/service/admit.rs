//! The node's entry check on what it subscribes to (truth and clock), before the camera and
//! the pool see it. The bus has already refused what does not decode or validate; this
//! refuses what decodes but cannot be world-sim's: a message of the wrong type for its key, a
//! robot id that differs from its key, a tick whose stamp is not `step × period` or not after
//! the last one, and stamps far from the latest tick. A far-future stamp taken once would make
//! every real sample after it look out of order, so it must not get in.

use std::collections::BTreeSet;

use atoc_protocol::{Id, KeyKind, Keys, Message, MessageKind};

/// How far past the latest tick a truth stamp or the next tick may be (world-sim publishes
/// truth at most one period ahead of its last tick).
pub const MAX_LEAD_NS: u64 = 2_000_000_000;

/// Wall time without an admitted tick after which a tick past [`MAX_LEAD_NS`] is taken as the
/// world's clock again (after an outage), as the agent does; while the world's ticks arrive,
/// a forged far-future one never gets in.
pub const RESYNC_AFTER: std::time::Duration = std::time::Duration::from_secs(1);

/// Distinct robots the node tracks; truth for more is refused (ids are free text on the
/// wire, and each one seen costs memory and an estimate per tick).
pub const MAX_ROBOTS: usize = 64;

/// Why a sample was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    #[error("a {got} on a key for {expected:?}")]
    WrongType {
        expected: Option<MessageKind>,
        got: MessageKind,
    },
    #[error("truth for robot {field:?} on the key of {key:?}")]
    WrongRobot { key: String, field: String },
    #[error("stamped {stamp_ns} ns, beyond {limit_ns} ns (latest tick plus the lead allowed)")]
    FarFuture { stamp_ns: u64, limit_ns: u64 },
    #[error("truth stamped {stamp_ns} ns, not after the latest tick {tick_ns} ns")]
    Stale { stamp_ns: u64, tick_ns: u64 },
    #[error("tick stamped {stamp_ns} ns, not after the latest {last_ns} ns")]
    OutOfOrder { stamp_ns: u64, last_ns: u64 },
    #[error("tick step {step} × period {period_ns} ns ≠ stamp {stamp_ns} ns")]
    InconsistentTick {
        step: u64,
        period_ns: u64,
        stamp_ns: u64,
    },
    #[error("truth for robot {0:?}, past the limit of distinct robots")]
    TooManyRobots(String),
}

impl Refused {
    /// A short stable name for counters and logs.
    pub fn reason(&self) -> &'static str {
        match self {
            Refused::WrongType { .. } => "wrong_type",
            Refused::WrongRobot { .. } => "wrong_robot",
            Refused::FarFuture { .. } => "far_future",
            Refused::Stale { .. } => "stale",
            Refused::OutOfOrder { .. } => "out_of_order",
            Refused::InconsistentTick { .. } => "inconsistent_tick",
            Refused::TooManyRobots(_) => "too_many_robots",
        }
    }
}

/// The latest tick and the robots seen; see the module docs.
#[derive(Debug, Clone)]
pub struct InputGate {
    keys: Keys,
    last_tick_ns: Option<u64>,
    robots: BTreeSet<Id>,
}

impl InputGate {
    pub fn new(keys: Keys) -> Self {
        Self {
            keys,
            last_tick_ns: None,
            robots: BTreeSet::new(),
        }
    }

    fn lead(&self, stamp_ns: u64) -> Result<(), Refused> {
        match self.last_tick_ns {
            Some(last) if stamp_ns > last.saturating_add(MAX_LEAD_NS) => Err(Refused::FarFuture {
                stamp_ns,
                limit_ns: last.saturating_add(MAX_LEAD_NS),
            }),
            _ => Ok(()),
        }
    }

    fn fresh_truth(&self, stamp_ns: u64) -> Result<(), Refused> {
        self.lead(stamp_ns)?;
        match self.last_tick_ns {
            Some(tick_ns) if stamp_ns <= tick_ns => Err(Refused::Stale { stamp_ns, tick_ns }),
            _ => Ok(()),
        }
    }

    /// Checks `msg`, which arrived on `key`; an admitted tick becomes the latest.
    /// `clock_silent`: no tick was admitted for [`RESYNC_AFTER`], so a tick's lead is not
    /// checked.
    pub fn admit(&mut self, key: &str, msg: &Message, clock_silent: bool) -> Result<(), Refused> {
        let kind = self.keys.parse(key).ok();
        let expected = kind.as_ref().and_then(KeyKind::message_kind);
        if expected != Some(msg.kind()) {
            return Err(Refused::WrongType {
                expected,
                got: msg.kind(),
            });
        }
        match msg {
            Message::TruthUav(m) => self.fresh_truth(m.stamp_ns),
            Message::TruthUgv(m) => {
                if let Some(KeyKind::TruthUgv { robot }) = &kind
                    && *robot != m.robot
                {
                    return Err(Refused::WrongRobot {
                        key: robot.to_string(),
                        field: m.robot.to_string(),
                    });
                }
                self.fresh_truth(m.stamp_ns)?;
                if !self.robots.contains(&m.robot) {
                    if self.robots.len() >= MAX_ROBOTS {
                        return Err(Refused::TooManyRobots(m.robot.to_string()));
                    }
                    self.robots.insert(m.robot.clone());
                }
                Ok(())
            }
            Message::ClockTick(t) => {
                if t.period_ns == 0 || t.step.checked_mul(t.period_ns) != Some(t.stamp_ns) {
                    return Err(Refused::InconsistentTick {
                        step: t.step,
                        period_ns: t.period_ns,
                        stamp_ns: t.stamp_ns,
                    });
                }
                if let Some(last_ns) = self.last_tick_ns
                    && t.stamp_ns <= last_ns
                {
                    return Err(Refused::OutOfOrder {
                        stamp_ns: t.stamp_ns,
                        last_ns,
                    });
                }
                if !clock_silent {
                    self.lead(t.stamp_ns)?;
                }
                self.last_tick_ns = Some(t.stamp_ns);
                Ok(())
            }
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use atoc_protocol::{ClockTick, TruthUav, TruthUgv};

    const TS: u64 = 40_000_000;

    fn tick(k: u64) -> Message {
        ClockTick {
            stamp_ns: k * TS,
            step: k,
            period_ns: TS,
        }
        .into()
    }

    fn uav(stamp_ns: u64) -> Message {
        TruthUav {
            stamp_ns,
            position_m: [0.0; 3],
            velocity_mps: [0.0; 3],
            attitude_rad: [0.0; 3],
            body_rate_radps: [0.0; 3],
        }
        .into()
    }

    fn ugv(robot: &str, stamp_ns: u64) -> Message {
        TruthUgv {
            robot: Id::new(robot).unwrap(),
            stamp_ns,
            state: [0.0; 9],
        }
        .into()
    }

    #[test]
    fn world_sims_order_is_admitted_and_forgeries_are_refused_by_reason() {
        let keys = Keys::new("w").unwrap();
        let mut g = InputGate::new(keys.clone());
        let r1 = Id::new("r1").unwrap();
        let (clock, tu, tg) = (keys.clock(), keys.truth_uav(), keys.truth_ugv(&r1));
        assert_eq!(g.admit(&tu, &uav(0), false), Ok(()));
        assert_eq!(g.admit(&tg, &ugv("r1", 0), false), Ok(()));
        assert_eq!(g.admit(&clock, &tick(0), false), Ok(()));
        assert_eq!(g.admit(&tu, &uav(10_000_000), false), Ok(()));
        assert_eq!(g.admit(&tu, &uav(TS), false), Ok(()));
        assert_eq!(g.admit(&clock, &tick(1), false), Ok(()));
        let reason = |g: &mut InputGate, key: &str, m: Message| {
            g.admit(key, &m, false).unwrap_err().reason()
        };
        assert_eq!(reason(&mut g, &tu, uav(TS)), "stale");
        assert_eq!(reason(&mut g, &tu, uav(u64::MAX / 2)), "far_future");
        assert_eq!(reason(&mut g, &tg, ugv("r2", 2 * TS)), "wrong_robot");
        assert_eq!(reason(&mut g, &tu, tick(2)), "wrong_type");
        assert_eq!(reason(&mut g, &clock, tick(1)), "out_of_order");
        assert_eq!(reason(&mut g, &clock, tick(1_000_000)), "far_future");
        let bad = ClockTick {
            stamp_ns: 2 * TS + 1,
            step: 2,
            period_ns: TS,
        };
        assert_eq!(reason(&mut g, &clock, bad.into()), "inconsistent_tick");
        // None of the refused ticks moved the latest one.
        assert_eq!(g.admit(&clock, &tick(2), false), Ok(()));
        // After a silent clock (an outage), the world's next tick is taken however far on,
        // and what follows it is checked against it.
        assert_eq!(g.admit(&clock, &tick(1_000_000), true), Ok(()));
        assert_eq!(g.admit(&tu, &uav(1_000_000 * TS + 1), false), Ok(()));
        assert_eq!(reason(&mut g, &clock, tick(3)), "out_of_order");
    }

    #[test]
    fn robots_beyond_the_cap_are_refused() {
        let keys = Keys::new("w").unwrap();
        let mut g = InputGate::new(keys.clone());
        for i in 0..MAX_ROBOTS {
            let r = Id::new(format!("r{i}")).unwrap();
            assert_eq!(
                g.admit(&keys.truth_ugv(&r), &ugv(r.as_str(), 1), false),
                Ok(())
            );
        }
        let extra = Id::new("extra").unwrap();
        let got = g.admit(&keys.truth_ugv(&extra), &ugv("extra", 1), false);
        assert_eq!(got.unwrap_err().reason(), "too_many_robots");
        // A robot already seen still gets in.
        let r0 = Id::new("r0").unwrap();
        assert_eq!(g.admit(&keys.truth_ugv(&r0), &ugv("r0", 2), false), Ok(()));
    }
}
