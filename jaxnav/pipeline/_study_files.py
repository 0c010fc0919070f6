"""A single-seed study on disk (``jaxnav reproduce flight --out``): JSON and comparison plots."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ..filters import display_name
from ..ins import TANGENT
from ..io import atomic_write
from ..nav import FlightResult
from ._plots import plot_comparison

__all__ = ["save_flight"]


def save_flight(out: str | Path, res: FlightResult) -> None:
    """Write ``flight_<case>.json`` (setup and per-filter RMSE/NEES) and the position and
    attitude error plots into ``out``."""
    out = Path(out)
    name = f"flight_{res.case}"
    out.mkdir(parents=True, exist_ok=True)
    ok = {f: r for f, r in res.results.items() if r.healthy}
    if ok:
        t = next(iter(ok.values())).t
        pos = {display_name(f): np.linalg.norm(r.err[:, TANGENT.pos], axis=1) for f, r in ok.items()}
        plot_comparison(
            out / f"{name}_position.png", t, pos, "position error [m]", f"{name}: position error (simulated)"
        )
        att = {
            display_name(f): np.degrees(np.linalg.norm(r.err[:, TANGENT.att], axis=1)) for f, r in ok.items()
        }
        plot_comparison(
            out / f"{name}_attitude.png",
            t,
            att,
            "attitude error [deg]",
            f"{name}: attitude error norm (simulated)",
        )
    results = {
        f: dict(healthy=r.healthy, rmse=r.rmse, nees9=r.nees9, nees9_95=r.nees9_95)
        for f, r in res.results.items()
    }
    meta = dict(case=res.case, setup=dataclasses.asdict(res.setup))
    summary = dict(meta=meta, results=results)
    atomic_write(out / f"{name}.json", json.dumps(summary, indent=2, default=str) + "\n")
