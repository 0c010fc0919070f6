"""Independent NumPy reference of ONE predict step of the augmented cubature Kalman filter (ACKF)
on jaxnav's 22-state RTK/MIMU model (Wang, Lv & Wu 2016, Eqs. 25-30).

Written from the definitions, in NumPy only (no JAX, no jaxnav import): a test oracle for
``jaxnav.make_filter("ackf").predict`` and the naive NumPy baseline of
``benchmarks/bench_mc_cli.py``. Every function below is vectorised over leading axes: the 78
cubature points are arrays shaped ``(78, ...)``, and there is no Python loop over points.

Definitions followed (jaxnav's, restated here):

* State ``x (22,)``: ``[lat, lon, h]`` (rad, rad, m), NED velocity (m/s), quaternion ``q_b^n``
  (Hamilton, scalar first, scalar part >= 0), gyro bias (rad/s), accelerometer bias (m/s^2), gyro
  and accelerometer scale factors (-). Tangent ``dx (21,)``: NED position offset (m), velocity,
  navigation-frame rotation vector (rad), the 12 sensor errors. Noise ``w (18,)``: velocity random
  walk, angle random walk, then the 12 Gauss-Markov drivers.
* Process ``f(x, w, u)``: raw increments compensated, ``dtheta = (dtheta~ - w_phi sqrt(dt) - b_g
  dt) / (1 + s_g)`` (the previous increments without noise), then the NED strapdown step with
  two-sample coning and sculling, Earth terms at an explicit half step (WGS-84 radii, Somigliana
  gravity with height correction, Earth and transport rates), trapezoidal position with the
  radii at mid latitude and height, ``q <- exp(-zeta) (x) q (x) exp(phi)``; the sensor errors as
  first-order Gauss-Markov states, ``e <- exp(-dt/T) e + sqrt(1 - exp(-2 dt/T)) w_gm``.
* Manifold: ``retract`` moves the position in the local chart at ``x``, adds the velocity and
  errors, ``q <- normalize(exp(phi) (x) q)``; ``difference`` is its inverse with
  ``phi = log(q_y (x) q_x*)``; ``mean`` averages positions in ECEF (Eq. 29) and converts back
  (Bowring start, three refinements), the quaternion by the iterative rotation-vector mean (steps
  1-7 after Eq. 29, a fixed number of iterations) started from the sign-aligned, normalised
  weighted quaternion sum, the rest by weighted sums.
* ACKF predict (Eqs. 25-28): points of ``N([m; 0], blkdiag(P, Q))``, ``xi_i = sqrt(n) (+-e_i)``
  with ``n = 21 + 18 = 39``, weights ``1/78``; ``chi_i = (m [+] L xi_i[:21], L_Q xi_i[21:])``
  with ``L``, ``L_Q`` lower Cholesky factors; ``Y_i = f(chi_i, u)``; ``m- = mean(Y, w)``;
  ``P- = sum_i w dY_i dY_i^T`` with ``dY_i = difference(Y_i, m-)`` (symmetrised). All 78 points
  go through the full process function (no use of the Gauss-Markov drivers' sparsity).

Options kept as parameters so that the reference can follow jaxnav if they become options there:
``position_mean="ecef"`` (Eq. 29) or ``"chart"`` (plain weighted sums of lat, lon, h), and
``quat_iterations=3`` (jaxnav's ``InsSpace.quat_iterations``).

Public: :class:`ImuStep`, :func:`process`, :func:`retract`, :func:`difference`, :func:`mean`,
:func:`cubature_points`, :func:`ackf_predict`, :class:`NumpyAckf`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

# ---- WGS-84 (NIMA TR8350.2) -------------------------------------------------------------------
A = 6378137.0
F = 1.0 / 298.257223563
E2 = F * (2.0 - F)
B = A * (1.0 - F)
GM = 3.986004418e14
OMEGA_IE = 7.292115e-5
G_EQ = 9.7803253359
G_POLE = 9.8321849378
K_SOM = B * G_POLE / (A * G_EQ) - 1.0
M_GRAV = OMEGA_IE**2 * A**2 * B / GM

N_STATE, N_TANGENT, N_NOISE = 22, 21, 18


class ImuStep(NamedTuple):
    """One step's input: raw increments of the previous and this sample (3,), interval [s],
    optional white-noise scale (``None``: 1)."""

    dtheta_prev: np.ndarray
    dvel_prev: np.ndarray
    dtheta: np.ndarray
    dvel: np.ndarray
    dt: float
    noise_scale: float | None = None


# ---- small vector helpers over the last axis --------------------------------------------------
def _cross(a, b):
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _dcm(q):
    """``C_b^n (..., 3, 3)`` from ``q_b^n (..., 4)``."""
    a, b, c, d = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)], axis=-1),
            np.stack([2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)], axis=-1),
            np.stack([2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d], axis=-1),
        ],
        axis=-2,
    )


def _matvec(C, v):
    return np.einsum("...ij,...j->...i", C, v)


def quat_mul(p, q):
    p0, pv = p[..., :1], p[..., 1:]
    q0, qv = q[..., :1], q[..., 1:]
    return np.concatenate(
        [p0 * q0 - np.sum(pv * qv, axis=-1, keepdims=True), p0 * qv + q0 * pv + _cross(pv, qv)], axis=-1
    )


def quat_conj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q):
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def rotvec_to_quat(phi):
    """``exp``; Taylor series below ``|phi|^2 = 1e-8``."""
    a2 = np.sum(phi * phi, axis=-1)
    small = a2 < 1e-8
    a = np.sqrt(np.where(small, 1.0, a2))
    c = np.where(small, 1.0 - a2 / 8.0 + a2 * a2 / 384.0, np.cos(0.5 * a))
    s = np.where(small, 0.5 - a2 / 48.0 + a2 * a2 / 3840.0, np.sin(0.5 * a) / a)
    return np.concatenate([c[..., None], s[..., None] * phi], axis=-1)


def quat_to_rotvec(q):
    """``log`` with the scalar part made non-negative; series below ``|v|^2 = 1e-12``."""
    q = np.where(q[..., :1] < 0, -q, q)
    q0, v = q[..., 0], q[..., 1:]
    s2 = np.sum(v * v, axis=-1)
    small = s2 < 1e-12
    s = np.sqrt(np.where(small, 1.0, s2))
    scale = np.where(small, 2.0 / q0 - 2.0 * s2 / (3.0 * q0**3), 2.0 * np.arctan2(s, q0) / s)
    return scale[..., None] * v


# ---- Earth ------------------------------------------------------------------------------------
def radii(lat):
    """``(R_M, R_N)``: meridian and prime-vertical radii of curvature."""
    w = 1.0 - E2 * np.sin(lat) ** 2
    sw = np.sqrt(w)
    return A * (1.0 - E2) / (w * sw), A / sw


def gravity(lat, h):
    s2 = np.sin(lat) ** 2
    g0 = G_EQ * (1.0 + K_SOM * s2) / np.sqrt(1.0 - E2 * s2)
    return g0 * (1.0 - 2.0 / A * (1.0 + F + M_GRAV - 2.0 * F * s2) * h + 3.0 / A**2 * h * h)


def geodetic_to_ecef(pos):
    lat, lon, h = pos[..., 0], pos[..., 1], pos[..., 2]
    _, rn = radii(lat)
    cl = np.cos(lat)
    return np.stack(
        [(rn + h) * cl * np.cos(lon), (rn + h) * cl * np.sin(lon), (rn * (1.0 - E2) + h) * np.sin(lat)],
        axis=-1,
    )


def ecef_to_geodetic(r):
    """Bowring's parametric-latitude start and three refinements; height along the normal."""
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    p = np.hypot(x, y)
    lon = np.arctan2(y, x)
    ep2 = E2 / (1.0 - E2)
    beta = np.arctan2(z * A, p * B)
    lat = np.arctan2(z + ep2 * B * np.sin(beta) ** 3, p - E2 * A * np.cos(beta) ** 3)
    for _ in range(3):
        beta = np.arctan2((1.0 - F) * np.sin(lat), np.cos(lat))
        lat = np.arctan2(z + ep2 * B * np.sin(beta) ** 3, p - E2 * A * np.cos(beta) ** 3)
    _, rn = radii(lat)
    h = p * np.cos(lat) + z * np.sin(lat) - A**2 / rn
    return np.stack([lat, lon, h], axis=-1)


