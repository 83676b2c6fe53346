//! Key expressions: every key is built and parsed here (see the table in the crate docs).
//!
//! All keys live under `atoc/<world>/`. Builders return `String`s that Zenoh accepts as key
//! expressions; the `*_all` selectors use `*` (one chunk) or `**` (any chunks) for subscribers
//! and liveliness queries. [`parse_key`] turns a concrete key (a sample's key expression) back
//! into a [`KeyKind`] with its ids.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::id::Id;
pub use crate::key_error::KeyError;
use crate::kind::MessageKind;

/// First chunk of every atoc key.
pub const ROOT: &str = "atoc";

/// The world every service joins unless told otherwise (`--world`, `ATOC_WORLD`).
pub const DEFAULT_WORLD: &str = "default";

/// Which kind of service holds a liveliness token `alive/<role>/<id>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    WorldSim,
    ComputeNode,
    Agent,
    Router,
}

impl Role {
    /// Every role, in key order.
    pub const ALL: [Role; 4] = [Role::WorldSim, Role::ComputeNode, Role::Agent, Role::Router];

    /// The key chunk: `world-sim`, `compute-node`, `agent`, `router`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Role::WorldSim => "world-sim",
            Role::ComputeNode => "compute-node",
            Role::Agent => "agent",
            Role::Router => "router",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Role {
    type Err = KeyError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Role::ALL
            .into_iter()
            .find(|r| r.as_str() == s)
            .ok_or_else(|| KeyError::UnknownRole(s.to_owned()))
    }
}

/// One concrete atoc key (without its world), with its ids.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum KeyKind {
    /// `truth/uav`
    TruthUav,
    /// `truth/ugv/<robot>`
    TruthUgv { robot: Id },
    /// `ugv/<robot>/encoders`
    Encoders { robot: Id },
    /// `ugv/<robot>/cmd`
    WheelCmd { robot: Id },
    /// `camera/<cam>/ugv/<robot>`
    CameraUgv { cam: Id, robot: Id },
    /// `camera/<cam>/uav`
    CameraUav { cam: Id },
    /// `camera/<cam>/image`
    CameraImage { cam: Id },
    /// `nmpc/solve/<node>` (queryable)
    NmpcSolve { node: Id },
    /// `compute/<node>/load`
    ComputeLoad { node: Id },
    /// `agent/<robot>/decision`
    Decision { robot: Id },
    /// `clock`
    Clock,
    /// `alive/<role>/<id>` (liveliness token, no payload)
    Alive { role: Role, id: Id },
}

impl KeyKind {
    /// The message published on this key; `None` for liveliness tokens. For `NmpcSolve` the
    /// query payload is a [`MessageKind::SolveRequest`] and the reply a
    /// [`MessageKind::SolveReply`]; this returns the request.
    pub fn message_kind(&self) -> Option<MessageKind> {
        Some(match self {
            KeyKind::TruthUav => MessageKind::TruthUav,
            KeyKind::TruthUgv { .. } => MessageKind::TruthUgv,
            KeyKind::Encoders { .. } => MessageKind::EncoderReading,
            KeyKind::WheelCmd { .. } => MessageKind::WheelCmd,
            KeyKind::CameraUgv { .. } => MessageKind::CameraUgv,
            KeyKind::CameraUav { .. } => MessageKind::CameraUav,
            KeyKind::CameraImage { .. } => MessageKind::CameraImage,
            KeyKind::NmpcSolve { .. } => MessageKind::SolveRequest,
            KeyKind::ComputeLoad { .. } => MessageKind::NodeLoad,
            KeyKind::Decision { .. } => MessageKind::Decision,
            KeyKind::Clock => MessageKind::ClockTick,
            KeyKind::Alive { .. } => return None,
        })
    }

    /// How many kinds of key there are: [`Self::ordinal`] is below it.
    pub const COUNT: usize = 12;

    /// The kind's place in the declaration order. The match is exhaustive, so a new kind does
    /// not compile until it has a number; [`Self::examples`] is tested to hit every number.
    pub fn ordinal(&self) -> usize {
        match self {
            KeyKind::TruthUav => 0,
            KeyKind::TruthUgv { .. } => 1,
            KeyKind::Encoders { .. } => 2,
            KeyKind::WheelCmd { .. } => 3,
            KeyKind::CameraUgv { .. } => 4,
            KeyKind::CameraUav { .. } => 5,
            KeyKind::CameraImage { .. } => 6,
            KeyKind::NmpcSolve { .. } => 7,
            KeyKind::ComputeLoad { .. } => 8,
            KeyKind::Decision { .. } => 9,
            KeyKind::Clock => 10,
            KeyKind::Alive { .. } => 11,
        }
    }

