"""The Monte-Carlo engine with and without the fusion stages of ``jaxnav._staging`` (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: with the stages
    (``staging(True)``, what jaxnav runs) and with every stage inlined (``staging(False)``: one
    XLA computation, as XLA would fuse it without boundaries). Both use the rows form of the
    strapdown and of the INS space (``jaxnav.ins._rotation``); only the boundaries differ.
    Per variant: trace (``lower``) and compile seconds, then microseconds per run-step over
    ``--repeats`` calls per variant, the variants interleaved call by call (so that a changing
    machine load hits both alike); the median and the minimum are recorded, and the ratio of
    the medians. The largest difference of the two variants' metrics is recorded too (they
    compute the same arithmetic; round-off only).

How to run
    python benchmarks/probes/bench_staging.py                      # ACKF and CKF, 32 runs, 4 devices
    python benchmarks/probes/bench_staging.py --filters ekf,ckf,ackf,ukf,aukf --devices 2 --chunk 16
    JSON goes to benchmarks/results/bench_staging.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

from pathlib import Path

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_staging.json"


def main() -> None:
    args = cli(__doc__.split("\n")[0], "ackf,ckf", RESULTS)
    from jaxnav._staging import staging

    run(args, "bench_staging", {"staged": lambda: staging(True), "inlined": lambda: staging(False)})


if __name__ == "__main__":
    main()
