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
    from _ab import compare, mc_inputs
    from _machine import cpu_model, load_average, stamp, write_results

    import jaxnav  # noqa: F401  (float64)
    from jaxnav._staging import staging

    setup, devs, seeds, truth, params, n_steps = mc_inputs(args.chunk, args.duration)
    run_steps = args.chunk * n_steps
    rows = []
    print(f"{cpu_model()}, {len(devs)} CPU device(s), {args.chunk} runs x {n_steps} steps; "
          f"load average {load_average()}", flush=True)
    variants = {"staged": lambda: staging(True), "inlined": lambda: staging(False)}
    for name in [s.strip() for s in args.filters.split(",") if s.strip()]:
        row, line = compare(name, variants, setup, devs, (seeds, truth, params), args.repeats, run_steps)
        row["ratio_inlined_over_staged"] = (row["inlined"]["median_us_per_run_step"]
                                            / row["staged"]["median_us_per_run_step"])
        rows.append(row)
        print(line + f"  ratio {row['ratio_inlined_over_staged']:.2f}; "
              f"max metric difference {row['max_abs_metric_difference']:.1e}", flush=True)
    settings = vars(args) | {"out": str(args.out)}
    write_results(args.out, dict(benchmark="bench_staging", **stamp(), machine=cpu_model(), settings=settings,
                                 devices=[str(d) for d in devs], steps_per_run=n_steps, rows=rows))


if __name__ == "__main__":
    main()
