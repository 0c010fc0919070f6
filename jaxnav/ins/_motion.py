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

When the last command is a nonzero rate, the trajectory lasts ``ramp`` s beyond the sum of the
durations, so that its ramp-out completes inside it (``complete_final_ramp=False``: cut at the
sum). The channels are any real numbers (a tumble may take the pitch through 600 deg): the
attitude is the rotation ``C_b^n`` they define, regular everywhere; only the Euler angles
written out are singular at pitch +-90 deg (:func:`jaxnav.ins.euler_output`).

These are jaxnav's semantics (the default): each command takes its duration, a rate command
lags by ``ramp / 2`` (its rate ramps in and out smoothly, so the IMU rates stay continuous).
``semantics="gnss-ins-sim"`` follows gnss-ins-sim's own rules instead (:class:`GisMotion`:
durations as maxima, acceleration and angular-rate limits, convergence then the next command;
docs/guide/motion-files.md).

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
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._units import DEG
from ._rotation import dcm_from_euler
from ._trajectory import AbstractTrajectory, smoothstep, smoothstep_integral

__all__ = [
    "MotionDef",
    "NavTrajectory",
    "load_motion_def",
    "load_nav_trajectory",
    "load_trajectory",
    "MOTION_COLUMNS",
    "MOTION_INITIAL_COLUMNS",
    "MOTION_SEMANTICS",
    "GIS_MOBILITY",
    "GisMotion",
]

MOTION_INITIAL_COLUMNS = (
    "ini lat (deg)",
    "ini lon (deg)",
    "ini alt (m)",
    "ini vx_body (m/s)",
    "ini vy_body (m/s)",
    "ini vz_body (m/s)",
    "ini yaw (deg)",
    "ini pitch (deg)",
    "ini roll (deg)",
)
MOTION_COLUMNS = (
    "command type",
    "yaw (deg)",
    "pitch (deg)",
    "roll (deg)",
    "vx_body (m/s)",
    "vy_body (m/s)",
    "vz_body (m/s)",
    "command duration (s)",
    "GPS visibility",
)


class MotionDef(AbstractTrajectory):
    """A trajectory from motion commands (:func:`load_motion_def`; the module docstring has
    the exact definition). Angles in radians, times in seconds.

    Attributes:
        origin: ``(lat, lon, h)`` at ``t = 0`` (rad, rad, m).
        duration: the sum of the segment durations (plus ``ramp`` when the last command is a
            nonzero rate and its ramp-out is completed inside the file).
        c0: ``(6,)`` initial yaw, pitch, roll [rad] and body velocity [m/s].
        t_start, length: ``(K,)`` start and duration of each segment.
        is_rate: ``(K,)`` the segment is a rate command (type 1).
        delta: ``(K, 6)`` the change each segment adds.
        base: ``(K, 6)`` the sum of the changes of the segments before each one.
        visible: ``(K,)`` GNSS visibility of each segment.
        ramp: the rate commands' ramp [s].
        window: how many segments (the current one and those before it) can still be changing
            at a time inside a segment; the earlier ones are complete and enter through
            ``base``, so an evaluation costs ``O(window)`` and not ``O(K)``.
        source: the file it was read from.
    """

    origin: tuple[float, float, float]
    duration: float
    c0: Array
    t_start: Array
    length: Array
    is_rate: Array
    delta: Array
    base: Array
    visible: tuple[bool, ...] = eqx.field(static=True)
    ramp: float = eqx.field(static=True, default=1.0)
    window: int = eqx.field(static=True, default=2)
    source: str = eqx.field(static=True, default="")

    def channels(self, t):
        """``(yaw, pitch, roll, vx_b, vy_b, vz_b)`` at time ``t`` (scalar)."""
        K = self.t_start.shape[0]
        i = jnp.clip(jnp.searchsorted(self.t_start, t, side="right") - 1, 0, K - 1)
        j0 = jnp.maximum(i - (self.window - 1), 0)
        js = j0 + jnp.arange(self.window, dtype=j0.dtype)
        live = js <= i
        js = jnp.minimum(js, K - 1)
        a, d, r = self.t_start[js], self.length[js], self.ramp
        rate_g = (smoothstep_integral(t, a, r) - smoothstep_integral(t, a + d, r)) / d
        g = jnp.where(self.is_rate[js], rate_g, smoothstep(t, a, d))
        g = jnp.where(live, g, 0.0)
        return self.c0 + self.base[j0] + g @ self.delta[js]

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


