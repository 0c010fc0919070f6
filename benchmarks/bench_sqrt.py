"""Square-root filters (jaxnav/filters/_sqrt.py) against their covariance forms.

What is measured
    * ``speed``: per-call time of a jitted ``run_filter`` (log-likelihood), T = 1000, on the
      non-additive coordinated-turn model of the tests (4 states, 2 noise, range-bearing), for
      the EKF, ACKF, UKF (alpha 0.5: a negative centre weight) and ACKF5 (negative axis
      weights) in both forms; interleaved rounds in one process, medians; "ratio" is
      square-root / covariance (> 1: the square-root form is slower).
    * ``float32``: the ill-conditioned constant-velocity model of
      ``tests/test_filters_sqrt.py`` (position to 1e-3, prior variance 1e6, T = 50) in float32:
      unhealthy steps of the covariance form; the square-root form's largest mean error in
      standard deviations of the float64 exact KF and its log-likelihood's relative error.

How to run
    python benchmarks/bench_sqrt.py          # about a minute plus compilation
    JSON (machine, date, load average, the figures) goes to benchmarks/results/bench_sqrt.json.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from _machine import cpu_model, stamp, write_results  # benchmarks/_machine.py

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jaxnav  # noqa: E402  (enables float64)
from tests.helpers import (  # noqa: E402
    NONADD_M0,
    NONADD_P0,
    NONADD_Q,
    NONADD_R,
    nonadditive_data,
    nonadditive_f,
    range_bearing,
)
from tests.reference import np_filters as ref  # noqa: E402
from tests.test_filters_sqrt import _ill_conditioned  # noqa: E402

PAIRS = {
    "ekf": (jaxnav.EKF(), jaxnav.SqrtEKF()),
    "ackf": (jaxnav.CKF(augmented=True), jaxnav.CKF(augmented=True, sqrt=True)),
    "ukf_alpha0.5": (jaxnav.UKF(alpha=0.5), jaxnav.UKF(alpha=0.5, sqrt=True)),
    "ackf5": (jaxnav.CKF5(augmented=True), jaxnav.CKF5(augmented=True, sqrt=True)),
}


def speed(T: int, rounds: int) -> dict:
    zs, has_z = nonadditive_data(T=T)
    model = jaxnav.Model(nonadditive_f, range_bearing, NONADD_Q, NONADD_R)

    def compiled(f):
        g = jax.jit(
            lambda z: (
                jaxnav.run_filter(f, model, NONADD_M0, NONADD_P0, z, has_z=has_z, throw=False).log_likelihood
            )
        )
        g(zs).block_until_ready()
        return g

    def once(g):
        t = time.perf_counter()
        g(zs).block_until_ready()
        return time.perf_counter() - t

    out = {}
    for name, (cov, sq) in PAIRS.items():
        gc, gs = compiled(cov), compiled(sq)
        tc, ts = [], []
        for _ in range(rounds):
            tc.append(once(gc))
            ts.append(once(gs))
        c, s = statistics.median(tc), statistics.median(ts)
        out[name] = dict(covariance_ms=1e3 * c, square_root_ms=1e3 * s, ratio=s / c)
    return out


def float32() -> dict:
    A, H, Q, R, P0, zs = _ill_conditioned()
    means, covs, ll = ref.run_kf(A, Q, H, R, np.zeros(2), P0, zs, np.ones(len(zs), bool))
    f32 = np.float32
    out = {}
    for name in ("ekf", "ackf"):
        cov, sq = PAIRS[name]
        with jax.enable_x64(False):
            Aj, Hj = jnp.asarray(A, f32), jnp.asarray(H, f32)
            model = jaxnav.Model(
                lambda x, w, u, Aj=Aj: Aj @ x + w,
                lambda x, Hj=Hj: Hj @ x,
                Q.astype(f32),
                R.astype(f32),
                additive_noise=True,
            )
            args = (model, np.zeros(2, f32), P0.astype(f32), zs.astype(f32))
            b = jaxnav.run_filter(cov, *args, throw=False)
            a = jaxnav.run_filter(sq, *args, throw=False)
        hb, ha = np.asarray(b.health), np.asarray(a.health)
        err = (np.asarray(a.mean, np.float64) - means) / np.sqrt(np.diagonal(covs, axis1=1, axis2=2))
        out[name] = dict(
            steps=len(zs),
            covariance_unhealthy_steps=int(np.sum(hb != 0)),
            covariance_first_unhealthy=int(np.argmax(hb != 0)) if np.any(hb != 0) else None,
            square_root_unhealthy_steps=int(np.sum(ha != 0)),
            square_root_max_mean_error_in_std=float(np.max(np.abs(err))),
            square_root_loglik_rel_error=abs(float(a.log_likelihood) - ll) / abs(ll),
        )
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--T", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=21)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "bench_sqrt.json")
    a = ap.parse_args()
    res = dict(
        machine=cpu_model(), **stamp(), T=a.T, rounds=a.rounds, speed=speed(a.T, a.rounds), float32=float32()
    )
    res["load_average_after"] = stamp()["load_average"]
    write_results(a.out, res, show=res)


if __name__ == "__main__":
    main()
