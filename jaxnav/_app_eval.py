"""``jaxnav evaluate CONFIG.yaml``: score a ``navresult.nav`` against the held-back RTK fixes.

The reference is the config's GNSS file itself (there is no independent truth for real data):
the fixed (Q=1) epochs that the filter did not use (thinned out by ``gnssdecimate`` or inside
an outage window; :mod:`jaxnav._app_data`). The RTK fixes are good to about 1-2 cm, so errors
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
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from . import io as nio
from ._app_data import read_gnss

__all__ = ["antenna_errors", "outage_windows", "evaluate", "stats"]

HORIZONS = (10.0, 20.0, 30.0)
#: Seconds after the start and after an outage before an aided fix counts as "settled".
SETTLE = 5.0


def _radii(lat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from .ins._earth import WGS84_A, WGS84_E2

    s2 = np.sin(lat) ** 2
    return WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5, WGS84_A / np.sqrt(1 - WGS84_E2 * s2)


def _dcm(euler: np.ndarray) -> np.ndarray:
    """``C_b^n`` (K, 3, 3) from ZYX ``[roll, pitch, yaw]`` (K, 3) [rad]."""
    r, p, y = euler[:, 0], euler[:, 1], euler[:, 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack([np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
                     np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
                     np.stack([-sp, cp * sr, cp * cr], -1)], -2)


def antenna_errors(nav: nio.NavData, t: np.ndarray, pos: np.ndarray, lever_arm: np.ndarray
                   ) -> np.ndarray:
    """NED error [m] (K, 3) of the solution's antenna at fix times ``t`` (K,) against fixes
    ``pos`` (K, 3) [lat rad, lon rad, h m] (the module docstring). ``t`` must lie within the
    solution's span."""
    t = np.asarray(t, dtype=float)
    if len(t) and (t.min() < nav.t[0] or t.max() > nav.t[-1]):
        raise ValueError("antenna_errors: fix times outside the solution's span")
    interp = lambda x: np.interp(t, nav.t, x)  # noqa: E731
    lat, lon, h = interp(nav.lat_rad), interp(nav.lon_rad), interp(nav.h)
    euler = np.column_stack([interp(np.unwrap(nav.euler_rad[:, i])) for i in range(3)])
    l_n = _dcm(euler) @ np.asarray(lever_arm, dtype=float)
    rm, rn = _radii(lat)
    lat_a = lat + l_n[:, 0] / (rm + h)
    lon_a = lon + l_n[:, 1] / ((rn + h) * np.cos(lat))
    h_a = h - l_n[:, 2]
    rm0, rn0 = _radii(pos[:, 0])
    return np.column_stack([(lat_a - pos[:, 0]) * (rm0 + pos[:, 2]),
                            (lon_a - pos[:, 1]) * (rn0 + pos[:, 2]) * np.cos(pos[:, 0]),
                            -(h_a - pos[:, 2])])


def stats(x: np.ndarray) -> dict:
    """RMS, median, 95th percentile and maximum of non-negative errors [m]."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return dict(n=0, rms=None, median=None, p95=None, max=None)
    return dict(n=int(x.size), rms=float(np.sqrt(np.mean(x**2))), median=float(np.median(x)),
                p95=float(np.percentile(x, 95)), max=float(np.max(x)))


def outage_windows(si: nio.NavConfigSI, t0: float, t1: float) -> list[tuple[float, float]]:
    """The config's outage windows ``(start, end)`` that lie wholly inside ``[t0, t1]``."""
    if not si.isuseoutage:
        return []
    period = si.outageperiod if si.outageperiod > 0 else math.inf
    out, k = [], 0
    while si.outagetime + k * period < t1:
        s = si.outagetime + k * period
        if s >= t0 and s + si.outagelen <= t1:
            out.append((s, s + si.outagelen))
        k += 1
        if not math.isfinite(period):
            break
    return out


def evaluate(cfg: nio.NavConfig, nav_path: Path | None = None) -> dict:
    """Score ``nav_path`` (default ``outputpath/navresult.nav``) against the config's
    held-back fixes; the module docstring says how. Returns a JSON-ready dict with the error
    statistics outside and inside outages, and per outage window the horizontal error at 10,
    20, 30 s and at the end. ``arrays`` (not JSON) holds the per-fix times and errors."""
    si = cfg.si()
    path = Path(nav_path) if nav_path is not None else Path(si.outputpath) / "navresult.nav"
    nav = nio.read_nav(path)
    ep = read_gnss(si)
    g = ep.gnss
    ref = ep.held & (g.t >= nav.t[0]) & (g.t <= nav.t[-1])
    if not ref.any():
        raise ValueError(f"{path}: no held-back fixed epoch of {si.gnsspath} lies within the "
                         f"solution ({nav.t[0]:.3f}-{nav.t[-1]:.3f} s)")
    t = g.t[ref]
    err = antenna_errors(nav, t, np.column_stack([g.lat_rad, g.lon_rad, g.h])[ref], si.antlever)
    hor, ver = np.hypot(err[:, 0], err[:, 1]), np.abs(err[:, 2])
    inside = ep.in_outage[ref]
    windows = []
    settled = ~inside & (t >= nav.t[0] + SETTLE)
    if si.isuseoutage:  # every window's end, also of windows cut by the solution's span
        period = si.outageperiod if si.outageperiod > 0 else math.inf
        k = 0
        while si.outagetime + k * period < nav.t[-1]:
            e = si.outagetime + k * period + si.outagelen
            settled &= ~((t >= e) & (t < e + SETTLE))
            k += 1
            if not math.isfinite(period):
                break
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
        row.update(horizontal_end=float(hor[k[-1]]), vertical_end=float(ver[k[-1]]),
                   t_end=float(t[k[-1]]), horizontal_max=float(hor[w].max()))
        windows.append(row)
    per_h = {}
    for key in [f"horizontal_at_{hz:g}s" for hz in HORIZONS] + ["horizontal_end"]:
        vals = [w[key] for w in windows if w.get(key) is not None]
        if vals:
            per_h[key] = dict(mean=float(np.mean(vals)), rms=float(np.sqrt(np.mean(np.square(vals)))),
                              median=float(np.median(vals)), max=float(np.max(vals)))
    return dict(
        nav=str(path), reference=str(si.gnsspath), lever_arm_m=si.antlever.tolist(),
        span=[float(nav.t[0]), float(nav.t[-1])], held_back_fixes=int(ref.sum()),
        aided=dict(horizontal=stats(hor[~inside]), vertical=stats(ver[~inside])),
        aided_settled=dict(horizontal=stats(hor[settled]), vertical=stats(ver[settled]),
                           settle_s=SETTLE),
        outage=dict(horizontal=stats(hor[inside]), vertical=stats(ver[inside])),
        outage_windows=windows, outage_summary=per_h,
        arrays=dict(t=t, err_ned=err, horizontal=hor, vertical=ver, in_outage=inside),
    )


def cmd_evaluate(config: str, nav: Path | None, out: Path | None) -> dict:
    """The CLI: evaluate, print the JSON (without the arrays), write it to ``out``."""
    res = evaluate(nio.load_config(config), nav)
    res.pop("arrays")
    text = json.dumps(res, indent=2) + "\n"
    if out is not None:
        nio.atomic_write(out, text)
    return res
