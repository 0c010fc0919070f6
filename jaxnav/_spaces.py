"""State spaces: how a filter adds a tangent step to a state, differences two states and
averages weighted states.

A filter keeps the mean as a point of the space (``(n,)``) and the covariance in the tangent
space (``(d, d)``, ``d = space.tangent_dim(n)``). Euclidean space is the default; the INS model
supplies a manifold (position, velocity, attitude quaternion, sensor errors) with ``d = n - 1``.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax
from jaxtyping import Array, Float

from ._linalg import mv, vm

__all__ = ["AbstractStateSpace", "Euclidean"]


class AbstractStateSpace(eqx.Module):
    """Interface of a state space (a manifold with a local chart at every point)."""

    @abc.abstractmethod
    def tangent_dim(self, n: int) -> int:
        """Dimension of the tangent space for a state of size ``n``."""

    @abc.abstractmethod
    def retract(self, x: Float[Array, " n"], dx: Float[Array, " d"]) -> Float[Array, " n"]:
        """The state reached from ``x`` by the tangent step ``dx`` (``x [+] dx``)."""

    @abc.abstractmethod
    def difference(self, y: Float[Array, " n"], x: Float[Array, " n"]) -> Float[Array, " d"]:
        """The tangent step from ``x`` to ``y`` (``y [-] x``), so ``retract(x, difference(y, x)) == y``."""

    @abc.abstractmethod
    def mean(self, X: Float[Array, "N n"], w: Float[Array, " N"]) -> Float[Array, " n"]:
        """Weighted mean of the states ``X`` with weights ``w`` summing to one (some may be < 0)."""

    def retract_points(self, x: Float[Array, " n"], dX: Float[Array, "N d"]) -> Float[Array, "N n"]:
        """``retract(x, dX_i)`` for every row of ``dX`` (the sigma points); a space may
        override it with a form written for the batch."""
        return jax.vmap(self.retract, in_axes=(None, 0))(x, dX)

    def difference_points(self, Y: Float[Array, "N n"], x: Float[Array, " n"]) -> Float[Array, "N d"]:
        """``difference(Y_i, x)`` for every row of ``Y``; a space may override it with a form
        written for the batch."""
        return jax.vmap(self.difference, in_axes=(0, None))(Y, x)

    def retract_columns(self, x: Float[Array, " n"], dX: Float[Array, "d N"]) -> Float[Array, "n N"]:
        """:meth:`retract_points` with the points as columns (components on the first axis, the
        layout the sigma-point filters keep their points in); a space may override it to avoid
        the transposes."""
        return self.retract_points(x, dX.T).T

    def difference_columns(self, Y: Float[Array, "n N"], x: Float[Array, " n"]) -> Float[Array, "d N"]:
        """:meth:`difference_points` with the points as columns."""
        return self.difference_points(Y.T, x).T

    def mean_columns(self, X: Float[Array, "n N"], w: Float[Array, " N"]) -> Float[Array, " n"]:
        """:meth:`mean` of the points given as columns."""
        return self.mean(X.T, w)

    def mean_difference_columns(
        self, X: Float[Array, "n N"], w: Float[Array, " N"]
    ) -> tuple[Float[Array, " n"], Float[Array, "d N"]]:
        """``(m, dX)``: :meth:`mean_columns` and the points' :meth:`difference_columns` from it,
        as the sigma-point filters' predict needs them. A space may override it to share work
        between the two (the INS space takes its attitude deviations from the mean's own
        per-point logarithms)."""
        m = self.mean_columns(X, w)
        return m, self.difference_columns(X, m)

    def euclidean_slice(self, c: int, e: int) -> tuple[int, int] | None:
        """The tangent slice ``(tc, te)`` of the state components ``x[c:e]`` if they are a flat
        factor of the space: ``retract`` and ``difference`` act on them as ``x[c:e] +
        dx[tc:te]`` and ``y[c:e] - x[c:e]``, ``mean`` gives their weighted sum, and no other
        component of the three depends on them. ``None`` (the default) promises nothing.

        The augmented filters use it with ``Model.noise_scope``: the points that differ from
        ``f(m, 0, u)`` only in such a factor then enter the mean and the deviations as one
        point (the same result; fewer manifold operations)."""
        del c, e
        return None


class Euclidean(AbstractStateSpace):
    """Flat ``R^n``: ``x + dx``, ``y - x`` and the weighted sum."""

    def tangent_dim(self, n: int) -> int:
        return n

    def retract(self, x, dx):
        return x + dx

    def difference(self, y, x):
        return y - x

    def mean(self, X, w):
        return vm(w, X)

    def retract_columns(self, x, dX):
        return x[:, None] + dX

    def difference_columns(self, Y, x):
        return Y - x[:, None]

    def mean_columns(self, X, w):
        return mv(X, w)

    def euclidean_slice(self, c, e):
        return (c, e)
