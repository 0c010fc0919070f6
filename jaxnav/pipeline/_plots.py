"""PNG plots of navigation results (matplotlib, Agg backend), written atomically."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from ..filters import REGISTRY


def _save(fig, path: Path) -> Path:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return path


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _label(name: str) -> str:
    """A registered filter's display name (``ackf`` -> ``ACKF``); any other label unchanged."""
    return REGISTRY[name].display if name in REGISTRY else name


def _spans(t, windows):
    """Boolean mask of ``t`` inside any ``(start, end)`` of ``windows``."""
    inside = np.zeros(len(t), dtype=bool)
    for a, b in windows:
        inside |= (t >= a) & (t <= b)
    return inside


def plot_trajectory(path, north, east, fix_north=None, fix_east=None, title="trajectory",
                    rejected=None, t=None, outages=(), standstill=(), smoothed=None):
    """Horizontal trajectory in metres about the chart origin, with the fixes the filter used;
    ``rejected = (north, east)`` marks the fixes the gate refused. With the solution's times
    ``t``: the stretches inside ``outages`` (``(start, end)`` s: no fixes, the INS coasts) are
    drawn in red, and the positions during ``standstill`` intervals are marked;
    ``smoothed = (north, east)`` adds the smoothed solution."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 6))
    north, east = np.asarray(north), np.asarray(east)
    coast = _spans(np.asarray(t), outages) if t is not None and len(outages) else None
    if coast is None:
        ax.plot(east, north, lw=1.0, color="tab:blue", label="solution")
    else:
        ax.plot(np.where(coast, np.nan, east), np.where(coast, np.nan, north), lw=1.0,
                color="tab:blue", label="solution, aided")
        ax.plot(np.where(coast, east, np.nan), np.where(coast, north, np.nan), lw=1.6,
                color="tab:red", label=f"solution, coasting ({len(outages)} outages)")
    if smoothed is not None:
        ax.plot(smoothed[1], smoothed[0], lw=0.8, color="tab:purple", ls="--",
                label="smoothed (RTS)")
    if fix_north is not None and len(fix_north):
        ax.plot(fix_east, fix_north, ".", ms=2, color="tab:orange", label="GNSS fixes used")
    if rejected is not None and len(rejected[0]):
        ax.plot(rejected[1], rejected[0], "x", ms=6, color="k",
                label=f"rejected fixes ({len(rejected[0])})")
    if t is not None and len(standstill):
        still = _spans(np.asarray(t), standstill)
        ax.plot(east[still], north[still], "s", ms=5, mfc="none", color="tab:green",
                label=f"standstill ({len(standstill)}): zero-velocity updates")
    ax.set(xlabel="East [m]", ylabel="North [m]", title=title, aspect="equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0)
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_fix_errors(path, t, err_ned, in_outage, sigma_t=None, sigma_ned=None, outages=(),
                    title="errors against the held-back fixes"):
    """Error of the solution at the held-back fixes over time: horizontal and vertical [m],
    with the filter's own 3-sigma (from its std file, interpolated to the fix times) and the
    outage windows shaded."""
    plt = _plt()
    t = np.asarray(t)
    t0 = float(t[0])
    hor = np.hypot(err_ned[:, 0], err_ned[:, 1])
    ver = np.abs(err_ned[:, 2])
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for ax, y, label in ((axes[0], hor, "horizontal error [m]"),
                         (axes[1], ver, "vertical error [m]")):
        for k, (a, b) in enumerate(outages):
            ax.axvspan(a - t0, b - t0, color="tab:red", alpha=0.12, lw=0,
                       label="GNSS outage" if k == 0 else None)
        ax.plot(t - t0, y, ".", ms=2, color="k", label="error at held-back fixes")
        if sigma_t is not None:
            st = np.asarray(sigma_t)
            if ax is axes[0]:
                s = 3 * np.hypot(np.interp(t, st, sigma_ned[:, 0]), np.interp(t, st, sigma_ned[:, 1]))
                lab = "filter 3-sigma (horizontal, N and E combined)"
            else:
                s = 3 * np.interp(t, st, sigma_ned[:, 2])
                lab = "filter 3-sigma (down)"
            ax.plot(t - t0, s, lw=1.0, color="tab:blue", label=lab)
        ax.set_ylabel(label)
        ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
    axes[-1].set_xlabel(f"time since {t0:.1f} s [s]")
    fig.suptitle(title)
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_errors(path, t, err, sigma, title="errors", outages=()):
    """Position, velocity and attitude errors per axis with the filter's 3-sigma envelope.

    ``err (S, 9)`` and ``sigma (S, 9)``: NED position [m], velocity [m/s], attitude [rad]
    (plotted in degrees; the attitude error is the rotation vector of the error in NED: the
    tilts about north and east and the heading error about down). With ``err = None`` only the
    envelopes are drawn. ``outages``: ``(start, end)`` in the times of ``t``, shaded.
    """
    plt = _plt()
    fig, axes = plt.subplots(3, 3, figsize=(12, 8), sharex=True)
    names = [("north", "east", "down"), ("v north", "v east", "v down"),
             ("attitude about N", "attitude about E", "heading (about D)")]
    units = ["m", "m/s", "deg"]
    for row in range(3):
        scale = np.degrees(1.0) if row == 2 else 1.0
        for col in range(3):
            i = 3 * row + col
            ax = axes[row, col]
            s = 3 * sigma[:, i] * scale
            for k, (a, b) in enumerate(outages):
                ax.axvspan(a, b, color="tab:red", alpha=0.1, lw=0,
                           label="GNSS outage" if k == 0 else None)
            ax.fill_between(t, -s, s, color="tab:blue", alpha=0.2, lw=0, label="3 sigma")
            if err is not None:
                ax.plot(t, err[:, i] * scale, lw=0.8, color="k", label="error")
            ax.set_ylabel(f"{names[row][col]} [{units[row]}]", fontsize=9)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def _comparison_figure(t, series: dict, ylabel: str, title: str):
    """The figure of :func:`plot_comparison`."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4), layout="constrained")
    for name, y in series.items():
        ax.plot(t, y, lw=1.0, label=_label(name))
    ax.set(xlabel="time [s]", ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    fig.legend(loc="outside right upper", fontsize=8)
    return fig


def plot_comparison(path, t, series: dict, ylabel: str, title: str):
    """One panel: a curve per filter (e.g. the norm of the position error over time), with the
    legend to the right of the axes so that it hides no curve."""
    plt = _plt()
    fig = _comparison_figure(t, series, ylabel, title)
    out = _save(fig, path)
    plt.close(fig)
    return out


_MC_ROWS = {"position_m": "position error [m]", "velocity_mps": "velocity error [m/s]",
            "attitude_deg": "attitude error [deg]"}


def _no_data(ax, y) -> bool:
    """Write "no healthy runs" into ``ax`` when ``y`` has no finite value (nothing to draw)."""
    if np.isfinite(np.asarray(y, dtype=float)).any():
        return False
    ax.text(0.5, 0.5, "no healthy runs", transform=ax.transAxes, ha="center", va="center",
            color="0.4")
    return True


def _mc_errors_figure(t, pct: dict, title="Monte Carlo", baseline=None):
    """The figure of :func:`plot_mc_errors`: rows position, velocity, attitude; one column per
    filter; y shared within a row so that the columns compare at a glance."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if baseline is not None and baseline not in pct:
        raise ValueError(f"baseline {baseline!r} is not one of the plotted filters {list(pct)}.")
    plt = _plt()
    names = list(pct)
    fig, axes = plt.subplots(3, len(names), figsize=(1.0 + 3.0 * len(names), 7.5), sharex=True,
                             sharey="row", squeeze=False, layout="constrained")
    for col, name in enumerate(names):
        color, p = f"C{col}", pct[name]
        axes[0, col].set_title(_label(name) + (" (baseline)" if name == baseline else ""),
                               color=color, fontweight="bold")
        for row, key in enumerate(_MC_ROWS):
            ax = axes[row, col]
            if baseline is not None and name != baseline:
                ax.plot(t, pct[baseline][key][0], color="0.55", lw=0.8)
            if not _no_data(ax, p[key]):
                ax.fill_between(t, 0, p[key][1], color=color, alpha=0.2, lw=0)
                ax.plot(t, p[key][1], color=color, lw=0.6)
                ax.plot(t, p[key][0], color=color, lw=1.4)
                ax.plot(t, 3 * p["sigma_" + key], color=color, lw=1.0, ls="--")
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
            if col == 0:
                ax.set_ylabel(_MC_ROWS[key])
            if row == len(_MC_ROWS) - 1:
                ax.set_xlabel("time [s]")
    handles = [Line2D([], [], color="k", lw=1.4, label="median over the runs"),
               Patch(color="k", alpha=0.2, label="below the 95th percentile (95% of the runs)"),
               Line2D([], [], color="k", lw=1.0, ls="--", label="3 x median filter sigma")]
    if baseline is not None:
        handles.append(Line2D([], [], color="0.55", lw=0.8,
                              label=f"{_label(baseline)} median (baseline)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8)
    fig.suptitle(title)
    return fig


def plot_mc_errors(path, t, pct: dict, title="Monte Carlo", baseline=None):
    """Monte-Carlo error envelopes, one column per filter (rows: position, velocity, attitude
    error norms; log y, shared within a row): the median and the 95th percentile over the runs,
    and 3x the median filter sigma (dashed), so that each filter's error stands beside its own
    claimed uncertainty. ``baseline`` (a key of ``pct``): its median drawn thin grey in every
    other column for comparison. ``pct[name]`` is :func:`jaxnav.nav.error_percentiles`."""
    plt = _plt()
    fig = _mc_errors_figure(t, pct, title=title, baseline=baseline)
    out = _save(fig, path)
    plt.close(fig)
    return out


def _mc_nees_figure(t, nees: dict, bands: dict, title="NEES", dim=9):
    """The figure of :func:`plot_mc_nees`: a row of panels, one per filter, y shared."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    plt = _plt()
    names = list(nees)
    fig, axes = plt.subplots(1, len(names), figsize=(1.0 + 3.0 * len(names), 3.6), sharex=True,
                             sharey=True, squeeze=False, layout="constrained")
    for col, name in enumerate(names):
        ax, color = axes[0, col], f"C{col}"
        lo, hi = bands[name]
        ax.axhspan(lo, hi, color="0.5", alpha=0.2, lw=0)
        ax.axhline(dim, color="0.3", lw=0.8, ls=":")
        if not _no_data(ax, nees[name]):
            ax.plot(t, nees[name], color=color, lw=1.0)
        ax.set_title(_label(name), color=color, fontweight="bold")
        ax.set(xlabel="time [s]", yscale="log")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].set_ylabel(f"average NEES ({dim} states)")
    handles = [Line2D([], [], color="k", lw=1.0, label="average NEES over the runs"),
               Patch(color="0.5", alpha=0.2, label="chi-square 95% band of the average"),
               Line2D([], [], color="0.3", lw=0.8, ls=":", label=f"expected value ({dim})")]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8)
    fig.suptitle(title)
    return fig


