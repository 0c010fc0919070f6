"""The ``jaxnav`` command line."""

from __future__ import annotations

import argparse
import sys


def _cmd_run(args: argparse.Namespace) -> int:
    from . import _demo

    _demo.main(runs=args.runs, steps=args.steps, seed=args.seed)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxnav",
        description="Differentiable nonlinear Kalman filtering (EKF, CKF, UKF and augmented "
        "forms) and RTK/MIMU integrated navigation in JAX.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"jaxnav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    run = sub.add_parser(
        "run",
        help="run the embedded default study",
        description="Run the embedded default: a Monte-Carlo comparison of EKF, CKF, ACKF, UKF, "
        "AUKF and CKF5 on a nonlinear model with non-additive noise.",
    )
    run.add_argument("--runs", type=int, default=64, help="Monte-Carlo runs (default 64)")
    run.add_argument("--steps", type=int, default=600, help="steps per run (default 600)")
    run.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    run.set_defaults(func=_cmd_run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    for name in ("runs", "steps"):
        if getattr(args, name, 1) < 1:
            parser.error(f"--{name} must be >= 1; got {getattr(args, name)}")
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
