"""``jaxnav run`` (embedded default) and ``jaxnav reproduce``: simulated studies of the paper."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import _app_mc, _plots
from . import io as nio
from .nav import PAPER_TABLE1, StudySetup, reproduce_flight, reproduce_table1, run_study

NAMES = {"ekf": "EKF", "ckf": "CKF", "ukf": "UKF", "ackf": "ACKF", "aukf": "AUKF"}
FILTERS = ("ekf", "ckf", "ukf", "ackf", "aukf")


def run_default(seed: int = 0) -> dict:
    """The embedded default: the paper's Sec. 4 inclined circle (simulated, 400 s, ADIS16405
    errors, 1 Hz RTK) with the ACKF; prints the accuracy table beside the paper's Table 1."""
    setup = StudySetup()
    res = run_study(setup, ("ackf",), seed=seed)["ackf"]
    print(f"jaxnav: ACKF on the simulated inclined circle (paper Sec. 4), seed {seed}: "
          f"{setup.duration or 400:.0f} s, 50 Hz ADIS16405-grade IMU, 1 Hz RTK, RMSE after "
          f"{setup.burn_in:.0f} s")
    if not res["healthy"]:
        raise FloatingPointError("the ACKF failed on the default scenario")
    r = res["rmse"]
    paper = PAPER_TABLE1["ackf"]
    print(f"{'':<14}{'jaxnav':>10}{'paper T1':>10}")
    print(f"{'position [m]':<14}{r['position_m']:>10.3f}{paper[0]:>10.4f}")
    print(f"{'velocity [m/s]':<14}{r['velocity_mps']:>10.3f}{paper[1]:>10.4f}")
    print(f"{'attitude [deg]':<14}{r['attitude_deg']:>10.3f}{paper[2]:>10.4f}")
    print(f"NEES (9 states) {res['nees9']:.1f} (consistent: {res['nees9_95'][0]:.1f}..."
          f"{res['nees9_95'][1]:.1f}); simulated data, one seed: see `jaxnav reproduce table1`.")
    return dict(rmse=r, nees9=res["nees9"])


def cmd_table1(runs: int, out: Path | None, bias_model: str = "total", seed: int = 0,
               chunk: int | None = None, filters=FILTERS, duration: float | None = None,
               preset: str = "adis16405") -> dict:
    """``jaxnav reproduce table1``: the Monte-Carlo engine on the paper's Sec. 4 circle."""
    from .nav import save_mc

    setup = StudySetup(q_includes_turn_on=bias_model == "total", duration=duration, preset=preset)
    rep = reproduce_table1(runs=runs, filters=filters, setup=setup, seed=seed, chunk=chunk)
    table, res = rep["table"], rep["result"]
    print(f"Table 1 reproduction (SIMULATED inclined circle, Sec. 4), {runs} seeds ({seed}.."
          f"{seed + runs - 1}), IMU {preset}, filter bias model: {bias_model}. Time-averaged error "
          f"norms after {setup.burn_in:.0f} s of {setup.duration or 400:.0f} s (the paper's 'average of the "
          "absolute estimation errors'), Monte-Carlo mean +- 95% interval; paper's value in brackets")
    print(f"{'filter':<6} {'position [m]':>28} {'velocity [m/s]':>28} {'attitude [deg]':>28} "
          f"{'diverged':>8}")
    for f, row in table.items():
        p = row["paper"]
        cells = []
        for i, key in enumerate(("position_m", "velocity_mps", "attitude_deg")):
            m, h = row["mean_abs"][key]["mean"], row["mean_abs"][key]["ci95"]
            cell = (f"{m:.4f} +- {h:.4f}" if np.isfinite(h) else f"{m:.4f}") + f" [{p[i]:.4f}]"
            cells.append(f"{cell:>28}")
        print(f"{NAMES[f]:<6} " + " ".join(cells) + f" {row['diverged']:>4}/{runs}")
    print("RMSE and consistency of the same runs:")
    _app_mc.print_table({f: {k: v for k, v in row.items() if k != "paper"} for f, row in table.items()},
                        runs)
    if out is not None:
        save_mc(res, out)
        print(f"wrote mc.npz, mc.json, mc_errors.png, mc_nees.png in {out}")
    return rep


def cmd_flight(case: str, out: Path | None, filters=FILTERS, duration: float | None = None) -> dict:
    rep = reproduce_flight(case, filters=filters, duration=duration)
    print(f"Flight reproduction, {case.upper()} case, on the SIMULATED UAV flight (the paper's "
          "flight data are not available): RMSE after 30 s; paper's value in brackets")
    print(f"{'filter':<6} {'roll [deg]':>16} {'pitch [deg]':>16} {'yaw [deg]':>16} {'position [m]':>16} "
          f"{'velocity [m/s]':>16}")
    for f, res in rep["results"].items():
        p = rep["paper"][f]
        if not res["healthy"]:
            print(f"{NAMES[f]:<6} failed")
            continue
        e, t = res["err"], res["t"]
        after = t >= 30.0
        rms = np.degrees(np.sqrt(np.mean(e[after, 6:9] ** 2, axis=0)))
        r = res["rmse"]
        vals = [rms[0], rms[1], rms[2], r["position_m"], r["velocity_mps"]]
        print(f"{NAMES[f]:<6} " + " ".join(f"{v:>7.4f} [{pp:.4f}]" for v, pp in zip(vals, p)))
    if out is not None:
        _write_study(out, f"flight_{case}", rep["results"], {"case": case, "setup": rep["setup"]})
    return rep


def _write_study(out: Path, name: str, results: dict, meta: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    series = {NAMES[f]: np.linalg.norm(r["err"][:, 0:3], axis=1) for f, r in results.items()
              if r.get("healthy")}
    t = next(r["t"] for r in results.values() if r.get("healthy"))
    _plots.plot_comparison(out / f"{name}_position.png", t, series, "position error [m]",
                           f"{name}: position error (simulated)")
    att = {NAMES[f]: np.degrees(np.linalg.norm(r["err"][:, 6:9], axis=1))
           for f, r in results.items() if r.get("healthy")}
    _plots.plot_comparison(out / f"{name}_attitude.png", t, att, "attitude error [deg]",
                           f"{name}: attitude error norm (simulated)")

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items() if k not in ("t", "err", "sigma")}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, np.generic):
            return v.item()
        return v

    summary = dict(meta=clean(meta), results=clean(results))
    nio.atomic_write(out / f"{name}.json", json.dumps(summary, indent=2, default=str) + "\n")
