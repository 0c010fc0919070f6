"""The augmented filters' noise-block points merged in the mean and the deviations, or not (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: as jaxnav runs it
    ("blocks": the 24 points that differ from ``f(m, 0, u)`` only in the flat sensor-error
    states, ``Model.noise_scope`` and ``InsSpace.euclidean_slice``, enter the manifold mean and
    differences as one point) and with ``InsSpace.euclidean_slice`` patched to promise nothing
    ("general": the mean and the differences over all 78 points, as before). Per variant: trace
    and compile seconds, then microseconds per run-step over ``--repeats`` calls per variant,
    interleaved call by call; median and minimum, the ratio of the medians, and the largest
    difference of the two variants' metrics (the same quantities; round-off only).

How to run
    python benchmarks/bench_blocks.py                      # ACKF and AUKF, 32 runs, 4 devices
    python benchmarks/bench_blocks.py --chunk 256 --devices 2
    JSON goes to benchmarks/results/bench_blocks.json unless --out is given.
"""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path
from unittest import mock

import jax

RESULTS = Path(__file__).resolve().parent / "results" / "bench_blocks.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--filters", default="ackf,aukf")
    ap.add_argument("--chunk", type=int, default=32, help="runs per call (run_mc: 8 per CPU device)")
    ap.add_argument("--devices", type=int, default=4, help="forced CPU devices")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of the circle per run")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    jax.config.update("jax_num_cpu_devices", args.devices)
    from _ab import compare, mc_inputs
    from _machine import cpu_model, load_average, stamp, write_results

    import jaxnav  # noqa: F401  (float64)
    from jaxnav.ins import InsSpace

    setup, devs, seeds, truth, params, n_steps = mc_inputs(args.chunk, args.duration)
    run_steps = args.chunk * n_steps
    print(f"{cpu_model()}, {len(devs)} CPU device(s), {args.chunk} runs x {n_steps} steps; "
          f"load average {load_average()}", flush=True)
    variants = {"blocks": contextlib.nullcontext,
                "general": lambda: mock.patch.object(InsSpace, "euclidean_slice", lambda self, c, e: None)}
    rows = []
    for name in [s.strip() for s in args.filters.split(",") if s.strip()]:
        row, line = compare(name, variants, setup, devs, (seeds, truth, params), args.repeats, run_steps)
        row["ratio_general_over_blocks"] = (row["general"]["median_us_per_run_step"]
                                            / row["blocks"]["median_us_per_run_step"])
        rows.append(row)
        print(line + f"  ratio {row['ratio_general_over_blocks']:.2f}; "
              f"max metric difference {row['max_abs_metric_difference']:.1e}", flush=True)
    settings = vars(args) | {"out": str(args.out)}
    write_results(args.out, dict(benchmark="bench_blocks", **stamp(), machine=cpu_model(), settings=settings,
                                 devices=[str(d) for d in devs], steps_per_run=n_steps, rows=rows))


if __name__ == "__main__":
    main()
