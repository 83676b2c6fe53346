//! The CasADi + IPOPT peer: `bench/casadi_nmpc.py`, run as a subprocess with a timeout on a
//! JSON-lines file of every job (fully resolved instance, warm start, our solution). It
//! answers one record per job: times, iterations, cost, and our solution's cost evaluated
//! by CasADi (the independent check of our cost). Missing python or casadi skips the peer.

use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use serde::Deserialize;
use serde_json::json;
use tracing::{debug, info};

use super::Job;
use super::report::JobOutcome;

#[derive(Debug, Clone)]
pub struct IpoptOptions {
    pub python: String,
    pub script: PathBuf,
    pub timeout: Duration,
}

/// Per-job results, in job order.
#[derive(Debug, Clone)]
pub struct IpoptOutcomes {
    pub outcomes: Vec<JobOutcome>,
    /// IPOPT's own `t_wall_total` per repeat [ms].
    pub t_wall_ms: Vec<Vec<f64>>,
    /// Our inputs' cost as CasADi evaluates it.
    pub ours_cost_casadi: Vec<f64>,
}

#[derive(Debug)]
pub enum IpoptRun {
    Done(IpoptOutcomes),
    Skipped(String),
}

#[derive(Debug, Deserialize)]
struct Record {
    record: String,
    #[serde(default)]
    id: String,
    #[serde(default)]
    times_ms: Vec<f64>,
    /// `null` where IPOPT reported no `t_wall_total`.
    #[serde(default)]
    t_wall_ms: Vec<Option<f64>>,
    #[serde(default)]
    iterations: i64,
    #[serde(default)]
    cost: f64,
    #[serde(default)]
    success: bool,
    #[serde(default)]
    ours_cost: Option<f64>,
}

/// Output of a finished child.
struct Finished {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

/// Runs `cmd`, killing it after `timeout`; `None` when it timed out.
fn run_with_timeout(mut cmd: Command, timeout: Duration) -> Result<Option<Finished>> {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    let mut out = child.stdout.take().expect("piped");
    let mut err = child.stderr.take().expect("piped");
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        out.read_to_string(&mut s).map(|_| s)
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        err.read_to_string(&mut s).map(|_| s)
    });
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait()? {
            break Some(st);
        }
        if t0.elapsed() > timeout {
            child.kill().ok();
            child.wait().ok();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stdout = t_out.join().expect("reader thread").unwrap_or_default();
    let stderr = t_err.join().expect("reader thread").unwrap_or_default();
    Ok(status.map(|st| Finished {
        code: st.code(),
        stdout,
        stderr,
    }))
}

/// Probe: can `python` import casadi? Returns the reason when not.
fn probe(opts: &IpoptOptions) -> Option<String> {
    if !opts.script.is_file() {
        return Some(format!("script {} not found", opts.script.display()));
    }
    let mut cmd = Command::new(&opts.python);
    cmd.arg(&opts.script).arg("--probe");
    match run_with_timeout(cmd, Duration::from_secs(60)) {
        Err(e) => Some(format!("cannot run `{}`: {e}", opts.python)),
        Ok(None) => Some("probe timed out".into()),
        Ok(Some(f)) if f.code != Some(0) => Some(format!(
            "`{} {} --probe` failed: {}",
            opts.python,
            opts.script.display(),
            f.stderr.trim()
        )),
        Ok(Some(f)) => {
            info!("casadi peer: {}", f.stdout.trim());
            None
        }
    }
}

/// One JSON line per job, in the format the script reads.
pub fn job_lines(jobs: &[Job]) -> Result<String> {
    let mut s = String::new();
    for job in jobs {
        let inst = job.problem.to_resolved_instance()?;
        let line = json!({
            "id": job.id,
            "mode": job.mode,
            "repeats": job.repeats,
            "substeps": job.problem.model.substeps_for(job.problem.config.ts_s),
            "instance": inst,
            "ours": {"inputs": job.our_inputs, "cost": job.ours.cost},
        });
        s.push_str(&serde_json::to_string(&line)?);
        s.push('\n');
    }
    Ok(s)
}

pub fn run(jobs: &[Job], opts: &IpoptOptions) -> Result<IpoptRun> {
    if let Some(why) = probe(opts) {
        return Ok(IpoptRun::Skipped(why));
    }
    let path = std::env::temp_dir().join(format!("atoc-bench-nmpc-{}.jsonl", std::process::id()));
    {
        let mut f = std::fs::File::create(&path)
            .with_context(|| format!("writing jobs to {}", path.display()))?;
        f.write_all(job_lines(jobs)?.as_bytes())?;
    }
    info!(jobs = jobs.len(), file = %path.display(), "ipopt: running the CasADi peer");
    let mut cmd = Command::new(&opts.python);
    cmd.arg(&opts.script).arg("--input").arg(&path);
    let finished = run_with_timeout(cmd, opts.timeout);
    std::fs::remove_file(&path).ok();
    let Some(f) = finished.context("running the CasADi peer")? else {
        return Ok(IpoptRun::Skipped(format!(
            "timed out after {:.0} s (--peer-timeout-s)",
            opts.timeout.as_secs_f64()
        )));
    };
    if f.code != Some(0) {
        bail!("the CasADi peer failed ({:?}): {}", f.code, f.stderr.trim());
    }
    debug!(stderr = %f.stderr.trim(), "casadi peer stderr");
    parse(jobs, &f.stdout).map(IpoptRun::Done)
}

/// Matches the script's records to the jobs by id.
pub fn parse(jobs: &[Job], stdout: &str) -> Result<IpoptOutcomes> {
    let mut by_id = std::collections::HashMap::new();
    for (i, line) in stdout.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let r: Record = serde_json::from_str(line)
            .with_context(|| format!("CasADi peer output line {}: {line}", i + 1))?;
        if r.record == "instance" {
            by_id.insert(r.id.clone(), r);
        }
    }
    let mut out = IpoptOutcomes {
        outcomes: Vec::with_capacity(jobs.len()),
        t_wall_ms: Vec::with_capacity(jobs.len()),
        ours_cost_casadi: Vec::with_capacity(jobs.len()),
    };
    for job in jobs {
        let Some(r) = by_id.remove(&job.id) else {
            bail!("the CasADi peer gave no result for job {}", job.id);
        };
        if r.times_ms.len() != job.repeats {
            bail!(
                "job {}: {} timings, expected {}",
                job.id,
                r.times_ms.len(),
                job.repeats
            );
        }
        out.outcomes.push(JobOutcome {
            times_ms: r.times_ms,
            iterations: r.iterations.max(0) as u32,
            cost: r.cost,
            converged: r.success,
        });
        out.t_wall_ms
            .push(r.t_wall_ms.into_iter().flatten().collect());
        out.ours_cost_casadi.push(r.ours_cost.unwrap_or(f64::NAN));
    }
    Ok(out)
}
