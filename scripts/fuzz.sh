#!/usr/bin/env bash
# Runs every cargo-fuzz target of fuzz/ (the protocol's decoders and key parser) for SECONDS
# each (default 60) and prints, per target, libFuzzer's executions and the crashes found
# (inputs saved under fuzz/artifacts/<target>/). Exits 1 if any target crashed.
#
# Needs cargo-fuzz (`cargo install cargo-fuzz`) and a nightly compiler for
# -Zsanitizer=address: `cargo +nightly` when rustup has one, else the stable compiler with
# RUSTC_BOOTSTRAP=1 (which unlocks the nightly flags). Not part of CI.
set -euo pipefail

secs="${1:-60}"
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root/fuzz"

command -v cargo-fuzz >/dev/null || { echo "cargo-fuzz missing: cargo install cargo-fuzz" >&2; exit 2; }
if rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
    cargo=(cargo +nightly)
else
    export RUSTC_BOOTSTRAP=1
    cargo=(cargo)
fi

"${cargo[@]}" fuzz build -O >/dev/null 2>&1 || "${cargo[@]}" fuzz build -O
targets=$("${cargo[@]}" fuzz list)
logs="$(mktemp -d)"
trap 'rm -rf "$logs"' EXIT

status=0
rows=()
for t in $targets; do
    mkdir -p "corpus/$t" "artifacts/$t"
    before=$(find "artifacts/$t" -type f | wc -l)
    set +e
    "${cargo[@]}" fuzz run -O "$t" "corpus/$t" -- \
        -max_total_time="$secs" -print_final_stats=1 -max_len=4096 >"$logs/$t.log" 2>&1
    rc=$?
    set -e
    execs=$(awk '/stat::number_of_executed_units/ {print $2}' "$logs/$t.log" | tail -1)
    rate=$(awk '/stat::average_exec_per_sec/ {print $2}' "$logs/$t.log" | tail -1)
    crashes=$(( $(find "artifacts/$t" -type f | wc -l) - before ))
    if [ "$rc" -ne 0 ] || [ "$crashes" -gt 0 ]; then
        status=1
        echo "== $t: exit $rc" >&2
        tail -40 "$logs/$t.log" >&2
    fi
    rows+=("$(printf '%-16s %8ss %14s %10s %8s' "$t" "$secs" "${execs:-?}" "${rate:-?}" "$crashes")")
done

printf '%-16s %9s %14s %10s %8s\n' target time executions exec/s crashes
printf '%s\n' "${rows[@]}"
exit "$status"
