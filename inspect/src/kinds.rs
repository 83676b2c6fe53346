//! Per message type: the payload struct as JSON (not the `Message` envelope), its JSON Schema,
//! and back from JSON by type name. The protocol's one list of types (`atoc_protocol::with_messages!`); the matches over `Message` and
//! `MessageKind` are exhaustive, so a new message type does not compile until it is listed.
//!
//! One exception: a camera frame ([`atoc_protocol::CameraImage`]) is recorded as Foxglove's
//! `foxglove.RawImage` (its schema name, its JSON Schema and its JSON: `timestamp`,
//! `frame_id`, base64 `data`), so Foxglove shows the channel as an image.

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
                if let Message::CameraImage(m) = self.0 {
                    return foxglove::RawImage::from(m).serialize(s);
                }
                match self.0 {
                    $(Message::$name(m) => m.serialize(s),)+
                }
            }
        }

        /// The JSON Schema (draft 2020-12, from `schemars`) of `kind`'s payload struct, every
        /// nested type inlined (no `$ref`: a consumer needs no reference resolver).
        pub fn json_schema(kind: MessageKind) -> schemars::Schema {
            if kind == MessageKind::CameraImage {
                return foxglove::raw_image_schema();
            }
            match kind {
                $(MessageKind::$name => inlined::<atoc_protocol::$name>(),)+
            }
        }

        /// A payload struct of type `kind` from its JSON, as a [`Message`] (not validated).
        pub fn from_json(kind: MessageKind, bytes: &[u8]) -> Result<Message, serde_json::Error> {
            if kind == MessageKind::CameraImage {
                let raw: foxglove::RawImage = serde_json::from_slice(bytes)?;
                return raw.into_message().map_err(serde::de::Error::custom);
            }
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

/// The schema name of `kind`'s channels: the type name, or `foxglove.RawImage` for frames.
pub fn schema_name(kind: MessageKind) -> &'static str {
    match kind {
        MessageKind::CameraImage => foxglove::RAW_IMAGE,
        other => other.as_str(),
    }
}

/// The message type of a channel's schema name (the inverse of [`schema_name`]).
pub fn kind_of_schema(name: &str) -> Option<MessageKind> {
    if name == foxglove::RAW_IMAGE {
        return Some(MessageKind::CameraImage);
    }
    name.parse().ok().filter(|k| *k != MessageKind::CameraImage)
}

/// Foxglove's `foxglove.RawImage` in its JSON encoding (the schema from Foxglove's published
/// JSON Schemas; bytes as base64).
mod foxglove {
    use atoc_protocol::{CameraImage, Id, Message};
    use base64::Engine;
    use base64::engine::general_purpose::STANDARD;
    use serde::{Deserialize, Serialize};

    pub const RAW_IMAGE: &str = "foxglove.RawImage";

    #[derive(Debug, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Time {
        pub sec: u64,
        pub nsec: u32,
    }

    #[derive(Debug, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct RawImage {
        pub timestamp: Time,
        /// The camera id.
        pub frame_id: String,
        pub width: u32,
        pub height: u32,
        pub encoding: String,
        pub step: u32,
        pub data: String,
    }

    impl From<&CameraImage> for RawImage {
        fn from(m: &CameraImage) -> Self {
            Self {
                timestamp: Time {
                    sec: m.stamp_ns / 1_000_000_000,
                    nsec: (m.stamp_ns % 1_000_000_000) as u32,
                },
                frame_id: m.cam.to_string(),
                width: m.width,
                height: m.height,
                encoding: m.encoding.clone(),
                step: m.step,
                data: STANDARD.encode(&m.data),
            }
        }
    }

    impl RawImage {
        pub fn into_message(self) -> Result<Message, String> {
            if self.timestamp.nsec >= 1_000_000_000 {
                return Err(format!("timestamp.nsec {} ≥ 1e9", self.timestamp.nsec));
            }
            let stamp_ns = self
                .timestamp
                .sec
                .checked_mul(1_000_000_000)
                .and_then(|ns| ns.checked_add(u64::from(self.timestamp.nsec)))
                .ok_or("timestamp past u64 nanoseconds")?;
            Ok(Message::from(CameraImage {
                stamp_ns,
                cam: Id::new(self.frame_id).map_err(|e| e.to_string())?,
                width: self.width,
                height: self.height,
                encoding: self.encoding,
                step: self.step,
                data: STANDARD.decode(self.data).map_err(|e| e.to_string())?,
            }))
        }
    }

    pub fn raw_image_schema() -> schemars::Schema {
        schemars::json_schema!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "foxglove.RawImage",
            "description": "A raw image",
            "type": "object",
            "properties": {
                "timestamp": {
                    "type": "object",
                    "title": "time",
                    "properties": {
                        "sec": {"type": "integer", "minimum": 0},
                        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}
                    },
                    "description": "Timestamp of image"
                },
                "frame_id": {"type": "string", "description": "Frame of reference for the image: the camera id"},
                "width": {"type": "integer", "minimum": 0, "description": "Image width"},
                "height": {"type": "integer", "minimum": 0, "description": "Image height"},
                "encoding": {"type": "string", "description": "Encoding of the raw image data (mono8)"},
                "step": {"type": "integer", "minimum": 0, "description": "Byte length of a single row"},
                "data": {"type": "string", "contentEncoding": "base64", "description": "Raw image data"}
            }
        })
    }
}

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
    fn a_frame_is_a_foxglove_raw_image_and_reads_back() {
        let frame = Message::from(atoc_protocol::CameraImage {
            stamp_ns: 3_000_000_007,
            cam: Id::new("cam0").unwrap(),
            width: 2,
            height: 2,
            encoding: "mono8".into(),
            step: 2,
            data: vec![0, 255, 16, 32],
        });
        let bytes = serde_json::to_vec(&PayloadJson(&frame)).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(v["timestamp"]["sec"], 3);
        assert_eq!(v["timestamp"]["nsec"], 7);
        assert_eq!(v["frame_id"], "cam0");
        assert_eq!(v["data"], "AP8QIA==", "base64 of 00 ff 10 20");
        assert_eq!(from_json(MessageKind::CameraImage, &bytes).unwrap(), frame);
        assert_eq!(schema_name(MessageKind::CameraImage), "foxglove.RawImage");
        // The atoc type name is not a schema of its own: a recording has one spelling.
        assert_eq!(kind_of_schema("CameraImage"), None);
        let bad = br#"{"timestamp":{"sec":0,"nsec":1000000000},"frame_id":"c","width":1,"height":1,"encoding":"mono8","step":1,"data":"AA=="}"#;
        assert!(from_json(MessageKind::CameraImage, bad).is_err());
    }

    #[test]
    fn every_kind_has_an_object_schema_naming_its_fields() {
        for &kind in MessageKind::ALL {
            let schema = serde_json::to_value(json_schema(kind)).unwrap();
            assert_eq!(schema["type"], "object", "{kind}: {schema}");
            assert_eq!(schema["title"], schema_name(kind), "{kind}");
            assert_eq!(kind_of_schema(schema_name(kind)), Some(kind));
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
