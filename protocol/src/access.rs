//! Who may do what on which key: the key table (crate docs) as data, from which the router's
//! access control is generated (`atoc certs`; zenoh's `access_control`, default deny).
//!
//! A [`Principal`] is a client as the router knows it: the common name of its certificate
//! ([`Principal::common_name`]). [`Principal::grants`] lists what it may do, as key expressions
//! built by [`Keys`]: every row of [`TABLE`] says which party writes a key and which parties
//! read it, so the key table is written once.
//!
//! | principal | common name | may |
//! |---|---|---|
//! | world-sim | `world-sim` | put truth, clock, encoders; read every robot's commands |
//! | compute node `n` with camera `c` | `compute-node.n` | serve `nmpc/solve/n`; put `camera/c/**` and `compute/n/load`; read truth and clock |
//! | agent of robot `r` | `agent.r` | put `ugv/r/cmd` and `agent/r/decision`; query `nmpc/solve/*`; read its encoders, camera estimates, loads, clock |
//! | observer `o` | `observer.o` | read every key of the world, and the liveliness tokens |
//!
//! Every principal but the observer declares its own liveliness token (`alive/<role>/<id>`)
//! and every one may watch the world's tokens (`alive/**`).

use std::fmt;
use std::str::FromStr;

use crate::id::Id;
use crate::keys::{KeyError, Keys, Role};

/// A client of the router, named by its certificate's common name.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Principal {
    WorldSim,
    /// A compute node and the camera it hosts (its estimates are `camera/<camera>/…`).
    ComputeNode {
        node: Id,
        camera: Id,
    },
    Agent {
        robot: Id,
    },
    /// Reads everything, writes nothing (`atoc echo`, `atoc record`, dashboards).
    Observer {
        name: Id,
    },
}

/// What a grant allows on its key expression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Op {
    /// Publish samples.
    Put,
    /// Subscribe to samples.
    Subscribe,
    /// Send queries and receive their replies.
    Query,
    /// Declare a queryable and reply to the queries it gets.
    Serve,
    /// Declare a liveliness token.
    Token,
    /// Subscribe to and query liveliness tokens.
    WatchTokens,
}

/// One permission: `op` on the key expression `key_expr`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Grant {
    pub op: Op,
    pub key_expr: String,
}

/// Which principals a row of [`TABLE`] applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Party {
    WorldSim,
    ComputeNode,
    Agent,
    Observer,
}

/// The ids a row's key is built from: the principal's own where it has them, else `*`
/// (a reader that may read every robot's key reads them with a wildcard).
#[derive(Debug, Clone, Copy)]
pub struct Scope<'a> {
    pub robot: Option<&'a Id>,
    pub node: Option<&'a Id>,
    pub camera: Option<&'a Id>,
}

