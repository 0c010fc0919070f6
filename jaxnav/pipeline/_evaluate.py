"""Score a ``navresult.nav`` against the held-back RTK fixes (``jaxnav evaluate CONFIG.yaml``).

The reference is the config's GNSS file itself (there is no independent truth for real data):
the fixed (Q=1) epochs that the filter did not use (thinned out by ``gnssdecimate`` or inside
an outage window; :mod:`jaxnav.pipeline._data`). The RTK fixes are good to about 1-2 cm, so errors
much below that are not resolved.

Lever arm: ``navresult.nav`` holds the IMU position; the fix is the antenna. The solution is
interpolated linearly in time to each fix time (position and the unwrapped Euler angles; the
IMU rate is 50-100 Hz, so the interpolation error is below 1 mm at car dynamics), and the
antenna is placed at ``r_IMU + D^-1 C_b^n l^b`` (paper Eq. 7, the filter's own observation model)
with the interpolated attitude. The error is the curvilinear NED offset of that antenna from
the fix, with the radii at the fix (:func:`jaxnav.ins.ned_offset`); horizontal is
``hypot(dN, dE)``, vertical ``|dD|``.

Outages (the config's OB_GINS keys): windows ``[outagetime + k outageperiod, ... +
outagelen)`` that lie wholly inside the solution. Per window, the horizontal error "at h s"
is that at the last held-back fix at or before ``start + h`` inside the window (h = 10, 20,
30 s up to ``outagelen``), and "end" at the last fix inside the window. The statistics are given for the
aided fixes (outside outages), for the aided fixes at least ``SETTLE`` s after the start and
after each outage's end (the filter has re-converged), and for the fixes inside outages.

Sigmas: with the solution's std file beside it (:func:`std_path_for`), the error at each
held-back fix is also divided by the solution's own 1-sigma (with the fix's std), and the NEES
at each outage's end is computed; :mod:`jaxnav.pipeline._sigma_checks` says how and turns them
into self-checks (``Evaluation.checks``; ``jaxnav evaluate`` exits with status 3 on a failure).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import ins
from .. import io as nio
from ..ins import STATE
from ._data import read_gnss
from ._sigma_checks import sigma_checks, sigma_summary

__all__ = [
    "antenna_errors",
    "outage_windows",
    "evaluate",
    "stats",
    "Evaluation",
    "HORIZONS",
    "std_path_for",
    "plot_evaluation",
    "held_back_errors",
    "SETTLE",
]

HORIZONS = (10.0, 20.0, 30.0)
#: Seconds after the start and after an outage before an aided fix counts as "settled".
SETTLE = 5.0


@jax.jit
def _antenna_offsets(x, fixes, lever_arm):
    """NED offsets [m] of the antennas of states ``x (K, 22)`` from ``fixes (K, 3)``."""

    def one(xk, fix):
        return ins.RtkObservation(lever_arm=lever_arm, ref=fix)(xk)

    return jax.vmap(one)(x, fixes)


def antenna_errors(nav: nio.NavData, t: np.ndarray, pos: np.ndarray, lever_arm: np.ndarray) -> np.ndarray:
    """NED error [m] (K, 3) of the solution's antenna at fix times ``t`` (K,) against fixes
    ``pos`` (K, 3) [lat rad, lon rad, h m] (the module docstring). ``t`` must lie within the
    solution's span."""
    t = np.asarray(t, dtype=float)
    if len(t) and (t.min() < nav.t[0] or t.max() > nav.t[-1]):
        raise ValueError("antenna_errors: fix times outside the solution's span")
    if not len(t):
        return np.zeros((0, 3))
    interp = lambda x: np.interp(t, nav.t, x)  # noqa: E731
    euler = np.column_stack([interp(np.unwrap(nav.euler_rad[:, i])) for i in range(3)])
    x = np.zeros((len(t), ins.STATE_DIM))
    x[:, STATE.pos] = np.column_stack([interp(nav.lat_rad), interp(nav.lon_rad), interp(nav.h)])
    x[:, STATE.quat] = np.asarray(jax.vmap(ins.quat_from_euler)(jnp.asarray(euler)))
    return np.asarray(
        _antenna_offsets(jnp.asarray(x), jnp.asarray(pos, dtype=float), jnp.asarray(lever_arm, dtype=float))
    )


def stats(x: np.ndarray) -> dict:
    """RMS, median, 95th percentile and maximum of non-negative errors [m]."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return dict(n=0, rms=None, median=None, p95=None, max=None)
    return dict(
        n=int(x.size),
        rms=float(np.sqrt(np.mean(x**2))),
        median=float(np.median(x)),
        p95=float(np.percentile(x, 95)),
        max=float(np.max(x)),
    )


def outage_windows(si: nio.NavConfigSI, t0: float, t1: float) -> list[tuple[float, float]]:
    """The config's outage windows ``(start, end)`` that lie wholly inside ``[t0, t1]``."""
    return [(s, s + si.outagelen) for s in _outage_starts(si, t1) if s >= t0 and s + si.outagelen <= t1]


