"""Rotations: quaternions (Hamilton, scalar first), direction cosine matrices, ZYX Euler angles and
rotation vectors. Pure, differentiable, vmap-able.

Conventions (docs/design.md): ``q_b^n`` rotates body-frame vectors into the navigation frame,
``v^n = q (x) v^b (x) q*``; ``C_b^n = dcm_from_quat(q_b^n)``; Euler angles are ZYX,
``C_b^n = R_z(yaw) R_y(pitch) R_x(roll)``, passed as ``[roll, pitch, yaw]`` in radians.
References: Groves (2013) Sec. 2.2; Savage (1998) Vol. 1 Ch. 3; Shin (2005) App. A.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import ArrayLike, Float

from .._fastmath import atan2, sincos

__all__ = [
    "quat_mul",
    "quat_conj",
    "quat_normalize",
    "quat_rotate",
    "dcm_from_quat",
    "quat_from_dcm",
    "euler_from_dcm",
    "dcm_from_euler",
    "quat_from_euler",
    "euler_from_quat",
    "rotvec_to_quat",
    "quat_to_rotvec",
    "skew",
]

Quat = Float[ArrayLike, "4"]
Vec3 = Float[ArrayLike, "3"]
Mat3 = Float[ArrayLike, "3 3"]


def _dot(a, b):
    """``a . b`` over the (short) last axis, unrolled into multiplies and adds.

    Under ``vmap`` a tiny ``@`` or ``jnp.sum`` becomes a batched ``dot_general`` or ``reduce``
    call per product, which on CPU is handed to a library call costing far more than the
    arithmetic; the unrolled form fuses with its neighbours."""
    a, b = jnp.broadcast_arrays(a, b)
    out = a[..., 0] * b[..., 0]
    for i in range(1, a.shape[-1]):
        out = out + a[..., i] * b[..., i]
    return out


def _matvec(C, v):
    """``C @ v`` for a small matrix, unrolled (see :func:`_dot`)."""
    return _dot(C, v[..., None, :])


# "Rows": a vector as a tuple of its components, each an array of one broadcastable shape
# (scalars for one vector, one array over the points for a batch of sigma points). On rows
# every operation is elementwise on contiguous arrays, which XLA vectorises across the points;
# the public functions below are these on one vector.
def rows(a) -> tuple:
    """The components of ``a`` along its first axis."""
    return tuple(a[i] for i in range(a.shape[0]))


def _cross(a, b):
    """``a x b`` on rows."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _rdot(a, b):
    """``a . b`` on rows."""
    out = a[0] * b[0]
    for i in range(1, len(a)):
        out = out + a[i] * b[i]
    return out


def _rmatvec(C, v):
    """``C v`` for ``C`` given as its rows."""
    return tuple(_rdot(row, v) for row in C)


def _rquat_mul(p, q):
    """Hamilton product ``p (x) q`` on rows."""
    pv, qv = p[1:], q[1:]
    c = _cross(pv, qv)
    return (p[0] * q[0] - _rdot(pv, qv),) + tuple(p[0] * qv[i] + q[0] * pv[i] + c[i] for i in range(3))


def _rquat_conj(q):
    return (q[0], -q[1], -q[2], -q[3])


def _rquat_normalize(q):
    """:func:`quat_normalize` on rows (``q / sqrt(|q|^2)``: on CPU a division is faster than a
    multiplication by ``rsqrt``)."""
    n = jnp.sqrt(_rdot(q, q))
    q = tuple(c / n for c in q)
    return tuple(jnp.where(q[0] < 0, -c, c) for c in q)


def _rdcm(q):
    """:func:`dcm_from_quat` on rows: the three rows of ``C_b^n``."""
    a, b, c, d = q
    return (
        (a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)),
        (2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)),
        (2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d),
    )


def _rrotvec_to_quat(phi):
    """:func:`rotvec_to_quat` on rows."""
    a2 = _rdot(phi, phi)
    small = a2 < 1e-8
    a = jnp.sqrt(jnp.where(small, 1.0, a2))
    sin_half, cos_half = sincos(0.5 * a)  # polynomials on CPU (jaxnav._fastmath)
    c = jnp.where(small, 1.0 - a2 / 8.0 + a2 * a2 / 384.0, cos_half)
    s = jnp.where(small, 0.5 - a2 / 48.0 + a2 * a2 / 3840.0, sin_half / a)
    return (c,) + tuple(s * p for p in phi)


def _rquat_to_rotvec(q):
    """:func:`quat_to_rotvec` on rows."""
    neg = q[0] < 0
    q = tuple(jnp.where(neg, -c, c) for c in q)
    v = q[1:]
    s2 = _rdot(v, v)
    small = s2 < 1e-12
    s = jnp.sqrt(jnp.where(small, 1.0, s2))
    angle = 2.0 * atan2(s, q[0])  # a polynomial on CPU (jaxnav._fastmath)
    # angle / s = 2 atan(s / q0) / s = 2 / q0 - 2 s^2 / (3 q0^3) + O(s^4) for small s
    scale = jnp.where(small, 2.0 / q[0] - 2.0 * s2 / (3.0 * q[0] ** 3), angle / s)
    return tuple(scale * c for c in v)


@jax.jit
def skew(v: Vec3) -> Mat3:
    """The cross-product matrix ``[v x]`` with ``skew(a) @ b == cross(a, b)``."""
    z = jnp.zeros((), v.dtype)
    return jnp.array([[z, -v[2], v[1]], [v[2], z, -v[0]], [-v[1], v[0], z]])


@jax.jit
def quat_mul(p: Quat, q: Quat) -> Quat:
    """Hamilton product ``p (x) q``."""
    return jnp.stack(_rquat_mul(rows(p), rows(q)))


