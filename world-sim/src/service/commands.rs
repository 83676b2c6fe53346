//! Wheel commands in: the `ugv/*/cmd` subscription and the checks a command passes before
//! the world queues it at `stamp_ns + delay_ns`.
//!
//! The subscription feeds the period loop through a bounded queue ([`COMMAND_QUEUE`]) that
//! drops its OLDEST commands when full: the loop drains it before every truth step, so it
//! fills only under a flood, and then the newest commands (the ones the control loop acts
//! on; older ones are superseded or refused as stale) are the ones kept. Drops are counted.
//!
//! A command is refused (counted under its reason, logged at warn rate-limited, the run
//! goes on) when its bytes do not
//! decode or validate (the bus codec: malformed, NaN, wrong type), its key names a robot the
//! world does not have, its `robot` field disagrees with its key, its stamp is after the
//! latest tick (no agent can have seen that state), or it is older than the robot's latest
//! accepted command (it would take effect at once and undo the newer one).

use atoc_bus::bus::decode_counted;
use atoc_bus::{BoundedRx, Bus, bounded};
use atoc_protocol::{Id, KeyKind, Keys, Message, WheelCmd};

use super::error::ServiceError;

/// One sample from `ugv/*/cmd`, decoded or not.
#[derive(Debug, Clone)]
pub(crate) enum Incoming {
    Cmd {
        key: String,
        cmd: WheelCmd,
    },
    /// Already logged and counted in the bus stats by the decoder.
    Undecodable {
        key: String,
    },
}

/// Commands the queue holds: many periods of every robot's command at the thesis rates.
pub const COMMAND_QUEUE: usize = 1024;

/// Subscribe to every robot's command key. The callback only decodes and forwards, so it
/// never blocks zenoh.
pub(crate) async fn subscribe(
    bus: &Bus,
) -> Result<(zenoh::pubsub::Subscriber<()>, BoundedRx<Incoming>), ServiceError> {
    let stats = bus.stats().clone();
    let (tx, rx) = bounded(COMMAND_QUEUE, stats.clone());
    let sub = bus
        .session()
        .declare_subscriber(bus.keys().wheel_cmd_all())
        .callback(move |sample| {
            let key = sample.key_expr().as_str().to_string();
            let encoding = sample.encoding().to_string();
            let bytes = sample.payload().to_bytes();
            let item = match decode_counted(&stats, &key, &bytes, &encoding) {
                Some(Message::WheelCmd(cmd)) => Incoming::Cmd { key, cmd },
                Some(other) => {
                    let detail = format!("expected a WheelCmd, got {}", other.kind());
                    stats.reject("wrong_type", &key, &detail);
                    Incoming::Undecodable { key }
                }
                None => Incoming::Undecodable { key },
            };
            let _ = tx.send(item);
        })
        .await
        .map_err(ServiceError::zenoh)?;
    Ok((sub, rx))
}

/// Why a decoded command was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Rejection {
    #[error("not a command key of this world: {0}")]
    BadKey(String),
    #[error("no robot {0:?} in this world")]
    UnknownRobot(String),
    #[error("command on the key of {key:?} names robot {field:?}")]
    RobotMismatch { key: String, field: String },
    #[error("stamped {stamp_ns} ns, after the latest tick {tick_ns} ns")]
    FromTheFuture { stamp_ns: u64, tick_ns: u64 },
    #[error("stamped {stamp_ns} ns, older than the robot's latest command {latest_ns} ns")]
    Stale { stamp_ns: u64, latest_ns: u64 },
}

impl Rejection {
    /// A short stable name for counters and logs.
    pub fn reason(&self) -> &'static str {
        match self {
            Rejection::BadKey(_) => "bad_key",
            Rejection::UnknownRobot(_) => "unknown_robot",
            Rejection::RobotMismatch { .. } => "wrong_robot",
            Rejection::FromTheFuture { .. } => "far_future",
            Rejection::Stale { .. } => "stale",
        }
    }
}

/// Per-robot command bookkeeping: which robots answered the current period, the latest
/// accepted stamp of each.
#[derive(Debug, Clone)]
pub struct CommandGate {
    keys: Keys,
    robots: Vec<Id>,
    latest_stamp_ns: Vec<Option<u64>>,
    /// Stamp of the period being answered (the latest tick).
    period_ns: u64,
    answered: Vec<bool>,
}

impl CommandGate {
    pub fn new(keys: Keys, robots: Vec<Id>) -> Self {
        let n = robots.len();
        Self {
            keys,
            robots,
            latest_stamp_ns: vec![None; n],
            period_ns: 0,
            answered: vec![false; n],
        }
    }

    pub fn robots(&self) -> &[Id] {
        &self.robots
    }

    /// A new tick at `t_ns` was published: commands stamped `t_ns` now answer it.
    pub fn open_period(&mut self, t_ns: u64) {
        self.period_ns = t_ns;
        self.answered.iter_mut().for_each(|a| *a = false);
    }