def _outage_starts(si: nio.NavConfigSI, t1: float) -> list[float]:
    """Every outage start before ``t1``: one when ``outageperiod`` is 0, else one per period."""
    if not si.isuseoutage:
        return []
    if not si.outageperiod > 0:
        return [float(si.outagetime)] if si.outagetime < t1 else []
    n = max(0, math.ceil((t1 - si.outagetime) / si.outageperiod))
    return [float(si.outagetime + k * si.outageperiod) for k in range(n)]


@dataclasses.dataclass(frozen=True, eq=False)
class Evaluation:
    """What :func:`evaluate` found (errors [m]); :meth:`to_json` gives the JSON report.

    Attributes:
        nav, reference: The scored solution and the GNSS file. lever_arm_m: The lever arm.
        span: ``[start, end]`` of the solution [s]. held_back_fixes: Reference fixes used.
        aided, aided_settled, outage: ``{"horizontal": stats, "vertical": stats}`` of the
            fixes outside outages, of those at least ``SETTLE`` s after the start and after
            each outage, and inside outages (:func:`stats`).
        outage_windows: Per window: ``start``, ``end``, ``n``, ``horizontal_at_<h>s``,
            ``horizontal_end``, ``vertical_end``, ``t_end``, ``horizontal_max``.
        outage_summary: Mean, RMS, median and maximum over the windows of each of those.
        sigma: Error / sigma ratios and the outage-end NEES
            (:func:`jaxnav.pipeline._sigma_checks.sigma_summary`); ``None`` without a std file.
        checks: The self-checks on ``sigma`` (:func:`jaxnav.pipeline._sigma_checks.sigma_checks`).
        t, err_ned, horizontal, vertical, in_outage: Per reference fix (not in the JSON);
        sigma_ned: Per fix, the combined 1-sigma N, E, D [m] (``None`` without a std file).
    """

    nav: str
    reference: str
    lever_arm_m: list
    span: list
    held_back_fixes: int
    aided: dict
    aided_settled: dict
    outage: dict
    outage_windows: list
    outage_summary: dict
    t: np.ndarray
    err_ned: np.ndarray
    horizontal: np.ndarray
    vertical: np.ndarray
    in_outage: np.ndarray
    sigma: dict | None = None
    checks: tuple = ()
    sigma_ned: np.ndarray | None = None

    @property
    def failed(self) -> tuple:
        """The self-checks that failed."""
        return tuple(c for c in self.checks if not c.ok)

    def to_json(self) -> dict:
        """The JSON report: every field but the per-fix arrays; the checks by name."""
        arrays = ("t", "err_ned", "horizontal", "vertical", "in_outage", "sigma_ned", "checks")
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in arrays}
        out["checks"] = {
            c.name: dict(ok=c.ok, value=c.value, limit=c.limit, message=c.message) for c in self.checks
        }
        out["failed_checks"] = [c.name for c in self.failed]
        return out


