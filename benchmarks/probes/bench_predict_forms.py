"""One vmapped ACKF predict of the 22-state INS model in the forms jaxnav can compute it.

What is measured
    Microseconds per run of ``jit(vmap(filt.predict))`` over B runs (one CPU device; median of
    ``--repeats`` calls, the forms interleaved call by call so that a changing machine load
    hits them alike), for B in ``--batches``:

    * ``paper``: the paper's literal means (ECEF position mean, Eq. 29; 3 fixed-point
      iterations of the quaternion mean) and the closed-form Earth terms at every point;
    * ``means``: jaxnav's default means (chart position mean, one Newton step for the
      quaternion mean), closed-form Earth terms at every point;
    * ``default``: the default means and the Earth terms shared by the points
      (``InsProcess.points``, ``ins.local_earth``): what the filters run.

    The largest differences of the predicted mean and covariance from ``paper`` are recorded
    (the covariance relative to ``sqrt(P_ii P_jj)``).

How to run
    python benchmarks/probes/bench_predict_forms.py                       # B = 8, 32, 128
    python benchmarks/probes/bench_predict_forms.py --batches 8 --repeats 100
    JSON goes to benchmarks/results/bench_predict_forms.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import argparse
import datetime
import os
import statistics
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from _machine import cpu_model, write_results

import jaxnav  # noqa: F401
from jaxnav.filters import make_filter
from jaxnav.ins import InsSpace, imu_samples
from jaxnav.nav import StudySetup, study_problem
from jaxnav.nav._problem import limit_attitude_spread

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_predict_forms.json"


class _PerPoint(eqx.Module):
    """The INS process without its batched ``points`` method (the filters then vmap it)."""

    process: eqx.Module

    def __call__(self, x, w, u):
        return self.process(x, w, u)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batches", default="8,32,128")
    ap.add_argument("--repeats", type=int, default=40)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    prob = study_problem(StudySetup(duration=4.0, burn_in=0.0))
    filt = make_filter("ackf")
    P0, _ = limit_attitude_spread(filt, prob.P0)
    m = prob.model
    forms = {
        "paper": eqx.tree_at(
            lambda mo: (mo.f, mo.space),
            m,
            (_PerPoint(m.f), InsSpace(position_mean="ecef", quat_mean="iterative")),
        ),
        "means": eqx.tree_at(lambda mo: mo.f, m, _PerPoint(m.f)),
        "default": m,
    }
    dt = jnp.diff(prob.truth.t)
    u1 = imu_samples(prob.truth.dtheta[:2], prob.truth.dvel[:2], dt[:2])
    out = dict(
        date=datetime.datetime.now().isoformat(timespec="seconds"),
        machine=cpu_model(),
        load_average_start=[round(x, 2) for x in os.getloadavg()],
        jax=jax.__version__,
        repeats=args.repeats,
        us_per_run={},
        max_diff_vs_paper={},
    )
    for B in (int(b) for b in args.batches.split(",")):
        us = jax.tree_util.tree_map(lambda a: jnp.repeat(a[1:2], B, axis=0), u1)
        ms, Ps = jnp.repeat(prob.x0[None], B, axis=0), jnp.repeat(P0[None], B, axis=0)
        fns = {
            k: jax.jit(jax.vmap(lambda x, P, u, mo=mo: filt.predict(mo, x, P, u)[:2]))
            for k, mo in forms.items()
        }
        res = {k: jax.block_until_ready(f(ms, Ps, us)) for k, f in fns.items()}
        ref_m, ref_P = (np.asarray(a[0]) for a in res["paper"])
        sd = np.sqrt(np.diag(ref_P))
        for k, (mk, Pk) in res.items():
            dP = np.abs(np.asarray(Pk[0]) - ref_P) / np.outer(sd, sd)
            out["max_diff_vs_paper"][k] = dict(
                mean_abs=float(np.max(np.abs(np.asarray(mk[0]) - ref_m))), cov_rel=float(np.max(dP))
            )
        times = {k: [] for k in fns}
        for _ in range(args.repeats):
            for k, f in fns.items():
                t0 = time.perf_counter()
                jax.block_until_ready(f(ms, Ps, us))
                times[k].append(time.perf_counter() - t0)
        out["us_per_run"][str(B)] = {k: statistics.median(v) / B * 1e6 for k, v in times.items()}
        print(f"B = {B}: " + ", ".join(f"{k} {v:.1f} us" for k, v in out["us_per_run"][str(B)].items()))
    out["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    write_results(args.out, out, out["max_diff_vs_paper"])


if __name__ == "__main__":
    main()
