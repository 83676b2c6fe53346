#!/usr/bin/env python3
"""Print an atoc chase from its JSON traffic: one line per control period (clock tick) with
the target's position, each robot's pose and its latest wheel command, then a summary (JSON).

The services must run with `--format json` (postcard payloads are counted as undecodable).
Stops when the world ends (world-sim's liveliness token goes away), after --count periods or
after --duration-s of wall time, whichever comes first.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import queue
import sys
import time
from importlib import metadata

import zenoh

# atoc_protocol::PROTOCOL_VERSION, written in every payload.
PROTOCOL_VERSION = 2

# After world-sim's token is gone, keep reading until the link has been quiet this long: the
# token's removal may overtake the last samples on their way through the router.
QUIET_AFTER_WORLD_S = 0.5


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--connect", default=os.environ.get("ATOC_CONNECT", "tcp/127.0.0.1:7447"),
                   help="router endpoint (env ATOC_CONNECT; default %(default)s)")
    p.add_argument("--world", default=os.environ.get("ATOC_WORLD", "default"),
                   help="world id (env ATOC_WORLD; default %(default)s)")
    p.add_argument("--duration-s", type=float, default=None,
                   help="stop after this much wall time")
    p.add_argument("--count", type=int, default=None,
                   help="stop after this many control periods")
    p.add_argument("--transient-s", type=float, default=5.0,
                   help="score errors from this simulated time on, as world-sim's [score] "
                        "transient_s (default %(default)s)")
    return p.parse_args()


def decode(sample_bytes: bytes, encoding: str) -> tuple[str, dict]:
    """The message type and its fields; ValueError for anything but an atoc JSON message."""
    if not encoding.startswith(("application/json", "text/json")):
        raise ValueError(f"encoding {encoding!r} is not JSON (start the services with --format json)")
    envelope = json.loads(sample_bytes)
    if envelope.get("version") != PROTOCOL_VERSION:
        raise ValueError(f"protocol version {envelope.get('version')!r}, expected {PROTOCOL_VERSION}")
    (kind, fields), = envelope["message"].items()
    return kind, fields


class Chase:
    """What the printed lines and the summary are made of."""

    def __init__(self, transient_s: float):
        self.transient_s = transient_s
        self.ticks = 0
        self.truth_uav = 0
        self.commands = 0
        self.undecodable = 0
        self.last_truth_ns: int | None = None
        self.uav: dict | None = None          # latest TruthUav
        self.uav_by_stamp: dict[int, list] = {}  # the latest UAV x, y by stamp, for the robots
        self.poses: dict[str, list] = {}      # robot -> [x, y, theta]
        self.cmds: dict[str, list] = {}       # robot -> [omega_r, omega_l]
        self.err_sq: dict[str, float] = {}    # robot -> sum of squared position errors
        self.err_n: dict[str, int] = {}

    def on_sample(self, kind: str, m: dict) -> str | None:
        """Update from one message; the line to print at a clock tick."""
        # Fields are read before any state changes: a malformed message changes nothing.
        if kind == "TruthUav":
            stamp, xy = m["stamp_ns"], m["position_m"][:2]
            self.truth_uav += 1
            self.uav, self.last_truth_ns = m, stamp
            # world-sim publishes every robot right after the UAV: older stamps are done.
            self.uav_by_stamp = {stamp: xy}
        elif kind == "TruthUgv":
            stamp, robot, (x, y, th) = m["stamp_ns"], m["robot"], m["state"][:3]
            self.poses[robot] = [x, y, th]
            uav = self.uav_by_stamp.get(stamp)
            # stamp * 1e-9 as world-sim (atoc_control::time::ns_to_s): the same samples count.
            if uav is not None and stamp * 1e-9 >= self.transient_s:
                d = math.hypot(uav[0] - x, uav[1] - y)
                self.err_sq[robot] = self.err_sq.get(robot, 0.0) + d * d
                self.err_n[robot] = self.err_n.get(robot, 0) + 1
        elif kind == "WheelCmd":
            robot, omega = m["robot"], [m["omega_dr_radps"], m["omega_dl_radps"]]
            self.commands += 1
            self.cmds[robot] = omega
        elif kind == "ClockTick":
            stamp = m["stamp_ns"]
            self.ticks += 1
            return self.line(stamp)
        return None

    def line(self, stamp_ns: int) -> str:
        out = [f"t={stamp_ns * 1e-9:.3f}s"]
        if self.uav is not None:
            out.append("target=({:.3f},{:.3f},{:.3f})m".format(*self.uav["position_m"]))
        for robot, (x, y, th) in sorted(self.poses.items()):
            part = f"{robot}=({x:.3f},{y:.3f},{th:.3f}rad)"
            if self.uav is not None:
                ux, uy = self.uav["position_m"][:2]
                part += f" err={math.hypot(ux - x, uy - y):.3f}m"
            if robot in self.cmds:
                part += " cmd=({:.2f},{:.2f})rad/s".format(*self.cmds[robot])
            out.append(part)
        return " ".join(out)

    def summary(self) -> dict:
        robots = {}
        for robot, pose in sorted(self.poses.items()):
            n = self.err_n.get(robot, 0)
            robots[robot] = {
                "pose": pose,
                "position_error_rms_m": math.sqrt(self.err_sq[robot] / n) if n else None,
                "samples": n,
            }
        last = None if self.last_truth_ns is None else self.last_truth_ns * 1e-9
        return {
            "periods": self.ticks,
            "truth_uav": self.truth_uav,
            "commands": self.commands,
            "undecodable": self.undecodable,
            "last_truth_s": last,
            "target": None if self.uav is None else self.uav["position_m"],
            "robots": robots,
        }


def subscribe(session: zenoh.Session, world: str, inbox: queue.Queue) -> list:
    """Truth, wheel commands and the clock into `inbox` as ("data", key, encoding, bytes), and
    ("world gone", key, None, None) when world-sim's liveliness token is removed. Callbacks
    run on zenoh's threads: the main loop reads the inbox in arrival order."""
    prefix = f"atoc/{world}"

    def on_data(s: zenoh.Sample) -> None:
        inbox.put(("data", str(s.key_expr), str(s.encoding), s.payload.to_bytes()))

    def on_alive(s: zenoh.Sample) -> None:
        if s.kind == zenoh.SampleKind.DELETE:
            inbox.put(("world gone", str(s.key_expr), None, None))

    subs = [session.declare_subscriber(f"{prefix}/{k}", on_data)
            for k in ("truth/**", "ugv/*/cmd", "clock")]
    subs.append(session.liveliness().declare_subscriber(
        f"{prefix}/alive/world-sim/*", on_alive, history=True))
    return subs


