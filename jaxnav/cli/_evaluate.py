"""``jaxnav evaluate CONFIG.yaml``: :func:`jaxnav.pipeline.evaluate`, printed and written as JSON."""

from __future__ import annotations

import argparse
import json

from .. import io as nio
from ..pipeline import evaluate


def command(args: argparse.Namespace) -> int:
    res = evaluate(nio.load_config(args.config), args.nav).to_json()
    text = json.dumps(res, indent=2) + "\n"
    if args.out is not None:
        nio.atomic_write(args.out, text)
    print(text, end="")
    return 0
