//! proptest strategies for every message, plus one fixed sample of each.

use atoc_protocol::*;
use proptest::collection::vec;
use proptest::prelude::*;

/// Any finite f64 of either sign, subnormals and zeros included.
pub fn finite() -> impl Strategy<Value = f64> {
    use prop::num::f64::*;
    POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO
}

pub fn arr<const N: usize>() -> impl Strategy<Value = [f64; N]> {
    prop::array::uniform(finite())
}

/// Valid ids, including non-ASCII and inner '@'.
pub fn id() -> impl Strategy<Value = Id> {
    "[a-zA-Z0-9_.é-][a-zA-Z0-9_.@:é-]{0,15}".prop_map(|s| Id::new(s).unwrap())
}

/// `2n` finite inputs, n ≥ 1.
pub fn inputs() -> impl Strategy<Value = Vec<f64>> {
    (1usize..40).prop_flat_map(|n| vec(finite(), 2 * n))
}

pub fn truth_uav() -> impl Strategy<Value = TruthUav> {
    (any::<u64>(), arr::<3>(), arr::<3>(), arr::<3>(), arr::<3>()).prop_map(|(t, p, a, v, w)| {
        TruthUav {
            stamp_ns: t,
            position_m: p,
            attitude_rad: a,
            velocity_mps: v,
            body_rate_radps: w,
        }
    })
}

pub fn truth_ugv() -> impl Strategy<Value = TruthUgv> {
    (any::<u64>(), id(), arr::<9>()).prop_map(|(stamp_ns, robot, state)| TruthUgv {
        stamp_ns,
        robot,
        state,
    })
}

pub fn encoder_reading() -> impl Strategy<Value = EncoderReading> {
    (any::<u64>(), id(), finite(), finite()).prop_map(|(stamp_ns, robot, r, l)| EncoderReading {
        stamp_ns,
        robot,
        angle_r_rad: r,
        angle_l_rad: l,
    })
}

pub fn wheel_cmd() -> impl Strategy<Value = WheelCmd> {
    (
        id(),
        any::<u64>(),
        any::<u64>(),
        finite(),
        finite(),
        any::<u64>(),
    )
        .prop_map(|(robot, seq, stamp_ns, r, l, delay_ns)| WheelCmd {
            robot,
            seq,
            stamp_ns,
            omega_dr_radps: r,
            omega_dl_radps: l,
            delay_ns,
        })
}

pub fn camera_ugv() -> impl Strategy<Value = CameraUgv> {
    (any::<u64>(), id(), id(), arr::<5>()).prop_map(|(stamp_ns, cam, robot, a)| CameraUgv {
        stamp_ns,
        cam,
        robot,
        x_m: a[0],
        y_m: a[1],
        theta_rad: a[2],
        vx_mps: a[3],
        vy_mps: a[4],
    })
}

pub fn camera_uav() -> impl Strategy<Value = CameraUav> {
    (any::<u64>(), id(), arr::<6>(), any::<bool>()).prop_map(|(stamp_ns, cam, a, valid)| {
        CameraUav {
            stamp_ns,
            cam,
            x_m: a[0],
            y_m: a[1],
            theta_rad: a[2],
            v_mps: a[3],
            omega_radps: a[4],
            z_m: a[5],
            valid,
        }
    })
}

pub fn solve_request() -> impl Strategy<Value = SolveRequest> {
    (1u16..=60, any::<bool>())
        .prop_flat_map(|(n, warm)| {
            let len = 2 * usize::from(n);
            (
                any::<u64>(),
                id(),
                any::<u64>(),
                Just(Horizon::new(n).unwrap()),
                arr::<9>(),
                arr::<5>(),
                if warm {
                    vec(finite(), len).prop_map(Some).boxed()
                } else {
                    Just(None).boxed()
                },
                (any::<u64>(), any::<u64>()),
            )
        })
        .prop_map(
            |(
                request_id,
                robot,
                stamp_ns,
                horizon,
                state,
                target,
                warm_start,
                (deadline_ns, problem),
            )| {
                SolveRequest {
                    request_id,
                    robot,
                    stamp_ns,
                    horizon,
                    state,
                    target,
                    warm_start,
                    deadline_ns,
                    problem,
                }
            },
        )
}

pub fn solve_exit() -> impl Strategy<Value = SolveExit> {
    prop_oneof![
        Just(SolveExit::Converged),
        Just(SolveExit::MaxIterations),
        Just(SolveExit::TimeBudget),
        Just(SolveExit::NoProgress),
    ]
}

pub fn solve_outcome() -> impl Strategy<Value = SolveOutcome> {
    prop_oneof![
        (
            inputs(),
            finite(),
            solve_exit(),
            any::<u32>(),
            finite(),
            0.0..1e3f64
        )
            .prop_map(|(inputs, cost, exit, iterations, residual, t)| {
                SolveOutcome::Solved {
                    inputs,
                    cost,
                    status: SolveStatus {
                        exit,
                        iterations,
                        residual,
                        solve_time_s: t,
                    },
                }
            }),
        any::<u32>().prop_map(|queue_len| SolveOutcome::Busy { queue_len }),
        any::<String>().prop_map(|reason| SolveOutcome::Rejected { reason }),
    ]
}

