//! Golden payloads: one fixed sample of each message, its exact postcard bytes and JSON text.
//! Postcard is positional, so reordering, retyping or inserting a field changes these bytes;
//! every sample uses distinct values so that swapping two same-typed fields does too.

use atoc_protocol::*;

fn id(s: &str) -> Id {
    Id::new(s).unwrap()
}

/// One sample per kind, in `MessageKind::ALL` order.
pub fn samples() -> Vec<Message> {
    vec![
        TruthUav {
            stamp_ns: 40_000_000,
            position_m: [1.0, 2.0, 3.0],
            attitude_rad: [0.5, 0.25, -1.5],
            velocity_mps: [4.0, 5.0, 6.0],
            body_rate_radps: [-0.5, 0.125, 2.5],
        }
        .into(),
        TruthUgv {
            stamp_ns: 80_000_000,
            robot: id("r1"),
            state: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
        }
        .into(),
        EncoderReading {
            stamp_ns: 7,
            robot: id("r1"),
            angle_r_rad: 1.5,
            angle_l_rad: -2.5,
        }
        .into(),
        WheelCmd {
            robot: id("r1"),
            seq: 3,
            stamp_ns: 200,
            omega_dr_radps: 10.5,
            omega_dl_radps: -4.25,
            delay_ns: 1000,
        }
        .into(),
        CameraUgv {
            stamp_ns: 9,
            cam: id("c0"),
            robot: id("r1"),
            x_m: 1.0,
            y_m: 2.0,
            theta_rad: 3.0,
            vx_mps: 4.0,
            vy_mps: 5.0,
        }
        .into(),
        CameraUav {
            stamp_ns: 11,
            cam: id("c0"),
            x_m: 1.0,
            y_m: 2.0,
            theta_rad: 3.0,
            v_mps: 4.0,
            omega_radps: 5.0,
            z_m: 6.0,
            valid: true,
        }
        .into(),
        SolveRequest {
            request_id: 42,
            robot: id("r1"),
            stamp_ns: 1_000,
            horizon: Horizon::new(2).unwrap(),
            state: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
            target: [10.0, 11.0, 12.0, 13.0, 14.0],
            warm_start: Some(vec![0.5, 1.5, 2.5, 3.5]),
            deadline_ns: 30_000_000,
            problem: 0x0123_4567_89ab_cdef,
        }
        .into(),
        SolveReply {
            request_id: 42,
            node: id("n1"),
            outcome: SolveOutcome::Solved {
                inputs: vec![1.5, -1.5],
                cost: 0.75,
                status: SolveStatus {
                    exit: SolveExit::TimeBudget,
                    iterations: 6,
                    residual: 0.001,
                    solve_time_s: 0.0125,
                },
            },
        }
        .into(),
        NodeLoad {
            stamp_ns: 5,
            node: id("n1"),
            queue_len: 1,
            capacity: 8,
            workers: 4,
            busy_workers: 2,
            solved: 100,
            rejected: 3,
            busy_replies: 7,
        }
        .into(),
        Decision {
            stamp_ns: 120,
            robot: id("r1"),
            cmd_seq: 9,
            horizon: Horizon::new(30),
            placement: Placement::Remote { node: id("n1") },
            outcome: DecisionOutcome::FallbackOnboard,
            predicted_time_s: Some(0.02),
            actual_time_s: 0.035,
            cost: None,
            predictions: vec![HorizonPrediction {
                horizon: Horizon::new(10).unwrap(),
                omega_dr_radps: 1.0,
                omega_dl_radps: 2.0,
                time_s: 0.5,
                cost: 3.0,
            }],
            fallback_reason: Some("late".into()),
            counters: DecisionCounters {
                steps: 1,
                onboard_solves: 2,
                remote_requests: 3,
                remote_fresh: 4,
                remote_late: 5,
                remote_busy: 6,
                remote_rejected: 7,
                remote_no_reply: 8,
                fallback_onboard: 9,
                held_previous: 10,
            },
        }
        .into(),
        ClockTick {
            stamp_ns: 80_000_000,
            step: 2,
            period_ns: 40_000_000,
        }
        .into(),
        CameraImage {
            stamp_ns: 13,
            cam: id("c0"),
            width: 2,
            height: 1,
            encoding: "mono8".into(),
            step: 2,
            data: vec![7, 200],
        }
        .into(),
    ]
}

