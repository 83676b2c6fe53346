//! The container deployment: `atoc health` against a live service, and deploy/compose.yaml
//! end to end (the image built by deploy/build-images.sh from the binaries `cargo test`
//! built, `up --exit-code-from world-sim`, world-sim's report). The compose test skips, with
//! a message, where Docker or docker-compose is missing.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde_json::Value;

use crate::common::procs::{Procs, bin, free_port, serial};

/// `atoc health` with warnings-only logs; its status, stderr and wall time.
fn health(args: &[&str]) -> (bool, String, Duration) {
    let t0 = Instant::now();
    let out = Command::new(bin("atoc"))
        .arg("health")
        .args(args)
        .env("RUST_LOG", "warn")
        .env_remove("ATOC_WORLD")
        .stdin(Stdio::null())
        .output()
        .expect("run atoc health");
    let elapsed = t0.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    (out.status.success(), stderr, elapsed)
}

#[test]
fn health_exits_0_for_a_live_service_and_1_otherwise_within_the_timeout() {
    let _serial = serial();
    const WORLD: &str = "health";
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut procs = Procs::default();
    procs.spawn_router(&endpoint, WORLD);
    let client = ["--mode", "client", "--connect", &endpoint, "--world", WORLD];
    let mut node = client.to_vec();
    node.extend(["--node", "hnode", "--no-camera", "--workers", "1"]);
    procs.spawn("compute-node", &node, Stdio::null());

    let check = |role: &str, id: &str, timeout_s: &str| {
        let mut a = client.to_vec();
        a.extend(["--role", role, "--id", id, "--timeout-s", timeout_s]);
        health(&a)
    };
    // Live once connected and its token declared (the router declares its own just after it
    // starts listening, so a check that quick may see the node first).
    let wait_live = |role: &str, id: &str| {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let (ok, err, took) = check(role, id, "2");
            if ok {
                eprintln!("health: live {role} {id} answered (exit 0) in {took:?}");
                return;
            }
            assert!(
                Instant::now() < deadline,
                "{role} {id} never reported live: {err}"
            );
            std::thread::sleep(Duration::from_millis(300));
        }
    };
    wait_live("compute-node", "hnode");
    wait_live("router", "router0");

    // Slack over --timeout-s for starting the process and closing its session.
    let slack = Duration::from_millis(1500);
    let (ok, err, took) = check("compute-node", "nonode", "2");
    assert!(!ok, "a wrong id is not live");
    assert!(err.contains("not live"), "message on stderr: {err}");
    assert!(
        took < Duration::from_secs(2) + slack,
        "answered in {took:?}"
    );
    eprintln!("health: wrong id answered (exit 1) in {took:?}");
    let (ok, _, _) = check("agent", "hnode", "2");
    assert!(!ok, "the id is a compute node's, not an agent's");
    let (ok, _, _) = health(&[
        "--mode",
        "client",
        "--connect",
        &endpoint,
        "--world",
        "elsewhere",
        "--role",
        "compute-node",
        "--id",
        "hnode",
        "--timeout-s",
        "2",
    ]);
    assert!(!ok, "the node is live on its own world only");

    // Nothing listening: a client session retries its connection forever, the check does not.
    let dead = format!("tcp/127.0.0.1:{}", free_port());
    let (ok, err, took) = health(&[
        "--mode",
        "client",
        "--connect",
        &dead,
        "--role",
        "router",
        "--id",
        "router0",
        "--timeout-s",
        "1",
    ]);
    assert!(!ok, "no router: not live");
    assert!(
        took < Duration::from_secs(1) + slack,
        "answered in {took:?}"
    );
    eprintln!(
        "health: unreachable router answered (exit 1) in {took:?}: {}",
        err.trim()
    );

    let (ok, err, _) = health(&["--role", "router", "--id", "r", "--timeout-s", "0"]);
    assert!(
        !ok && err.contains("--timeout-s"),
        "a zero timeout is refused: {err}"
    );
}

/// Simulated seconds of the compose chase (realtime: as many wall seconds).
const DURATION_S: u64 = 20;
/// Ts (Table 3.1).
const PERIOD_S: f64 = 0.04;
/// Building the image, starting the services one after the other (healthchecks every 2 s),
/// the chase, and stopping: about a minute here; generous for a loaded machine.
const WALL_TIMEOUT: Duration = Duration::from_secs(420);