    /// One key of every kind, in [`Self::ordinal`] order (robot `r0`, camera `c0`, node `n0`):
    /// for tests that must cover every key (access control, the router's cache).
    pub fn examples() -> Vec<KeyKind> {
        let id = |s: &str| Id::new(s).expect("a valid id");
        let (r, c, n) = (id("r0"), id("c0"), id("n0"));
        vec![
            KeyKind::TruthUav,
            KeyKind::TruthUgv { robot: r.clone() },
            KeyKind::Encoders { robot: r.clone() },
            KeyKind::WheelCmd { robot: r.clone() },
            KeyKind::CameraUgv {
                cam: c.clone(),
                robot: r.clone(),
            },
            KeyKind::CameraUav { cam: c.clone() },
            KeyKind::CameraImage { cam: c },
            KeyKind::NmpcSolve { node: n.clone() },
            KeyKind::ComputeLoad { node: n.clone() },
            KeyKind::Decision { robot: r },
            KeyKind::Clock,
            KeyKind::Alive {
                role: Role::ComputeNode,
                id: n,
            },
        ]
    }

    /// The key's chunks after `atoc/<world>/`.
    fn suffix(&self) -> String {
        match self {
            KeyKind::TruthUav => "truth/uav".to_owned(),
            KeyKind::TruthUgv { robot } => format!("truth/ugv/{robot}"),
            KeyKind::Encoders { robot } => format!("ugv/{robot}/encoders"),
            KeyKind::WheelCmd { robot } => format!("ugv/{robot}/cmd"),
            KeyKind::CameraUgv { cam, robot } => format!("camera/{cam}/ugv/{robot}"),
            KeyKind::CameraUav { cam } => format!("camera/{cam}/uav"),
            KeyKind::CameraImage { cam } => format!("camera/{cam}/image"),
            KeyKind::NmpcSolve { node } => format!("nmpc/solve/{node}"),
            KeyKind::ComputeLoad { node } => format!("compute/{node}/load"),
            KeyKind::Decision { robot } => format!("agent/{robot}/decision"),
            KeyKind::Clock => "clock".to_owned(),
            KeyKind::Alive { role, id } => format!("alive/{role}/{id}"),
        }
    }
}

/// A parsed concrete key: its world and which key it is.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ParsedKey {
    pub world: Id,
    pub kind: KeyKind,
}

/// Parses a concrete key `atoc/<world>/...`. Wildcards are refused (they are not valid ids).
pub fn parse_key(key: &str) -> Result<ParsedKey, KeyError> {
    let parts: Vec<&str> = key.split('/').collect();
    let (world, rest) = match parts.as_slice() {
        [root, world, rest @ ..] if *root == ROOT && !rest.is_empty() => (Id::new(*world)?, rest),
        _ => return Err(KeyError::NotAtoc(key.to_owned())),
    };
    let id = |s: &str| Id::new(s);
    let kind = match rest {
        ["truth", "uav"] => KeyKind::TruthUav,
        ["truth", "ugv", robot] => KeyKind::TruthUgv { robot: id(robot)? },
        ["ugv", robot, "encoders"] => KeyKind::Encoders { robot: id(robot)? },
        ["ugv", robot, "cmd"] => KeyKind::WheelCmd { robot: id(robot)? },
        ["camera", cam, "ugv", robot] => KeyKind::CameraUgv {
            cam: id(cam)?,
            robot: id(robot)?,
        },
        ["camera", cam, "uav"] => KeyKind::CameraUav { cam: id(cam)? },
        ["camera", cam, "image"] => KeyKind::CameraImage { cam: id(cam)? },
        ["nmpc", "solve", node] => KeyKind::NmpcSolve { node: id(node)? },
        ["compute", node, "load"] => KeyKind::ComputeLoad { node: id(node)? },
        ["agent", robot, "decision"] => KeyKind::Decision { robot: id(robot)? },
        ["clock"] => KeyKind::Clock,
        ["alive", role, who] => KeyKind::Alive {
            role: role.parse()?,
            id: id(who)?,
        },
        _ => return Err(KeyError::Unrecognized(key.to_owned())),
    };
    Ok(ParsedKey { world, kind })
}

/// Key builder for one world: `Keys::new("w")?.truth_uav() == "atoc/w/truth/uav"`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    world: Id,
    prefix: String,
}

impl Keys {
    /// Validates the world id.
    pub fn new(world: &str) -> Result<Self, KeyError> {
        Ok(Self::for_world(Id::new(world)?))
    }

    /// Builder for an already validated world id.
    pub fn for_world(world: Id) -> Self {
        let prefix = format!("{ROOT}/{world}");
        Self { world, prefix }
    }

