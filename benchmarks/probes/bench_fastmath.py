"""The per-point sines, cosines and arctangents as polynomials (``jaxnav._fastmath``) or as XLA's
library calls, with XLA:CPU's elemental or fusion emitters (A/B/C/D).

What is measured
    ``run_mc``'s compiled chunk function (``jaxnav.nav._mc._compiled``: IMU and RTK simulation
    from the seed, the 22-state filter at 50 Hz with 1 Hz RTK updates, the on-the-fly metrics)
    for each filter of ``--filters``, traced once per variant in the same process:
    "poly" (the rotation-vector exponential's ``sin``/``cos`` and the logarithm's ``atan2`` as
    the polynomials of ``jaxnav._fastmath``, as jaxnav runs on CPU) or "libm" (``jnp.sin``,
    ``jnp.cos``, ``jnp.arctan2``: one C-library call per element on XLA:CPU), each compiled with
    the options ``run_mc`` passes on CPU ("elemental": ``jaxnav.nav._mc.CPU_COMPILE_OPTIONS``) or
    with XLA's defaults ("fusion"). Per variant: trace and compile seconds, then microseconds per
    run-step over ``--repeats`` calls per variant, interleaved call by call; median and minimum,
    the ratio of the second variant's median to the first's, and the largest difference of the
    metrics against the first (the polynomials differ from the library by a unit or two in the
    last place, so small non-zero differences are expected).

How to run
    python benchmarks/probes/bench_fastmath.py                      # ackf, 32 runs, 4 devices, all four
    python benchmarks/probes/bench_fastmath.py --filters ackf,ekf --variants poly-fusion,libm-fusion
    JSON goes to benchmarks/results/bench_fastmath.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import argparse
import contextlib
from pathlib import Path
from unittest import mock

from _ab import cli, run

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_fastmath.json"
VARIANTS = ("poly-elemental", "libm-elemental", "poly-fusion", "libm-fusion")


def _variant(name: str):
    from jaxnav import _fastmath
    from jaxnav.nav import _mc

    math, emitters = name.split("-")

    @contextlib.contextmanager
    def context():
        with contextlib.ExitStack() as stack:
            if math == "libm":
                stack.enter_context(mock.patch.object(_fastmath, "_USE_POLYNOMIALS", False))
            if emitters == "fusion":
                stack.enter_context(mock.patch.object(_mc, "cpu_compile_options", lambda: {}))
            yield

    return context


def _variants(text: str) -> tuple:
    chosen = tuple(v.strip() for v in text.split(",") if v.strip())
    if not chosen or any(v not in VARIANTS for v in chosen):
        raise argparse.ArgumentTypeError(f"a comma-separated subset of {', '.join(VARIANTS)}")
    return chosen


def main() -> None:
    args = cli(
        __doc__.split("\n")[0],
        "ackf",
        RESULTS,
        extra=lambda ap: ap.add_argument(
            "--variants", type=_variants, default=VARIANTS, help=f"subset of {','.join(VARIANTS)}"
        ),
    )
    run(args, "bench_fastmath", {v: _variant(v) for v in args.variants})


if __name__ == "__main__":
    main()