def _window(starts, lengths, rates, ramp) -> int:
    """Smallest ``W`` such that, at any time inside segment ``i``, every segment before
    ``i - W + 1`` is complete: a target segment at its end, a rate segment ``ramp`` later."""
    starts = np.asarray(starts, dtype=float)
    done = starts + np.asarray(lengths, dtype=float) + np.where(np.asarray(rates), ramp, 0.0)
    latest = np.maximum.accumulate(done)  # latest completion among segments 0..l
    K = len(starts)
    for W in range(1, K):
        if np.all(latest[: K - W] <= starts[W:] + 1e-9):
            return W
    return max(K, 1)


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
        raise ValueError(
            f"{path} line {row.line}: expected {len(names)} comma-separated fields "
            f"({', '.join(names)}); got {len(row.tokens)}."
        )
    out = []
    for j, (tok, name) in enumerate(zip(row.tokens, names)):
        try:
            v = float(tok)
        except ValueError:
            v = float("nan")
        if not np.isfinite(v):
            raise ValueError(
                f"{path} line {row.line}, column {j + 1} ({name}): expected a finite number; got {tok!r}."
            )
        out.append(v)
    return np.asarray(out)


#: Motion semantics of :func:`load_motion_def`.
SEMANTICS = MOTION_SEMANTICS = ("jaxnav", "gnss-ins-sim")
#: gnss-ins-sim's built-in mobility ``high_mobility`` (gnss_ins_sim/sim/ins_sim.py):
#: acceleration [m/s^2], angular acceleration [rad/s^2], angular rate [rad/s].
GIS_MOBILITY = (1.0, 0.5, 2.0)


@dataclasses.dataclass(frozen=True)
class _Command:
    line: int
    kind: int
    cmd: np.ndarray  # (6,) yaw, pitch, roll [rad or rad/s], v_b [m/s or m/s^2]
    duration: float
    visible: bool


def _read(path: str):
    rows = _rows(path)
    if rows and _is_header(rows[0]):
        rows = rows[1:]
    if not rows:
        raise ValueError(f"{path}: no initial-state row ({', '.join(MOTION_INITIAL_COLUMNS)}).")
    ini_row, rest = rows[0], rows[1:]
    ini = _numbers(path, ini_row, MOTION_INITIAL_COLUMNS)
    if abs(ini[0]) >= 90.0:
        raise ValueError(
            f"{path} line {ini_row.line}, column 1 (ini lat (deg)): expected a latitude "
            f"in (-90, 90); got {ini[0]:g}."
        )
    if rest and _is_header(rest[0]):
        rest = rest[1:]
    if not rest:
        raise ValueError(
            f"{path}: no motion commands after line {ini_row.line} "
            f"(expected rows of {', '.join(MOTION_COLUMNS)})."
        )
    scale = np.array([DEG, DEG, DEG, 1.0, 1.0, 1.0])
    commands = []
    for row in rest:
        v = _numbers(path, row, MOTION_COLUMNS)
        kind, d, vis = v[0], v[7], v[8]
        if kind not in (1, 2, 3, 4, 5):
            raise ValueError(
                f"{path} line {row.line}, column 1 (command type): expected 1, 2, 3, 4 "
                f"or 5; got {row.tokens[0]!r}."
            )
        if not d > 0:
            raise ValueError(
                f"{path} line {row.line}, column 8 (command duration (s)): expected a "
                f"duration > 0 s; got {row.tokens[7]!r}."
            )
        if vis not in (0, 1):
            raise ValueError(
                f"{path} line {row.line}, column 9 (GPS visibility): expected 0 or 1; got {row.tokens[8]!r}."
            )
        commands.append(_Command(row.line, int(kind), v[1:7] * scale, float(d), bool(vis)))
    c0 = np.concatenate([ini[6:9] * DEG, ini[3:6]])  # yaw, pitch, roll [rad], v_b [m/s]
    origin = (float(ini[0] * DEG), float(ini[1] * DEG), float(ini[2]))
    return origin, c0, commands


