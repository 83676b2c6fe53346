#!/usr/bin/env python3
"""CasADi + IPOPT peer for `atoc bench nmpc`, and an independent check of the NMPC cost.

It builds the NMPC problem of thesis 6.3.6 in CasADi symbolics, exactly as the `atoc-nmpc`
crate formulates it (see its module docs), and solves it with IPOPT (single shooting, exact
Hessian, print_level 0):

    minimize over u = [w_dr(0), w_dl(0), ..., w_dr(N-1), w_dl(N-1)]   (2N inputs)
        J(u) = sum_{k=1..N} c_d |p_t(k) - p(k)|^2 + c_theta sin^2(theta_t(k) - theta(k))
                          + e_vw(k)^T diag(c_v, c_omega) e_vw(k)
             + sum_{k=0..N-1} r_right w_dr(k)^2 + r_left w_dl(k)^2
        e_vw(k) = [v_t, omega_t] - DDR2uni(omega_r(k), omega_l(k))                    (3.1.6)
    subject to  xi(k+1)   = RK4 of the 9-state DDR (5.1.2, wheels A.1.4) over Ts with u(k)
                            held, in `substeps` equal steps (Algorithm 1, bound 6.1.10)
                xi_t(k+1) = one RK4 step over Ts of the unicycle (3.1.1) at (v_t, omega_t)
                omega_min <= u <= omega_max

Input: JSON lines (a file given with --input, or stdin). Each line is either a bare instance
(the format of docs/instance-format.md, with every parameter resolved under "params": make
one with `atoc solve --resolved --instance FILE.json`) or a bench job wrapping one:

    {"id": "warm-N30-s12", "mode": "warm", "repeats": 1, "instance": {...},
     "substeps": 1, "ours": {"inputs": [...], "cost": 12.3}}

Output: JSON lines on stdout. One {"record": "instance", ...} per input line with the IPOPT
solve (times measured with time.perf_counter around each solver() call, IPOPT's own t_wall,
iterations, final cost, status, inputs) and, when the job carries our solution, "ours_cost":
our inputs evaluated by this CasADi cost (an independent check of the Rust cost). Then one
{"record": "summary", "solver": "ipopt", "horizon", "mode", "p50_ms", "p99_ms",
"iterations_p50", "cost_p50", ...} per (horizon, mode), the same fields the Rust bench prints.

`--probe` only imports casadi and prints its version (the bench uses it to skip this peer
cleanly when python or casadi is missing). `--jit` compiles the NLP functions to C first
(slow to build: minutes at N = 30; the bench does not use it).

Requirements: bench/requirements.txt (`pip install -r bench/requirements.txt`).
"""

import argparse
import json
import math
import sys
import time

# Left end of RK4's real stability interval (6.1.9): the negative root of R(z) = +1.
RK4_REAL_LIMIT = 2.785293563405282


def import_casadi():
    try:
        import casadi  # noqa: F401
    except ImportError as e:  # reported by the bench as a skipped peer
        print(f"casadi is not installed: {e}", file=sys.stderr)
        sys.exit(3)
    return casadi


def percentile(values, q):
    """Nearest-rank percentile, the same definition as the Rust bench; None without data."""
    s = sorted(values)
    if not s:
        return None  # JSON null: no data
    rank = max(1, math.ceil(q * len(s)))
    return s[min(rank, len(s)) - 1]


def wheel_matrices(w):
    """F and G of A.1.4 for one wheel (state [i, omega, e_i], input omega_d)."""
    r, l, k, b, j = (w["resistance_ohm"], w["inductance_h"], w["motor_constant"],
                     w["friction"], w["inertia_kg_m2"])
    kp, ki = w["kp"], w["ki"]
    f = [[-r / l, -(k + kp) / l, ki / l],
         [k / j, -b / j, 0.0],
         [0.0, -1.0, 0.0]]
    g = [kp / l, 0.0, 1.0]
    return f, g


def substeps_for(ddr, ts_s):
    """Algorithm 1: fewest equal RK4 substeps within T_max = 2.785 / max|lambda| (6.1.10)."""
    import numpy as np

    lam = 0.0
    for side in ("right", "left"):
        f, _ = wheel_matrices(ddr[side])
        lam = max(lam, max(abs(np.linalg.eigvals(np.array(f)))))
    if lam <= 1e-12:
        return 1
    t_max = RK4_REAL_LIMIT / lam
    return 1 if ts_s <= t_max else int(math.ceil(ts_s / t_max))


