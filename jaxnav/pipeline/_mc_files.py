"""Monte-Carlo results on disk: ``mc.npz`` (per-run metrics and record series), ``mc.json``
(setup, seeds, summary, run information) and PNG plots, each written atomically."""

from __future__ import annotations

import dataclasses
import io as _io
import json
import math
from pathlib import Path

import numpy as np

from .. import __version__
from ..io import atomic_write
from ..nav import McResult, McRuns, StudySetup, error_percentiles, summarise_mc
from ._plots import plot_mc_errors, plot_mc_nees

__all__ = ["save_mc", "load_mc"]


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def save_mc(res: McResult, out: str | Path, plots: bool = True) -> dict:
    """Write ``mc.npz`` (per-run metrics and record series, keys ``<filter>/<name>``; also the
    error percentiles over the runs, ``<filter>/percentiles_50_95/<group>``, and the median
    sigmas ``<filter>/median_sigma_<group>``),
    ``mc.json`` (the setup, the seeds, the summary, run information) and, with ``plots``,
    ``mc_errors.png`` (per filter, a column of median and 95th-percentile error norms with the
    median 3-sigma) and ``mc_nees.png`` (a panel per filter), each file atomically. Returns the summary."""
    out = Path(out)
    summary = summarise_mc(res)
    arrays = {"seeds": res.seeds, "t_record": res.t_record}
    for name in res.filters:
        for k, v in res.per_filter[name].arrays().items():
            arrays[f"{name}/{k}"] = np.asarray(v)
        for k, v in error_percentiles(res, name).items():  # (2, R): 50th and 95th percentiles
            key = f"{name}/median_{k}" if k.startswith("sigma_") else f"{name}/percentiles_50_95/{k}"
            arrays[key] = v
    buf = _io.BytesIO()
    np.savez_compressed(buf, **arrays)
    meta = dict(jaxnav=__version__, setup=dataclasses.asdict(res.setup), filters=list(res.filters),
                seeds=res.seeds.tolist(), summary=summary, info=res.info)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "mc.npz", buf.getvalue())
    atomic_write(out / "mc.json", json.dumps(_jsonable(meta), indent=2) + "\n")
    if plots:
        pct = {name: error_percentiles(res, name) for name in res.filters}
        plot_mc_errors(out / "mc_errors.png", res.t_record, pct,
                       title=f"{res.setup.scenario}: {len(res.seeds)} runs (simulated)")
        nees_t = {name: np.mean(res.per_filter[name].nees[res.per_filter[name].healthy], axis=0)
                  for name in res.filters if res.per_filter[name].healthy.any()}
        bands = {name: summary[name]["nees9"]["band95"] for name in nees_t}
        plot_mc_nees(out / "mc_nees.png", res.t_record, nees_t, bands,
                     title=f"{res.setup.scenario}: average NEES of the 9 navigation states")
    return summary


def load_mc(folder: str | Path) -> McResult:
    """Read back what :func:`save_mc` wrote."""
    folder = Path(folder)
    meta = json.loads((folder / "mc.json").read_text())
    setup_d = meta["setup"]
    setup = StudySetup(**{k: tuple(v) if isinstance(v, list) else v for k, v in setup_d.items()})
    with np.load(folder / "mc.npz") as z:
        per = {name: {k.split("/", 1)[1]: z[k] for k in z.files if k.startswith(name + "/")
                      and not k.split("/", 1)[1].startswith(("percentiles_", "median_"))}
               for name in meta["filters"]}
        seeds, t_rec = z["seeds"], z["t_record"]
    return McResult(setup=setup, seeds=seeds, filters=tuple(meta["filters"]), t_record=t_rec,
                    per_filter={name: McRuns.from_arrays(d) for name, d in per.items()},
                    info=meta["info"])
