"""LAPACK calls one matrix per call under vmap on CPU, or one batched call (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: as jaxnav runs it
    ("per_matrix": the Cholesky factorisations and triangular solves of ``jaxnav._linalg`` above
    its unrolled sizes call LAPACK once per run, ``lax.map`` over the vmapped runs, because
    jaxlib's batched kernels can deadlock two CPU device programs, docs/design.md) and with
    ``jaxnav._linalg._PER_MATRIX_ON_CPU`` off ("batched": one LAPACK call on the whole batch, as
    before). Per variant: trace and compile seconds, then microseconds per run-step over
    ``--repeats`` calls per variant, interleaved call by call; median and minimum, the ratio of
    the medians, and the largest difference of the two variants' metrics (zero expected: the
    same routine on the same matrices).

How to run
    python benchmarks/probes/bench_lapack.py                      # five filters, 32 runs, 4 devices
    python benchmarks/probes/bench_lapack.py --filters ackf --chunk 64 --devices 1
    Keep the batched variant below ~64 runs per device with more than one device: above it,
    it can hang (the deadlock this change removes).
    JSON goes to benchmarks/results/bench_lapack.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import contextlib
from pathlib import Path
from unittest import mock

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_lapack.json"


def main() -> None:
    args = cli(__doc__.split("\n")[0], "ekf,ckf,ackf,ukf,aukf", RESULTS)
    from jaxnav import _linalg

    run(
        args,
        "bench_lapack",
        {
            "per_matrix": contextlib.nullcontext,
            "batched": lambda: mock.patch.object(_linalg, "_PER_MATRIX_ON_CPU", False),
        },
    )


if __name__ == "__main__":
    main()
