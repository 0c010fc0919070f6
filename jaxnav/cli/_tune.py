"""``jaxnav tune CONFIG.yaml --params ... --out TUNED.yaml``: :func:`jaxnav.pipeline.tune_config`;
the tuned config and the JSON report are written only after the optimisation has finished."""

from __future__ import annotations

import argparse
import json

from .. import io as nio
from ..pipeline import parse_params, tune_config, write_tuned


def command(args: argparse.Namespace) -> int:
    names = parse_params(args.params)
    cfg = nio.load_config(args.config)
    tuned, report = tune_config(cfg, names, steps=args.steps, learning_rate=args.lr,
                                window=args.window, filter_name=args.filter)
    report = write_tuned(args.config, args.out, tuned, report, args.json)
    summary = {k: report[k] for k in ("tuned_config", "json", "params", "filter", "initial",
                                      "learned", "loss_initial", "loss_final", "seconds")}
    print(json.dumps(summary, indent=2))
    return 0
