//! Malformed, mismatched and invalid payloads: typed errors, never panics.

use atoc_protocol::*;
use proptest::collection::vec;
use proptest::prelude::*;

use crate::golden::samples;
use crate::strategies::*;

/// `decode_as::<T>` for the `T` named by `kind`, reporting the decoded kind.
fn decode_as_kind(
    bytes: &[u8],
    format: WireFormat,
    kind: MessageKind,
) -> Result<MessageKind, DecodeError> {
    fn go<T: Payload>(b: &[u8], f: WireFormat) -> Result<MessageKind, DecodeError> {
        decode_as::<T>(b, f).map(|_| T::KIND)
    }
    match kind {
        MessageKind::TruthUav => go::<TruthUav>(bytes, format),
        MessageKind::TruthUgv => go::<TruthUgv>(bytes, format),
        MessageKind::EncoderReading => go::<EncoderReading>(bytes, format),
        MessageKind::WheelCmd => go::<WheelCmd>(bytes, format),
        MessageKind::CameraUgv => go::<CameraUgv>(bytes, format),
        MessageKind::CameraUav => go::<CameraUav>(bytes, format),
        MessageKind::SolveRequest => go::<SolveRequest>(bytes, format),
        MessageKind::SolveReply => go::<SolveReply>(bytes, format),
        MessageKind::NodeLoad => go::<NodeLoad>(bytes, format),
        MessageKind::Decision => go::<Decision>(bytes, format),
        MessageKind::ClockTick => go::<ClockTick>(bytes, format),
        MessageKind::CameraImage => go::<CameraImage>(bytes, format),
    }
}

/// Every entry point on arbitrary input; a success must be a valid message.
fn decode_everything(bytes: &[u8], encoding: &str) -> Result<(), TestCaseError> {
    for format in [WireFormat::Postcard, WireFormat::Json] {
        if let Ok(m) = decode(bytes, format) {
            prop_assert_eq!(m.validate(), Ok(()));
        }
        let _ = decode_unvalidated(bytes, format);
        for &k in MessageKind::ALL {
            let _ = decode_as_kind(bytes, format, k);
        }
    }
    let _ = decode_with_encoding(bytes, encoding);
    Ok(())
}

