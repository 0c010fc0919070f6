"""NED strapdown mechanization from IMU increments (Savage 1998; Shin 2005 Ch. 2; KF-GINS).

One step integrates attitude, velocity and position over ``(t_{k-1}, t_k]`` from the
increments ``dtheta_k = int omega_ib^b dt`` [rad] and ``dvel_k = int f^b dt`` [m/s] and the
previous ones (two-sample coning and sculling, which are exact for linearly varying rates):

* velocity (Shin Eqs. 2.48-2.53): ``dv_b = dvel + 1/2 dtheta x dvel`` (rotation) ``+ 1/12
  (dtheta_prev x dvel + dvel_prev x dtheta)`` (sculling);
  ``v_k = v_{k-1} + (I - 1/2 [zeta x]) C_b^n(k-1) dv_b + (g - (2 w_ie + w_en) x v)_{mid} dt``,
  ``zeta = (w_ie + w_en)_{mid} dt``;
* position (Shin Eqs. 2.56-2.58): trapezoidal in velocity with the radii at mid-height/latitude;
* attitude (Shin Eqs. 2.37-2.43): ``phi = dtheta + 1/12 dtheta_prev x dtheta`` (coning),
  ``q_k = q(-zeta) (x) q_{k-1} (x) q(phi)``, normalised.

The Earth terms at the mid-interval are taken at an explicit half step (position and velocity
advanced by ``dt/2`` with the start-of-interval rates), which keeps the step a pure function of
the state and this and the previous IMU sample.
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._earth import OMEGA_IE, EarthTerms, earth_terms, radii
from ._layout import STATE
from ._rotation import _dot, _matvec, dcm_from_quat, quat_mul, quat_normalize, rotvec_to_quat

__all__ = ["NavState", "strapdown_step", "mechanize", "rates_to_increments"]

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


def _gravity_coriolis(e: EarthTerms, vel: Vec3) -> tuple[Vec3, Vec3]:
    """``(g - (2 w_ie + w_en) x v, w_in)`` from the Earth terms at a position (Groves 5.41,
    5.44)."""
    w_ie = OMEGA_IE * jnp.stack([e.cos, jnp.zeros_like(e.cos), -e.sin])
    w_en = jnp.stack([vel[1] * e.inv_rn_h, -vel[0] * e.inv_rm_h, -vel[1] * e.tan_rn_h])
    g = jnp.stack([jnp.zeros_like(e.g), jnp.zeros_like(e.g), e.g])
    return g - jnp.cross(2.0 * w_ie + w_en, vel), w_ie + w_en


def _small_rotvec_to_quat(phi: Vec3) -> Float[Array, "4"]:
    """``exp`` of a rotation vector below 0.05 rad by its series (the terms to ``|phi|^6``:
    exact to round-off there, and no sine, cosine or square root): the navigation-frame
    rotation ``zeta = w_in dt`` of a step, at most about 1e-4 rad per second of ``dt``."""
    a2 = _dot(phi, phi)
    c = 1.0 - a2 / 8.0 * (1.0 - a2 / 48.0 * (1.0 - a2 / 120.0))
    s = 0.5 * (1.0 - a2 / 24.0 * (1.0 - a2 / 80.0 * (1.0 - a2 / 168.0)))
    return jnp.concatenate([jnp.reshape(c, (1,)), s * phi])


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
    pos, vel, q = nav.pos, nav.vel, nav.quat
    C_bn = dcm_from_quat(q)
    # Body-frame velocity increment: rotation and sculling compensation.
    dv_b = (dvel + 0.5 * jnp.cross(dtheta, dvel)
            + (jnp.cross(dtheta_prev, dvel) + jnp.cross(dvel_prev, dtheta)) / 12.0)
    # Mid-interval Earth terms from an explicit half step.
    e0 = earth(pos[0], pos[2])
    a0, _ = _gravity_coriolis(e0, vel)
    vel_half = vel + 0.5 * (_matvec(C_bn, dvel) + a0 * dt)
    v_avg = 0.5 * (vel + vel_half)
    pos_half = pos + 0.5 * dt * jnp.stack([v_avg[0] * e0.inv_rm_h, v_avg[1] * e0.inv_rn_h_cos,
                                           -v_avg[2]])
    a_mid, w_in_mid = _gravity_coriolis(earth(pos_half[0], pos_half[2]), vel_half)
    zeta = w_in_mid * dt
    dv_n = _matvec(C_bn, dv_b)
    vel_new = vel + dv_n - 0.5 * jnp.cross(zeta, dv_n) + a_mid * dt  # (I - 1/2 [zeta x]) dv_n
    # Position: trapezoidal velocity, radii at the mid-interval.
    h_new = pos[2] - 0.5 * (vel[2] + vel_new[2]) * dt
    h_mid = 0.5 * (pos[2] + h_new)
    lat_new = pos[0] + 0.5 * (vel[0] + vel_new[0]) * earth(pos[0], h_mid).inv_rm_h * dt
    e_mid = earth(0.5 * (pos[0] + lat_new), h_mid)
    lat_new = pos[0] + 0.5 * (vel[0] + vel_new[0]) * e_mid.inv_rm_h * dt
    lon_new = pos[1] + 0.5 * (vel[1] + vel_new[1]) * e_mid.inv_rn_h_cos * dt
    # Attitude: coning-compensated body rotation, navigation-frame rotation.
    phi = dtheta + jnp.cross(dtheta_prev, dtheta) / 12.0
    q_new = quat_mul(quat_mul(_small_rotvec_to_quat(-zeta), q), rotvec_to_quat(phi))
    return NavState(pos=jnp.stack([lat_new, lon_new, h_new]), vel=vel_new,
                    quat=quat_normalize(q_new))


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
    return (t[1:], 0.5 * (omega[1:] + omega[:-1]) * dt[:, None],
            0.5 * (f[1:] + f[:-1]) * dt[:, None], dt)