def load_motion_def(
    path: str | os.PathLike[str],
    ramp: float = 1.0,
    *,
    semantics: str = "jaxnav",
    imu_rate: float | None = None,
    mobility=GIS_MOBILITY,
    complete_final_ramp: bool = True,
) -> AbstractTrajectory:
    """Read a motion-definition CSV (module docstring) into a trajectory.

    Args:
        path: the CSV file. The two header rows are optional (a row whose first field is not a
            number is a header); ``#`` starts a comment line.
        ramp: ``jaxnav`` semantics: seconds over which a rate command's rate ramps in and out.
        semantics: ``"jaxnav"`` (a :class:`MotionDef`: every command takes its duration) or
            ``"gnss-ins-sim"`` (a :class:`GisMotion`: gnss-ins-sim's rules, durations as maxima;
            docs/guide/motion-files.md).
        imu_rate: ``gnss-ins-sim`` semantics: the simulation rate [Hz] (the trajectory depends
            on it, as gnss-ins-sim's does); required there.
        mobility: ``gnss-ins-sim`` semantics: ``(max acceleration [m/s^2], max angular
            acceleration [rad/s^2], max angular rate [rad/s])``; default gnss-ins-sim's own.
        complete_final_ramp: ``jaxnav`` semantics: when the last command is a nonzero rate, the
            trajectory lasts ``ramp`` s longer, so that its ramp-out completes inside it (False:
            it ends at the sum of the durations, mid-ramp).

    Any attitude is accepted (the Euler angles are channels of the rotation, not its state;
    :func:`jaxnav.ins.euler_output` writes them out at the singularity).

    Raises:
        FileNotFoundError: naming the file.
        ValueError: naming the file, line, column and field: a count other than 9, something not
            a finite number, a command type other than 1-5, a duration that is not positive, a
            visibility other than 0 or 1, a latitude outside +-90 deg.
    """
    path = os.fspath(path)
    if not Path(path).is_file():
        raise FileNotFoundError(f"motion definition {path}: no such file.")
    if semantics not in SEMANTICS:
        raise ValueError(f"load_motion_def(semantics={semantics!r}): expected one of {', '.join(SEMANTICS)}.")
    origin, c0, commands = _read(path)
    if semantics == "gnss-ins-sim":
        if imu_rate is None or not imu_rate > 0:
            raise ValueError(
                f"{path}: gnss-ins-sim semantics need the simulation rate "
                f"(imu_rate > 0 Hz); got {imu_rate!r}."
            )
        mob = tuple(float(m) for m in mobility)
        if len(mob) != 3 or not all(m > 0 for m in mob):
            raise ValueError(
                f"load_motion_def(mobility={mobility!r}): expected three positive "
                "limits (m/s^2, rad/s^2, rad/s)."
            )
        return gis_motion(origin, c0, commands, float(imu_rate), mob, path)
    if not ramp > 0:
        raise ValueError(f"load_motion_def(ramp={ramp}): the ramp must be > 0 s.")
    c = c0.copy()
    t, starts, lengths, rates, deltas, visible = 0.0, [], [], [], [], []
    for com in commands:
        kind, cmd, d = com.kind, com.cmd, com.duration
        if kind == 1:
            delta = cmd * d
        else:
            absolute_att, absolute_vel = kind in (2, 4), kind in (2, 5)
            delta = np.concatenate(
                [cmd[:3] - c[:3] if absolute_att else cmd[:3], cmd[3:] - c[3:] if absolute_vel else cmd[3:]]
            )
        c = c + delta
        starts.append(t)
        lengths.append(d)
        rates.append(kind == 1)
        deltas.append(delta)
        visible.append(com.visible)
        t += d
    if complete_final_ramp and rates[-1] and np.any(deltas[-1] != 0.0):
        t += ramp  # the last rate's ramp-out ends inside the trajectory
    deltas = np.stack(deltas)
    base = np.concatenate([np.zeros((1, 6)), np.cumsum(deltas, axis=0)[:-1]])
    return MotionDef(
        origin=origin,
        duration=float(t),
        c0=jnp.asarray(c0),
        t_start=jnp.asarray(starts),
        length=jnp.asarray(lengths),
        is_rate=jnp.asarray(rates),
        delta=jnp.asarray(deltas),
        base=jnp.asarray(base),
        visible=tuple(visible),
        ramp=float(ramp),
        window=_window(starts, lengths, rates, ramp),
        source=path,
    )


