"""``jaxnav mc``: a batched Monte-Carlo study of a simulated scenario, saved as .npz + JSON + PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .nav import StudySetup, run_mc, save_mc

NAMES = {"ekf": "EKF", "ckf": "CKF", "ukf": "UKF", "ackf": "ACKF", "aukf": "AUKF"}
#: Per scenario: sensor preset and default duration [s] of ``jaxnav mc``.
SCENARIO_DEFAULTS = {"circle": ("adis16405", 400.0), "uav": ("adis16405-calibrated", 700.0),
                     "static": ("adis16405-calibrated", 300.0)}


def parse_filters(text: str) -> tuple[str, ...]:
    """``"ackf,ekf"`` -> ``("ackf", "ekf")``, each checked against the filter names."""
    from .io._config import FILTERS

    names = tuple(s.strip().lower() for s in text.split(",") if s.strip())
    bad = [n for n in names if n not in FILTERS]
    if not names or bad:
        raise ValueError(f"--filters: expected a comma-separated list of {', '.join(FILTERS)}; "
                         f"got {text!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"--filters: a filter is listed twice in {text!r}")
    return names


def print_table(summary: dict, runs: int, paper: dict | None = None) -> None:
    """The Monte-Carlo table: mean +- 95% interval (median) of the RMSE, divergences, NEES, NIS."""
    head = (f"{'filter':<6} {'position [m]':>24} {'velocity [m/s]':>24} {'attitude [deg]':>24} "
            f"{'NEES9':>7} {'in band':>7} {'NIS3':>6} {'diverged':>8}")
    print(head)
    for name, row in summary.items():
        cells = []
        for i, key in enumerate(("position_m", "velocity_mps", "attitude_deg")):
            m, h = row[key]["mean"], row[key]["ci95"]
            cell = f"{m:.4f} +- {h:.4f}" if np.isfinite(h) else f"{m:.4f}"
            if paper and name in paper and paper[name]:
                cell += f" [{paper[name][i]:.4f}]"
            cells.append(f"{cell:>24}")
        nees = row.get("nees9", {})
        nis = row.get("nis3", {})
        print(f"{NAMES[name]:<6} " + " ".join(cells)
              + f" {nees.get('mean', float('nan')):>7.1f} {nees.get('fraction_in_band', float('nan')):>7.2f}"
              f" {nis.get('mean', float('nan')):>6.2f} {row['diverged']:>4}/{runs}")
    print("RMSE after the burn-in: mean over the healthy runs +- 95% interval; NEES9: average over "
          "the runs of e^T P^-1 e (9 navigation states; 9 when consistent), 'in band': fraction of "
          "record times inside its chi-square 95% band; NIS3: mean innovation NIS (3 when "
          "consistent).")


def cmd_mc(scenario: str, filters: str, runs: int, out: Path, seed: int = 0,
           duration: float | None = None, preset: str | None = None, bias_model: str = "total",
           chunk: int | None = None) -> dict:
    names = parse_filters(filters)
    default_preset, default_duration = SCENARIO_DEFAULTS[scenario]
    setup = StudySetup(scenario=scenario, preset=preset or default_preset,
                       duration=duration if duration is not None else default_duration,
                       q_includes_turn_on=bias_model == "total")
    if setup.duration <= setup.burn_in:
        raise ValueError(f"--duration {setup.duration:g} s is not longer than the burn-in "
                         f"StudySetup.burn_in = {setup.burn_in:g} s: there would be no error statistics.")
    res = run_mc(setup, names, runs=runs, seed=seed, chunk=chunk)
    summary = save_mc(res, out)
    print(f"Monte Carlo (SIMULATED {scenario}, {setup.preset}, {setup.duration:g} s, seeds "
          f"{seed}..{seed + runs - 1}), {res.info['wall_s']:.1f} s on {len(res.info['devices'])} "
          f"device(s), chunk {res.info['chunk']}:")
    print_table(summary, runs)
    print(f"wrote mc.npz, mc.json, mc_errors.png, mc_nees.png in {out}")
    return summary