fn postcard_with_version(version_varint: &[u8], m: &Message) -> Vec<u8> {
    let mut b = version_varint.to_vec();
    b.extend_from_slice(&encode(m, WireFormat::Postcard)[1..]);
    b
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn random_bytes_never_panic(bytes in vec(any::<u8>(), 0..300), enc in ".{0,40}") {
        decode_everything(&bytes, &enc)?;
    }

    /// Version 1 and a real variant tag, then noise: reaches every message's field decoding.
    #[test]
    fn noise_after_a_valid_header_never_panics(tag in 0u8..11, tail in vec(any::<u8>(), 0..300)) {
        let mut bytes = vec![1, tag];
        bytes.extend_from_slice(&tail);
        decode_everything(&bytes, POSTCARD_ENCODING)?;
    }

    /// Random text that looks like our JSON.
    #[test]
    fn json_like_noise_never_panics(s in r#"\{"version":2,"message":\{"[A-Za-z]{0,14}":[\[\]\{\}",:0-9a-z.e+-]{0,80}\}\}"#) {
        decode_everything(s.as_bytes(), JSON_ENCODING)?;
    }

    /// Flipping, truncating and extending a real payload never panics; a strict prefix never
    /// decodes (both encodings are self-delimiting); an appended byte is `TrailingBytes`
    /// (JSON: unless it is whitespace).
    #[test]
    fn mutated_payloads(
        m in message(),
        format in format(),
        pos in any::<prop::sample::Index>(),
        xor in 1u8..=255,
        extra in prop_oneof![Just(b' '), Just(b'\n'), any::<u8>()],
    ) {
        let good = encode(&m, format);
        let i = pos.index(good.len());
        let mut flipped = good.clone();
        flipped[i] ^= xor;
        decode_everything(&flipped, format.encoding_str())?;

        let cut = &good[..i];
        prop_assert!(decode(cut, format).is_err(), "prefix of {} bytes decoded", i);

        let mut longer = good.clone();
        longer.push(extra);
        let got = decode(&longer, format);
        if format == WireFormat::Json && extra.is_ascii_whitespace() && extra != 0x0c {
            prop_assert_eq!(got, Ok(m));
        } else {
            prop_assert_eq!(got, Err(DecodeError::TrailingBytes { count: 1 }));
        }
    }

    /// Any version but the current one is refused before the body is looked at.
    #[test]
    fn other_versions_are_refused(m in message(), v in any::<u64>()) {
        prop_assume!(v != u64::from(PROTOCOL_VERSION));
        let mut varint = Vec::new();
        let mut x = v;
        loop {
            let b = (x & 0x7f) as u8;
            x >>= 7;
            if x == 0 { varint.push(b); break; }
            varint.push(b | 0x80);
        }
        let unknown = DecodeError::UnknownVersion { got: v, supported: PROTOCOL_VERSION };
        prop_assert_eq!(decode(&postcard_with_version(&varint, &m), WireFormat::Postcard), Err(unknown.clone()));
        let json = format!(r#"{{"version":{v},"message":"anything"}}"#);
        prop_assert_eq!(decode(json.as_bytes(), WireFormat::Json), Err(unknown));
    }
}

#[test]
fn trailing_bytes_are_counted() {
    for m in samples() {
        let mut b = encode(&m, WireFormat::Postcard);
        b.extend_from_slice(&[0, 0, 0]);
        assert_eq!(
            decode(&b, WireFormat::Postcard),
            Err(DecodeError::TrailingBytes { count: 3 })
        );
        let mut j = encode(&m, WireFormat::Json);
        j.extend_from_slice(b" {}\n");
        assert_eq!(
            decode(&j, WireFormat::Json),
            Err(DecodeError::TrailingBytes { count: 4 })
        );
    }
}

#[test]
fn empty_payloads_are_malformed() {
    for f in [WireFormat::Postcard, WireFormat::Json] {
        assert!(matches!(decode(b"", f), Err(DecodeError::Malformed(_))));
    }
    assert!(matches!(
        decode(b"  \n", WireFormat::Json),
        Err(DecodeError::Malformed(_))
    ));
}

#[test]
fn wrong_type_names_both_kinds() {
    for m in samples() {
        for f in [WireFormat::Postcard, WireFormat::Json] {
            let bytes = encode(&m, f);
            for &k in MessageKind::ALL {
                let got = decode_as_kind(&bytes, f, k);
                if k == m.kind() {
                    assert_eq!(got, Ok(k));
                } else {
                    assert_eq!(
                        got,
                        Err(DecodeError::WrongType {
                            expected: k,
                            got: m.kind()
                        })
                    );
                }
                // A schema suffix that names another type is refused too.
                let enc = f.encoding(Some(k));
                let got = decode_with_encoding(&bytes, &enc).map(|m| m.kind());
                if k == m.kind() {
                    assert_eq!(got, Ok(k));
                } else {
                    assert_eq!(
                        got,
                        Err(DecodeError::WrongType {
                            expected: k,
                            got: m.kind()
                        })
                    );
                }
            }
        }
    }
}

#[test]
fn encoding_strings_map_both_ways() {
    use WireFormat::*;
    assert_eq!(Postcard.encoding(None), "application/postcard");
    assert_eq!(Json.encoding(None), "application/json");
    assert_eq!(
        Json.encoding(Some(MessageKind::TruthUav)),
        "application/json;TruthUav"
    );
    for f in [Postcard, Json] {
        assert_eq!(WireFormat::from_encoding(f.encoding_str()), Ok((f, None)));
        for &k in MessageKind::ALL {
            assert_eq!(
                WireFormat::from_encoding(&f.encoding(Some(k))),
                Ok((f, Some(k)))
            );
        }
    }
    assert_eq!(WireFormat::from_encoding("text/json"), Ok((Json, None)));
    for bad in [
        "",
        "zenoh/bytes",
        "text/plain",
        "application/cbor",
        "application/json;Nope",
        "application/json;",
        "application/postcard;truthuav",
        "APPLICATION/JSON",
    ] {
        assert_eq!(
            WireFormat::from_encoding(bad),
            Err(DecodeError::UnknownEncoding(bad.into())),
            "{bad:?}"
        );
        assert!(matches!(
            decode_with_encoding(&encode(&samples()[0], Json), bad),
            Err(DecodeError::UnknownEncoding(_))
        ));
    }
    assert_eq!("json".parse::<WireFormat>(), Ok(Json));
    assert_eq!("postcard".parse::<WireFormat>(), Ok(Postcard));
    assert_eq!(WireFormat::default(), Postcard);
    assert!("yaml".parse::<WireFormat>().is_err());
}

/// Each sample with one float made non-finite, and the field the error must name.
fn poisoned(bad: f64) -> Vec<(Message, MessageKind, &'static str, Option<usize>)> {
    let s = samples();
    let mut out = Vec::new();
    let mut push = |m: Message, field, index| {
        let k = m.kind();
        out.push((m, k, field, index));
    };
    for (i, m) in s.into_iter().enumerate() {
        let mut m = m;
        let (field, index) = match (&mut m, i) {
            (Message::TruthUav(x), _) => {
                x.velocity_mps[2] = bad;
                ("velocity_mps", Some(2))
            }
            (Message::TruthUgv(x), _) => {
                x.state[4] = bad;
                ("state", Some(4))
            }
            (Message::EncoderReading(x), _) => {
                x.angle_l_rad = bad;
                ("angle_l_rad", None)
            }
            (Message::WheelCmd(x), _) => {
                x.omega_dr_radps = bad;
                ("omega_dr_radps", None)
            }
            (Message::CameraUgv(x), _) => {
                x.vy_mps = bad;
                ("vy_mps", None)
            }
            (Message::CameraUav(x), _) => {
                x.z_m = bad;
                ("z_m", None)
            }
            (Message::SolveRequest(x), _) => {
                x.warm_start.as_mut().unwrap()[3] = bad;
                ("warm_start", Some(3))
            }
            (Message::SolveReply(x), _) => {
                let SolveOutcome::Solved { status, .. } = &mut x.outcome else {
                    unreachable!()
                };
                status.residual = bad;
                ("residual", None)
            }
            (Message::Decision(x), _) => {
                x.predictions[0].cost = bad;
                ("predictions.cost", Some(0))
            }
            (Message::NodeLoad(_) | Message::ClockTick(_) | Message::CameraImage(_), _) => {
                continue; // no floats
            }
        };
        push(m, field, index);
    }
    out
}

#[test]
fn non_finite_floats_are_typed_errors() {
    let e = ValidationError::NonFinite {
        message: MessageKind::SolveRequest,
        field: "warm_start",
        index: Some(3),
    };
    assert_eq!(e.to_string(), "SolveRequest.warm_start[3] is not finite");
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let cases = poisoned(bad);
        assert_eq!(cases.len(), 9);
        for (m, kind, field, index) in cases {
            let want = ValidationError::NonFinite {
                message: kind,
                field,
                index,
            };
            assert_eq!(m.validate(), Err(want.clone()));
            assert_eq!(encode_checked(&m, WireFormat::Postcard), Err(want.clone()));
            // Postcard carries NaN bit-exactly: decode must refuse it, and say where.
            let bytes = encode(&m, WireFormat::Postcard);
            assert_eq!(
                decode(&bytes, WireFormat::Postcard),
                Err(DecodeError::Invalid(want))
            );
            assert!(decode_unvalidated(&bytes, WireFormat::Postcard).is_ok());
            // JSON writes non-finite as null, which is no number.
            let json = encode(&m, WireFormat::Json);
            assert!(
                matches!(
                    decode(&json, WireFormat::Json),
                    Err(DecodeError::Malformed(_))
                ),
                "{kind}"
            );
        }
    }
    // Overflowing literals and NaN spellings are not numbers either.
    for lit in ["1e999", "NaN", "Infinity", "-inf"] {
        let j = format!(
            r#"{{"version":2,"message":{{"EncoderReading":{{"stamp_ns":1,"robot":"r","angle_r_rad":{lit},"angle_l_rad":0.0}}}}}}"#
        );
        assert!(
            matches!(
                decode(j.as_bytes(), WireFormat::Json),
                Err(DecodeError::Malformed(_))
            ),
            "{lit}"
        );
    }
}