    /// The world id.
    pub fn world(&self) -> &Id {
        &self.world
    }

    /// `atoc/<world>`
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The key for `kind` in this world.
    pub fn key(&self, kind: &KeyKind) -> String {
        format!("{}/{}", self.prefix, kind.suffix())
    }

    /// Parses a concrete key and checks it belongs to this world.
    pub fn parse(&self, key: &str) -> Result<KeyKind, KeyError> {
        let parsed = parse_key(key)?;
        if parsed.world != self.world {
            return Err(KeyError::WrongWorld {
                expected: self.world.to_string(),
                got: parsed.world.into_string(),
            });
        }
        Ok(parsed.kind)
    }

    fn sel(&self, suffix: &str) -> String {
        format!("{}/{suffix}", self.prefix)
    }

    // Concrete keys.

    /// `atoc/<w>/truth/uav`: [`crate::TruthUav`].
    pub fn truth_uav(&self) -> String {
        self.key(&KeyKind::TruthUav)
    }
    /// `atoc/<w>/truth/ugv/<robot>`: [`crate::TruthUgv`].
    pub fn truth_ugv(&self, robot: &Id) -> String {
        self.sel(&format!("truth/ugv/{robot}"))
    }
    /// `atoc/<w>/ugv/<robot>/encoders`: [`crate::EncoderReading`].
    pub fn encoders(&self, robot: &Id) -> String {
        self.sel(&format!("ugv/{robot}/encoders"))
    }
    /// `atoc/<w>/ugv/<robot>/cmd`: [`crate::WheelCmd`].
    pub fn wheel_cmd(&self, robot: &Id) -> String {
        self.sel(&format!("ugv/{robot}/cmd"))
    }
    /// `atoc/<w>/camera/<cam>/ugv/<robot>`: [`crate::CameraUgv`].
    pub fn camera_ugv(&self, cam: &Id, robot: &Id) -> String {
        self.sel(&format!("camera/{cam}/ugv/{robot}"))
    }
    /// `atoc/<w>/camera/<cam>/uav`: [`crate::CameraUav`].
    pub fn camera_uav(&self, cam: &Id) -> String {
        self.sel(&format!("camera/{cam}/uav"))
    }
    /// `atoc/<w>/camera/*/image`: every camera's frames.
    pub fn camera_image_all(&self) -> String {
        self.sel("camera/*/image")
    }
    /// `atoc/<w>/camera/<cam>/image`: [`crate::CameraImage`] (decimated frames).
    pub fn camera_image(&self, cam: &Id) -> String {
        self.sel(&format!("camera/{cam}/image"))
    }
    /// `atoc/<w>/nmpc/solve/<node>`: queryable, [`crate::SolveRequest`] → [`crate::SolveReply`].
    pub fn nmpc_solve(&self, node: &Id) -> String {
        self.sel(&format!("nmpc/solve/{node}"))
    }
    /// `atoc/<w>/compute/<node>/load`: [`crate::NodeLoad`].
    pub fn compute_load(&self, node: &Id) -> String {
        self.sel(&format!("compute/{node}/load"))
    }
    /// `atoc/<w>/agent/<robot>/decision`: [`crate::Decision`].
    pub fn decision(&self, robot: &Id) -> String {
        self.sel(&format!("agent/{robot}/decision"))
    }
    /// `atoc/<w>/clock`: [`crate::ClockTick`].
    pub fn clock(&self) -> String {
        self.key(&KeyKind::Clock)
    }
    /// `atoc/<w>/alive/<role>/<id>`: liveliness token.
    pub fn alive(&self, role: Role, id: &Id) -> String {
        self.sel(&format!("alive/{role}/{id}"))
    }

    // Wildcard selectors.

