"""``jaxnav simulate SCENARIO --out DIR``: :func:`jaxnav.pipeline.simulate_to_files`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..pipeline import simulate_to_files


def command(args: argparse.Namespace) -> int:
    summary = simulate_to_files(
        args.scenario,
        Path(args.out),
        seed=args.seed,
        imu_rate=args.imu_rate,
        gnss_rate=args.gnss_rate,
        preset=args.imu,
        duration=args.duration,
        motion_semantics=getattr(args, "motion_semantics", "jaxnav"),
    )
    print(json.dumps(summary, indent=2))
    print(f"wrote imu.txt, gnss.txt, truth.nav, truth_imuerror.txt, config.yaml in {args.out}")
    return 0
