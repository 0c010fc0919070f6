"""``jaxnav evaluate CONFIG.yaml``: :func:`jaxnav.pipeline.evaluate`, printed and written as JSON;
exit status 3 when the evaluation's self-checks (sigmas against the errors) fail."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .. import io as nio
from ..pipeline import evaluate, plot_evaluation

#: Exit status when the report was written but a self-check failed (as ``jaxnav run``).
EXIT_CHECK_FAILED = 3


def _sigma_line(ev) -> str | None:
    """One line on the terminal: error / sigma at the held-back fixes, per group."""
    if ev.sigma is None:
        return None
    parts = []
    for group, label in (
        ("aided_settled", "aided"),
        ("outage", "in outages"),
        ("outage_end", "at outage ends"),
    ):
        st = ev.sigma.get(group, {}).get("horizontal")
        if st and st["n"]:
            parts.append(
                f"{label} median {st['median']:.2f}, {st['inside_3sigma']:.0%} inside "
                f"3 sigma ({st['n']} fixes)"
            )
    end = ev.sigma.get("outage_end")
    if end is not None:
        lo, hi = end["nees_95"]
        parts.append(f"outage-end NEES {end['nees_mean']:.2f} (95% band {lo:.2f}-{hi:.2f})")
    return (
        (
            "horizontal error / 1-sigma: " + "; ".join(parts) + " (honest: median about "
            "0.7-0.8, 99.7% inside 3 sigma)"
        )
        if parts
        else None
    )


def command(args: argparse.Namespace) -> int:
    cfg = nio.load_config(args.config)
    ev = evaluate(cfg, args.nav)
    res = ev.to_json()
    plot = None
    if not args.no_plot:
        nav = Path(ev.nav)
        plot = args.plot if args.plot is not None else nav.with_name(f"{nav.stem}_evaluation.png")
        res["plot"] = str(plot)
    text = json.dumps(res, indent=2) + "\n"
    if plot is not None:
        plot_evaluation(ev, cfg, plot)
    if args.out is not None:
        nio.atomic_write(args.out, text)
    print(text, end="")
    line = _sigma_line(ev)
    if line is not None:
        print(f"jaxnav evaluate: {line}", file=sys.stderr)
    if ev.failed:
        lines = [
            "",
            "=" * 78,
            "WARNING: the evaluation's own checks say the solution's sigmas do not describe its error:",
        ]
        lines += [f"  - {c.name}: {c.message}" for c in ev.failed]
        lines += [f"exit status {EXIT_CHECK_FAILED}.", "=" * 78]
        print("\n".join(lines), file=sys.stderr)
        return EXIT_CHECK_FAILED
    return 0