class Problem:
    """The CasADi NLP of one horizon and one parameter set; built once, solved many times."""

    def __init__(self, ca, horizon, ts_s, nmpc, ddr, substeps, jit=False):
        self.ca = ca
        self.horizon = horizon
        self.lbx = [nmpc["omega_min_radps"]] * (2 * horizon)
        self.ubx = [nmpc["omega_max_radps"]] * (2 * horizon)
        w = nmpc["weights"]
        rad, axle = ddr["wheel_radius_m"], ddr["axle_length_m"]
        fr, gr = wheel_matrices(ddr["right"])
        fl, gl = wheel_matrices(ddr["left"])
        fr, gr, fl, gl = (ca.DM(m) for m in (fr, gr, fl, gl))

        u = ca.SX.sym("u", 2 * horizon)
        p = ca.SX.sym("p", 14)  # agent state (9), target pose (3), v_t, omega_t
        xi = p[0:9]
        pose_t = p[9:12]
        v_t, om_t = p[12], p[13]

        def ddr_dot(x, ud):
            v = rad * (x[4] + x[7]) / 2.0
            om = rad / axle * (x[4] - x[7])
            dr = ca.mtimes(fr, x[3:6]) + gr * ud[0]
            dl = ca.mtimes(fl, x[6:9]) + gl * ud[1]
            return ca.vertcat(v * ca.cos(x[2]), v * ca.sin(x[2]), om, dr, dl)

        def uni_dot(x):
            return ca.vertcat(v_t * ca.cos(x[2]), v_t * ca.sin(x[2]), om_t)

        def rk4(f, x, h):
            k1 = f(x)
            k2 = f(x + 0.5 * h * k1)
            k3 = f(x + 0.5 * h * k2)
            k4 = f(x + h * k3)
            return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

        h = ts_s / substeps
        cost = 0
        for k in range(horizon):
            uk = u[2 * k:2 * k + 2]
            for _ in range(substeps):
                xi = rk4(lambda x: ddr_dot(x, uk), xi, h)
            pose_t = rk4(uni_dot, pose_t, ts_s)
            ex = pose_t[0] - xi[0]
            ey = pose_t[1] - xi[1]
            sth = ca.sin(pose_t[2] - xi[2])
            v = rad * (xi[4] + xi[7]) / 2.0
            om = rad / axle * (xi[4] - xi[7])
            cost += (w["c_d"] * (ex * ex + ey * ey)
                     + w["c_theta"] * sth * sth
                     + w["c_v"] * (v_t - v) ** 2
                     + w["c_omega"] * (om_t - om) ** 2
                     + w["r_right"] * uk[0] ** 2
                     + w["r_left"] * uk[1] ** 2)

        self.cost_fn = ca.Function("J", [u, p], [cost])
        opts = {
            "print_time": False,
            "record_time": True,  # fills t_wall_total
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.hessian_approximation": "exact",
            "ipopt.max_iter": 3000,
            # Return a point inside the original bounds (IPOPT relaxes them by 1e-8).
            "ipopt.honor_original_bounds": "yes",
        }
        if jit:
            # Compile the NLP functions (cost, gradient, exact Hessian) to C, as the thesis
            # compiled its CasADi functions to mex (8.1); needs a C compiler.
            opts.update({"jit": True, "compiler": "shell",
                         "jit_options": {"flags": ["-O1"], "verbose": False}})
        t0 = time.perf_counter()
        self.solver = ca.nlpsol("nmpc", "ipopt", {"x": u, "p": p, "f": cost}, opts)
        self.build_s = time.perf_counter() - t0

    @staticmethod
    def params_vector(inst):
        t = inst["target"]
        return list(inst["state"]) + [t[0], t[1], t[2], t[3], t[4]]

    def solve(self, inst, u0):
        p = self.params_vector(inst)
        t0 = time.perf_counter()
        sol = self.solver(x0=u0, p=p, lbx=self.lbx, ubx=self.ubx)
        dt = time.perf_counter() - t0
        st = self.solver.stats()
        return sol, dt, st

    def cost(self, inst, u):
        return float(self.cost_fn(u, self.params_vector(inst)))


