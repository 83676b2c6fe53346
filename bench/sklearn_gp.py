#!/usr/bin/env python3
"""scikit-learn peer of the allocator's GP validation (thesis 7.1.1.3, Tables 7.3 and 7.4).

Reads an atoc dataset CSV (`# atoc-dataset 1`, `# meta {json}`, header, rows; the format is in
docs/bench-gp.md) and, for every horizon N and every output (omega_dr_radps, omega_dl_radps,
solve_time_s), fits sklearn.gaussian_process.GaussianProcessRegressor on the dataset's own
train split and scores it on its validation split, so the MSE and fit time can be set beside
atoc's on exactly the same data.

Strategy, as atoc-gp and Matlab fitrgp's 'FitMethod' 'sd':
  - inputs (the six feature columns) and target standardized with the training mean and
    population std (a constant column is centred, not divided), as atoc-gp's Standardizer;
  - kernel ConstantKernel * RBF(ARD, 6 length scales) + WhiteKernel, bounds as atoc-gp's box
    (standardized units): length scales [1e-3, 1e4], signal std [1e-3, 1e3], noise std
    [--noise-floor, 1e2]; start l = 1, signal std = noise std = 1/sqrt(2);
  - hyperparameters maximize the log marginal likelihood on a seeded random subset of
    --subset training points (L-BFGS-B from the start above plus --restarts random starts,
    sklearn's n_restarts_optimizer);
  - the predictor then conditions on ALL training points (capped by --max-train) with those
    hyperparameters fixed: a second GaussianProcessRegressor(kernel=fitted, optimizer=None).
    Note that sklearn's fit also evaluates the log marginal likelihood of the fixed kernel on
    that data, i.e. it factorizes the n x n matrix twice; fit_full_s includes both.

Output: a JSON file (--out, rewritten after every row with "complete": false until the last,
so an interrupted run keeps its finished rows) with one row per (horizon, output) and markdown tables like
Tables 7.3 (MSE) and 7.4 (RMSE) plus a timing table on stdout; progress goes to stderr.

`--self-test` builds a synthetic dataset in memory (known smooth functions plus Gaussian
noise), writes and re-reads it through the CSV parser, runs the same pipeline and exits
nonzero unless every validation MSE lies within a factor 2 of the injected noise variance.

Requirements: bench/requirements.txt (`pip install -r bench/requirements.txt`).
"""

import argparse
import csv
import io
import json
import math
import os
import sys
import time
import warnings

import numpy as np
import sklearn
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
from threadpoolctl import threadpool_limits

VERSION_LINE = "# atoc-dataset 1"
META_PREFIX = "# meta "
DATASET_VERSION = 1
HEADER = (
    "group,generator,split,horizon,step,x_m,y_m,theta_rad,i_r_a,omega_r_radps,e_r_rad,"
    "i_l_a,omega_l_radps,e_l_rad,x_t_m,y_t_m,theta_t_rad,v_t_mps,omega_t_radps,e_d_sq_m2,"
    "e_a,f_omega_r_radps,f_omega_l_radps,f_v_t_mps,f_omega_t_radps,omega_dr_radps,"
    "omega_dl_radps,solve_time_s,iterations,converged"
).split(",")
FEATURES = [
    "e_d_sq_m2",
    "e_a",
    "f_omega_r_radps",
    "f_omega_l_radps",
    "f_v_t_mps",
    "f_omega_t_radps",
]
# atoc_allocator::features::BODY_FRAME_NAMES, computed from the state and target columns.
BODY_FRAME = [
    "x_b_m",
    "y_b_m",
    "sin_heading_error",
    "cos_heading_error",
    "omega_r_radps",
    "omega_l_radps",
    "v_t_mps",
    "omega_t_radps",
]
FEATURE_SETS = {"thesis": FEATURES, "body_frame": BODY_FRAME}
RAW = [
    "x_m",
    "y_m",
    "theta_rad",
    "omega_r_radps",
    "omega_l_radps",
    "x_t_m",
    "y_t_m",
    "theta_t_rad",
    "v_t_mps",
    "omega_t_radps",
]
OUTPUTS = ["omega_dr_radps", "omega_dl_radps", "solve_time_s"]
GENERATORS = {"random", "educated", "closed_loop"}
SPLITS = {"train", "validation"}
INT_COLUMNS = {"group", "horizon", "step", "iterations"}
# Standardized-unit box of atoc-gp (gp/src/fit.rs `bounds`), as sklearn parameters.
LENGTH_SCALE_BOUNDS = (1e-3, 1e4)
SIGNAL_STD_BOUNDS = (1e-3, 1e3)
NOISE_STD_MAX = 1e2
# fitrgp's 'SigmaLowerBound' default (1e-2 std(y)), also atoc-gp's FitConfig::noise_floor.
DEFAULT_NOISE_FLOOR = 1e-2
# A std below this relative to the column's magnitude counts as constant (atoc-gp's rule).
MIN_REL_STD = 1e-12