#[test]
fn inconsistent_values_are_out_of_range() {
    let s = samples();
    let Message::SolveRequest(req) = s[6].clone() else {
        panic!()
    };
    let Message::SolveReply(rep) = s[7].clone() else {
        panic!()
    };
    let Message::NodeLoad(load) = s[8].clone() else {
        panic!()
    };
    let Message::ClockTick(tick) = s[10].clone() else {
        panic!()
    };
    let Message::Decision(dec) = s[9].clone() else {
        panic!()
    };
    let bad: Vec<(Message, &str)> = vec![
        (
            SolveRequest {
                warm_start: Some(vec![0.0; 3]),
                ..req.clone()
            }
            .into(),
            "warm_start",
        ),
        (
            SolveRequest {
                horizon: Horizon::new(3).unwrap(),
                ..req.clone()
            }
            .into(),
            "warm_start",
        ),
        (
            SolveReply {
                outcome: SolveOutcome::Solved {
                    inputs: vec![1.0, 2.0, 3.0],
                    cost: 0.0,
                    status: SolveStatus {
                        exit: SolveExit::Converged,
                        iterations: 1,
                        residual: 0.0,
                        solve_time_s: 0.0,
                    },
                },
                ..rep.clone()
            }
            .into(),
            "inputs",
        ),
        (
            SolveReply {
                outcome: SolveOutcome::Solved {
                    inputs: vec![],
                    cost: 0.0,
                    status: SolveStatus {
                        exit: SolveExit::Converged,
                        iterations: 1,
                        residual: 0.0,
                        solve_time_s: 0.0,
                    },
                },
                ..rep.clone()
            }
            .into(),
            "inputs",
        ),
        (
            SolveReply {
                outcome: SolveOutcome::Solved {
                    inputs: vec![1.0, 2.0],
                    cost: 0.0,
                    status: SolveStatus {
                        exit: SolveExit::Converged,
                        iterations: 1,
                        residual: 0.0,
                        solve_time_s: -1e-3,
                    },
                },
                ..rep
            }
            .into(),
            "solve_time_s",
        ),
        (
            NodeLoad {
                busy_workers: 5,
                ..load.clone()
            }
            .into(),
            "busy_workers",
        ),
        (
            NodeLoad {
                queue_len: 9,
                ..load
            }
            .into(),
            "queue_len",
        ),
        (
            ClockTick {
                period_ns: 0,
                ..tick
            }
            .into(),
            "period_ns",
        ),
        (
            Decision {
                actual_time_s: -0.5,
                ..dec.clone()
            }
            .into(),
            "actual_time_s",
        ),
    ];
    for (m, field) in bad {
        for f in [WireFormat::Postcard, WireFormat::Json] {
            let bytes = encode(&m, f);
            match decode(&bytes, f) {
                Err(DecodeError::Invalid(ValidationError::OutOfRange {
                    message,
                    field: got,
                    ..
                })) => {
                    assert_eq!(message, m.kind());
                    assert_eq!(got, field);
                }
                other => panic!("{field}: {other:?}"),
            }
            // A compute node can still read the request id to answer `Rejected`.
            assert_eq!(decode_unvalidated(&bytes, f), Ok(m.clone()));
        }
    }
}

