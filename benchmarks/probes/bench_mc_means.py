"""Effect of the INS manifold's default means on a Monte-Carlo study, and their speed.

What is measured
    The same study (``run_mc(StudySetup(), ("ackf",), runs=N)``, the paper's inclined circle,
    400 s, the same seeds) twice in one process: with jaxnav's default means
    (``InsSpace()``: chart position mean, one Newton step for the quaternion mean) and with the
    paper's literal forms (``InsSpace(position_mean="ecef", quat_mean="iterative")``: Eq. 29
    and 3 fixed-point iterations). Reported per metric (RMSE of position, velocity, attitude
    and yaw; NEES; NIS): the two means over the runs, their difference, and that difference as a
    fraction of the 95% Monte-Carlo interval's half-width; the largest per-run relative
    difference; and the wall time of each study (compile included; the first study also pays
    the truth simulation, so the order alternates with ``--order``).

How to run
    python benchmarks/probes/bench_mc_means.py                 # 64 runs (a few minutes)
    python benchmarks/probes/bench_mc_means.py --runs 16 --duration 100 --out /tmp/means.json
    JSON goes to benchmarks/results/bench_mc_means.json unless --out is given.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # benchmarks/: _ab.py, _machine.py

import argparse
import datetime
import os
import time
from pathlib import Path

import jax

jax.config.update("jax_num_cpu_devices", 4)

import numpy as np  # noqa: E402
from _machine import cpu_model, write_results  # noqa: E402

import jaxnav  # noqa: E402, F401
from jaxnav import ins  # noqa: E402
from jaxnav.ins import _model as ins_model_module  # noqa: E402
from jaxnav.nav import StudySetup, _mc, run_mc, summarise_mc  # noqa: E402

RESULTS = Path(__file__).resolve().parents[1] / "results" / "bench_mc_means.json"
FORMS = {"default": {}, "paper": dict(position_mean="ecef", quat_mean="iterative")}


def study(form: str, setup: StudySetup, runs: int):
    """The study with the INS model built on ``InsSpace(**FORMS[form])``."""
    original = ins_model_module.InsSpace
    ins_model_module.InsSpace = lambda: ins.InsSpace(**FORMS[form])
    _mc._problem.cache_clear()
    _mc._compiled.cache_clear()
    try:
        t0 = time.perf_counter()
        res = run_mc(setup, ("ackf",), runs=runs, seed=0, progress=False)
        return res, time.perf_counter() - t0
    finally:
        ins_model_module.InsSpace = original
        _mc._problem.cache_clear()
        _mc._compiled.cache_clear()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--duration", type=float, default=400.0)
    ap.add_argument("--order", default="paper,default", help="which study runs first")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    setup = StudySetup(duration=args.duration)
    out = dict(
        date=datetime.datetime.now().isoformat(timespec="seconds"),
        machine=cpu_model(),
        load_average=[round(x, 2) for x in os.getloadavg()],
        jax=jax.__version__,
        devices=[str(d) for d in jax.devices()],
        runs=args.runs,
        duration_s=args.duration,
        forms=FORMS,
        wall_s={},
        metrics={},
    )
    res = {}
    for form in args.order.split(","):
        res[form], out["wall_s"][form] = study(form, setup, args.runs)
        print(f"{form}: {out['wall_s'][form]:.1f} s")
    s_def, s_pap = summarise_mc(res["default"])["ackf"], summarise_mc(res["paper"])["ackf"]
    r_def, r_pap = res["default"].rmse("ackf"), res["paper"].rmse("ackf")
    for key in ("position_m", "velocity_mps", "attitude_deg", "yaw_deg"):
        a, b = s_def[key], s_pap[key]
        rel = np.abs(r_def[key] - r_pap[key]) / np.abs(r_pap[key])
        out["metrics"][key] = dict(
            default=a["mean"],
            paper=b["mean"],
            diff=a["mean"] - b["mean"],
            ci95_half=b["ci95"],
            diff_over_ci=(a["mean"] - b["mean"]) / b["ci95"],
            max_run_rel_diff=float(np.nanmax(rel)),
        )
    for key in ("nees9", "nis3"):
        out["metrics"][key] = dict(
            default=s_def[key]["mean"], paper=s_pap[key]["mean"], diff=s_def[key]["mean"] - s_pap[key]["mean"]
        )
    out["diverged"] = dict(default=s_def["diverged"], paper=s_pap["diverged"])
    write_results(args.out, out, out["metrics"])


if __name__ == "__main__":
    main()