def resolved_params(inst):
    params = inst.get("params")
    if not params or "nmpc" not in params or "ddr" not in params:
        raise ValueError("instance needs fully resolved params.nmpc and params.ddr "
                         "(the bench writes them; see docs/instance-format.md)")
    return params["nmpc"], params["ddr"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--input", help="JSON-lines file (default: stdin)")
    ap.add_argument("--probe", action="store_true", help="print the casadi version and exit")
    ap.add_argument("--jit", action="store_true",
                    help="compile the NLP functions to C (needs a C compiler)")
    args = ap.parse_args()

    ca = import_casadi()
    if args.probe:
        print(json.dumps({"casadi": ca.__version__}))
        return

    src = open(args.input) if args.input else sys.stdin
    problems = {}
    groups = {}
    for lineno, line in enumerate(src, 1):
        line = line.strip()
        if not line:
            continue
        job = json.loads(line)
        inst = job["instance"] if "instance" in job else job
        n = int(inst["horizon"])
        ts_s = float(inst["ts_s"])
        nmpc, ddr = resolved_params(inst)
        substeps = substeps_for(ddr, ts_s)
        if "substeps" in job and int(job["substeps"]) != substeps:
            raise ValueError(f"line {lineno}: substeps {job['substeps']} from the bench, "
                             f"{substeps} here")
        key = (n, ts_s, json.dumps(nmpc, sort_keys=True), json.dumps(ddr, sort_keys=True))
        if key not in problems:
            problems[key] = Problem(ca, n, ts_s, nmpc, ddr, substeps, jit=args.jit)
            print(f"built N={n} in {problems[key].build_s:.1f} s", file=sys.stderr, flush=True)
        prob = problems[key]

        warm = inst.get("warm_start")
        u0 = list(warm) if warm is not None else list(prob.ubx)  # cold: upper bound (8.1)
        repeats = max(1, int(job.get("repeats", 1)))
        times, walls = [], []
        for _ in range(repeats):
            sol, dt, st = prob.solve(inst, u0)
            times.append(dt * 1e3)
            walls.append(st["t_wall_total"] * 1e3 if "t_wall_total" in st else None)
        # IPOPT works on bounds relaxed by bound_relax_factor (1e-8): clip its point back to
        # the box and evaluate the cost there, rather than report sol["f"], which is taken
        # at the relaxed point and can undercut any feasible cost by ~1e-9 relative.
        u = [min(max(float(v), lo), hi)
             for v, lo, hi in zip(sol["x"].full().ravel(), prob.lbx, prob.ubx)]
        rec = {
            "record": "instance",
            "id": job.get("id", f"line{lineno}"),
            "mode": job.get("mode", "cold" if warm is None else "warm"),
            "horizon": n,
            "times_ms": times,
            "t_wall_ms": walls,
            "iterations": int(st.get("iter_count", -1)),
            "cost": prob.cost(inst, u),
            "cost_ipopt": float(sol["f"]),
            "status": st.get("return_status", "unknown"),
            "success": bool(st.get("success", False)),
            "inputs": u,
        }
        ours = job.get("ours")
        if ours is not None:
            rec["ours_cost"] = prob.cost(inst, ours["inputs"])
        print(json.dumps(rec), flush=True)
        g = groups.setdefault((n, rec["mode"]), {"t": [], "w": [], "it": [], "c": []})
        g["t"].extend(times)
        g["w"].extend(walls)
        g["it"].append(rec["iterations"])
        g["c"].append(rec["cost"])

    for (n, mode), g in sorted(groups.items()):
        print(json.dumps({
            "record": "summary",
            "solver": "ipopt",
            "horizon": n,
            "mode": mode,
            "p50_ms": percentile(g["t"], 0.5),
            "p99_ms": percentile(g["t"], 0.99),
            "iterations_p50": percentile(g["it"], 0.5),
            "cost_p50": percentile(g["c"], 0.5),
            "t_wall_p50_ms": percentile([w for w in g["w"] if w is not None], 0.5),
            "samples": len(g["t"]),
        }), flush=True)


if __name__ == "__main__":
    main()
