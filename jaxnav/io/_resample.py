"""IMU rate samples to KF-GINS increments: mounting rotation, integration, resampling.

NumPy, at the edge. Rates are taken as piecewise linear between samples; increments are exact
integrals of that interpolant, either over consecutive samples (the trapezoid rule) or over
the intervals of a uniform grid of a chosen rate (resampling: the cumulative integral is
evaluated at the grid times and differenced, so the sum of the increments over any span is the
integral over that span, whatever the input rate; no samples are dropped). Coning and
sculling between the input samples are neglected, as in any rate-to-increment conversion.
"""

from __future__ import annotations

import math

import numpy as np
from jaxtyping import ArrayLike

from .._units import DEG
from ._types import ImuData

__all__ = ["mount_dcm", "integrate_rates", "increments_from_rates"]


def _dcm_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``R_z(yaw) R_y(pitch) R_x(roll)`` (jaxnav's ``dcm_from_euler``, NumPy)."""
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def mount_dcm(rpy_deg: ArrayLike | tuple) -> np.ndarray:
    """``C_imu^b``: IMU axes to the vehicle body (forward-right-down), ``v_b = C v_imu``.

    ``rpy_deg`` are the ZYX Euler angles [roll, pitch, yaw] (deg) of the body frame relative
    to the IMU axes, so ``C = dcm_from_euler(rpy)^T``. This is Groves's ``Euler_to_CTM`` as the
    publisher of the rtklibexplorer data applies it (``C_imu_misalign @ f_imu``, with the
    nominal and the fine angles *summed*, e.g. [180, 0, 180] + [0, -6.79, 5.35]). Levelling the
    static start of that drive with it gives pitch 0.0 deg, roll -1.2 deg
    (``tests/test_realdata.py``); composing ``C(fine)^T C(nominal)^T`` leaves a 13 deg pitch.
    (The other order, ``C(nominal) C(fine)``, also levels the pitch, with roll -1.7 deg: levelling
    cannot tell those two apart; the sum is what the publisher's code does.)
    """
    r = np.asarray(rpy_deg, dtype=np.float64).reshape(3) * DEG
    return _dcm_from_euler(float(r[0]), float(r[1]), float(r[2])).T


def integrate_rates(t: np.ndarray, rate: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Integral of the piecewise-linear interpolant of ``rate`` from ``t[0]`` to each ``grid``.

    Args:
        t: Sample times, strictly increasing, shape (N,).
        rate: Samples, shape (N, d).
        grid: Times inside ``[t[0], t[-1]]``, shape (M,).

    Returns:
        Shape (M, d): exact for a rate that is linear between samples.
    """
    t, rate, grid = np.asarray(t, float), np.asarray(rate, float), np.asarray(grid, float)
    h = np.diff(t)
    cum = np.concatenate(
        [np.zeros((1, rate.shape[1])), np.cumsum(0.5 * (rate[:-1] + rate[1:]) * h[:, None], axis=0)]
    )
    k = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 2)
    tau = (grid - t[k])[:, None]
    slope = (rate[k + 1] - rate[k]) / h[k][:, None]
    return cum[k] + rate[k] * tau + 0.5 * slope * tau**2


def increments_from_rates(
    t: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    rate: float | None = None,
    *,
    mount: np.ndarray | None = None,
    max_gap: float = 5.0,
    where: str = "IMU",
    lines: np.ndarray | None = None,
) -> ImuData:
    """KF-GINS increments over ``(t[k-1], t[k]]`` from rate samples.

    Args:
        t: Sample times [s], strictly increasing, shape (N,).
        gyro: Angular rates [rad/s], (N, 3). accel: Specific force [m/s^2], (N, 3), in the IMU
            axes.
        rate: Output rate [Hz]: increments over a uniform grid ``k / rate`` (whole multiples,
            so 50 Hz lands on .00, .02, ... s) covering ``[t[0], t[-1]]``; None: over
            consecutive samples (the first sample only opens the first interval).
        mount: ``C_imu^b`` (:func:`mount_dcm`); applied to the rates (a constant rotation
            commutes with the integral). None: the IMU axes are the body axes.
        max_gap: An interval longer than ``max_gap`` times the median interval is an error (a
            data gap that an interpolated rate would hide).
        where: Name of the source for messages. lines: 1-based file line of each sample.

    Raises:
        ValueError: For fewer than 2 samples, times that do not increase, a gap, or a grid
            with fewer than 2 points (naming ``where`` and the lines).
    """
    t = np.asarray(t, dtype=np.float64)
    gyro, accel = np.asarray(gyro, dtype=np.float64), np.asarray(accel, dtype=np.float64)
    if len(t) < 2:
        raise ValueError(f"{where}: need at least 2 IMU samples; got {len(t)}")
    dt = np.diff(t)
    line = (lambda i: f"line {int(lines[i])}") if lines is not None else (lambda i: f"sample {i}")
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(f"{where} {line(i)}: time {t[i]!r} s is not after {t[i - 1]!r} s")
    med = float(np.median(dt))
    gap = np.flatnonzero(dt > max_gap * med)
    if gap.size:
        i = int(gap[0]) + 1
        raise ValueError(
            f"{where} {line(i)}: a gap of {dt[i - 1]:.4f} s after {line(i - 1)} "
            f"(median interval {med:.4f} s, limit {max_gap} x); split the log or "
            "choose starttime/endtime around it"
        )
    if mount is not None:
        C = np.asarray(mount, dtype=np.float64)
        gyro, accel = gyro @ C.T, accel @ C.T
    both = np.concatenate([gyro, accel], axis=1)
    if rate is None:
        inc = 0.5 * (both[:-1] + both[1:]) * dt[:, None]
        return ImuData(t=t[1:].copy(), dtheta=inc[:, :3].copy(), dvel=inc[:, 3:].copy())
    n0, n1 = math.ceil(t[0] * rate - 1e-9), math.floor(t[-1] * rate + 1e-9)
    if n1 - n0 < 1:
        raise ValueError(
            f"{where}: {t[-1] - t[0]:.4f} s of samples hold fewer than 2 points of a {rate} Hz grid"
        )
    grid = np.clip(np.arange(n0, n1 + 1) / rate, t[0], t[-1])
    cum = integrate_rates(t, both, grid)
    inc = np.diff(cum, axis=0)
    return ImuData(t=grid[1:].copy(), dtheta=inc[:, :3].copy(), dvel=inc[:, 3:].copy())
