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
from ..nav import McResult, McRuns, StudySetup, SweepResult, error_percentiles, summarise_mc
from ._plots import plot_mc_errors, plot_mc_nees, plot_sweep

__all__ = ["save_mc", "load_mc", "save_sweep", "SWEEP_METRICS"]

#: The sweep plots: (summary key, axis label, file name).
SWEEP_METRICS = (
    ("position_m", "position RMSE [m]", "sweep_position.png"),
    ("attitude_deg", "attitude RMSE [deg]", "sweep_attitude.png"),
    ("yaw_deg", "yaw RMSE [deg]", "sweep_yaw.png"),
)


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
    meta = dict(
        jaxnav=__version__,
        setup=dataclasses.asdict(res.setup),
        filters=list(res.filters),
        seeds=res.seeds.tolist(),
        summary=summary,
        info=res.info,
    )
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "mc.npz", buf.getvalue())
    atomic_write(out / "mc.json", json.dumps(_jsonable(meta), indent=2) + "\n")
    if plots:
        pct = {name: error_percentiles(res, name) for name in res.filters}
        plot_mc_errors(
            out / "mc_errors.png",
            res.t_record,
            pct,
            title=f"{res.setup.scenario}: {len(res.seeds)} runs (simulated)",
        )
        nees_t = {
            name: np.mean(res.per_filter[name].nees[res.per_filter[name].healthy], axis=0)
            for name in res.filters
            if res.per_filter[name].healthy.any()
        }
        bands = {name: summary[name]["nees9"]["band95"] for name in nees_t}
        plot_mc_nees(
            out / "mc_nees.png",
            res.t_record,
            nees_t,
            bands,
            title=f"{res.setup.scenario}: average NEES of the 9 navigation states",
        )
    return summary


def load_mc(folder: str | Path) -> McResult:
    """Read back what :func:`save_mc` wrote."""
    folder = Path(folder)
    meta = json.loads((folder / "mc.json").read_text())
    setup_d = meta["setup"]
    setup = StudySetup(**{k: tuple(v) if isinstance(v, list) else v for k, v in setup_d.items()})
    with np.load(folder / "mc.npz") as z:
        per = {
            name: {
                k.split("/", 1)[1]: z[k]
                for k in z.files
                if k.startswith(name + "/") and not k.split("/", 1)[1].startswith(("percentiles_", "median_"))
            }
            for name in meta["filters"]
        }
        seeds, t_rec = z["seeds"], z["t_record"]
    return McResult(
        setup=setup,
        seeds=seeds,
        filters=tuple(meta["filters"]),
        t_record=t_rec,
        per_filter={name: McRuns.from_arrays(d) for name, d in per.items()},
        info=meta["info"],
    )


def save_sweep(res: SweepResult, out: str | Path, plots: bool = True) -> list[dict]:
    """Write a sweep: ``point_<i>/`` with each point's :func:`save_mc` files (without plots),
    ``sweep.json`` (keys, grid, per-point setups and summaries) and, with ``plots``, the RMSE of
    position, attitude and yaw (mean and 95% interval over the runs, one line per filter)
    against the first swept key, and the average NEES, as PNGs. Every point's files are written
    before ``sweep.json``, which is written last. Returns the per-point summaries."""
    out = Path(out)
    summaries = []
    for i, r in enumerate(res.results):
        summaries.append(save_mc(r, out / f"point_{i:03d}", plots=False))
    meta = dict(
        jaxnav=__version__,
        keys=list(res.keys),
        grid=res.grid.tolist(),
        filters=list(res.results[0].filters),
        seeds=res.results[0].seeds.tolist(),
        setups=[dataclasses.asdict(r.setup) for r in res.results],
        summaries=summaries,
        info=res.info,
    )
    if plots:
        _sweep_plots(res, summaries, out)
    atomic_write(out / "sweep.json", json.dumps(_jsonable(meta), indent=2) + "\n")
    return summaries


def _sweep_plots(res: SweepResult, summaries: list[dict], out: Path) -> None:
    key = res.keys[0]
    others = res.grid[:, 1:]
    # One figure per combination of the other keys (the first key on the x axis).
    combos = sorted({tuple(row) for row in others}) if others.shape[1] else [()]
    for j, combo in enumerate(combos):
        sel = [i for i in range(len(res.grid)) if tuple(others[i]) == combo]
        x = res.grid[sel, 0]
        tag = "" if not combo else "_" + "_".join(f"{k}{v:g}" for k, v in zip(res.keys[1:], combo))
        where = "" if not combo else " (" + ", ".join(f"{k}={v:g}" for k, v in zip(res.keys[1:], combo)) + ")"
        runs = len(res.results[0].seeds)
        for metric, label, fname in SWEEP_METRICS:
            series = {}
            for name in res.results[0].filters:
                m = np.array([summaries[i][name][metric]["mean"] for i in sel], dtype=float)
                h = np.array([summaries[i][name][metric]["ci95"] for i in sel], dtype=float)
                series[name] = (m, m - h, m + h)
            plot_sweep(
                out / fname.replace(".png", f"{tag}.png"),
                x,
                series,
                key,
                label,
                title=f"{res.results[0].setup.scenario}: {runs} runs per point{where}",
            )
        series = {}
        for name in res.results[0].filters:
            m = np.array([summaries[i][name].get("nees9", {}).get("mean", np.nan) for i in sel])
            series[name] = (m, m, m)
        plot_sweep(
            out / f"sweep_nees{tag}.png",
            x,
            series,
            key,
            "average NEES (9 states; 9 if consistent)",
            title=f"{res.results[0].setup.scenario}: {runs} runs per point{where}",
            log_y=True,
        )
