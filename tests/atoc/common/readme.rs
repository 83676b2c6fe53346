//! The README's command blocks, run as written. A block is the text between
//! `<!-- NAME:begin -->` and `<!-- NAME:end -->`; its commands are the lines that are not
//! blank, fences or `#` comments. [`shell`] runs one line through `sh -c` with only these
//! substitutions: `target/release/` → the directory of this test build's binaries, and the
//! placeholders the test names (e.g. `ROUTER_ADDR`) → their values.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::procs::bin;

/// The README as the test reads it (at run time, so it cannot drift).
pub fn readme() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()))
}

/// The command lines of block `name`; panics naming the block when it is missing or empty.
pub fn block(name: &str) -> Vec<String> {
    let text = readme();
    let (begin, end) = (
        format!("<!-- {name}:begin -->"),
        format!("<!-- {name}:end -->"),
    );
    let start = text
        .find(&begin)
        .unwrap_or_else(|| panic!("README.md has no `{begin}` … `{end}` block"));
    let body = &text[start + begin.len()..];
    let len = body
        .find(&end)
        .unwrap_or_else(|| panic!("README.md: `{begin}` without `{end}`"));
    let lines: Vec<String> = body[..len]
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("```") && !l.starts_with('#'))
        .map(str::to_owned)
        .collect();
    assert!(!lines.is_empty(), "README block `{name}` has no command");
    lines
}

/// The directory holding this build's binaries (what `target/release/` stands for).
pub fn bin_dir() -> PathBuf {
    bin("atoc").parent().unwrap().to_path_buf()
}

/// `line` with `target/release/` and each `(placeholder, value)` replaced.
pub fn substitute(line: &str, subs: &[(&str, &str)]) -> String {
    let dir = format!("{}/", bin_dir().display());
    let mut out = line.replace("target/release/", &dir);
    for (from, to) in subs {
        out = out.replace(from, to);
    }
    out
}

/// `sh -c LINE` (substituted), run from the repository root with warnings-only logs; the
/// caller sets stdio and waits (under a timeout).
pub fn shell(line: &str, subs: &[(&str, &str)]) -> Command {
    let mut c = Command::new("sh");
    c.arg("-c")
        .arg(substitute(line, subs))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("RUST_LOG", "warn");
    c
}
