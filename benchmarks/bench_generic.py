"""Generic-model filter benchmark: jaxnav vs dynamax vs FilterPy.

What is measured
    Microseconds per filter step (per run-step in the vmapped mode) of the EKF, CKF, ACKF
    (augmented CKF), UKF and AUKF (augmented UKF) of jaxnav on two nonlinear models with
    ADDITIVE noise, so that the other libraries run exactly the same model:

    * ``ct4``:   4-state turning vehicle ``[px, py, v, heading]`` (sin/cos dynamics, heading
      rate 0.1 rad/s), two ranges to two beacons (dim 2).
    * ``l96``:  20-state Lorenz-96 (F = 8), one RK4 step of dt = 0.05 per filter step;
      ``z_i = x_{2i} + 0.5 sin(x_{2i+1})``, i = 0..9 (dim 10).

    Modes (median of >= 5 timings, more for short calls (>= 1 s timed in all), after a
    warm-up/compile call):

    * ``call``   ``jaxnav.run_filter(...)`` called directly (NumPy input validation +
      ``eqx.filter_jit`` dispatch + ``throw=True`` check), full ``FilterResult`` (covariances
      included). The fixed per-call part is also measured alone on a 10-step run (EKF, UKF).
    * ``jit``    ``jax.jit(lambda zs: run_filter(..., throw=False).mean)`` (no validation);
      dynamax: ``jax.jit`` of its filter returning the filtered means; FilterPy: a Python
      loop of ``predict(); update(z)`` (fewer steps, reported per step).
    * ``vmap64`` ``jax.jit(jax.vmap(...))`` over 64 independent runs; us per run-step.

    "ratio" is us/step divided by jaxnav's ``jit`` (single-run rows) or ``vmap64`` (vmapped
    rows) figure for the same filter and model (> 1: slower than jaxnav).

    Comparisons: dynamax ``unscented_kalman_filter`` (``UKFHyperParams(alpha, beta, kappa)``
    equal to jaxnav's) and ``extended_kalman_filter``; FilterPy ``UnscentedKalmanFilter``
    (``MerweScaledSigmaPoints``, same alpha/beta/kappa) and ``CubatureKalmanFilter``.
    The filtered means of jaxnav UKF/EKF and dynamax UKF/EKF are checked to agree.

How to run
    .venv/bin/python benchmarks/bench_generic.py            # full run (~4-5 min on 2 CPUs)
    .venv/bin/python benchmarks/bench_generic.py --quick    # smoke test (< ~60 s)
    .venv/bin/python benchmarks/bench_generic.py --out /tmp/x.json
    JSON (machine, versions, date, all medians) goes to benchmarks/results/bench_generic.json.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import statistics
import time
from pathlib import Path

# FilterPy's small matrix products run through NumPy's OpenBLAS; its worker threads make them
# several times slower (and erratic) when the cores are shared. One thread, unless set outside.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _machine import cpu_model  # benchmarks/_machine.py (scripts run from this folder)
from dynamax.nonlinear_gaussian_ssm import (
    ParamsNLGSSM,
    UKFHyperParams,
    extended_kalman_filter,
    unscented_kalman_filter,
)
from filterpy.kalman import CubatureKalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter

import jaxnav  # enables float64 (before any array is made)

ALPHA, BETA, KAPPA = 1.0, 2.0, 0.0
N_BATCH = 64
N_SHORT = 10  # steps of the short run that measures the fixed per-call overhead
BEACONS = ((0.0, 0.0), (50.0, -20.0))


# ---- models (written once against an array module ``xp``: numpy or jax.numpy; last axis = state)
def ct_dyn(x, xp, dt=0.1):
    px, py, v, th = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    return xp.stack([px + dt * v * xp.cos(th), py + dt * v * xp.sin(th), v, th + dt * 0.1], axis=-1)


def ct_meas(x, xp):
    return xp.stack([xp.sqrt((x[..., 0] - bx) ** 2 + (x[..., 1] - by) ** 2) for bx, by in BEACONS], axis=-1)


def l96_dyn(x, xp, dt=0.05, F=8.0):
    def rhs(y):
        return (xp.roll(y, -1, axis=-1) - xp.roll(y, 2, axis=-1)) * xp.roll(y, 1, axis=-1) - y + F

    k1 = rhs(x)
    k2 = rhs(x + 0.5 * dt * k1)
    k3 = rhs(x + 0.5 * dt * k2)
    k4 = rhs(x + dt * k3)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def l96_meas(x, xp):
    return x[..., 0::2] + 0.5 * xp.sin(x[..., 1::2])


def make_problem(name, T, seed=0):
    """Model functions, Q, R, prior and (N_BATCH, T, m) simulated measurements (run 0 = single)."""
    rng = np.random.default_rng(seed)
    if name == "ct4":
        a, h, n = ct_dyn, ct_meas, 4
        Q = np.diag([1e-3, 1e-3, 1e-2, 1e-3])
        R = np.diag([0.25, 0.25])
        m0 = np.array([10.0, 5.0, 5.0, 0.3])
        P0 = np.diag([1.0, 1.0, 0.5, 0.05])
    else:
        a, h, n = l96_dyn, l96_meas, 20
        Q = 1e-2 * np.eye(n)
        R = 0.1 * np.eye(n // 2)
        m0 = 8.0 * np.ones(n) + 0.01 * np.arange(n)
        for _ in range(200):  # spin the prior onto the attractor
            m0 = l96_dyn(m0, np)
        P0 = 0.5 * np.eye(n)
    x = m0 + rng.standard_normal((N_BATCH, n)) @ np.linalg.cholesky(P0).T
    LQ, LR = np.linalg.cholesky(Q), np.linalg.cholesky(R)
    zs = np.empty((N_BATCH, T, R.shape[0]))
    for k in range(T):
        x = a(x, np) + rng.standard_normal((N_BATCH, n)) @ LQ.T
        zs[:, k] = h(x, np) + rng.standard_normal((N_BATCH, R.shape[0])) @ LR.T
    return dict(a=a, h=h, Q=Q, R=R, m0=m0, P0=P0, zs=zs)


def med_us(fn, steps, args):
    """Median wall time of ``fn()`` in us per step, after a warm-up (compile) call.

    At least ``args.repeats`` timed calls, and more for short calls (``args.min_time_s`` timed in
    all), so that a short burst of noise on a shared machine does not decide the median.
    """
    fn()
    t0 = time.perf_counter()
    fn()
    n = max(args.repeats, min(1000, math.ceil(args.min_time_s / (time.perf_counter() - t0))))
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e6 * statistics.median(times) / steps


JAXNAV_FILTERS = {
    "EKF": jaxnav.EKF(),
    "CKF": jaxnav.CKF(augmented=False),
    "ACKF": jaxnav.CKF(augmented=True),
    "UKF": jaxnav.UKF(alpha=ALPHA, beta=BETA, kappa=KAPPA, augmented=False),
    "AUKF": jaxnav.UKF(alpha=ALPHA, beta=BETA, kappa=KAPPA, augmented=True),
}


def bench_model(name, args, rows, checks, overheads):
    pb = make_problem(name, args.T)
    a, h = pb["a"], pb["h"]
    zs1, zsB = jnp.asarray(pb["zs"][0]), jnp.asarray(pb["zs"])
    m0, P0 = jnp.asarray(pb["m0"]), jnp.asarray(pb["P0"])
    model = jaxnav.Model(lambda x, w, u: a(x, jnp) + w, lambda x: h(x, jnp), pb["Q"], pb["R"])
    T = args.T

    def add(filt, lib, mode, us):
        rows.append(dict(filter=filt, library=lib, model=name, mode=mode, us_per_step=us))
        print(f"  {name:4s} {filt:5s} {lib:8s} {mode:7s} {us:10.2f} us/step", flush=True)

    ref = {}
    for fname, filt in JAXNAV_FILTERS.items():
        res = jaxnav.run_filter(filt, model, m0, P0, zs1)  # throw=True: every step healthy
        ref[fname] = res
        add(
            fname,
            "jaxnav",
            "call",
            med_us(lambda: jaxnav.run_filter(filt, model, m0, P0, zs1).mean.block_until_ready(), T, args),
        )
        one = lambda zs, filt=filt: jaxnav.run_filter(filt, model, m0, P0, zs, throw=False).mean
        add(fname, "jaxnav", "jit", med_us(lambda f=jax.jit(one): f(zs1).block_until_ready(), T, args))
        add(
            fname,
            "jaxnav",
            "vmap64",
            med_us(lambda f=jax.jit(jax.vmap(one)): f(zsB).block_until_ready(), T * N_BATCH, args),
        )
        # Fixed cost of one run_filter call (validation, eval_shape of f and h, filter_jit
        # dispatch, throw check): a short run, call minus jit, in us per call. It does not
        # depend on the filter, so only EKF and UKF (one per code path) are measured.
        if fname not in ("EKF", "UKF"):
            continue
        zs_s = zs1[:N_SHORT]
        call_s = med_us(
            lambda: jaxnav.run_filter(filt, model, m0, P0, zs_s).mean.block_until_ready(), 1, args
        )
        jit_s = med_us(lambda f=jax.jit(one): f(zs_s).block_until_ready(), 1, args)
        overheads.append(
            dict(
                filter=fname, model=name, T=N_SHORT, call_us=call_s, jit_us=jit_s, overhead_us=call_s - jit_s
            )
        )

    # dynamax conditions on emissions[0] BEFORE its first predict (its initial_mean/cov are the
    # prior of x_0 given no data), whereas jaxnav predicts from (m0, P0) first. To run the same
    # recursion, dynamax gets jaxnav's first predicted moments (pred_mean[0], pred_cov[0]) as its
    # initial mean/covariance (for an additive model both libraries compute that predict the same
    # way); from then on both alternate update(z_k) / predict identically.
    hp = UKFHyperParams(alpha=ALPHA, beta=BETA, kappa=KAPPA)
    for fname in ("EKF", "UKF"):
        r = ref[fname]
        params = ParamsNLGSSM(
            initial_mean=r.pred_mean[0],
            initial_covariance=r.pred_cov[0],
            dynamics_function=lambda x: a(x, jnp),
            dynamics_covariance=jnp.asarray(pb["Q"]),
            emission_function=lambda x: h(x, jnp),
            emission_covariance=jnp.asarray(pb["R"]),
        )
        if fname == "UKF":
            one = lambda zs, p=params: (
                unscented_kalman_filter(p, zs, hp, output_fields=["filtered_means"]).filtered_means
            )
        else:
            one = lambda zs, p=params: (
                extended_kalman_filter(p, zs, output_fields=["filtered_means"]).filtered_means
            )
        f1 = jax.jit(one)
        diff = float(jnp.max(jnp.abs(f1(zs1) - r.mean)))
        checks.append(dict(model=name, filter=fname, vs="dynamax", max_abs_diff_mean=diff))
        print(f"  check {name} {fname}: max|jaxnav - dynamax| filtered mean = {diff:.3e}")
        if diff > 1e-6:
            print("  WARNING: jaxnav and dynamax disagree")
        add(fname, "dynamax", "jit", med_us(lambda: f1(zs1).block_until_ready(), T, args))
        add(
            fname,
            "dynamax",
            "vmap64",
            med_us(lambda f=jax.jit(jax.vmap(one)): f(zsB).block_until_ready(), T * N_BATCH, args),
        )

    # FilterPy: pure NumPy loops, same model and ordering (predict, then update with z_k).
    n, Tf = len(pb["m0"]), min(args.T_filterpy, T)
    zs_np = pb["zs"][0, :Tf]
    fx, hx = (lambda x, dt: a(x, np)), (lambda x: h(x, np))

    def run_filterpy(kind):
        if kind == "UKF":
            pts = MerweScaledSigmaPoints(n, alpha=ALPHA, beta=BETA, kappa=KAPPA)
            kf = UnscentedKalmanFilter(n, len(zs_np[0]), 1.0, hx, fx, pts)
        else:
            kf = CubatureKalmanFilter(n, len(zs_np[0]), 1.0, hx, fx)
        kf.P, kf.Q, kf.R = pb["P0"].copy(), pb["Q"].copy(), pb["R"].copy()
        col = kind == "CKF"  # FilterPy's CKF works with column vectors x (n, 1), z (m, 1)
        kf.x = pb["m0"][:, None].copy() if col else pb["m0"].copy()
        out = np.empty((Tf, n))
        for k in range(Tf):
            kf.predict()
            kf.update(zs_np[k][:, None] if col else zs_np[k])
            out[k] = kf.x.ravel()
        return out

    for fname in ("UKF", "CKF"):
        # FilterPy's UKF redraws points from N(m-, P-) for the update, like jaxnav's plain UKF,
        # so the means agree; its CKF reuses the propagated points f(X_i) in the update (no
        # redraw, and Q is not in the points), so it differs from jaxnav's plain CKF by design.
        diff = float(np.max(np.abs(run_filterpy(fname) - np.asarray(ref[fname].mean[:Tf]))))
        checks.append(dict(model=name, filter=fname, vs="filterpy", max_abs_diff_mean=diff))
        note = "" if fname == "UKF" else " (differs by design: FilterPy CKF reuses f(X_i))"
        print(f"  check {name} {fname}: max|jaxnav - FilterPy| filtered mean = {diff:.3e}{note}")
        add(fname, "filterpy", "loop", med_us(lambda k=fname: run_filterpy(k), Tf, args))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small T and repeats (smoke test)")
    ap.add_argument(
        "--out", type=Path, default=Path(__file__).resolve().parent / "results" / "bench_generic.json"
    )
    args = ap.parse_args()
    # steps, FilterPy steps, minimum timed calls, minimum timed seconds per measurement
    args.T, args.T_filterpy, args.repeats, args.min_time_s = (
        (100, 20, 3, 0.1) if args.quick else (1000, 200, 5, 1.0)
    )

    rows, checks, overheads = [], [], []
    t_start = time.perf_counter()
    for name in ("ct4", "l96"):
        print(f"model {name}", flush=True)
        bench_model(name, args, rows, checks, overheads)

    ref = {(r["filter"], r["model"], r["mode"]): r["us_per_step"] for r in rows if r["library"] == "jaxnav"}
    print(
        f"\n{'filter':6s} {'library':8s} {'model':5s} {'mode':7s} {'us/step':>10s} {'ratio vs jaxnav':>16s}"
    )
    for r in rows:
        base = ref[(r["filter"], r["model"], "vmap64" if r["mode"] == "vmap64" else "jit")]
        r["ratio_vs_jaxnav"] = r["us_per_step"] / base
        print(
            f"{r['filter']:6s} {r['library']:8s} {r['model']:5s} {r['mode']:7s} "
            f"{r['us_per_step']:10.2f} {r['ratio_vs_jaxnav']:16.2f}"
        )
    print(f"\nfixed cost of one jaxnav.run_filter call (T = {N_SHORT}: call - jit)")
    for o in overheads:
        print(
            f"{o['filter']:6s} {o['model']:5s} call {o['call_us']:8.1f} us  "
            f"jit {o['jit_us']:8.1f} us  overhead {o['overhead_us']:8.1f} us"
        )
    elapsed = time.perf_counter() - t_start
    print(f"total {elapsed:.1f} s")

    out = dict(
        benchmark="bench_generic",
        date=datetime.datetime.now().isoformat(timespec="seconds"),
        machine=dict(
            processor=platform.processor(),
            cpu_model=cpu_model(),
            platform=platform.platform(),
            cpu_count=os.cpu_count(),
            python=platform.python_version(),
            jax=jax.__version__,
            jaxnav=jaxnav.__version__,
            devices=[str(d) for d in jax.devices()],
            openblas_num_threads=os.environ.get("OPENBLAS_NUM_THREADS"),
        ),
        settings=dict(
            T=args.T,
            T_filterpy=args.T_filterpy,
            repeats=args.repeats,
            min_time_s=args.min_time_s,
            n_batch=N_BATCH,
            alpha=ALPHA,
            beta=BETA,
            kappa=KAPPA,
            quick=args.quick,
        ),
        results=rows,
        call_overhead=overheads,
        checks=checks,
        elapsed_s=elapsed,
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