@jax.jit
def quat_conj(q: Quat) -> Quat:
    """Conjugate (the inverse of a unit quaternion)."""
    return q * jnp.array([1.0, -1.0, -1.0, -1.0])


@jax.jit
def quat_normalize(q: Quat) -> Quat:
    """Unit quaternion with a non-negative scalar part (the two signs are the same rotation)."""
    return jnp.stack(_rquat_normalize(rows(q)))


@jax.jit
def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """``q (x) v (x) q*`` for a unit ``q``: the body vector ``v`` in the navigation frame."""
    return _matvec(dcm_from_quat(q), v)


@jax.jit
def dcm_from_quat(q: Quat) -> Mat3:
    """``C_b^n`` from ``q_b^n`` (Groves Eq. 2.34)."""
    return jnp.stack([jnp.stack(r) for r in _rdcm(rows(q))])


@jax.jit
def quat_from_dcm(C: Mat3) -> Quat:
    """``q_b^n`` from ``C_b^n`` by Shepperd's method: the largest of the four candidate
    denominators is used, so it is accurate for every rotation; every branch's square root is
    guarded, so gradients stay finite."""
    tr = jnp.trace(C)
    cands = jnp.array([tr, C[0, 0], C[1, 1], C[2, 2]])
    i = jnp.argmax(cands)

    def sq(x):
        return jnp.sqrt(jnp.maximum(x, 1e-30))

    s0 = 2.0 * sq(1.0 + tr)
    q_a = jnp.array([0.25 * s0, (C[2, 1] - C[1, 2]) / s0, (C[0, 2] - C[2, 0]) / s0, (C[1, 0] - C[0, 1]) / s0])
    s1 = 2.0 * sq(1.0 + C[0, 0] - C[1, 1] - C[2, 2])
    q_b = jnp.array([(C[2, 1] - C[1, 2]) / s1, 0.25 * s1, (C[0, 1] + C[1, 0]) / s1, (C[0, 2] + C[2, 0]) / s1])
    s2 = 2.0 * sq(1.0 + C[1, 1] - C[0, 0] - C[2, 2])
    q_c = jnp.array([(C[0, 2] - C[2, 0]) / s2, (C[0, 1] + C[1, 0]) / s2, 0.25 * s2, (C[1, 2] + C[2, 1]) / s2])
    s3 = 2.0 * sq(1.0 + C[2, 2] - C[0, 0] - C[1, 1])
    q_d = jnp.array([(C[1, 0] - C[0, 1]) / s3, (C[0, 2] + C[2, 0]) / s3, (C[1, 2] + C[2, 1]) / s3, 0.25 * s3])
    q = jnp.stack([q_a, q_b, q_c, q_d])[i]
    return quat_normalize(q)


@jax.jit
def dcm_from_euler(euler: Vec3) -> Mat3:
    """``C_b^n = R_z(yaw) R_y(pitch) R_x(roll)`` from ``[roll, pitch, yaw]`` (Groves Eq. 2.22)."""
    r, p, y = euler[0], euler[1], euler[2]
    cr, sr, cp, sp, cy, sy = jnp.cos(r), jnp.sin(r), jnp.cos(p), jnp.sin(p), jnp.cos(y), jnp.sin(y)
    return jnp.array(
        [
            [cp * cy, -cr * sy + sr * sp * cy, sr * sy + cr * sp * cy],
            [cp * sy, cr * cy + sr * sp * sy, -sr * cy + cr * sp * sy],
            [-sp, sr * cp, cr * cp],
        ]
    )


@jax.jit
def euler_from_dcm(C: Mat3) -> Vec3:
    """``[roll, pitch, yaw]`` from ``C_b^n`` (Groves Eq. 2.23). Pitch uses ``atan2`` rather than
    ``asin``, so it keeps full precision near +-90 deg; there roll and yaw are not separable
    (gimbal lock) and their sum/difference is what the DCM determines."""
    pitch = jnp.arctan2(-C[2, 0], jnp.sqrt(C[2, 1] ** 2 + C[2, 2] ** 2))
    roll = jnp.arctan2(C[2, 1], C[2, 2])
    yaw = jnp.arctan2(C[1, 0], C[0, 0])
    return jnp.stack([roll, pitch, yaw])


@jax.jit
def quat_from_euler(euler: Vec3) -> Quat:
    """``q_b^n`` from ``[roll, pitch, yaw]`` (product of the three axis quaternions)."""
    hr, hp, hy = 0.5 * euler[0], 0.5 * euler[1], 0.5 * euler[2]
    cr, sr, cp, sp, cy, sy = jnp.cos(hr), jnp.sin(hr), jnp.cos(hp), jnp.sin(hp), jnp.cos(hy), jnp.sin(hy)
    q = jnp.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )
    return quat_normalize(q)


@jax.jit
def euler_from_quat(q: Quat) -> Vec3:
    """``[roll, pitch, yaw]`` from ``q_b^n``."""
    return euler_from_dcm(dcm_from_quat(q))


@jax.jit
def rotvec_to_quat(phi: Vec3) -> Quat:
    """``exp``: the quaternion of a rotation by ``|phi|`` about ``phi / |phi|``.

    Uses the Taylor series below 1e-4 rad so that value and gradient are exact at zero.
    """
    return jnp.stack(_rrotvec_to_quat(rows(phi)))


@jax.jit
def quat_to_rotvec(q: Quat) -> Vec3:
    """``log``: the rotation vector of a unit quaternion, angle in [0, pi] (sign of q chosen so
    that the scalar part is non-negative). Safe (value and gradient) near the identity."""
    return jnp.stack(_rquat_to_rotvec(rows(q)))
