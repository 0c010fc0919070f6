"""Gaussian point rules: unit sigma points and weights, and Gaussian moments of a function.

A rule approximates integrals against the standard normal,
``E[g(xi)] ~= sum_i wm_i g(xi_i)`` for ``xi ~ N(0, I_n)``; points for ``N(m, P)`` are
``m + L xi_i`` with ``L`` the lower Cholesky factor of ``P``.

* :class:`Cubature` -- third-degree spherical-radial rule, ``2n`` points of weight ``1/(2n)``
  (Arasaratnam & Haykin 2009; Wang, Lv & Wu 2016, Eqs. 23-24). Exact for polynomials of
  total degree <= 3.
* :class:`Cubature5` -- fifth-degree spherical-radial rule, ``2n^2 + 1`` points
  (Jia, Xin & Cheng 2013, "High-degree cubature Kalman filter", Automatica 49, Eq. 29 with
  the fifth-degree radial rule). Exact for total degree <= 5. Its axis weights
  ``(4 - n) / (2 (n + 2)^2)`` are negative for ``n > 4``.
* :class:`Unscented` -- scaled unscented transform (Julier 2002; Van der Merwe 2004, Eq. 3.17),
  ``2n + 1`` points, ``lambda = alpha^2 (n + kappa) - n``. The central weights are negative
  whenever ``lambda < 0`` (e.g. small ``alpha`` in high dimension): that is allowed and is the
  price of the UT's scaling, but the covariance estimate can then lose positive definiteness,
  which the filters report through their health flag.

Unit points depend only on the dimension (a shape, hence static) and are built with NumPy at
trace time.
"""

from __future__ import annotations

import abc
import itertools
import math
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._linalg import cholesky, symmetrize

__all__ = ["AbstractGaussianRule", "Cubature", "Cubature5", "Unscented", "moments", "sigma_points"]


