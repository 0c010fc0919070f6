"""Learn noise parameters of a KF-GINS config from its own IMU and GNSS files (maximum
innovation likelihood, :func:`jaxnav.nav.tune_ins`) and write a config of the same schema with
the learned values: ``jaxnav tune CONFIG.yaml --params gnssstd,arw,... --out TUNED.yaml``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import io as nio
from .._units import DEG_PER_SQRT_H, MPS_PER_SQRT_H
from ..nav import AID_OBSERVATION, INS_PARAMS, NavSteps, ins_values_to_kfgins, tune_ins
from ..nav._learn import SIGNED_PARAMS, OutagePlan
from ._problem import build_problem, imu_error_spec

__all__ = [
    "parse_params",
    "tune_config",
    "write_tuned",
    "DEFAULT_STEPS",
    "DEFAULT_LR",
    "DEFAULT_WINDOW",
    "DEFAULT_OBJECTIVE",
    "OBJECTIVES",
    "tuned_yaml_text",
]

DEFAULT_STEPS = 30  # L-BFGS iterations at most (it stops on convergence), or Adam steps
DEFAULT_LR = 0.2  # Adam only
DEFAULT_WINDOW = 100.0
DEFAULT_FILTER = "ekf"
DEFAULT_METHOD = "lbfgs"
HESSIAN_STEP = 5e-2  # log space: +-5% in each learned value (timeoffset: +-50 ms)
#: ``outage``: the likelihood of the first fix after artificial outages (dead reckoning);
#: ``onestep``: of every fix and aid update given the one before (one-step predictions).
OBJECTIVES = ("outage", "onestep")
DEFAULT_OBJECTIVE = "onestep"  # measured: docs/guide/walk-tuning.md
DEFAULT_OUTAGE_LEN = 20.0  # [s] when the config's outagelen is 0
DEFAULT_RECOVER = 10.0  # [s] fixes between two artificial outages
MIN_CURVATURE = 0.25  # jaxnav.learn.curvature_uncertainty's default


#: The config switch of each aid std parameter.
_AID_SWITCH = {"gnssvelstd": "gnssvel", "zuptstd": "zupt", "nhcstd": "nhc"}


def _aid_start(steps: NavSteps, params: tuple) -> dict:
    """Starting values of the aid std in ``params``: the per-axis median over the window's
    updates of the aid's per-step std (the configured value where it is constant); ValueError
    when the aid is off or has no update in the window."""
    names = [a.name for a in steps.aids]
    out = {}
    for k in params:
        if k not in AID_OBSERVATION:
            continue
        if AID_OBSERVATION[k] not in names:
            raise ValueError(
                f"--params {k}: the config's {_AID_SWITCH[k]} aid is off or was not "
                "planned; set it, or leave the name out."
            )
        a = steps.aids[names.index(AID_OBSERVATION[k])]
        has = np.asarray(a.has_z)
        if not has.any():
            raise ValueError(f"--params {k}: no {a.name} update in the window.")
        std = np.median(np.sqrt(np.diagonal(np.asarray(a.Rs)[has], axis1=1, axis2=2)), axis=0)
        out[k] = float(np.median(std)) if k == "zuptstd" else std
    return out


def parse_params(text: str) -> tuple[str, ...]:
    """``"gnssstd,arw"`` -> ``("gnssstd", "arw")``; ValueError naming unknown names."""
    names = tuple(dict.fromkeys(p.strip() for p in str(text).split(",") if p.strip()))
    if not names:
        raise ValueError(f"--params names no parameter; expected some of {', '.join(INS_PARAMS)}.")
    unknown = [n for n in names if n not in INS_PARAMS]
    if unknown:
        raise ValueError(
            f"unknown --params name(s) {', '.join(map(repr, unknown))}; expected some of "
            f"{', '.join(INS_PARAMS)} (comma-separated)."
        )
    return names


def _mean_nis(stats: dict | None, names: tuple) -> dict | None:
    if stats is None:
        return None
    return {
        n: (float(s / c) if c > 0 else None) for n, s, c in zip(names, stats["nis_sum"], stats["nis_count"])
    }


def _uncertainty(res, params, learned) -> dict:
    """Per learned name: the se of the log-value, the relative uncertainty ``exp(se) - 1`` and
    the 95% interval ``value * exp(+-1.96 se)`` (KF-GINS units), from the curvature at the
    optimum; ``None`` on an axis that is not identified (or for all without a usable Hessian)."""
    unc = res.uncertainty
    out = {}
    for k in params:
        if res.se_log is None:
            out[k] = dict(se_log=None, rel_se=None, ci95=None)
            continue
        se = np.atleast_1d(np.asarray(res.se_log[k], dtype=float))
        v = np.atleast_1d(np.asarray(learned[k], dtype=float))
        fl = lambda a: float(a) if np.isfinite(a) else None  # noqa: E731
        if k in SIGNED_PARAMS:  # learned as it is: se in its own unit
            out[k] = dict(se=fl(se[0]), ci95=[fl(v[0] - 1.96 * se[0]), fl(v[0] + 1.96 * se[0])])
            continue
        lo, hi = v * np.exp(-1.96 * se), v * np.exp(1.96 * se)
        scalar = k in ("corrtime", "zuptstd")
        one = (lambda a: fl(a[0])) if scalar else (lambda a: [fl(x) for x in a])
        out[k] = dict(
            se_log=one(se),
            rel_se=one(np.expm1(se)),
            ci95=[fl(lo[0]), fl(hi[0])] if scalar else [[fl(a), fl(b)] for a, b in zip(lo, hi)],
        )
    return dict(
        per_param=out,
        hessian_positive_definite=bool(unc["positive_definite"]),
        identified=unc["identified"],
        hessian_eigenvalues=unc["eigenvalues"],
        note=unc["note"],
        hessian_log=unc["hessian"],
        cov_log=unc["cov"],
        hessian_step_log=HESSIAN_STEP,
        min_curvature=0.25,
    )


def _axes(k, v) -> list:
    return [float(x) for x in np.atleast_1d(np.asarray(v, dtype=float))]


def _configured(cfg: nio.NavConfig, k: str, start):
    """The config's own value of parameter ``k`` (KF-GINS units, exactly as written), else the
    starting value (e.g. ``gnssstd`` from the file's std)."""
    if k == "timeoffset":
        return 0.0
    v = getattr(cfg.imunoise, k) if hasattr(cfg.imunoise, k) else getattr(cfg, k, None)
    if v is None:
        return start
    if k == "zuptstd":
        return float(v)
    return (
        [float(x) for x in np.broadcast_to(np.asarray(v, dtype=float), np.shape(start))]
        if np.ndim(start)
        else float(v)
    )


def _keep_unidentified(res, params, learned, initial) -> tuple[dict, list]:
    """The learned values with every axis that the curvature does not identify put back to its
    configured value, and one line per such axis saying which and why."""
    unc = res.uncertainty
    if unc is None:
        return learned, []
    ident = list(unc["identified"])
    H = np.asarray(unc["hessian"], dtype=float)
    # the Hessian's order: ravel_pytree of the trained dict, i.e. the names sorted
    first, i = {}, 0
    for k in sorted(params):
        first[k] = i
        i += len(_axes(k, learned[k]))
    out, lines = dict(learned), []
    for k in params:
        v, v0 = _axes(k, learned[k]), _axes(k, initial[k])
        for a in range(len(v)):
            i = first[k] + a
            if not ident[i]:
                axis = "" if len(v) == 1 else f"[{a}]"
                lines.append(
                    f"{k}{axis} not identified (curvature {H[i, i]:.3g} of the loss in "
                    f"{'s' if k in SIGNED_PARAMS else 'log'} space, below {MIN_CURVATURE:g}: the "
                    f"window does not determine it; the optimum wandered to {v[a]:.4g}): kept at "
                    f"the configured {v0[a]:.4g} {INS_PARAMS[k][1]}"
                )
                v[a] = v0[a]
        out[k] = v[0] if k in ("corrtime", "zuptstd", "timeoffset") else v
    return out, lines


def _static_bounds(problem, params, learned) -> tuple[dict, list]:
    """``arw``/``vrw`` raised to the white noise measured at rest where they came out below it
    (a lower bound: the filter cannot have less noise than the sensor shows standing still),
    with one line per axis raised. Only for a window the IMU rest test accepted."""
    al = problem.alignment
    if al is None or al.arw is None or al.rest is None:
        return learned, []
    out, lines = dict(learned), []
    for k, meas, unit in (
        ("arw", al.arw / DEG_PER_SQRT_H, "deg/sqrt(h)"),
        ("vrw", al.vrw / MPS_PER_SQRT_H, "m/s/sqrt(h)"),
    ):
        if k not in params:
            continue
        v = _axes(k, out[k])
        for a in range(3):
            if v[a] < meas[a]:
                lines.append(
                    f"{k}[{a}] learned {v[a]:.4g} is below the white noise measured at "
                    f"rest ({meas[a]:.4g} {unit}, {al.static_start:.2f}-"
                    f"{al.static_end:.2f} s): bounded below by it"
                )
                v[a] = float(meas[a])
        out[k] = v
    return out, lines


def tune_config(
    cfg: nio.NavConfig,
    params: tuple[str, ...],
    *,
    steps: int = DEFAULT_STEPS,
    learning_rate: float = DEFAULT_LR,
    window: float | None = DEFAULT_WINDOW,
    filter_name: str | None = DEFAULT_FILTER,
    method: str = DEFAULT_METHOD,
    progress: bool = True,
    objective: str = DEFAULT_OBJECTIVE,
    outage_len: float | None = None,
    outage_recover: float = DEFAULT_RECOVER,
    static_bound: bool = True,
) -> tuple[nio.NavConfig, dict]:
    """Learn ``params`` from ``cfg``'s data; returns the tuned config and a report (KF-GINS units).

    The likelihood is that of the model ``jaxnav run`` uses (the position fixes and the
    config's aids: GNSS velocity, ZUPT/ZARU, NHC, each with its configured std), evaluated
    with ``filter_name`` (default the EKF, whatever the config's filter: ``None`` takes the
    config's) over the steps of the first ``window`` seconds after ``starttime`` (``None`` or
    <= 0: all data). ``objective="onestep"`` (default): every fix and aid update given the
    steps before; ``"outage"`` scores dead reckoning: artificial GNSS outages of
    ``outage_len`` s (default the config's ``outagelen``, else 20 s) with ``outage_recover`` s
    of fixes between them, in two phases that cover the window, and the likelihood of the
    first fix after each (:func:`jaxnav.nav._learn.outage_sequences`); it needs a window that
    holds several outages. ``method="lbfgs"`` (default): L-BFGS-B on forward
    differences, stopping on convergence within ``steps`` iterations, then the curvature at the
    optimum gives each learned value's standard error; ``"adam"``: ``steps`` Adam steps of size
    ``learning_rate``. An axis the curvature does not identify keeps its configured value, and
    (``static_bound``) ``arw``/``vrw`` are not let below the white noise measured at rest; the
    report's ``kept`` and ``bounded`` say which. ``timeoffset`` (``imuformat: rtklib-csv``)
    learns a further IMU time offset, added to ``imutimeoffset``. ``gnssstd`` starts from the
    config's ``gnssstd`` or, without one, from the per-axis median of the GNSS file's std; when
    it is not learned and the config has none, the file's per-epoch std are used as they are.
    No innovation gate while tuning (``gnssgate``).
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"--objective must be one of {', '.join(OBJECTIVES)}; got {objective!r}.")
    if "timeoffset" in params and cfg.imuformat != "rtklib-csv":
        raise ValueError(
            "--params timeoffset learns a correction of imutimeoffset, which only "
            "`imuformat: rtklib-csv` applies; leave it out for KF-GINS text."
        )
    problem = build_problem(cfg, filter_name=filter_name)  # initalign: as `jaxnav run`
    si = problem.si
    if problem.fixes is None:
        raise ValueError("tune needs GNSS fixes: the config has no gnsspath.")
    nav_steps = problem.steps
    if window is not None and window > 0:
        nav_steps = nav_steps.until(si.starttime + window)
        if int(np.sum(np.asarray(nav_steps.is_imu))) < 2:
            raise ValueError(f"--window {window} s holds fewer than 2 IMU samples.")
    n_fix = int(np.sum(np.asarray(nav_steps.has_z)))
    if n_fix < 3:
        raise ValueError(f"tune needs at least 3 GNSS fixes in the window; got {n_fix}.")
    fx = problem.fixes
    t_steps = np.asarray(nav_steps.t)
    in_win = (fx.t > si.starttime - 1e-6) & (fx.t <= t_steps[-1] + 1e-6)
    gnss_start = np.asarray(si.gnssstd) if si.gnssstd is not None else np.median(fx.std[in_win], axis=0)
    filter_name = problem.filter_name
    use_rs = "gnssstd" not in params and si.gnssstd is None
    observations = tuple(problem.model.observations[1:])  # the aids, as steps.aids
    aid_std = _aid_start(nav_steps, params)
    plan = None
    if objective == "outage":
        length = outage_len if outage_len else (si.outagelen if si.outagelen > 0 else DEFAULT_OUTAGE_LEN)
        plan = OutagePlan(length=float(length), recover=float(outage_recover))
    res = tune_ins(
        nav_steps,
        problem.x0,
        problem.P0,
        si.antlever,
        imu_error_spec(si),
        gnss_start,
        params,
        problem.filt,
        use_step_rs=use_rs,
        n_steps=steps,
        learning_rate=learning_rate,
        progress=progress,
        observations=observations,
        aid_std=aid_std,
        method=method,
        hessian_step=HESSIAN_STEP,
        outages=plan,
    )
    hist = np.asarray(res.loss_history)
    if not np.isfinite(hist[0]):
        raise FloatingPointError(
            f"the {filter_name} filter failed at the config's starting values; nothing written."
        )
    optimum, initial = ins_values_to_kfgins(res.values), ins_values_to_kfgins(res.initial)
    configured = {k: _configured(cfg, k, initial[k]) for k in params}
    learned, kept = (
        _keep_unidentified(res, params, optimum, configured) if method == "lbfgs" else (optimum, [])
    )
    learned, bounded = _static_bounds(problem, params, learned) if static_bound else (learned, [])
    noise = {
        k: learned[k] if k in params else getattr(cfg.imunoise, k)
        for k in ("arw", "vrw", "gbstd", "abstd", "gsstd", "asstd", "corrtime")
    }
    changes = dict(imunoise=nio.ImuNoise(**noise))
    changed_keys = [f"imunoise.{k}" for k in params if k in noise]
    if "gnssstd" in params:
        changes["gnssstd"] = tuple(learned["gnssstd"])
        changed_keys.append("gnssstd")
    for k in aid_std:  # zuptstd: one value for the three axes, as the config key
        changes[k] = learned[k] if k == "zuptstd" else tuple(learned[k])
        changed_keys.append(k)
    if "timeoffset" in params:
        changes["imutimeoffset"] = float(cfg.imutimeoffset) + float(learned["timeoffset"])
        changed_keys.append("imutimeoffset")
    tuned = cfg.replace(**changes)
    obs_names = ("position",) + tuple(a.name for a in nav_steps.aids)
    updates = {
        n: int(np.sum(np.asarray(h)))
        for n, h in zip(obs_names, (nav_steps.has_z, *(a.has_z for a in nav_steps.aids)))
    }
    win = dict(
        start_sow=float(si.starttime),
        end_sow=float(t_steps[-1]),
        length_s=float(t_steps[-1] - si.starttime),
        fixes=n_fix,
        updates=updates,
        requested_s=None if window is None or window <= 0 else float(window),
    )
    if plan is not None:
        t0, t1 = float(t_steps[0]), float(t_steps[-1])
        win["outages"] = [list(w) for ph in range(plan.phases) for w in plan.windows(t0, t1, ph)]
    report = dict(
        params=list(params),
        filter=filter_name,
        method=method,
        objective=objective,
        likelihood=(
            f"{filter_name} innovation likelihood of the position fixes and the aids "
            f"({', '.join(obs_names[1:]) or 'none'})"
            if plan is None
            else f"{filter_name} likelihood of the first position fix after each artificial "
            f"{plan.length:g} s GNSS outage ({plan.recover:g} s of fixes between, "
            f"{plan.phases} phases; aids other than GNSS velocity kept in the outages)"
        ),
        window=win,
        window_s=win["length_s"],
        filter_steps=int(len(t_steps)),
        imu_samples=int(np.sum(np.asarray(nav_steps.is_imu))),
        fixes=n_fix,
        updates=updates,
        units={k: INS_PARAMS[k][1] for k in params},
        initial={k: initial[k] for k in params},
        optimum={k: optimum[k] for k in params},
        learned={k: learned[k] for k in params},
        kept=kept,
        bounded=bounded,
        changed_keys=changed_keys,
        loss_history=[float(x) for x in hist],
        loss_initial=float(hist[0]),
    )
    if "timeoffset" in params:
        report["imutimeoffset"] = dict(
            configured=float(cfg.imutimeoffset), tuned=float(changes["imutimeoffset"])
        )
    if method == "lbfgs":
        report.update(
            loss_final=float(res.stats_final["loss"]),
            iterations=int(res.iterations),
            evaluations=int(res.evaluations),
            points_per_evaluation=int(sum(np.size(res.values[k]) for k in params) + 1),
            converged=bool(res.converged),
            message=res.message,
            at_bound=list(res.at_bound),
            compiles=int(res.compiles),
            nis_mean_initial=_mean_nis(res.stats_initial, obs_names),
            nis_mean_final=_mean_nis(res.stats_final, obs_names),
            uncertainty=_uncertainty(res, params, optimum),
        )
    else:
        report.update(
            steps=int(steps),
            learning_rate=float(learning_rate),
            loss_final=float(hist[res.best_step]),
            best_step=int(res.best_step),
            loss_last=float(hist[-1]),
            rejected_steps=int(res.rejected),
        )
    report["seconds"] = float(res.seconds)
    return tuned, report


_PATH_KEYS = ("imupath", "imutag", "gnsspath")


def _round(v) -> float:
    """``v`` as a plain float (written in its shortest round-trip form)."""
    return float(v)


def _flow(values) -> object:
    from ruamel.yaml.comments import CommentedSeq

    seq = CommentedSeq([_round(v) for v in values])
    seq.fa.set_flow_style()
    return seq


def _set(node, key, value, comment: str | None = None) -> None:
    """``node[key] = value`` keeping the key's place and its comments; a new key gets
    ``comment``."""
    new = key not in node
    node[key] = _flow(value) if isinstance(value, (list, tuple)) else value
    if new and comment:
        node.yaml_add_eol_comment(comment, key)


def tuned_yaml_text(cfg_path: str | Path, tuned: nio.NavConfig, report: dict, out: str | Path) -> str:
    """The user's config file with only the learned keys changed (comments, order and every
    other key kept: a ruamel.yaml round trip), and ``outputpath`` set to the source's plus
    ``_tuned`` so the tuned run does not overwrite the untuned outputs. Relative data paths are
    made absolute when ``out`` is in another folder than the source."""
    import io as _io

    from ruamel.yaml import YAML

    src = Path(cfg_path)
    yaml = YAML()  # round trip
    yaml.preserve_quotes = True
    doc = yaml.load(src.read_text())
    same = Path(out).resolve().parent == src.resolve().parent
    note = f"jaxnav tune ({report.get('objective')}, {report.get('window', {}).get('fixes')} fixes)"
    for key in report["changed_keys"]:
        if key.startswith("imunoise."):
            k = key.split(".", 1)[1]
            if "imunoise" not in doc:
                doc["imunoise"] = {}
            v = getattr(tuned.imunoise, k)
            _set(doc["imunoise"], k, list(v) if isinstance(v, (list, tuple)) else _round(v), note)
        else:
            v = getattr(tuned, key)
            _set(doc, key, list(v) if isinstance(v, (list, tuple)) else _round(v), note)
    if not same:
        for key in _PATH_KEYS:
            if key in doc and doc[key] is not None and not Path(str(doc[key])).is_absolute():
                doc[key] = str(getattr(tuned, key))
    base = str(doc.get("outputpath", "output"))
    if not same and not Path(base).is_absolute():
        base = str(tuned.outputpath)
    _set(
        doc,
        "outputpath",
        base.rstrip("/") + "_tuned",
        "jaxnav tune: the tuned run writes here, not over the untuned outputs",
    )
    buf = _io.StringIO()
    yaml.dump(doc, buf)
    return buf.getvalue()


def write_tuned(
    cfg_path: str | Path,
    out: str | Path,
    tuned: nio.NavConfig,
    report: dict,
    json_path: str | Path | None = None,
) -> dict:
    """Write the tuned config ``out`` (:func:`tuned_yaml_text`: the user's file with the
    learned keys changed) and the JSON report (default ``out`` with ``.json``), each
    atomically; returns the report with the paths added."""
    out = Path(out)
    jpath = Path(json_path) if json_path else out.with_suffix(".json")
    out.parent.mkdir(parents=True, exist_ok=True)
    jpath.parent.mkdir(parents=True, exist_ok=True)
    report = dict(config=str(Path(cfg_path).resolve()), tuned_config=str(out.resolve()), **report)
    text = tuned_yaml_text(cfg_path, tuned, report, out)
    nio.atomic_write(out, text)
    check = nio.load_config(out)  # the written file must load, with the learned values
    report["tuned_outputpath"] = str(check.outputpath)
    nio.atomic_write(jpath, json.dumps(report, indent=2) + "\n")
    report["json"] = str(jpath.resolve())
    return report
