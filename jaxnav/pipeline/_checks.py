"""Sensor-fault and unit self-checks of a run, from the evidence the run already has.

Each check returns a :class:`jaxnav.pipeline.Check`; a failed one names the sensor or axis and
the likely cause, and ``jaxnav run`` exits with status 3 (``docs/guide/faults-checks.md``).

* Rest blocks: 1 s blocks of the IMU window whose specific force is steady (per-axis standard
  deviation below :data:`QUIET_REL` of its norm: a ratio, so data in the wrong units still
  count) and, where GNSS epochs are near, whose GNSS speed is below :data:`REST_SPEED`
  (without GNSS epochs, the steady blocks from the start of a run that starts at rest, as long
  as the specific force keeps its direction).
* ``specific_force``: the low (10th-percentile) specific-force norm of the steady blocks
  against normal gravity (at rest, and in any unaccelerated motion, ``|f| = g``; turns and
  accelerations only raise it): catches an accelerometer in g instead of m/s^2, also in pure
  inertial navigation.
* ``gyro_at_rest``: the mean angular rate over the rest blocks against the Earth rate plus three
  initial gyro-bias sigmas (``initbgstd``) and the white noise of the mean: catches a gyro in
  deg/s instead of rad/s (57 times too large).
* ``tilt_at_rest``: roll and pitch of the IMU at rest, levelled from the mean specific force
  (Groves 2013, Eq. 5.101), or the alignment's: a vehicle stands nearly level, so a large tilt
  means a wrong mounting (``imumount``) or axis order.
* ``yaw_rate``: the heading change that the gyros measure between consecutive fixes (the
  Euler-angle rate ``dpsi = (sin(roll) dtheta_y + cos(roll) dtheta_z) / cos(pitch)``, with
  the solution's roll and pitch and the initial bias removed) against the change of the GNSS
  course over ground, while moving: the least-squares gain should be 1, within
  :data:`YAW_GAIN_TOLERANCE` plus what three initial gyro-bias sigmas (``initbgstd``) can move
  it. Catches a stuck or dead yaw gyro (gain near 0), gyro units (57), a flipped axis (-1).
* ``nis_and_rejections``: the mean NIS of the applied fixes and the fraction the gate rejected,
  each as a fraction of its own limit (:data:`jaxnav.pipeline.NIS_FACTOR`,
  :data:`jaxnav.pipeline.MAX_REJECTED`), summed: both near their limits at once fail together.
* ``nees`` (with ``--truth``): the time-averaged NEES of the 9 navigation states after 30 s
  against :data:`NEES_FACTOR` times its expectation 9.

Everything here is NumPy on arrays the run already holds; no filter is run again.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import ins
from .._units import DEG_PER_H
from ..ins import STATE

__all__ = [
    "sensor_checks",
    "truth_checks",
    "rest_blocks",
    "QUIET_REL",
    "REST_SPEED",
    "SF_TOLERANCE",
    "MAX_TILT_DEG",
    "YAW_GAIN_TOLERANCE",
    "MIN_TURN_DEG",
    "NEES_FACTOR",
    "imu_checks",
]

#: A 1 s block is steady when each axis's specific-force standard deviation is below this
#: fraction of the block's specific-force norm.
QUIET_REL = 0.02
#: A block is at rest when the GNSS speed near it is below this [m/s].
REST_SPEED = 0.3
#: The low specific-force norm may differ from gravity by this fraction of g, plus three
#: initial accelerometer-bias sigmas.
SF_TOLERANCE = 0.05
#: Largest roll or pitch [deg] of the IMU at rest (the CLI's levelling warning: the same limit).
MAX_TILT_DEG = 20.0
#: The yaw-rate gain (gyro heading change over GNSS course change) may be 1 +- this.
YAW_GAIN_TOLERANCE = 0.3
#: The yaw-rate check needs this much GNSS course change [deg] while moving.
MIN_TURN_DEG = 90.0
#: Speed [m/s] above which the GNSS course is used.
MIN_COURSE_SPEED = 3.0
#: The time-averaged NEES of the 9 navigation states may be at most this many times 9.
NEES_FACTOR = 5.0
_BLOCK_S = 1.0
_REST_TURN_DEG = 0.5
_MIN_REST_S = 5.0
_AXES = "xyz"


def _check(name, ok, value, limit, message=""):
    from ._run import Check  # the record type of _run.self_checks

    return Check(name, bool(ok), value, limit, "" if ok else message)


def _rates(window):
    """Per-sample angular rate [rad/s] and specific force [m/s^2], and the measured samples
    (bridged ones left out)."""
    dt = np.where(window.dt > 0, window.dt, np.inf)[:, None]
    real = np.ones(len(window.t), bool) if window.noise_scale is None else window.noise_scale <= 1.0
    return window.dtheta / dt, window.dvel / dt, real & (window.dt > 0)


def _blocks(t, n):
    """Indices of consecutive blocks of ``n`` samples."""
    k = len(t) // n
    return np.arange(k * n).reshape(k, n)


def _radii(lat):
    """Meridian and prime-vertical radii [m] at each latitude (:func:`jaxnav.ins.radii`)."""
    rm, rn = jax.vmap(ins.radii)(jnp.asarray(lat))
    return np.asarray(rm), np.asarray(rn)


def _gnss_speed(problem):
    """``(t, horizontal speed)`` of every GNSS epoch of the run (the file's velocities, else
    central differences of the positions), or ``None``."""
    ep = problem.gnss
    if ep is None or len(ep.gnss) < 3:
        return None
    g = ep.gnss
    if g.vel_ned is not None:
        return g.t, np.hypot(g.vel_ned[:, 0], g.vel_ned[:, 1])
    rm, rn = _radii(g.lat_rad)
    n = (g.lat_rad - g.lat_rad[0]) * (rm + g.h)
    e = (g.lon_rad - g.lon_rad[0]) * (rn + g.h) * np.cos(g.lat_rad)
    return g.t, np.hypot(np.gradient(n, g.t), np.gradient(e, g.t))


def rest_blocks(problem) -> dict:
    """The steady and rest blocks of the window (module docstring).

    Returns:
        dict with ``f`` (K, 3) mean specific force and ``w`` (K, 3) mean angular rate of each
        block, ``steady`` and ``rest`` (K,) masks, and ``seconds`` (K,) the block lengths.
    """
    w = problem.window
    omega, f, real = _rates(w)
    n = max(2, int(round(_BLOCK_S / float(np.median(w.dt)))))
    idx = _blocks(w.t, n)
    if len(idx) == 0:
        z = np.zeros((0, 3))
        return dict(f=z, w=z, steady=np.zeros(0, bool), rest=np.zeros(0, bool), seconds=np.zeros(0))
    fb, wb = f[idx], omega[idx]
    f_mean, w_mean = fb.mean(axis=1), wb.mean(axis=1)
    norm = np.linalg.norm(f_mean, axis=1)
    steady = np.all(fb.std(axis=1) < QUIET_REL * norm[:, None], axis=1) & np.all(real[idx], axis=1)
    speed = _gnss_speed(problem)
    tb = w.t[idx]
    if speed is not None:
        ts, v = speed
        near = np.searchsorted(ts, tb.mean(axis=1))
        lo, hi = np.clip(near - 1, 0, len(ts) - 1), np.clip(near, 0, len(ts) - 1)
        close = (np.abs(ts[lo] - tb.mean(axis=1)) <= 1.5) | (np.abs(ts[hi] - tb.mean(axis=1)) <= 1.5)
        slow = np.maximum(v[lo], v[hi]) < REST_SPEED
        rest = steady & close & slow
    else:  # no GNSS: the steady blocks from the start of a run that starts at rest, while
        # the specific force keeps its direction (an acceleration tilts it by atan(a / g))
        still_start = np.linalg.norm(problem.init.vel) < REST_SPEED
        u = f_mean / np.maximum(norm, 1e-300)[:, None]
        same = u @ u[0] > math.cos(math.radians(_REST_TURN_DEG))
        rest = (np.cumprod(steady & same) > 0) & still_start
    return dict(f=f_mean, w=w_mean, steady=steady, rest=rest, seconds=np.sum(w.dt[idx], axis=1))


def _gravity(problem) -> float:
    return float(ins.gravity(jnp.asarray(problem.init.pos[0]), jnp.asarray(problem.init.pos[2])))


def _specific_force(problem, rb) -> list:
    si = problem.si
    steady = rb["steady"]
    if steady.sum() < 5:
        return []
    g = _gravity(problem)
    low = float(np.percentile(np.linalg.norm(rb["f"][steady], axis=1), 10))
    tol = SF_TOLERANCE * g + 3.0 * float(np.linalg.norm(si.initbastd))
    ok = abs(low - g) <= tol
    ratio = low / g
    why = (
        " (about 1/9.81: the accelerometer is probably in g instead of m/s^2)"
        if abs(ratio * 9.80665 - 1) < 0.1
        else " (about 9.81: the accelerometer is probably in m/s^2 where g was expected)"
        if abs(ratio / 9.80665 - 1) < 0.1
        else ""
    )
    msg = (
        f"accelerometer: the specific force of the steady parts of {si.imupath} is "
        f"{low:.4g} m/s^2 = {ratio:.3g} g, but at rest (and in any unaccelerated motion) it "
        f"is gravity, {g:.4f} m/s^2{why}; check the accelerometer units and scale (IMU file "
        "columns 5-7 are velocity increments [m/s])"
    )
    return [_check("specific_force", ok, low, f"{g:.4f} +- {tol:.3g} m/s^2", msg)]


def _gyro_at_rest(problem, rb) -> list:
    si = problem.si
    rest = rb["rest"]
    seconds = float(rb["seconds"][rest].sum())
    if seconds < _MIN_REST_S:
        return []
    mean = np.sum(rb["w"][rest] * rb["seconds"][rest, None], axis=0) / seconds
    rate = float(np.linalg.norm(mean))
    noise = 3.0 * float(np.linalg.norm(si.arw)) / math.sqrt(seconds)
    limit = ins.OMEGA_IE + 3.0 * float(np.linalg.norm(si.initbgstd)) + noise
    ok = rate <= limit
    axis = _AXES[int(np.argmax(np.abs(mean)))]
    why = (
        "divided by 57.3 it would be within the limit: the gyro is probably in deg/s (or "
        "deg) instead of rad/s"
        if rate * math.pi / 180.0 <= limit
        else f"a gyro bias (largest on {axis}) far beyond initbgstd, or gyro units/scale"
    )
    msg = (
        f"gyro: at rest ({seconds:.0f} s) it reads {rate / DEG_PER_H:.4g} deg/h "
        f"({', '.join(f'{v / DEG_PER_H:.3g}' for v in mean)} on x, y, z), but the Earth "
        f"turns at 15.04 deg/h and initbgstd allows {3 * np.linalg.norm(si.initbgstd) / DEG_PER_H:.3g} "
        f"deg/h more: {why}"
    )
    return [_check("gyro_at_rest", ok, rate / DEG_PER_H, f"<= {limit / DEG_PER_H:.4g} deg/h", msg)]


def _tilt_at_rest(problem, rb) -> list:
    al = problem.alignment
    if al is not None:
        roll, pitch, where = (
            float(np.degrees(al.euler[0])),
            float(np.degrees(al.euler[1])),
            f"the alignment's levelling over {al.static_start:.2f}-{al.static_end:.2f} s",
        )
    else:
        rest = rb["rest"]
        if rb["seconds"][rest].sum() < _MIN_REST_S:
            return []
        f = rb["f"][rest].mean(axis=0)
        roll = math.degrees(math.atan2(-f[1], -f[2]))  # Groves Eq. 5.101
        pitch = math.degrees(math.atan2(f[0], math.hypot(f[1], f[2])))
        where = "the mean specific force at rest"
    worst = max(abs(roll), abs(pitch))
    ok = worst <= MAX_TILT_DEG
    msg = (
        f"IMU mounting: {where} gives roll {roll:.1f}, pitch {pitch:.1f} deg, but a vehicle "
        f"at rest stands nearly level (limit {MAX_TILT_DEG:g} deg): the IMU mounting "
        "(imumount) or the IMU axes (forward-right-down) are probably wrong"
    )
    return [_check("tilt_at_rest", ok, worst, f"<= {MAX_TILT_DEG:g} deg", msg)]


def _course(fixes):
    """Course over ground [rad] and horizontal speed [m/s] at each used fix."""
    if fixes.vel is not None:
        vn, ve = fixes.vel[:, 0], fixes.vel[:, 1]
    else:
        lat, h = fixes.pos[:, 0], fixes.pos[:, 2]
        rm, rn = _radii(lat)
        n = (lat - lat[0]) * (rm + h)
        e = (fixes.pos[:, 1] - fixes.pos[0, 1]) * (rn + h) * np.cos(lat)
        vn, ve = np.gradient(n, fixes.t), np.gradient(e, fixes.t)
    return np.arctan2(ve, vn), np.hypot(vn, ve)


def _yaw_rate(problem, solution) -> list:
    fixes = problem.fixes
    if fixes is None or len(fixes) < 10:
        return []
    w = problem.window
    course, speed = _course(fixes)
    dchi = np.angle(np.exp(1j * np.diff(course)))
    ok_iv = (speed[:-1] > MIN_COURSE_SPEED) & (speed[1:] > MIN_COURSE_SPEED) & (np.diff(fixes.t) < 2.5)
    ok_iv &= (fixes.t[:-1] >= w.t[0]) & (fixes.t[1:] <= w.t[-1])
    if np.degrees(np.abs(dchi[ok_iv]).sum()) < MIN_TURN_DEG or ok_iv.sum() < 10:
        return []
    q = jnp.asarray(solution.mean[:, STATE.quat])
    euler = np.asarray(jax.vmap(ins.euler_from_quat)(q))
    roll, pitch = euler[:, 0], euler[:, 1]
    bias = np.asarray(problem.x0[STATE.gyro_bias])
    dth = w.dtheta - bias * w.dt[:, None]
    dpsi = (np.sin(roll) * dth[:, 1] + np.cos(roll) * dth[:, 2]) / np.cos(pitch)
    cum = np.concatenate([[0.0], np.cumsum(dpsi)])
    k = np.searchsorted(w.t, fixes.t, side="right")  # samples up to each fix
    dpsi_iv = cum[k[1:]] - cum[k[:-1]]
    a, b = dpsi_iv[ok_iv], dchi[ok_iv]
    gain = float(a @ b / (b @ b))
    # a gyro bias beta left in the data moves the gain by beta * sum(|dt dchi|) / sum(dchi^2)
    # at most (1 / turn rate for a steady turn): three initial bias sigmas widen the tolerance
    leverage = float(np.sum(np.abs(np.diff(fixes.t)[ok_iv] * b)) / (b @ b))
    tol = YAW_GAIN_TOLERANCE + 3.0 * float(np.max(problem.si.initbgstd)) * leverage
    ok = abs(gain - 1.0) <= tol
    C = np.asarray(jax.vmap(ins.dcm_from_quat)(q[:: max(1, len(q) // 200)]))
    up = _AXES[int(np.argmax(np.median(np.abs(C[:, 2, :]), axis=0)))]
    if abs(gain) < 0.3:
        why = (
            f"the {up} gyro (the axis nearest the vertical) sees almost none of the turning: "
            "a stuck or dead gyro axis, or a wrong mounting (imumount)"
        )
    elif abs(gain * math.pi / 180.0 - 1.0) < 0.2:
        why = "about 57: the gyro is probably in deg/s (or deg) instead of rad/s"
    elif gain < 0:
        why = f"negative: the {up} gyro's sign (axis convention or imumount) is probably flipped"
    else:
        why = f"the {up} gyro's scale factor or units are wrong"
    msg = (
        f"gyro yaw rate: over {int(ok_iv.sum())} intervals with "
        f"{np.degrees(np.abs(b).sum()):.0f} deg of GNSS course change, the gyros measured "
        f"{gain:.3g} times the course change (1 when consistent): {why}"
    )
    return [_check("yaw_rate", ok, gain, f"1 +- {tol:.3g}", msg)]


def _nis_and_rejections(problem, solution, nis_factor: float, max_rejected: float, min_fixes: int) -> list:
    from ..nav import chi2_interval

    n_in, n_used = len(solution.fix_t), solution.fixes_used
    if n_used < min_fixes:
        return []
    _, hi = chi2_interval(3, n_used)
    nis_part = float(np.mean(solution.nis)) / (hi * nis_factor)
    rej_part = float(np.mean(solution.fix_rejected)) / max_rejected if n_in else 0.0
    value = nis_part + rej_part
    ok = value <= 1.0
    msg = (
        f"GNSS fixes: the mean NIS is {nis_part:.0%} of its limit and the gate rejected "
        f"{rej_part * max_rejected:.1%} of the fixes ({rej_part:.0%} of that limit); each "
        "alone is below its limit, together they say the filter does not follow the fixes: "
        "a sensor fault (a stuck gyro or accelerometer axis), IMU units, imunoise, the lever "
        "arm or the IMU time offset"
    )
    return [_check("nis_and_rejections", ok, value, "<= 1 (NIS share + rejection share)", msg)]


def imu_checks(problem) -> tuple:
    """The checks that need only the IMU window (and the GNSS speed to find rest): specific
    force, gyro at rest, tilt at rest. They hold before any filter runs."""
    rb = rest_blocks(problem)
    return tuple(_specific_force(problem, rb) + _gyro_at_rest(problem, rb) + _tilt_at_rest(problem, rb))


def sensor_checks(problem, solution, *, nis_factor: float, max_rejected: float, min_fixes: int) -> tuple:
    """The checks of the module docstring that apply to the run (pure inertial navigation:
    the IMU-only ones, :func:`imu_checks`). The yaw-rate check uses the solution's roll and
    pitch, so it runs only when the IMU-only checks pass (an accelerometer in the wrong units
    spoils them, and its own check names the cause)."""
    checks = imu_checks(problem)
    if problem.aided:
        if all(c.ok for c in checks):
            checks += tuple(_yaw_rate(problem, solution))
        checks += tuple(_nis_and_rejections(problem, solution, nis_factor, max_rejected, min_fixes))
    return checks


def truth_checks(truth) -> tuple:
    """With a reference (``--truth``): the time-averaged NEES of the 9 navigation states after
    30 s against :data:`NEES_FACTOR` x 9 (the run's sigmas against its real errors)."""
    if truth is None or not np.isfinite(truth.nees9_mean_after_30s):
        return ()
    v = float(truth.nees9_mean_after_30s)
    ok = v <= NEES_FACTOR * 9.0
    msg = (
        f"consistency against the truth: the mean NEES of the 9 navigation states is {v:.4g} "
        f"(9 when consistent): the errors are far larger than the reported sigmas (RMSE "
        f"position {truth.rmse_after_30s['position_m']:.3g} m, attitude "
        f"{truth.rmse_after_30s['attitude_deg']:.3g} deg): a lever arm (antlever) or mounting "
        "error, a sensor fault, or imunoise far too small"
    )
    return (_check("nees", ok, v, f"<= {NEES_FACTOR * 9:g}", msg),)