class DatasetError(Exception):
    """The CSV is not an atoc dataset of the supported version."""


class Dataset:
    """Columns needed by the fit, as numpy arrays, plus the metadata header."""

    def __init__(self, meta, horizon, split, x, y, names=FEATURES):
        self.meta = meta
        self.names = names  # GP input names, x's column order
        self.horizon = horizon  # (n,) int
        self.split = split  # (n,) bool: True = train
        self.x = x  # (n, len(names)) GP inputs
        self.y = y  # dict output -> (n,)

    def horizons(self):
        return sorted(set(int(h) for h in self.horizon))


def body_frame(raw):
    """atoc_allocator::features::Features::input(BodyFrame) of the RAW columns."""
    c = {name: raw[:, k] for k, name in enumerate(RAW)}
    dx, dy = c["x_t_m"] - c["x_m"], c["y_t_m"] - c["y_m"]
    s, co = np.sin(c["theta_rad"]), np.cos(c["theta_rad"])
    delta = c["theta_t_rad"] - c["theta_rad"]
    return np.column_stack([
        co * dx + s * dy,
        -s * dx + co * dy,
        np.sin(delta),
        np.cos(delta),
        c["omega_r_radps"],
        c["omega_l_radps"],
        c["v_t_mps"],
        c["omega_t_radps"],
    ])


def parse_dataset(lines, source="<input>", features="thesis"):
    """Parses an iterable of text lines; raises DatasetError with the line number on any
    deviation from the format (version line, meta JSON, exact header, 30 fields, types).
    `features` picks the GP inputs: the stored thesis columns or the body-frame set."""
    if features not in FEATURE_SETS:
        raise DatasetError(f"features {features!r} not in {sorted(FEATURE_SETS)}")
    it = iter(lines)

    def next_line(what):
        try:
            return next(it).rstrip("\r\n")
        except StopIteration:
            raise DatasetError(f"{source}: file ends before the {what}") from None

    first = next_line("version line")
    if first != VERSION_LINE:
        raise DatasetError(
            f"{source}:1: expected version line {VERSION_LINE!r}, found {first[:80]!r}"
        )
    second = next_line("meta line")
    if not second.startswith(META_PREFIX):
        raise DatasetError(f"{source}:2: expected a line starting with {META_PREFIX!r}")
    try:
        meta = json.loads(second[len(META_PREFIX):])
    except json.JSONDecodeError as e:
        raise DatasetError(f"{source}:2: meta is not valid JSON: {e}") from None
    if not isinstance(meta, dict):
        raise DatasetError(f"{source}:2: meta must be a JSON object")
    if meta.get("version") != DATASET_VERSION:
        raise DatasetError(
            f"{source}:2: meta version is {meta.get('version')!r}, expected {DATASET_VERSION}"
        )
    header = next_line("header").split(",")
    if header != HEADER:
        missing = [c for c in HEADER if c not in header]
        extra = [c for c in header if c not in HEADER]
        raise DatasetError(
            f"{source}:3: header does not match format {DATASET_VERSION} "
            f"(missing {missing}, unexpected {extra}, or a different order)"
        )
    col = {name: i for i, name in enumerate(HEADER)}
    float_cols = [col[c] for c in FEATURES + RAW + OUTPUTS]
    horizon, split, rows = [], [], []
    for lineno, fields in enumerate(csv.reader(it), start=4):
        if not fields:
            raise DatasetError(f"{source}:{lineno}: empty line")
        if len(fields) != len(HEADER):
            raise DatasetError(
                f"{source}:{lineno}: {len(fields)} fields, expected {len(HEADER)}"
            )
        if fields[col["generator"]] not in GENERATORS:
            raise DatasetError(
                f"{source}:{lineno}: generator {fields[col['generator']]!r} not in {sorted(GENERATORS)}"
            )
        s = fields[col["split"]]
        if s not in SPLITS:
            raise DatasetError(f"{source}:{lineno}: split {s!r} not in {sorted(SPLITS)}")
        if fields[col["converged"]] not in ("0", "1"):
            raise DatasetError(f"{source}:{lineno}: converged must be 0 or 1")
        try:
            ints = {c: int(fields[col[c]]) for c in INT_COLUMNS}
        except ValueError:
            raise DatasetError(
                f"{source}:{lineno}: {sorted(INT_COLUMNS)} must be integers"
            ) from None
        if min(ints.values()) < 0:
            raise DatasetError(f"{source}:{lineno}: negative integer field")
        try:
            vals = [float(fields[i]) for i in float_cols]
        except ValueError:
            raise DatasetError(f"{source}:{lineno}: unparsable number") from None
        if not all(math.isfinite(v) for v in vals):
            raise DatasetError(f"{source}:{lineno}: non-finite GP input or output")
        horizon.append(ints["horizon"])
        split.append(s == "train")
        rows.append(vals)
    if not rows:
        raise DatasetError(f"{source}: no data rows")
    a = np.asarray(rows, dtype=np.float64)
    nf, nr = len(FEATURES), len(RAW)
    y = {name: a[:, nf + nr + k].copy() for k, name in enumerate(OUTPUTS)}
    x = a[:, :nf].copy() if features == "thesis" else body_frame(a[:, nf:nf + nr])
    names = FEATURE_SETS[features]
    return Dataset(meta, np.asarray(horizon), np.asarray(split), x, y, names)