def _gravity_coriolis(pos, vel):
    """``(g^n - (2 w_ie + w_en) x v, w_ie + w_en)``."""
    lat, h = pos[..., 0], pos[..., 2]
    sl, cl = np.sin(lat), np.cos(lat)
    rm, rn = radii(lat)
    w_ie = OMEGA_IE * np.stack([cl, np.zeros_like(lat), -sl], axis=-1)
    vn, ve = vel[..., 0], vel[..., 1]
    w_en = np.stack([ve / (rn + h), -vn / (rm + h), -ve * (sl / cl) / (rn + h)], axis=-1)
    g = np.stack([np.zeros_like(h), np.zeros_like(h), gravity(lat, h)], axis=-1)
    return g - _cross(2.0 * w_ie + w_en, vel), w_ie + w_en


def _pos_rate(pos, vel):
    rm, rn = radii(pos[..., 0])
    return np.stack(
        [
            vel[..., 0] / (rm + pos[..., 2]),
            vel[..., 1] / ((rn + pos[..., 2]) * np.cos(pos[..., 0])),
            -vel[..., 2],
        ],
        axis=-1,
    )


# ---- process ----------------------------------------------------------------------------------
def strapdown(pos, vel, q, dth_p, dv_p, dth, dv, dt):
    """One NED strapdown step with compensated increments; all arrays ``(..., 3|4)``."""
    C = _dcm(q)
    dv_b = dv + 0.5 * _cross(dth, dv) + (_cross(dth_p, dv) + _cross(dv_p, dth)) / 12.0
    a0, _ = _gravity_coriolis(pos, vel)
    vel_half = vel + 0.5 * (_matvec(C, dv) + a0 * dt)
    pos_half = pos + 0.5 * dt * _pos_rate(pos, 0.5 * (vel + vel_half))
    a_mid, w_in = _gravity_coriolis(pos_half, vel_half)
    zeta = w_in * dt
    dv_n = _matvec(C, dv_b)
    vel_new = vel + dv_n - 0.5 * _cross(zeta, dv_n) + a_mid * dt
    lat, lon, h = pos[..., 0], pos[..., 1], pos[..., 2]
    h_new = h - 0.5 * (vel[..., 2] + vel_new[..., 2]) * dt
    # the radii at the half-step position (as KF-GINS's posUpdate)
    lat_mid, h_mid = pos_half[..., 0], pos_half[..., 2]
    rm, rn = radii(lat_mid)
    lat_new = lat + 0.5 * (vel[..., 0] + vel_new[..., 0]) / (rm + h_mid) * dt
    lon_new = lon + 0.5 * (vel[..., 1] + vel_new[..., 1]) / ((rn + h_mid) * np.cos(lat_mid)) * dt
    phi = dth + _cross(dth_p, dth) / 12.0
    q_new = quat_mul(quat_mul(rotvec_to_quat(-zeta), q), rotvec_to_quat(phi))
    return np.stack([lat_new, lon_new, h_new], axis=-1), vel_new, quat_normalize(q_new)