/// One key of the key table: how to spell it for a scope, who writes it (and how), who
/// reads it.
pub struct Row {
    pub name: &'static str,
    pub key: fn(&Keys, Scope<'_>) -> String,
    pub writer: Party,
    pub write: Op,
    /// Readers and whether each reads only its own ids' key (`true`) or every one (`false`).
    pub readers: &'static [(Party, bool)],
}

/// The key table. Readers by [`Op::Subscribe`], except the solve key, which agents
/// [`Op::Query`]. The observer reads everything through [`Keys::all`] (see `grants`).
pub const TABLE: &[Row] = &[
    Row {
        name: "truth",
        key: |k, _| k.truth_all(),
        writer: Party::WorldSim,
        write: Op::Put,
        readers: &[(Party::ComputeNode, false)],
    },
    Row {
        name: "clock",
        key: |k, _| k.clock(),
        writer: Party::WorldSim,
        write: Op::Put,
        readers: &[(Party::ComputeNode, false), (Party::Agent, false)],
    },
    Row {
        name: "encoders",
        key: |k, s| s.robot.map_or_else(|| k.encoders_all(), |r| k.encoders(r)),
        writer: Party::WorldSim,
        write: Op::Put,
        readers: &[(Party::Agent, true)],
    },
    Row {
        name: "wheel command",
        key: |k, s| {
            s.robot
                .map_or_else(|| k.wheel_cmd_all(), |r| k.wheel_cmd(r))
        },
        writer: Party::Agent,
        write: Op::Put,
        readers: &[(Party::WorldSim, false)],
    },
    Row {
        name: "camera robot estimate",
        key: |k, s| match (s.camera, s.robot) {
            (Some(c), _) => k.camera_ugv_from(c),
            (None, Some(r)) => k.camera_ugv_of(r),
            (None, None) => k.camera_ugv_all(),
        },
        writer: Party::ComputeNode,
        write: Op::Put,
        readers: &[(Party::Agent, true)],
    },
    Row {
        name: "camera quadrotor estimate",
        key: |k, s| {
            s.camera
                .map_or_else(|| k.camera_uav_all(), |c| k.camera_uav(c))
        },
        writer: Party::ComputeNode,
        write: Op::Put,
        readers: &[(Party::Agent, false)],
    },
    Row {
        name: "camera frame",
        key: |k, s| {
            s.camera
                .map_or_else(|| k.camera_image_all(), |c| k.camera_image(c))
        },
        writer: Party::ComputeNode,
        write: Op::Put,
        readers: &[],
    },
    Row {
        name: "solve",
        key: |k, s| {
            s.node
                .map_or_else(|| k.nmpc_solve_all(), |n| k.nmpc_solve(n))
        },
        writer: Party::ComputeNode,
        write: Op::Serve,
        readers: &[(Party::Agent, false)],
    },
    Row {
        name: "node load",
        key: |k, s| {
            s.node
                .map_or_else(|| k.compute_load_all(), |n| k.compute_load(n))
        },
        writer: Party::ComputeNode,
        write: Op::Put,
        readers: &[(Party::Agent, false)],
    },
    Row {
        name: "decision",
        key: |k, s| s.robot.map_or_else(|| k.decision_all(), |r| k.decision(r)),
        writer: Party::Agent,
        write: Op::Put,
        readers: &[],
    },
];

/// A common name that names no principal.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PrincipalError {
    #[error(
        "unknown principal {0:?}: expected world-sim, compute-node.NODE, agent.ROBOT or observer.NAME"
    )]
    Unknown(String),
    #[error("principal {cn:?}: {source}")]
    BadId { cn: String, source: KeyError },
}

impl Principal {
    pub fn party(&self) -> Party {
        match self {
            Principal::WorldSim => Party::WorldSim,
            Principal::ComputeNode { .. } => Party::ComputeNode,
            Principal::Agent { .. } => Party::Agent,
            Principal::Observer { .. } => Party::Observer,
        }
    }

    /// The certificate common name: `world-sim`, `compute-node.<node>`, `agent.<robot>`,
    /// `observer.<name>`. A compute node's camera is not in its name: the router's policy
    /// (made from the same roster as the certificates) binds it.
    pub fn common_name(&self) -> String {
        match self {
            Principal::WorldSim => "world-sim".to_owned(),
            Principal::ComputeNode { node, .. } => format!("compute-node.{node}"),
            Principal::Agent { robot } => format!("agent.{robot}"),
            Principal::Observer { name } => format!("observer.{name}"),
        }
    }

    /// Its liveliness token, if it declares one.
    fn token(&self, keys: &Keys) -> Option<String> {
        let world = keys.world().clone();
        Some(match self {
            Principal::WorldSim => keys.alive(Role::WorldSim, &world),
            Principal::ComputeNode { node, .. } => keys.alive(Role::ComputeNode, node),
            Principal::Agent { robot } => keys.alive(Role::Agent, robot),
            Principal::Observer { .. } => return None,
        })
    }

    fn scope(&self) -> Scope<'_> {
        let none = Scope {
            robot: None,
            node: None,
            camera: None,
        };
        match self {
            Principal::ComputeNode { node, camera } => Scope {
                node: Some(node),
                camera: Some(camera),
                ..none
            },
            Principal::Agent { robot } => Scope {
                robot: Some(robot),
                ..none
            },
            Principal::WorldSim | Principal::Observer { .. } => none,
        }
    }

    /// Everything this principal may do in the world of `keys`, sorted.
    pub fn grants(&self, keys: &Keys) -> Vec<Grant> {
        let party = self.party();
        let own = self.scope();
        let mut out = Vec::new();
        let mut grant = |op, key_expr| out.push(Grant { op, key_expr });
        for row in TABLE {
            if row.writer == party {
                grant(row.write, (row.key)(keys, own));
            }
            for &(reader, own_only) in row.readers {
                if reader != party {
                    continue;
                }
                let scope = if own_only {
                    own
                } else {
                    Scope {
                        robot: None,
                        node: None,
                        camera: None,
                    }
                };
                let op = if row.write == Op::Serve {
                    Op::Query
                } else {
                    Op::Subscribe
                };
                grant(op, (row.key)(keys, scope));
            }
        }
        if party == Party::Observer {
            grant(Op::Subscribe, keys.all());
        }
        if let Some(token) = self.token(keys) {
            grant(Op::Token, token);
        }
        grant(Op::WatchTokens, keys.alive_all());
        out.sort();
        out.dedup();
        out
    }
}

