//! Keys: builders and parser agree, selectors match exactly the keys they name.

use atoc_protocol::*;
use proptest::prelude::*;

use crate::strategies::id;

fn role() -> impl Strategy<Value = Role> {
    prop::sample::select(Role::ALL.to_vec())
}

fn key_kind() -> impl Strategy<Value = KeyKind> {
    prop_oneof![
        Just(KeyKind::TruthUav),
        id().prop_map(|robot| KeyKind::TruthUgv { robot }),
        id().prop_map(|robot| KeyKind::Encoders { robot }),
        id().prop_map(|robot| KeyKind::WheelCmd { robot }),
        (id(), id()).prop_map(|(cam, robot)| KeyKind::CameraUgv { cam, robot }),
        id().prop_map(|cam| KeyKind::CameraUav { cam }),
        id().prop_map(|cam| KeyKind::CameraImage { cam }),
        id().prop_map(|node| KeyKind::NmpcSolve { node }),
        id().prop_map(|node| KeyKind::ComputeLoad { node }),
        id().prop_map(|robot| KeyKind::Decision { robot }),
        Just(KeyKind::Clock),
        (role(), id()).prop_map(|(role, id)| KeyKind::Alive { role, id }),
    ]
}

/// The per-key builder method, called directly.
fn built(keys: &Keys, kind: &KeyKind) -> String {
    match kind {
        KeyKind::TruthUav => keys.truth_uav(),
        KeyKind::TruthUgv { robot } => keys.truth_ugv(robot),
        KeyKind::Encoders { robot } => keys.encoders(robot),
        KeyKind::WheelCmd { robot } => keys.wheel_cmd(robot),
        KeyKind::CameraUgv { cam, robot } => keys.camera_ugv(cam, robot),
        KeyKind::CameraUav { cam } => keys.camera_uav(cam),
        KeyKind::CameraImage { cam } => keys.camera_image(cam),
        KeyKind::NmpcSolve { node } => keys.nmpc_solve(node),
        KeyKind::ComputeLoad { node } => keys.compute_load(node),
        KeyKind::Decision { robot } => keys.decision(robot),
        KeyKind::Clock => keys.clock(),
        KeyKind::Alive { role, id } => keys.alive(*role, id),
    }
}

/// The family selectors that must match `kind`'s key, and every family selector.
fn selectors(keys: &Keys, kind: &KeyKind) -> (Vec<String>, Vec<String>) {
    let all = vec![
        keys.truth_all(),
        keys.truth_ugv_all(),
        keys.encoders_all(),
        keys.wheel_cmd_all(),
        keys.camera_all(),
        keys.camera_ugv_all(),
        keys.camera_uav_all(),
        keys.camera_image_all(),
        keys.nmpc_solve_all(),
        keys.compute_load_all(),
        keys.decision_all(),
        keys.alive_all(),
    ];
    let mine = match kind {
        KeyKind::TruthUav => vec![keys.truth_all()],
        KeyKind::TruthUgv { .. } => vec![keys.truth_all(), keys.truth_ugv_all()],
        KeyKind::Encoders { .. } => vec![keys.encoders_all()],
        KeyKind::WheelCmd { .. } => vec![keys.wheel_cmd_all()],
        KeyKind::CameraUgv { robot, .. } => vec![
            keys.camera_all(),
            keys.camera_ugv_all(),
            keys.camera_ugv_of(robot),
        ],
        KeyKind::CameraUav { .. } => vec![keys.camera_all(), keys.camera_uav_all()],
        KeyKind::CameraImage { .. } => vec![keys.camera_all(), keys.camera_image_all()],
        KeyKind::NmpcSolve { .. } => vec![keys.nmpc_solve_all()],
        KeyKind::ComputeLoad { .. } => vec![keys.compute_load_all()],
        KeyKind::Decision { .. } => vec![keys.decision_all()],
        KeyKind::Clock => vec![],
        KeyKind::Alive { role, .. } => vec![keys.alive_all(), keys.alive_role(*role)],
    };
    (mine, all)
}