def plot_mc_nees(path, t, nees: dict, bands: dict, title="NEES"):
    """Average NEES over the runs against time, one panel per filter with its own chi-square
    95% band (the bands differ with the number of healthy runs), y shared across panels."""
    plt = _plt()
    fig = _mc_nees_figure(t, nees, bands, title=title)
    out = _save(fig, path)
    plt.close(fig)
    return out


def _offsets(x, n: int, log_x: bool):
    """``n`` copies of the sweep points ``x`` spread a little sideways (within a fifth of the
    closest spacing; in ratio on a log axis) so that the intervals drawn there do not hide each
    other."""
    x = np.asarray(x, dtype=float)
    u = np.log(x) if log_x else x
    gaps = np.diff(np.sort(u))
    gaps = gaps[gaps > 0]
    step = 0.2 * gaps.min() / max(n - 1, 1) if len(gaps) else 0.0
    shifted = [u + (k - (n - 1) / 2) * step for k in range(n)]
    return [np.exp(s) for s in shifted] if log_x else shifted


def _sweep_figure(x, series: dict, xlabel, ylabel, title="", log_x=False, log_y=False):
    """The figure of :func:`plot_sweep`."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    for xs, (name, (mean, lo, hi)) in zip(_offsets(x, len(series), log_x), series.items()):
        mean, lo, hi = (np.asarray(v, dtype=float) for v in (mean, lo, hi))
        yerr = np.vstack([mean - lo, hi - mean])
        ax.errorbar(xs, mean, yerr=np.where(np.isfinite(yerr), yerr, 0.0), marker="o", ms=4,
                    lw=1.2, capsize=3, label=_label(name))
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    if log_x:  # ticks at the sweep points, written plainly (1, 2, 4 rather than 10^0 ...)
        ax.set_xscale("log")
        ax.set_xticks(np.asarray(x, dtype=float), labels=[f"{v:g}" for v in np.asarray(x, dtype=float)])
        ax.xaxis.set_minor_locator(plt.NullLocator())
    if log_y:
        ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    fig.legend(loc="outside right upper", title="mean, 95% interval", fontsize=8, title_fontsize=8)
    return fig


def plot_sweep(path, x, series: dict, xlabel: str, ylabel: str, title="", log_x=False, log_y=False):
    """A metric against a swept parameter (e.g. RMSE against the IMU noise scale): per filter,
    ``series[name] = (mean, lo, hi)`` over the sweep points ``x``, a line with markers and its
    95% interval as error bars, the filters' markers set slightly apart so that their intervals
    stay visible; legend outside the axes."""
    plt = _plt()
    fig = _sweep_figure(x, series, xlabel, ylabel, title=title, log_x=log_x, log_y=log_y)
    out = _save(fig, path)
    plt.close(fig)
    return out
