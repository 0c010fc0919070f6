"""``jaxnav tune CONFIG.yaml --params ... --out TUNED.yaml``: :func:`jaxnav.pipeline.tune_config`;
the tuned config and the JSON report are written only after the optimisation has finished."""

from __future__ import annotations

import argparse
import json
import sys

from .. import io as nio
from ..pipeline import parse_params, tune_config, write_tuned

_SUMMARY = (
    "tuned_config",
    "json",
    "params",
    "filter",
    "method",
    "objective",
    "window",
    "window_s",
    "iterations",
    "kept",
    "bounded",
    "imutimeoffset",
    "evaluations",
    "converged",
    "initial",
    "learned",
    "uncertainty",
    "loss_initial",
    "loss_final",
    "nis_mean_initial",
    "nis_mean_final",
    "seconds",
)


def _say(text: str) -> None:
    print(f"jaxnav tune: {text}", file=sys.stderr)


def command(args: argparse.Namespace) -> int:
    names = parse_params(args.params)
    cfg = nio.load_config(args.config)
    tuned, report = tune_config(
        cfg,
        names,
        steps=args.steps,
        learning_rate=args.lr,
        window=args.window,
        filter_name=args.filter,
        method=args.method,
        objective=args.objective,
        outage_len=args.outage_len,
        outage_recover=args.outage_recover,
        static_bound=not args.no_static_bound,
    )
    report = write_tuned(args.config, args.out, tuned, report, args.json)
    w = report["window"]
    aids = ", ".join(f"{n} {c}" for n, c in w["updates"].items() if n != "position")
    _say(
        f"window {w['start_sow']:.3f}-{w['end_sow']:.3f} s (GPS seconds of week, "
        f"{w['length_s']:.1f} s): {w['fixes']} fixes"
        + (f", aid updates: {aids}" if aids else "")
        + (
            f"; {len(w['outages'])} artificial {args.outage_len or 'outagelen'} s outages "
            f"({report['objective']} objective)"
            if "outages" in w
            else f" ({report['objective']} objective)"
        )
    )
    for line in report["kept"]:
        _say(f"warning: {line}")
    for line in report["bounded"]:
        _say(f"note: {line}")
    if "imutimeoffset" in report:
        se = (report.get("uncertainty") or {}).get("per_param", {}).get("timeoffset", {}).get("se")
        o = report["imutimeoffset"]
        _say(
            f"time offset: {o['tuned'] - o['configured']:+.4f} s"
            + (f" (standard error {se:.4f} s)" if se is not None else " (no standard error)")
            + f"; imutimeoffset {o['configured']:g} -> {o['tuned']:.4f} s"
        )
    _say(
        f"wrote {report['tuned_config']} (changed: {', '.join(report['changed_keys'])}; "
        f"outputpath {report['tuned_outputpath']})"
    )
    summary = {k: report[k] for k in _SUMMARY if k in report}
    if "uncertainty" in summary:  # the per-parameter part; the Hessian stays in the JSON file
        u = summary["uncertainty"]
        summary["uncertainty"] = dict(
            per_param=u["per_param"], hessian_positive_definite=u["hessian_positive_definite"], note=u["note"]
        )
    print(json.dumps(summary, indent=2))
    return 0