def read_dataset(path, features="thesis"):
    with open(path, newline="", encoding="utf-8") as f:
        return parse_dataset(f, source=path, features=features)


def standardizer(a):
    """Mean and population std per column; std 1 for (near-)constant columns."""
    mean = a.mean(axis=0)
    std = a.std(axis=0)
    scale = np.maximum(np.abs(a).max(axis=0), np.finfo(float).tiny)
    std = np.where(std <= MIN_REL_STD * scale, 1.0, std)
    return mean, std


def make_kernel(d, noise_floor):
    """ConstantKernel * RBF(ARD) + WhiteKernel with atoc-gp's start and box."""
    sig_lo, sig_hi = SIGNAL_STD_BOUNDS
    return ConstantKernel(0.5, (sig_lo**2, sig_hi**2)) * RBF(
        length_scale=[1.0] * d, length_scale_bounds=LENGTH_SCALE_BOUNDS
    ) + WhiteKernel(0.5, (noise_floor**2, NOISE_STD_MAX**2))


def kernel_parts(kernel):
    """(constant, rbf, white) of a fitted `C * RBF + White` kernel."""
    return kernel.k1.k1, kernel.k1.k2, kernel.k2


def at_bounds(kernel, names):
    """Names of the hyperparameters within 1e-3 (log) of a bound: a hint the box binds."""
    theta, bounds = kernel.theta, kernel.bounds
    labels = ["signal_var"] + [f"length_scale[{n}]" for n in names] + ["noise_var"]
    hit = []
    for lab, t, (lo, hi) in zip(labels, theta, bounds):
        if t - lo < 1e-3:
            hit.append(f"{lab}=lower")
        elif hi - t < 1e-3:
            hit.append(f"{lab}=upper")
    return hit