class AbstractGaussianRule(eqx.Module):
    """A rule that gives unit sigma points and weights for ``N(0, I_n)``."""

    @abc.abstractmethod
    def unit_points(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit points ``X (N, n)``, mean weights ``wm (N,)`` and covariance weights ``wc (N,)``.

        Returned as float64 NumPy arrays (built at trace time; ``n`` is static).
        """

    @property
    @abc.abstractmethod
    def degree(self) -> int:
        """Highest total polynomial degree integrated exactly (for the mean)."""


def _check_dim(rule: str, n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"`jaxnav.{rule}().unit_points(n)` needs an integer n >= 1; got {n!r}.")
    return int(n)


class Cubature(AbstractGaussianRule):
    """Third-degree spherical-radial cubature rule (paper Eqs. 23-24).

    Points ``sqrt(n) [I, -I]`` (rows ``+e_1..+e_n`` then ``-e_1..-e_n``), weights ``1/(2n)``.
    """

    @property
    def degree(self) -> int:
        return 3

    def unit_points(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = _check_dim("Cubature", n)
        eye = np.eye(n)
        X = math.sqrt(n) * np.concatenate([eye, -eye])
        w = np.full(2 * n, 0.5 / n)
        return X, w, w.copy()


class Cubature5(AbstractGaussianRule):
    """Fifth-degree spherical-radial cubature rule with ``2n^2 + 1`` points.

    Jia, Xin & Cheng (2013), Automatica 49(2), Eq. (29) with the third-degree (fifth-degree
    overall) moment-matching radial rule: the origin with weight ``2/(n+2)``;
    ``sqrt(n+2) (+-e_i)`` with weight ``(4-n)/(2(n+2)^2)``;
    ``sqrt(n+2) (+-(e_k + e_l)/sqrt2)`` and ``sqrt(n+2) (+-(e_k - e_l)/sqrt2)``, ``k < l``,
    with weight ``1/(n+2)^2``. Weights can be negative (``n > 4``).
    """

    @property
    def degree(self) -> int:
        return 5

    def unit_points(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = _check_dim("Cubature5", n)
        r = math.sqrt(n + 2.0)
        eye = np.eye(n)
        pairs = list(itertools.combinations(range(n), 2))
        s_plus = np.array([eye[i] + eye[j] for i, j in pairs]).reshape(-1, n) / math.sqrt(2.0)
        s_minus = np.array([eye[i] - eye[j] for i, j in pairs]).reshape(-1, n) / math.sqrt(2.0)
        X = r * np.concatenate([np.zeros((1, n)), eye, -eye, s_plus, -s_plus, s_minus, -s_minus], axis=0)
        n_pair = 4 * len(pairs)
        w = np.concatenate(
            [
                [2.0 / (n + 2.0)],
                np.full(2 * n, (4.0 - n) / (2.0 * (n + 2.0) ** 2)),
                np.full(n_pair, 1.0 / (n + 2.0) ** 2),
            ]
        )
        return X, w, w.copy()


class Unscented(AbstractGaussianRule):
    """Scaled unscented transform (Van der Merwe 2004, Eq. 3.17; FilterPy's Merwe points).

    Args:
        alpha: spread of the points, ``> 0``.
        beta: prior-knowledge term added to the central covariance weight (2 is optimal for a
            Gaussian).
        kappa: secondary scaling; ``lambda = alpha^2 (n + kappa) - n`` must satisfy
            ``n + lambda > 0``.

    With ``alpha = 1, beta = 0, kappa = 0`` the central weight vanishes and the rule is the
    cubature rule plus a zero-weight centre point.
    """

    alpha: float = eqx.field(static=True, default=1.0)
    beta: float = eqx.field(static=True, default=2.0)
    kappa: float = eqx.field(static=True, default=0.0)

    def __check_init__(self):
        if not (isinstance(self.alpha, (int, float)) and self.alpha > 0):
            raise ValueError(f"`jaxnav.Unscented(alpha=...)` must be a float > 0; got {self.alpha!r}.")
        for name in ("beta", "kappa"):
            if not isinstance(getattr(self, name), (int, float)):
                raise ValueError(
                    f"`jaxnav.Unscented({name}=...)` must be a Python float; got {getattr(self, name)!r}."
                )

    @property
    def degree(self) -> int:
        return 3

    def unit_points(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = _check_dim("Unscented", n)
        lam = self.alpha**2 * (n + self.kappa) - n
        if n + lam <= 0:
            raise ValueError(
                f"`jaxnav.Unscented(alpha={self.alpha}, kappa={self.kappa})` gives "
                f"n + lambda = {n + lam:.3g} <= 0 for n = {n}; increase alpha or kappa."
            )
        c = math.sqrt(n + lam)
        eye = np.eye(n)
        X = np.concatenate([np.zeros((1, n)), c * eye, -c * eye])
        wm = np.full(2 * n + 1, 0.5 / (n + lam))
        wc = wm.copy()
        wm[0] = lam / (n + lam)
        wc[0] = wm[0] + (1.0 - self.alpha**2 + self.beta)
        return X, wm, wc


def sigma_points(
    rule: AbstractGaussianRule, mean: ArrayLike, cov: ArrayLike
) -> tuple[Float[Array, "N n"], Float[Array, " N"], Float[Array, " N"]]:
    """Points ``mean + L xi_i`` for ``N(mean, cov)`` and the rule's weights.

    Returns:
        ``(points (N, n), wm (N,), wc (N,))``.
    """
    mean = jnp.asarray(mean, dtype=float)
    cov = jnp.asarray(cov, dtype=float)
    if mean.ndim != 1 or cov.shape != (mean.shape[0], mean.shape[0]):
        raise ValueError(
            "`jaxnav.sigma_points(rule, mean, cov)` needs mean (n,) and cov (n, n); "
            f"got {mean.shape} and {cov.shape}."
        )
    X, wm, wc = rule.unit_points(mean.shape[0])
    L, _ = cholesky(symmetrize(cov))
    return mean[None, :] + jnp.asarray(X) @ L.T, jnp.asarray(wm), jnp.asarray(wc)


def moments(
    rule: AbstractGaussianRule,
    fn: Callable[[Float[Array, " n"]], ArrayLike],
    mean: ArrayLike,
    cov: ArrayLike,
) -> tuple[Array, Float[Array, "k k"], Float[Array, "n k"]]:
    """Approximate the moments of ``y = fn(x)`` for ``x ~ N(mean, cov)`` with ``rule``.

    Args:
        rule: a point rule, e.g. ``jaxnav.Cubature()``.
        fn: a function of one ``(n,)`` point returning an array (a scalar or any shape).
        mean: ``(n,)``.
        cov: ``(n, n)``, symmetric positive definite.

    Returns:
        ``(E[y], Cov[y], Cov[x, y])``: the mean has ``fn``'s output shape; the covariances are of
        the flattened output, ``(k, k)`` and ``(n, k)``.

    Examples:
        >>> import jaxnav, jax.numpy as jnp
        >>> m, P, C = jaxnav.moments(jaxnav.Cubature(), lambda x: x**2, jnp.ones(1), jnp.eye(1))
        >>> float(m[0]), float(P[0, 0])  # exact mean 2; cubature misses the 2 sigma^4 term
        (2.0, 4.0)
    """
    pts, wm, wc = sigma_points(rule, mean, cov)
    Y = jax.vmap(fn)(pts)
    out_shape = Y.shape[1:]
    Yf = Y.reshape(Y.shape[0], -1)
    y_mean = wm @ Yf
    dY = Yf - y_mean[None, :]
    dX = pts - jnp.asarray(mean, dtype=float)[None, :]
    return y_mean.reshape(out_shape), (dY * wc[:, None]).T @ dY, (dX * wc[:, None]).T @ dY
