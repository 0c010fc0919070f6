"""The sigma points' ``L xi`` (and the augmented noise part ``L_Q xi``) as scaled slices of the
factor, or as a dense product of the unit points and the factor (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: as jaxnav runs it
    ("slices": the cubature and unscented unit points are signed, scaled unit vectors, so each
    column of ``L X^T`` is a scaled column of ``L``, taken as slices;
    ``jaxnav.filters._filters._unit_times_factor``) and as before ("product": ``L @ X^T``, a
    batched dot per use). Per variant: trace and compile seconds, then microseconds per
    run-step over ``--repeats`` calls per variant, interleaved call by call; median and minimum,
    the ratio of the medians, and the largest difference of the metrics (the two products are
    bit-identical, but XLA fuses the slices into the retraction, which changes the round-off
    downstream: small non-zero differences are expected). The EKF has no points and is not
    measured.

How to run
    python benchmarks/probes/bench_unit_points.py           # the four sigma-point filters, 32 runs, 4 devices
    python benchmarks/probes/bench_unit_points.py --filters ackf --chunk 8 --devices 1
    JSON goes to benchmarks/results/bench_unit_points.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import contextlib
from pathlib import Path
from unittest import mock

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_unit_points.json"


def main() -> None:
    args = cli(__doc__.split("\n")[0], "ackf,ckf,aukf,ukf", RESULTS)
    from jaxnav.filters import _filters

    run(
        args,
        "bench_unit_points",
        {
            "slices": contextlib.nullcontext,
            "product": lambda: mock.patch.object(_filters, "_SLICE_UNIT_POINTS", False),
        },
    )


if __name__ == "__main__":
    main()
