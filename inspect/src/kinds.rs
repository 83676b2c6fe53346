//! Per message type: the payload struct as JSON (not the `Message` envelope), its JSON Schema,
//! and back from JSON by type name. The protocol's one list of types (`atoc_protocol::with_messages!`); the matches over `Message` and
//! `MessageKind` are exhaustive, so a new message type does not compile until it is listed.

use atoc_protocol::{Message, MessageKind};
use serde::{Serialize, Serializer};

/// Serializes the payload struct inside a [`Message`] (e.g. the `WheelCmd`, not
/// `{"WheelCmd": …}`): what `atoc echo` prints as `message` and a recording stores.
#[derive(Debug, Clone, Copy)]
pub struct PayloadJson<'a>(pub &'a Message);

macro_rules! per_kind {
    ($($name:ident),+ $(,)?) => {
        impl Serialize for PayloadJson<'_> {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                match self.0 {
                    $(Message::$name(m) => m.serialize(s),)+
                }
            }
        }

        /// The JSON Schema (draft 2020-12, from `schemars`) of `kind`'s payload struct, every
        /// nested type inlined (no `$ref`: a consumer needs no reference resolver).
        pub fn json_schema(kind: MessageKind) -> schemars::Schema {
            match kind {
                $(MessageKind::$name => inlined::<atoc_protocol::$name>(),)+
            }
        }

        /// A payload struct of type `kind` from its JSON, as a [`Message`] (not validated).
        pub fn from_json(kind: MessageKind, bytes: &[u8]) -> Result<Message, serde_json::Error> {
            Ok(match kind {
                $(MessageKind::$name => {
                    Message::from(serde_json::from_slice::<atoc_protocol::$name>(bytes)?)
                })+
            })
        }
    };
}

fn inlined<T: schemars::JsonSchema>() -> schemars::Schema {
    schemars::generate::SchemaSettings::draft2020_12()
        .with(|s| s.inline_subschemas = true)
        .into_generator()
        .into_root_schema_for::<T>()
}

atoc_protocol::with_messages!(per_kind);

#[cfg(test)]
mod tests {
    use super::*;
    use atoc_protocol::{ClockTick, Id, WheelCmd};

    #[test]
    fn payload_json_is_the_inner_struct_and_reads_back() {
        let cmd = WheelCmd {
            robot: Id::new("ugv0").unwrap(),
            seq: 7,
            stamp_ns: 40_000_000,
            omega_dr_radps: 1.25,
            omega_dl_radps: -0.5,
            delay_ns: 3,
        };
        let msg = Message::from(cmd);
        let bytes = serde_json::to_vec(&PayloadJson(&msg)).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(v["robot"], "ugv0");
        assert_eq!(v["seq"], 7);
        assert!(v.get("WheelCmd").is_none(), "no envelope: {v}");
        assert_eq!(from_json(MessageKind::WheelCmd, &bytes).unwrap(), msg);
        // Another type's bytes are refused (unknown fields).
        assert!(from_json(MessageKind::ClockTick, &bytes).is_err());
        let tick = Message::from(ClockTick {
            stamp_ns: 1,
            step: 2,
            period_ns: 3,
        });
        let bytes = serde_json::to_vec(&PayloadJson(&tick)).unwrap();
        assert_eq!(from_json(MessageKind::ClockTick, &bytes).unwrap(), tick);
    }

    #[test]
    fn every_kind_has_an_object_schema_naming_its_fields() {
        for &kind in MessageKind::ALL {
            let schema = serde_json::to_value(json_schema(kind)).unwrap();
            assert_eq!(schema["type"], "object", "{kind}: {schema}");
            assert_eq!(schema["title"], kind.as_str(), "{kind}");
            assert!(schema["$schema"].as_str().is_some(), "{kind}: no $schema");
            let text = schema.to_string();
            assert!(
                !text.contains("$ref") && !text.contains("$defs"),
                "{kind}: {text}"
            );
            assert!(
                schema["properties"]
                    .as_object()
                    .is_some_and(|p| !p.is_empty()),
                "{kind}: no properties"
            );
        }
        let cmd = serde_json::to_value(json_schema(MessageKind::WheelCmd)).unwrap();
        let mut props: Vec<&str> = cmd["properties"]
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        props.sort_unstable();
        assert_eq!(
            props,
            [
                "delay_ns",
                "omega_dl_radps",
                "omega_dr_radps",
                "robot",
                "seq",
                "stamp_ns"
            ]
        );
        assert_eq!(cmd["additionalProperties"], false, "deny_unknown_fields");
    }
}
