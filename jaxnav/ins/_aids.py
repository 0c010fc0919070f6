"""Aiding observations of the 22-state model besides the RTK position: GNSS velocity at the
antenna, zero velocity and zero angular rate at a standstill, and the non-holonomic constraint
of a wheeled vehicle; and the standstill detector that decides where the zero-velocity updates
apply.

* GNSS velocity (Groves 2013, Eq. 14.104 in NED): the antenna moves with
  ``v_a^n = v^n + C_b^n (omega_eb^b x l^b)``, ``omega_eb^b = omega_ib^b - C_n^b omega_ie^n``;
  ``omega_ib^b`` is the step's measured rate compensated with the state's gyro bias and scale
  factor (Eq. 1), so the observation takes the step input (``Observation(uses_input=True)``).
* Zero velocity (ZUPT) and zero angular rate (ZARU) at rest (Groves 2013, Sec. 15.3):
  ``v^n = 0``; the mean measured angular rate is ``(1 + s_g) C_n^b omega_ie^n + b_g``.
* Non-holonomic constraint (Shin 2005, Sec. 5.3; Groves 2013, Sec. 15.4.1): a car's wheels do
  not slip sideways or leave the road, so the lateral and vertical velocity of a point of the
  vehicle frame are zero: ``[v^v_y, v^v_z] = 0`` with
  ``v^v = C_b^v (C_n^b v^n + omega_eb^b x l_v^b)``.
* Walking speed (a speed hold for a unit carried on foot while the GNSS is missing): the
  horizontal speed ``sqrt(v_N^2 + v_E^2)`` keeps the walking speed the last fixes measured.
  Pedestrian dead reckoning (Groves 2013, Sec. 6.4; step length from the vertical acceleration:
  Weinberg 2002, Analog Devices AN-602) takes the distance walked as steps x a step length
  learned while GNSS is available; a walker at a steady cadence keeps a steady speed, so the
  speed learned from the fixes is used directly, with no step detection. It is the along-track
  companion of the non-holonomic constraint, which bounds the cross-track velocity.
* Standstill detector: the generalized likelihood ratio test of Skog et al. (2010, "Zero-
  velocity detection: an algorithm evaluation", IEEE TBME 57(11), Eq. 11) over a moving window
  of ``W`` samples: ``T = 1/W sum (|f_k - g f_mean/|f_mean||^2 / sigma_a^2 + |omega_k|^2 /
  sigma_w^2) < gamma``.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ._earth import omega_ie_n
from ._layout import STATE
from ._rotation import _matvec, dcm_from_quat
from ._space import _lat, position_origin

__all__ = [
    "GnssVelocityObservation",
    "ZuptObservation",
    "ZaruObservation",
    "NhcObservation",
    "WalkSpeedObservation",
    "body_rate",
    "moving_mean",
    "standstill_statistic",
    "detect_standstill",
]


def body_rate(x: Float[ArrayLike, " n"], u) -> Float[ArrayLike, "3"]:
    """``omega_ib^b`` of the step: the measured increment over ``dt`` compensated with the
    state's gyro bias and scale factor (inverse of Eq. 1); zero for a zero-length step."""
    dt = jnp.asarray(u.dt)
    safe = jnp.where(dt > 0, dt, 1.0)
    w = (u.dtheta / safe - x[STATE.gyro_bias]) / (1.0 + x[STATE.gyro_scale])
    return jnp.where(dt > 0, w, 0.0)


def _omega_eb_b(x, u, origin=None):
    """``omega_eb^b = omega_ib^b - C_n^b omega_ie^n``: the body's rotation relative to the Earth,
    which moves a lever arm relative to the Earth (``d/dt C_b^e l = C_b^e (omega_eb^b x l)``);
    ``origin``: the state's position origin (:class:`jaxnav.ins.InsSpace`)."""
    C_bn = dcm_from_quat(x[STATE.quat])
    return body_rate(x, u) - _matvec(C_bn.T, omega_ie_n(_lat(x[STATE.pos][0], origin)))


#: The ``origin`` field of the aids that read the latitude (through ``omega_ie^n``): the state's
#: position origin (:class:`jaxnav.ins.InsSpace`), static; ``jaxnav.ins.ins_model(origin=...)``
#: sets it on the aids it is given.
_ORIGIN = dict(static=True, default=None, converter=position_origin)


class GnssVelocityObservation(eqx.Module):
    """``h(x, u)``: NED velocity of the antenna at ``lever_arm`` (body frame, m) [m/s];
    ``origin``: the state's position origin (``None``: absolute; :class:`InsSpace`)."""

    lever_arm: Float[ArrayLike, "3"]
    origin: tuple[float, float] | None = eqx.field(**_ORIGIN)

    def __call__(self, x, u):
        C_bn = dcm_from_quat(x[STATE.quat])
        return x[STATE.vel] + _matvec(C_bn, jnp.cross(_omega_eb_b(x, u, self.origin), self.lever_arm))


class ZuptObservation(eqx.Module):
    """``h(x) = v^n`` (zero-velocity update: the measurement is ``0``)."""

    def __call__(self, x):
        return x[STATE.vel]


class ZaruObservation(eqx.Module):
    """``h(x) = (1 + s_g) C_n^b omega_ie^n + b_g`` [rad/s]: the angular rate the gyros measure
    at rest (zero angular-rate update; the measurement is the mean measured rate);
    ``origin``: the state's position origin (``None``: absolute; :class:`InsSpace`)."""

    origin: tuple[float, float] | None = eqx.field(**_ORIGIN)

    def __call__(self, x):
        C_bn = dcm_from_quat(x[STATE.quat])
        w = _matvec(C_bn.T, omega_ie_n(_lat(x[STATE.pos][0], self.origin)))
        return (1.0 + x[STATE.gyro_scale]) * w + x[STATE.gyro_bias]