const GOLDEN: &[(MessageKind, &str, &str)] = &[
    (
        MessageKind::TruthUav,
        concat!(
            "020080b48913000000000000f03f000000000000004000000000000008400000",
            "00000000e03f000000000000d03f000000000000f8bf00000000000010400000",
            "0000000014400000000000001840000000000000e0bf000000000000c03f0000",
            "000000000440",
        ),
        r#"{"version":2,"message":{"TruthUav":{"stamp_ns":40000000,"position_m":[1.0,2.0,3.0],"attitude_rad":[0.5,0.25,-1.5],"velocity_mps":[4.0,5.0,6.0],"body_rate_radps":[-0.5,0.125,2.5]}}}"#,
    ),
    (
        MessageKind::TruthUgv,
        concat!(
            "020180e89226027231000000000000f03f000000000000004000000000000008",
            "400000000000001040000000000000144000000000000018400000000000001c",
            "4000000000000020400000000000002240",
        ),
        r#"{"version":2,"message":{"TruthUgv":{"stamp_ns":80000000,"robot":"r1","state":[1.0,2.0,3.0,4.0,5.0,6.0,7.0,8.0,9.0]}}}"#,
    ),
    (
        MessageKind::EncoderReading,
        "020207027231000000000000f83f00000000000004c0",
        r#"{"version":2,"message":{"EncoderReading":{"stamp_ns":7,"robot":"r1","angle_r_rad":1.5,"angle_l_rad":-2.5}}}"#,
    ),
    (
        MessageKind::WheelCmd,
        "020302723103c801000000000000254000000000000011c0e807",
        r#"{"version":2,"message":{"WheelCmd":{"robot":"r1","seq":3,"stamp_ns":200,"omega_dr_radps":10.5,"omega_dl_radps":-4.25,"delay_ns":1000}}}"#,
    ),
    (
        MessageKind::CameraUgv,
        concat!(
            "020409026330027231000000000000f03f000000000000004000000000000008",
            "4000000000000010400000000000001440",
        ),
        r#"{"version":2,"message":{"CameraUgv":{"stamp_ns":9,"cam":"c0","robot":"r1","x_m":1.0,"y_m":2.0,"theta_rad":3.0,"vx_mps":4.0,"vy_mps":5.0}}}"#,
    ),
    (
        MessageKind::CameraUav,
        concat!(
            "02050b026330000000000000f03f000000000000004000000000000008400000",
            "0000000010400000000000001440000000000000184001",
        ),
        r#"{"version":2,"message":{"CameraUav":{"stamp_ns":11,"cam":"c0","x_m":1.0,"y_m":2.0,"theta_rad":3.0,"v_mps":4.0,"omega_radps":5.0,"z_m":6.0,"valid":true}}}"#,
    ),
    (
        MessageKind::SolveRequest,
        concat!(
            "02062a027231e80702000000000000f03f000000000000004000000000000008",
            "400000000000001040000000000000144000000000000018400000000000001c",
            "4000000000000020400000000000002240000000000000244000000000000026",
            "4000000000000028400000000000002a400000000000002c4001040000000000",
            "00e03f000000000000f83f00000000000004400000000000000c408087a70e",
            "ef9bafcdf8acd19101",
        ),
        r#"{"version":2,"message":{"SolveRequest":{"request_id":42,"robot":"r1","stamp_ns":1000,"horizon":2,"state":[1.0,2.0,3.0,4.0,5.0,6.0,7.0,8.0,9.0],"target":[10.0,11.0,12.0,13.0,14.0],"warm_start":[0.5,1.5,2.5,3.5],"deadline_ns":30000000,"problem":81985529216486895}}}"#,
    ),
    (
        MessageKind::SolveReply,
        concat!(
            "02072a026e310002000000000000f83f000000000000f8bf000000000000e83f",
            "0206fca9f1d24d62503f9a9999999999893f",
        ),
        r#"{"version":2,"message":{"SolveReply":{"request_id":42,"node":"n1","outcome":{"Solved":{"inputs":[1.5,-1.5],"cost":0.75,"status":{"exit":"TimeBudget","iterations":6,"residual":0.001,"solve_time_s":0.0125}}}}}}"#,
    ),
    (
        MessageKind::NodeLoad,
        "020805026e3101080402640307",
        r#"{"version":2,"message":{"NodeLoad":{"stamp_ns":5,"node":"n1","queue_len":1,"capacity":8,"workers":4,"busy_workers":2,"solved":100,"rejected":3,"busy_replies":7}}}"#,
    ),
    (
        MessageKind::Decision,
        concat!(
            "02097802723109011e01026e3101017b14ae47e17a943fec51b81e85eba13f0001",
            "0a000000000000f03f0000000000000040000000000000e03f00000000000008",
            "4001046c6174650102030405060708090a",
        ),
        r#"{"version":2,"message":{"Decision":{"stamp_ns":120,"robot":"r1","cmd_seq":9,"horizon":30,"placement":{"Remote":{"node":"n1"}},"outcome":"FallbackOnboard","predicted_time_s":0.02,"actual_time_s":0.035,"cost":null,"predictions":[{"horizon":10,"omega_dr_radps":1.0,"omega_dl_radps":2.0,"time_s":0.5,"cost":3.0}],"fallback_reason":"late","counters":{"steps":1,"onboard_solves":2,"remote_requests":3,"remote_fresh":4,"remote_late":5,"remote_busy":6,"remote_rejected":7,"remote_no_reply":8,"fallback_onboard":9,"held_previous":10}}}}"#,
    ),
    (
        MessageKind::ClockTick,
        "020a80e892260280b48913",
        r#"{"version":2,"message":{"ClockTick":{"stamp_ns":80000000,"step":2,"period_ns":40000000}}}"#,
    ),
    (
        MessageKind::CameraImage,
        "020b0d0263300201056d6f6e6f38020207c8",
        r#"{"version":2,"message":{"CameraImage":{"stamp_ns":13,"cam":"c0","width":2,"height":1,"encoding":"mono8","step":2,"data":[7,200]}}}"#,
    ),
];

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