/// How this machine runs compose: `docker-compose` (v1), else the `docker compose` plugin.
fn compose_command() -> Option<Vec<&'static str>> {
    let works = |argv: &[&str]| {
        Command::new(argv[0])
            .args(&argv[1..])
            .arg("version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    [vec!["docker-compose"], vec!["docker", "compose"]]
        .into_iter()
        .find(|argv| works(argv))
}

fn docker(args: &[&str]) -> Output {
    Command::new("docker")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run docker")
}

/// Removes the run's containers, network, volumes and image however the test ends.
struct Deployment {
    compose: Vec<&'static str>,
    project: String,
    /// compose.yaml, and overlays (`-f` each, in order).
    files: Vec<PathBuf>,
    image: String,
    /// The host port the router's REST API is published on (free when the test started).
    rest_port: u16,
    up: Option<Child>,
}

impl Deployment {
    fn command(&self) -> Command {
        let mut c = Command::new(self.compose[0]);
        c.args(&self.compose[1..]).args(["-p", &self.project]);
        for f in &self.files {
            c.arg("-f").arg(f);
        }
        c.env("ATOC_IMAGE", &self.image)
            .env("ATOC_DURATION_S", DURATION_S.to_string())
            .env("RUST_LOG", "warn")
            .env("ATOC_WORLD_SIM_LOG", "info")
            .env("ATOC_REST_PORT", self.rest_port.to_string())
            .env_remove("ATOC_REST_HOST")
            .env_remove("ATOC_WORLD")
            .env_remove("ATOC_FORMAT")
            .env_remove("ATOC_HORIZON")
            .env_remove("ATOC_CLOCK")
            .stdin(Stdio::null());
        c
    }

    /// The id of the (stopped) container of `service`.
    fn container(&self, service: &str) -> Option<String> {
        let out = docker(&[
            "ps",
            "-a",
            "-q",
            "--filter",
            &format!("label=com.docker.compose.project={}", self.project),
            "--filter",
            &format!("label=com.docker.compose.service={service}"),
        ]);
        let id = String::from_utf8_lossy(&out.stdout).trim().to_string();
        (!id.is_empty()).then_some(id)
    }

    /// A container's stdout (its report) and stderr (its logs).
    fn logs(&self, service: &str) -> (String, String) {
        let Some(id) = self.container(service) else {
            return (String::new(), String::new());
        };
        let out = docker(&["logs", &id]);
        (
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }
}

impl Drop for Deployment {
    fn drop(&mut self) {
        if let Some(mut up) = self.up.take() {
            let _ = up.kill();
            let _ = up.wait();
        }
        let down = self
            .command()
            .args(["down", "-v", "--remove-orphans", "--timeout", "5"])
            .output();
        if let Ok(o) = &down
            && !o.status.success()
        {
            eprintln!(
                "compose down failed: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        let _ = docker(&["image", "rm", "-f", &self.image]);
    }
}

/// The last JSON object in `text` with a `steps` field: world-sim's report (pretty-printed or
/// on one line; stdout holds nothing else, but be lenient).
fn report_in(text: &str) -> Option<Value> {
    let mut found = None;
    for (i, _) in text.match_indices('{') {
        if i > 0 && !text[..i].ends_with('\n') {
            continue;
        }
        let mut objects = serde_json::Deserializer::from_str(&text[i..]).into_iter::<Value>();
        if let Some(Ok(v)) = objects.next()
            && v.get("steps").is_some()
        {
            found = Some(v);
        }
    }
    found
}

fn unique() -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    format!("{}-{nanos}", std::process::id())
}

#[test]
fn compose_chase_runs_to_the_end_and_reports() {
    let _serial = serial();
    let t_test = Instant::now();
    if !docker(&["info"]).status.success() {
        eprintln!("SKIP compose test: `docker info` fails (no Docker engine reachable)");
        return;
    }
    let Some(compose) = compose_command() else {
        eprintln!("SKIP compose test: neither docker-compose nor `docker compose` is installed");
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let atoc = bin("atoc");
    let profile_dir = atoc.parent().unwrap();
    let profile = profile_dir.file_name().unwrap().to_str().unwrap();
    let target_dir = profile_dir.parent().unwrap();
    let run = unique();
    let mut dep = Deployment {
        compose,
        project: format!("atoc-test-{run}"),
        files: vec![root.join("deploy/compose.yaml")],
        image: format!("atoc-test:{run}"),
        rest_port: free_port(),
        up: None,
    };

    // The image, from the binaries this test run already built (no release build).
    let t_build = Instant::now();
    let build = Command::new(root.join("deploy/build-images.sh"))
        .env("ATOC_PROFILE", profile)
        .env("ATOC_IMAGE", &dep.image)
        .env("CARGO_TARGET_DIR", target_dir)
        .env_remove("ATOC_BASE")
        .stdin(Stdio::null())
        .output()
        .expect("run deploy/build-images.sh");
    assert!(
        build.status.success(),
        "deploy/build-images.sh failed:\n{}\n{}",
        String::from_utf8_lossy(&build.stdout),
        String::from_utf8_lossy(&build.stderr)
    );
    let size = docker(&["image", "inspect", "-f", "{{.Size}}", &dep.image]);
    let size: u64 = String::from_utf8_lossy(&size.stdout)
        .trim()
        .parse()
        .unwrap();
    eprintln!(
        "compose: image {} ({profile} binaries, debug info stripped): {:.1} MB, built in {:.1} s",
        dep.image,
        size as f64 / 1e6,
        t_build.elapsed().as_secs_f64()
    );

    let rest = chase(&mut dep, t_test, "plain", true);
    let (router, truth) = rest.expect("the chase ran: REST was probed");
    let sessions = router["value"]["sessions"].as_array().map_or(0, Vec::len);
    assert!(
        router["value"]["plugins"]["rest"].is_object() && sessions >= 4,
        "the router through the published REST port, with nodes, agent and world: {router}"
    );
    // Postcard on the wire, JSON from the cache.
    let value = serde_json::to_vec(&truth[0]["value"]).unwrap();
    let t = atoc_protocol::decode_as::<atoc_protocol::TruthUav>(
        &value,
        atoc_protocol::WireFormat::Json,
    )
    .unwrap_or_else(|e| panic!("the cached truth is no TruthUav: {e}: {truth}"));
    eprintln!(
        "compose: REST on 127.0.0.1:{}: router with {sessions} sessions, latest truth at {:.2} s",
        dep.rest_port,
        t.stamp_ns as f64 / 1e9
    );

    // The same chase over mutual TLS with the router's access control, as docs/deploy.md
    // says: the overlay, its certificates made by `run --rm certs` into a volume.
    let down = dep
        .command()
        .args(["down", "-v", "--timeout", "5"])
        .output();
    assert!(down.is_ok_and(|o| o.status.success()), "compose down");
    dep.files.push(root.join("deploy/compose.secure.yaml"));
    let certs = dep
        .command()
        .args(["run", "--rm", "certs"])
        .output()
        .expect("compose run --rm certs");
    assert!(
        certs.status.success(),
        "compose run --rm certs: {}",
        String::from_utf8_lossy(&certs.stderr)
    );
    chase(&mut dep, t_test, "secure", false);
    eprintln!(
        "compose: plain and secure chases, test wall time {:.1} s",
        t_test.elapsed().as_secs_f64()
    );
}

/// `up --exit-code-from world-sim` of `dep`, with world-sim's report checked (every tick, a
/// command applied, few missed, tracking) and every container stopped by itself. The router
/// and a latest truth through the REST port when the router serves it.
fn chase(
    dep: &mut Deployment,
    t_test: Instant,
    what: &str,
    probe_rest: bool,
) -> Option<(Value, Value)> {
    // Up, with the output read as it comes: the times of world-sim's first lines.
    let t_up = Instant::now();
    let mut up = dep
        .command()
        .args(["up", "--no-color", "--exit-code-from", "world-sim"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("compose up");
    let lines: Arc<Mutex<Vec<(Duration, String)>>> = Arc::default();
    let readers: Vec<_> = [
        Box::new(up.stdout.take().unwrap()) as Box<dyn std::io::Read + Send>,
        Box::new(up.stderr.take().unwrap()),
    ]
    .into_iter()
    .map(|pipe| {
        let lines = lines.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                eprintln!("  | {line}");
                lines.lock().unwrap().push((t_up.elapsed(), line));
            }
        })
    })
    .collect();
    dep.up = Some(up);
    let mut rest = None;
    let status = loop {
        if let Some(s) = dep.up.as_mut().unwrap().try_wait().unwrap() {
            break s;
        }
        // Once the chase runs: the router and a latest value through the published REST port.
        if probe_rest
            && rest.is_none()
            && lines
                .lock()
                .unwrap()
                .iter()
                .any(|(_, l)| l.contains("peers alive"))
        {
            rest = Some(rest_probe(dep.rest_port));
        }
        assert!(
            t_test.elapsed() < WALL_TIMEOUT,
            "compose up did not end within {WALL_TIMEOUT:?}"
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    dep.up = None;
    for r in readers {
        let _ = r.join();
    }
    let up_s = t_up.elapsed().as_secs_f64();
    let (stdout, logs) = dep.logs("world-sim");
    assert!(
        status.success(),
        "compose up --exit-code-from world-sim: {status}\nworld-sim's logs:\n{logs}"
    );
    let report = report_in(&stdout)
        .unwrap_or_else(|| panic!("no report on world-sim's stdout:\n{stdout}\nlogs:\n{logs}"));

    let at = |needle: &str| {
        lines
            .lock()
            .unwrap()
            .iter()
            .find(|(_, l)| l.contains(needle))
            .map(|(t, _)| t.as_secs_f64())
    };
    let f = |k: &str| report[k].as_f64().unwrap_or(f64::NAN);
    let steps = report["steps"].as_u64().unwrap();
    let missed = report["missed_deadlines_total"].as_u64().unwrap();
    let applied = report["commands_applied"].as_u64().unwrap();
    eprintln!(
        "compose {what}: up → world-sim ready {:?} s, → tick 0 (peers alive) {:?} s (world-sim waited \
         {:.2} s for its peers; the first command applies within the first period, 0.04 s \
         later), up ended after {up_s:.1} s; test wall time {:.1} s",
        at("world-sim ready"),
        at("peers alive"),
        f("startup_wall_s"),
        t_test.elapsed().as_secs_f64()
    );
    eprintln!(
        "compose {what}: report steps {steps}, sim {:.2} s in wall {:.2} s, applied {applied}, \
         rejected {}, missed {missed}, interrupted {}, scores {}",
        f("sim_time_s"),
        f("wall_time_s"),
        report["rejected_commands"],
        report["interrupted"],
        report.get("scores").unwrap_or(&Value::Null)
    );
    let (agent_out, _) = dep.logs("agent");
    if let Some(a) = report_in(&agent_out) {
        eprintln!(
            "compose {what}: agent ugv0 remote_requests {}, remote_fresh {}, onboard_solves {}, \
             fallbacks {}, remote overhead (round trip − solve) {}",
            a["remote_requests"],
            a["remote_fresh"],
            a["onboard_solves"],
            a["fallbacks"],
            a["remote_overhead_us"]
        );
    }

    // Every container stopped by itself once world-sim ended (137: killed after compose's
    // grace period).
    let mut stopped = Vec::new();
    for service in ["router", "node0", "node1", "agent", "world-sim"] {
        let id = dep.container(service).expect("the service's container");
        let state = docker(&[
            "inspect",
            "-f",
            "{{.State.ExitCode}} {{.State.FinishedAt}}",
            &id,
        ]);
        let state = String::from_utf8_lossy(&state.stdout).trim().to_string();
        eprintln!("compose {what}: {service} exit code, finished at: {state}");
        stopped.push((service, state));
    }
    for (service, state) in &stopped {
        assert!(
            state.starts_with("0 "),
            "{service} did not stop cleanly: {state}"
        );
    }
    // Stopping takes about a second; a service stuck on its way out shows here (compose waits
    // 10 s before it kills one).
    let world_exit = at("exited with code").expect("compose reported world-sim's exit");
    eprintln!(
        "compose {what}: every container stopped {:.1} s after world-sim's exit",
        up_s - world_exit
    );
    assert!(
        up_s - world_exit < 8.0,
        "the services took {:.1} s to stop",
        up_s - world_exit
    );

    let periods = (DURATION_S as f64 / PERIOD_S).round() as u64;
    assert_eq!(steps, periods + 1, "ticks k = 0..=K");
    assert_eq!(report["interrupted"], Value::Bool(false));
    assert!(applied > 0, "the agent's commands reached the world");
    // Realtime on two cores shared by five containers, each starting an `atoc health`
    // process every 2 s: a period's command may now and then arrive after the next tick.
    // 2 % of the periods (10 of 500) is well above what runs here show (0 in 20 s runs, 1–6
    // in 60 s ones) and far below a chase gone wrong.
    assert!(
        missed <= periods / 50,
        "missed deadlines {missed} > {} (2 % of {periods} periods)",
        periods / 50
    );
    if let Some(rms) = report.pointer("/scores/ugv0/position_error_rms_m") {
        let rms = rms.as_f64().unwrap();
        assert!(rms < 0.10, "ugv0 position error RMS {rms} m ≥ 0.10 m");
    }

    rest
}

/// `curl` of the router (admin space) and of the quadrotor's latest truth on the host's REST
/// port; the truth is asked for again until the cache holds one (≤ 10 s).
fn rest_probe(port: u16) -> (Value, Value) {
    let get = |path: &str| -> Value {
        let out = Command::new("curl")
            .args(["-s", "--max-time", "5"])
            .arg(format!("http://127.0.0.1:{port}/{path}"))
            .stdin(Stdio::null())
            .output()
            .expect("run curl");
        let text = String::from_utf8_lossy(&out.stdout);
        serde_json::from_str(&text).unwrap_or(Value::Null)
    };
    let router = get("@/*/router")[0].clone();
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let truth = get("atoc/default/truth/uav");
        if truth.as_array().is_some_and(|a| !a.is_empty()) || Instant::now() > deadline {
            return (router, truth);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}
