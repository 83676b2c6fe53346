//! One worker thread: take the oldest job, check its deadline, solve, reply, drop the job.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use atoc_nmpc::{DdrState, ExitReason, NmpcSolver, TargetState, WarmStart};
use atoc_protocol::{SolveExit, SolveOutcome, SolveStatus};

use super::clock::BudgetClock;
use super::stats::Counters;
use super::{Job, Shared};

pub(super) fn run<T: Send + 'static>(shared: Arc<Shared<T>>, mut solver: NmpcSolver) {
    while let Some(job) = next_job(&shared) {
        process(&shared, &mut solver, job);
        shared.busy_workers.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Blocks until a job is queued (counting this worker busy) or the pool closes (`None`).
fn next_job<T>(shared: &Shared<T>) -> Option<Job<T>> {
    let mut q = shared.lock();
    loop {
        if q.closed {
            return None;
        }
        if let Some(job) = q.jobs.pop_front() {
            shared.busy_workers.fetch_add(1, Ordering::Relaxed);
            return Some(job);
        }
        q = shared.ready.wait(q).unwrap_or_else(|p| p.into_inner());
    }
}

fn exit_of(e: ExitReason) -> SolveExit {
    match e {
        ExitReason::Converged => SolveExit::Converged,
        ExitReason::MaxIterations => SolveExit::MaxIterations,
        // The request's deadline is the only per-solve budget a node applies.
        ExitReason::TimeBudget | ExitReason::BudgetExhausted => SolveExit::TimeBudget,
        ExitReason::NoProgress => SolveExit::NoProgress,
    }
}

fn process<T>(shared: &Shared<T>, solver: &mut NmpcSolver, job: Job<T>) {
    let clock = &*shared.clock;
    let Job {
        request: req,
        received_s,
        format,
        ctx,
    } = job;
    let id = req.request_id;
    let waited = Duration::from_secs_f64((clock.now_s() - received_s).max(0.0));
    let deadline = (req.deadline_ns > 0).then(|| Duration::from_nanos(req.deadline_ns));
    if let Some(d) = deadline
        && waited >= d
    {
        Counters::bump(&shared.counters.expired);
        let reason = format!(
            "expired: waited {:.3} ms in the queue, deadline {:.3} ms",
            waited.as_secs_f64() * 1e3,
            d.as_secs_f64() * 1e3
        );
        shared.send_rejected(ctx, format, id, reason);
        return;
    }
    let budget_s = deadline
        .map_or(f64::INFINITY, |d| (d - waited).as_secs_f64())
        .min(shared.budget_cap_s);
    let horizon = usize::from(req.horizon);
    let state = DdrState::from(req.state);
    let target = TargetState::from_array(req.target);
    let warm = match &req.warm_start {
        Some(w) => WarmStart::Sequence(w),
        None => WarmStart::MultiStart,
    };
    let budget = BudgetClock::new(clock, budget_s);
    let t0 = clock.now_s();
    let result = catch_unwind(AssertUnwindSafe(|| {
        solver.solve(&state, &target, horizon, warm, &budget)
    }));
    let solve_time_s = (clock.now_s() - t0).max(0.0);
    let solution = match result {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => {
            Counters::bump(&shared.counters.solver_errors);
            shared.send_rejected(ctx, format, id, format!("solver refused the instance: {e}"));
            return;
        }
        Err(_) => {
            Counters::bump(&shared.counters.solver_errors);
            tracing::error!(node = %shared.node, request_id = id, "the NMPC solver panicked");
            shared.send_rejected(ctx, format, id, "solver panicked".into());
            return;
        }
    };
    let st = solution.status;
    if !(st.cost.is_finite()
        && st.projected_gradient_inf.is_finite()
        && solution.inputs.iter().all(|v| v.is_finite()))
    {
        Counters::bump(&shared.counters.solver_errors);
        shared.send_rejected(
            ctx,
            format,
            id,
            "solver returned a non-finite result".into(),
        );
        return;
    }
    shared
        .times
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .record(horizon, solve_time_s, st.iterations, st.exit);
    Counters::bump(&shared.counters.solved);
    tracing::trace!(node = %shared.node, request_id = id, horizon, solve_time_s, "solved");
    let outcome = SolveOutcome::Solved {
        inputs: solution.inputs,
        cost: st.cost,
        status: SolveStatus {
            exit: exit_of(st.exit),
            iterations: st.iterations,
            residual: st.projected_gradient_inf,
            solve_time_s,
        },
    };
    shared.send(ctx, format, id, outcome);
}
