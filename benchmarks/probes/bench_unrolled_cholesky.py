"""The filters' 21 x 21 (and the augmented filters' 18 x 18) Cholesky factors through LAPACK, one
matrix per call under ``vmap`` on CPU, or written out column by column for the whole batch (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: as jaxnav runs it
    ("lapack": ``jaxnav._linalg.cholesky`` calls LAPACK's ``potrf`` above ``_UNROLL_MAX`` = 8,
    one matrix per call on CPU) and with the written-out Cholesky-Crout factorisation
    (``jaxnav._linalg._unrolled_cholesky``, elementwise across the vmapped runs) for every
    size ("unrolled"). Per variant: trace and compile seconds, then microseconds per run-step
    over ``--repeats`` calls per variant, interleaved call by call; median and minimum, the
    ratio of the medians, and the largest difference of the metrics (round-off).

How to run
    python benchmarks/probes/bench_unrolled_cholesky.py --chunk 256 --devices 32 --duration 10
    python benchmarks/probes/bench_unrolled_cholesky.py --filters ackf,ekf --chunk 32 --devices 4
    JSON goes to benchmarks/results/bench_unrolled_cholesky.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import contextlib
from pathlib import Path
from unittest import mock

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_unrolled_cholesky.json"


def main() -> None:
    args = cli(__doc__.split("\n")[0], "ackf", RESULTS)
    from jaxnav import _linalg

    run(
        args,
        "bench_unrolled_cholesky",
        {"lapack": contextlib.nullcontext, "unrolled": lambda: mock.patch.object(_linalg, "_UNROLL_MAX", 64)},
    )


if __name__ == "__main__":
    main()