    /// `atoc/<w>/**`: everything in the world.
    pub fn all(&self) -> String {
        self.sel("**")
    }
    /// `atoc/<w>/truth/**`: the UAV's and every UGV's truth.
    pub fn truth_all(&self) -> String {
        self.sel("truth/**")
    }
    /// `atoc/<w>/truth/ugv/*`
    pub fn truth_ugv_all(&self) -> String {
        self.sel("truth/ugv/*")
    }
    /// `atoc/<w>/ugv/*/encoders`
    pub fn encoders_all(&self) -> String {
        self.sel("ugv/*/encoders")
    }
    /// `atoc/<w>/ugv/*/cmd`
    pub fn wheel_cmd_all(&self) -> String {
        self.sel("ugv/*/cmd")
    }
    /// `atoc/<w>/camera/**`: every camera estimate.
    pub fn camera_all(&self) -> String {
        self.sel("camera/**")
    }
    /// `atoc/<w>/camera/*/ugv/*`
    pub fn camera_ugv_all(&self) -> String {
        self.sel("camera/*/ugv/*")
    }
    /// `atoc/<w>/camera/*/ugv/<robot>`: every camera's estimate of one robot.
    pub fn camera_ugv_of(&self, robot: &Id) -> String {
        self.sel(&format!("camera/*/ugv/{robot}"))
    }
    /// `atoc/<w>/camera/<cam>/ugv/*`: one camera's estimates of every robot.
    pub fn camera_ugv_from(&self, cam: &Id) -> String {
        self.sel(&format!("camera/{cam}/ugv/*"))
    }
    /// `atoc/<w>/camera/*/uav`
    pub fn camera_uav_all(&self) -> String {
        self.sel("camera/*/uav")
    }
    /// `atoc/<w>/nmpc/solve/*`. Zenoh does not balance queries: pick one node's key for a
    /// `get`; this selector is for observers.
    pub fn nmpc_solve_all(&self) -> String {
        self.sel("nmpc/solve/*")
    }
    /// `atoc/<w>/compute/*/load`
    pub fn compute_load_all(&self) -> String {
        self.sel("compute/*/load")
    }
    /// `atoc/<w>/agent/*/decision`
    pub fn decision_all(&self) -> String {
        self.sel("agent/*/decision")
    }
    /// `atoc/<w>/alive/**`: every liveliness token.
    pub fn alive_all(&self) -> String {
        self.sel("alive/**")
    }
    /// `atoc/<w>/alive/<role>/*`: e.g. every compute node.
    pub fn alive_role(&self, role: Role) -> String {
        self.sel(&format!("alive/{role}/*"))
    }

    /// `role`'s liveliness tokens on every world, `atoc/*/alive/<role>/*` (to tell a user
    /// which world the services they started did join).
    pub fn alive_role_any_world(role: Role) -> String {
        format!("{ROOT}/*/alive/{role}/*")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(s: &str) -> Id {
        Id::new(s).unwrap()
    }

    #[test]
    fn builders_spell_the_documented_keys() {
        let k = Keys::new("w1").unwrap();
        let (r, c, n) = (id("r1"), id("c0"), id("n2"));
        assert_eq!(k.truth_uav(), "atoc/w1/truth/uav");
        assert_eq!(k.truth_ugv(&r), "atoc/w1/truth/ugv/r1");
        assert_eq!(k.encoders(&r), "atoc/w1/ugv/r1/encoders");
        assert_eq!(k.wheel_cmd(&r), "atoc/w1/ugv/r1/cmd");
        assert_eq!(k.camera_ugv(&c, &r), "atoc/w1/camera/c0/ugv/r1");
        assert_eq!(k.camera_uav(&c), "atoc/w1/camera/c0/uav");
        assert_eq!(k.nmpc_solve(&n), "atoc/w1/nmpc/solve/n2");
        assert_eq!(k.compute_load(&n), "atoc/w1/compute/n2/load");
        assert_eq!(k.decision(&r), "atoc/w1/agent/r1/decision");
        assert_eq!(k.clock(), "atoc/w1/clock");
        assert_eq!(
            k.alive(Role::ComputeNode, &n),
            "atoc/w1/alive/compute-node/n2"
        );
        assert_eq!(
            k.alive_role(Role::ComputeNode),
            "atoc/w1/alive/compute-node/*"
        );
        assert_eq!(k.truth_ugv_all(), "atoc/w1/truth/ugv/*");
    }

    #[test]
    fn parse_rejects_wrong_shapes() {
        for bad in [
            "",
            "atoc",
            "atoc/w",
            "other/w/clock",
            "atoc/w/truth",
            "atoc/w/truth/ugv",
            "atoc/w/truth/ugv/r1/x",
            "atoc/w/clock/",
            "atoc/w/ugv/r1/speed",
            "atoc/w/camera/c/ugv",
        ] {
            assert!(
                matches!(
                    parse_key(bad),
                    Err(KeyError::NotAtoc(_) | KeyError::Unrecognized(_) | KeyError::EmptyId)
                ),
                "{bad:?} -> {:?}",
                parse_key(bad)
            );
        }
        assert_eq!(
            parse_key("atoc/w/alive/robot/x"),
            Err(KeyError::UnknownRole("robot".into()))
        );
        assert!(matches!(
            parse_key("atoc/w/truth/ugv/*"),
            Err(KeyError::ForbiddenChar { ch: '*', .. })
        ));
        assert_eq!(
            Keys::new("a").unwrap().parse("atoc/b/clock"),
            Err(KeyError::WrongWorld {
                expected: "a".into(),
                got: "b".into()
            })
        );
    }
}
