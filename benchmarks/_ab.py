"""Shared by the A/B benchmarks of the Monte-Carlo engine (``bench_staging.py``,
``bench_blocks.py``): the engine's chunk function traced once per variant in one process, the
variants' calls interleaved (a changing machine load hits both alike), medians and minima."""

from __future__ import annotations

import statistics
import time

import jax
import numpy as np


def mc_inputs(chunk: int, duration: float):
    """``(setup, devs, seeds, truth, params, n_steps)`` for ``run_mc``'s chunk function: the
    circle study of ``duration`` s (no burn-in), ``chunk`` runs sharded over every device."""
    import jax.numpy as jnp
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    from jaxnav.nav import StudySetup, _mc

    setup = StudySetup(duration=duration, burn_in=0.0)
    devs = tuple(jax.devices())
    prob = _mc._problem(setup)
    mesh = Mesh(np.array(devs), ("runs",))
    seeds = jax.device_put(jnp.arange(chunk, dtype=jnp.int64), NamedSharding(mesh, PartitionSpec("runs")))
    truth = jax.device_put(prob.truth, NamedSharding(mesh, PartitionSpec()))
    params = jax.device_put(_mc.params_array(setup), NamedSharding(mesh, PartitionSpec()))
    return setup, devs, seeds, truth, params, int(prob.truth.t.shape[0]) - 1 - prob.k0


def compare(name, variants, setup, devs, args, repeats, run_steps):
    """One filter's A/B: ``variants`` maps a variant's name to a context-manager factory inside
    which the chunk function is traced. Returns the row (per variant: lower and compile seconds,
    median and minimum us per run-step; the largest difference of the variants' metrics)."""
    from jaxnav.nav import _mc

    comp, info = {}, {}
    for variant, context in variants.items():
        # a fresh (uncached) jit per variant: what the context changes is read when it is traced
        fn, _, _ = _mc._compiled.__wrapped__(name, setup, int(setup.imu_rate), devs)
        with context():
            t0 = time.perf_counter()
            low = fn.lower(*args)
            t1 = time.perf_counter()
        comp[variant] = low.compile()
        info[variant] = dict(lower_s=t1 - t0, compile_s=time.perf_counter() - t1)
    outs = {v: jax.block_until_ready(c(*args)) for v, c in comp.items()}
    times = {v: [] for v in comp}
    for _ in range(repeats):
        for v, c in comp.items():
            t0 = time.perf_counter()
            jax.block_until_ready(c(*args))
            times[v].append(time.perf_counter() - t0)
    first, *rest = comp
    diff = max(float(np.max(np.abs(np.asarray(outs[first][k], float) - np.asarray(outs[v][k], float))))
               for v in rest for k in outs[first])
    row = dict(filter=name, max_abs_metric_difference=diff)
    for v in comp:
        row[v] = dict(info[v], median_us_per_run_step=1e6 * statistics.median(times[v]) / run_steps,
                      min_us_per_run_step=1e6 * min(times[v]) / run_steps, n=len(times[v]))
    parts = [f"{v} {row[v]['median_us_per_run_step']:6.2f} us/run-step (min "
             f"{row[v]['min_us_per_run_step']:.2f}; lower {info[v]['lower_s']:.1f} s, compile "
             f"{info[v]['compile_s']:.1f} s)" for v in comp]
    return row, f"  {name:5s} " + "  ".join(parts)
