"""PNG plots of navigation results (matplotlib, Agg backend), written atomically."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def _save(fig, path: Path) -> Path:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110)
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


def plot_trajectory(path, north, east, fix_north=None, fix_east=None, title="trajectory",
                    rejected=None):
    """Horizontal trajectory (and the fixes; ``rejected = (north, east)`` marks the fixes the
    gate refused) in metres about the chart origin."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    ax.plot(east, north, lw=1.0, label="solution")
    if fix_north is not None and len(fix_north):
        ax.plot(fix_east, fix_north, ".", ms=2, color="tab:orange", label="GNSS fixes")
    if rejected is not None and len(rejected[0]):
        ax.plot(rejected[1], rejected[0], "x", ms=5, color="tab:red",
                label=f"rejected fixes ({len(rejected[0])})")
    ax.set(xlabel="East [m]", ylabel="North [m]", title=title, aspect="equal")
    ax.legend(loc="best")
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_errors(path, t, err, sigma, title="errors"):
    """Position, velocity and attitude errors per axis with the filter's 3-sigma envelope.

    ``err (S, 9)`` and ``sigma (S, 9)``: NED position [m], velocity [m/s], attitude [rad]
    (plotted in degrees). With ``err = None`` only the envelopes are drawn.
    """
    plt = _plt()
    fig, axes = plt.subplots(3, 3, figsize=(12, 8), sharex=True)
    names = [("N", "E", "D"), ("vN", "vE", "vD"), ("roll-ish", "pitch-ish", "yaw-ish")]
    units = ["m", "m/s", "deg"]
    for row in range(3):
        scale = np.degrees(1.0) if row == 2 else 1.0
        for col in range(3):
            i = 3 * row + col
            ax = axes[row, col]
            s = 3 * sigma[:, i] * scale
            ax.fill_between(t, -s, s, color="tab:blue", alpha=0.2, lw=0, label="3 sigma")
            if err is not None:
                ax.plot(t, err[:, i] * scale, lw=0.8, color="k", label="error")
            ax.set_ylabel(f"{names[row][col]} [{units[row]}]")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_comparison(path, t, series: dict, ylabel: str, title: str):
    """One panel: a curve per filter (e.g. the norm of the position error over time)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    for name, y in series.items():
        ax.plot(t, y, lw=1.0, label=name)
    ax.set(xlabel="time [s]", ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_mc_errors(path, t, pct: dict, title="Monte Carlo"):
    """Monte-Carlo error envelopes: per filter, the median and 95th percentile over the runs of
    the position, velocity and attitude error norms, and 3x the median filter sigma (dashed).
    ``pct[name]`` is :func:`jaxnav.nav.error_percentiles`."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    labels = {"position_m": "position error [m]", "velocity_mps": "velocity error [m/s]",
              "attitude_deg": "attitude error [deg]"}
    for i, (name, p) in enumerate(pct.items()):
        color = f"C{i}"
        for ax, key in zip(axes, labels):
            ax.fill_between(t, 0, p[key][1], color=color, alpha=0.15, lw=0)
            ax.plot(t, p[key][0], color=color, lw=1.2, label=f"{name.upper()} median (95% band)")
            ax.plot(t, 3 * p["sigma_" + key], color=color, lw=0.8, ls="--",
                    label=f"{name.upper()} 3 sigma")
    for ax, key in zip(axes, labels):
        ax.set_ylabel(labels[key])
        ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(loc="upper right", fontsize=7, ncol=2)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out


def plot_mc_nees(path, t, nees: dict, bands: dict, title="NEES"):
    """Average NEES over the runs against time for each filter, with its chi-square 95% band."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4))
    for i, (name, y) in enumerate(nees.items()):
        ax.plot(t, y, color=f"C{i}", lw=1.0, label=name.upper())
        lo, hi = bands[name]
        ax.axhspan(lo, hi, color=f"C{i}", alpha=0.1)
    ax.set(xlabel="time [s]", ylabel="average NEES (9 states)", title=title, yscale="log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="best")
    fig.tight_layout()
    out = _save(fig, path)
    plt.close(fig)
    return out
