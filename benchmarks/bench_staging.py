"""The Monte-Carlo engine with and without the fusion stages of ``jaxnav._staging`` (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: with the stages
    (``staging(True)``, what jaxnav runs) and with every stage inlined (``staging(False)``: one
    XLA computation, as XLA would fuse it without boundaries). Both use the rows form of the
    strapdown and of the INS space (``jaxnav.ins._rotation``); only the boundaries differ.
    Per variant: trace (``lower``) and compile seconds, then microseconds per run-step over
    ``--repeats`` calls per variant, the variants interleaved call by call (so that a changing
    machine load hits both alike); the median and the minimum are recorded, and the ratio of
    the medians. The largest difference of the two variants' metrics is recorded too (they
    compute the same arithmetic; round-off only).

How to run
    python benchmarks/bench_staging.py                      # ACKF and CKF, 32 runs, 4 devices
    python benchmarks/bench_staging.py --filters ekf,ckf,ackf,ukf,aukf --devices 2 --chunk 16
    JSON goes to benchmarks/results/bench_staging.json unless --out is given.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import jax

RESULTS = Path(__file__).resolve().parent / "results" / "bench_staging.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--filters", default="ackf,ckf")
    ap.add_argument("--chunk", type=int, default=32, help="runs per call")
    ap.add_argument("--devices", type=int, default=4, help="forced CPU devices")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of the circle per run")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    jax.config.update("jax_num_cpu_devices", args.devices)
    import jax.numpy as jnp
    import numpy as np
    from _machine import cpu_model, load_average, stamp, write_results
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    import jaxnav  # noqa: F401  (float64)
    from jaxnav._staging import staging
    from jaxnav.nav import StudySetup, _mc

    setup = StudySetup(duration=args.duration, burn_in=0.0)
    devs = tuple(jax.devices())
    prob = _mc._problem(setup)
    mesh = Mesh(np.array(devs), ("runs",))
    seeds = jax.device_put(jnp.arange(args.chunk, dtype=jnp.int64),
                           NamedSharding(mesh, PartitionSpec("runs")))
    truth = jax.device_put(prob.truth, NamedSharding(mesh, PartitionSpec()))
    params = jax.device_put(_mc.params_array(setup), NamedSharding(mesh, PartitionSpec()))
    n_steps = int(prob.truth.t.shape[0]) - 1 - prob.k0
    run_steps = args.chunk * n_steps
    rows = []
    print(f"{cpu_model()}, {len(devs)} CPU device(s), {args.chunk} runs x {n_steps} steps; "
          f"load average {load_average()}", flush=True)
    for name in [s.strip() for s in args.filters.split(",") if s.strip()]:
        comp, info = {}, {}
        for variant, enabled in (("staged", True), ("inlined", False)):
            # a fresh (uncached) jit per variant: the flag is read when it is traced
            fn, _, _ = _mc._compiled.__wrapped__(name, setup, int(setup.imu_rate), devs)
            with staging(enabled):
                t0 = time.perf_counter()
                low = fn.lower(seeds, truth, params)
                t1 = time.perf_counter()
            comp[variant] = low.compile()
            t2 = time.perf_counter()
            info[variant] = dict(lower_s=t1 - t0, compile_s=t2 - t1)
        outs = {v: jax.block_until_ready(c(seeds, truth, params)) for v, c in comp.items()}
        times = {v: [] for v in comp}
        for _ in range(args.repeats):
            for v, c in comp.items():
                t0 = time.perf_counter()
                jax.block_until_ready(c(seeds, truth, params))
                times[v].append(time.perf_counter() - t0)
        diff = max(float(np.max(np.abs(np.asarray(outs["staged"][k], float)
                                       - np.asarray(outs["inlined"][k], float))))
                   for k in outs["staged"])
        row = dict(filter=name, max_abs_metric_difference=diff)
        for v in comp:
            row[v] = dict(info[v], median_us_per_run_step=1e6 * statistics.median(times[v]) / run_steps,
                          min_us_per_run_step=1e6 * min(times[v]) / run_steps, n=len(times[v]))
        row["ratio_inlined_over_staged"] = (row["inlined"]["median_us_per_run_step"]
                                            / row["staged"]["median_us_per_run_step"])
        rows.append(row)
        parts = [f"{v} {row[v]['median_us_per_run_step']:6.2f} us/run-step (min "
                 f"{row[v]['min_us_per_run_step']:.2f}; lower {info[v]['lower_s']:.1f} s, compile "
                 f"{info[v]['compile_s']:.1f} s)" for v in comp]
        print(f"  {name:5s} " + "  ".join(parts) + f"  ratio {row['ratio_inlined_over_staged']:.2f}; "
              f"max metric difference {diff:.1e}", flush=True)
    settings = vars(args) | {"out": str(args.out)}
    write_results(args.out, dict(benchmark="bench_staging", **stamp(), machine=cpu_model(), settings=settings,
                                 devices=[str(d) for d in devs], steps_per_run=n_steps, rows=rows))


if __name__ == "__main__":
    main()