# ---- gnss-ins-sim semantics -----------------------------------------------------------------------
# gnss-ins-sim (Aceinna), gnss_ins_sim/pathgen/pathgen.py, function path_gen: the command filter
# (alpha = 0.9), the PD attitude loop (kp = 5, kd = 10), the limits (``mobility``) and the
# convergence thresholds (1e-4 rad, 1e-4 m/s); parse_motion_def: the targets from the reached
# state. The rules as written here are in docs/guide/motion-files.md.
GIS_ALPHA = 0.9
GIS_KP, GIS_KD = 5.0, 10.0
GIS_ATT_TOL, GIS_VEL_TOL = 1e-4, 1e-4


class _GisPiece(AbstractTrajectory):
    """One IMU interval of a :class:`GisMotion`: Euler angles and body velocity linear in time."""

    origin: tuple[float, float, float]
    duration: float
    t0: Array
    att: Array
    att_dot: Array
    vel: Array
    vel_dot: Array

    def _att(self, t):
        a = self.att + self.att_dot * (t - self.t0)  # yaw, pitch, roll
        return dcm_from_euler(jnp.stack([a[2], a[1], a[0]]))

    def dcm_bn(self, t):
        return self._att(t)

    def vel_ned(self, t):
        return self._att(t) @ (self.vel + self.vel_dot * (t - self.t0))


class GisMotion(AbstractTrajectory):
    """A motion definition generated by gnss-ins-sim's rules (:func:`load_motion_def` with
    ``semantics="gnss-ins-sim"``) at the simulation rate ``rate_hz``.

    gnss-ins-sim steps the Euler angles and the body velocity with one rate each per simulation
    step; here they are linear inside each step (``att[k] + att_dot[k] (t - k dt)``, the same
    for ``vel_b``), a continuous trajectory whose exact IMU increments and position integral
    :func:`jaxnav.ins.simulate_truth` computes.

    Attributes:
        att, vel_b: ``(N+1, 3)`` yaw, pitch, roll [rad] and body velocity [m/s] at the steps.
        att_dot, vel_dot: ``(N, 3)`` their rates during each step.
        step_visible: ``(N,)`` GPS visibility of the command executing each step.
        step_command: ``(N,)`` index of that command in the file (its commands in order).
        rate_hz: the simulation rate.
    """

    origin: tuple[float, float, float]
    duration: float
    att: Array
    att_dot: Array
    vel_b: Array
    vel_dot: Array
    step_visible: Array
    step_command: Array
    rate_hz: float = eqx.field(static=True, default=100.0)
    source: str = eqx.field(static=True, default="")

    def interval(self, k, dt):
        k = jnp.asarray(k).astype(int)
        return _GisPiece(
            origin=self.origin,
            duration=self.duration,
            t0=k.astype(float) / self.rate_hz,
            att=self.att[k],
            att_dot=self.att_dot[k],
            vel=self.vel_b[k],
            vel_dot=self.vel_dot[k],
        )

    def _piece(self, t):
        n = self.att_dot.shape[0]
        return self.interval(jnp.clip(jnp.floor(t * self.rate_hz), 0, n - 1), None)

    def dcm_bn(self, t):
        return self._piece(t).dcm_bn(t)

    def vel_ned(self, t):
        return self._piece(t).vel_ned(t)

    def gnss_visible(self, t) -> np.ndarray:
        """The visibility of the command executing the step at ``t`` (the last at the end)."""
        t = np.asarray(t, dtype=float)
        vis = np.asarray(self.step_visible, dtype=bool)
        k = np.clip(np.round(t * self.rate_hz).astype(int), 0, len(vis) - 1)
        return vis[k] & (t >= 0.0) & (t <= self.duration + 1e-9)