def process(X, W, u: ImuStep, corr_time):
    """``f(x, w, u)`` for states ``X (..., 22)`` and noises ``W (..., 18)``; ``corr_time (4,)``."""
    bg, ba, sg, sa = X[..., 10:13], X[..., 13:16], X[..., 16:19], X[..., 19:22]
    w_v, w_phi = W[..., 0:3], W[..., 3:6]
    if u.noise_scale is not None:
        w_v, w_phi = w_v * u.noise_scale, w_phi * u.noise_scale
    dt = u.dt
    sq = np.sqrt(dt)
    dth = (u.dtheta - w_phi * sq - bg * dt) / (1.0 + sg)
    dv = (u.dvel - w_v * sq - ba * dt) / (1.0 + sa)
    dth_p = (u.dtheta_prev - bg * dt) / (1.0 + sg)
    dv_p = (u.dvel_prev - ba * dt) / (1.0 + sa)
    pos, vel, q = strapdown(X[..., 0:3], X[..., 3:6], X[..., 6:10], dth_p, dv_p, dth, dv, dt)
    phi = np.exp(-dt / np.asarray(corr_time, dtype=float))  # (4,)
    gain = np.sqrt(1.0 - phi**2)
    lead = X.shape[:-1]
    errs = (
        X[..., 10:22].reshape(lead + (4, 3)) * phi[:, None]
        + W[..., 6:18].reshape(lead + (4, 3)) * gain[:, None]
    )
    return np.concatenate([pos, vel, q, errs.reshape(lead + (12,))], axis=-1)


# ---- manifold ---------------------------------------------------------------------------------
def retract(x, dx):
    """``x [+] dx`` for ``x (..., 22)``, ``dx (..., 21)`` (broadcast)."""
    lat, h = x[..., 0], x[..., 2]
    rm, rn = radii(lat)
    pos = x[..., 0:3] + np.stack(
        [dx[..., 0] / (rm + h), dx[..., 1] / ((rn + h) * np.cos(lat)), -dx[..., 2]], axis=-1
    )
    q = quat_normalize(quat_mul(rotvec_to_quat(dx[..., 6:9]), x[..., 6:10]))
    shape = np.broadcast_shapes(x.shape[:-1], dx.shape[:-1])
    b = lambda a: np.broadcast_to(a, shape + a.shape[-1:])
    return np.concatenate(
        [b(pos), b(x[..., 3:6] + dx[..., 3:6]), b(q), b(x[..., 10:22] + dx[..., 9:21])], axis=-1
    )


