//! The per-period logic without zenoh: estimate, delay compensation, hold, stop, bad input,
//! remote outcomes.

use std::cell::Cell;
use std::f64::consts::PI;

use atoc_agent::delay::{predict_agent, predict_target};
use atoc_agent::estimate::{Encoders, Estimator};
use atoc_agent::{
    AgentConfig, AgentCore, CommandSchedule, FixedPolicy, InputError, NodeDirectory, PlacementMode,
    Prepared, RemoteAttempt, Sequence, StepOutput, TimingMode,
};
use atoc_control::{DdrModel, DdrParams, DdrState, ObserverConfig, WheelInput, rk4, unicycle};
use atoc_nmpc::{Clock, NoClock, TargetState};
use atoc_protocol::{
    CameraUav, CameraUgv, ClockTick, DecisionOutcome, EncoderReading, Horizon, Id, NodeLoad,
    Placement, SolveExit, SolveOutcome, SolveReply, SolveStatus,
};
use nalgebra::{SVector, Vector3};

pub(crate) const TS_NS: u64 = 40_000_000;

pub(crate) fn id(s: &str) -> Id {
    Id::new(s).unwrap()
}

pub(crate) fn n(steps: u16) -> Horizon {
    Horizon::new(steps).unwrap()
}

pub(crate) fn config(placement: PlacementMode, timing: TimingMode) -> AgentConfig {
    let mut cfg = AgentConfig::default();
    cfg.policy.horizon = 10;
    cfg.policy.placement = placement;
    cfg.timing = timing;
    cfg
}

pub(crate) fn core(cfg: AgentConfig) -> AgentCore {
    let policy = Box::new(FixedPolicy::try_from(&cfg.policy).unwrap());
    AgentCore::new(cfg, policy).unwrap()
}

pub(crate) fn tick(k: u64) -> ClockTick {
    ClockTick {
        stamp_ns: k * TS_NS,
        step: k,
        period_ns: TS_NS,
    }
}

pub(crate) fn pose(stamp_ns: u64, x: f64, y: f64, th: f64) -> CameraUgv {
    CameraUgv {
        stamp_ns,
        cam: id("c0"),
        robot: id("r1"),
        x_m: x,
        y_m: y,
        theta_rad: th,
        vx_mps: 0.0,
        vy_mps: 0.0,
    }
}

pub(crate) fn uav(stamp_ns: u64, t: [f64; 5]) -> CameraUav {
    CameraUav {
        stamp_ns,
        cam: id("c0"),
        x_m: t[0],
        y_m: t[1],
        theta_rad: t[2],
        v_mps: t[3],
        omega_radps: t[4],
        z_m: 1.0,
        valid: true,
    }
}

pub(crate) fn enc(stamp_ns: u64, r: f64, l: f64) -> EncoderReading {
    EncoderReading {
        stamp_ns,
        robot: id("r1"),
        angle_r_rad: r,
        angle_l_rad: l,
    }
}

pub(crate) const TARGET: [f64; 5] = [1.0, 0.3, 0.2, 0.2, 0.3];
/// At the robot, turned by 0.5 rad: the optimal inputs turn in place and vary along the
/// horizon, so consecutive elements differ.
const NEAR: [f64; 5] = [0.0, 0.0, 0.5, 0.0, 0.0];

/// Camera and encoders for tick k of a robot at rest at the origin, target ahead.
pub(crate) fn feed_rest(c: &mut AgentCore, k: u64) {
    feed(c, k, TARGET);
}

pub(crate) fn feed(c: &mut AgentCore, k: u64, target: [f64; 5]) {
    let t = k * TS_NS;
    c.on_encoders(&enc(t, 0.0, 0.0)).unwrap();
    c.on_camera_ugv(&pose(t, 0.0, 0.0, 0.0)).unwrap();
    c.on_camera_uav(&uav(t, target)).unwrap();
}

fn feed_near(c: &mut AgentCore, k: u64) {
    feed(c, k, NEAR);
}

pub(crate) fn onboard_step(c: &mut AgentCore, k: u64, clock: &dyn Clock) -> StepOutput {
    let p = c.prepare(&tick(k), 0).unwrap();
    c.complete(p, RemoteAttempt::NotPlanned, clock)
}

/// A clock that advances by `step` on every reading: the agent reads it twice per onboard
/// solve, so the measured solve time is exactly `step`.
/// A clock on which every solve takes `step`: the first read after [`StepClock::begin`] is
/// the solve's start, every later one is `step` after it (a budgeted solve reads the clock
/// once per iteration, so a clock that moved on every read would make the solve longer).
struct StepClock {
    t: Cell<f64>,
    step: Cell<f64>,
    started: Cell<bool>,
}

impl StepClock {
    fn new(step: f64) -> Self {
        Self {
            t: Cell::new(0.0),
            step: Cell::new(step),
            started: Cell::new(false),
        }
    }

    /// The next read starts a new solve.
    fn begin(&self) {
        if self.started.replace(false) {
            self.t.set(self.t.get() + self.step.get());
        }
    }
}