def follow(inbox: queue.Queue, chase: Chase, args: argparse.Namespace) -> None:
    """Print a line per period until the world is gone, --count or --duration-s."""
    start = time.monotonic()
    world_gone = False
    while args.count is None or chase.ticks < args.count:
        if args.duration_s is not None and time.monotonic() - start >= args.duration_s:
            return
        try:
            what, key, encoding, payload = inbox.get(timeout=QUIET_AFTER_WORLD_S)
        except queue.Empty:
            if world_gone:
                return
            continue
        if what == "world gone":
            world_gone = True
            continue
        try:
            kind, m = decode(payload, encoding)
            line = chase.on_sample(kind, m)
        except (ValueError, KeyError, TypeError, IndexError) as e:
            chase.undecodable += 1
            if chase.undecodable == 1:
                print(f"undecodable sample on {key} (counted, skipped): {e}", file=sys.stderr)
            continue
        if line is not None:
            print(line, flush=True)


def main() -> int:
    args = parse_args()
    zenoh.init_log_from_env_or("error")
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    try:
        session = zenoh.open(conf)
    except zenoh.ZError as e:
        print(f"cannot connect to {args.connect}: {e}", file=sys.stderr)
        return 1
    inbox: queue.Queue = queue.Queue()
    chase = Chase(args.transient_s)
    subs = subscribe(session, args.world, inbox)
    print(f"ready: eclipse-zenoh {metadata.version('eclipse-zenoh')}, world {args.world!r} "
          f"on {args.connect}", flush=True)
    try:
        follow(inbox, chase, args)
    except KeyboardInterrupt:
        pass
    finally:
        for s in subs:
            s.undeclare()
        session.close()
    print("summary: " + json.dumps(chase.summary()), flush=True)
    if chase.ticks == 0 and chase.truth_uav == 0:
        print(f"no atoc samples on world {args.world!r}: services started with --format json "
              f"and connected to {args.connect}?", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
