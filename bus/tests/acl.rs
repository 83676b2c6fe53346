//! The generated access control: zenoh accepts it as its `access_control` configuration, and
//! it allows exactly the principals' grants, each by a rule of its own policy.

use atoc_bus::acl::access_control;
use atoc_protocol::{Id, Keys, Principal};

fn roster() -> (Keys, Vec<Principal>) {
    let id = |s: &str| Id::new(s).unwrap();
    let ps = vec![
        Principal::WorldSim,
        Principal::ComputeNode {
            node: id("n0"),
            camera: id("c0"),
        },
        Principal::Agent { robot: id("r0") },
        Principal::Observer { name: id("o") },
    ];
    (Keys::new("w").unwrap(), ps)
}

#[test]
fn zenoh_takes_the_generated_access_control() {
    let (keys, ps) = roster();
    let acl = access_control(&keys, &ps);
    let mut cfg = zenoh::Config::default();
    cfg.insert_json5("access_control", &acl.to_string())
        .expect("zenoh refuses the generated access control");
    let back: serde_json::Value =
        serde_json::from_str(&cfg.get_json("access_control").unwrap()).unwrap();
    assert_eq!(back["enabled"], true);
    assert_eq!(back["default_permission"], "deny");
}

#[test]
fn every_policy_names_its_own_subject_and_only_its_rules() {
    let (keys, ps) = roster();
    let acl = access_control(&keys, &ps);
    let rules = acl["rules"].as_array().unwrap();
    let policies = acl["policies"].as_array().unwrap();
    assert_eq!(policies.len(), ps.len());
    let mut used = 0;
    for (p, policy) in ps.iter().zip(policies) {
        let cn = p.common_name();
        assert_eq!(policy["subjects"], serde_json::json!([cn]));
        let subject = acl["subjects"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["id"] == cn.as_str())
            .unwrap();
        assert_eq!(subject["cert_common_names"], serde_json::json!([cn]));
        let ids = policy["rules"].as_array().unwrap();
        used += ids.len();
        for id in ids {
            let rule = rules.iter().find(|r| &r["id"] == id).unwrap();
            assert_eq!(rule["permission"], "allow");
            let expr = rule["key_exprs"][0].as_str().unwrap();
            assert!(
                p.grants(&keys).iter().any(|g| g.key_expr == expr),
                "{cn}: rule {rule} grants no key of the table"
            );
            // The observer is never allowed to write, serve or query.
            if matches!(p, Principal::Observer { .. }) && rule["flows"][0] == "ingress" {
                for m in rule["messages"].as_array().unwrap() {
                    let m = m.as_str().unwrap();
                    assert!(
                        [
                            "declare_subscriber",
                            "declare_liveliness_subscriber",
                            "liveliness_query"
                        ]
                        .contains(&m),
                        "observer may {m} on {expr}"
                    );
                }
            }
        }
    }
    assert_eq!(used, rules.len(), "a rule no policy uses");
}
