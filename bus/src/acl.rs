//! The router's access control, generated from the protocol's key table
//! ([`atoc_protocol::Principal::grants`]): zenoh's `access_control` configuration, default
//! deny, one subject per certificate common name and one rule set per principal.
//!
//! Each [`Op`] becomes the zenoh messages it needs in both directions. The router sees a
//! client's messages as *ingress* and what it forwards to the client as *egress*: a subscriber
//! must be allowed to declare its subscription (ingress) and to be sent the samples (egress
//! `put`); a publisher is sent the matching subscriptions (egress `declare_subscriber`) so that
//! its writes are routed.

use atoc_protocol::{Keys, Op, Principal};
use serde_json::{Value, json};

/// zenoh's ACL message names, per direction, for one grant.
fn messages(op: Op) -> (&'static [&'static str], &'static [&'static str]) {
    match op {
        Op::Put => (&["put", "delete"], &["declare_subscriber"]),
        Op::Subscribe => (&["declare_subscriber"], &["put", "delete"]),
        Op::Query => (&["query"], &["reply", "declare_queryable"]),
        Op::Serve => (&["declare_queryable", "reply"], &["query"]),
        Op::Token => (&["liveliness_token"], &[]),
        Op::WatchTokens => (
            &["declare_liveliness_subscriber", "liveliness_query"],
            &["liveliness_token"],
        ),
    }
}

/// The `access_control` object for the world of `keys` and these principals.
pub fn access_control(keys: &Keys, principals: &[Principal]) -> Value {
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for p in principals {
        let cn = p.common_name();
        let mut ids = Vec::new();
        for (i, g) in p.grants(keys).iter().enumerate() {
            let (ingress, egress) = messages(g.op);
            for (flow, msgs) in [("ingress", ingress), ("egress", egress)] {
                if msgs.is_empty() {
                    continue;
                }
                let id = format!("{cn}/{i}/{flow}");
                rules.push(json!({
                    "id": id,
                    "permission": "allow",
                    "flows": [flow],
                    "messages": msgs,
                    "key_exprs": [g.key_expr],
                }));
                ids.push(id);
            }
        }
        subjects.push(json!({ "id": cn, "cert_common_names": [cn] }));
        policies.push(json!({ "id": cn, "rules": ids, "subjects": [cn] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}