def fit_one(x_tr, y_tr, x_va, y_va, args, log, names=FEATURES):
    """Fits and scores one GP; returns the JSON row without horizon/output."""
    n_total = len(y_tr)
    rng = np.random.default_rng(args.seed)
    if args.max_train and n_total > args.max_train:
        keep = np.sort(rng.choice(n_total, args.max_train, replace=False))
        x_tr, y_tr = x_tr[keep], y_tr[keep]
    n = len(y_tr)
    xm, xs = standardizer(x_tr)
    ym, ys = standardizer(y_tr[:, None])
    ym, ys = float(ym[0]), float(ys[0])
    z_tr, t_tr = (x_tr - xm) / xs, (y_tr - ym) / ys
    z_va = (x_va - xm) / xs

    sub = np.sort(rng.choice(n, args.subset, replace=False)) if n > args.subset else np.arange(n)
    hyper_gp = GaussianProcessRegressor(
        kernel=make_kernel(x_tr.shape[1], args.noise_floor),
        alpha=1e-10,
        optimizer="fmin_l_bfgs_b",
        n_restarts_optimizer=args.restarts,
        normalize_y=False,
        random_state=args.seed,
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        t0 = time.perf_counter()
        hyper_gp.fit(z_tr[sub], t_tr[sub])
        fit_hyper_s = time.perf_counter() - t0
    n_warn = sum(issubclass(w.category, ConvergenceWarning) for w in caught)
    kernel = hyper_gp.kernel_
    log(f"    hyper fit on {len(sub)} points: {fit_hyper_s:.2f} s, {kernel}")

    full_gp = GaussianProcessRegressor(kernel=kernel, alpha=1e-10, optimizer=None, normalize_y=False)
    t0 = time.perf_counter()
    full_gp.fit(z_tr, t_tr)
    fit_full_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    pred = full_gp.predict(z_va) * ys + ym
    predict_s = time.perf_counter() - t0
    mse = float(np.mean((y_va - pred) ** 2))
    log(f"    full fit on {n} points: {fit_full_s:.2f} s, predict {predict_s:.3f} s, mse {mse:.6g}")

    const, rbf, white = kernel_parts(kernel)
    ls = np.atleast_1d(rbf.length_scale) * xs
    return {
        "mse": mse,
        "rmse": math.sqrt(mse),
        "fit_hyper_s": fit_hyper_s,
        "fit_full_s": fit_full_s,
        "predict_s": predict_s,
        "n_train": n,
        "n_train_total": n_total,
        "n_fit_subset": int(len(sub)),
        "n_val": int(len(y_va)),
        "hyper": {
            "length_scales": {f: float(v) for f, v in zip(names, ls)},
            "signal_std": float(math.sqrt(const.constant_value) * ys),
            "noise_std": float(math.sqrt(white.noise_level) * ys),
            "target_mean": ym,
            "target_std": ys,
            "log_marginal_likelihood_subset": float(hyper_gp.log_marginal_likelihood_value_),
            "log_marginal_likelihood_full": float(full_gp.log_marginal_likelihood_value_),
            "at_bounds": at_bounds(kernel, names),
            "convergence_warnings": n_warn,
            "kernel_standardized": str(kernel),
        },
    }


def run(ds, dataset_name, args, log, on_row=None):
    """Fits every (horizon, output); calls `on_row(result)` after each row so that a long
    run interrupted midway keeps what it finished."""
    horizons = args.horizons or ds.horizons()
    present = set(ds.horizons())
    missing = [h for h in horizons if h not in present]
    if missing:
        raise DatasetError(f"horizons {missing} have no rows (dataset has {sorted(present)})")
    masks = {}
    for h in horizons:  # check every horizon before the first (long) fit
        tr = (ds.horizon == h) & ds.split
        va = (ds.horizon == h) & ~ds.split
        if tr.sum() < 2 or va.sum() < 1:
            raise DatasetError(
                f"horizon {h}: {int(tr.sum())} training and {int(va.sum())} validation rows, "
                "need at least 2 and 1"
            )
        masks[h] = (tr, va)
    result = {
        "tool": "scikit-learn",
        "version": sklearn.__version__,
        "numpy": np.__version__,
        "dataset": dataset_name,
        "settings": {
            "subset": args.subset,
            "seed": args.seed,
            "restarts": args.restarts,
            "max_train": args.max_train,
            "noise_floor": args.noise_floor,
            "threads": args.threads,
            "features": args.features,
        },
        "dataset_meta": ds.meta,
        "complete": False,
        "rows": [],
        "total_fit_s": 0.0,
    }
    for h in horizons:
        tr, va = masks[h]
        for out in OUTPUTS:
            log(f"N={h} {out}: {int(tr.sum())} train, {int(va.sum())} validation")
            r = fit_one(ds.x[tr], ds.y[out][tr], ds.x[va], ds.y[out][va], args, log, ds.names)
            result["total_fit_s"] += r["fit_hyper_s"] + r["fit_full_s"]
            result["rows"].append({"horizon": h, "output": out, **r})
            result["complete"] = len(result["rows"]) == len(horizons) * len(OUTPUTS)
            if on_row:
                on_row(result)
    return result


def write_json(path, result):
    """Writes through a temporary file, so the file is always a whole JSON document."""
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(result, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


def markdown(result):
    """Tables 7.3 (MSE), 7.4 (RMSE) and the fit times, one row per horizon."""
    by = {(r["horizon"], r["output"]): r for r in result["rows"]}
    hs = sorted({r["horizon"] for r in result["rows"]})
    labels = {"omega_dr_radps": "ω_dr", "omega_dl_radps": "ω_dl", "solve_time_s": "T"}
    out = []

    def table(title, cell, head):
        out.append(f"{title}\n")
        out.append("| N | " + " | ".join(head(labels[o]) for o in OUTPUTS) + " |")
        out.append("| :---: |" + " :---: |" * len(OUTPUTS))
        for h in hs:
            cells = [cell(by[(h, o)]) if (h, o) in by else "-" for o in OUTPUTS]
            out.append(f"| {h} | " + " | ".join(cells) + " |")
        out.append("")

    table("MSE (Table 7.3)", lambda r: f"{r['mse']:.4g}", lambda o: f"L_s,{o}")
    table("RMSE (Table 7.4)", lambda r: f"{r['rmse']:.4g}", lambda o: f"σ̂_{o}")
    table(
        "Fit time, hyperparameters + full [s] (n_train, n_val)",
        lambda r: f"{r['fit_hyper_s']:.2f} + {r['fit_full_s']:.2f} ({r['n_train']}, {r['n_val']})",
        lambda o: o,
    )
    out.append(f"Total fit time: {result['total_fit_s']:.2f} s (scikit-learn {result['version']})")
    return "\n".join(out)


def fmt_rust(v):
    """Shortest round-trip positional decimal, as Rust's `{}` Display of f64."""
    s = np.format_float_positional(v, unique=True, trim="-")
    return "-0" if s == "-0" else s


def synthetic_csv(n_groups, rows_per_group, horizons, noise_std, seed):
    """A dataset in the exact CSV format whose outputs are known smooth functions of the
    features plus N(0, noise_std[o]^2) noise; about 10 % of groups are validation."""
    rng = np.random.default_rng(seed)
    meta = {"version": DATASET_VERSION, "notes": "sklearn_gp.py --self-test synthetic data"}
    buf = io.StringIO()
    buf.write(VERSION_LINE + "\n" + META_PREFIX + json.dumps(meta) + "\n" + ",".join(HEADER) + "\n")
    group = 0
    for h in horizons:
        # A tenth of the groups (at least one) are validation, as the generator's per-group split.
        val = set(rng.permutation(n_groups)[: max(1, n_groups // 10)].tolist())
        for g in range(n_groups):
            split = "validation" if g in val else "train"
            for step in range(rows_per_group):
                state = rng.normal(size=9)
                target = rng.normal(size=5)
                f = np.array(
                    [
                        rng.uniform(0.0, 4.0),  # e_d_sq_m2
                        rng.uniform(0.0, 1.0),  # e_a
                        rng.uniform(-10.0, 10.0),  # omega_r
                        rng.uniform(-10.0, 10.0),  # omega_l
                        rng.uniform(0.0, 0.5),  # v_t
                        rng.uniform(-1.0, 1.0),  # omega_t
                    ]
                )
                clean = synthetic_truth(f, h)
                y = [clean[k] + noise_std[k] * rng.normal() for k in range(3)]
                row = (
                    [str(group), "random" if step % 2 else "educated", split, str(h), str(step)]
                    + [fmt_rust(v) for v in np.concatenate([state, target, f])]
                    + [fmt_rust(v) for v in y]
                    + [str(int(rng.integers(1, 30))), str(int(rng.random() < 0.95))]
                )
                buf.write(",".join(row) + "\n")
            group += 1
    return buf.getvalue()


def synthetic_truth(f, h):
    """Smooth outputs: ω_dr, ω_dl depend on distance, alignment, own wheel speed and target
    motion; T on distance and alignment (the rest of the inputs are irrelevant to it)."""
    d2, ea, wr, wl, vt, wt = f
    s = h / 100.0
    w_dr = 3.0 * np.tanh(d2 - 1.0) + 0.2 * wr + 4.0 * vt + 2.0 * s * wt
    w_dl = 3.0 * np.tanh(d2 - 1.0) + 0.2 * wl + 4.0 * vt - 2.0 * s * wt + np.sin(3 * ea)
    t = 0.001 * h * (1.0 + 0.5 * np.exp(-d2) + 0.3 * ea)
    return [w_dr, w_dl, t]


def self_test(args, log):
    noise_std = [0.1, 0.1, 0.002]
    horizons = [10]
    text = synthetic_csv(n_groups=120, rows_per_group=10, horizons=horizons, noise_std=noise_std, seed=1)
    # The parser must refuse what is not the format.
    for bad, what in [
        (text.replace(VERSION_LINE, "# atoc-dataset 2", 1), "version"),
        (text.replace("e_d_sq_m2", "e_d_m", 1), "header"),
        (text.replace(",validation,", ",val,", 1), "split"),
    ]:
        try:
            parse_dataset(io.StringIO(bad))
        except DatasetError as e:
            log(f"self-test: bad {what} rejected: {e}")
        else:
            log(f"self-test FAILED: a bad {what} was accepted")
            return 1
    ds = parse_dataset(io.StringIO(text), source="<self-test>")
    # Small enough for about a minute, and n_train > subset so the two-stage path
    # (hyperparameters on a subset, predictor on all points) and one restart are exercised.
    args.subset = min(args.subset, 500)
    args.restarts = min(args.restarts, 1)
    args.horizons = horizons
    result = run(ds, "<self-test>", args, log)
    print(markdown(result))
    ok = True
    for r in result["rows"]:
        var = noise_std[OUTPUTS.index(r["output"])] ** 2
        ratio = r["mse"] / var
        good = 0.5 <= ratio <= 2.0
        ok &= good
        print(
            f"self-test N={r['horizon']} {r['output']}: mse {r['mse']:.4g}, injected noise "
            f"variance {var:.4g}, ratio {ratio:.3f} -> {'ok' if good else 'FAIL'}"
        )
    print("self-test passed" if ok else "self-test FAILED")
    return 0 if ok else 1


def parse_args(argv):
    p = argparse.ArgumentParser(
        description="scikit-learn GP fit on an atoc dataset (thesis Tables 7.3/7.4 peer)."
    )
    p.add_argument("dataset", nargs="?", help="atoc dataset CSV")
    p.add_argument("--out", help="result JSON file")
    p.add_argument("--subset", type=int, default=2000, help="hyperparameter-fit subset size")
    p.add_argument("--seed", type=int, default=0, help="seed of the subsets and restarts")
    p.add_argument("--restarts", type=int, default=2, help="sklearn n_restarts_optimizer")
    p.add_argument(
        "--horizons",
        type=lambda s: [int(v) for v in s.split(",") if v],
        help="comma-separated horizons (default: all in the dataset)",
    )
    p.add_argument("--max-train", type=int, default=0, help="cap on training points (0 = all)")
    p.add_argument(
        "--noise-floor",
        type=float,
        default=DEFAULT_NOISE_FLOOR,
        help="lower bound of the noise std, standardized units (fitrgp/atoc default 1e-2)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="BLAS threads (default 1: OpenBLAS's threaded Cholesky was ~10x slower on the "
        "2 shared cores under load; try 2 on an idle machine)",
    )
    p.add_argument(
        "--features",
        choices=sorted(FEATURE_SETS),
        default="thesis",
        help="GP inputs: the thesis's 7.1.1.3 columns, or body_frame (atoc train's default)",
    )
    p.add_argument("--self-test", action="store_true", help="synthetic check, exit 1 on failure")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    a = p.parse_args(argv)
    if a.subset < 2 or a.restarts < 0 or a.max_train < 0 or a.threads < 1:
        p.error("need --subset >= 2, --restarts >= 0, --max-train >= 0, --threads >= 1")
    if a.max_train and a.max_train < 2:
        p.error("--max-train must be 0 or >= 2")
    if not (math.isfinite(a.noise_floor) and 0 < a.noise_floor < NOISE_STD_MAX):
        p.error(f"--noise-floor must be in (0, {NOISE_STD_MAX})")
    if not a.self_test and (not a.dataset or not a.out):
        p.error("DATASET and --out are required (or use --self-test)")
    return a


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)

    def log(msg):
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    with threadpool_limits(limits=args.threads, user_api="blas"):
        if args.self_test:
            return self_test(args, log)
        created = not os.path.exists(args.out)
        try:
            ds = read_dataset(args.dataset, args.features)
            with open(args.out, "a", encoding="utf-8"):
                pass  # fail now, not after an hour of fitting, if --out is not writable
            result = run(ds, args.dataset, args, log, on_row=lambda r: write_json(args.out, r))
        except (DatasetError, OSError, UnicodeDecodeError) as e:
            print(f"error: {e}", file=sys.stderr)
            if created and os.path.exists(args.out) and os.path.getsize(args.out) == 0:
                os.remove(args.out)
            return 2
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