@functools.partial(jax.jit, static_argnames=("n_max",))
def _gis_steps(c0, kinds, cmds, counts, visible, dt, mobility, n_max: int):
    """gnss-ins-sim's ``path_gen`` loop as one ``lax.scan`` over at most ``n_max`` steps.

    Returns per step (attitude, its rate, body velocity, its rate, visibility, command index,
    whether the step ran); steps after the last command are marked not run."""
    max_acc, max_dw, max_w = mobility[0], mobility[1], mobility[2]
    K = kinds.shape[0]
    a = GIS_ALPHA
    z3 = jnp.zeros(3)

    def step(carry, _):
        i, m, fresh, att, att_dot, vel, vel_dot, att_com, vel_com, vel_filt = carry
        active = i < K
        ii = jnp.minimum(i, K - 1)
        kind, cmd = kinds[ii], cmds[ii]
        # a new command: targets from the state reached (parse_motion_def), filter reset
        abs_att = (kind == 2) | (kind == 4)
        abs_vel = (kind == 2) | (kind == 5)
        att_com = jnp.where(fresh, jnp.where(abs_att, cmd[:3], att + cmd[:3]), att_com)
        vel_com = jnp.where(fresh, jnp.where(abs_vel, cmd[3:], vel + cmd[3:]), vel_com)
        vel_filt = jnp.where(fresh, vel, vel_filt)
        m = jnp.where(fresh, counts[ii], m)
        is_rate = kind == 1
        # type 1: first-order filter of the commanded rates
        att_dot_r = a * att_dot + (1.0 - a) * cmd[:3]
        vel_dot_r = a * vel_dot + (1.0 - a) * cmd[3:]
        # types 2-5: filtered velocity target, acceleration limit; PD attitude loop with
        # angular-acceleration and angular-rate limits
        vel_filt_t = a * vel_filt + (1.0 - a) * vel_com
        vel_dot_t = jnp.clip((vel_filt_t - vel) / dt, -max_acc, max_acc)
        dd = jnp.clip(GIS_KP * (att_com - att) - GIS_KD * att_dot, -max_dw, max_dw)
        att_dot_t = jnp.clip(att_dot + dd * dt, -max_w, max_w)
        complete = (
            ~is_rate
            & (jnp.linalg.norm(att - att_com) < GIS_ATT_TOL)
            & (jnp.linalg.norm(vel - vel_com) < GIS_VEL_TOL)
        )
        n_att_dot = jnp.where(is_rate, att_dot_r, att_dot_t)
        n_vel_dot = jnp.where(is_rate, vel_dot_r, vel_dot_t)
        n_vel_filt = jnp.where(is_rate, vel_filt, vel_filt_t)
        out = (att, n_att_dot, vel, n_vel_dot, visible[ii], ii, active)
        n_att = att + n_att_dot * dt
        n_vel = vel + n_vel_dot * dt
        m = m - 1
        done = complete | (m <= 0)
        n_att_dot = jnp.where(complete, z3, n_att_dot)  # a completed command stops its rates
        n_vel_dot = jnp.where(complete, z3, n_vel_dot)
        new = (
            jnp.where(done, i + 1, i),
            m,
            done,
            n_att,
            n_att_dot,
            n_vel,
            n_vel_dot,
            att_com,
            vel_com,
            n_vel_filt,
        )
        carry = jax.tree.map(lambda x, y: jnp.where(active, x, y), new, carry)
        return carry, out

    init = (jnp.asarray(0), jnp.asarray(0), jnp.asarray(True), c0[:3], z3, c0[3:], z3, c0[:3], c0[3:], c0[3:])
    _, outs = jax.lax.scan(step, init, None, length=n_max)
    return outs


