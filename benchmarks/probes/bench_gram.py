"""The sigma-point filters' predicted covariance ``sum_i wc_i dY_i dY_i^T`` as a product of the
deviations as columns (contracting their minor axis) or of their transposes (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: as jaxnav runs it
    ("transposed": ``jaxnav.filters._filters._weighted_gram`` contracts the points' axis of the
    deviations as columns, ``dY (d, N)``, the minor axis of both operands) and as before
    ("direct": ``(dY^T * wc)^T @ dY^T``, the points' axis the major axis of ``dY^T (N, d)``).
    Per variant: trace and compile seconds, then microseconds per run-step over ``--repeats``
    calls per variant, interleaved call by call; median and minimum, the ratio of the medians,
    and the largest difference of the metrics (the same sums in another order: round-off). The EKF has no
    points and is not measured.

How to run
    python benchmarks/probes/bench_gram.py                  # the four sigma-point filters, 32 runs, 4 devices
    python benchmarks/probes/bench_gram.py --filters ackf --chunk 256 --devices 32 --duration 10
    JSON goes to benchmarks/results/bench_gram.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import contextlib
from pathlib import Path
from unittest import mock

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_gram.json"


def main() -> None:
    args = cli(__doc__.split("\n")[0], "ackf,ckf,aukf,ukf", RESULTS)
    from jaxnav.filters import _filters

    run(
        args,
        "bench_gram",
        {
            "transposed": contextlib.nullcontext,
            "direct": lambda: mock.patch.object(_filters, "_GRAM_TRANSPOSED", False),
        },
    )


if __name__ == "__main__":
    main()
