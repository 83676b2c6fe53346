//! Bad arguments of the inspection commands: a clear error and a failed exit, never a panic.

use std::process::{Command, Stdio};
use std::time::Duration;

use super::{KillOnDrop, wait};
use crate::common::procs::bin;

#[test]
fn bad_arguments_are_clear_errors() {
    // A peer on loopback only, no scouting: nothing to reach, nothing reached.
    let lo = ["--listen", "tcp/127.0.0.1:0"];
    let cases: [(&[&str], &str); 6] = [
        (&["echo", "--duration-s=-1"], "--duration-s must be"),
        (
            &["echo", "atoc//x", lo[0], lo[1]],
            "key expression \"atoc//x\"",
        ),
        (&["list", "--window-s", "0"], "--window-s must be"),
        (&["list", "--world", "a/b", lo[0], lo[1]], "world \"a/b\""),
        (
            &["record", "--out", "/no-such-dir/x.mcap", lo[0], lo[1]],
            "/no-such-dir/x.mcap",
        ),
        (
            &[
                "run",
                "--duration-s",
                "1",
                "--record",
                "/no-such-dir/x.mcap",
            ],
            "/no-such-dir/x.mcap",
        ),
    ];
    for (args, want) in cases {
        let mut c = KillOnDrop(
            Command::new(bin("atoc"))
                .args(args)
                .env("RUST_LOG", "error")
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap(),
        );
        let status = wait(&mut c.0, Duration::from_secs(30));
        let mut err = String::new();
        std::io::Read::read_to_string(c.0.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert!(!status.success(), "atoc {args:?} succeeded");
        assert!(err.contains(want), "atoc {args:?}: no {want:?} in {err}");
        assert!(!err.contains("panicked"), "atoc {args:?}: {err}");
    }
}
