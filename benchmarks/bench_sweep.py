"""A 10-point sweep costs one compile (issue #14, "Performance").

Times, in one process and in this order:

* ``sweep``: ``run_sweep`` over 10 values of ``yaw_error_deg`` (one compiled program per filter;
  the parameters are inputs);
* ``separate``: 10 ``run_mc`` studies of the same 10 setups, each compiling its own program, as
  before the parameters became inputs (emulated by clearing jaxnav's and JAX's compile caches
  before each study, so each one traces and compiles as a new setup did).

Both produce the same numbers (checked here to 1e-9 relative on the per-run sums); the ratio
``separate / sweep`` is the saving. Writes ``benchmarks/results/bench_sweep.json``.

Run: ``python benchmarks/bench_sweep.py [--filter ackf --runs 8 --duration 20 --points 10]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--filter", default="ackf")
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--points", type=int, default=10)
    ap.add_argument("--devices", type=int, default=4)
    args = ap.parse_args()
    import jax

    jax.config.update("jax_num_cpu_devices", args.devices)
    import dataclasses

    from _machine import cpu_model, stamp, write_results

    import jaxnav  # noqa: F401
    from jaxnav.nav import StudySetup, _mc, run_mc, run_sweep, with_params

    setup = StudySetup(duration=args.duration, burn_in=5.0)
    values = np.linspace(0.0, 30.0, args.points)
    _mc._truth(_mc.setup_structure(setup))  # the truth simulation is shared: not timed

    t0 = time.perf_counter()
    sw = run_sweep(setup, {"yaw_error_deg": values}, (args.filter,), runs=args.runs, progress=False)
    t_sweep = time.perf_counter() - t0

    t_sep, max_rel = [], 0.0
    for v, point in zip(values, sw.results):
        _mc._compiled.cache_clear()
        jax.clear_caches()
        t0 = time.perf_counter()
        res = run_mc(
            with_params(setup, yaw_error_deg=float(v)), (args.filter,), runs=args.runs, progress=False
        )
        t_sep.append(time.perf_counter() - t0)
        a = res.per_filter[args.filter].sq_err_sum
        b = point.per_filter[args.filter].sq_err_sum
        max_rel = max(max_rel, float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))))
    total_sep = float(sum(t_sep))
    out = dict(
        stamp(),
        cpu=cpu_model(),
        devices=args.devices,
        filter=args.filter,
        runs=args.runs,
        duration_s=args.duration,
        points=args.points,
        sweep_s=t_sweep,
        sweep_compiles=sw.info["compiles"],
        separate_s=total_sep,
        separate_each_s=[float(t) for t in t_sep],
        ratio_separate_over_sweep=total_sep / t_sweep,
        max_rel_difference=max_rel,
        setup=dataclasses.asdict(setup),
    )
    assert max_rel < 1e-9, max_rel
    write_results(
        HERE / "results" / "bench_sweep.json",
        out,
        show={
            k: out[k]
            for k in (
                "sweep_s",
                "separate_s",
                "ratio_separate_over_sweep",
                "sweep_compiles",
                "max_rel_difference",
                "load_average",
            )
        },
    )


if __name__ == "__main__":
    main()
