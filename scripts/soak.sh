#!/usr/bin/env bash
# Realtime soak of the whole system on loopback (issue 12, part 5): builds release, starts
# `atoc router`, one compute node, one agent and world-sim as processes, runs the chase for
# MINUTES (default 10) of realtime, and samples every service's RSS (VmRSS) at start, every
# minute and at the end. Prints the RSS table, the queue depths and the counters from the
# services' reports. Exits 1 when a service's RSS grew, from the first sample after the
# one-minute warm-up to the end, by more than RSS_GROWTH_MB (default 2 MB) — memory must stay
# flat. Not part of CI:
#   scripts/soak.sh 10
# ATOC_PROFILE=debug uses the binaries `cargo test --workspace` built (target/debug) instead of
# a release build.
set -euo pipefail

minutes="${1:-10}"
growth_mb="${RSS_GROWTH_MB:-2}"
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
profile="${ATOC_PROFILE:-release}"
if [ "$profile" = release ]; then
    cargo build --release -q --workspace --bins
else
    cargo build -q --workspace --bins
fi
bin="${CARGO_TARGET_DIR:-$root/target}/$profile"

dir="$(mktemp -d /tmp/atoc-soak.XXXXXX)"
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
endpoint="tcp/127.0.0.1:$port"
world="soak"
duration_s=$(( minutes * 60 ))
client=(--mode client --connect "$endpoint" --world "$world")
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
}
trap cleanup EXIT

export RUST_LOG="${RUST_LOG:-warn}"
"$bin/atoc" router --listen "$endpoint" --world "$world" --run-for-s $(( duration_s + 120 )) \
    >/dev/null 2>"$dir/router.log" &
router=$!; pids+=("$router")
sleep 1
"$bin/compute-node" "${client[@]}" --node node0 --report "$dir/compute-node.json" \
    2>"$dir/compute-node.log" &
node=$!; pids+=("$node")
"$bin/agent" "${client[@]}" --robot ugv0 --placement remote_with_fallback --clock realtime \
    >"$dir/agent.json" 2>"$dir/agent.log" &
agent=$!; pids+=("$agent")
for role_id in "compute-node node0" "agent ugv0"; do
    set -- $role_id
    for _ in $(seq 1 60); do
        "$bin/atoc" health "${client[@]}" --role "$1" --id "$2" --timeout-s 2 >/dev/null 2>&1 && break
        sleep 0.5
    done
done
sleep 1
"$bin/world-sim" "${client[@]}" --clock realtime --scenario thesis --duration-s "$duration_s" \
    --seed 1 >"$dir/world-sim.json" 2>"$dir/world-sim.log" &
world_sim=$!; pids+=("$world_sim")

names=(router compute-node agent world-sim)
procs=("$router" "$node" "$agent" "$world_sim")
rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$1/status" 2>/dev/null || echo 0; }
sample() { # label
    local row="$1"
    for p in "${procs[@]}"; do row="$row $(rss_kb "$p")"; done
    echo "$row" >>"$dir/rss.txt"
}
sleep 5
sample "start"
for m in $(seq 1 "$minutes"); do
    # Sleep to the next minute, or less if world-sim ends first.
    # (`end` rows: the last one taken while world-sim still ran is the table's end.)
    for _ in $(seq 1 60); do kill -0 "$world_sim" 2>/dev/null || break; sample "end"; sleep 1; done
    kill -0 "$world_sim" 2>/dev/null || break
    sample "${m}min"
done
# The end: the last sample while every service still runs, then the reports.
while kill -0 "$world_sim" 2>/dev/null; do
    sample "end"; sleep 1
done
wait "$world_sim" || { echo "world-sim failed" >&2; tail -20 "$dir/world-sim.log" >&2; exit 1; }
for p in "$agent" "$node"; do kill -INT "$p"; done
for p in "$agent" "$node"; do wait "$p" || { echo "a service failed at stop" >&2; exit 1; }; done

# The last `end` row is the one taken just before world-sim finished.
awk '$1 != "end"' "$dir/rss.txt" >"$dir/rss.table"
grep '^end' "$dir/rss.txt" | tail -1 >>"$dir/rss.table" || true

echo "RSS (MB) of each service, $minutes min realtime (logs and reports in $dir):"
printf '%-8s' sample; printf ' %13s' "${names[@]}"; echo
awk '{printf "%-8s", $1; for (i = 2; i <= NF; i++) printf " %13.1f", $i / 1024; print ""}' "$dir/rss.table"

python3 - "$dir" "$growth_mb" <<'PY'
import json, sys
d, growth_mb = sys.argv[1], float(sys.argv[2])
world = json.load(open(f"{d}/world-sim.json"))
agent = json.load(open(f"{d}/agent.json"))
node = json.load(open(f"{d}/compute-node.json"))
score = world["scores"]["ugv0"]
print(f"chase: {world['steps']} ticks, {world['sim_time_s']:.0f} s simulated, position RMS "
      f"{score['position_error_rms_m']:.4f} m, missed deadlines {world['missed_deadlines_total']}, "
      f"watchdog stops {world['watchdog_stops'].get('ugv0', 0)}")
print("queue depths (most waiting at once) / dropped:")
print(f"  world-sim commands   {world.get('queue_high_water')} / {world.get('queue_dropped')}")
b = agent["bad_inputs"]
print(f"  agent inbox          {b.get('inbox_high_water')} / {b.get('inbox_dropped')}")
print(f"  compute-node inbox   {node.get('inbox_high_water')} / {node.get('inbox_dropped')}")
pool = node.get("pool") or {}
print(f"  compute-node pool    {pool.get('queue_depth_max')} (capacity {pool.get('capacity')})")
print("counters:")
print(f"  world-sim: applied {world['commands_applied']}, rejected {world['rejected_commands']}, "
      f"refusals {world.get('refusals')}")
print(f"  agent: steps {agent['steps']}, remote fresh {agent['remote_fresh']}, fallbacks "
      f"{agent['fallbacks']}, skipped ticks {agent['skipped_ticks']}, refusals {b.get('reasons')}")
print(f"  compute-node: solved {pool.get('solved')}, busy {pool.get('busy')}, rejected "
      f"{pool.get('rejected')}, published {node['published']}, refusals {node.get('refusals')}")

rows = [l.split() for l in open(f"{d}/rss.table")]
names = ["router", "compute-node", "agent", "world-sim"]
warm = next((r for r in rows if r[0] == "1min"), rows[0])
end = rows[-1]
bad = False
for i, n in enumerate(names, start=1):
    g = (int(end[i]) - int(warm[i])) / 1024
    ok = g <= growth_mb
    bad |= not ok
    print(f"RSS growth after warm-up, {n}: {g:+.1f} MB ({'ok' if ok else 'ABOVE'} the {growth_mb:.0f} MB bound)")
sys.exit(1 if bad else 0)
PY
