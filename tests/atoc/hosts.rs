//! The README's multi-host recipe (the block between `<!-- hosts:begin -->` and
//! `<!-- hosts:end -->` in "Across processes and hosts"), run as written on four hosts:
//! network namespaces with their own addresses on one bridge (`common::netns`). The only
//! substitutions are `ROUTER_ADDR` → the router host's address and `target/release/` → the
//! directory of the binaries this test build made; the `cargo build` line is skipped. The
//! README is read when the test runs, so it cannot drift from what works.
//!
//! Needs root and iproute2 (skipped otherwise) and the service binaries next to `atoc`
//! (built by `cargo test --workspace`).

use std::collections::BTreeSet;
use std::io::Read;
use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common::netns::Net;
use crate::common::procs::{bin, serial};

const BEGIN: &str = "<!-- hosts:begin -->";
const END: &str = "<!-- hosts:end -->";
/// The same recipe over mutual TLS (README "Across hosts, over TLS").
const TLS_BEGIN: &str = "<!-- tls-hosts:begin -->";
const TLS_END: &str = "<!-- tls-hosts:end -->";
/// Where the TLS recipe keeps its certificates; the test's own directory stands for it.
const CERTS_DIR: &str = "/etc/atoc/certs";
/// What each host of the recipe runs, in order (host 1 first).
const PROGRAMS: [&str; 4] = ["atoc", "compute-node", "agent", "world-sim"];
/// Bound on the robot's position error RMS. Every service reads the built-in system file, so
/// the chase across hosts is the in-process `atoc run` one (0.016 m on the thesis scenario;
/// 0.053 m before, when each service took its library defaults).
const POSITION_RMS_BOUND_M: f64 = 0.03;

/// One host's line of the recipe.
#[derive(Debug)]
struct HostLine {
    /// K of `# host K: …` (from 1).
    host: usize,
    /// The line as written.
    line: String,
}

/// The host lines of the README's block, in order; Err says what is wrong with the block.
fn recipe(readme: &str) -> Result<Vec<HostLine>, String> {
    recipe_of(readme, BEGIN, END).map(|(_, hosts)| hosts)
}

/// The lines to run first, on the test's machine (`atoc certs`), and the host lines of the
/// block between `begin` and `end`.
fn recipe_of(readme: &str, begin: &str, end: &str) -> Result<(Vec<String>, Vec<HostLine>), String> {
    let start = readme
        .find(begin)
        .ok_or(format!("README.md has no `{begin}` … `{end}` block"))?;
    let len = readme[start..]
        .find(end)
        .ok_or(format!("README.md: `{begin}` without `{end}`"))?;
    let block = &readme[start + begin.len()..start + len];
    let mut first = Vec::new();
    let mut hosts = Vec::new();
    let mut pending: Option<usize> = None;
    for raw in block.lines() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with("```") {
            continue;
        }
        if let Some(comment) = line.strip_prefix('#') {
            let comment = comment.trim();
            if let Some(rest) = comment.strip_prefix("host ") {
                let k = rest
                    .split(':')
                    .next()
                    .and_then(|k| k.trim().parse::<usize>().ok())
                    .ok_or(format!("README hosts block: bad host comment `{line}`"))?;
                if let Some(p) = pending {
                    return Err(format!("README hosts block: `# host {p}:` has no command"));
                }
                pending = Some(k);
            }
            continue;
        }
        match pending.take() {
            Some(host) => hosts.push(HostLine {
                host,
                line: line.to_string(),
            }),
            None if line.starts_with("cargo ") => {} // the build: this test's build made them
            None if line.starts_with("target/release/atoc certs ") => first.push(line.to_string()),
            None => {
                return Err(format!(
                    "README hosts block: `{line}` has no `# host K:` comment before it"
                ));
            }
        }
    }
    if let Some(p) = pending {
        return Err(format!("README hosts block: `# host {p}:` has no command"));
    }
    let numbers: Vec<usize> = hosts.iter().map(|h| h.host).collect();
    if numbers != [1, 2, 3, 4] {
        return Err(format!(
            "README hosts block: expected exactly 4 host commands (hosts 1, 2, 3, 4 in order), \
             found hosts {numbers:?}: {hosts:#?}"
        ));
    }
    Ok((first, hosts))
}

/// `line` as program + arguments, with the two substitutions (and [`CERTS_DIR`] → `certs`).
/// Lines are plain words (the test runs no shell): quoting, variables, redirections are
/// refused.
fn substitute(line: &str, router: Ipv4Addr, bin_dir: &Path) -> Result<Vec<String>, String> {
    substitute_in(line, router, bin_dir, Path::new(CERTS_DIR))
}

fn substitute_in(
    line: &str,
    router: Ipv4Addr,
    bin_dir: &Path,
    certs: &Path,
) -> Result<Vec<String>, String> {
    if let Some(c) = line.chars().find(|c| "'\"$`\\|;&<>(){}*?~".contains(*c)) {
        return Err(format!(
            "README hosts block: `{line}` uses `{c}`: the test runs plain words, not a shell"
        ));
    }
    let router = router.to_string();
    Ok(line
        .split_whitespace()
        .map(|w| {
            let w = w
                .replace("ROUTER_ADDR", &router)
                .replace(CERTS_DIR, &certs.to_string_lossy());
            match w.strip_prefix("target/release/") {
                Some(rest) => bin_dir.join(rest).to_string_lossy().into_owned(),
                None => w,
            }
        })
        .collect())
}

