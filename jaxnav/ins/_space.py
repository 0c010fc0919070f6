"""The INS state manifold: geodetic position, velocity, attitude quaternion, sensor errors.

State ``x (22,)`` and tangent ``dx (21,)`` as in :mod:`jaxnav.ins._layout`:
``[dp_NED (m), dv (m/s), phi (rad, navigation-frame rotation vector), d errors (12)]``.

* ``retract``: position moved by a NED step in the local chart at ``x`` (``lat + dN/(R_M+h)``,
  ``lon + dE/((R_N+h) cos lat)``, ``h - dD``), velocity added, ``q <- exp(phi) (x) q``
  (left, navigation-frame perturbation), errors added.
* ``difference``: its exact inverse.
* ``mean`` (paper Sec. 3.2, Eqs. 29-30), two choices per part (docs/design.md, "Means on the
  manifold"):

  - position ``"chart"`` (default): the weighted sum of latitude, longitude and height, which is
    the exact tangent mean of ``difference`` (``sum w_i (x_i [-] m) = 0`` in position, since the
    chart at ``m`` is linear in the coordinates); ``"ecef"``: the paper's Eq. (29), positions
    averaged in ECEF and converted back (differs by the Earth's curvature over the spread of
    the points, micrometres for metre-spread points);
  - attitude ``"newton"`` (default): from the normalised, sign-aligned weighted quaternion sum
    (the chordal mean ``q_c``), one Newton step on ``sum w_i log(q_i (x) q*) = 0`` with the
    rotation vectors ``phi_i = log(q_i (x) q_c*)`` and the inverse right Jacobian of SO(3),
    ``log(exp(phi) exp(-d)) = phi - J_r^-1(phi) d + O(d^2)`` (Barfoot 2017, Eq. 7.76):
    ``d = (sum w_i J_i)^-1 sum w_i phi_i``. It is as close to the intrinsic mean as three
    iterations of the paper's scheme (``tests/test_ins_space.py`` measures both on skewed point
    sets), with one logarithm per point instead of three. ``"iterative"``: the paper's steps 1-7,
    ``phi_i = log(q_i (x) q*)``, ``q <- exp(sum w_i phi_i) (x) q``, ``quat_iterations`` times
    from the chordal mean (:func:`quaternion_mean`).

  Other components: weighted sums. Covariances are formed from ``difference(x_i, mean)`` in the
  tangent space: this is how docs/design.md resolves the paper's Eq. (30) "quaternion
  covariance".
* ``origin`` (``InsSpace(origin=(lat0, lon0))``): the state's latitude and longitude are
  offsets from a fixed origin, which float32 holds finely; the radii and ``cos lat`` are taken
  at ``lat0 +`` the offset (docs/design.md, "Position origin (float32)").
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._fastmath import atan2
from .._linalg import mv
from .._spaces import AbstractStateSpace
from .._staging import all_of, stage
from ._earth import ecef_to_geodetic, geodetic_to_ecef, radii
from ._layout import STATE, TANGENT
from ._rotation import (
    _cross,
    _dot,
    _rdot,
    _rquat_conj,
    _rquat_mul,
    _rquat_normalize,
    _rquat_to_rotvec,
    _rrotvec_to_quat,
    quat_conj,
    quat_mul,
    quat_normalize,
    quat_to_rotvec,
    rotvec_to_quat,
    rows,
)

__all__ = ["InsSpace", "quaternion_mean", "position_origin", "to_origin", "from_origin"]


def position_origin(origin) -> tuple[float, float] | None:
    """The position origin of an INS model as ``(lat0, lon0)`` Python floats [rad], or ``None``
    (absolute positions). Accepts ``None``, ``(lat0, lon0)`` or a position ``(lat0, lon0, h)``
    (its height is not used: the state's height stays absolute). A concrete value on the host
    (float64): it is a static field of the model, fixed when the model is built, not traced
    and not differentiated (docs/design.md, "Position origin (float32)")."""
    if origin is None:
        return None
    try:
        o = np.asarray(origin, dtype=np.float64).reshape(-1)
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError) as e:
        raise ValueError(
            "INS position origin must be known when the model is built (concrete numbers on the "
            f"host), not a traced value; got {origin!r}."
        ) from e
    except (TypeError, ValueError) as e:
        raise ValueError(
            f"INS position origin must be numbers (lat0, lon0[, h]) in radians; got {origin!r}."
        ) from e
    if o.shape not in ((2,), (3,)) or not np.all(np.isfinite(o)):
        raise ValueError(
            f"INS position origin must be (lat0, lon0) or (lat0, lon0, h), finite, latitude and "
            f"longitude in radians; got {origin!r}."
        )
    if abs(o[0]) >= 0.5 * np.pi:
        raise ValueError(f"INS position origin: latitude {o[0]!r} rad is not inside (-pi/2, pi/2).")
    return (float(o[0]), float(o[1]))


def to_origin(x, origin) -> np.ndarray:
    """States or positions with absolute ``[lat, lon, ...]`` leading their last axis (a 22-state
    ``(..., 22)``, a position ``(..., 3)``) in the offset form of ``origin``
    (:func:`position_origin`): ``lat - lat0``, ``lon - lon0``, the rest unchanged. NumPy,
    float64, on the host (the subtraction of two large numbers must not run in float32)."""
    x = np.array(x, dtype=np.float64)
    o = position_origin(origin)
    if o is not None:
        x[..., 0] -= o[0]
        x[..., 1] -= o[1]
    return x


def from_origin(x, origin) -> np.ndarray:
    """The inverse of :func:`to_origin`: offset-form states or positions back to absolute
    latitude and longitude (NumPy, float64; e.g. a float32 filter's estimates, for scoring)."""
    x = np.array(x, dtype=np.float64)
    o = position_origin(origin)
    if o is not None:
        x[..., 0] += o[0]
        x[..., 1] += o[1]
    return x


def _origin_shift(origin, dtype=float):
    """``[lat0, lon0, 0]``: what a position ``[lat, lon, h]`` loses in the offset form of
    ``origin`` (a :func:`position_origin` tuple), as an array of ``dtype``; for traced positions
    (:func:`to_origin` is the host form)."""
    return jnp.asarray([origin[0], origin[1], 0.0], dtype=dtype)


def _lat(lat, origin):
    """The absolute latitude of a state's latitude entry ``lat`` (an offset with an origin)."""
    return lat if origin is None else origin[0] + lat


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
    """The 22-state INS manifold (21-dim tangent).

    Args:
        position_mean: ``"chart"`` (default) or ``"ecef"`` (the paper's Eq. 29).
        quat_mean: ``"newton"`` (default) or ``"iterative"`` (the paper's steps 1-7).
        quat_iterations: iterations of the ``"iterative"`` quaternion mean.
        origin: ``None`` (default): the state's position is absolute ``[lat, lon, h]``; or
            ``(lat0, lon0)`` [rad] (:func:`position_origin`): it is ``[lat - lat0, lon - lon0,
            h]``, offsets from a fixed origin, which float32 holds to micrometres where it holds
            absolute radians only to decimetres (docs/design.md, "Position origin (float32)").
            Static: a model per origin, not differentiated.
    """

    position_mean: str = eqx.field(static=True, default="chart")
    quat_mean: str = eqx.field(static=True, default="newton")
    quat_iterations: int = eqx.field(static=True, default=3)
    origin: tuple[float, float] | None = eqx.field(static=True, default=None, converter=position_origin)

    def __check_init__(self):
        if self.position_mean not in ("chart", "ecef"):
            raise ValueError(
                f"InsSpace(position_mean=...) must be 'chart' or 'ecef'; got {self.position_mean!r}."
            )
        if self.quat_mean not in ("newton", "iterative"):
            raise ValueError(
                f"InsSpace(quat_mean=...) must be 'newton' or 'iterative'; got {self.quat_mean!r}."
            )

    def tangent_dim(self, n: int) -> int:
        if n != 22:
            raise ValueError(f"`jaxnav.ins.InsSpace` expects the 22-state INS vector; got n = {n}.")
        return 21

    def retract(self, x, dx):
        S, D = STATE, TANGENT
        pos = x[S.pos]
        lat = _lat(pos[0], self.origin)
        rm, rn = radii(lat)
        new_pos = pos + jnp.stack([dx[0] / (rm + pos[2]), dx[1] / ((rn + pos[2]) * jnp.cos(lat)), -dx[2]])
        q = quat_normalize(quat_mul(rotvec_to_quat(dx[D.att]), x[S.quat]))
        return jnp.concatenate([new_pos, x[S.vel] + dx[D.vel], q, x[S.sensor] + dx[D.sensor]])

    def difference(self, y, x):
        S = STATE
        phi = quat_to_rotvec(quat_mul(y[S.quat], quat_conj(x[S.quat])))
        return jnp.concatenate(
            [
                _position_offsets(y[None, S.pos], x[S.pos], self.origin)[0],
                y[S.vel] - x[S.vel],
                phi,
                y[S.sensor] - x[S.sensor],
            ]
        )

    def retract_points(self, x, dX):
        return self.retract_columns(x, dX.T).T

    def retract_columns(self, x, d):
        # retract for every column of d (d, N), on the points' components as rows (one array per
        # component over the points; jaxnav.ins._rotation): the same arithmetic as retract.
        S, D = STATE, TANGENT
        pos = x[S.pos]
        lat = _lat(pos[0], self.origin)
        rm, rn = radii(lat)
        new_pos = jnp.stack(
            [pos[0] + d[0] / (rm + pos[2]), pos[1] + d[1] / ((rn + pos[2]) * jnp.cos(lat)), pos[2] - d[2]]
        )
        xq = rows(x[S.quat])
        qa = stage(_rrotvec_to_quat, rows(d[D.att]))
        q = stage(lambda a: _rquat_normalize(_rquat_mul(a, xq)), qa)
        return jnp.concatenate(
            [new_pos, x[S.vel][:, None] + d[D.vel], jnp.stack(q), x[S.sensor][:, None] + d[D.sensor]]
        )

    def difference_points(self, Y, x):
        return self.difference_columns(Y.T, x).T

    def difference_columns(self, y, x):
        # difference for every column of y (22, N), on rows (as retract_columns).
        return _differences_with(y, x, _attitude_differences(y[STATE.quat], x[STATE.quat]), self.origin)

    def mean(self, X, w):
        return self.mean_columns(X.T, w)

    def euclidean_slice(self, c, e):
        # The sensor-error states are flat (retract: +, difference: -, mean: weighted sum) and
        # nothing else depends on them; their tangent is the state's shifted by the quaternion.
        S, D = STATE.sensor, TANGENT.sensor
        if S.start <= c <= e <= S.stop:
            return (c - S.start + D.start, e - S.start + D.start)
        return None

    def mean_columns(self, X, w):
        """The mean of the points given as columns ``X (22, N)``."""
        return self._mean_columns(X, w)[0]

    def mean_difference_columns(self, X, w):
        """The mean and the points' differences from it (columns), with the attitude
        deviations from the Newton mean's own logarithms ``phi_i = log(q_i (x) q_c*)``:
        ``log(q_i (x) q*) = log(exp(phi_i) exp(-d)) = phi_i - J_r^-1(phi_i) d + O(|d|^2)``
        (Barfoot 2017, Eq. 7.76), which saves a quaternion product and logarithm per point,
        taken only while the step ``d`` from the chordal mean ``q_c`` is below
        ``_MEAN_LOG_STEP`` for the whole batch (the remainder is then round-off; the nearly
        symmetric sigma points of a converged filter), else the exact logarithms;
        ``difference_columns`` from the mean with ``quat_mean="iterative"``. docs/design.md,
        "Attitude deviations from the mean's logarithms"."""
        if self.quat_mean != "newton" or not _DEVIATIONS_FROM_MEAN_LOGS:
            return super().mean_difference_columns(X, w)
        S = STATE
        m, (phi, c, d) = self._mean_columns(X, w)
        # Only where the remainder is round-off: |d| below _MEAN_LOG_STEP for every run of the
        # batch (an unbatched predicate, so one branch runs), else the exact logarithms.
        small = all_of(jax.lax.stop_gradient(d @ d) < _MEAN_LOG_STEP**2)
        att = jax.lax.cond(
            small,
            lambda phi, c, d, Xq, mq: jnp.stack(_shift_logs(phi, c, rows(d))),
            lambda phi, c, d, Xq, mq: _attitude_differences(Xq, mq),
            phi,
            c,
            d,
            X[S.quat],
            m[S.quat],
        )
        return m, _differences_with(X, m, att, self.origin)

    def _mean_columns(self, X, w):
        """``(mean, parts)``: the mean of the columns ``X (22, N)`` and, for the Newton
        quaternion mean, its ``(phi, c, d)`` (:func:`_newton_quaternion_mean`), else ``None``."""
        S = STATE
        # Every weighted sum of the points in one product (one batched matvec under vmap rather
        # than a reduction per component), of the points with their quaternions sign-aligned
        # and their longitudes unwrapped about the first point.
        lon0 = X[1, 0]
        ref = X[S.quat, jnp.argmax(w)]
        sign = jnp.where(_rdot(rows(X[S.quat]), rows(ref)) < 0, -1.0, 1.0)
        Xa = jnp.concatenate([X[:1], _wrap_pi(X[1:2] - lon0), X[2:6], X[S.quat] * sign[None, :], X[S.sensor]])
        s = mv(Xa, w)
        if self.position_mean == "ecef":  # Eq. (29)
            P = X[S.pos].T
            if self.origin is not None:  # absolute coordinates for the ECEF conversion
                shift = _origin_shift(self.origin, P.dtype)
                pos = ecef_to_geodetic(_wsum(w, jax.vmap(geodetic_to_ecef)(P + shift[None, :]))) - shift
            else:
                pos = ecef_to_geodetic(_wsum(w, jax.vmap(geodetic_to_ecef)(P)))
        else:
            pos = jnp.stack([s[0], _wrap_pi(s[1] + lon0), s[2]])
        parts = None
        if self.quat_mean == "newton":
            q, parts = _newton_quaternion_mean(Xa[S.quat], w, quat_normalize(s[S.quat]))
        else:
            q = quaternion_mean(Xa[S.quat].T, w, self.quat_iterations)
        return jnp.concatenate([pos, s[S.vel], q, s[S.sensor]]), parts


# Whether InsSpace.mean_difference_columns takes the attitude deviations from the mean's
# logarithms (benchmarks/probes/bench_mean_logs.py switches it off for its A/B; read when traced).
_DEVIATIONS_FROM_MEAN_LOGS = True
#: The largest Newton step |d| [rad] with which the attitude deviations come from the mean's
#: logarithms: their remainder, about 0.1 |d|^2 max|phi_i| (tests/test_ins_space.py), is then
#: below 1e-15 rad. The step is ~1e-8 once a filter has converged and up to ~0.1 rad while the
#: attitude spread is tens of degrees (measured on the circle study's first seconds).
_MEAN_LOG_STEP = 1e-7


def _differences_with(y, x, att, origin=None):
    """``difference_columns(y, x)`` with its attitude rows ``att (3, N)`` given (``origin``:
    :class:`InsSpace`'s)."""
    S = STATE
    return jnp.concatenate(
        [
            _position_offsets_columns(y[S.pos], x[S.pos], origin),
            y[S.vel] - x[S.vel][:, None],
            att,
            y[S.sensor] - x[S.sensor][:, None],
        ]
    )


def _attitude_differences(Yq, xq):
    """``log(q_i (x) x*)`` for the quaternions given as columns ``Yq (4, N)`` against ``xq``:
    ``(3, N)``."""
    xc = _rquat_conj(rows(xq))
    rel = stage(lambda q: _rquat_mul(q, xc), rows(Yq))
    return jnp.stack(stage(_rquat_to_rotvec, rel))


def _shift_logs(phi, c, d):
    """``phi_i - J_r^-1(phi_i) d`` on rows, ``J_r^-1(phi) = I + 1/2 [phi x] + c [phi x]^2`` and
    ``[phi x]^2 d = phi (phi . d) - |phi|^2 d`` (:func:`_log_and_jacobian_coeff`'s ``c``)."""
    px = _cross(phi, d)
    pd, pp = _rdot(phi, d), _rdot(phi, phi)
    return tuple(phi[k] - d[k] - 0.5 * px[k] - c * (phi[k] * pd - pp * d[k]) for k in range(3))


def _wrap_pi(a):
    """Angle in ``[-pi, pi]`` (by rounding, cheaper than a remainder)."""
    return a - (2.0 * jnp.pi) * jnp.round(a / (2.0 * jnp.pi))


def _position_offsets(P, ref, origin=None):
    """NED offsets ``(N, 3)`` [m] of the geodetic positions ``P (N, 3)`` from ``ref`` in the
    chart at ``ref`` (radii at ``ref``; longitude differences wrapped); with an ``origin``
    (:class:`InsSpace`), ``P`` and ``ref`` are offsets from it and the radii are taken at
    ``ref``'s absolute latitude."""
    return _position_offsets_columns(P.T, ref, origin).T


def _position_offsets_columns(P, ref, origin=None):
    """:func:`_position_offsets` of the positions as columns, ``P (3, N)`` -> ``(3, N)``."""
    lat = _lat(ref[0], origin)
    rm, rn = radii(lat)
    return jnp.stack(
        [
            (P[0] - ref[0]) * (rm + ref[2]),
            _wrap_pi(P[1] - ref[1]) * ((rn + ref[2]) * jnp.cos(lat)),
            -(P[2] - ref[2]),
        ]
    )


def _log_and_jacobian_coeff(q):
    """``(phi, c)`` for unit quaternions given as rows ``q`` (four arrays over the points): the
    rotation vectors (rows, as :func:`quat_to_rotvec`) and
    ``c = 1/theta^2 - (1 + cos theta)/(2 theta sin theta)``, the coefficient of ``[phi x]^2`` in
    the inverse right Jacobian ``J_r^-1(phi) = I + 1/2 [phi x] + c [phi x]^2`` (Barfoot 2017,
    Eq. 7.76), from the same half-angle: ``(1 + cos theta)/(2 sin theta) = q0 / (2 |v|)``."""
    neg = q[0] < 0
    q = tuple(jnp.where(neg, -c, c) for c in q)
    v, q0 = q[1:], q[0]
    s2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    small = s2 < 1e-12
    s = jnp.sqrt(jnp.where(small, 1.0, s2))
    theta = 2.0 * atan2(s, q0)  # a polynomial on CPU (jaxnav._fastmath)
    scale = jnp.where(small, 2.0 / q0 - 2.0 * s2 / (3.0 * q0**3), theta / s)
    t2 = jnp.where(small, 1.0, theta * theta)
    c = jnp.where(
        small | (t2 < 1e-8), 1.0 / 12.0 + t2 / 720.0, 1.0 / t2 - q0 / (2.0 * jnp.where(small, 1.0, theta) * s)
    )
    return tuple(scale * a for a in v), c


def _newton_quaternion_mean(Q, w, qc):
    """One Newton step (module docstring) from the chordal mean ``qc`` of the sign-aligned
    quaternions given as columns ``Q (4, N)``, on the points' components as rows: ``(q,
    (phi, c, d))``, the mean, the points' logarithms about ``qc`` and their Jacobian
    coefficients (rows) and the step ``d (3,)``."""
    qcc = _rquat_conj(rows(qc))
    rel = stage(lambda q: _rquat_mul(q, qcc), rows(Q))
    phi, c = stage(_log_and_jacobian_coeff, rel)
    # A = sum w_i J_i = I + 1/2 [b x] + sum w_i c_i (phi_i phi_i^T - |phi_i|^2 I), b = sum w phi.
    pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    sums = mv(jnp.stack(list(phi) + [c * (phi[i] * phi[j]) for i, j in pairs]), w)
    b = sums[:3]
    Mp = dict(zip(pairs, sums[3:]))
    M = [[Mp[(min(i, j), max(i, j))] for j in range(3)] for i in range(3)]
    tr = M[0][0] + M[1][1] + M[2][2]
    A = [[M[i][j] + (1.0 - tr if i == j else 0.0) for j in range(3)] for i in range(3)]
    A[0][1], A[0][2], A[1][2] = A[0][1] - 0.5 * b[2], A[0][2] + 0.5 * b[1], A[1][2] - 0.5 * b[0]
    A[1][0], A[2][0], A[2][1] = A[1][0] + 0.5 * b[2], A[2][0] - 0.5 * b[1], A[2][1] + 0.5 * b[0]
    d = _solve3(A, b)
    return quat_normalize(quat_mul(rotvec_to_quat(d), qc)), (phi, c, d)


def _solve3(A, b):
    """``A^-1 b`` for a 3 x 3 ``A`` (nested lists of scalars) by Cramer's rule (``A`` is near
    the identity here)."""
    c0 = [
        A[1][1] * A[2][2] - A[1][2] * A[2][1],
        A[1][2] * A[2][0] - A[1][0] * A[2][2],
        A[1][0] * A[2][1] - A[1][1] * A[2][0],
    ]
    det = A[0][0] * c0[0] + A[0][1] * c0[1] + A[0][2] * c0[2]
    adj = [
        [c0[0], A[0][2] * A[2][1] - A[0][1] * A[2][2], A[0][1] * A[1][2] - A[0][2] * A[1][1]],
        [c0[1], A[0][0] * A[2][2] - A[0][2] * A[2][0], A[0][2] * A[1][0] - A[0][0] * A[1][2]],
        [c0[2], A[0][1] * A[2][0] - A[0][0] * A[2][1], A[0][0] * A[1][1] - A[0][1] * A[1][0]],
    ]
    return jnp.stack([(adj[i][0] * b[0] + adj[i][1] * b[1] + adj[i][2] * b[2]) / det for i in range(3)])
