//! Separate hosts on one machine: each host a network namespace with its own address, all on
//! one bridge (a LAN), so services on different hosts can reach each other only through
//! their addresses, never through loopback (each namespace has a loopback of its own).
//!
//! ```ignore
//! let Some(mut net) = Net::new(2) else { return }; // not root, no `ip`…: skipped (reason printed)
//! let server = net.spawn(0, bin("atoc"), &["router", "--listen", "tcp/0.0.0.0:7447"], Stdio::null());
//! let connect = format!("tcp/{}:7447", net.addr(0));
//! let client = net.spawn(1, bin("agent"), &["--connect", &connect], Stdio::null());
//! net.kill(server); // e.g. a fault
//! ```
//!
//! Hosts are numbered from 0. Everything a [`Net`] creates (namespaces, veth pairs, the bridge,
//! the iptables rule that lets the bridge forward under Docker's `FORWARD DROP`) is named
//! after the run (pid, a counter, the clock), and removed when the `Net` drops, also when the
//! test panics; its processes are killed first. Needs root and iproute2; no netem.

// A harness for several tests: each uses part of it.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::net::Ipv4Addr;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The interface of every host, inside its namespace.
pub const IFACE: &str = "eth0";

/// A process started on a host by [`Net::spawn`]; the [`Net`] owns it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Proc(usize);

/// Hosts (network namespaces) on one bridge; see the module doc.
pub struct Net {
    tag: String,
    subnet: [u8; 3],
    namespaces: Vec<String>,
    /// Root-side ends of the veth pairs (deleting the namespaces deletes them too; this is
    /// for a namespace that never got its end).
    veths: Vec<String>,
    bridge: Option<String>,
    /// The arguments after `-I`/`-D` of the FORWARD rule, when inserted.
    rule: Option<Vec<String>>,
    procs: Vec<(usize, String, Option<Child>)>,
}

fn base36(mut n: u64) -> String {
    const DIGITS: &[u8] = b"0123456789abcdefghijklmnopqrstuvwxyz";
    let mut s = Vec::new();
    loop {
        s.push(DIGITS[(n % 36) as usize]);
        n /= 36;
        if n == 0 {
            break;
        }
    }
    s.reverse();
    String::from_utf8(s).unwrap()
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(2).map(|e| e == "0"))
        })
        .unwrap_or(false)
}