/// The IPv4 address of an `ss` peer (`10.0.0.2:4242`, `[::ffff:10.0.0.2]:4242`).
fn peer_ip(peer: &str) -> Option<Ipv4Addr> {
    let (host, _port) = peer.rsplit_once(':')?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    host.trim_start_matches("::ffff:").parse().ok()
}

#[test]
fn readme_recipe_runs_on_four_hosts() {
    run_recipe(BEGIN, END);
}

#[test]
fn readme_tls_recipe_runs_on_four_hosts() {
    run_recipe(TLS_BEGIN, TLS_END);
}

fn run_recipe(begin: &str, end: &str) {
    let readme_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let readme = std::fs::read_to_string(&readme_path).expect("read README.md");
    let (first, hosts) = recipe_of(&readme, begin, end).unwrap_or_else(|e| panic!("{e}"));
    let bin_dir: PathBuf = bin("atoc").parent().unwrap().to_path_buf();
    for p in PROGRAMS {
        bin(p); // built, or a clear panic
    }

    let _serial = serial();
    let Some(mut net) = Net::new(4) else {
        return;
    };
    let router = net.addr(0);
    let certs = crate::common::scratch(&format!("hosts-certs-{}", net.tag()));
    for line in &first {
        let words = substitute_in(line, router, &bin_dir, &certs).unwrap_or_else(|e| panic!("{e}"));
        let out = std::process::Command::new(&words[0])
            .args(&words[1..])
            .output()
            .expect("running the README's first line");
        assert!(out.status.success(), "README `{line}`: {out:?}");
    }
    let mut cmds = Vec::new();
    for (h, want) in hosts.iter().zip(PROGRAMS) {
        let words =
            substitute_in(&h.line, router, &bin_dir, &certs).unwrap_or_else(|e| panic!("{e}"));
        let program = Path::new(&words[0]);
        assert_eq!(
            program.file_name().and_then(|n| n.to_str()),
            Some(want),
            "README host {} should run {want}: `{}`",
            h.host,
            h.line
        );
        assert!(
            program.exists(),
            "README host {}: {} does not exist (`{}`)",
            h.host,
            program.display(),
            h.line
        );
        eprintln!(
            "host {} ({}): {}",
            h.host,
            net.addr(h.host - 1),
            words.join(" ")
        );
        cmds.push(words);
    }
    let spawn = |net: &mut Net, i: usize, stdout: Stdio| {
        let args: Vec<&str> = cmds[i][1..].iter().map(String::as_str).collect();
        net.spawn(i, &cmds[i][0], &args, stdout)
    };
    let started = Instant::now();
    let services: Vec<_> = (0..3).map(|i| spawn(&mut net, i, Stdio::null())).collect();

    // The router's side of the LAN: who holds a TCP connection to it, by address.
    let router_peers = |net: &Net| -> BTreeSet<Ipv4Addr> {
        net.tcp_established(0)
            .iter()
            .filter_map(|(_, peer)| peer_ip(peer))
            .collect()
    };
    let mut seen = BTreeSet::new();
    let deadline = Instant::now() + Duration::from_secs(30);
    while !(seen.contains(&net.addr(1)) && seen.contains(&net.addr(2))) {
        for (i, &p) in services.iter().enumerate() {
            if let Some(s) = net.child(p).try_wait().unwrap() {
                panic!("host {} (`{}`) exited early: {s}", i + 1, hosts[i].line);
            }
        }
        assert!(
            Instant::now() < deadline,
            "the compute node and the agent did not connect to the router in 30 s \
             (router saw {seen:?})"
        );
        std::thread::sleep(Duration::from_millis(100));
        seen.extend(router_peers(&net));
    }
    let connected_s = started.elapsed().as_secs_f64();
    // The agent refreshes its list of live nodes every second: let it see the node before
    // the chase starts, or it would (rightly) solve onboard.
    std::thread::sleep(Duration::from_millis(2500));

    let world = spawn(&mut net, 3, Stdio::piped());
    let mut stdout = net.child(world).stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).map(|_| s)
    });
    let world_started = Instant::now();
    let deadline = world_started + Duration::from_secs(120);
    let status = loop {
        if let Some(s) = net.child(world).try_wait().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "world-sim did not finish in 120 s (`{}`)",
            hosts[3].line
        );
        seen.extend(router_peers(&net));
        std::thread::sleep(Duration::from_millis(200));
    };
    let world_wall_s = world_started.elapsed().as_secs_f64();
    assert!(status.success(), "world-sim failed: {status}");
    let out = reader.join().unwrap().expect("read world-sim stdout");
    let report: Value = serde_json::from_str(out.trim())
        .unwrap_or_else(|e| panic!("world-sim report is not JSON ({e}): {out}"));

    // Every service reached the router over the LAN, from its own address (each namespace
    // has a loopback of its own: nothing else could have carried the chase).
    for i in 1..4 {
        assert!(
            seen.contains(&net.addr(i)),
            "the router never saw a TCP connection from host {} ({}): saw {seen:?}",
            i + 1,
            net.addr(i)
        );
    }
    assert!(
        !seen.iter().any(|a| a.is_loopback()),
        "loopback connections on the router's host: {seen:?}"
    );

    let num = |k: &str| report[k].as_f64().unwrap_or(f64::NAN);
    let rms = report["scores"]["ugv0"]["position_error_rms_m"].as_f64();
    eprintln!(
        "hosts: services connected after {connected_s:.1} s; world-sim {world_wall_s:.1} s wall \
         (report: startup {:.2} s + run {:.2} s), total {:.1} s",
        num("startup_wall_s"),
        num("wall_time_s"),
        started.elapsed().as_secs_f64()
    );
    eprintln!(
        "hosts: scenario {} clock {} steps {} sim {} s, commands applied {}, rejected {}, \
         missed {}, truth samples {}, interrupted {}, position RMS {}; router peers {seen:?}",
        report["scenario"],
        report["clock"],
        report["steps"],
        report["sim_time_s"],
        report["commands_applied"],
        report["rejected_commands"],
        report["missed_deadlines_total"],
        report["truth_samples"],
        report["interrupted"],
        rms.map_or("(no scores)".into(), |r| format!("{r:.4} m")),
    );

    assert_eq!(report["steps"], 1501, "60 s at Ts = 0.04 s is 1501 ticks");
    assert_eq!(report["interrupted"], false);
    assert_eq!(report["rejected_commands"], 0);
    // Over TLS too (zenoh's TLS link used to hold a record back until the next write:
    // third_party/zenoh-link-tls/PATCHED.md).
    let missed = report["missed_deadlines_total"].as_u64().unwrap();
    assert_eq!(missed, 0, "lockstep misses nothing: {missed} missed");
    assert_eq!(
        report["commands_applied"].as_u64().unwrap() + missed,
        1500,
        "one command per period reached the world"
    );
    if !report["scores"].is_null() {
        let rms = rms.unwrap_or_else(|| {
            panic!(
                "report scores without ugv0.position_error_rms_m: {}",
                report["scores"]
            )
        });
        assert!(
            rms < POSITION_RMS_BOUND_M,
            "the robot stays under the quadrotor: RMS {rms} m (bound {POSITION_RMS_BOUND_M} m)"
        );
    }
    let _ = std::fs::remove_dir_all(&certs);
}