    /// Robots (by index) that have not answered the current period.
    pub fn unanswered(&self) -> impl Iterator<Item = usize> + '_ {
        self.answered
            .iter()
            .enumerate()
            .filter(|(_, a)| !**a)
            .map(|(i, _)| i)
    }

    pub fn all_answered(&self) -> bool {
        self.answered.iter().all(|a| *a)
    }

    /// Checks a decoded command that arrived on `key` against the latest tick; on success
    /// returns the robot index (and records the stamp).
    pub fn admit(&mut self, key: &str, cmd: &WheelCmd) -> Result<usize, Rejection> {
        let robot = match self.keys.parse(key) {
            Ok(KeyKind::WheelCmd { robot }) => robot,
            _ => return Err(Rejection::BadKey(key.to_string())),
        };
        let index = self
            .robots
            .iter()
            .position(|r| *r == robot)
            .ok_or_else(|| Rejection::UnknownRobot(robot.to_string()))?;
        if cmd.robot != robot {
            return Err(Rejection::RobotMismatch {
                key: robot.to_string(),
                field: cmd.robot.to_string(),
            });
        }
        if cmd.stamp_ns > self.period_ns {
            return Err(Rejection::FromTheFuture {
                stamp_ns: cmd.stamp_ns,
                tick_ns: self.period_ns,
            });
        }
        if let Some(latest) = self.latest_stamp_ns[index]
            && cmd.stamp_ns < latest
        {
            return Err(Rejection::Stale {
                stamp_ns: cmd.stamp_ns,
                latest_ns: latest,
            });
        }
        self.latest_stamp_ns[index] = Some(cmd.stamp_ns);
        if cmd.stamp_ns == self.period_ns {
            self.answered[index] = true;
        }
        Ok(index)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(robot: &str, stamp_ns: u64) -> WheelCmd {
        WheelCmd {
            robot: Id::new(robot).unwrap(),
            seq: 0,
            stamp_ns,
            omega_dr_radps: 1.0,
            omega_dl_radps: 2.0,
            delay_ns: 5,
        }
    }

    fn gate() -> (CommandGate, Keys) {
        let keys = Keys::new("w").unwrap();
        let robots = vec![Id::new("a").unwrap(), Id::new("b").unwrap()];
        (CommandGate::new(keys.clone(), robots), keys)
    }

    #[test]
    fn a_period_is_answered_by_commands_stamped_at_its_tick() {
        let (mut g, k) = gate();
        let (a, b) = (Id::new("a").unwrap(), Id::new("b").unwrap());
        g.open_period(40);
        assert_eq!(g.unanswered().collect::<Vec<_>>(), [0, 1]);
        // An older stamp is accepted (late answer to a past period) but answers nothing.
        assert_eq!(g.admit(&k.wheel_cmd(&b), &cmd("b", 0)), Ok(1));
        assert_eq!(g.unanswered().collect::<Vec<_>>(), [0, 1]);
        assert_eq!(g.admit(&k.wheel_cmd(&a), &cmd("a", 40)), Ok(0));
        assert!(!g.all_answered());
        assert_eq!(g.admit(&k.wheel_cmd(&b), &cmd("b", 40)), Ok(1));
        assert!(g.all_answered());
        g.open_period(80);
        assert_eq!(g.unanswered().count(), 2);
    }

    #[test]
    fn bad_commands_are_refused_with_their_reason() {
        let (mut g, k) = gate();
        let a = Id::new("a").unwrap();
        g.open_period(40);
        let ghost = Id::new("ghost").unwrap();
        assert_eq!(
            g.admit(&k.wheel_cmd(&ghost), &cmd("ghost", 40)),
            Err(Rejection::UnknownRobot("ghost".into()))
        );
        assert!(matches!(
            g.admit(&k.wheel_cmd(&a), &cmd("b", 40)),
            Err(Rejection::RobotMismatch { .. })
        ));
        assert_eq!(
            g.admit(&k.wheel_cmd(&a), &cmd("a", 41)),
            Err(Rejection::FromTheFuture {
                stamp_ns: 41,
                tick_ns: 40
            })
        );
        let other_world = Keys::new("x").unwrap().wheel_cmd(&a);
        assert!(matches!(
            g.admit(&other_world, &cmd("a", 40)),
            Err(Rejection::BadKey(_))
        ));
        assert!(matches!(
            g.admit(&k.clock(), &cmd("a", 40)),
            Err(Rejection::BadKey(_))
        ));
        assert_eq!(g.admit(&k.wheel_cmd(&a), &cmd("a", 40)), Ok(0));
        // Equal stamps are fine (the later one wins in the world); older ones are not.
        assert_eq!(g.admit(&k.wheel_cmd(&a), &cmd("a", 40)), Ok(0));
        assert_eq!(
            g.admit(&k.wheel_cmd(&a), &cmd("a", 0)),
            Err(Rejection::Stale {
                stamp_ns: 0,
                latest_ns: 40
            })
        );
        // None of the refusals counted as an answer for b.
        assert_eq!(g.unanswered().collect::<Vec<_>>(), [1]);
    }
}
