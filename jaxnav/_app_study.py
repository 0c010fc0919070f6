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


def _mean_abs(res: dict, burn_in: float) -> dict:
    """Time-averaged error norms after the burn-in (the paper's Table 1 metric)."""
    e = res["err"][res["t"] >= burn_in]
    n = lambda x: float(np.mean(np.linalg.norm(x, axis=1)))  # noqa: E731
    return dict(position_m=n(e[:, 0:3]), velocity_mps=n(e[:, 3:6]),
                attitude_deg=float(np.degrees(n(e[:, 6:9]))))


def run_default(seed: int = 0) -> dict:
    """The embedded default: the paper's Sec. 4 inclined circle (simulated, 400 s, 1 Hz RTK) with
    the ACKF, for the paper's ADIS16405 numbers and for the same unit with its gyro turn-on bias
    calibrated; prints the accuracy table beside the paper's Table 1."""
    cases = {"adis16405": "paper's IMU", "adis16405-gyro-calibrated": "gyro calibrated"}
    out = {}
    for preset in cases:
        setup = StudySetup(preset=preset)
        res = run_study(setup, ("ackf",), seed=seed)["ackf"]
        if not res["healthy"]:
            raise FloatingPointError(f"the ACKF failed on the default scenario ({preset})")
        out[preset] = dict(mean_abs=_mean_abs(res, setup.burn_in), rmse=res["rmse"], nees9=res["nees9"])
    setup = StudySetup()
    print(f"jaxnav: ACKF on the SIMULATED inclined circle (paper Sec. 4), seed {seed}: "
          f"{setup.duration or 400:.0f} s, 50 Hz IMU, 1 Hz RTK. Time-averaged error norms after "
          f"{setup.burn_in:.0f} s (Table 1's metric); RMSE in brackets")
    print(f"{'':<15}" + "".join(f"{v:>22}" for v in cases.values()) + f"{'paper T1':>10}")
    paper = PAPER_TABLE1["ackf"]
    for i, (key, label) in enumerate((("position_m", "position [m]"), ("velocity_mps", "velocity [m/s]"),
                                      ("attitude_deg", "attitude [deg]"))):
        cells = "".join(f"{out[p]['mean_abs'][key]:>12.3f} [{out[p]['rmse'][key]:>7.3f}]" for p in cases)
        print(f"{label:<15}{cells}{paper[i]:>10.4f}")
    print(f"{'NEES9':<15}" + "".join(f"{out[p]['nees9']:>22.1f}" for p in cases) + f"{'':>10}")
    print("paper's IMU: ADIS16405 with its 3 deg/s and 50 mg turn-on biases; gyro calibrated: the "
          "gyro turn-on reduced to 0.05 deg/s. NEES9: time-average over the 9 navigation states "
          "(9 when consistent). One seed; Monte Carlo: `jaxnav reproduce table1`.")
    return out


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
