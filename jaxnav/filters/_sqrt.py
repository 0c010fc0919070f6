"""Square-root forms of the EKF and of the sigma-point filters: the lower Cholesky factor ``L``
of the covariance (``P = L L^T``) is what is propagated, never ``P`` itself.

* Time update (Arasaratnam & Haykin 2009, "Cubature Kalman filters", IEEE TAC 54(6), Sec. VI,
  Eqs. (60)-(63); van der Merwe & Wan 2001, "The square-root unscented Kalman filter for
  state and parameter estimation", ICASSP, Alg. 3.1, Eqs. (20)-(21)): the predicted factor is
  ``L- = tria([sqrt(wc_i) dY_i ..., sqrt(Q)-columns])``, where ``tria(A)`` is the lower
  triangular ``L`` with ``L L^T = A A^T``, the transposed ``R`` of a QR of ``A^T``
  (:func:`tria`). The noise columns are ``L_Q`` (additive noise), ``G L_Q`` (the plain
  filters' linearised noise, ``G Q G^T``) or nothing (augmented: the noise is in the points).
  EKF: ``L- = tria([F L, G L_Q])`` (the array form of ``F P F^T + G Q G^T``).
* Measurement update, one QR of the joint array (Arasaratnam & Haykin 2009, Eqs. (64)-(69),
  which triangularise the same blocks; Kailath, Sayed & Hassibi 2000, "Linear Estimation",
  Ch. 12, the array form of the covariance filter)::

      tria([[sqrt(wc) dZ, L_R],       [[L_S, 0  ],      L_S L_S^T = S,
            [sqrt(wc) dX, 0  ]])  =    [B,   L+]]      B = P_xz L_S^-T,  L+ L+^T = P - K S K^T

  so ``K nu = B (L_S^-1 nu)``, ``NIS = |L_S^-1 nu|^2`` and ``log det S = 2 sum log diag L_S``:
  no ``S^-1``, no subtraction of covariances. For the EKF the rows are ``[[H L, L_R], [L, 0]]``.
* Negative weights (the UT's centre weight ``wc_0 < 0`` for small ``alpha``; the fifth-degree
  rule's axis weights ``(4 - n) / (2 (n + 2)^2) < 0`` for ``n > 4``): ``sqrt(wc_i)`` does not
  exist, so the points with ``wc_i < 0`` are left out of the QR and removed afterwards by one
  rank-1 Cholesky downdate each, ``L L^T - |wc_i| d_i d_i^T`` (van der Merwe & Wan 2001,
  Eq. (21), ``cholupdate(S, Y_0 - y, W_0^(c))``; Golub & Van Loan 2013, Sec. 6.5.4). A downdate
  fails (``NaN``, reported by the health flag) when the downdated matrix is not positive
  definite: then the weighted point covariance itself is indefinite, a failure the covariance
  form would only notice later, if at all.

The filters carry ``L`` where the covariance filters carry ``P`` (:meth:`carries_factor`):
:func:`jaxnav.filters.filter_scan` factors ``P0`` once, hands ``L L^T`` to whatever is kept or
accumulated, and returns ``L L^T``, so :func:`jaxnav.run_filter`, the smoother, Monte Carlo and
noise learning return covariances as before.

* Smoother (:func:`jaxnav.rts_smoother`; Särkkä 2013, Eq. 8.6 and Alg. 9.3 in factor form, as
  the square-root cubature RTS smoother of Arasaratnam & Haykin 2011, "Cubature Kalman
  smoothers", Automatica 47(10)): with ``dX``, ``dY`` the points' deviations at steps
  ``k`` and ``k + 1`` and ``N`` the noise columns of the time update, ``C = sum wc dX dY^T``,
  ``G = C (L- L-^T)^-1`` and ::

      L^s_k = tria([sqrt(wc) (dX - G dY), G N, G L^s_{k+1}])

  whose Gram matrix is ``P_k - G P- G^T + G P^s_{k+1} G^T`` (Eq. 8.6) without the
  subtraction; EKF: ``tria([(I - G F) L, G G_w L_Q, G L^s_{k+1}])``. The smoothed factor is
  what the backward recursion carries; the filtered factor ``L_k`` is taken again by a
  Cholesky of the forward pass's kept ``L_k L_k^T`` (the kept moments are covariances).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from .._linalg import _LOG_2PI, _per_matrix_on_cpu, cholesky, mm, mv, solve_lower, symmetrize, vm
from .._model import Model
from ._filters import (
    EKF,
    SigmaPointFilter,
    _padded,
    _process_jacobians,
    _unit_times_factor,
)

__all__ = ["SqrtEKF", "SqrtSigmaPointFilter", "tria", "chol_downdate", "weighted_tria"]

# One QR per matrix under vmap on CPU, like the package's Cholesky (see _per_matrix_on_cpu).
_qr_r = _per_matrix_on_cpu(lambda A: jnp.linalg.qr(A, mode="r"))


def tria(A: Float[Array, "k N"]) -> Float[Array, "k k"]:
    """The lower-triangular ``L`` with ``L L^T = A A^T`` and a non-negative diagonal, for
    ``A (k, N)``, ``N >= k``: ``A^T = Q R`` (``jnp.linalg.qr``), ``L = R^T`` with the signs of
    its columns chosen so that the diagonal is ``>= 0`` (then ``L`` is the Cholesky factor;
    Arasaratnam & Haykin 2009, "Tria"; Golub & Van Loan 2013, Sec. 5.2)."""
    R = _qr_r(A.T)
    sign = jnp.where(jnp.diagonal(R) < 0, -1.0, 1.0).astype(R.dtype)
    return (R * sign[:, None]).T


def _rank1(L, x, sign: float):
    """``L'`` with ``L' L'^T = L L^T + sign x x^T`` (``sign`` = +-1) by the column recursion of
    Golub & Van Loan 2013, Sec. 6.5.4 (LINPACK ``dchud``/``dchdd``); ``NaN`` from the first
    non-positive pivot on when a downdate leaves a matrix that is not positive definite."""
    n = L.shape[0]
    idx = jnp.arange(n)

    def body(k, carry):
        L, x = carry
        Lkk, xk = L[k, k], x[k]
        r2 = Lkk * Lkk + sign * xk * xk
        r = jnp.sqrt(jnp.where(r2 > 0, r2, jnp.nan))
        c, s = r / Lkk, xk / Lkk
        col = L[:, k]
        below = idx > k
        new = jnp.where(below, (col + sign * s * x) / c, jnp.where(idx == k, r, col))
        x = jnp.where(below, c * x - s * new, x)
        return L.at[:, k].set(new), x

    return jax.lax.fori_loop(0, n, body, (L, x))[0]


def chol_downdate(L: Float[Array, "k k"], X: Float[Array, "r k"]) -> Float[Array, "k k"]:
    """``L'`` with ``L' L'^T = L L^T - sum_j X_j X_j^T`` (one rank-1 downdate per row of
    ``X``; van der Merwe & Wan 2001, ``cholupdate(S, u, -)``)."""
    return jax.lax.scan(lambda L_, x: (_rank1(L_, x, -1.0), None), L, X)[0]


def weighted_tria(D: Float[Array, "k N"], w, extra: Array | None = None) -> Float[Array, "k k"]:
    """Lower factor of ``sum_i w_i D_i D_i^T + extra extra^T`` for deviations ``D`` (columns)
    and weights ``w (N,)`` known at trace time (a NumPy array): the QR of the columns with
    ``w_i > 0`` (scaled by ``sqrt(w_i)``) and ``extra``, then one downdate per ``w_i < 0``
    (module docstring, "Negative weights"); columns with ``w_i = 0`` are dropped."""
    w = np.asarray(w, dtype=np.float64)
    pos, neg = np.nonzero(w > 0)[0], np.nonzero(w < 0)[0]
    if pos.size == w.size and np.all(w == w[0]):  # equal weights (cubature): one scale
        cols = [D * jnp.asarray(np.sqrt(w[0]), D.dtype)]
    else:
        Dp = D if pos.size == w.size else D[:, pos]
        cols = [Dp * jnp.asarray(np.sqrt(w[pos]), D.dtype)[None, :]]
    if extra is not None:
        cols.append(extra.astype(D.dtype))
    L = tria(jnp.concatenate(cols, axis=1) if len(cols) > 1 else cols[0])
    if neg.size:
        L = chol_downdate(L, (D[:, neg] * jnp.asarray(np.sqrt(-w[neg]), D.dtype)[None, :]).T)
    return L


def _factor_ok(L) -> Bool[Array, ""]:
    """Whether a factor is usable: a finite, positive diagonal."""
    dg = jnp.diagonal(L)
    return jnp.all(jnp.isfinite(dg) & (dg > 0))


def _sqrt_gain_step(model: Model, m, Lj, md: int, z_hat, z):
    """The update from the joint factor ``Lj = [[L_S, 0], [B, L+]]`` (module docstring):
    ``(m+, L+, nu, S, log N(nu; 0, S), NIS, ok)``."""
    L_S, B, L_new = Lj[:md, :md], Lj[md:, :md], Lj[md:, md:]
    nu = z - z_hat
    a = solve_lower(L_S, nu)
    m_new = model.space.retract(m, mv(B, a))
    S = symmetrize(mm(L_S, L_S.T))
    nis = a @ a
    ll = -0.5 * (nis + 2.0 * jnp.sum(jnp.log(jnp.diagonal(L_S))) + md * _LOG_2PI)
    return m_new, L_new, nu, S, ll, nis, _factor_ok(Lj)


def _sqrt_correct(model: Model, m, dX, dZ, wc, L_R, z_hat, z):
    """Sigma-point update: ``dX (d, N)``, ``dZ (m, N)`` deviations (columns), ``wc`` NumPy."""
    md, d = dZ.shape[0], dX.shape[0]
    D = jnp.concatenate([dZ, dX], axis=0)
    extra = jnp.concatenate([L_R, jnp.zeros((d, md), L_R.dtype)], axis=0)
    return _sqrt_gain_step(model, m, weighted_tria(D, wc, extra), md, z_hat, z)


def _smoother_gain(L_p, C):
    """``G = C (L_p L_p^T)^-1`` by two triangular solves (no inverse)."""
    return jax.scipy.linalg.cho_solve((L_p, True), C.T).T


class _SquareRootMixin:
    """The carry is the lower Cholesky factor ``L`` of the covariance."""

    def carries_factor(self) -> bool:
        return True

    def carry_from_cov(self, P):
        return cholesky(symmetrize(P))[0]

    def cov_from_carry(self, L):
        return symmetrize(mm(L, L.T))

    def scale_carry(self, L, s):
        return L * jnp.sqrt(s)


class SqrtEKF(_SquareRootMixin, EKF):
    """Square-root extended Kalman filter: :class:`jaxnav.EKF`'s linearisation with the factor
    ``L`` propagated, ``L- = tria([F L, G L_Q])`` and the joint-array update (module
    docstring). The same moments as the EKF to round-off."""

    def predict(self, model, m, L, u):
        L_Q, ok_q = cholesky(model.Q)
        if model.additive_noise:
            m_pred, F, _ = _process_jacobians(model, m, u, state=True, noise=False)
            noise = L_Q
        else:
            m_pred, F, G = _process_jacobians(model, m, u, state=True, noise=True)
            noise = mm(G, L_Q)
        L_pred = tria(jnp.concatenate([mm(F, L), noise], axis=1))
        return m_pred, L_pred, None, ok_q & _factor_ok(L_pred)

    def update(self, model, obs, m, L, cache, z, R):
        del cache
        d = L.shape[0]
        z_hat = obs.h(m)
        H = jax.jacfwd(lambda e: obs.h(model.space.retract(m, e)))(jnp.zeros(d, L.dtype))
        md = H.shape[0]
        L_R, ok_r = cholesky(R)
        top = jnp.concatenate([mm(H, L), L_R], axis=1)
        bottom = jnp.concatenate([L, jnp.zeros((d, md), L.dtype)], axis=1)
        out = _sqrt_gain_step(model, m, tria(jnp.concatenate([top, bottom], axis=0)), md, z_hat, z)
        return *out[:-1], out[-1] & ok_r

    def sqrt_rts_step(self, model, m, P, u, m_s_next, L_s_next):
        """One backward step of the square-root extended RTS smoother (module docstring,
        "Smoother"): ``(m^s_k, L^s_k, L_k, ok)`` from the filtered ``m_k, P_k`` and the
        smoothed ``m^s_{k+1}``, factor ``L^s_{k+1}``."""
        L, ok_l = cholesky(P)
        L_Q, ok_q = cholesky(model.Q)
        if model.additive_noise:
            m_pred, F, _ = _process_jacobians(model, m, u, state=True, noise=False)
            noise = L_Q
        else:
            m_pred, F, Gw = _process_jacobians(model, m, u, state=True, noise=True)
            noise = mm(Gw, L_Q)
        FL = mm(F, L)
        L_p = tria(jnp.concatenate([FL, noise], axis=1))
        G = _smoother_gain(L_p, mm(L, FL.T))  # C = P F^T = L (F L)^T
        m_s = model.space.retract(m, mv(G, model.space.difference(m_s_next, m_pred)))
        L_s = tria(jnp.concatenate([L - mm(G, FL), mm(G, noise), mm(G, L_s_next)], axis=1))
        return m_s, L_s, L, ok_l & ok_q & _factor_ok(L_p)


class SqrtSigmaPointFilter(_SquareRootMixin, SigmaPointFilter):
    """Square-root sigma-point filter (SR-CKF, SR-UKF, SR-CKF5; plain or augmented): the points
    are drawn from the carried factor ``L`` (no Cholesky per step), the predicted factor is a QR
    of the weighted deviations (and noise columns), the update one QR of the joint array, with
    negative weights removed by rank-1 downdates (module docstring). The same moments as
    :class:`jaxnav.SigmaPointFilter` with the same rule to round-off."""

    def predict(self, model, m, L, u):
        d = L.shape[0]
        q = model.noise_dim
        ok = _factor_ok(L)
        if self.augmented:
            # Eqs. (25)-(28) of the paper with chol(blkdiag(P, Q)) = blkdiag(L, L_Q).
            L_Q, ok_q = cholesky(model.Q)
            lay = self._layout(model, d, d + q)
            X, pts, wm, _ = self._points(model, m, L, lay, _padded(lay.n_full + bool(lay.blocks)))
            W = _unit_times_factor(X[:, d:], L_Q)
            Yp, dY, m_pred, _ = self._propagate(model, m, pts, W, wm, u, lay)
            L_pred = weighted_tria(dY, lay.wc)
            return m_pred, L_pred, (Yp, dY), ok & ok_q & _factor_ok(L_pred)
        lay = self._layout(model, d, d)
        X, pts, wm, _ = self._points(model, m, L, lay, _padded(lay.X.shape[0]))
        W = jnp.zeros((q, X.shape[0]), L.dtype)
        _, dY, m_pred, _ = self._propagate(model, m, pts, W, wm, u, lay)
        L_Q, ok_q = cholesky(model.Q)
        if model.additive_noise:
            noise = L_Q
        else:  # the linearised noise G Q G^T (docs/design.md) as the columns G L_Q
            _, _, G = _process_jacobians(model, m, u, state=False, noise=True)
            noise = mm(G, L_Q)
        L_pred = weighted_tria(dY, lay.wc, noise)
        return m_pred, L_pred, None, ok & ok_q & _factor_ok(L_pred)

    def update(self, model, obs, m, L, cache, z, R):
        d = L.shape[0]
        if cache is not None:  # Eqs. (31)-(35): the propagated points, reused
            Yp, dX = cache
            lay = self._layout(model, d, d + model.noise_dim)
            Y = self._assemble(lay, Yp)
            ok = jnp.array(True)
        else:
            ok = _factor_ok(L)
            lay = self._layout(model, d, d)
            X, Y, _, _ = self._points(model, m, L, lay)
            dX = _unit_times_factor(X, L)
        Z = jax.vmap(obs.h, in_axes=1)(Y)
        z_hat = vm(jnp.asarray(lay.wm, Z.dtype), Z)
        L_R, ok_r = cholesky(R)
        out = _sqrt_correct(model, m, dX, (Z - z_hat[None, :]).T, lay.wc, L_R, z_hat, z)
        return *out[:-1], out[-1] & ok & ok_r

    def sqrt_rts_step(self, model, m, P, u, m_s_next, L_s_next):
        """One backward step of the square-root sigma-point RTS smoother (module docstring,
        "Smoother"): ``(m^s_k, L^s_k, L_k, ok)`` from the filtered ``m_k, P_k`` and the
        smoothed ``m^s_{k+1}``, factor ``L^s_{k+1}``."""
        d = P.shape[0]
        q = model.noise_dim
        L, ok = cholesky(P)
        L_Q, ok_q = cholesky(model.Q)
        noise = None
        if self.augmented:
            lay = self._layout(model, d, d + q)
            X, pts, wm, _ = self._points(model, m, L, lay, _padded(lay.n_full + bool(lay.blocks)))
            W = _unit_times_factor(X[:, d:], L_Q)
            _, dY, m_pred, _ = self._propagate(model, m, pts, W, wm, u, lay)
            dX = _unit_times_factor(X[:, :d], L)
        else:
            lay = self._layout(model, d, d)
            X, pts, wm, _ = self._points(model, m, L, lay, _padded(lay.X.shape[0]))
            _, dY, m_pred, _ = self._propagate(model, m, pts, jnp.zeros((q, X.shape[0]), L.dtype), wm, u, lay)
            dX = _unit_times_factor(X, L)
            if model.additive_noise:
                noise = L_Q
            else:
                _, _, Gw = _process_jacobians(model, m, u, state=False, noise=True)
                noise = mm(Gw, L_Q)
        L_p = weighted_tria(dY, lay.wc, noise)
        C = mm(dX * jnp.asarray(lay.wc, dX.dtype)[None, :], dY.T)
        G = _smoother_gain(L_p, C)
        m_s = model.space.retract(m, mv(G, model.space.difference(m_s_next, m_pred)))
        extra = [mm(G, L_s_next)] if noise is None else [mm(G, noise), mm(G, L_s_next)]
        L_s = weighted_tria(dX - mm(G, dY), lay.wc, jnp.concatenate(extra, axis=1))
        return m_s, L_s, L, ok & ok_q & _factor_ok(L_p)