/// Runs `program args`; Err with its stderr on failure.
fn run(program: &str, args: &[&str]) -> Result<Output, String> {
    let out = Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("`{program} {}`: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(out)
    } else {
        Err(format!(
            "`{program} {}` failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

impl Net {
    /// `n_hosts` hosts (1..=200) on a fresh bridge, `lo` and their interface up; None (with
    /// the reason on stderr) when this machine cannot: the caller skips its test.
    pub fn new(n_hosts: usize) -> Option<Net> {
        assert!((1..=200).contains(&n_hosts), "1..=200 hosts, not {n_hosts}");
        let skip = |why: String| {
            eprintln!("SKIPPED (no network namespaces): {why}");
            None
        };
        if !is_root() {
            return skip("not root".into());
        }
        if let Err(e) = run("ip", &["-V"]) {
            return skip(format!("iproute2 missing: {e}"));
        }
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let pid = std::process::id();
        let seq = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        // ≤ 5 + 1 + 2 characters for pids up to 2^22 and the first 36 nets of a process:
        // interface names stay within 15 characters (`atc` + tag + `v` + host).
        let tag = format!(
            "{}{}{:0>2}",
            base36(pid.into()),
            base36(seq.into()),
            base36(u64::from(nanos % 1296))
        );
        let x = (pid % 250) as u8 + 1;
        let mut net = Net {
            subnet: [10, 213, x],
            namespaces: Vec::new(),
            veths: Vec::new(),
            bridge: None,
            rule: None,
            procs: Vec::new(),
            tag,
        };
        let bridge = format!("atc{}b", net.tag);
        assert!(bridge.len() <= 15, "interface name {bridge} too long");
        for i in 0..n_hosts {
            let ns = format!("atoc-{}-h{i}", net.tag);
            if let Err(e) = run("ip", &["netns", "add", &ns]) {
                return skip(e);
            }
            net.namespaces.push(ns);
        }
        if let Err(e) = net.wire(&bridge) {
            return skip(e);
        }
        Some(net)
    }

    fn wire(&mut self, bridge: &str) -> Result<(), String> {
        run("ip", &["link", "add", bridge, "type", "bridge"])?;
        self.bridge = Some(bridge.to_string());
        run("ip", &["link", "set", bridge, "up"])?;
        // Bridged frames go through iptables (br_netfilter) where Docker sets FORWARD DROP.
        let rule: Vec<String> = ["FORWARD", "-i", bridge, "-o", bridge, "-j", "ACCEPT"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let mut insert = vec!["-w".to_string(), "-I".to_string()];
        insert.extend(rule.iter().cloned());
        let insert: Vec<&str> = insert.iter().map(String::as_str).collect();
        match run("iptables", &insert) {
            Ok(_) => self.rule = Some(rule),
            Err(e) => eprintln!("netns: no FORWARD rule (the hosts may not reach each other): {e}"),
        }
        for i in 0..self.namespaces.len() {
            let ns = self.namespaces[i].clone();
            let host_end = format!("atc{}v{}", self.tag, base36(i as u64));
            let ns_end = format!("atc{}p{}", self.tag, base36(i as u64));
            assert!(ns_end.len() <= 15, "interface name {ns_end} too long");
            run(
                "ip",
                &[
                    "link", "add", &host_end, "type", "veth", "peer", "name", &ns_end,
                ],
            )?;
            self.veths.push(host_end.clone());
            run("ip", &["link", "set", &host_end, "master", bridge])?;
            run("ip", &["link", "set", &host_end, "up"])?;
            run("ip", &["link", "set", &ns_end, "netns", &ns])?;
            run("ip", &["-n", &ns, "link", "set", &ns_end, "name", IFACE])?;
            let cidr = format!("{}/24", self.addr(i));
            run("ip", &["-n", &ns, "addr", "add", &cidr, "dev", IFACE])?;
            run("ip", &["-n", &ns, "link", "set", IFACE, "up"])?;
            run("ip", &["-n", &ns, "link", "set", "lo", "up"])?;
        }
        Ok(())
    }

    /// The run's tag: every name this `Net` creates contains `atc<tag>` (interfaces, the
    /// iptables rule) or `atoc-<tag>` (namespaces).
    pub fn tag(&self) -> &str {
        &self.tag
    }

    /// Number of hosts.
    pub fn hosts(&self) -> usize {
        self.namespaces.len()
    }

    /// Host `i`'s address (10.213.X.(i + 1), X from the pid).
    pub fn addr(&self, i: usize) -> Ipv4Addr {
        assert!(i < self.hosts(), "no host {i}");
        let [a, b, c] = self.subnet;
        Ipv4Addr::new(a, b, c, i as u8 + 1)
    }

    /// Host `i`'s namespace name (for `ip netns exec`, `ip -n`).
    pub fn ns(&self, i: usize) -> &str {
        &self.namespaces[i]
    }

    /// `program` on host `i`, not started (`ip netns exec NS program`, stdin null): for short
    /// commands (`ss`, `ip`) the caller runs itself. [`Net::spawn`] for services.
    pub fn command(&self, i: usize, program: impl AsRef<OsStr>) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", self.ns(i)])
            .arg(program)
            .stdin(Stdio::null());
        c
    }

    /// Runs `program args` on host `i` to completion (output captured).
    pub fn exec(&self, i: usize, program: &str, args: &[&str]) -> Output {
        self.command(i, program)
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("`{program}` on host {i}: {e}"))
    }

    /// Starts `program args` on host `i` (stderr inherited, `RUST_LOG=warn` unless set);
    /// killed when the `Net` drops. `ip netns exec` execs the program: the child is it.
    pub fn spawn(
        &mut self,
        i: usize,
        program: impl AsRef<OsStr>,
        args: &[&str],
        stdout: Stdio,
    ) -> Proc {
        let name = program.as_ref().to_string_lossy().into_owned();
        let mut cmd = self.command(i, &program);
        cmd.args(args).stdout(stdout).stderr(Stdio::inherit());
        if std::env::var_os("RUST_LOG").is_none() {
            cmd.env("RUST_LOG", "warn");
        }
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name} on host {i}: {e}"));
        self.procs.push((i, name, Some(child)));
        Proc(self.procs.len() - 1)
    }

    /// The child of `p` (e.g. to take its stdout); panics once it was killed.
    pub fn child(&mut self, p: Proc) -> &mut Child {
        let (i, name, c) = &mut self.procs[p.0];
        c.as_mut()
            .unwrap_or_else(|| panic!("{name} on host {i} was killed"))
    }

    /// Kills (SIGKILL) and reaps `p`; its exit status (None when it was already killed).
    pub fn kill(&mut self, p: Proc) -> Option<ExitStatus> {
        let mut c = self.procs[p.0].2.take()?;
        let _ = c.kill();
        c.wait().ok()
    }

    /// Waits up to `timeout` for `p` to exit: its status, or None when still running.
    pub fn wait_timeout(&mut self, p: Proc, timeout: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.child(p).try_wait().expect("try_wait") {
                return Some(s);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Takes host `i`'s link down (`up == false`: cut off the LAN) or back up.
    pub fn set_link(&self, i: usize, up: bool) {
        let state = if up { "up" } else { "down" };
        if let Err(e) = run("ip", &["-n", self.ns(i), "link", "set", IFACE, state]) {
            panic!("link {state} on host {i}: {e}");
        }
    }

    /// Established TCP connections on host `i`: (local, peer) `addr:port` pairs (`ss -tn`).
    pub fn tcp_established(&self, i: usize) -> Vec<(String, String)> {
        let out = self.exec(i, "ss", &["-tnH", "state", "established"]);
        assert!(
            out.status.success(),
            "ss on host {i}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| {
                // Recv-Q Send-Q Local:Port Peer:Port [Process]
                let f: Vec<&str> = l.split_whitespace().collect();
                (f.len() >= 4).then(|| (f[2].to_string(), f[3].to_string()))
            })
            .collect()
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        for (_, _, c) in &mut self.procs {
            if let Some(c) = c.as_mut() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
        let mut failed = Vec::new();
        // Deleting a namespace deletes the veth end in it, and with it the root end.
        for ns in &self.namespaces {
            if let Err(e) = run("ip", &["netns", "del", ns]) {
                failed.push(e);
            }
        }
        for v in &self.veths {
            if run("ip", &["link", "show", v]).is_ok()
                && let Err(e) = run("ip", &["link", "del", v])
            {
                failed.push(e);
            }
        }
        if let Some(b) = &self.bridge
            && let Err(e) = run("ip", &["link", "del", b])
        {
            failed.push(e);
        }
        if let Some(rule) = &self.rule {
            let mut args = vec!["-w", "-D"];
            args.extend(rule.iter().map(String::as_str));
            if let Err(e) = run("iptables", &args) {
                failed.push(e);
            }
        }
        for e in failed {
            eprintln!("netns cleanup: {e}");
        }
    }
}
