"""How many CPU devices to split a host into for the Monte-Carlo engine, and how many runs to
put on each.

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters`` on each configuration of ``--devices``: a device count
    ``N`` with ``--per-device`` runs on each (default 8, ``choose_chunk``'s CPU default), or
    ``NxP``, ``N`` devices of ``P`` runs. Per configuration: compile seconds, then microseconds
    per run-step (per run and per filter step, all included) over ``--repeats`` calls, median
    and minimum, the ratio of the first configuration's median to each one's, and the CPU time
    per wall second during the calls (how many cores were kept busy). Runs are independent, so
    a configuration changes only how the work is scheduled; the largest difference of the
    per-run metrics against the first configuration is printed as a check (zero where XLA
    vectorises every per-device batch alike, as it did for 4 and 8 runs per device).

    Two ways to run the configurations:

    * ``--processes`` (the fair one): each configuration in a process of its own with exactly
      its ``N`` devices, the configurations alternated for ``--rounds`` rounds (a changing
      machine load hits each alike);
    * in one process (the default, as this script first measured): the process creates the
      largest count of devices and each configuration uses the first ``N`` of them, the calls
      interleaved. This is biased: a configuration that uses fewer devices than the process
      has runs slower than in a process of its own size (32 x 8 runs: 17.3 us per run-step in
      a 128-device process, 10.7 in 32-device ones, minutes apart; ``bench_devices_*.json``),
      so it favours the largest count. Kept to show the bias (benchmarks/HISTORY.md, "CPU devices").

Why
    ``jaxnav mc`` and ``reproduce`` split the host into :func:`jaxnav.cli._cpu_devices_for`
    devices from these figures. The device programs of ``shard_map`` run concurrently; the
    cores-busy figure tells whether a device count leaves cores idle.

    ``--xla-flags NAME=FLAGS`` (with ``--processes``, repeatable): every configuration also runs
    with ``FLAGS`` appended to ``XLA_FLAGS`` in its process, labelled ``CONFIG+NAME``: XLA
    options that only ``XLA_FLAGS`` sets (the backend's extra options, such as
    ``xla_cpu_small_while_loop_byte_threshold``, are refused as compile options), A/B'd in
    alternated processes.

How to run
    python benchmarks/bench_devices.py --processes --devices 32,4,16 --rounds 2
    python benchmarks/bench_devices.py --processes --devices 32x8,128x4,4x8 --duration 20
    python benchmarks/bench_devices.py --devices 4,16,32            # one process (biased)
    python benchmarks/bench_devices.py --processes --devices 25x8 --rounds 3 --repeats 3 \
        --xla-flags big=--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000
    JSON goes to benchmarks/results/bench_devices.json unless --out is given.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results" / "bench_devices.json"


def _configs(spec: str, per_device: int, flags: dict | None = None) -> dict:
    """``{label: (devices, runs per device)}`` from ``--devices``, and ``CONFIG+NAME`` for each
    ``flags`` variant ``NAME``."""
    out = {}
    for s in (s.strip() for s in spec.split(",")):
        if s:
            n, _, p = s.partition("x")
            out[s] = (int(n), int(p) if p else per_device)
            out.update({f"{s}+{name}": out[s] for name in flags or {}})
    return out


def _flag_variants(specs) -> dict:
    """``{NAME: FLAGS}`` from ``--xla-flags NAME=FLAGS`` entries."""
    out = {}
    for spec in specs:
        name, sep, flags = spec.partition("=")
        if not sep or not name or not flags.strip() or "+" in name:
            raise SystemExit(f"--xla-flags {spec!r}: expected NAME=FLAGS (NAME without '+')")
        out[name] = flags.strip()
    return out


def _added_flags(label: str, flags: dict):
    """The ``XLA_FLAGS`` a configuration label ``CONFIG+NAME`` adds (``None`` for ``CONFIG``)."""
    return flags[label.split("+", 1)[1]] if "+" in label else None


def _measure(name, configs, args):
    """Compile and time ``configs`` in this process (its device count already set), their calls
    interleaved; ``{label: dict(compile_s, chunk, times, busy)}`` and the metrics of each."""
    import jax
    import numpy as np
    from _ab import mc_inputs

    import jaxnav  # noqa: F401  (float64)
    from jaxnav.nav import _mc

    comp, inputs, info = {}, {}, {}
    for key, (n_dev, per) in configs.items():
        chunk = n_dev * per
        setup, devs, *ins, n_steps = mc_inputs(chunk, args.duration, jax.devices()[:n_dev])
        fn, _, _ = _mc._compiled(name, setup, int(setup.imu_rate), devs)
        t0 = time.perf_counter()
        comp[key] = fn.lower(*ins).compile()
        info[key] = dict(compile_s=time.perf_counter() - t0, chunk=chunk, n_steps=n_steps, times=[], busy=[])
        inputs[key] = ins
    outs = {k: jax.block_until_ready(c(*inputs[k])) for k, c in comp.items()}
    for _ in range(args.repeats):  # one call of each configuration per round, interleaved
        for k, c in comp.items():
            cpu0, t0 = time.process_time(), time.perf_counter()
            jax.block_until_ready(c(*inputs[k]))
            info[k]["times"].append(time.perf_counter() - t0)
            info[k]["busy"].append((time.process_time() - cpu0) / info[k]["times"][-1])
    metrics = {k: {f: np.asarray(v, float) for f, v in o.items()} for k, o in outs.items()}
    return info, metrics


def _worker(args) -> None:
    """``--worker LABEL``: one configuration in this process, its device count set first; the
    timings as JSON on stdout, the metrics to ``--metrics``."""
    import jax
    import numpy as np

    configs = _configs(args.devices, args.per_device, _flag_variants(args.xla_flags))
    jax.config.update("jax_num_cpu_devices", configs[args.worker][0])
    info, metrics = _measure(args.filters, {args.worker: configs[args.worker]}, args)
    np.savez(args.metrics, **metrics[args.worker])
    print("RESULT " + json.dumps(info[args.worker]), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--filters", default="ackf")
    ap.add_argument(
        "--devices",
        default="4,8,16,32",
        help="configurations: N (devices, --per-device runs each) or NxP (P runs each); "
        "the first is the reference",
    )
    ap.add_argument("--per-device", type=int, default=8, help="runs per device of N entries")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of the circle per run")
    ap.add_argument("--repeats", type=int, default=9, help="timed calls per configuration (and round)")
    ap.add_argument(
        "--processes",
        action="store_true",
        help="each configuration in a process of its own size, alternated (fair)",
    )
    ap.add_argument("--rounds", type=int, default=2, help="with --processes: rounds over the configurations")
    ap.add_argument(
        "--xla-flags",
        action="append",
        default=[],
        metavar="NAME=FLAGS",
        help="with --processes: also run every configuration with FLAGS added to XLA_FLAGS",
    )
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--metrics", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return _worker(args)

    import numpy as np
    from _machine import cpu_model, load_average, stamp, write_results

    flags = _flag_variants(args.xla_flags)
    if flags and not args.processes:
        raise SystemExit("--xla-flags needs --processes (XLA reads XLA_FLAGS once per process)")
    configs = _configs(args.devices, args.per_device, flags)
    load0 = load_average()
    mode = f"each in its own process, {args.rounds} round(s)" if args.processes else "in one process"
    print(
        f"{cpu_model()}; {args.duration:g} s runs; devices x runs per device "
        f"{list(configs.values())}, {mode}; load average {load0}",
        flush=True,
    )
    if not args.processes:  # one process: set once, before JAX starts (not per filter)
        import jax

        jax.config.update("jax_num_cpu_devices", max(n for n, _ in configs.values()))
    rows = []
    for name in [s.strip() for s in args.filters.split(",") if s.strip()]:
        if args.processes:
            info = {k: dict(times=[], busy=[], compile_s=[]) for k in configs}
            metrics = {}
            with tempfile.TemporaryDirectory() as tmp:
                for _ in range(args.rounds):
                    for k in configs:
                        path = os.path.join(tmp, f"{k}.npz")
                        cmd = [
                            sys.executable,
                            str(Path(__file__).resolve()),
                            "--worker",
                            k,
                            "--metrics",
                            path,
                            "--filters",
                            name,
                            "--devices",
                            args.devices,
                            "--per-device",
                            str(args.per_device),
                            "--duration",
                            str(args.duration),
                            "--repeats",
                            str(args.repeats),
                        ]
                        cmd += [f"--xla-flags={f}" for f in args.xla_flags]
                        env = {e: v for e, v in os.environ.items() if e not in ("JAX_NUM_CPU_DEVICES",)}
                        if _added_flags(k, flags):
                            env["XLA_FLAGS"] = " ".join(
                                filter(None, [env.get("XLA_FLAGS"), _added_flags(k, flags)])
                            )
                        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
                        if p.returncode:
                            raise SystemExit(f"bench_devices: the worker for {k} failed:\n{p.stderr[-3000:]}")
                        r = json.loads(p.stdout.split("RESULT ", 1)[1])
                        for f in ("times", "busy"):
                            info[k][f] += r[f]
                        info[k]["compile_s"].append(r["compile_s"])
                        info[k].update(chunk=r["chunk"], n_steps=r["n_steps"])
                        with np.load(path) as z:
                            metrics[k] = dict(z)
        else:
            info, metrics = _measure(name, configs, args)
        ref = next(iter(configs))
        k_runs = min(info[k]["chunk"] for k in configs)  # the first runs, present in every variant
        row = dict(filter=name, mode="processes" if args.processes else "one process")
        for k in configs:
            diff = max(
                float(np.max(np.abs(metrics[ref][f][:k_runs] - metrics[k][f][:k_runs]))) for f in metrics[ref]
            )
            t, run_steps = info[k]["times"], info[k]["chunk"] * info[k]["n_steps"]
            row[k] = dict(
                devices=configs[k][0],
                per_device=configs[k][1],
                chunk=info[k]["chunk"],
                xla_flags_added=_added_flags(k, flags),
                compile_s=info[k]["compile_s"],
                n=len(t),
                max_abs_metric_difference=diff,
                cores_busy_median=statistics.median(info[k]["busy"]),
                median_us_per_run_step=1e6 * statistics.median(t) / run_steps,
                min_us_per_run_step=1e6 * min(t) / run_steps,
            )
        for k in configs:
            r = row[k]
            r["speedup_over_first"] = row[ref]["median_us_per_run_step"] / r["median_us_per_run_step"]
            print(
                f"  {name:5s} {k:14s} {r['devices']:3d} devices x {r['per_device']:2d} "
                f"({r['chunk']:4d} runs): "
                f"{r['median_us_per_run_step']:6.2f} us/run-step (min {r['min_us_per_run_step']:.2f}; "
                f"{r['cores_busy_median']:.2f} cores busy) x{r['speedup_over_first']:.2f}; max metric "
                f"difference {r['max_abs_metric_difference']:.1e}",
                flush=True,
            )
        rows.append(row)
    write_results(
        args.out,
        dict(
            benchmark="bench_devices",
            **stamp(),
            load_average_start=load0,
            machine=cpu_model(),
            settings=vars(args) | {"out": str(args.out)},
            rows=rows,
        ),
    )


if __name__ == "__main__":
    main()
