"""The INS state manifold: geodetic position, velocity, attitude quaternion, sensor errors.

State ``x (22,)`` and tangent ``dx (21,)`` as in :mod:`jaxnav.ins._layout`:
``[dp_NED (m), dv (m/s), phi (rad, navigation-frame rotation vector), d errors (12)]``.

* ``retract``: position moved by a NED step in the local chart at ``x`` (``lat + dN/(R_M+h)``,
  ``lon + dE/((R_N+h) cos lat)``, ``h - dD``), velocity added, ``q <- exp(phi) (x) q``
  (left, navigation-frame perturbation), errors added.
* ``difference``: its exact inverse.
* ``mean`` (paper Sec. 3.2, Eqs. 29-30): positions averaged in ECEF and converted back; the
  quaternion by the iterative rotation-vector mean (steps 1-7: ``phi_i = log(q_i (x) q*)``,
  ``q <- exp(sum w_i phi_i) (x) q``) with a fixed number of iterations (jit-friendly), started
  from the normalised weighted quaternion sum (the chordal mean, sign-aligned). The filter uses 3
  iterations (``quat_iterations``, a ``fori_loop``); :func:`quaternion_mean` defaults to 5. The
  count is not negligible where the heading is weakly observed, which accumulates the small
  per-step differences (the README gives the measured effect). Other components: weighted sums.
  Covariances are then formed from ``difference(x_i, mean)`` in the tangent space: this is how
  docs/design.md resolves the paper's Eq. (30) "quaternion covariance".
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._spaces import AbstractStateSpace
from ._earth import ecef_to_geodetic, geodetic_to_ecef, radii
from ._layout import STATE, TANGENT
from ._rotation import _dot, quat_conj, quat_mul, quat_normalize, quat_to_rotvec, rotvec_to_quat

__all__ = ["InsSpace", "quaternion_mean"]


def _wsum(w, X):
    """``w @ X``, the weighted sum of the rows, as multiply-and-sum (fuses under ``vmap``)."""
    return jnp.sum(w[:, None] * X, axis=0)


def quaternion_mean(Q, w, iterations: int = 5):
    """Weighted mean of unit quaternions ``Q (N, 4)`` (weights may be negative; sum to 1)."""
    ref = Q[jnp.argmax(w)]
    signs = jnp.where(_dot(Q, ref) < 0, -1.0, 1.0)
    Qa = Q * signs[:, None]
    q = quat_normalize(_wsum(w, Qa))

    def body(_, q):
        phis = jax.vmap(lambda qi: quat_to_rotvec(quat_mul(qi, quat_conj(q))))(Qa)
        return quat_normalize(quat_mul(rotvec_to_quat(_wsum(w, phis)), q))

    return jax.lax.fori_loop(0, iterations, body, q)


class InsSpace(AbstractStateSpace):
    """The 22-state INS manifold (21-dim tangent)."""

    quat_iterations: int = eqx.field(static=True, default=3)

    def tangent_dim(self, n: int) -> int:
        if n != 22:
            raise ValueError(f"`jaxnav.ins.InsSpace` expects the 22-state INS vector; got n = {n}.")
        return 21

    def retract(self, x, dx):
        S, D = STATE, TANGENT
        pos = x[S.pos]
        rm, rn = radii(pos[0])
        new_pos = pos + jnp.stack([dx[0] / (rm + pos[2]),
                                   dx[1] / ((rn + pos[2]) * jnp.cos(pos[0])), -dx[2]])
        q = quat_normalize(quat_mul(rotvec_to_quat(dx[D.att]), x[S.quat]))
        return jnp.concatenate([new_pos, x[S.vel] + dx[D.vel], q, x[S.sensor] + dx[D.sensor]])

    def difference(self, y, x):
        S = STATE
        pos = x[S.pos]
        rm, rn = radii(pos[0])
        dp = jnp.stack([(y[0] - pos[0]) * (rm + pos[2]),
                        (y[1] - pos[1]) * (rn + pos[2]) * jnp.cos(pos[0]), -(y[2] - pos[2])])
        phi = quat_to_rotvec(quat_mul(y[S.quat], quat_conj(x[S.quat])))
        return jnp.concatenate([dp, y[S.vel] - x[S.vel], phi, y[S.sensor] - x[S.sensor]])

    def mean(self, X, w):
        S = STATE
        r_e = jax.vmap(geodetic_to_ecef)(X[:, S.pos])
        pos = ecef_to_geodetic(_wsum(w, r_e))  # Eq. (29)
        q = quaternion_mean(X[:, S.quat], w, self.quat_iterations)
        return jnp.concatenate([pos, _wsum(w, X[:, S.vel]), q, _wsum(w, X[:, S.sensor])])