def evaluate(cfg: nio.NavConfig, nav_path: Path | None = None) -> Evaluation:
    """Score ``nav_path`` (default ``outputpath/navresult.nav``) against the config's
    held-back fixes; the module docstring says how."""
    si = cfg.si()
    path = Path(nav_path) if nav_path is not None else Path(si.outputpath) / "navresult.nav"
    nav = nio.read_nav(path)
    ep = read_gnss(si)
    g = ep.gnss
    ref = ep.held & (g.t >= nav.t[0]) & (g.t <= nav.t[-1])
    if not ref.any():
        raise ValueError(
            f"{path}: no held-back fixed epoch of {si.gnsspath} lies within the "
            f"solution ({nav.t[0]:.3f}-{nav.t[-1]:.3f} s)"
        )
    t = g.t[ref]
    err = antenna_errors(nav, t, np.column_stack([g.lat_rad, g.lon_rad, g.h])[ref], si.antlever)
    hor, ver = np.hypot(err[:, 0], err[:, 1]), np.abs(err[:, 2])
    inside = ep.in_outage[ref]
    sig = None
    std_file = std_path_for(path)
    if std_file.is_file():  # the solution's own sigma with the fix's, at the fix times
        sd = nio.read_state_std(std_file)
        own = np.column_stack([np.interp(t, sd.t, sd.pos[:, i]) for i in range(3)])
        fix_std = np.nan_to_num(np.maximum(g.std_ned[ref], 0.0))  # 0 where the file has none
        sig = np.sqrt(own**2 + fix_std**2)
    windows, ends = [], []
    settled = ~inside & (t >= nav.t[0] + SETTLE)
    for s0 in _outage_starts(si, float(nav.t[-1])):  # every window's end, also of windows
        e = s0 + si.outagelen  # cut by the solution's span
        settled &= ~((t >= e) & (t < e + SETTLE))
    for s, e in outage_windows(si, float(nav.t[0]), float(nav.t[-1])):
        w = (t >= s) & (t < e)
        if not w.any():
            continue
        row: dict = dict(start=s, end=e, n=int(w.sum()))
        for hz in HORIZONS:
            if hz <= si.outagelen + 1e-9:
                k = np.flatnonzero(w & (t <= s + hz + 1e-6))
                row[f"horizontal_at_{hz:g}s"] = float(hor[k[-1]]) if k.size else None
        k = np.flatnonzero(w)
        row.update(
            horizontal_end=float(hor[k[-1]]),
            vertical_end=float(ver[k[-1]]),
            t_end=float(t[k[-1]]),
            horizontal_max=float(hor[w].max()),
        )
        if sig is not None:
            row.update(
                sigma_horizontal_end=float(np.hypot(*sig[k[-1], :2])),
                ratio_end=float(hor[k[-1]] / np.hypot(*sig[k[-1], :2])),
            )
        windows.append(row)
        ends.append(int(k[-1]))
    per_h = {}
    for key in [f"horizontal_at_{hz:g}s" for hz in HORIZONS] + ["horizontal_end"]:
        vals = [w[key] for w in windows if w.get(key) is not None]
        if vals:
            per_h[key] = dict(
                mean=float(np.mean(vals)),
                rms=float(np.sqrt(np.mean(np.square(vals)))),
                median=float(np.median(vals)),
                max=float(np.max(vals)),
            )
    sigma = (
        None
        if sig is None
        else dict(
            std_file=str(std_file),
            **sigma_summary(err, sig, dict(aided=~inside, aided_settled=settled, outage=inside), ends),
        )
    )
    return Evaluation(
        nav=str(path),
        reference=str(si.gnsspath),
        lever_arm_m=si.antlever.tolist(),
        span=[float(nav.t[0]), float(nav.t[-1])],
        held_back_fixes=int(ref.sum()),
        aided=dict(horizontal=stats(hor[~inside]), vertical=stats(ver[~inside])),
        aided_settled=dict(horizontal=stats(hor[settled]), vertical=stats(ver[settled]), settle_s=SETTLE),
        outage=dict(horizontal=stats(hor[inside]), vertical=stats(ver[inside])),
        outage_windows=windows,
        outage_summary=per_h,
        t=t,
        err_ned=err,
        horizontal=hor,
        vertical=ver,
        in_outage=inside,
        sigma=sigma,
        checks=sigma_checks(sigma),
        sigma_ned=sig,
    )


def held_back_errors(nav: nio.NavData, ep, lever_arm) -> tuple[np.ndarray, ...]:
    """The held-back fixes of ``ep`` (:class:`jaxnav.pipeline.GnssEpochs`) within the span of
    ``nav``: their times, NED antenna errors of ``nav`` there (:func:`antenna_errors`),
    whether each lies inside an outage, and their positions [lat rad, lon rad, h m] (for the
    run's plots)."""
    g = ep.gnss
    ref = ep.held & (g.t >= nav.t[0]) & (g.t <= nav.t[-1])
    pos = np.column_stack([g.lat_rad, g.lon_rad, g.h])[ref]
    return g.t[ref], antenna_errors(nav, g.t[ref], pos, lever_arm), ep.in_outage[ref], pos


def std_path_for(nav_path: Path) -> Path:
    """The standard-deviation file written beside a solution: ``std.txt`` for
    ``navresult.nav``, ``<stem>_std.txt`` otherwise (``smoothed.nav`` -> ``smoothed_std.txt``)."""
    nav_path = Path(nav_path)
    name = "std.txt" if nav_path.name == "navresult.nav" else f"{nav_path.stem}_std.txt"
    return nav_path.with_name(name)


def plot_evaluation(ev: Evaluation, cfg: nio.NavConfig, path: Path) -> Path:
    """Draw ``ev`` (:func:`jaxnav.pipeline._plots.plot_fix_errors`): the error at the held-back
    fixes over time, the outage windows, and the solution's own 3-sigma when its std file
    (:func:`std_path_for`) is beside it."""
    from . import _plots

    si = cfg.si()
    std_file = std_path_for(Path(ev.nav))
    sig_t = sig = None
    if std_file.is_file():
        sd = nio.read_state_std(std_file)
        sig_t, sig = sd.t, sd.pos
    outages = outage_windows(si, ev.span[0], ev.span[1])
    name = Path(ev.nav).name
    return _plots.plot_fix_errors(
        path,
        ev.t,
        ev.err_ned,
        ev.in_outage,
        sig_t,
        sig,
        outages,
        title=f"{name}: error at the held-back RTK fixes",
    )