proptest! {
    #[test]
    fn build_then_parse_is_identity(world in id(), kind in key_kind()) {
        let keys = Keys::for_world(world.clone());
        let key = keys.key(&kind);
        prop_assert_eq!(&built(&keys, &kind), &key);
        prop_assert_eq!(parse_key(&key), Ok(ParsedKey { world: world.clone(), kind: kind.clone() }));
        prop_assert_eq!(keys.parse(&key), Ok(kind.clone()));
        let prefix = format!("atoc/{world}/");
        prop_assert!(key.starts_with(&prefix));
    }

    #[test]
    fn selectors_match_their_keys_only(world in id(), other in id(), kind in key_kind()) {
        let keys = Keys::for_world(world);
        let key = keys.key(&kind);
        let (mine, all) = selectors(&keys, &kind);
        for s in &all {
            prop_assert_eq!(expr_matches(s, &key), mine.contains(s), "{} vs {}", s, key);
        }
        prop_assert!(expr_matches(&keys.all(), &key));
        // Another world's selectors never match.
        prop_assume!(other != *keys.world());
        let theirs = Keys::for_world(other);
        prop_assert!(!expr_matches(&theirs.all(), &key));
        let wrong_world = matches!(theirs.parse(&key), Err(KeyError::WrongWorld { .. }));
        prop_assert!(wrong_world);
    }

    /// Keys assembled from real and bad chunks: parsing never panics, and what parses is
    /// exactly what the builder would write.
    #[test]
    fn parse_never_panics_and_success_is_canonical(chunks in prop::collection::vec(prop::sample::select(vec![
        "atoc", "atoc", "w", "truth", "uav", "ugv", "r1", "encoders", "cmd", "camera", "nmpc",
        "solve", "compute", "load", "agent", "decision", "clock", "alive", "router", "world-sim",
        "compute-node", "*", "**", "", "a b", "@x", "$*", "x?y",
    ]), 0..7)) {
        let s = chunks.join("/");
        if let Ok(p) = parse_key(&s) {
            prop_assert_eq!(Keys::for_world(p.world).key(&p.kind), s);
        }
    }

    /// A forbidden character in any id position makes the key unparsable.
    #[test]
    fn forbidden_chars_in_any_id_are_refused(
        kind in key_kind(),
        ch in prop::sample::select(vec!['*', '$', '?', '#', ' ', '\t']),
        world_pos in any::<bool>(),
    ) {
        let keys = Keys::new("w").unwrap();
        let key = keys.key(&kind);
        let bad = if world_pos {
            key.replacen("atoc/w/", &format!("atoc/w{ch}/"), 1)
        } else {
            // Poison the last chunk if it is an id, else the world.
            match kind {
                KeyKind::TruthUav | KeyKind::Clock | KeyKind::Encoders { .. }
                | KeyKind::WheelCmd { .. } | KeyKind::CameraUav { .. }
                | KeyKind::CameraImage { .. }
                | KeyKind::ComputeLoad { .. } | KeyKind::Decision { .. } =>
                    key.replacen("atoc/w/", &format!("atoc/{ch}w/"), 1),
                _ => format!("{key}{ch}"),
            }
        };
        let refused = matches!(parse_key(&bad), Err(KeyError::ForbiddenChar { ch: c, .. }) if c == ch);
        prop_assert!(refused, "{}", bad);
    }
}

#[test]
fn key_kinds_name_their_messages() {
    let r = Id::new("r").unwrap();
    assert_eq!(
        KeyKind::TruthUav.message_kind(),
        Some(MessageKind::TruthUav)
    );
    assert_eq!(
        KeyKind::Encoders { robot: r.clone() }.message_kind(),
        Some(MessageKind::EncoderReading)
    );
    assert_eq!(
        KeyKind::NmpcSolve { node: r.clone() }.message_kind(),
        Some(MessageKind::SolveRequest)
    );
    assert_eq!(
        KeyKind::Alive {
            role: Role::Agent,
            id: r
        }
        .message_kind(),
        None
    );
    assert_eq!(KeyKind::Clock.message_kind(), Some(MessageKind::ClockTick));
    assert_eq!(
        KeyKind::CameraImage {
            cam: Id::new("c").unwrap()
        }
        .message_kind(),
        Some(MessageKind::CameraImage)
    );
}

#[test]
fn roles_spell_and_parse() {
    for r in Role::ALL {
        assert_eq!(r.as_str().parse::<Role>(), Ok(r));
        // The serde name is the key chunk too (for configs).
        assert_eq!(
            serde_json::to_string(&r).unwrap(),
            format!("\"{}\"", r.as_str())
        );
    }
    assert_eq!(
        Role::ALL.map(Role::as_str),
        ["world-sim", "compute-node", "agent", "router"]
    );
}

#[test]
fn keys_new_validates_the_world() {
    assert_eq!(Keys::new(""), Err(KeyError::EmptyId));
    assert!(matches!(
        Keys::new("a/b"),
        Err(KeyError::ForbiddenChar { ch: '/', .. })
    ));
    assert_eq!(Keys::new("w").unwrap().prefix(), "atoc/w");
}

#[test]
fn the_examples_hold_one_key_of_every_kind_and_each_parses_back() {
    let ex = KeyKind::examples();
    let ordinals: Vec<usize> = ex.iter().map(KeyKind::ordinal).collect();
    assert_eq!(ordinals, (0..KeyKind::COUNT).collect::<Vec<_>>());
    let keys = Keys::new("w").unwrap();
    for kind in ex {
        assert_eq!(parse_key(&keys.key(&kind)).unwrap().kind, kind);
    }
}