#[test]
fn json_is_strict_about_fields_and_types() {
    let good = r#"{"version":2,"message":{"ClockTick":{"stamp_ns":1,"step":2,"period_ns":3}}}"#;
    assert!(decode(good.as_bytes(), WireFormat::Json).is_ok());
    for bad in [
        // unknown field in the message, in the envelope, a second variant key
        r#"{"version":2,"message":{"ClockTick":{"stamp_ns":1,"step":2,"period_ns":3,"x":0}}}"#,
        r#"{"version":2,"extra":0,"message":{"ClockTick":{"stamp_ns":1,"step":2,"period_ns":3}}}"#,
        r#"{"version":2,"message":{"ClockTick":{"stamp_ns":1,"step":2,"period_ns":3},"TruthUav":{}}}"#,
        // missing field, wrong type, negative unsigned, duplicate field
        r#"{"version":2,"message":{"ClockTick":{"stamp_ns":1,"step":2}}}"#,
        r#"{"version":2,"message":{"ClockTick":{"stamp_ns":"1","step":2,"period_ns":3}}}"#,
        r#"{"version":2,"message":{"ClockTick":{"stamp_ns":-1,"step":2,"period_ns":3}}}"#,
        r#"{"version":2,"message":{"ClockTick":{"stamp_ns":1,"stamp_ns":1,"step":2,"period_ns":3}}}"#,
        // unknown message type, no version, version not a number, not an object
        r#"{"version":2,"message":{"Teleport":{}}}"#,
        r#"{"message":{"ClockTick":{"stamp_ns":1,"step":2,"period_ns":3}}}"#,
        r#"{"version":"1","message":{"ClockTick":{"stamp_ns":1,"step":2,"period_ns":3}}}"#,
        r#"[2]"#,
        // array of the wrong length
        r#"{"version":2,"message":{"TruthUgv":{"stamp_ns":1,"robot":"r","state":[1,2,3]}}}"#,
        // an id that is not a key chunk
        r#"{"version":2,"message":{"TruthUgv":{"stamp_ns":1,"robot":"a/b","state":[0,0,0,0,0,0,0,0,0]}}}"#,
    ] {
        assert!(
            matches!(
                decode(bad.as_bytes(), WireFormat::Json),
                Err(DecodeError::Malformed(_))
            ),
            "{bad} -> {:?}",
            decode(bad.as_bytes(), WireFormat::Json)
        );
    }
}

