"""User trajectories: a gnss-ins-sim style motion-definition CSV, or a KF-GINS ``.nav`` truth.

Both become :class:`~jaxnav.ins.AbstractTrajectory` objects, smooth in time, so the exact IMU
increments of :func:`jaxnav.ins.simulate_truth` follow by automatic differentiation as for the
built-in scenarios (docs/design.md, "User trajectories").

Motion definition (:func:`load_motion_def`). The file of gnss-ins-sim (Aceinna), read with the
differences written below. Comma-separated; a header row (its first field not a number) before
the initial row and before the commands is optional; ``#`` starts a comment line::

    ini lat (deg), ini lon (deg), ini alt (m), ini vx_body (m/s), ini vy_body (m/s),
        ini vz_body (m/s), ini yaw (deg), ini pitch (deg), ini roll (deg)     <- one row
    command type, yaw (deg), pitch (deg), roll (deg), vx_body (m/s), vy_body (m/s),
        vz_body (m/s), command duration (s), GPS visibility                   <- a row each

(each row of the file is one line; ``examples/motion_def.csv`` is a complete file).

Six channels ``c = (yaw, pitch, roll, vx_b, vy_b, vz_b)`` (Euler angles of the ZYX sequence and
the body-frame velocity) start at the initial row. Segment ``i`` starts at ``t_i`` (the sum of
the earlier durations), lasts ``d_i`` seconds and adds a change ``Delta_i`` with a profile
``g_i(t)`` that rises from 0 to 1::

    c(t) = c_0 + sum_i Delta_i g_i(t)

* type 1 (rates: deg/s and m/s^2): ``Delta_i = rate * d_i``; the rate is the commanded one
  between two quintic ramps of ``ramp`` seconds, one starting at ``t_i``, one at ``t_i + d_i``:
  ``g_i(t) = (S(t, t_i) - S(t, t_i + d_i)) / d_i`` with ``S(t, a) = int_{-inf}^t s((u - a)/ramp) du``;
* types 2-5 (targets): ``g_i(t) = s((t - t_i) / d_i)``, the whole segment; the change is the
  target (2: attitude and velocity absolute; 3: both relative; 4: absolute attitude, relative
  velocity; 5: relative attitude, absolute velocity) less the channel's value after the earlier
  segments (``c_0 + sum_{j<i} Delta_j``);

where ``s(x) = 6x^5 - 15x^4 + 10x^3`` on ``[0, 1]`` (0 before, 1 after). The velocity in NED is
``v^n = C_b^n(yaw, pitch, roll) v^b``; the position is its integral. GNSS fixes are simulated
only inside segments whose visibility is 1 (a fix at time ``t`` belongs to the segment with
``t_i <= t < t_i + d_i``; the last segment also owns ``t`` = the end).

Differences from gnss-ins-sim: the duration of a target command is the time it takes (gnss-ins-sim
reads it as a maximum and reaches the target as fast as its rate limits allow); a rate command
lags by ``ramp / 2`` (its rate ramps in and out smoothly, so the IMU rates stay continuous).

KF-GINS truth (:func:`load_nav_trajectory`): the velocity and the Euler angles (roll and yaw
unwrapped) of a ``.nav`` file are interpolated by not-a-knot cubic splines (C^2), and the
position is integrated from that velocity, so it differs from the file's positions by the
interpolation error (``NavTrajectory.max_position_gap`` reports it after a simulation).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._units import DEG
from ._rotation import dcm_from_euler
from ._trajectory import AbstractTrajectory, smoothstep, smoothstep_integral

__all__ = ["MotionDef", "NavTrajectory", "load_motion_def", "load_nav_trajectory", "load_trajectory",
           "MOTION_COLUMNS", "MOTION_INITIAL_COLUMNS"]

MOTION_INITIAL_COLUMNS = ("ini lat (deg)", "ini lon (deg)", "ini alt (m)", "ini vx_body (m/s)",
                          "ini vy_body (m/s)", "ini vz_body (m/s)", "ini yaw (deg)", "ini pitch (deg)",
                          "ini roll (deg)")
MOTION_COLUMNS = ("command type", "yaw (deg)", "pitch (deg)", "roll (deg)", "vx_body (m/s)",
                  "vy_body (m/s)", "vz_body (m/s)", "command duration (s)", "GPS visibility")
#: Largest |pitch| [deg] a motion definition may command (the Euler angles are singular at 90).
MAX_PITCH_DEG = 85.0


class MotionDef(AbstractTrajectory):
    """A trajectory from motion commands (:func:`load_motion_def`; the module docstring has
    the exact definition). Angles in radians, times in seconds.

    Attributes:
        origin: ``(lat, lon, h)`` at ``t = 0`` (rad, rad, m).
        duration: the sum of the segment durations.
        c0: ``(6,)`` initial yaw, pitch, roll [rad] and body velocity [m/s].
        t_start, length: ``(K,)`` start and duration of each segment.
        is_rate: ``(K,)`` the segment is a rate command (type 1).
        delta: ``(K, 6)`` the change each segment adds.
        visible: ``(K,)`` GNSS visibility of each segment.
        ramp: the rate commands' ramp [s].
        source: the file it was read from.
    """

    origin: tuple[float, float, float]
    duration: float
    c0: Array
    t_start: Array
    length: Array
    is_rate: Array
    delta: Array
    visible: tuple[bool, ...] = eqx.field(static=True)
    ramp: float = eqx.field(static=True, default=1.0)
    source: str = eqx.field(static=True, default="")

    def channels(self, t):
        """``(yaw, pitch, roll, vx_b, vy_b, vz_b)`` at time ``t`` (scalar)."""
        r = self.ramp
        rate_g = (smoothstep_integral(t, self.t_start, r)
                  - smoothstep_integral(t, self.t_start + self.length, r)) / self.length
        target_g = smoothstep(t, self.t_start, self.length)
        g = jnp.where(self.is_rate, rate_g, target_g)
        return self.c0 + g @ self.delta

    def dcm_bn(self, t):
        c = self.channels(t)
        return dcm_from_euler(jnp.stack([c[2], c[1], c[0]]))

    def vel_ned(self, t):
        c = self.channels(t)
        return dcm_from_euler(jnp.stack([c[2], c[1], c[0]])) @ c[3:]

    def gnss_visible(self, t) -> np.ndarray:
        """Whether a GNSS fix at each time ``t`` [s] is simulated (NumPy, not traced)."""
        t = np.asarray(t, dtype=float)
        starts = np.asarray(self.t_start)
        seg = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
        return np.asarray(self.visible, dtype=bool)[seg] & (t >= 0.0) & (t <= self.duration + 1e-9)


class NavTrajectory(AbstractTrajectory):
    """A trajectory through the records of a KF-GINS ``.nav`` truth (:func:`load_nav_trajectory`).

    ``knots`` are the record times less the first (``t0_sow``); ``coef[i]`` holds the cubic
    coefficients (highest power first) of velocity NED and Euler angles on ``[knots[i],
    knots[i+1]]``. ``pos`` keeps the file's positions (rad, rad, m) for comparison.
    """

    origin: tuple[float, float, float]
    duration: float
    knots: Array
    coef: Array  # (K-1, 4, 6)
    pos: Array  # (K, 3)
    t0_sow: float = eqx.field(static=True, default=0.0)
    week: int = eqx.field(static=True, default=0)
    source: str = eqx.field(static=True, default="")

    def _eval(self, t):
        i = jnp.clip(jnp.searchsorted(self.knots, t, side="right") - 1, 0, self.knots.shape[0] - 2)
        x = t - self.knots[i]
        c = self.coef[i]
        return ((c[0] * x + c[1]) * x + c[2]) * x + c[3]

    def vel_ned(self, t):
        return self._eval(t)[:3]

    def dcm_bn(self, t):
        return dcm_from_euler(self._eval(t)[3:])

    def max_position_gap(self, truth) -> float:
        """Largest horizontal-and-vertical distance [m] between the positions integrated in
        ``truth`` (:func:`simulate_truth` of this trajectory) and the file's, at the file's
        record times inside the simulation."""
        from ._earth import ned_offset

        t = np.asarray(truth.t)
        k = np.asarray(self.knots)
        k = k[k <= t[-1] + 1e-9]
        p = np.asarray(truth.pos)
        sim = np.stack([np.interp(k, t, p[:, j]) for j in range(3)], axis=1)  # at the record times
        ref = np.asarray(self.pos)[: len(k)]
        d = np.stack([np.asarray(ned_offset(jnp.asarray(a), jnp.asarray(b))) for a, b in zip(sim, ref)])
        return float(np.max(np.linalg.norm(d, axis=1))) if len(d) else 0.0

    def gnss_visible(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return (t >= 0.0) & (t <= self.duration + 1e-9)


# ---- motion-definition CSV -----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Row:
    line: int
    tokens: list


def _rows(path: str) -> list[_Row]:
    rows = []
    with open(path, encoding="utf-8-sig") as f:
        for n, text in enumerate(f, start=1):
            s = text.strip()
            if not s or s.startswith("#"):
                continue
            rows.append(_Row(n, [tok.strip() for tok in s.split(",")]))
    return rows


def _is_header(row: _Row) -> bool:
    try:
        float(row.tokens[0])
    except ValueError:
        return True
    return False


def _numbers(path: str, row: _Row, names) -> np.ndarray:
    if len(row.tokens) != len(names):
        raise ValueError(f"{path} line {row.line}: expected {len(names)} comma-separated fields "
                         f"({', '.join(names)}); got {len(row.tokens)}.")
    out = []
    for j, (tok, name) in enumerate(zip(row.tokens, names)):
        try:
            v = float(tok)
        except ValueError:
            v = float("nan")
        if not np.isfinite(v):
            raise ValueError(f"{path} line {row.line}, column {j + 1} ({name}): expected a finite "
                             f"number; got {tok!r}.")
        out.append(v)
    return np.asarray(out)


def load_motion_def(path: str | os.PathLike[str], ramp: float = 1.0) -> MotionDef:
    """Read a motion-definition CSV (module docstring) into a :class:`MotionDef`.

    Args:
        path: the CSV file. The two header rows are optional (a row whose first field is not a
            number is a header); ``#`` starts a comment line.
        ramp: seconds over which a rate command's rate ramps in and out.

    Raises:
        FileNotFoundError: naming the file.
        ValueError: naming the file, line, column and field: a count other than 9, something not
            a finite number, a command type other than 1-5, a duration that is not positive, a
            visibility other than 0 or 1, a latitude outside +-90 deg or a pitch beyond
            ``MAX_PITCH_DEG``.
    """
    path = os.fspath(path)
    if not Path(path).is_file():
        raise FileNotFoundError(f"motion definition {path}: no such file.")
    if not ramp > 0:
        raise ValueError(f"load_motion_def(ramp={ramp}): the ramp must be > 0 s.")
    rows = _rows(path)
    if rows and _is_header(rows[0]):
        rows = rows[1:]
    if not rows:
        raise ValueError(f"{path}: no initial-state row ({', '.join(MOTION_INITIAL_COLUMNS)}).")
    ini_row, rest = rows[0], rows[1:]
    ini = _numbers(path, ini_row, MOTION_INITIAL_COLUMNS)
    if abs(ini[0]) >= 90.0:
        raise ValueError(f"{path} line {ini_row.line}, column 1 (ini lat (deg)): expected a latitude "
                         f"in (-90, 90); got {ini[0]:g}.")
    if rest and _is_header(rest[0]):
        rest = rest[1:]
    if not rest:
        raise ValueError(f"{path}: no motion commands after line {ini_row.line} "
                         f"(expected rows of {', '.join(MOTION_COLUMNS)}).")
    c = np.concatenate([ini[6:9] * DEG, ini[3:6]])  # yaw, pitch, roll [rad], v_b [m/s]
    _check_pitch(path, ini_row, c[1], 8, "ini pitch (deg)")
    t, starts, lengths, rates, deltas, visible = 0.0, [], [], [], [], []
    scale = np.array([DEG, DEG, DEG, 1.0, 1.0, 1.0])
    for row in rest:
        v = _numbers(path, row, MOTION_COLUMNS)
        kind, d, vis = v[0], v[7], v[8]
        if kind not in (1, 2, 3, 4, 5):
            raise ValueError(f"{path} line {row.line}, column 1 (command type): expected 1, 2, 3, 4 "
                             f"or 5; got {row.tokens[0]!r}.")
        if not d > 0:
            raise ValueError(f"{path} line {row.line}, column 8 (command duration (s)): expected a "
                             f"duration > 0 s; got {row.tokens[7]!r}.")
        if vis not in (0, 1):
            raise ValueError(f"{path} line {row.line}, column 9 (GPS visibility): expected 0 or 1; "
                             f"got {row.tokens[8]!r}.")
        cmd = v[1:7] * scale
        absolute_att = kind in (2, 4)
        absolute_vel = kind in (2, 5)
        if kind == 1:
            delta = cmd * d
        else:
            delta = np.concatenate([cmd[:3] - c[:3] if absolute_att else cmd[:3],
                                    cmd[3:] - c[3:] if absolute_vel else cmd[3:]])
        c = c + delta
        _check_pitch(path, row, c[1], 2, "pitch (deg)")
        starts.append(t)
        lengths.append(d)
        rates.append(kind == 1)
        deltas.append(delta)
        visible.append(bool(vis))
        t += d
    return MotionDef(origin=(float(ini[0] * DEG), float(ini[1] * DEG), float(ini[2])), duration=float(t),
                     c0=jnp.asarray(np.concatenate([ini[6:9] * DEG, ini[3:6]])),
                     t_start=jnp.asarray(starts), length=jnp.asarray(lengths),
                     is_rate=jnp.asarray(rates), delta=jnp.asarray(np.stack(deltas)),
                     visible=tuple(visible), ramp=float(ramp), source=path)


def _check_pitch(path, row, pitch, col, name):
    if abs(pitch) > MAX_PITCH_DEG * DEG:
        raise ValueError(f"{path} line {row.line}, column {col} ({name}): the pitch after this "
                         f"command is {np.degrees(pitch):.1f} deg; at most {MAX_PITCH_DEG:g} deg in "
                         f"magnitude is allowed (the Euler angles are singular at 90 deg).")


# ---- KF-GINS .nav truth ---------------------------------------------------------------------------
def load_nav_trajectory(path: str | os.PathLike[str]) -> NavTrajectory:
    """A :class:`NavTrajectory` through a KF-GINS ``.nav`` truth file (at least 4 records).

    Raises:
        FileNotFoundError / ValueError: from :func:`jaxnav.io.read_nav`, naming the file and
            line; ValueError if fewer than 4 records or the records span less than one second.
    """
    from scipy.interpolate import CubicSpline

    from ..io import read_nav

    path = os.fspath(path)
    nav = read_nav(path)
    if len(nav) < 4:
        raise ValueError(f"{path}: a .nav truth needs at least 4 records to interpolate; got {len(nav)}.")
    # Relative to the first record before adding weeks (week * 604800 + SOW is ~1e9 s, where a
    # float64 resolves only ~2e-7 s).
    knots = (np.asarray(nav.week) - nav.week[0]) * 604800.0 + (np.asarray(nav.t) - nav.t[0])
    if knots[-1] < 1.0:
        raise ValueError(f"{path}: the records span {knots[-1]:g} s; at least 1 s is needed.")
    euler = np.unwrap(np.asarray(nav.euler_rad), axis=0)
    values = np.concatenate([np.asarray(nav.vel_ned), euler], axis=1)
    spline = CubicSpline(knots, values, axis=0, bc_type="not-a-knot")
    coef = np.moveaxis(spline.c, 1, 0)  # (4, K-1, 6) -> (K-1, 4, 6)
    pos = np.stack([nav.lat_rad, nav.lon_rad, nav.h], axis=1)
    return NavTrajectory(origin=tuple(float(v) for v in pos[0]), duration=float(knots[-1]),
                         knots=jnp.asarray(knots), coef=jnp.asarray(coef), pos=jnp.asarray(pos),
                         t0_sow=float(nav.t[0]), week=int(nav.week[0]), source=path)


@functools.lru_cache(maxsize=16)
def _load_cached(path: str, mtime_ns: int, size: int):
    suffix = Path(path).suffix.lower()
    if suffix == ".nav":
        return load_nav_trajectory(path)
    return load_motion_def(path)


def load_trajectory(path: str | os.PathLike[str]) -> AbstractTrajectory:
    """A motion definition (``.csv`` or any other suffix) or a KF-GINS truth (``.nav``), read
    once per file version (cached on the path, modification time and size)."""
    path = os.path.abspath(os.fspath(path))
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"trajectory file {path}: no such file.") from None
    return _load_cached(path, st.st_mtime_ns, st.st_size)