#[test]
fn recipe_parser_refuses_a_bad_block() {
    let ok = format!(
        "{BEGIN}\n```sh\ncargo build\n# host 1: a\nx\n# host 2: b\ny\n# host 3: c\nz\n\
         # host 4: d\nw\n```\n{END}"
    );
    assert_eq!(recipe(&ok).unwrap().len(), 4);
    assert!(
        recipe("no block")
            .unwrap_err()
            .contains("no `<!-- hosts:begin -->`")
    );
    let three = ok.replace("# host 4: d\nw\n", "");
    assert!(recipe(&three).unwrap_err().contains("exactly 4"));
    let orphan = ok.replace("# host 2: b\n", "");
    assert!(recipe(&orphan).unwrap_err().contains("no `# host K:`"));
    let words = substitute(
        "target/release/agent --connect tcp/ROUTER_ADDR:7447",
        Ipv4Addr::new(10, 0, 0, 1),
        Path::new("/b"),
    )
    .unwrap();
    assert_eq!(words, ["/b/agent", "--connect", "tcp/10.0.0.1:7447"]);
    assert!(substitute("a $B", Ipv4Addr::LOCALHOST, Path::new("/b")).is_err());
}

#[test]
fn netns_removes_everything_it_made() {
    let Some(mut net) = Net::new(2) else {
        return;
    };
    let tag = net.tag().to_string();
    let sleeper = net.spawn(1, "sleep", &["30"], Stdio::null());
    assert!(net.child(sleeper).try_wait().unwrap().is_none());
    let names = [format!("atc{tag}"), format!("atoc-{tag}")];
    let listing = || {
        let mut s = String::new();
        for (p, a) in [
            ("ip", &["netns", "list"][..]),
            ("ip", &["-o", "link"]),
            ("iptables", &["-w", "-S", "FORWARD"]),
        ] {
            let out = std::process::Command::new(p).args(a).output().unwrap();
            s += &String::from_utf8_lossy(&out.stdout);
        }
        s
    };
    let before = listing();
    assert!(
        names.iter().all(|n| before.contains(n.as_str())),
        "namespaces, links and rule named after the run: {before}"
    );
    let pid = net.child(sleeper).id();
    // What a panicking test does too (unwinding drops the `Net`; its Drop never panics).
    drop(net);
    let after = listing();
    assert!(
        names.iter().all(|n| !after.contains(n.as_str())),
        "left behind: {after}"
    );
    assert!(
        !Path::new(&format!("/proc/{pid}")).exists(),
        "the host's process was killed"
    );
}
