//! Property round trips: every message, both formats, through every decode entry point.

use atoc_protocol::*;
use proptest::prelude::*;

use crate::strategies::*;

const FORMATS: [WireFormat; 2] = [WireFormat::Postcard, WireFormat::Json];

/// Decodes `m` back through `decode`, `decode_as`, `decode_with_encoding` in both formats, and
/// checks bit-exactness by comparing postcard re-encodings (PartialEq misses -0.0 vs 0.0).
fn check<T: Payload + Clone + PartialEq + std::fmt::Debug>(m: T) -> Result<(), TestCaseError> {
    let msg: Message = m.clone().into();
    prop_assert_eq!(msg.validate(), Ok(()));
    prop_assert_eq!(T::from_message_ref(&msg), Some(&m));
    prop_assert_eq!(T::from_message(msg.clone()), Ok(m.clone()));
    let reference = encode(&msg, WireFormat::Postcard);
    for format in FORMATS {
        let bytes = encode(&msg, format);
        let back = decode(&bytes, format).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(&back, &msg);
        prop_assert_eq!(encode(&back, WireFormat::Postcard), reference.clone());
        prop_assert_eq!(decode_as::<T>(&bytes, format), Ok(m.clone()));
        let enc = encoding_for(&msg, format);
        prop_assert_eq!(WireFormat::from_encoding(&enc), Ok((format, Some(T::KIND))));
        prop_assert_eq!(decode_with_encoding(&bytes, &enc), Ok(msg.clone()));
        prop_assert_eq!(
            decode_as_with_encoding::<T>(&bytes, format.encoding_str()),
            Ok(m.clone())
        );
    }
    // Envelope shape: postcard starts with the version then the variant index; JSON names the
    // type as the message's only key.
    let tag = MessageKind::ALL.iter().position(|k| *k == T::KIND).unwrap();
    prop_assert_eq!(&reference[..2], &[PROTOCOL_VERSION as u8, tag as u8][..]);
    let json: serde_json::Value = serde_json::from_slice(&encode(&msg, WireFormat::Json)).unwrap();
    prop_assert_eq!(&json["version"], &serde_json::json!(PROTOCOL_VERSION));
    let inner = json["message"].as_object().unwrap();
    prop_assert_eq!(inner.len(), 1);
    prop_assert!(inner.contains_key(T::KIND.as_str()));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn truth_uav_roundtrips(m in truth_uav()) { check(m)?; }
    #[test]
    fn truth_ugv_roundtrips(m in truth_ugv()) { check(m)?; }
    #[test]
    fn encoder_reading_roundtrips(m in encoder_reading()) { check(m)?; }
    #[test]
    fn wheel_cmd_roundtrips(m in wheel_cmd()) { check(m)?; }
    #[test]
    fn camera_ugv_roundtrips(m in camera_ugv()) { check(m)?; }
    #[test]
    fn camera_uav_roundtrips(m in camera_uav()) { check(m)?; }
    #[test]
    fn solve_request_roundtrips(m in solve_request()) { check(m)?; }
    #[test]
    fn solve_reply_roundtrips(m in solve_reply()) { check(m)?; }
    #[test]
    fn node_load_roundtrips(m in node_load()) { check(m)?; }
    #[test]
    fn decision_roundtrips(m in decision()) { check(m)?; }
    #[test]
    fn clock_tick_roundtrips(m in clock_tick()) { check(m)?; }
    #[test]
    fn camera_image_roundtrips(m in camera_image()) { check(m)?; }

    /// `stamp_ns()` reports the message's own stamp field.
    #[test]
    fn stamp_matches_field(m in message()) {
        let json: serde_json::Value = serde_json::from_slice(&encode(&m, WireFormat::Json)).unwrap();
        let body = json["message"][m.kind().as_str()].clone();
        prop_assert_eq!(m.stamp_ns(), body["stamp_ns"].as_u64());
    }
}
