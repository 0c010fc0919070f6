"""Initial alignment from the data: levelling on a static start, heading from GNSS velocity.

A low-cost gyro cannot find north (gyrocompassing needs a bias far below the Earth rate of
15 deg/h), so the attitude comes in two parts (Groves 2013, Sec. 5.6.2 and 14.4.1):

* **Levelling** (Groves eq. 5.101): while the vehicle stands still the accelerometers sense
  only ``f_b = -C_n^b g_n``, so with the mean specific force ``f`` over the static window
  ``roll = atan2(-f_y, -f_z)`` and ``pitch = atan2(f_x, sqrt(f_y^2 + f_z^2))``. An accelerometer
  bias ``b`` tilts the result by about ``b / g`` (1 mg: 0.06 deg); the filter refines it.
  The mean angular rate over the same window, less the Earth rate resolved in the levelled
  body frame, is an estimate of the gyro bias (the vibration noise averages down).
* **Heading from GNSS velocity**: once the vehicle moves faster than ``heading_speed``, its
  course over ground ``atan2(v_E, v_N)`` (circular mean over ``heading_window`` s) is taken as
  the body yaw. This assumes a land vehicle without sideslip whose body x axis points along
  the motion (the mounting rotation has already made it so), driving forward and straight
  while the course is taken.

The static window is found on the IMU itself (:func:`imu_rest`), with the GNSS speed as a
second opinion: the candidate is every IMU sample up to ``margin`` s before the first GNSS epoch
faster than ``static_speed`` (a hand turning a unit in place hardly moves its antenna, so the
GNSS alone cannot tell), and within it only the stretch where the angular rate and the specific
force stay at the sensor's noise level is levelled on (the variance test of the GLRT standstill
detector, Skog et al. 2010, applied per block against the noise floor of the same log). A
window cut short this way is reported (:attr:`Alignment.notes`, with the times and rates of the
motion); one shorter than ``min_static`` is refused, naming the rest it found.

The levelled roll and pitch belong to the static window; the platform may turn between its end
and the filter start (a unit picked up, a car pulling out), so they are carried to the start by
the bias-corrected gyro increments (``C_b^n(t) = C_b^n(t_0) prod exp([w_k dt_k]x)``, Groves
eq. 5.73 without the Earth and transport rates, which over the seconds between amount to
hundredths of a degree). A rotation about the vertical does not change the tilt, so the
unknown yaw at the static window does not matter; the yaw is the course at the heading epoch.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from jaxtyping import ArrayLike

from ..ins._earth import OMEGA_IE

__all__ = ["Alignment", "RestWindow", "align_static_heading", "imu_rest", "carry_tilt"]

#: Blocks of the rest test [s], the factor on the noise floor a block's spread may reach, and
#: the span [s] of the quietest stretch whose pooled spread is the floor.
REST_BLOCK = 0.25
REST_FACTOR = 3.0
REST_FLOOR_SPAN = 1.0


@dataclasses.dataclass(frozen=True)
class Alignment:
    """The result of :func:`align_static_heading` (SI, radians).

    Attributes:
        roll, pitch: From levelling [rad]. yaw: Course over ground [rad].
        gyro_bias: Static mean angular rate less the Earth rate, body axes [rad/s].
        static_start, static_end: The levelling window [s].
        heading_time: Time of the first epoch used for the heading [s].
        heading_speed: Mean horizontal speed over the heading window [m/s].
        search: With ``alignheading: search``, the :class:`jaxnav.nav.HeadingSearch` that
            replaced ``yaw`` (``None``: the yaw is the course).
        arw, vrw: White-noise densities measured on the static window, per body axis
            [rad/sqrt(s), m/s/sqrt(s)]: the spread of block mean rates times sqrt(block)
            (:func:`_static_noise`; engine vibration included). A lower bound for
            ``imunoise.arw``/``vrw`` on this platform; ``None`` when the window is too short
            (``noise_note`` says why).
        level_roll, level_pitch: Roll and pitch levelled on the static window [rad] (``roll``,
            ``pitch`` are these carried to ``carried_to``, :func:`carry_tilt`).
        carried_to: The time the attitude holds for [s] (``None``: the static window's end).
        rest: The :class:`RestWindow` the IMU test found (``None`` when not run).
        notes: What the rest test changed, in words (times, rates), for the terminal.
        noise_note: Why ``arw``/``vrw`` are ``None`` (else ``None``).
        span: Length of the static window [s].
    """

    roll: float
    pitch: float
    yaw: float
    gyro_bias: np.ndarray
    static_start: float
    static_end: float
    heading_time: float
    heading_speed: float
    search: object = None
    arw: np.ndarray | None = None
    vrw: np.ndarray | None = None
    level_roll: float | None = None
    level_pitch: float | None = None
    carried_to: float | None = None
    rest: RestWindow | None = None
    notes: tuple = ()
    noise_note: str | None = None
    span: float = 0.0

    @property
    def euler(self) -> np.ndarray:
        """``[roll, pitch, yaw]`` [rad]."""
        return np.array([self.roll, self.pitch, self.yaw])


def format_below(x: float, limit: float) -> str:
    """``x`` with as many decimals as it takes to show that it is below ``limit`` (rounded
    down): 1.95 against 2.0 is ``"1.9"``, never ``"2.0"``; at least one decimal."""
    for d in range(1, 7):
        v = math.floor(x * 10**d) / 10**d
        if v < limit:
            return f"{v:.{d}f}"
    return f"{x:.6g}"


@dataclasses.dataclass(frozen=True)
class RestWindow:
    """What :func:`imu_rest` found on a candidate static stretch (SI).

    Attributes:
        start, end: The rest stretch levelled on [s] (``(t - dt, t]`` of its samples).
        candidate: ``(start, end)`` of the stretch that was tested [s].
        gyro_noise, accel_noise: Per-axis noise floor of one sample [rad/s, m/s^2]: the pooled
            standard deviation of the quietest :data:`REST_FLOOR_SPAN` s (:func:`_noise_floor`).
        moving: ``(t0, t1, rate)`` per stretch of blocks that failed the test: its times [s]
            and the largest deviation of the angular rate from the rest mean there [rad/s].
        longest: ``(start, end)`` of the longest rest stretch [s] (``None``: none).
    """

    start: float
    end: float
    candidate: tuple
    gyro_noise: np.ndarray
    accel_noise: np.ndarray
    moving: tuple = ()
    longest: tuple | None = None

    @property
    def span(self) -> float:
        return self.end - self.start


def imu_rest(
    t: ArrayLike,
    dtheta: ArrayLike,
    dvel: ArrayLike,
    dt: ArrayLike,
    *,
    block: float = REST_BLOCK,
    factor: float = REST_FACTOR,
    min_span: float = 0.0,
) -> RestWindow:
    """The last stretch of ``t`` at rest according to the IMU (NumPy; increments over ``(t -
    dt, t]``, body axes).

    The samples are cut into ``block``-second blocks. A block is at rest when, on every axis,
    the standard deviation of its angular rates is at most ``factor`` times the log's own noise
    floor (the pooled spread of its quietest
    :data:`REST_FLOOR_SPAN` s, :func:`_noise_floor`: the variance part of the GLRT standstill
    test, Skog et al. 2010, with the noise measured instead of configured). A rest stretch also ends where its
    mean specific force has drifted by more than ``factor`` floors from the stretch's first
    block (a slow tilt). Of the stretches, the last one lasting ``min_span`` is returned (the
    one nearest the filter start), else the longest.
    """
    t, dt = np.asarray(t, float), np.asarray(dt, float)
    dtheta, dvel = np.asarray(dtheta, float), np.asarray(dvel, float)
    safe = np.where(dt > 0, dt, np.inf)[:, None]
    w, f = dtheta / safe, dvel / safe
    t0 = float(t[0] - dt[0])
    k = np.floor((t - t0) / block + 1e-9).astype(int)
    nb = int(k.max()) + 1
    cnt = np.bincount(k, minlength=nb).astype(float)

    def moments(x):
        m = np.stack([np.bincount(k, x[:, i], nb) for i in range(3)], 1) / np.maximum(cnt, 1)[:, None]
        m2 = np.stack([np.bincount(k, x[:, i] ** 2, nb) for i in range(3)], 1) / np.maximum(cnt, 1)[:, None]
        var = np.maximum(m2 - m**2, 0.0) * (cnt / np.maximum(cnt - 1, 1))[:, None]
        return m, np.sqrt(var)

    mw, sw = moments(w)
    mf, sf = moments(f)
    full = cnt >= 3
    if not np.any(full):
        full = cnt >= 1
    part = ~full  # a partial block (the last one) goes with the block before it
    floor_w, floor_f = _noise_floor(sw, cnt, full, block), _noise_floor(sf, cnt, full, block)
    tiny = 1e-12
    # the rotation test: the angular-rate spread of the block (a vibration of the specific
    # force with a steady mean, e.g. footsteps nearby, does not disturb the levelling; the
    # drift test below watches the mean)
    quiet = full & np.all(sw <= factor * floor_w + tiny, axis=1)
    for b in np.flatnonzero(part):
        quiet[b] = bool(quiet[b - 1]) if b > 0 else False
    # stretches of quiet blocks, split where the mean specific force drifts (a slow tilt)
    runs, a = [], None
    for b in range(nb):
        if quiet[b] and a is not None and np.any(np.abs(mf[b] - mf[a]) > factor * floor_f + tiny):
            runs.append((a, b))
            a = b
        elif quiet[b] and a is None:
            a = b
        elif not quiet[b] and a is not None:
            runs.append((a, b))
            a = None
    if a is not None:
        runs.append((a, nb))
    edges = lambda a, b: (t0 + a * block, min(t0 + b * block, float(t[-1])))  # noqa: E731
    spans = [(edges(a, b), a, b) for a, b in runs]
    longest = max(spans, key=lambda r: r[0][1] - r[0][0]) if spans else None
    long_enough = [r for r in spans if r[0][1] - r[0][0] >= min_span - 1e-9]
    chosen = long_enough[-1] if long_enough else longest
    rest_mean = (
        (
            np.sum(mw[chosen[1] : chosen[2]] * cnt[chosen[1] : chosen[2], None], 0)
            / cnt[chosen[1] : chosen[2]].sum()
        )
        if chosen
        else np.median(mw, 0)
    )
    moving, a = [], None
    for b in range(nb + 1):
        inside = b < nb and not quiet[b] and cnt[b] > 0
        if inside and a is None:
            a = b
        elif not inside and a is not None:
            sel = (k >= a) & (k < b)
            rate = float(np.max(np.abs(w[sel] - rest_mean)))
            moving.append((*edges(a, b), rate))
            a = None
    if chosen is None:
        return RestWindow(
            start=t0,
            end=t0,
            candidate=(t0, float(t[-1])),
            gyro_noise=floor_w,
            accel_noise=floor_f,
            moving=tuple(moving),
            longest=None,
        )
    return RestWindow(
        start=chosen[0][0],
        end=chosen[0][1],
        candidate=(t0, float(t[-1])),
        gyro_noise=floor_w,
        accel_noise=floor_f,
        moving=tuple(moving),
        longest=longest[0],
    )


def _noise_floor(sd, cnt, full, block, span: float = REST_FLOOR_SPAN):
    """Per-axis noise of one sample at rest: the pooled standard deviation of the quietest
    ``span`` seconds of consecutive blocks (the smallest mean variance over a sliding run of
    blocks; pooled over about ``span`` s of samples, so its sampling error is small), or of all
    blocks when there are fewer."""
    m = max(1, int(round(span / block)))
    var = np.where(full[:, None], sd**2 * np.maximum(cnt - 1, 0)[:, None], 0.0)
    dof = np.where(full, np.maximum(cnt - 1, 0), 0).astype(float)
    if len(cnt) <= m:
        return np.sqrt(var.sum(0) / max(dof.sum(), 1.0))
    cv = np.concatenate([np.zeros((1, 3)), np.cumsum(var, 0)])
    cd = np.concatenate([[0.0], np.cumsum(dof)])
    sv, sd_ = cv[m:] - cv[:-m], cd[m:] - cd[:-m]
    ok = sd_ >= 0.5 * m * np.median(cnt[full]) if np.any(full) else sd_ > 0
    pooled = sv[ok] / sd_[ok, None]
    return np.sqrt(pooled.min(axis=0))


def carry_tilt(
    roll: float, pitch: float, dtheta: ArrayLike, dt: ArrayLike, rate: ArrayLike
) -> tuple[float, float]:
    """Roll and pitch [rad] after the body turned by the increments ``dtheta (N, 3)`` [rad]
    less ``rate (3,)`` [rad/s] times ``dt (N,)`` (the gyro bias and the Earth rate seen at
    rest): ``C_b^n <- C_b^n exp([dtheta - rate dt]x)`` (module docstring; the yaw is set to 0,
    which does not change the tilt)."""
    from scipy.spatial.transform import Rotation

    inc = np.asarray(dtheta, float) - np.outer(np.asarray(dt, float), np.asarray(rate, float))
    C = Rotation.from_euler("ZYX", [0.0, pitch, roll])
    for r in Rotation.from_rotvec(inc):  # body-frame increments, composed on the right
        C = C * r
    _, p, r = C.as_euler("ZYX")
    return float(r), float(p)


def _fmt_deg_s(x) -> str:
    return f"{math.degrees(float(x)):.3g} deg/s"


def align_static_heading(
    t_imu: ArrayLike,
    dtheta: ArrayLike,
    dvel: ArrayLike,
    dt: ArrayLike,
    t_gnss: ArrayLike,
    vel_ned: ArrayLike,
    lat: float,
    *,
    heading_from: float = -math.inf,
    static_speed: float = 0.2,
    heading_speed: float = 1.0,
    heading_window: float = 1.0,
    margin: float = 1.0,
    min_static: float = 5.0,
    yaw_offset: float = 0.0,
    rest_test: bool = True,
    carry_to: float | None = None,
) -> Alignment:
    """Level on the static start and take the heading from GNSS velocity (module docstring).

    Args:
        t_imu (N,), dtheta (N, 3) [rad], dvel (N, 3) [m/s], dt (N,) [s]: IMU increments in the
            body frame (forward-right-down) over ``(t - dt, t]``.
        t_gnss (M,) [s], vel_ned (M, 3) [m/s]: GNSS epochs and their NED velocities.
        lat: Latitude [rad] (for the Earth rate).
        heading_from: Take the heading from the first epoch at or after this time (and after
            the static window) faster than ``heading_speed``.
        static_speed, heading_speed [m/s], heading_window, margin, min_static [s]: The
            thresholds of the module docstring; the static window must last ``min_static``.
        yaw_offset: Body yaw minus the course [rad] (0 when the body x axis points along the
            motion).
        rest_test: Level only on the stretch the IMU shows at rest (:func:`imu_rest`); False:
            on the whole GNSS-static candidate.
        carry_to: Carry the levelled roll and pitch to this time (:func:`carry_tilt`; the
            filter start); ``None``: they hold for the static window.

    Raises:
        ValueError: If the GNSS never shows motion, the rest found is shorter than
            ``min_static`` (the message names the candidate, the motion the IMU saw in it and
            the longest rest), or no epoch after it is faster than ``heading_speed``.
    """
    t_imu, dt = np.asarray(t_imu, float), np.asarray(dt, float)
    dtheta, dvel = np.asarray(dtheta, float), np.asarray(dvel, float)
    t_gnss, vel_ned = np.asarray(t_gnss, float), np.asarray(vel_ned, float)
    speed = np.hypot(vel_ned[:, 0], vel_ned[:, 1])
    moving = np.flatnonzero((speed > static_speed) & (t_gnss > t_imu[0]))
    if moving.size == 0:
        raise ValueError(
            f"alignment: the GNSS speed never exceeds {static_speed} m/s after the "
            "IMU starts; no heading can be taken from the velocity"
        )
    t_move = float(t_gnss[moving[0]])
    static = t_imu <= t_move - margin
    span = float(np.sum(dt[static]))
    until = f"t = {t_move:.3f} s (GNSS speed > {static_speed} m/s, less alignmargin {margin:g} s)"
    if span < min_static:
        raise ValueError(
            f"alignment: only {format_below(span, min_static)} s of IMU data before "
            f"the platform moves at {until}; levelling needs at least "
            f"{min_static:.1f} s at rest (alignminstatic)"
        )
    rest, notes = None, []
    if rest_test:
        idx = np.flatnonzero(static)
        rest = imu_rest(t_imu[idx], dtheta[idx], dvel[idx], dt[idx], min_span=min_static)
        long_rest = rest.longest is not None and rest.span >= min_static - 1e-9
        if rest.moving:
            shown = "; ".join(f"{a:.2f}-{b:.2f} s up to {_fmt_deg_s(r)}" for a, b, r in rest.moving[:3])
            more = f" and {len(rest.moving) - 3} more" if len(rest.moving) > 3 else ""
            noise = ", ".join(f"{math.degrees(v):.2g}" for v in rest.gyro_noise)
            what = (
                f"levelling on the rest at {rest.start:.2f}-{rest.end:.2f} s only" if long_rest else "refused"
            )
            notes.append(
                f"the GNSS shows no motion before {until}, but the IMU shows the "
                f"platform turning or shaken at {shown}{more} (angular-rate noise at "
                f"rest {noise} deg/s per sample, axes x, y, z): {what}"
            )
        if not long_rest:
            longest = (
                "no stretch at rest"
                if rest.longest is None
                else f"the longest rest is {rest.longest[0]:.2f}-{rest.longest[1]:.2f} s "
                f"({format_below(rest.longest[1] - rest.longest[0], min_static)} s)"
            )
            raise ValueError(
                f"alignment: {notes[0] if notes else 'no rest found'}; {longest}, "
                f"levelling needs at least {min_static:.1f} s at rest "
                "(alignminstatic; lower it to level on a shorter rest, or start "
                "the log with the platform at rest)"
            )
        static = static & (t_imu > rest.start + 1e-9) & (t_imu <= rest.end + 1e-9)
        span = float(np.sum(dt[static]))
    f = dvel[static].sum(axis=0) / span
    w = dtheta[static].sum(axis=0) / span
    roll = math.atan2(-f[1], -f[2])
    pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
    static_end = float(t_imu[static][-1])
    start = max(t_move, float(heading_from))
    fast = np.flatnonzero((t_gnss >= start) & (speed >= heading_speed))
    if fast.size == 0:
        raise ValueError(
            f"alignment: no GNSS epoch after t = {start:.3f} s is faster than "
            f"{heading_speed} m/s; no heading can be taken from the velocity"
        )
    t_h = float(t_gnss[fast[0]])
    win = (t_gnss >= t_h) & (t_gnss <= t_h + heading_window) & (speed >= heading_speed)
    course = np.arctan2(vel_ned[win, 1], vel_ned[win, 0])
    yaw = math.atan2(float(np.mean(np.sin(course))), float(np.mean(np.cos(course))))
    yaw = math.remainder(yaw + yaw_offset, 2.0 * math.pi)
    # Earth rate in the body frame: C_n^b w_ie^n with C_b^n = R_z(yaw) R_y(pitch) R_x(roll).
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    C_bn = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    w_ie_n = OMEGA_IE * np.array([math.cos(lat), 0.0, -math.sin(lat)])
    arw, vrw, noise_note = _static_noise(
        t_imu[static], dtheta[static], dvel[static], dt[static], with_reason=True
    )
    r_c, p_c = roll, pitch
    if carry_to is not None and carry_to > static_end:
        seg = (t_imu > static_end) & (t_imu <= carry_to)
        r_c, p_c = carry_tilt(roll, pitch, dtheta[seg], dt[seg], w)
    return Alignment(
        roll=r_c,
        pitch=p_c,
        yaw=yaw,
        gyro_bias=w - C_bn.T @ w_ie_n,
        static_start=float(t_imu[static][0] - dt[static][0]),
        static_end=static_end,
        heading_time=t_h,
        heading_speed=float(np.mean(speed[win])),
        arw=arw,
        vrw=vrw,
        level_roll=roll,
        level_pitch=pitch,
        carried_to=None if carry_to is None else float(carry_to),
        rest=rest,
        notes=tuple(notes),
        noise_note=noise_note,
        span=span,
    )


#: The static noise needs this many blocks of at least this many samples.
NOISE_MIN_BLOCKS = 5
NOISE_MIN_SAMPLES = 4


def _static_noise(t, dtheta, dvel, dt, block: float | None = None, with_reason: bool = False):
    """Per-axis white-noise densities from a static stretch: the standard deviation of the
    ``block``-second mean rates (each block's increments over its own duration) times
    ``sqrt(block)`` (the Allan deviation at ``block`` for white noise; IEEE Std 952, which
    holds for any block length). ``block`` defaults to 1 s on a stretch of 10 s or more, else to
    a tenth of the stretch, so a short rest still gives a measurement. ``(None, None)`` (and,
    ``with_reason``, why) for fewer than :data:`NOISE_MIN_BLOCKS` blocks of
    :data:`NOISE_MIN_SAMPLES` samples."""
    n_s = len(t)
    span = float(np.sum(dt)) if n_s else 0.0
    if block is None:
        block = 1.0 if span >= 10.0 else span / 10.0
    why = None
    if n_s == 0 or block <= 0:
        why = "the static window holds no IMU samples"
    else:
        k = np.floor((t - (t[0] - dt[0])) / block + 1e-9).astype(int)
        n = int(k.max()) if len(k) else 0  # the last, partial block is dropped
        per = n_s / max(span / block, 1.0)
        if n < NOISE_MIN_BLOCKS or per < NOISE_MIN_SAMPLES:
            why = (
                f"the static window ({span:.3g} s, {n_s} IMU samples) is too short for "
                f"{NOISE_MIN_BLOCKS} blocks of {NOISE_MIN_SAMPLES} samples"
            )
    if why is not None:
        return (None, None, why) if with_reason else (None, None)
    sel = k < n
    span_b = np.bincount(k[sel], dt[sel], n)[:, None]
    th = np.stack([np.bincount(k[sel], dtheta[sel, i], n) for i in range(3)], axis=1) / span_b
    dv = np.stack([np.bincount(k[sel], dvel[sel, i], n) for i in range(3)], axis=1) / span_b
    scale = np.sqrt(span_b.mean())
    arw, vrw = th.std(axis=0, ddof=1) * scale, dv.std(axis=0, ddof=1) * scale
    return (arw, vrw, None) if with_reason else (arw, vrw)