impl fmt::Display for Principal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.common_name())
    }
}

impl FromStr for Principal {
    type Err = PrincipalError;

    /// Parses a common name. A compute node's camera is its node id's default camera name
    /// unless given as `compute-node.NODE:CAMERA` (the roster's spelling, never a CN).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let id = |v: &str| {
            Id::new(v).map_err(|source| PrincipalError::BadId {
                cn: s.to_owned(),
                source,
            })
        };
        if s == "world-sim" {
            return Ok(Principal::WorldSim);
        }
        let (kind, rest) = s
            .split_once('.')
            .ok_or_else(|| PrincipalError::Unknown(s.to_owned()))?;
        match kind {
            "compute-node" => {
                let (node, camera) = rest.split_once(':').ok_or_else(|| {
                    PrincipalError::Unknown(format!("{s} (a node needs its camera: NODE:CAMERA)"))
                })?;
                Ok(Principal::ComputeNode {
                    node: id(node)?,
                    camera: id(camera)?,
                })
            }
            "agent" => Ok(Principal::Agent { robot: id(rest)? }),
            "observer" => Ok(Principal::Observer { name: id(rest)? }),
            _ => Err(PrincipalError::Unknown(s.to_owned())),
        }
    }
}

/// Whether the key expression `expr` (chunks, `*` one chunk, `**` any number, 0 included)
/// matches the concrete key `key`: zenoh's rules for the expressions atoc uses, for tests and
/// tools (zenoh does the real matching).
pub fn expr_matches(expr: &str, key: &str) -> bool {
    fn go(e: &[&str], k: &[&str]) -> bool {
        match (e.first(), k.first()) {
            (None, None) => true,
            (Some(&"**"), _) => go(&e[1..], k) || (!k.is_empty() && go(e, &k[1..])),
            (Some(&"*"), Some(_)) => go(&e[1..], &k[1..]),
            (Some(a), Some(b)) => a == b && go(&e[1..], &k[1..]),
            _ => false,
        }
    }
    let e: Vec<&str> = expr.split('/').collect();
    let k: Vec<&str> = key.split('/').collect();
    go(&e, &k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::keys::{KeyKind, parse_key};

    fn id(s: &str) -> Id {
        Id::new(s).unwrap()
    }

    fn may(p: &Principal, keys: &Keys, op: Op, key: &str) -> bool {
        p.grants(keys)
            .iter()
            .any(|g| g.op == op && expr_matches(&g.key_expr, key))
    }

    fn roster() -> (Keys, Vec<Principal>) {
        let keys = Keys::new("w").unwrap();
        let ps = vec![
            Principal::WorldSim,
            Principal::ComputeNode {
                node: id("n0"),
                camera: id("c0"),
            },
            Principal::ComputeNode {
                node: id("n1"),
                camera: id("c1"),
            },
            Principal::Agent { robot: id("r0") },
            Principal::Agent { robot: id("r1") },
            Principal::Observer { name: id("o") },
        ];
        (keys, ps)
    }

    #[test]
    fn every_key_has_exactly_one_writer_and_the_observer_writes_nothing() {
        let (keys, ps) = roster();
        for kind in KeyKind::examples() {
            let key = keys.key(&kind);
            assert_eq!(parse_key(&key).unwrap().kind, kind);
            let writers: Vec<_> = ps
                .iter()
                .filter(|p| {
                    [Op::Put, Op::Serve, Op::Token]
                        .into_iter()
                        .any(|op| may(p, &keys, op, &key))
                })
                .collect();
            assert_eq!(writers.len(), 1, "{key}: writers {writers:?}");
            let o = &ps[5];
            for op in [Op::Put, Op::Serve, Op::Token, Op::Query] {
                assert!(!may(o, &keys, op, &key), "observer may {op:?} {key}");
            }
            assert!(may(o, &keys, Op::Subscribe, &key) || key.contains("/alive/"));
        }
    }

    #[test]
    fn an_agent_commands_only_its_own_robot() {
        let (keys, ps) = roster();
        let (r0, r1) = (&ps[3], &ps[4]);
        let cmd0 = keys.wheel_cmd(&id("r0"));
        assert!(may(r0, &keys, Op::Put, &cmd0));
        assert!(!may(r1, &keys, Op::Put, &cmd0));
        assert!(may(&ps[0], &keys, Op::Subscribe, &cmd0));
        assert!(may(r0, &keys, Op::Query, &keys.nmpc_solve(&id("n1"))));
        assert!(!may(r0, &keys, Op::Serve, &keys.nmpc_solve(&id("n1"))));
        assert!(may(r0, &keys, Op::Subscribe, &keys.encoders(&id("r0"))));
        assert!(!may(r0, &keys, Op::Subscribe, &keys.encoders(&id("r1"))));
        assert!(!may(r0, &keys, Op::Put, &keys.truth_uav()));
        assert!(!may(
            r0,
            &keys,
            Op::Token,
            &keys.alive(Role::Agent, &id("r1"))
        ));
    }

    #[test]
    fn a_node_serves_and_publishes_only_under_its_own_ids() {
        let (keys, ps) = roster();
        let n0 = &ps[1];
        assert!(may(n0, &keys, Op::Serve, &keys.nmpc_solve(&id("n0"))));
        assert!(!may(n0, &keys, Op::Serve, &keys.nmpc_solve(&id("n1"))));
        assert!(may(n0, &keys, Op::Put, &keys.camera_uav(&id("c0"))));
        assert!(!may(n0, &keys, Op::Put, &keys.camera_uav(&id("c1"))));
        assert!(may(n0, &keys, Op::Subscribe, &keys.truth_ugv(&id("r7"))));
        assert!(!may(n0, &keys, Op::Put, &keys.wheel_cmd(&id("r0"))));
    }

    #[test]
    fn every_principal_reads_what_it_is_sent_and_other_worlds_are_out() {
        let (keys, ps) = roster();
        let other = Keys::new("x").unwrap();
        for p in &ps {
            for g in p.grants(&keys) {
                assert!(g.key_expr.starts_with("atoc/w/"), "{g:?}");
            }
            assert!(!may(p, &keys, Op::Subscribe, &other.clock()));
        }
        // What each writer puts, some reader may subscribe to (no orphan keys) except decisions,
        // which only observers read.
        for kind in KeyKind::examples() {
            let key = keys.key(&kind);
            let readers = ps[..5]
                .iter()
                .filter(|p| {
                    [Op::Subscribe, Op::Query]
                        .iter()
                        .any(|&op| may(p, &keys, op, &key))
                })
                .count();
            // Decisions and frames are for observers; UAV truth for world-sim's own scoring.
            let decision = matches!(
                kind,
                KeyKind::Decision { .. } | KeyKind::TruthUav | KeyKind::CameraImage { .. }
            ) || matches!(kind, KeyKind::Alive { .. });
            assert!(readers > 0 || decision, "{key} has no reader");
        }
    }

    #[test]
    fn common_names_round_trip() {
        for s in [
            "world-sim",
            "agent.ugv0",
            "observer.me",
            "compute-node.n0:c0",
        ] {
            let p: Principal = s.parse().unwrap();
            let back = match &p {
                Principal::ComputeNode { camera, .. } => format!("{}:{camera}", p.common_name()),
                _ => p.common_name(),
            };
            assert_eq!(back, s);
        }
        for bad in [
            "",
            "agent",
            "agent.",
            "robot.r",
            "compute-node.n0",
            "agent.a/b",
        ] {
            assert!(bad.parse::<Principal>().is_err(), "{bad}");
        }
    }

    #[test]
    fn expression_matching() {
        assert!(expr_matches("a/*/c", "a/b/c"));
        assert!(!expr_matches("a/*/c", "a/b/d/c"));
        assert!(expr_matches("a/**", "a/b/d/c"));
        assert!(expr_matches("a/**/c", "a/c"));
        assert!(!expr_matches("a/b", "a/b/c"));
    }
}
