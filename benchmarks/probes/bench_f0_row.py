"""The augmented filters' ``f(m, 0, u)`` as one more row of the sigma points' batch, or as a
separate single-point call (A/B).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced twice in the same process: as jaxnav runs it
    ("one_batch": the process model's value at the mean, which the noise-block points of
    ``Model.noise_scope`` are spliced into, is the last column of the one ``propagate_columns``
    call of the points) and as before ("separate": ``model.f(m, 0, u)`` on its own, a second copy of
    the staged strapdown for one point per run). Per variant: trace and compile seconds, then
    microseconds per run-step over ``--repeats`` calls per variant, interleaved call by call;
    median and minimum, the ratio of the medians, and the largest difference of the metrics
    (round-off, amplified over the run: ``InsProcess.columns`` expands the Earth terms about the
    points' mean, ``f`` evaluates them exactly). Only the augmented filters have noise blocks.

How to run
    python benchmarks/probes/bench_f0_row.py                      # ACKF and AUKF, 32 runs, 4 devices
    python benchmarks/probes/bench_f0_row.py --filters ackf --chunk 8 --devices 1
    JSON goes to benchmarks/results/bench_f0_row.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import contextlib
from pathlib import Path
from unittest import mock

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_f0_row.json"


def _separate(model, m, pts, W, u, n, with_mean):
    """The previous form: the points' batch, then ``f(m, 0, u)`` as a call of its own (appended
    as the last column, where ``SigmaPointFilter._propagate_full`` returns it)."""
    import jax.numpy as jnp

    Y = model.propagate_columns(pts[:, :n], W[:, :n], u)
    if not with_mean:
        return Y, None
    f0 = model.f(m, jnp.zeros(model.noise_dim), u)
    return jnp.concatenate([Y, f0[:, None]], axis=1), f0


def main() -> None:
    args = cli(__doc__.split("\n")[0], "ackf,aukf", RESULTS)
    from jaxnav.filters._filters import SigmaPointFilter

    run(
        args,
        "bench_f0_row",
        {
            "one_batch": contextlib.nullcontext,
            "separate": lambda: mock.patch.object(
                SigmaPointFilter, "_propagate_full", staticmethod(_separate)
            ),
        },
    )


if __name__ == "__main__":
    main()
