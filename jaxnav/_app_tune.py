"""``jaxnav tune CONFIG.yaml --params gnssstd,arw,... --out TUNED.yaml``: learn noise parameters
of a KF-GINS config from its own IMU and GNSS files (maximum innovation likelihood,
:mod:`jaxnav.learn`) and write a config of the same schema with the learned values."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import io as nio
from ._app_files import initial_state, load_imu_window
from ._app_nav import load_fixes, spec_from_config
from .learn import INS_PARAMS, ins_values_to_kfgins, tune_ins
from .nav import build_steps, initial_cov, limit_attitude_spread, make_filter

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
    from ._app_data import resolve_config

    si = resolve_config(cfg).si()  # initalign: the initial state from the data, as `jaxnav run`
    if si.gnsspath is None:
        raise ValueError("tune needs GNSS fixes: the config has no gnsspath.")
    t, dth, dv, dt = load_imu_window(si)
    if window is not None and window > 0:
        keep = t <= si.starttime + window
        if keep.sum() < 2:
            raise ValueError(f"--window {window} s holds fewer than 2 IMU samples.")
        t, dth, dv, dt = t[keep], dth[keep], dv[keep], dt[keep]
    t_fix, pos_fix, std_fix, _ = load_fixes(si)
    in_win = (t_fix > t[0] - dt[0]) & (t_fix <= t[-1])
    if int(in_win.sum()) < 3:
        raise ValueError(f"tune needs at least 3 GNSS fixes in the window; got {int(in_win.sum())}.")
    gnss_start = (np.asarray(si.gnssstd) if si.gnssstd is not None
                  else np.median(std_fix[in_win], axis=0))
    steps_nav = build_steps(t, dth, dv, dt, t_fix, pos_fix, std_fix, ref=si.initpos)
    P0 = initial_cov(si.initposstd, si.initvelstd, si.initattstd, si.initbgstd, si.initbastd,
                     si.initsgstd, si.initsastd)
    filter_name = filter_name or cfg.filter
    filt = make_filter(filter_name)
    P0, _ = limit_attitude_spread(filt, P0)  # as `jaxnav run` does (sigma points inside the chart)
    use_rs = "gnssstd" not in params and si.gnssstd is None
    res = tune_ins(steps_nav, initial_state(si), P0, si.antlever, spec_from_config(si), gnss_start,
                   params, filt, use_step_rs=use_rs, n_steps=steps,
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
        window_s=float(t[-1] - t[0] + dt[0]), imu_samples=int(len(t)), fixes=int(in_win.sum()),
        units={k: INS_PARAMS[k][1] for k in params},
        initial={k: initial[k] for k in params}, learned={k: learned[k] for k in params},
        loss_history=[float(x) for x in hist], loss_initial=float(hist[0]),
        loss_final=float(hist[res.best_step]), best_step=int(res.best_step),
        loss_last=float(hist[-1]), rejected_steps=int(res.rejected), seconds=float(res.seconds))
    return tuned, report


def cmd_tune(config: str, params: str, out: str, *, steps: int = DEFAULT_STEPS,
             learning_rate: float = DEFAULT_LR, window: float | None = DEFAULT_WINDOW,
             filter_name: str | None = None, json_path: str | None = None,
             progress: bool = True) -> dict:
    """The CLI command: writes ``out`` (YAML) and the JSON report (default ``out`` with
    ``.json``), each atomically, only after the optimisation has finished."""
    names = parse_params(params)
    cfg = nio.load_config(config)
    tuned, report = tune_config(cfg, names, steps=steps, learning_rate=learning_rate, window=window,
                                filter_name=filter_name, progress=progress)
    out = Path(out)
    jpath = Path(json_path) if json_path else out.with_suffix(".json")
    out.parent.mkdir(parents=True, exist_ok=True)
    jpath.parent.mkdir(parents=True, exist_ok=True)
    report = dict(config=str(Path(config).resolve()), tuned_config=str(out.resolve()), **report)
    nio.write_config(out, tuned)
    nio.atomic_write(jpath, json.dumps(report, indent=2) + "\n")
    report["json"] = str(jpath.resolve())
    return report