pub fn solve_reply() -> impl Strategy<Value = SolveReply> {
    (any::<u64>(), id(), solve_outcome()).prop_map(|(request_id, node, outcome)| SolveReply {
        request_id,
        node,
        outcome,
    })
}

pub fn node_load() -> impl Strategy<Value = NodeLoad> {
    (
        any::<u64>(),
        id(),
        any::<u32>(),
        any::<u32>(),
        any::<u32>(),
        any::<u32>(),
        any::<[u64; 3]>(),
    )
        .prop_map(|(stamp_ns, node, a, b, c, d, n)| NodeLoad {
            stamp_ns,
            node,
            queue_len: a.min(b),
            capacity: a.max(b),
            workers: c.max(d),
            busy_workers: c.min(d),
            solved: n[0],
            rejected: n[1],
            busy_replies: n[2],
        })
}

pub fn prediction() -> impl Strategy<Value = HorizonPrediction> {
    (1u16..=u16::MAX, arr::<4>()).prop_map(|(horizon, a)| HorizonPrediction {
        horizon: Horizon::new(horizon).unwrap(),
        omega_dr_radps: a[0],
        omega_dl_radps: a[1],
        time_s: a[2],
        cost: a[3],
    })
}

pub fn decision() -> impl Strategy<Value = Decision> {
    let placement = prop_oneof![
        Just(Placement::Onboard),
        id().prop_map(|node| Placement::Remote { node }),
    ];
    let outcome = prop_oneof![
        Just(DecisionOutcome::Fresh),
        Just(DecisionOutcome::FallbackOnboard),
        Just(DecisionOutcome::HeldPrevious),
        Just(DecisionOutcome::Stopped),
    ];
    let counters = any::<[u64; 10]>().prop_map(|c| DecisionCounters {
        steps: c[0],
        onboard_solves: c[1],
        remote_requests: c[2],
        remote_fresh: c[3],
        remote_late: c[4],
        remote_busy: c[5],
        remote_rejected: c[6],
        remote_no_reply: c[7],
        fallback_onboard: c[8],
        held_previous: c[9],
    });
    (
        (
            any::<u64>(),
            id(),
            any::<u64>(),
            any::<u16>().prop_map(Horizon::new),
            placement,
            outcome,
        ),
        (
            proptest::option::of(0.0..10.0f64),
            0.0..10.0f64,
            proptest::option::of(finite()),
            vec(prediction(), 0..12),
            proptest::option::of(any::<String>()),
            counters,
        ),
    )
        .prop_map(
            |(
                (stamp_ns, robot, cmd_seq, horizon, placement, outcome),
                (predicted_time_s, actual_time_s, cost, predictions, fallback_reason, counters),
            )| Decision {
                stamp_ns,
                robot,
                cmd_seq,
                horizon,
                placement,
                outcome,
                predicted_time_s,
                actual_time_s,
                cost,
                predictions,
                fallback_reason,
                counters,
            },
        )
}

pub fn clock_tick() -> impl Strategy<Value = ClockTick> {
    (any::<u64>(), any::<u64>(), 1..=u64::MAX).prop_map(|(stamp_ns, step, period_ns)| ClockTick {
        stamp_ns,
        step,
        period_ns,
    })
}

/// Any message.
/// A valid frame: up to 8 × 8 mono8 pixels.
pub fn camera_image() -> impl Strategy<Value = CameraImage> {
    (any::<u64>(), id(), 1u32..8, 1u32..8)
        .prop_flat_map(|(stamp_ns, cam, width, height)| {
            let n = (width * height) as usize;
            (
                Just((stamp_ns, cam, width, height)),
                prop::collection::vec(any::<u8>(), n),
            )
        })
        .prop_map(|((stamp_ns, cam, width, height), data)| CameraImage {
            stamp_ns,
            cam,
            width,
            height,
            encoding: MONO8.to_owned(),
            step: width,
            data,
        })
}

pub fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        truth_uav().prop_map(Message::from),
        truth_ugv().prop_map(Message::from),
        encoder_reading().prop_map(Message::from),
        wheel_cmd().prop_map(Message::from),
        camera_ugv().prop_map(Message::from),
        camera_uav().prop_map(Message::from),
        solve_request().prop_map(Message::from),
        solve_reply().prop_map(Message::from),
        node_load().prop_map(Message::from),
        decision().prop_map(Message::from),
        clock_tick().prop_map(Message::from),
        camera_image().prop_map(Message::from),
    ]
}

pub fn format() -> impl Strategy<Value = WireFormat> {
    prop_oneof![Just(WireFormat::Postcard), Just(WireFormat::Json)]
}