class NhcObservation(eqx.Module):
    """``h(x, u) = [v^v_y, v^v_z]`` [m/s]: lateral and vertical velocity of the vehicle point at
    ``lever_arm`` (body frame, m, from the IMU) in the vehicle frame, which is rotated from
    the body frame by ``C_bv`` (``v^v = C_bv v^b``); ``origin``: the state's position origin
    (``None``: absolute; :class:`InsSpace`)."""

    C_bv: Float[ArrayLike, "3 3"]
    lever_arm: Float[ArrayLike, "3"]
    origin: tuple[float, float] | None = eqx.field(**_ORIGIN)

    def __call__(self, x, u):
        C_bn = dcm_from_quat(x[STATE.quat])
        v_b = _matvec(C_bn.T, x[STATE.vel]) + jnp.cross(_omega_eb_b(x, u, self.origin), self.lever_arm)
        return _matvec(self.C_bv, v_b)[1:]


class WalkSpeedObservation(eqx.Module):
    """``h(x) = [sqrt(v_N^2 + v_E^2)]`` [m/s]: the horizontal speed of the IMU (walking-speed
    pseudo-measurement). Frame-free, so it holds however the unit is carried; the antenna's
    lever-arm velocity is left out (centimetres per second for a hand-held unit). The norm is
    smoothed by 1 um/s (``sqrt(v_N^2 + v_E^2 + eps^2)``) so that its Jacobian stays finite at
    zero speed, where the update is never applied but may still be evaluated."""

    def __call__(self, x):
        v = x[STATE.vel]
        return jnp.sqrt(v[0:1] ** 2 + v[1:2] ** 2 + 1e-12)


def moving_mean(a: np.ndarray, w: int) -> np.ndarray:
    """Centred moving mean over ``w`` samples along axis 0 (NumPy; near the ends the window
    is the first or last ``w`` samples)."""
    n = a.shape[0]
    c = np.concatenate([np.zeros((1,) + a.shape[1:]), np.cumsum(a, axis=0)])
    lo = np.clip(np.arange(n) - w // 2, 0, n)
    hi = np.clip(lo + w, 0, n)
    lo = np.clip(hi - w, 0, n)
    cnt = (hi - lo).reshape((-1,) + (1,) * (a.ndim - 1))
    return (c[hi] - c[lo]) / cnt


def standstill_statistic(
    f: ArrayLike, omega: ArrayLike, window: int, sigma_a: float, sigma_w: float, g: float
) -> np.ndarray:
    """Skog et al. (2010) GLRT statistic per sample (NumPy): specific force ``f (N, 3)``
    [m/s^2] and angular rate ``omega (N, 3)`` [rad/s], centred windows of ``window`` samples,
    noise levels ``sigma_a`` [m/s^2] and ``sigma_w`` [rad/s], gravity ``g`` [m/s^2].

    Uses ``sum |f_k - g u|^2 = sum |f_k|^2 - 2 g W |f_mean| + W g^2`` with ``u = f_mean /
    |f_mean|``, so every window is three moving sums."""
    f, omega = np.asarray(f, float), np.asarray(omega, float)
    if window < 1:
        raise ValueError(f"standstill window must be at least 1 sample; got {window}")
    f2 = moving_mean(np.sum(f**2, axis=1), window)
    fm = np.linalg.norm(moving_mean(f, window), axis=1)
    w2 = moving_mean(np.sum(omega**2, axis=1), window)
    return (f2 - 2.0 * g * fm + g**2) / sigma_a**2 + w2 / sigma_w**2


def detect_standstill(
    t: ArrayLike,
    dtheta: ArrayLike,
    dvel: ArrayLike,
    dt: ArrayLike,
    *,
    window_s: float,
    sigma_a: float,
    sigma_w: float,
    threshold: float,
    g: float,
    min_duration: float = 0.0,
    trim: float | None = None,
) -> np.ndarray:
    """Standstill per IMU sample from increments over ``(t - dt, t]`` (NumPy): the GLRT of
    :func:`standstill_statistic` below ``threshold`` over windows of ``window_s`` seconds,
    with ``trim`` seconds (default ``2 window_s``) cut from both ends of every stretch (a
    window that reaches across the start of motion still looks quiet: a zero-velocity update
    there would pull the filter's velocity and accelerometer bias off), and only stretches
    that still last at least ``min_duration`` seconds."""
    t, dt = np.asarray(t, float), np.asarray(dt, float)
    safe = np.where(dt > 0, dt, np.inf)[:, None]
    f, w = np.asarray(dvel, float) / safe, np.asarray(dtheta, float) / safe
    nominal = float(np.median(dt[dt > 0])) if np.any(dt > 0) else 1.0
    W = max(1, int(round(window_s / nominal)))
    raw = standstill_statistic(f, w, W, sigma_a, sigma_w, g) < threshold
    trim = 2.0 * window_s if trim is None else trim
    still = np.zeros_like(raw)
    edges = np.diff(np.concatenate([[0], raw.astype(np.int8), [0]]))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        keep = (t[a:b] > t[a] + trim) & (t[a:b] < t[b - 1] - trim)
        if keep.any() and t[a:b][keep][-1] - t[a:b][keep][0] >= min_duration:
            still[a:b] = keep
    return still
