"""How many CPU devices to split a host into for the Monte-Carlo engine (A/B in one process).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, with the same number of runs per device (``--per-device``,
    ``choose_chunk``'s CPU default 8) on each device count of ``--devices``. The process creates
    the largest count of CPU devices (``jax_num_cpu_devices``) and each variant uses the first
    ``n`` of them, so every variant runs in the same process, on the same machine state, its
    calls interleaved with the others' call by call. Per variant: compile seconds, then
    microseconds per run-step (per run and per filter step, all included) over ``--repeats``
    calls, median and minimum, the ratio of the first variant's median to each one's, and the
    process's CPU time per wall second during the calls (how many cores it kept busy).
    Runs are independent, so a device count changes only how the work is scheduled; the
    largest difference of the per-run metrics against the first variant is printed as a check
    (round-off: XLA may vectorise a batch differently).

Why
    ``jaxnav mc`` and ``reproduce`` split the host into :func:`jaxnav.cli._cpu_devices_for`
    devices from these figures. The device programs of ``shard_map`` run concurrently; the
    cores-busy figure tells whether a device count leaves cores idle.

How to run
    python benchmarks/bench_devices.py                          # ACKF; 4, 8, 16, 32 devices
    python benchmarks/bench_devices.py --filters ekf,ckf --devices 4,16
    JSON goes to benchmarks/results/bench_devices.json unless --out is given.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import jax

RESULTS = Path(__file__).resolve().parent / "results" / "bench_devices.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--filters", default="ackf")
    ap.add_argument("--devices", default="4,8,16,32", help="device counts; the first is the reference")
    ap.add_argument("--per-device", type=int, default=8, help="runs per device")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of the circle per run")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    counts = [int(s) for s in args.devices.split(",") if s.strip()]
    jax.config.update("jax_num_cpu_devices", max(counts))

    import numpy as np
    from _ab import mc_inputs
    from _machine import cpu_model, load_average, stamp, write_results

    import jaxnav  # noqa: F401  (float64)
    from jaxnav.nav import _mc

    load0 = load_average()
    print(f"{cpu_model()}; {args.per_device} runs per device, {args.duration:g} s runs; device "
          f"counts {counts}; load average {load0}", flush=True)
    rows = []
    for name in [s.strip() for s in args.filters.split(",") if s.strip()]:
        comp, inputs, info = {}, {}, {}
        for n in counts:
            chunk = n * args.per_device
            setup, devs, *ins, n_steps = mc_inputs(chunk, args.duration, jax.devices()[:n])
            fn, _, _ = _mc._compiled(name, setup, int(setup.imu_rate), devs)
            t0 = time.perf_counter()
            comp[n] = fn.lower(*ins).compile()
            info[n] = dict(compile_s=time.perf_counter() - t0, chunk=chunk)
            inputs[n] = ins
        outs = {n: jax.block_until_ready(c(*inputs[n])) for n, c in comp.items()}
        times, busy = {n: [] for n in comp}, {n: [] for n in comp}
        for _ in range(args.repeats):  # one call of each count per round, interleaved
            for n, c in comp.items():
                cpu0, t0 = time.process_time(), time.perf_counter()
                jax.block_until_ready(c(*inputs[n]))
                times[n].append(time.perf_counter() - t0)
                busy[n].append((time.process_time() - cpu0) / times[n][-1])
        ref = counts[0]
        k = args.per_device * min(counts)  # the first runs, present in every variant
        row = dict(filter=name)
        for n in counts:
            run_steps = info[n]["chunk"] * n_steps
            diff = max(float(np.max(np.abs(np.asarray(outs[ref][f], float)[:k]
                                           - np.asarray(outs[n][f], float)[:k]))) for f in outs[ref])
            row[str(n)] = dict(info[n], n=len(times[n]), max_abs_metric_difference=diff,
                               cores_busy_median=statistics.median(busy[n]),
                               median_us_per_run_step=1e6 * statistics.median(times[n]) / run_steps,
                               min_us_per_run_step=1e6 * min(times[n]) / run_steps)
        for n in counts:
            r = row[str(n)]
            r["speedup_over_first"] = row[str(ref)]["median_us_per_run_step"] / r["median_us_per_run_step"]
            print(f"  {name:5s} {n:3d} devices ({r['chunk']:4d} runs): {r['median_us_per_run_step']:6.2f} "
                  f"us/run-step (min {r['min_us_per_run_step']:.2f}; compile {r['compile_s']:.1f} s; "
                  f"{r['cores_busy_median']:.2f} cores busy) "
                  f"x{r['speedup_over_first']:.2f}; max metric difference "
                  f"{r['max_abs_metric_difference']:.1e}", flush=True)
        rows.append(row)
    write_results(args.out, dict(benchmark="bench_devices", **stamp(), load_average_start=load0,
                                 machine=cpu_model(), settings=vars(args) | {"out": str(args.out)},
                                 steps_per_run=n_steps, rows=rows))


if __name__ == "__main__":
    main()
