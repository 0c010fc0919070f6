"""The sigma points handed to the process padded with copies of the mean to a multiple of 8
columns, or not (A/B in one process).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics;
    the circle study, no burn-in) for each filter of ``--filters``, traced once per variant in
    the same process:

    * ``padded``: as jaxnav runs it (``jaxnav.filters._filters._padded``: to the next multiple
      of 8 when that adds at most ``_PAD_MAX`` = 3 columns; the ACKF's 55 columns become 56; the
      CKF's 42, the UKF's 43 and the AUKF's 56 stay);
    * ``unpadded``: ``_PAD_MAX = 0`` (the points as they are);
    * ``padded_always``: ``_PAD_MAX = 7`` (every count to a multiple of 8: CKF 48, UKF 48).

    Per variant: trace and compile seconds, then microseconds per run-step over ``--repeats``
    calls per variant, interleaved call by call; median and minimum, the ratio of the medians
    (``unpadded`` over ``padded``), and the largest difference of the metrics (round-off: the
    padding moves the reference of the INS process's local Earth expansion, the mean of the
    columns' positions). The EKF has no points and is not measured.

Why
    The batched INS process computes on rows of one value per point; XLA:CPU's vectorised loops
    over a row finish what is left past the last full block of vector lanes one element at a
    time, so 55 columns cost markedly more per point than 56 (docs/design.md, "Padded point
    columns"), while padding 42 to 48 costs more than it saves.

How to run
    python benchmarks/probes/bench_pad_columns.py                      # four filters, 32 runs, 4 devices
    python benchmarks/probes/bench_pad_columns.py --filters ackf --repeats 15
    JSON goes to benchmarks/results/bench_pad_columns.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import contextlib
from pathlib import Path
from unittest import mock

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_pad_columns.json"


def main() -> None:
    args = cli(__doc__.split("\n")[0], "ackf,ckf,aukf,ukf", RESULTS)
    from jaxnav.filters import _filters

    run(
        args,
        "bench_pad_columns",
        {
            "padded": contextlib.nullcontext,
            "unpadded": lambda: mock.patch.object(_filters, "_PAD_MAX", 0),
            "padded_always": lambda: mock.patch.object(_filters, "_PAD_MAX", 7),
        },
    )


if __name__ == "__main__":
    main()