def gis_motion(origin, c0, commands, rate_hz: float, mobility, source: str) -> GisMotion:
    """A :class:`GisMotion` from parsed commands (``_read``), at ``rate_hz``."""
    # path_gen: a command runs at most round(duration * rate) steps; one of 0 steps does nothing
    counts = np.array([round(c.duration * rate_hz) for c in commands], dtype=int)
    keep = counts > 0
    if not np.any(keep):
        raise ValueError(
            f"{source}: every command is shorter than half a simulation step "
            f"(1/{rate_hz:g} s); nothing to simulate."
        )
    idx = np.flatnonzero(keep)
    kinds = np.array([commands[i].kind for i in idx])
    cmds = np.stack([commands[i].cmd for i in idx])
    vis = np.array([commands[i].visible for i in idx])
    n_max = int(counts.sum())
    att, att_dot, vel, vel_dot, step_vis, step_cmd, ran = _gis_steps(
        jnp.asarray(c0),
        jnp.asarray(kinds),
        jnp.asarray(cmds),
        jnp.asarray(counts[keep]),
        jnp.asarray(vis),
        1.0 / rate_hz,
        jnp.asarray(mobility),
        n_max,
    )
    n = int(np.sum(np.asarray(ran)))
    dt = 1.0 / rate_hz
    att_end = att[n - 1] + att_dot[n - 1] * dt
    vel_end = vel[n - 1] + vel_dot[n - 1] * dt
    return GisMotion(
        origin=origin,
        duration=n * dt,
        att=jnp.concatenate([att[:n], att_end[None]]),
        att_dot=att_dot[:n],
        vel_b=jnp.concatenate([vel[:n], vel_end[None]]),
        vel_dot=vel_dot[:n],
        step_visible=step_vis[:n],
        step_command=jnp.asarray(idx)[step_cmd[:n]],
        rate_hz=float(rate_hz),
        source=source,
    )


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
    return NavTrajectory(
        origin=tuple(float(v) for v in pos[0]),
        duration=float(knots[-1]),
        knots=jnp.asarray(knots),
        coef=jnp.asarray(coef),
        pos=jnp.asarray(pos),
        t0_sow=float(nav.t[0]),
        week=int(nav.week[0]),
        source=path,
    )


@functools.lru_cache(maxsize=16)
def _load_cached(path: str, mtime_ns: int, size: int, semantics: str, imu_rate, mobility):
    suffix = Path(path).suffix.lower()
    if suffix == ".nav":
        return load_nav_trajectory(path)
    return load_motion_def(path, semantics=semantics, imu_rate=imu_rate, mobility=mobility)


def load_trajectory(
    path: str | os.PathLike[str],
    *,
    semantics: str = "jaxnav",
    imu_rate: float | None = None,
    mobility=GIS_MOBILITY,
) -> AbstractTrajectory:
    """A motion definition (``.csv`` or any other suffix; ``semantics``, ``imu_rate`` and
    ``mobility`` as :func:`load_motion_def`) or a KF-GINS truth (``.nav``), read once per file
    version (cached on the path, modification time, size and those arguments)."""
    path = os.path.abspath(os.fspath(path))
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"trajectory file {path}: no such file.") from None
    rate = None if semantics == "jaxnav" or imu_rate is None else float(imu_rate)
    return _load_cached(path, st.st_mtime_ns, st.st_size, semantics, rate, tuple(float(m) for m in mobility))
