"""The noise-learning gradient of the INS model in this checkout against an earlier commit's, in
one process.

What is measured
    ``jaxnav.learn.negative_log_likelihood`` of the 22-state INS model (the simulated inclined
    circle of ``bench_learn.py``: 50 Hz IMU, 1 Hz RTK fixes, IMU preset
    ``adis16405-calibrated``, ``--duration`` seconds) and ``eqx.filter_value_and_grad`` of it
    with respect to all noise parameters (``nav.ins_params``), for each filter of
    ``--filters``, built once from this checkout's ``jaxnav`` and once from ``--base``'s (its
    ``jaxnav/`` extracted by ``git archive`` and imported as ``jaxnav_base``, as in
    ``bench_vs_commit.py``). Both get the same data. Per filter and version: lower + compile
    seconds of the value-and-gradient program, then the forward loss and the value and
    gradient over ``--repeats`` interleaved calls (median and minimum), the speed-up (base over
    this checkout, > 1: this checkout faster), and the largest differences of the loss and of
    the gradient between the versions (round-off where the arithmetic was reordered).

How to run
    python benchmarks/bench_grad_vs_commit.py --base b9ebb69                 # ACKF and EKF, 100 s
    python benchmarks/bench_grad_vs_commit.py --base b9ebb69 --filters ackf --duration 400
    JSON goes to benchmarks/results/bench_grad_vs_commit.json unless --out is given.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from unittest import mock

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_vs_commit import _extract_base  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "bench_grad_vs_commit.json"


def _problem(pkg: str, duration: float):
    """``(params, data, steps)`` of ``bench_learn.py``'s learning problem, built with package ``pkg``."""
    import bench_learn

    nav = importlib.import_module(pkg + ".nav")
    spec, steps, data = bench_learn.problem(duration, pkg=pkg)
    return nav.ins_params(spec, bench_learn.RTK_STD), data, int(steps.has_z.shape[0])


def learning_loss(pkg: str, filter_name: str, duration: float):
    """``(loss, (params, seq), steps)``: the learning loss ``loss(params, seq)`` of filter
    ``filter_name`` on :func:`_problem`'s data, built with package ``pkg``."""
    learn = importlib.import_module(pkg + ".learn")
    nav = importlib.import_module(pkg + ".nav")
    params, (model_fn, seq), n_steps = _problem(pkg, duration)
    filt = nav.make_filter(filter_name)

    def loss(p, s):
        return learn.negative_log_likelihood(p, model_fn, filt, s)

    return loss, (params, seq), n_steps


def _programs(pkg: str, filter_name: str, duration: float):
    import equinox as eqx

    loss, args, n_steps = learning_loss(pkg, filter_name, duration)
    t0 = time.perf_counter()
    vg = eqx.filter_jit(eqx.filter_value_and_grad(loss)).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    fwd = eqx.filter_jit(loss).lower(*args).compile()
    return dict(fwd=fwd, vg=vg, args=args, compile_s=compile_s, steps=n_steps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", required=True, help="the commit to compare with")
    ap.add_argument("--filters", default="ackf,ekf", help="comma-separated make_filter names")
    ap.add_argument("--duration", type=float, default=100.0, help="seconds of the run (50 Hz steps)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--store", action="store_true", help="also this checkout storing the step residuals")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    import jax
    import numpy as np
    from _machine import cpu_model

    tmp = tempfile.TemporaryDirectory()
    full = _extract_base(args.base, Path(tmp.name))
    sys.path.insert(0, tmp.name)
    import jaxnav  # noqa: F401  (float64)
    from jaxnav.filters import _scan

    load0 = os.getloadavg()
    rows = []
    for name in args.filters.split(","):
        progs = {"this": _programs("jaxnav", name, args.duration)}
        if args.store:
            with mock.patch.object(_scan, "_REMAT_STEPS", False):
                progs["this-store"] = _programs("jaxnav", name, args.duration)
        progs["base"] = _programs("jaxnav_base", name, args.duration)
        times = {(v, k): [] for v in progs for k in ("fwd", "vg")}
        outs = {}
        for v, p in progs.items():  # warm-up
            outs[v] = jax.block_until_ready(p["vg"](*p["args"]))
            jax.block_until_ready(p["fwd"](*p["args"]))
        for r in range(args.repeats):
            order = list(progs) if r % 2 == 0 else list(reversed(progs))
            for v in order:
                for k in ("fwd", "vg"):
                    t0 = time.perf_counter()
                    jax.block_until_ready(progs[v][k](*progs[v]["args"]))
                    times[(v, k)].append(time.perf_counter() - t0)
        g_this = np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(outs["this"][1])])
        g_base = np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(outs["base"][1])])
        row = dict(filter=name, steps=progs["this"]["steps"], duration_s=args.duration)
        for v in progs:
            row[v] = dict(compile_vg_s=progs[v]["compile_s"])
            for k in ("fwd", "vg"):
                row[v][f"{k}_median_s"] = statistics.median(times[(v, k)])
                row[v][f"{k}_min_s"] = min(times[(v, k)])
        if args.store:
            row["store_over_remat_vg_median"] = row["this-store"]["vg_median_s"] / row["this"]["vg_median_s"]
            row["store_over_remat_vg_min"] = row["this-store"]["vg_min_s"] / row["this"]["vg_min_s"]
        for k in ("fwd", "vg"):
            row[f"speedup_{k}_median"] = row["base"][f"{k}_median_s"] / row["this"][f"{k}_median_s"]
            row[f"speedup_{k}_min"] = row["base"][f"{k}_min_s"] / row["this"][f"{k}_min_s"]
        row["abs_loss_diff"] = float(abs(outs["this"][0] - outs["base"][0]))
        row["max_rel_grad_diff"] = float(np.max(np.abs(g_this - g_base)) / np.max(np.abs(g_base)))
        rows.append(row)
        print(
            f"{name} {row['steps']} steps: value_and_grad this {row['this']['vg_median_s']:.3f} s "
            f"(min {row['this']['vg_min_s']:.3f}) base {row['base']['vg_median_s']:.3f} s "
            f"(min {row['base']['vg_min_s']:.3f}): speed-up {row['speedup_vg_median']:.2f} "
            f"(min {row['speedup_vg_min']:.2f}); forward speed-up {row['speedup_fwd_median']:.2f}; "
            f"compile this {row['this']['compile_vg_s']:.1f} s base {row['base']['compile_vg_s']:.1f} s; "
            f"|dloss| {row['abs_loss_diff']:.1e}, max rel grad diff {row['max_rel_grad_diff']:.1e}"
            + (
                f"; residuals stored instead: {row['this-store']['vg_median_s']:.3f} s "
                f"(min {row['this-store']['vg_min_s']:.3f})"
                if args.store
                else ""
            ),
            flush=True,
        )
    out = dict(
        benchmark="bench_grad_vs_commit",
        command="python " + " ".join(["benchmarks/bench_grad_vs_commit.py", *sys.argv[1:]]),
        base=full,
        cpu_model=cpu_model(),
        cpu_count=os.cpu_count(),
        jax=jax.__version__,
        load_start=[round(x, 2) for x in load0],
        load_end=[round(x, 2) for x in os.getloadavg()],
        repeats=args.repeats,
        results=rows,
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
