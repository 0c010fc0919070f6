"""Shared by the A/B benchmarks of the Monte-Carlo engine (``bench_staging.py``,
``bench_blocks.py``): the engine's chunk function traced once per variant in one process, the
variants' calls interleaved (a changing machine load hits both alike), medians and minima."""

from __future__ import annotations

import statistics
import time

import jax
import numpy as np


def mc_inputs(chunk: int, duration: float, devices=None, package: str = "jaxnav"):
    """``(setup, devs, seeds, truth, params, n_steps)`` for ``run_mc``'s chunk function: the
    circle study of ``duration`` s (no burn-in), ``chunk`` runs sharded over ``devices``
    (default every device), from the ``package`` of that name (``bench_vs_commit.py`` also
    loads an earlier commit's as ``jaxnav_base``)."""
    import importlib

    import jax.numpy as jnp
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    nav = importlib.import_module(package + ".nav")
    _mc = importlib.import_module(package + ".nav._mc")
    setup = nav.StudySetup(duration=duration, burn_in=0.0)
    devs = tuple(jax.devices() if devices is None else devices)
    prob = _mc._problem(setup)
    mesh = Mesh(np.array(devs), ("runs",))
    seeds = jax.device_put(jnp.arange(chunk, dtype=jnp.int64), NamedSharding(mesh, PartitionSpec("runs")))
    truth = jax.device_put(prob.truth, NamedSharding(mesh, PartitionSpec()))
    params = jax.device_put(_mc.params_array(setup), NamedSharding(mesh, PartitionSpec()))
    return setup, devs, seeds, truth, params, int(prob.truth.t.shape[0]) - 1 - prob.k0


def interleaved(fns: dict, args, repeats: int) -> dict:
    """Seconds of ``repeats`` calls ``fn(*args)`` of each of ``fns``, interleaved call by call
    (a changing machine load hits every variant alike): ``{key: [s, ...]}``."""
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(fn(*args))
            times[k].append(time.perf_counter() - t0)
    return times


def metric_differences(a, b):
    """``(max_abs, rel)``: the largest absolute difference of the per-run metrics ``a`` and ``b``
    (dicts of arrays with the same keys) and, per metric, its largest difference relative to
    that metric's largest magnitude in ``b``."""
    diffs = {k: np.abs(np.asarray(a[k], float) - np.asarray(b[k], float)) for k in a}
    rel = {
        k: float(np.max(d)) / max(float(np.max(np.abs(np.asarray(b[k], float)))), 1e-300)
        for k, d in diffs.items()
    }
    return max(float(np.max(d)) for d in diffs.values()), rel


def compare(name, variants, setup, devs, args, repeats, run_steps):
    """One filter's A/B: ``variants`` maps a variant's name to a context-manager factory inside
    which the chunk function is traced. Returns the row (per variant: lower and compile seconds,
    median and minimum us per run-step; the largest difference of the variants' metrics)."""
    from jaxnav.nav import _mc

    comp, info = {}, {}
    for variant, context in variants.items():
        # a fresh (uncached) jit per variant: what the context changes is read when it is traced
        # (or, for the compiler options, when the jit is made)
        with context():
            fn, _, _ = _mc._compiled.__wrapped__(name, setup, int(setup.imu_rate), devs)
            t0 = time.perf_counter()
            low = fn.lower(*args)
            t1 = time.perf_counter()
        comp[variant] = low.compile()
        info[variant] = dict(lower_s=t1 - t0, compile_s=time.perf_counter() - t1)
    outs = {v: jax.block_until_ready(c(*args)) for v, c in comp.items()}
    times = interleaved(comp, args, repeats)
    first, *rest = comp
    diff = max(metric_differences(outs[first], outs[v])[0] for v in rest)
    row = dict(filter=name, max_abs_metric_difference=diff)
    for v in comp:
        row[v] = dict(
            info[v],
            median_us_per_run_step=1e6 * statistics.median(times[v]) / run_steps,
            min_us_per_run_step=1e6 * min(times[v]) / run_steps,
            n=len(times[v]),
        )
    parts = [
        f"{v} {row[v]['median_us_per_run_step']:6.2f} us/run-step (min "
        f"{row[v]['min_us_per_run_step']:.2f}; lower {info[v]['lower_s']:.1f} s, compile "
        f"{info[v]['compile_s']:.1f} s)"
        for v in comp
    ]
    return row, f"  {name:5s} " + "  ".join(parts)


def cli(description: str, default_filters: str, results, extra=None):
    """The A/B scripts' common options (``--filters --chunk --devices --duration --repeats
    --out``) and those ``extra(parser)`` adds, parsed; the CPU device count is set before JAX
    starts."""
    import argparse
    from pathlib import Path

    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--filters", default=default_filters)
    ap.add_argument("--chunk", type=int, default=32, help="runs per call (run_mc: 8 per CPU device)")
    ap.add_argument("--devices", type=int, default=4, help="forced CPU devices")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of the circle per run")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", type=Path, default=results)
    if extra is not None:
        extra(ap)
    args = ap.parse_args()
    jax.config.update("jax_num_cpu_devices", args.devices)
    return args


def rows_for_filters(args, variants, on_row, note: str = ""):
    """:func:`compare` for every filter of ``args.filters`` on the circle of ``args`` (the inputs
    made once, a header line printed with ``note`` before the load average); ``on_row(row,
    line)`` takes each filter's row (and may add to it) as it is measured. Returns ``(rows,
    devices, steps_per_run)``."""
    from _machine import cpu_model, load_average

    import jaxnav  # noqa: F401  (float64)

    setup, devs, seeds, truth, params, n_steps = mc_inputs(args.chunk, args.duration)
    print(
        f"{cpu_model()}, {len(devs)} CPU device(s), {args.chunk} runs x {n_steps} steps; "
        f"{note}load average {load_average()}",
        flush=True,
    )
    rows = []
    for name in [s.strip() for s in args.filters.split(",") if s.strip()]:
        row, line = compare(
            name, variants, setup, devs, (seeds, truth, params), args.repeats, args.chunk * n_steps
        )
        on_row(row, line)
        rows.append(row)
    return rows, devs, n_steps


def write(args, benchmark: str, rows, devs, n_steps, **extra) -> None:
    """The A/B scripts' JSON at ``args.out``: machine, date, settings, devices, rows."""
    from _machine import cpu_model, stamp, write_results

    settings = vars(args) | {"out": str(args.out)}
    write_results(
        args.out,
        dict(
            benchmark=benchmark,
            **stamp(),
            machine=cpu_model(),
            settings=settings,
            **extra,
            devices=[str(d) for d in devs],
            steps_per_run=n_steps,
            rows=rows,
        ),
    )


def run(args, benchmark: str, variants) -> None:
    """Every filter of ``args.filters`` through :func:`compare` with ``variants`` (the first is
    what jaxnav runs), the ratio of the second's median to the first's, and the JSON."""
    first, second = list(variants)[:2]
    key = f"ratio_{second}_over_{first}"

    def on_row(row, line):
        row[key] = row[second]["median_us_per_run_step"] / row[first]["median_us_per_run_step"]
        print(
            line + f"  ratio {row[key]:.2f}; max metric difference {row['max_abs_metric_difference']:.1e}",
            flush=True,
        )

    write(args, benchmark, *rows_for_filters(args, variants, on_row))