#[test]
fn postcard_refuses_bad_ids_bools_and_tags() {
    // TruthUgv with robot "a*": id validation runs inside decoding.
    let mut bytes = encode(&samples()[1], WireFormat::Postcard);
    let at = bytes.windows(3).position(|w| w == [2, b'r', b'1']).unwrap();
    bytes[at + 2] = b'*';
    assert!(matches!(
        decode(&bytes, WireFormat::Postcard),
        Err(DecodeError::Malformed(_))
    ));
    // CameraUav's last byte is the `valid` bool: 2 is no bool.
    let mut cam = encode(&samples()[5], WireFormat::Postcard);
    *cam.last_mut().unwrap() = 2;
    assert!(matches!(
        decode(&cam, WireFormat::Postcard),
        Err(DecodeError::Malformed(_))
    ));
    // Variant tag past the last message.
    let mut tag = encode(&samples()[10], WireFormat::Postcard);
    tag[1] = MessageKind::ALL.len() as u8;
    assert!(matches!(
        decode(&tag, WireFormat::Postcard),
        Err(DecodeError::Malformed(_))
    ));
}

/// A horizon of 0 cannot be built, and a payload carrying one is refused at decode, in both
/// formats, for the request and for a decision's predictions.
#[test]
fn horizon_zero_is_refused_at_decode() {
    assert_eq!(Horizon::new(0), None);
    assert!(Horizon::try_from(0usize).is_err());
    assert!(Horizon::try_from(70_000usize).is_err());
    let s = crate::golden::samples();
    for idx in [6, 9] {
        // The postcard byte that holds N: the one that differs between N = 1 and N = 2.
        let with = |n: u16| {
            let mut m = s[idx].clone();
            match &mut m {
                Message::SolveRequest(r) => {
                    r.horizon = Horizon::new(n).unwrap();
                    r.warm_start = None;
                }
                Message::Decision(d) => d.predictions[0].horizon = Horizon::new(n).unwrap(),
                _ => unreachable!(),
            }
            m
        };
        let (one, two) = (
            encode(&with(1), WireFormat::Postcard),
            encode(&with(2), WireFormat::Postcard),
        );
        let diff: Vec<usize> = (0..one.len()).filter(|&i| one[i] != two[i]).collect();
        assert_eq!(diff.len(), 1, "one byte holds N");
        let mut zero = one.clone();
        zero[diff[0]] = 0;
        // Postcard's error drops serde's message; JSON keeps it.
        assert!(matches!(
            decode(&zero, WireFormat::Postcard),
            Err(DecodeError::Malformed(_))
        ));
        let json = String::from_utf8(encode(&with(1), WireFormat::Json)).unwrap();
        let json = json.replacen("\"horizon\":1,", "\"horizon\":0,", 1);
        assert!(
            matches!(
                decode(json.as_bytes(), WireFormat::Json),
                Err(DecodeError::Malformed(ref e)) if e.contains("horizon")
            ),
            "{json}"
        );
    }
}

/// Each class of bad payload has its own counter name (the services count refusals by it).
#[test]
fn every_decode_error_names_its_reason() {
    let m = samples()[3].clone(); // a WheelCmd
    let good = encode(&m, WireFormat::Postcard);
    let reason = |bytes: &[u8], enc: &str| decode_with_encoding(bytes, enc).unwrap_err().reason();
    let pc = POSTCARD_ENCODING;
    assert_eq!(reason(&good[..good.len() - 1], pc), "malformed");
    let mut trailing = good.clone();
    trailing.push(0);
    assert_eq!(reason(&trailing, pc), "trailing_bytes");
    assert_eq!(
        reason(
            &postcard_with_version(&[PROTOCOL_VERSION as u8 + 1], &m),
            pc
        ),
        "wrong_version"
    );
    assert_eq!(reason(&good, "application/postcard;TruthUav"), "wrong_type");
    assert_eq!(reason(&good, "text/plain"), "unknown_encoding");
    let Message::WheelCmd(mut cmd) = m else {
        unreachable!()
    };
    cmd.omega_dl_radps = f64::NAN;
    let nan = encode(&Message::from(cmd), WireFormat::Postcard);
    assert_eq!(reason(&nan, pc), "non_finite");
    let tick = ClockTick {
        stamp_ns: 0,
        step: 0,
        period_ns: 0,
    };
    let zero = encode(&Message::from(tick), WireFormat::Postcard);
    assert_eq!(reason(&zero, pc), "out_of_range");
}
