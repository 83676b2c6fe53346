//! Building the trace: what is used, what is counted and left out.

use atoc_plot::ChaseTrace;
use atoc_protocol::*;

use crate::common::{OFFSET_M, PERIOD_NS, WORLD, id, keys, synthetic};

#[test]
fn every_plotted_message_lands_in_its_series() {
    let msgs = synthetic(2.0);
    let t = ChaseTrace::from_messages(msgs.iter().map(|(k, m)| (k, m)));
    assert_eq!(t.world.as_deref(), Some(WORLD));
    assert_eq!(t.period_ns, Some(PERIOD_NS));
    // 2 s at 100 Hz, both ends: 201 truth samples; 51 periods.
    assert_eq!(t.uav.len(), 201);
    let r = &t.robots["r1"];
    assert_eq!(
        (r.truth.len(), r.commands.len(), r.decisions.len()),
        (201, 51, 51)
    );
    assert_eq!(t.counts.used, msgs.len() as u64);
    assert_eq!(
        t.counts.mismatched + t.counts.other_world + t.counts.not_plotted,
        0
    );
    assert!((r.truth[3].pose[0] - (t.uav[3].xy_m[0] - OFFSET_M)).abs() < 1e-12);
    assert_eq!(r.commands[0].apply_at_ns, 5_000_000);
}

#[test]
fn arrival_order_does_not_matter() {
    let mut msgs = synthetic(1.0);
    let sorted = ChaseTrace::from_messages(msgs.clone());
    msgs.reverse();
    let reversed = ChaseTrace::from_messages(msgs);
    assert_eq!(sorted, reversed);
    assert!(sorted.uav.windows(2).all(|w| w[0].stamp_ns < w[1].stamp_ns));
}

#[test]
fn wrong_keys_other_worlds_and_unplotted_kinds_are_counted_not_used() {
    let k = keys();
    let r = id("r1");
    let cmd = |robot: &str| -> Message {
        WheelCmd {
            robot: id(robot),
            seq: 0,
            stamp_ns: 0,
            omega_dr_radps: 1.0,
            omega_dl_radps: 1.0,
            delay_ns: 0,
        }
        .into()
    };
    let enc: Message = EncoderReading {
        stamp_ns: 0,
        robot: r.clone(),
        angle_r_rad: 0.0,
        angle_l_rad: 0.0,
    }
    .into();
    let other = Keys::new("elsewhere").unwrap();
    let msgs: Vec<(String, Message)> = vec![
        (k.wheel_cmd(&r), cmd("r1")),          // used (first: sets the world)
        (k.wheel_cmd(&r), cmd("r2")),          // robot differs from the key's
        (k.truth_uav(), cmd("r1")),            // kind differs from the key's
        ("not/an/atoc/key".into(), cmd("r1")), // not an atoc key
        (other.wheel_cmd(&r), cmd("r1")),      // another world
        (k.encoders(&r), enc),                 // no figure shows it
    ];
    let t = ChaseTrace::from_messages(msgs);
    assert_eq!(t.counts.used, 1);
    assert_eq!(t.counts.mismatched, 3);
    assert_eq!(t.counts.other_world, 1);
    assert_eq!(t.counts.not_plotted, 1);
    assert_eq!(t.robots.len(), 1);
    assert_eq!(t.robots["r1"].commands.len(), 1);
}
