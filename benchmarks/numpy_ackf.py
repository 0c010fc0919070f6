"""The NumPy baseline of ``bench_mc_cli.py``: one ACKF predict on jaxnav's 22-state INS model in
plain NumPy, vectorised over the 78 cubature points (Wang, Lv & Wu 2016, Eqs. 25-30).

The implementation is ``tests/reference/np_ins_ackf.py`` (one file, shared with the test that
checks it against ``jaxnav.make_filter("ackf").predict`` to round-off,
``tests/test_numpy_ackf_reference.py``); this module re-exports it and adds the timing. It
imports neither JAX nor jaxnav: the caller passes the model's ``Q``, correlation times, a state,
a covariance and one IMU sample as NumPy arrays.

What is timed: ``NumpyAckf.predict(m, P, u)``, i.e. two Cholesky factors, the 78 points
``m [+] L xi``, the full process function on all 78 (strapdown, compensation, Gauss-Markov),
the ECEF position mean and the 3-iteration quaternion mean, the 78 differences and ``P-``.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent
if str(_ROOT) not in sys.path:  # scripts run from benchmarks/: make tests.reference importable
    sys.path.insert(0, str(_ROOT))

from tests.reference.np_ins_ackf import (  # noqa: E402
    ImuStep,
    NumpyAckf,
    ackf_predict,
    cubature_points,
    difference,
    mean,
    process,
    retract,
)

__all__ = [
    "ImuStep",
    "NumpyAckf",
    "ackf_predict",
    "cubature_points",
    "difference",
    "mean",
    "process",
    "retract",
    "time_predict",
]


def time_predict(npf: NumpyAckf, m, P, u: ImuStep, calls: int = 200, warmup: int = 5) -> dict:
    """Wall time of ``npf.predict(m, P, u)``: ``warmup`` untimed calls, then ``calls`` timed one
    by one (``time.perf_counter``). Returns the median and the spread in microseconds."""
    if calls < 1:
        raise ValueError("calls must be >= 1")
    for _ in range(warmup):
        npf.predict(m, P, u)
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        npf.predict(m, P, u)
        times.append(time.perf_counter() - t0)
    us = sorted(1e6 * t for t in times)
    return dict(
        median_us=statistics.median(us),
        min_us=us[0],
        p10_us=us[len(us) // 10],
        p90_us=us[(9 * len(us)) // 10],
        calls=calls,
        warmup=warmup,
        position_mean=npf.position_mean,
        quat_iterations=npf.quat_iterations,
        points=int(npf.points[0].shape[0]),
    )
