"""The attitude deviations of the predicted points from the Newton mean's own logarithms, or
from a second quaternion product and logarithm per point against the mean (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: as jaxnav runs it
    ("mean logs": ``InsSpace.mean_difference_columns`` takes ``log(q_i (x) q*)`` as
    ``phi_i - J_r^-1(phi_i) d`` from the logarithms ``phi_i`` about the chordal mean that the
    Newton step has computed, which is exact to ``O(|d|^2)``) and as before ("own logs": the
    mean, then ``difference_columns`` against it). Per variant: trace and compile seconds, then
    microseconds per run-step over ``--repeats`` calls per variant, interleaved call by call;
    median and minimum, the ratio of the medians, and the largest difference of the metrics
    (round-off and the ``O(|d|^2)`` remainder). The EKF has no points and is not measured.

How to run
    python benchmarks/probes/bench_mean_logs.py --devices 32 --chunk 256 --duration 10
    python benchmarks/probes/bench_mean_logs.py --filters ackf --chunk 8 --devices 1
    JSON goes to benchmarks/results/bench_mean_logs.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import contextlib
from pathlib import Path
from unittest import mock

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_mean_logs.json"


def main() -> None:
    args = cli(__doc__.split("\n")[0], "ackf,ckf,aukf,ukf", RESULTS)
    from jaxnav.ins import _space

    run(
        args,
        "bench_mean_logs",
        {
            "mean_logs": contextlib.nullcontext,
            "own_logs": lambda: mock.patch.object(_space, "_DEVIATIONS_FROM_MEAN_LOGS", False),
        },
    )


if __name__ == "__main__":
    main()