impl Clock for StepClock {
    fn now_s(&self) -> f64 {
        if self.started.replace(true) {
            self.t.get() + self.step.get()
        } else {
            self.t.get()
        }
    }
}

fn max_abs(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn zero_command_before_the_first_estimates() {
    let mut c = core(config(PlacementMode::Onboard, TimingMode::Modeled));
    // Nothing at all.
    let out = onboard_step(&mut c, 0, &NoClock);
    assert_eq!(out.decision.outcome, DecisionOutcome::Stopped);
    assert_eq!((out.cmd.omega_dr_radps, out.cmd.omega_dl_radps), (0.0, 0.0));
    assert_eq!((out.cmd.stamp_ns, out.cmd.delay_ns, out.cmd.seq), (0, 0, 0));
    // A pose but no target yet: still stopped.
    c.on_encoders(&enc(TS_NS, 0.0, 0.0)).unwrap();
    c.on_camera_ugv(&pose(TS_NS, 0.0, 0.0, 0.0)).unwrap();
    let out = onboard_step(&mut c, 1, &NoClock);
    assert_eq!(out.decision.outcome, DecisionOutcome::Stopped);
    assert_eq!(out.cmd.seq, 1);
    assert_eq!(c.report().stopped_no_estimate, 2);
    assert_eq!(c.report().onboard_solves, 0);
    // With both estimates the agent solves and moves towards the target ahead.
    feed_rest(&mut c, 2);
    let out = onboard_step(&mut c, 2, &NoClock);
    assert_eq!(out.decision.outcome, DecisionOutcome::Fresh);
    assert!(
        out.cmd.omega_dr_radps + out.cmd.omega_dl_radps > 1.0,
        "{:?}",
        out.cmd
    );
    assert_eq!(out.cmd.stamp_ns, 2 * TS_NS);
    assert!(out.cmd.delay_ns > 0 && out.cmd.delay_ns < TS_NS);
    let r = c.report();
    assert_eq!((r.steps, r.outcomes.stopped, r.outcomes.fresh), (3, 2, 1));
    assert_eq!(out.decision.counters.steps, 3);
}

#[test]
fn non_finite_and_foreign_inputs_are_refused_without_touching_the_estimate() {
    let mut c = core(config(PlacementMode::Onboard, TimingMode::Modeled));
    feed_rest(&mut c, 0);
    c.on_camera_ugv(&pose(0, 0.25, -0.5, 0.1)).unwrap();
    let bad_pose = pose(TS_NS, f64::NAN, 0.0, 0.0);
    assert_eq!(
        c.on_camera_ugv(&bad_pose),
        Err(InputError::NonFinite {
            what: "camera pose"
        })
    );
    let mut bad_target = uav(TS_NS, TARGET);
    bad_target.omega_radps = f64::INFINITY;
    assert!(matches!(
        c.on_camera_uav(&bad_target),
        Err(InputError::NonFinite { .. })
    ));
    assert!(matches!(
        c.on_encoders(&enc(TS_NS, f64::NAN, 0.0)),
        Err(InputError::NonFinite { .. })
    ));
    let mut other = pose(TS_NS, 9.0, 9.0, 0.0);
    other.robot = id("r2");
    assert!(matches!(
        c.on_camera_ugv(&other),
        Err(InputError::WrongRobot { .. })
    ));
    // An older pose is refused too.
    c.on_camera_ugv(&pose(TS_NS, 0.25, -0.5, 0.1)).unwrap();
    assert!(matches!(
        c.on_camera_ugv(&pose(0, 5.0, 5.0, 0.0)),
        Err(InputError::OutOfOrder { .. })
    ));
    let r = c.report();
    assert_eq!(r.bad_inputs.camera_ugv, 3);
    assert_eq!(r.bad_inputs.camera_uav, 1);
    assert_eq!(r.bad_inputs.encoders, 1);
    let p = c.prepare(&tick(1), 0).unwrap();
    let plan = p.plan.as_ref().unwrap();
    assert_eq!(&plan.state.as_slice()[..3], &[0.25, -0.5, 0.1]);
    assert!(plan.state.iter().all(|v| v.is_finite()));
    assert_eq!(plan.target.target.to_array(), TARGET);
    let out = c.complete(p, RemoteAttempt::NotPlanned, &NoClock);
    assert_eq!(out.decision.outcome, DecisionOutcome::Fresh);
    assert!(out.cmd.omega_dr_radps.is_finite() && out.cmd.omega_dl_radps.is_finite());
    // A tick not after the previous one is refused.
    assert!(matches!(
        c.prepare(&tick(1), 0),
        Err(InputError::OutOfOrder { .. })
    ));
    assert_eq!(c.report().bad_inputs.ticks, 1);
}

/// On arrival: a forged far-future tick is refused while the world's clock runs, and after a
/// silent clock (an outage) the world's next tick is taken however far on; order still holds.
#[test]
fn a_far_future_tick_is_refused_unless_the_clock_was_silent() {
    let mut c = core(config(PlacementMode::Onboard, TimingMode::Modeled));
    c.check_tick(&tick(0), None, true).unwrap();
    c.prepare(&tick(0), 0).unwrap();
    let far = tick(1_000);
    assert!(matches!(
        c.check_tick(&far, Some(0), false),
        Err(InputError::FarFuture { .. })
    ));
    assert!(c.check_tick(&tick(1), Some(0), false).is_ok());
    assert!(c.check_tick(&far, Some(0), true).is_ok());
    c.prepare(&far, 0).unwrap();
    assert!(matches!(
        c.check_tick(&tick(999), Some(far.stamp_ns), true),
        Err(InputError::OutOfOrder { .. })
    ));
    let mut odd = tick(1_001);
    odd.stamp_ns += 1;
    assert!(matches!(
        c.check_tick(&odd, Some(far.stamp_ns), true),
        Err(InputError::InconsistentTick { .. })
    ));
    assert_eq!(c.report().bad_inputs.ticks, 3);
}

#[test]
fn delay_compensation_predicts_the_state_the_model_reaches() {
    let mut cfg = config(PlacementMode::Onboard, TimingMode::Modeled);
    // A large fixed cost so that d̂ is a good part of the period.
    cfg.modeled.c0_s = 0.012;
    let expected_prior = cfg.modeled.solve_s(n(10), cfg.modeled.nominal_iterations);
    let mut c = core(cfg.clone());
    feed_rest(&mut c, 0);
    let p0 = c.prepare(&tick(0), 0).unwrap();
    let plan0 = p0.plan.clone().unwrap();
    assert_eq!(plan0.expected_delay_s, expected_prior);
    let out0 = c.complete(p0, RemoteAttempt::NotPlanned, &NoClock);
    assert_eq!(out0.decision.outcome, DecisionOutcome::Fresh);
    let u0 = WheelInput::new(out0.cmd.omega_dr_radps, out0.cmd.omega_dl_radps);
    assert!(u0.norm() > 1.0);
    assert_eq!(
        out0.cmd.delay_ns,
        (out0.decision.actual_time_s * 1e9).round() as u64
    );

    // Tick 1: the robot is still at rest as far as the sensors say (encoders unchanged);
    // the command u0 is in force since t_0 + d_0, so over [t_1, t_1 + d̂] it drives the wheels.
    feed_rest(&mut c, 1);
    let p1 = c.prepare(&tick(1), 0).unwrap();
    let plan = p1.plan.as_ref().unwrap();
    // d̂ is now the running estimate: its first sample, the delay of tick 0.
    assert_eq!(plan.expected_delay_s, out0.decision.actual_time_s);
    let d = plan.expected_delay_s;
    // Independent prediction: the model stepped in 1000 fine RK4 substeps under u0 (error
    // O((h|λ|)⁴) per unit time, ≪ 1e-9 here).
    let model = DdrModel::thesis();
    let d_exact = (d * 1e9).round() * 1e-9;
    let reference = model
        .step_within(&plan.state, &u0, d_exact, d_exact / 1000.0)
        .unwrap();
    let err = max_abs((plan.predicted_state - reference).iter().copied());
    let moved = max_abs((reference - plan.state).iter().copied());
    assert!(moved > 0.05, "the wheels must have moved (by {moved})");
    assert!(
        err < 1e-6 * moved,
        "prediction error {err} vs motion {moved}"
    );
    // Solving from ξ̃(t_k) instead would start that far off.
    assert!(max_abs((plan.predicted_state - plan.state).iter().copied()) > 0.05);
    // Target: the unicycle at constant (v, ω) from its stamp t_1 to t_1 + d̂, against RK4
    // with fine steps.
    let mut q = Vector3::new(TARGET[0], TARGET[1], TARGET[2]);
    let steps = 1000;
    let h = (plan.expected_delay_s * 1e9).round() * 1e-9 / steps as f64;
    for _ in 0..steps {
        q = rk4::step(|s| unicycle::derivative(s, TARGET[3], TARGET[4]), &q, h);
    }
    let pt = plan.predicted_target;
    assert!((pt.x_m - q[0]).abs() < 1e-12 && (pt.y_m - q[1]).abs() < 1e-12);
    assert!((pt.theta_rad - q[2]).abs() < 1e-12);
    assert!(
        (pt.x_m - TARGET[0]).abs() > 1e-3,
        "the target must have moved"
    );
    assert_eq!((pt.v_mps, pt.omega_radps), (TARGET[3], TARGET[4]));
}

#[test]
fn prediction_switches_set_points_at_their_effective_times() {
    let model = DdrModel::thesis();
    let mut schedule = CommandSchedule::new();
    let t0 = 400_000_000;
    schedule.push(t0 - 3_000_000, [4.0, 2.0]);
    schedule.push(t0 + 6_000_000, [-3.0, 5.0]);
    let mut x = DdrState::zeros();
    x[4] = 3.0;
    x[7] = 1.5;
    x[2] = 0.4;
    let pred = predict_agent(&model, &schedule, &x, t0, 0.017).unwrap();
    let h = atoc_agent::delay::PREDICTION_SUBSTEP_S;
    let a = model
        .step_within(&x, &WheelInput::new(4.0, 2.0), 0.006, h)
        .unwrap();
    let b = model
        .step_within(&a, &WheelInput::new(-3.0, 5.0), 0.011, h)
        .unwrap();
    assert!(max_abs((pred - b).iter().copied()) < 1e-12);
    // Ignoring the switch gives a clearly different state.
    let wrong = model.step(&x, &WheelInput::new(4.0, 2.0), 0.017).unwrap();
    assert!(max_abs((wrong - b).iter().copied()) > 0.1);
    // No delay, no change; the target at rest stays put.
    assert_eq!(predict_agent(&model, &schedule, &x, t0, 0.0).unwrap(), x);
    let still = TargetState::from_array([1.0, 2.0, 0.3, 0.0, 0.0]);
    assert_eq!(predict_target(&still, 0.02), still);
}

#[test]
fn the_held_sequence_is_applied_when_the_fresh_solution_is_late() {
    let mut cfg = config(PlacementMode::Onboard, TimingMode::Measured);
    cfg.cpu_factor = 1.0;
    let mut c = core(cfg);
    let clock = StepClock::new(0.005);
    feed_near(&mut c, 0);
    clock.begin();
    let out0 = onboard_step(&mut c, 0, &clock);
    assert_eq!(out0.decision.outcome, DecisionOutcome::Fresh);
    assert_eq!(out0.cmd.delay_ns, 5_000_000);
    let seq0 = c.sequence().unwrap().clone();
    assert_eq!(seq0.origin_ns, 0);
    assert_eq!(seq0.inputs.len(), 20);
    assert!(
        (seq0.inputs[2] - seq0.inputs[0]).abs() > 1e-6,
        "elements must differ for the test to tell them apart: {:?}",
        seq0.inputs
    );

    // Tick 1: the solve takes 50 ms > T_s: hold element 1 of the tick-0 sequence.
    clock.step.set(0.050);
    feed_near(&mut c, 1);
    clock.begin();
    let out1 = onboard_step(&mut c, 1, &clock);
    assert_eq!(out1.decision.outcome, DecisionOutcome::HeldPrevious);
    assert_eq!(
        [out1.cmd.omega_dr_radps, out1.cmd.omega_dl_radps],
        [seq0.inputs[2], seq0.inputs[3]]
    );
    assert_eq!((out1.cmd.delay_ns, out1.cmd.stamp_ns), (0, TS_NS));
    assert!((out1.decision.actual_time_s - 0.050).abs() < 1e-12);
    assert_eq!(out1.decision.cost, None);
    assert!(
        out1.decision
            .fallback_reason
            .as_deref()
            .unwrap()
            .contains("late")
    );
    // The late solution becomes the held sequence, timed from tick 1.
    let seq1 = c.sequence().unwrap().clone();
    assert_eq!(seq1.origin_ns, TS_NS);
    assert_ne!(seq1.inputs, seq0.inputs);

    // Tick 2, late again: element 1 of the tick-1 sequence.
    feed_near(&mut c, 2);
    clock.begin();
    let out2 = onboard_step(&mut c, 2, &clock);
    assert_eq!(out2.decision.outcome, DecisionOutcome::HeldPrevious);
    assert_eq!(
        [out2.cmd.omega_dr_radps, out2.cmd.omega_dl_radps],
        [seq1.inputs[2], seq1.inputs[3]]
    );
    // In time again: fresh.
    clock.step.set(0.010);
    feed_near(&mut c, 3);
    clock.begin();
    let out3 = onboard_step(&mut c, 3, &clock);
    assert_eq!(out3.decision.outcome, DecisionOutcome::Fresh);
    assert_eq!(out3.cmd.delay_ns, 10_000_000);
    let r = c.report();
    assert_eq!((r.missed_deadlines, r.held_previous), (2, 2));
    assert_eq!(out3.decision.counters.held_previous, 2);
    assert_eq!(r.onboard_solves, 4);
    let t = &r.onboard_solve_ms[0];
    assert_eq!((t.horizon, t.count), (n(10), 4));
    assert!((t.max_ms - 50.0).abs() < 1e-9 && (t.p50_ms - 10.0).abs() < 1e-9);
}

#[test]
fn a_sequence_runs_out_into_a_stop() {
    let seq = Sequence::new(vec![1.0, 2.0, 3.0, 4.0], TS_NS);
    assert_eq!(seq.element(TS_NS, TS_NS), Some([1.0, 2.0]));
    assert_eq!(seq.element(2 * TS_NS, TS_NS), Some([3.0, 4.0]));
    assert_eq!(seq.element(3 * TS_NS, TS_NS), None);
    // Warm start re-timed by the periods elapsed, padded with the last element.
    assert_eq!(
        seq.warm_start(2 * TS_NS, TS_NS, n(3)),
        Some(vec![3.0, 4.0, 3.0, 4.0, 3.0, 4.0])
    );
    assert_eq!(seq.warm_start(TS_NS, TS_NS, n(1)), Some(vec![1.0, 2.0]));
}

#[test]
fn a_short_plan_continues_into_the_longer_one_it_replaced() {
    let long = Sequence::new((0..100).flat_map(|i| [i as f64, -(i as f64)]).collect(), 0);
    let short = Sequence::succeeding(
        Some(long.clone()),
        vec![50.0, 51.0, 52.0, 53.0, 54.0, 55.0],
        TS_NS,
        TS_NS,
    );
    assert_eq!(short.tail().map(|t| t.origin_ns), Some(0));
    // Own stages first; past them the long plan's element for the same period (index k + 1).
    let w = short.warm_start(TS_NS, TS_NS, n(5)).unwrap();
    assert_eq!(
        w,
        vec![50.0, 51.0, 52.0, 53.0, 54.0, 55.0, 4.0, -4.0, 5.0, -5.0]
    );
    // One period later: the own stages shift by one and so does the tail.
    let w = short.warm_start(2 * TS_NS, TS_NS, n(4)).unwrap();
    assert_eq!(w, vec![52.0, 53.0, 54.0, 55.0, 4.0, -4.0, 5.0, -5.0]);
    // Past the tail's end its last element repeats.
    let w = short.warm_start(98 * TS_NS, TS_NS, n(3)).unwrap();
    assert_eq!(w, vec![98.0, -98.0, 99.0, -99.0, 99.0, -99.0]);
    // Holding (not warm starting) uses the short plan alone.
    assert_eq!(short.element(4 * TS_NS, TS_NS), None);
    // A newer short plan that ends where `short` ends keeps the long one, not `short`, and
    // the tail never chains.
    let shorter = Sequence::succeeding(
        Some(short.clone()),
        vec![7.0, 8.0, 9.0, 10.0],
        2 * TS_NS,
        TS_NS,
    );
    assert_eq!(shorter.tail().map(|t| t.origin_ns), Some(0));
    assert!(shorter.tail().unwrap().tail().is_none());
    let mid = Sequence::succeeding(Some(long.clone()), vec![1.0; 20], TS_NS, TS_NS);
    let after_mid = Sequence::succeeding(Some(mid), vec![2.0; 6], 2 * TS_NS, TS_NS);
    assert_eq!(after_mid.tail().map(|t| t.origin_ns), Some(TS_NS));
    // A plan reaching past everything before it has no tail.
    let longer = Sequence::succeeding(Some(short), vec![0.0; 200], 2 * TS_NS, TS_NS);
    assert!(longer.tail().is_none());
    assert!(
        Sequence::succeeding(None, vec![0.0; 2], 0, TS_NS)
            .tail()
            .is_none()
    );
}

/// An 11-state robot (the 9 states of 5.1.2 plus both wheel angles) under piecewise
/// constant set-points, integrated with fine RK4 steps.
struct SimRobot {
    model: DdrModel,
    y: SVector<f64, 11>,
}

impl SimRobot {
    fn advance(&mut self, u: [f64; 2], dt: f64) {
        let n = (dt / 1e-4).ceil() as usize;
        let m = &self.model;
        let u = WheelInput::from(u);
        self.y = rk4::step_substeps(
            |y: &SVector<f64, 11>| {
                let xi: DdrState = y.fixed_rows::<9>(0).into_owned();
                let d = m.derivative(&xi, &u);
                let mut out = SVector::<f64, 11>::zeros();
                out.fixed_rows_mut::<9>(0).copy_from(&d);
                out[9] = y[4];
                out[10] = y[7];
                out
            },
            &self.y,
            dt,
            n,
        );
    }
}

#[test]
fn observer_estimate_converges_to_the_true_wheel_states() {
    let count = 2.0 * PI / 4096.0;
    let quantize = |a: f64| (a / count).floor() * count;
    let params = DdrParams::thesis();
    let mut est = Estimator::new(&params, &ObserverConfig::default()).unwrap();
    let mut sim = SimRobot {
        model: DdrModel::thesis(),
        y: SVector::zeros(),
    };
    // Set-points switch between ticks, as commands applied at t_k + delay do.
    let switches: [(u64, [f64; 2]); 4] = [
        (7_000_000, [5.0, 3.0]),
        (407_000_000, [-2.0, 4.0]),
        (713_000_000, [8.0, 8.0]),
        (1_600_000_000, [0.0, 0.0]),
    ];
    for (t, u) in switches {
        est.record_command(t, u);
    }
    let u_at = |t: u64| {
        switches
            .iter()
            .rev()
            .find(|(s, _)| *s <= t)
            .map_or([0.0, 0.0], |(_, u)| *u)
    };
    // True PI integral errors e = ∫(ω_d − ω) dt, integrated alongside.
    let mut e_true = [0.0_f64; 2];
    let fine_ns = 1_000_000; // 1 ms grid (the switch times lie on it)
    let mut t = 0u64;
    let mut worst_late = [0.0_f64; 3];
    est.push_encoders(Encoders {
        stamp_ns: 0,
        angles_rad: [0.0, 0.0],
    })
    .unwrap();
    est.apply_encoders(0);
    while t < 1_000_000_000 {
        let u = u_at(t);
        let (wr0, wl0) = (sim.y[4], sim.y[7]);
        sim.advance(u, fine_ns as f64 * 1e-9);
        // Trapezoid on ω within a 1 ms step (the error is far below one count).
        e_true[0] += (u[0] - 0.5 * (wr0 + sim.y[4])) * 1e-3;
        e_true[1] += (u[1] - 0.5 * (wl0 + sim.y[7])) * 1e-3;
        t += fine_ns;
        if t.is_multiple_of(TS_NS) {
            est.push_encoders(Encoders {
                stamp_ns: t,
                angles_rad: [quantize(sim.y[9]), quantize(sim.y[10])],
            })
            .unwrap();
            assert!(est.apply_encoders(t).is_empty());
            let w = est.wheel_states();
            let since_switch = switches
                .iter()
                .filter(|(s, _)| *s <= t)
                .map(|(s, _)| t - s)
                .min()
                .unwrap_or(t);
            if since_switch >= 200_000_000 {
                let truth = [sim.y[3], sim.y[4], sim.y[6], sim.y[7]];
                let di = (w[0] - truth[0]).abs().max((w[3] - truth[2]).abs());
                let dw = (w[1] - truth[1]).abs().max((w[4] - truth[3]).abs());
                worst_late[0] = worst_late[0].max(di);
                worst_late[1] = worst_late[1].max(dw);
            }
            // The integral errors are exact up to encoder counts at every tick.
            let de = (w[2] - e_true[0]).abs().max((w[5] - e_true[1]).abs());
            worst_late[2] = worst_late[2].max(de);
        }
    }
    assert!(worst_late[0] < 0.05, "current error {} A", worst_late[0]);
    assert!(worst_late[1] < 0.3, "speed error {} rad/s", worst_late[1]);
    assert!(
        worst_late[2] < 2.0 * count,
        "integral error {} rad",
        worst_late[2]
    );
    // The agent state carries the observer's wheel states behind the camera pose.
    est.set_pose(atoc_agent::estimate::PoseEstimate {
        stamp_ns: t,
        x_m: 1.0,
        y_m: 2.0,
        theta_rad: 0.5,
    })
    .unwrap();
    let xi = est.agent_state().unwrap();
    assert_eq!(&xi.as_slice()[..3], &[1.0, 2.0, 0.5]);
    assert_eq!(&xi.as_slice()[3..], est.wheel_states().as_slice());
}

pub(crate) fn solved(
    request_id: u64,
    inputs: Vec<f64>,
    iterations: u32,
    solve_time_s: f64,
) -> SolveReply {
    SolveReply {
        request_id,
        node: id("n1"),
        outcome: SolveOutcome::Solved {
            inputs,
            cost: 12.5,
            status: SolveStatus {
                exit: SolveExit::Converged,
                iterations,
                residual: 1e-9,
                solve_time_s,
            },
        },
    }
}

pub(crate) fn remote_prepare(c: &mut AgentCore, k: u64) -> (Prepared, u64) {
    feed_rest(c, k);
    let p = c.prepare(&tick(k), 1).unwrap();
    let req = c.solve_request(&p).expect("remote plan");
    assert_eq!(req.horizon, n(10));
    assert_eq!(
        req.state,
        <[f64; 9]>::from(p.plan.as_ref().unwrap().predicted_state)
    );
    (p, req.request_id)
}

#[test]
fn remote_solutions_in_time_are_applied_with_their_modeled_delay() {
    let cfg = config(PlacementMode::RemoteWithFallback, TimingMode::Modeled);
    let m = cfg.modeled;
    let mut c = core(cfg);
    let (p, rid) = remote_prepare(&mut c, 0);
    let inputs: Vec<f64> = (0..20).map(|i| f64::from(i) * 0.1).collect();
    let reply = solved(rid, inputs.clone(), 4, 0.003);
    let out = c.complete(
        p,
        RemoteAttempt::Replied {
            node: id("n1"),
            reply,
            round_trip_s: 0.0042,
        },
        &NoClock,
    );
    assert_eq!(out.decision.outcome, DecisionOutcome::Fresh);
    assert_eq!(out.decision.placement, Placement::Remote { node: id("n1") });
    assert_eq!((out.cmd.omega_dr_radps, out.cmd.omega_dl_radps), (0.0, 0.1));
    let want = m.solve_s(n(10), 4) + m.transport_s;
    assert_eq!(out.cmd.delay_ns, (want * 1e9).round() as u64);
    assert_eq!(out.decision.cost, Some(12.5));
    let r = c.report();
    assert_eq!(
        (r.remote_requests, r.remote_solves, r.remote_fresh),
        (1, 1, 1)
    );
    assert_eq!(r.onboard_solves, 0);
    let o = r.remote_overhead_us.unwrap();
    assert!((o.p50_us - 1200.0).abs() < 1e-6, "{o:?}");
    // The next plan's d̂ is the observed remote delay.
    let (p, _) = remote_prepare(&mut c, 1);
    assert_eq!(p.plan.unwrap().expected_delay_s, want);
}

#[test]
fn remote_failures_fall_back_onboard_and_are_counted_by_reason() {
    let mut cfg = config(PlacementMode::RemoteWithFallback, TimingMode::Modeled);
    cfg.remote_pause_after = 0; // every case asks the node (the pause is tested on its own)
    let deadline = cfg.remote_deadline_s;
    let transport = cfg.modeled.transport_s;
    let mut c = core(cfg);
    let cases: Vec<(RemoteAttempt, &str, f64)> = vec![
        (RemoteAttempt::NoLiveNode, "no live node", 0.0),
        (
            RemoteAttempt::NoReply {
                node: id("n1"),
                waited_s: 0.02,
            },
            "no reply",
            deadline,
        ),
    ];
    for (k, (attempt, why, lost)) in cases.into_iter().enumerate() {
        feed_rest(&mut c, k as u64);
        let p = c.prepare(&tick(k as u64), 1).unwrap();
        let out = c.complete(p, attempt, &NoClock);
        assert_eq!(out.decision.outcome, DecisionOutcome::FallbackOnboard);
        assert!(
            out.decision
                .fallback_reason
                .as_deref()
                .unwrap()
                .contains(why)
        );
        assert!(out.decision.actual_time_s >= lost);
    }
    // Busy, Rejected, a wrong-length reply, a wrong request id, a late solution.
    let k0 = 2;
    let replies = [
        (SolveOutcome::Busy { queue_len: 3 }, "busy"),
        (
            SolveOutcome::Rejected {
                reason: "nope".into(),
            },
            "rejected",
        ),
    ];
    for (i, (outcome, why)) in replies.into_iter().enumerate() {
        let k = k0 + i as u64;
        let (p, rid) = remote_prepare(&mut c, k);
        let reply = SolveReply {
            request_id: rid,
            node: id("n1"),
            outcome,
        };
        let out = c.complete(
            p,
            RemoteAttempt::Replied {
                node: id("n1"),
                reply,
                round_trip_s: 0.001,
            },
            &NoClock,
        );
        assert_eq!(
            out.decision.outcome,
            DecisionOutcome::FallbackOnboard,
            "{why}"
        );
        assert!(
            out.decision
                .fallback_reason
                .as_deref()
                .unwrap()
                .contains(why)
        );
        assert!(out.decision.actual_time_s > transport);
    }
    let (p, rid) = remote_prepare(&mut c, 4);
    let out = c.complete(
        p,
        RemoteAttempt::Replied {
            node: id("n1"),
            reply: solved(rid, vec![1.0; 6], 3, 0.001),
            round_trip_s: 0.002,
        },
        &NoClock,
    );
    assert_eq!(out.decision.outcome, DecisionOutcome::FallbackOnboard);
    assert!(
        out.decision
            .fallback_reason
            .as_deref()
            .unwrap()
            .contains("bad reply")
    );
    let (p, rid) = remote_prepare(&mut c, 5);
    let out = c.complete(
        p,
        RemoteAttempt::Replied {
            node: id("n1"),
            reply: solved(rid + 7, vec![1.0; 20], 3, 0.001),
            round_trip_s: 0.002,
        },
        &NoClock,
    );
    assert!(
        out.decision
            .fallback_reason
            .as_deref()
            .unwrap()
            .contains("bad reply")
    );
    // 10 000 iterations at N = 10: 0.1 s modeled, past the 20 ms deadline.
    let (p, rid) = remote_prepare(&mut c, 6);
    let out = c.complete(
        p,
        RemoteAttempt::Replied {
            node: id("n1"),
            reply: solved(rid, vec![1.0; 20], 10_000, 0.001),
            round_trip_s: 0.002,
        },
        &NoClock,
    );
    assert!(
        out.decision
            .fallback_reason
            .as_deref()
            .unwrap()
            .contains("late")
    );
    let r = c.report();
    let f = &r.fallbacks;
    assert_eq!(
        (
            f.no_live_node,
            f.no_reply,
            f.busy,
            f.rejected,
            f.bad_reply,
            f.late
        ),
        (1, 1, 1, 1, 2, 1)
    );
    assert_eq!(r.outcomes.fallback_onboard, 7);
    assert_eq!(r.onboard_solves, 7);
    assert_eq!(r.bad_inputs.replies, 2);
    let counters = out.decision.counters;
    assert_eq!(counters.fallback_onboard, 7);
    assert_eq!(counters.remote_requests, 6);
    assert_eq!(
        (
            counters.remote_busy,
            counters.remote_rejected,
            counters.remote_no_reply,
            counters.remote_late
        ),
        (1, 1, 1, 1)
    );
}

#[test]
fn remote_only_holds_instead_of_solving_onboard() {
    let mut c = core(config(PlacementMode::Remote, TimingMode::Modeled));
    // No node, no sequence yet: zero.
    feed_rest(&mut c, 0);
    let p = c.prepare(&tick(0), 0).unwrap();
    let out = c.complete(p, RemoteAttempt::NoLiveNode, &NoClock);
    assert_eq!(out.decision.outcome, DecisionOutcome::Stopped);
    let (p, rid) = remote_prepare(&mut c, 1);
    let inputs: Vec<f64> = (0..20).map(f64::from).collect();
    let out = c.complete(
        p,
        RemoteAttempt::Replied {
            node: id("n1"),
            reply: solved(rid, inputs, 2, 0.001),
            round_trip_s: 0.0012,
        },
        &NoClock,
    );
    assert_eq!(out.decision.outcome, DecisionOutcome::Fresh);
    // Busy next: the next element of that sequence, not an onboard solve.
    let (p, rid) = remote_prepare(&mut c, 2);
    let out = c.complete(
        p,
        RemoteAttempt::Replied {
            node: id("n1"),
            reply: SolveReply {
                request_id: rid,
                node: id("n1"),
                outcome: SolveOutcome::Busy { queue_len: 1 },
            },
            round_trip_s: 0.001,
        },
        &NoClock,
    );
    assert_eq!(out.decision.outcome, DecisionOutcome::HeldPrevious);
    assert_eq!((out.cmd.omega_dr_radps, out.cmd.omega_dl_radps), (2.0, 3.0));
    assert_eq!(c.report().onboard_solves, 0);
}

#[test]
fn the_least_loaded_live_node_is_picked_else_round_robin() {
    let mut d = NodeDirectory::new();
    assert_eq!(d.pick(), None);
    d.set_live(vec![id("b"), id("a"), id("c")]);
    // No loads: round robin over the sorted ids.
    let picks: Vec<Id> = (0..4).map(|_| d.pick().unwrap()).collect();
    assert_eq!(picks, [id("a"), id("b"), id("c"), id("a")]);
    let load = |node: &str, busy: u32, queue: u32, workers: u32| NodeLoad {
        stamp_ns: 0,
        node: id(node),
        queue_len: queue,
        capacity: 8,
        workers,
        busy_workers: busy,
        solved: 0,
        rejected: 0,
        busy_replies: 0,
    };
    d.on_load(load("a", 2, 1, 2)).unwrap();
    d.on_load(load("b", 1, 0, 4)).unwrap();
    // c has not reported: still round robin.
    assert!(d.pick().is_some());
    d.on_load(load("c", 2, 0, 4)).unwrap();
    for _ in 0..3 {
        assert_eq!(d.pick(), Some(id("b")));
    }
    // Equal loads alternate.
    d.on_load(load("c", 1, 0, 4)).unwrap();
    let picks: Vec<Id> = (0..4).map(|_| d.pick().unwrap()).collect();
    assert!(
        picks.contains(&id("b")) && picks.contains(&id("c")),
        "{picks:?}"
    );
    assert!(!picks.contains(&id("a")));
    // A node that left is forgotten with its load.
    d.set_live(vec![id("a")]);
    assert_eq!(d.pick(), Some(id("a")));
    assert_eq!(d.load_of(&id("b")), None);
}

/// A solve its budget stopped only says that N takes longer than the time it had: it is not
/// taken as N's solve time (the estimate keeps its prior), so the next fallback is not sent
/// to the same N on its account. A solve that ends by itself is recorded.
#[test]
fn a_budget_stopped_solve_is_not_taken_as_the_horizons_solve_time() {
    // The target behind the robot: the cold start is far from converged.
    let behind = [-1.0, 0.3, 0.2, 0.2, 0.3];
    let mut stopped = config(PlacementMode::Onboard, TimingMode::Modeled);
    // 38 ms at a cpu_factor of 2000 are 19 µs of modeled time: about one iteration at N = 10.
    stopped.cpu_factor = 2000.0;
    for (cfg, stops) in [
        (stopped, 1),
        (config(PlacementMode::Onboard, TimingMode::Modeled), 0),
    ] {
        let mut c = core(cfg);
        let prior = c.delays().expected_onboard_s(n(10));
        feed(&mut c, 0, behind);
        let out = onboard_step(&mut c, 0, &NoClock);
        assert_eq!(out.decision.outcome, DecisionOutcome::Fresh);
        let r = c.report();
        assert_eq!((r.onboard_solves, r.budget_stops), (1, stops));
        let after = c.delays().expected_onboard_s(n(10));
        if stops == 1 {
            assert_eq!(after, prior, "a stopped solve was recorded");
        } else {
            assert_ne!(after, prior, "a converged solve was not recorded");
        }
    }
}