#[test]
fn every_kind_has_a_golden_sample() {
    let kinds: Vec<MessageKind> = GOLDEN.iter().map(|g| g.0).collect();
    assert_eq!(kinds, MessageKind::ALL);
    let sample_kinds: Vec<MessageKind> = samples().iter().map(Message::kind).collect();
    assert_eq!(sample_kinds, MessageKind::ALL);
}

#[test]
fn postcard_bytes_are_pinned() {
    for (m, (kind, want, _)) in samples().iter().zip(GOLDEN) {
        let bytes = encode(m, WireFormat::Postcard);
        assert_eq!(hex(&bytes), *want, "{kind}");
        assert_eq!(&decode(&bytes, WireFormat::Postcard).unwrap(), m, "{kind}");
    }
}

#[test]
fn json_text_is_pinned() {
    for (m, (kind, _, want)) in samples().iter().zip(GOLDEN) {
        let bytes = encode(m, WireFormat::Json);
        assert_eq!(std::str::from_utf8(&bytes).unwrap(), *want, "{kind}");
        assert_eq!(
            &decode(want.as_bytes(), WireFormat::Json).unwrap(),
            m,
            "{kind}"
        );
    }
}

/// The layout written out from postcard's rules (varint integers, length-prefixed strings,
/// little-endian f64, variant index as varint), independent of serde: version 2, variant 3.
#[test]
fn wheel_cmd_layout_matches_postcard_rules() {
    let mut want = vec![0x02, 0x03, 0x02, b'r', b'1', 0x03, 0xc8, 0x01];
    want.extend_from_slice(&10.5f64.to_le_bytes());
    want.extend_from_slice(&(-4.25f64).to_le_bytes());
    want.extend_from_slice(&[0xe8, 0x07]);
    assert_eq!(encode(&samples()[3], WireFormat::Postcard), want);
}
