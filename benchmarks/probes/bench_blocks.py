"""The augmented filters' noise-block points merged in the mean and the deviations, or not (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: as jaxnav runs it
    ("blocks": the 24 points that differ from ``f(m, 0, u)`` only in the flat sensor-error
    states, ``Model.noise_scope`` and ``InsSpace.euclidean_slice``, enter the manifold mean and
    differences as one point) and with ``InsSpace.euclidean_slice`` patched to promise nothing
    ("general": the mean and the differences over all 78 points, as before). Per variant: trace
    and compile seconds, then microseconds per run-step over ``--repeats`` calls per variant,
    interleaved call by call; median and minimum, the ratio of the medians, and the largest
    difference of the two variants' metrics (the same quantities; round-off only).

How to run
    python benchmarks/probes/bench_blocks.py                      # ACKF and AUKF, 32 runs, 4 devices
    python benchmarks/probes/bench_blocks.py --chunk 256 --devices 2
    JSON goes to benchmarks/results/bench_blocks.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import contextlib
from pathlib import Path
from unittest import mock

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_blocks.json"


def main() -> None:
    args = cli(__doc__.split("\n")[0], "ackf,aukf", RESULTS)
    from jaxnav.ins import InsSpace

    run(
        args,
        "bench_blocks",
        {
            "blocks": contextlib.nullcontext,
            "general": lambda: mock.patch.object(InsSpace, "euclidean_slice", lambda self, c, e: None),
        },
    )


if __name__ == "__main__":
    main()