def difference(y, x):
    """``y [-] x`` (the inverse of :func:`retract`), ``(..., 21)``."""
    lat, lon, h = x[..., 0], x[..., 1], x[..., 2]
    rm, rn = radii(lat)
    dp = np.stack(
        [(y[..., 0] - lat) * (rm + h), (y[..., 1] - lon) * (rn + h) * np.cos(lat), -(y[..., 2] - h)], axis=-1
    )
    phi = quat_to_rotvec(quat_mul(y[..., 6:10], quat_conj(x[..., 6:10])))
    shape = np.broadcast_shapes(x.shape[:-1], y.shape[:-1])
    b = lambda a: np.broadcast_to(a, shape + a.shape[-1:])
    return np.concatenate(
        [b(dp), b(y[..., 3:6] - x[..., 3:6]), b(phi), b(y[..., 10:22] - x[..., 10:22])], axis=-1
    )


def quaternion_mean(Qs, w, iterations):
    """Weighted mean of unit quaternions ``Qs (N, 4)``: sign-aligned chordal start, then
    ``iterations`` rotation-vector steps (paper, steps 1-7 after Eq. 29)."""
    ref = Qs[np.argmax(w)]
    Qa = np.where((Qs @ ref < 0)[:, None], -Qs, Qs)
    q = quat_normalize(w @ Qa)
    for _ in range(iterations):
        phis = quat_to_rotvec(quat_mul(Qa, quat_conj(q)))
        q = quat_normalize(quat_mul(rotvec_to_quat(w @ phis), q))
    return q


def mean(Y, w, position_mean="ecef", quat_iterations=3):
    """Weighted mean of states ``Y (N, 22)`` (``position_mean``: ``"ecef"``, Eq. 29, or
    ``"chart"``: weighted sums of lat, lon, h)."""
    if position_mean == "ecef":
        pos = ecef_to_geodetic(w @ geodetic_to_ecef(Y[:, 0:3]))
    elif position_mean == "chart":
        pos = w @ Y[:, 0:3]
    else:
        raise ValueError(f"position_mean must be 'ecef' or 'chart'; got {position_mean!r}")
    q = quaternion_mean(Y[:, 6:10], w, quat_iterations)
    return np.concatenate([pos, w @ Y[:, 3:6], q, w @ Y[:, 10:22]])


# ---- the ACKF predict -------------------------------------------------------------------------
def cubature_points(n):
    """Third-degree rule: ``sqrt(n) [I; -I]`` ``(2n, n)`` and equal weights ``1/(2n)``."""
    eye = np.eye(n)
    return math.sqrt(n) * np.concatenate([eye, -eye]), np.full(2 * n, 0.5 / n)


def ackf_predict(m, P, u: ImuStep, Q, corr_time, position_mean="ecef", quat_iterations=3, points=None):
    """``(m-, P-)``: one ACKF predict (Eqs. 25-28) from ``m (22,)``, ``P (21, 21)``, with
    ``Q (18, 18)`` and ``corr_time (4,)``. ``points``: precomputed :func:`cubature_points(39)`."""
    d, q = P.shape[0], Q.shape[0]
    X, w = cubature_points(d + q) if points is None else points
    L = np.linalg.cholesky(P)
    L_Q = np.linalg.cholesky(Q)
    chi = retract(m, X[:, :d] @ L.T)  # (78, 22)
    W = X[:, d:] @ L_Q.T  # (78, 18)
    Y = process(chi, W, u, corr_time)
    m_pred = mean(Y, w, position_mean, quat_iterations)
    dY = difference(Y, m_pred)
    P_pred = (dY * w[:, None]).T @ dY
    return m_pred, 0.5 * (P_pred + P_pred.T)


class NumpyAckf:
    """:func:`ackf_predict` with the model's ``Q``, ``corr_time`` and options bound (and the
    cubature points made once)."""

    def __init__(self, Q, corr_time, position_mean="ecef", quat_iterations=3):
        self.Q = np.asarray(Q, dtype=float)
        self.corr_time = np.asarray(corr_time, dtype=float)
        self.position_mean = position_mean
        self.quat_iterations = int(quat_iterations)
        self.points = cubature_points(N_TANGENT + self.Q.shape[0])

    def predict(self, m, P, u: ImuStep):
        return ackf_predict(
            np.asarray(m, dtype=float),
            np.asarray(P, dtype=float),
            u,
            self.Q,
            self.corr_time,
            self.position_mean,
            self.quat_iterations,
            self.points,
        )
