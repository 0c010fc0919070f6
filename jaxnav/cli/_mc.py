"""``jaxnav mc SCENARIO``: a batched Monte-Carlo study (:func:`jaxnav.nav.run_mc`), saved as
.npz + JSON + PNG (:func:`jaxnav.pipeline.save_mc`)."""

from __future__ import annotations

import argparse
from pathlib import Path

import jax

from .. import ins
from ..nav import SCENARIO_DEFAULTS, StudySetup, run_mc
from ..pipeline import save_mc
from ._tables import parse_filters, print_mc_table


def command(args: argparse.Namespace) -> int:
    names = parse_filters(args.filters)
    # A trajectory file: the calibrated paper sensor (as for uav/static: a trajectory without
    # continuous turns cannot observe the uncalibrated turn-on biases) and the whole file.
    default_preset, default_duration = SCENARIO_DEFAULTS.get(args.scenario, ("adis16405-calibrated", None))
    if default_duration is None:
        default_duration = ins.scenario(args.scenario).duration
    setup = StudySetup(scenario=args.scenario, preset=args.imu or default_preset,
                       duration=args.duration if args.duration is not None else default_duration,
                       q_includes_turn_on=args.bias_model == "total")
    if setup.duration <= setup.burn_in:
        raise ValueError(f"--duration {setup.duration:g} s is not longer than the burn-in "
                         f"StudySetup.burn_in = {setup.burn_in:g} s: there would be no error statistics.")
    runs, seed, out = args.runs, args.seed, Path(args.out)
    res = run_mc(setup, names, runs=runs, seed=seed, chunk=args.chunk)
    if jax.process_index() != 0:  # --distributed: process 0 writes and prints
        return 0
    summary = save_mc(res, out)
    procs = res.info.get("process_count", 1)
    where = f" in {procs} processes (runs {res.info['process_runs']})" if procs > 1 else ""
    print(f"Monte Carlo (SIMULATED {args.scenario}, {setup.preset}, {setup.duration:g} s, seeds "
          f"{seed}..{seed + runs - 1}), {res.info['wall_s']:.1f} s on {len(res.info['devices'])} "
          f"device(s){where}, chunk {res.info['chunk']}:")
    print_mc_table(summary, runs)
    print(f"wrote mc.npz, mc.json, mc_errors.png, mc_nees.png in {out}")
    return 0
