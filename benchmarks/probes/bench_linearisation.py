"""The EKF's and the plain sigma-point filters' process Jacobians from one shared forward-mode
pass (with ``Model.noise_scope``), or as ``jax.jacfwd`` of the whole map after a separate
evaluation of ``f(m, 0, u)`` (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: as jaxnav runs it
    ("shared": ``jaxnav.filters._filters._process_jacobians`` takes ``f(m, 0, u)`` as the
    primal of the pass that carries the tangents, and the Gauss-Markov drivers' columns of ``G``
    from the error states alone, as the INS model's ``noise_scope`` declares) and as before
    ("jacfwd": ``f(m, 0, u)``, then ``jax.jacfwd`` over every state direction and noise
    component). Per variant: trace and compile seconds, then microseconds per run-step over
    ``--repeats`` calls per variant, interleaved call by call; median and minimum, the ratio of
    the medians, and the largest difference of the metrics (the Jacobians agree to round-off,
    which the filter amplifies over a run). The augmented filters take no Jacobians and are not
    measured.

How to run
    python benchmarks/probes/bench_linearisation.py                # EKF, CKF, UKF; 32 runs, 4 devices
    python benchmarks/probes/bench_linearisation.py --filters ekf --chunk 8 --devices 1
    JSON goes to benchmarks/results/bench_linearisation.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import contextlib
from pathlib import Path
from unittest import mock

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_linearisation.json"


def main() -> None:
    args = cli(__doc__.split("\n")[0], "ekf,ckf,ukf", RESULTS)
    from jaxnav.filters import _filters

    run(
        args,
        "bench_linearisation",
        {
            "shared": contextlib.nullcontext,
            "jacfwd": lambda: mock.patch.object(_filters, "_SHARED_LINEARISATION", False),
        },
    )


if __name__ == "__main__":
    main()
