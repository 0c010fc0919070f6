"""NED strapdown mechanization from IMU increments (Savage 1998; Shin 2005 Ch. 2; KF-GINS).

One step integrates attitude, velocity and position over ``(t_{k-1}, t_k]`` from the
increments ``dtheta_k = int omega_ib^b dt`` [rad] and ``dvel_k = int f^b dt`` [m/s] and the
previous ones (two-sample coning and sculling, which are exact for linearly varying rates):

* velocity (Shin Eqs. 2.48-2.53): ``dv_b = dvel + 1/2 dtheta x dvel`` (rotation) ``+ 1/12
  (dtheta_prev x dvel + dvel_prev x dtheta)`` (sculling);
  ``v_k = v_{k-1} + (I - 1/2 [zeta x]) C_b^n(k-1) dv_b + (g - (2 w_ie + w_en) x v)_{mid} dt``,
  ``zeta = (w_ie + w_en)_{mid} dt``;
* position (Shin Eqs. 2.56-2.58): trapezoidal in velocity with the radii at the mid-interval;
* attitude (Shin Eqs. 2.37-2.43): ``phi = dtheta + 1/12 dtheta_prev x dtheta`` (coning),
  ``q_k = q(-zeta) (x) q_{k-1} (x) q(phi)``, normalised.

The Earth terms at the mid-interval are taken at an explicit half step (position and velocity
advanced by ``dt/2`` with the start-of-interval rates), which keeps the step a pure function of
the state and this and the previous IMU sample. The same terms serve the velocity (gravity,
Coriolis, ``zeta``) and the position update (its radii, as KF-GINS's ``posUpdate`` takes them at
its half-step position): a second evaluation at the trapezoidal mid-point differs from them by
``O(dt^2)`` in latitude and height, i.e. by about 1e-13 relative in the radii
(docs/design.md, "One set of mid-interval Earth terms").
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._staging import stage
from ._earth import OMEGA_IE, EarthTerms, earth_terms, radii
from ._layout import STATE
from ._rotation import _cross, _rdcm, _rdot, _rmatvec, _rquat_mul, _rquat_normalize, _rrotvec_to_quat, rows

__all__ = ["NavState", "strapdown_step", "strapdown_rows", "RowsOf", "mechanize", "rates_to_increments"]

Vec3 = Float[ArrayLike, "3"]


class NavState(eqx.Module):
    """Position ``[lat, lon, h]`` (rad, rad, m), NED velocity [m/s], attitude ``q_b^n``."""

    pos: Float[ArrayLike, "3"]
    vel: Float[ArrayLike, "3"]
    quat: Float[ArrayLike, "4"]

    def to_vector(self) -> Float[ArrayLike, "10"]:
        return jnp.concatenate([self.pos, self.vel, self.quat])

    @classmethod
    def from_vector(cls, x: Float[ArrayLike, " k"]) -> NavState:
        """The first 10 entries of a state vector: pos, vel, quat."""
        return cls(pos=x[STATE.pos], vel=x[STATE.vel], quat=x[STATE.quat])


def _pos_rate(pos: Vec3, vel: Vec3) -> Vec3:
    """``d[lat, lon, h]/dt = D^-1 v`` (paper Eq. 4, with the radii of docs/design.md)."""
    rm, rn = radii(pos[0])
    return jnp.stack([vel[0] / (rm + pos[2]), vel[1] / ((rn + pos[2]) * jnp.cos(pos[0])), -vel[2]])


# The step is written on rows (:mod:`jaxnav.ins._rotation`): a vector is a tuple of its
# components, each an array of one broadcastable shape. One state gives scalars; a batch of
# points (InsProcess.points) gives one array per component over the points, so every operation
# is elementwise on contiguous arrays. Its stages are separate computations
# (:func:`jaxnav._staging.stage`): XLA would otherwise evaluate the shared rotation and Earth
# terms once for every output component.
def _small_rotvec_to_quat(phi):
    """``exp`` of a rotation vector below 0.05 rad by its series (the terms to ``|phi|^6``:
    exact to round-off there, and no sine, cosine or square root): the navigation-frame
    rotation ``zeta = w_in dt`` of a step, at most about 1e-4 rad per second of ``dt``."""
    a2 = _rdot(phi, phi)
    c = 1.0 - a2 / 8.0 * (1.0 - a2 / 48.0 * (1.0 - a2 / 120.0))
    s = 0.5 * (1.0 - a2 / 24.0 * (1.0 - a2 / 80.0 * (1.0 - a2 / 168.0)))
    return (c,) + tuple(s * p for p in phi)


def _gravity_coriolis(e: EarthTerms, vel):
    """``(g - (2 w_ie + w_en) x v, w_in)`` (rows) from the Earth terms at a position (Groves
    5.41, 5.44)."""
    w_ie = (OMEGA_IE * e.cos, 0.0 * e.cos, OMEGA_IE * -e.sin)
    w_en = (vel[1] * e.inv_rn_h, -vel[0] * e.inv_rm_h, -vel[1] * e.tan_rn_h)
    c = _cross(tuple(2.0 * a + b for a, b in zip(w_ie, w_en)), vel)
    return (0.0 - c[0], 0.0 - c[1], e.g - c[2]), tuple(a + b for a, b in zip(w_ie, w_en))


def strapdown_step(
    nav: NavState,
    dtheta_prev: Vec3,
    dvel_prev: Vec3,
    dtheta: Vec3,
    dvel: Vec3,
    dt: Float[ArrayLike, ""],
    earth: Callable[[Float[ArrayLike, ""], Float[ArrayLike, ""]], EarthTerms] = earth_terms,
) -> NavState:
    """Advance ``nav`` from ``t_{k-1}`` to ``t_k = t_{k-1} + dt`` with compensated increments.

    ``earth(lat, h)`` gives the Earth terms (:func:`jaxnav.ins.earth_terms`, exact; or the
    expansion :func:`jaxnav.ins.local_earth` shared by nearby points)."""
    pos, vel, q = strapdown_rows(
        *(rows(a) for a in (nav.pos, nav.vel, nav.quat, dtheta_prev, dvel_prev, dtheta, dvel)), dt, earth
    )
    return NavState(pos=jnp.stack(pos), vel=jnp.stack(vel), quat=jnp.stack(q))


class RowsOf(eqx.Module):
    """The rows ``[start, start + size)`` of ``a`` (components on its first axis) as a vector of
    :func:`strapdown_rows`, taken inside each stage that reads them: a stage's operands are
    materialised, so whole arrays pass as they are where their rows would each be copied
    (e.g. the state's position, velocity and attitude rows of the points ``X (22, N)``)."""

    a: Array
    start: int = eqx.field(static=True)
    size: int = eqx.field(static=True)


def _rows(v) -> tuple:
    """A vector of :func:`strapdown_rows` as the tuple of its components."""
    if isinstance(v, RowsOf):
        return tuple(v.a[v.start + i] for i in range(v.size))
    return tuple(v) if isinstance(v, tuple) else rows(v)


def strapdown_rows(pos, vel, q, dtheta_prev, dvel_prev, dtheta, dvel, dt, earth=earth_terms):
    """:func:`strapdown_step` on rows: every vector a tuple of its components (arrays of one
    broadcastable shape, e.g. one per sigma point), an array with its components on the first
    axis, or :class:`RowsOf` rows of a larger array; returns the rows ``(pos, vel, quat)``.

    The step (module docstring) runs as stages, each a computation of its own
    (:func:`jaxnav._staging.stage`), so that the Earth terms, the rotation and the velocity are
    computed once and not again in every output component. The inputs enter the stages as given
    and are split into components inside them."""
    E = lambda lat, h: tuple(earth(lat, h))  # noqa: E731

    def e_start(pos):
        pos = _rows(pos)
        return E(pos[0], pos[2])

    def half_step(pos, vel, q, dtheta_prev, dvel_prev, dtheta, dvel, e0, dt):
        pos, vel, q, dtheta_prev, dvel_prev, dtheta, dvel = (
            _rows(v) for v in (pos, vel, q, dtheta_prev, dvel_prev, dtheta, dvel)
        )
        e0 = EarthTerms(*e0)
        C_bn = _rdcm(q)
        # Body-frame velocity increment: rotation and sculling compensation.
        c1, c2, c3 = _cross(dtheta, dvel), _cross(dtheta_prev, dvel), _cross(dvel_prev, dtheta)
        dv_b = tuple(dvel[i] + 0.5 * c1[i] + (c2[i] + c3[i]) / 12.0 for i in range(3))
        # Mid-interval Earth terms from an explicit half step.
        a0, _ = _gravity_coriolis(e0, vel)
        Cdv = _rmatvec(C_bn, dvel)
        vel_half = tuple(vel[i] + 0.5 * (Cdv[i] + a0[i] * dt) for i in range(3))
        v_avg = tuple(0.5 * (vel[i] + vel_half[i]) for i in range(3))
        pos_half = (pos[0] + 0.5 * dt * (v_avg[0] * e0.inv_rm_h), pos[2] + 0.5 * dt * -v_avg[2])
        dv_n = _rmatvec(C_bn, dv_b)
        return vel_half, pos_half, dv_n

    def mid_rates(vel_half, e_half, dt):
        a_mid, w_in_mid = _gravity_coriolis(EarthTerms(*e_half), vel_half)
        zeta = tuple(w * dt for w in w_in_mid)
        return zeta, a_mid

    def velocity(pos, vel, zeta, dv_n, a_mid, dt):  # Shin Eq. 2.48-2.53
        pos, vel = _rows(pos), _rows(vel)
        zx = _cross(zeta, dv_n)
        vel_new = tuple(
            vel[i] + dv_n[i] - 0.5 * zx[i] + a_mid[i] * dt  # (I - 1/2 [zeta x]) dv_n
            for i in range(3)
        )
        # Position: trapezoidal velocity (the radii at the mid-interval: lat_lon).
        h_new = pos[2] - 0.5 * (vel[2] + vel_new[2]) * dt
        return vel_new, h_new

    def lat_lon(pos, vel, vel_new, e_mid, dt):
        pos, vel = _rows(pos), _rows(vel)
        e_mid = EarthTerms(*e_mid)
        lat_new = pos[0] + 0.5 * (vel[0] + vel_new[0]) * e_mid.inv_rm_h * dt
        lon_new = pos[1] + 0.5 * (vel[1] + vel_new[1]) * e_mid.inv_rn_h_cos * dt
        return lat_new, lon_new

    def rotations(zeta, dtheta_prev, dtheta):  # Shin Eq. 2.37-2.43: coning; q(phi), q(-zeta)
        dtheta_prev, dtheta = _rows(dtheta_prev), _rows(dtheta)
        cn = _cross(dtheta_prev, dtheta)
        phi = tuple(dtheta[i] + cn[i] / 12.0 for i in range(3))
        return _rrotvec_to_quat(phi), _small_rotvec_to_quat(tuple(-z for z in zeta))

    def nav_rotation(q, qz):
        return _rquat_mul(qz, _rows(q))

    def body_rotation(qzq, qphi):
        return _rquat_normalize(_rquat_mul(qzq, qphi))

    e0 = stage(E, pos[0], pos[2]) if isinstance(pos, tuple) else stage(e_start, pos)
    vel_half, pos_half, dv_n = stage(half_step, pos, vel, q, dtheta_prev, dvel_prev, dtheta, dvel, e0, dt)
    e_half = stage(E, pos_half[0], pos_half[1])
    zeta, a_mid = stage(mid_rates, vel_half, e_half, dt)
    vel_new, h_new = stage(velocity, pos, vel, zeta, dv_n, a_mid, dt)
    lat_new, lon_new = stage(lat_lon, pos, vel, vel_new, e_half, dt)
    qphi, qz = stage(rotations, zeta, dtheta_prev, dtheta)
    qzq = stage(nav_rotation, q, qz)
    q_new = stage(body_rotation, qzq, qphi)
    return (lat_new, lon_new, h_new), vel_new, q_new


@eqx.filter_jit
def mechanize(
    nav0: NavState,
    dtheta: Float[ArrayLike, "N 3"],
    dvel: Float[ArrayLike, "N 3"],
    dt: Float[ArrayLike, " N"],
) -> NavState:
    """Pure inertial navigation over ``N`` increments with one ``lax.scan``.

    Args:
        nav0: the state at the time of the sample before ``dtheta[0]`` (``t_0 - dt[0]``).
        dtheta, dvel: increments over ``(t_{k-1}, t_k]``, compensated for sensor errors.
        dt: ``t_k - t_{k-1}`` [s].

    Returns:
        A :class:`NavState` whose leaves have a leading axis ``N`` (the state at each ``t_k``).
        The first step uses its own increments as the "previous" ones (no coning/sculling
        information is available before the first sample).
    """
    prev = (dtheta[0], dvel[0])

    def step(carry, inp):
        nav, (dth_p, dv_p) = carry
        dth, dv, h = inp
        nav = strapdown_step(nav, dth_p, dv_p, dth, dv, h)
        return (nav, (dth, dv)), nav

    _, out = jax.lax.scan(step, (nav0, prev), (dtheta, dvel, dt))
    return out


def rates_to_increments(
    t: Float[ArrayLike, " N"], omega: Float[ArrayLike, "N 3"], f: Float[ArrayLike, "N 3"]
) -> tuple[Array, Array, Array, Array]:
    """Rate samples ``(omega_ib^b [rad/s], f^b [m/s^2])`` at times ``t`` -> increments over
    ``(t_{k-1}, t_k]`` by the trapezoidal rule; returns ``(t[1:], dtheta, dvel, dt)``."""
    dt = jnp.diff(t)
    return (t[1:], 0.5 * (omega[1:] + omega[:-1]) * dt[:, None], 0.5 * (f[1:] + f[:-1]) * dt[:, None], dt)
