"""Generic Monte Carlo: ``jaxnav.run_model_mc`` against a loop of jitted ``run_filter`` calls.

What is measured
    Microseconds per run-step of the EKF and the ACKF (augmented CKF) on a 4-state linear model
    with a noise gain (``x_k = A x_{k-1} + B w_k``, ``z = H x + v``, m = 2), ``T`` steps and
    ``N`` runs drawn from the model:

    (``A`` scaled to spectral radius 0.98: the state stays bounded over ``T`` steps.)

    * ``mc``    ``jaxnav.run_model_mc`` (sampling, filtering and the RMSE/NEES/NIS
      accumulation, vmapped over chunks of runs), after a warm-up call of the same shapes (the
      compilation is reported separately as ``compile_s``).
    * ``loop``  the fair alternative: one ``jax.jit`` of the single-run function (simulate_model,
      ``run_filter(..., throw=False)``, the same metrics from its means and covariances), compiled
      once, called for each run in a Python loop.

    The median of ``--repeats`` timings; "ratio" is loop / mc (> 1: run_model_mc is faster).

How to run
    python benchmarks/bench_model_mc.py              # T = 1000, N = 256
    python benchmarks/bench_model_mc.py --quick      # T = 200, N = 32
    JSON (machine, date, load average, the figures) goes to benchmarks/results/bench_model_mc.json.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from _machine import cpu_model  # benchmarks/_machine.py (scripts run from this folder)

import jaxnav  # enables float64


def model4():
    rng = np.random.default_rng(0)
    A = np.eye(4) + 0.1 * rng.standard_normal((4, 4))
    A = jnp.asarray(0.98 * A / np.max(np.abs(np.linalg.eigvals(A))))  # stable over T steps
    B = jnp.asarray(rng.standard_normal((4, 2)))
    H = jnp.asarray(rng.standard_normal((2, 4)))
    model = jaxnav.Model(
        lambda x, w, u: A @ x + B @ w, lambda x: H @ x, np.diag([0.1, 0.05]), np.diag([0.3, 0.2])
    )
    return model, jnp.zeros(4), 0.5 * jnp.eye(4)


def loop_fn(filt, model, m0, P0, T):
    """One run: draw, filter, the same metrics as run_model_mc (jitted once)."""

    @jax.jit
    def one(seed):
        sim = jaxnav.simulate_model(jax.random.key(seed), model, m0, P0, T)
        r = jaxnav.run_filter(filt, model, m0, P0, sim.zs, throw=False)
        e = r.mean - sim.truth
        nees = jnp.einsum("ti,ti->t", e, jnp.linalg.solve(r.cov, e[..., None])[..., 0])
        return jnp.sum(e**2, axis=0), nees, jnp.sum(r.nis), r.log_likelihood, r.health

    return one


def timed(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chunk", type=int, default=None)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "bench_model_mc.json"))
    a = ap.parse_args()
    T = a.steps or (200 if a.quick else 1000)
    N = a.runs or (32 if a.quick else 256)
    model, m0, P0 = model4()
    rows = {}
    load0 = os.getloadavg()
    for name, filt in (("ekf", jaxnav.EKF()), ("ackf", jaxnav.CKF(augmented=True))):
        t0 = time.perf_counter()
        res = jaxnav.run_model_mc({name: filt}, model, m0, P0, T, N, chunk=a.chunk)
        compile_s = time.perf_counter() - t0
        mc_s = timed(
            lambda filt=filt, name=name: jaxnav.run_model_mc(
                {name: filt}, model, m0, P0, T, N, chunk=a.chunk
            ),
            a.repeats,
        )
        one = loop_fn(filt, model, m0, P0, T)
        jax.block_until_ready(one(0))
        out = [one(s) for s in range(N)]
        # The loop's metrics agree with run_model_mc's (same draws).
        sq = np.stack([np.asarray(o[0]) for o in out])
        np.testing.assert_allclose(sq, res.per_filter[name].sq_err_sum, rtol=1e-8)

        def run_loop(one=one):
            jax.block_until_ready([one(s) for s in range(N)])

        loop_s = timed(run_loop, a.repeats)
        rows[name] = dict(
            mc_s=mc_s,
            loop_s=loop_s,
            compile_s=compile_s - mc_s,
            mc_us_per_run_step=1e6 * mc_s / (N * T),
            loop_us_per_run_step=1e6 * loop_s / (N * T),
            ratio=loop_s / mc_s,
            chunk=res.info["chunk"],
        )
        r = rows[name]
        print(
            f"{name:5s} run_model_mc {r['mc_us_per_run_step']:7.3f} us/run-step   loop of jitted "
            f"run_filter {r['loop_us_per_run_step']:7.3f} us/run-step   ratio {r['ratio']:.2f}   "
            f"(chunk {r['chunk']}, compile ~{r['compile_s']:.1f} s)"
        )
    info = dict(
        benchmark="bench_model_mc",
        steps=T,
        runs=N,
        repeats=a.repeats,
        machine=cpu_model(),
        cpus=os.cpu_count(),
        platform=platform.platform(),
        jax=jax.__version__,
        devices=[str(d) for d in jax.devices()],
        date=datetime.datetime.now().isoformat(timespec="seconds"),
        loadavg_start=load0,
        loadavg_end=os.getloadavg(),
        results=rows,
    )
    print(
        f"machine: {info['machine']} ({info['cpus']} CPUs), load average {load0[0]:.2f} -> "
        f"{info['loadavg_end'][0]:.2f}, T = {T}, N = {N}"
    )
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(info, indent=2))


if __name__ == "__main__":
    main()
