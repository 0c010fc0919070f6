"""Learn noise parameters of a KF-GINS config from its own IMU and GNSS files (maximum
innovation likelihood, :func:`jaxnav.nav.tune_ins`) and write a config of the same schema with
the learned values: ``jaxnav tune CONFIG.yaml --params gnssstd,arw,... --out TUNED.yaml``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import io as nio
from ..nav import INS_PARAMS, build_steps, ins_values_to_kfgins, tune_ins
from ._problem import build_problem, imu_error_spec

__all__ = ["parse_params", "tune_config", "write_tuned", "DEFAULT_STEPS",
           "DEFAULT_LR", "DEFAULT_WINDOW"]

DEFAULT_STEPS = 30
DEFAULT_LR = 0.2
DEFAULT_WINDOW = 200.0


def parse_params(text: str) -> tuple[str, ...]:
    """``"gnssstd,arw"`` -> ``("gnssstd", "arw")``; ValueError naming unknown names."""
    names = tuple(dict.fromkeys(p.strip() for p in str(text).split(",") if p.strip()))
    if not names:
        raise ValueError(f"--params names no parameter; expected some of {', '.join(INS_PARAMS)}.")
    unknown = [n for n in names if n not in INS_PARAMS]
    if unknown:
        raise ValueError(f"unknown --params name(s) {', '.join(map(repr, unknown))}; expected some of "
                         f"{', '.join(INS_PARAMS)} (comma-separated).")
    return names


def tune_config(cfg: nio.NavConfig, params: tuple[str, ...], *, steps: int = DEFAULT_STEPS,
                learning_rate: float = DEFAULT_LR, window: float | None = DEFAULT_WINDOW,
                filter_name: str | None = None, progress: bool = True
                ) -> tuple[nio.NavConfig, dict]:
    """Learn ``params`` from ``cfg``'s data; returns the tuned config and a report (KF-GINS units).

    The likelihood is evaluated with ``filter_name`` (default: the config's filter) over the
    first ``window`` seconds after ``starttime`` (``None`` or <= 0: all data). ``gnssstd`` starts
    from the config's ``gnssstd`` or, without one, from the per-axis median of the GNSS file's
    std; when it is not learned and the config has none, the file's per-epoch std are used
    as they are.
    """
    problem = build_problem(cfg, filter_name=filter_name)  # initalign: as `jaxnav run`
    si = problem.si
    if problem.fixes is None:
        raise ValueError("tune needs GNSS fixes: the config has no gnsspath.")
    w = problem.window
    if window is not None and window > 0:
        keep = w.t <= si.starttime + window
        if keep.sum() < 2:
            raise ValueError(f"--window {window} s holds fewer than 2 IMU samples.")
        w = w.select(keep)
    fx = problem.fixes
    in_win = (fx.t > w.t[0] - w.dt[0]) & (fx.t <= w.t[-1])
    if int(in_win.sum()) < 3:
        raise ValueError(f"tune needs at least 3 GNSS fixes in the window; got {int(in_win.sum())}.")
    gnss_start = (np.asarray(si.gnssstd) if si.gnssstd is not None
                  else np.median(fx.std[in_win], axis=0))
    steps_nav = build_steps(w.t, w.dtheta, w.dvel, w.dt, fx.t, fx.pos, fx.std, ref=problem.init.pos,
                            noise_scale=w.noise_scale)
    filter_name = problem.filter_name
    use_rs = "gnssstd" not in params and si.gnssstd is None
    res = tune_ins(steps_nav, problem.x0, problem.P0, si.antlever, imu_error_spec(si), gnss_start,
                   params, problem.filt, use_step_rs=use_rs, n_steps=steps,
                   learning_rate=learning_rate, progress=progress)
    hist = np.asarray(res.loss_history)
    if not np.isfinite(hist[0]):
        raise FloatingPointError(f"the {filter_name} filter failed at the config's starting values; "
                                 "nothing written.")
    learned, initial = ins_values_to_kfgins(res.values), ins_values_to_kfgins(res.initial)
    noise = {k: learned[k] if k in params else getattr(cfg.imunoise, k) for k in
             ("arw", "vrw", "gbstd", "abstd", "gsstd", "asstd", "corrtime")}
    changes = dict(imunoise=nio.ImuNoise(**noise))
    if "gnssstd" in params:
        changes["gnssstd"] = tuple(learned["gnssstd"])
    tuned = cfg.replace(**changes)
    report = dict(
        params=list(params), filter=filter_name, steps=int(steps), learning_rate=float(learning_rate),
        window_s=float(w.t[-1] - w.t[0] + w.dt[0]), imu_samples=int(len(w)),
        fixes=int(in_win.sum()),
        units={k: INS_PARAMS[k][1] for k in params},
        initial={k: initial[k] for k in params}, learned={k: learned[k] for k in params},
        loss_history=[float(x) for x in hist], loss_initial=float(hist[0]),
        loss_final=float(hist[res.best_step]), best_step=int(res.best_step),
        loss_last=float(hist[-1]), rejected_steps=int(res.rejected), seconds=float(res.seconds))
    return tuned, report


def write_tuned(cfg_path: str | Path, out: str | Path, tuned: nio.NavConfig, report: dict,
                json_path: str | Path | None = None) -> dict:
    """Write the tuned config ``out`` (YAML) and the JSON report (default ``out`` with
    ``.json``), each atomically; returns the report with the paths added."""
    out = Path(out)
    jpath = Path(json_path) if json_path else out.with_suffix(".json")
    out.parent.mkdir(parents=True, exist_ok=True)
    jpath.parent.mkdir(parents=True, exist_ok=True)
    report = dict(config=str(Path(cfg_path).resolve()), tuned_config=str(out.resolve()), **report)
    nio.write_config(out, tuned)
    nio.atomic_write(jpath, json.dumps(report, indent=2) + "\n")
    report["json"] = str(jpath.resolve())
    return report
