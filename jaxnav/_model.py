"""The state-space model: a process with non-additive noise and any number of observations
with additive noise."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._spaces import AbstractStateSpace, Euclidean

__all__ = ["Model", "Observation"]


def _chi2_ppf(p: float, k: int | float) -> float:
    """The ``p`` quantile of the chi-square distribution with ``k`` degrees of freedom,
    ``2 gammaincinv(k / 2, p)``: what ``scipy.stats.chi2.ppf`` computes, through
    ``scipy.special`` (``scipy.stats`` takes about a second to import)."""
    from scipy.special import gammaincinv

    return float(2.0 * gammaincinv(k / 2.0, p))


def _as_float_array(x: Any) -> Array:
    return jnp.asarray(x, dtype=float)


def _check_square(where: str, M: Array) -> None:
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
        raise ValueError(f"`{where}` must be a non-empty square matrix; got shape {M.shape}.")


class _WithInput(eqx.Module):
    """``x -> h(x, u)`` for a fixed step input ``u``."""

    h: Callable
    u: Any

    def __call__(self, x):
        return self.h(x, self.u)


class Observation(eqx.Module):
    """One kind of measurement, ``z = h(x) + v`` with ``v ~ N(0, R)`` (paper Eq. 10).

    Args:
        h: ``h(x (n,)) -> (m,)``; may be an ``eqx.Module`` carrying (differentiable) arrays.
        R: default measurement-noise covariance ``(m, m)``, symmetric positive definite; a
            per-epoch ``Rs`` given to :func:`jaxnav.run_filter` replaces it step by step.
        name: a label for messages and results (e.g. ``"position"``, ``"velocity"``).
        gate: innovation gating: reject a measurement whose NIS ``nu^T S^-1 nu`` exceeds the
            chi-square quantile of this probability with ``m`` degrees of freedom (Bar-Shalom
            et al. 2001, Sec. 5.4); ``None``: every measurement is applied.
        gate_reset: after this many consecutive rejections the next measurement is applied
            whatever its NIS, so that the filter cannot lock itself out (after a long outage
            or a true jump of the measured quantity); ``None``: never.
        uses_input: ``h`` also takes the step's input, ``h(x, u) -> (m,)`` (the ``u`` of
            ``f(x, w, u)``): for measurements that depend on a known quantity of the step, such
            as a velocity at a lever arm, which needs the measured angular rate.

    A :class:`Model` holds any number of them; each is applied at its own epochs (its own
    ``has_z``) in the order the model lists them.
    """

    h: Callable
    R: Float[Array, "m m"] = eqx.field(converter=_as_float_array)
    name: str = eqx.field(static=True, default="z")
    gate: float | None = eqx.field(static=True, default=None)
    gate_reset: int | None = eqx.field(static=True, default=None)
    uses_input: bool = eqx.field(static=True, default=False)

    def __check_init__(self):
        if not callable(self.h):
            raise ValueError(f"`jaxnav.Observation(h=...)` must be callable h(x); got {self.h!r}.")
        _check_square("jaxnav.Observation(R=...)", self.R)
        if self.gate is not None and not (isinstance(self.gate, float) and 0.0 < self.gate < 1.0):
            raise ValueError(
                f"`jaxnav.Observation(gate=...)` must be a probability in (0, 1) or None; got {self.gate!r}."
            )
        if self.gate_reset is not None and not (isinstance(self.gate_reset, int) and self.gate_reset >= 1):
            raise ValueError(
                f"`jaxnav.Observation(gate_reset=...)` must be an integer >= 1 or "
                f"None; got {self.gate_reset!r}."
            )

    def bind(self, u: Any) -> Observation:
        """This observation with the step input ``u`` fixed: ``h(x) = self.h(x, u)`` (itself
        if ``h`` takes no input)."""
        if not self.uses_input:
            return self
        return Observation(
            _WithInput(self.h, u), self.R, name=self.name, gate=self.gate, gate_reset=self.gate_reset
        )

    def gate_threshold(self) -> float | None:
        """The NIS above which a measurement is rejected (``None``: no gating)."""
        if self.gate is None:
            return None
        return _chi2_ppf(self.gate, self.dim)

    @property
    def dim(self) -> int:
        """``m``, the measurement dimension."""
        return self.R.shape[0]


class Model(eqx.Module):
    """A discrete-time nonlinear model (paper Eq. 10)::

        x_k = f(x_{k-1}, w_{k-1}, u_k),   w ~ N(0, Q)        (non-additive process noise)
        z_k^(j) = h_j(x_k) + v_k^(j),     v^(j) ~ N(0, R_j)  (one or more observations)

    ``Model(f, h, Q, R)`` is the one-observation form (``run_filter`` then takes ``zs (T, m)``);
    ``Model(f, Q=Q, observations=(Observation(h1, R1), Observation(h2, R2)))`` has several
    (``run_filter`` then takes tuples ``zs = (zs1, zs2)``, ``has_z = (has1, has2)``), applied
    in that order within a step. Both may be combined: ``h, R`` then come first.

    Args:
        f: ``f(x (n,), w (q,), u) -> (n,)``; ``u`` is the step's input (any pytree, ``None`` when
            ``run_filter`` gets ``us=None``). An additive model is ``f = lambda x, w, u: a(x) + w``.
        h: ``h(x (n,)) -> (m,)`` of the first observation (optional with ``observations``).
        Q: process-noise covariance ``(q, q)``, symmetric positive semi-definite (positive definite
            for the augmented filters, which draw points from it).
        R: measurement-noise covariance ``(m, m)`` of ``h``, symmetric positive definite.
        space: the state space (default :class:`Euclidean`); the covariance lives in its tangent
            space.
        additive_noise: declare that ``f(x, w, u) = f(x, 0, u) [+] w`` (noise dimension equal to
            the tangent dimension, ``G = I``). The EKF and the plain sigma-point filters then
            skip the noise Jacobian; results are the same as without the flag. The augmented
            filters are unchanged (they always propagate the noise points).
        noise_scope: blocks ``(a, b, c, e)`` declaring that the noise components ``w[a:b]``
            change only the state components ``x[c:e]`` of ``f``'s output (e.g. the driving
            noise of Gauss-Markov states, which leaves the rest of the state untouched). The
            augmented filters then evaluate, at the sigma points that differ from the mean only
            in ``w[a:b]``, just ``f(m, w_i, u)[c:e]`` and take the other components from
            ``f(m, 0, u)``: the same result (the same arithmetic) with fewer full calls of
            ``f``; the EKF and the plain filters take those noise columns of ``G = df/dw`` from
            ``f(m, w, u)[c:e]`` alone when ``x[c:e]`` is a flat factor of ``space``
            (``space.euclidean_slice``). A false declaration gives wrong results, which the
            filters cannot detect.
        observations: further :class:`Observation` s, applied after ``h`` in this order.

    ``f`` and ``h`` may be ``eqx.Module`` instances carrying arrays; those arrays, like ``Q`` and
    ``R``, are differentiable inputs of ``run_filter``. ``f`` may also have a method
    ``f.points(X (N, n), W (N, q), u) -> (N, n)``: ``f`` at a batch of points, equal to
    ``vmap(f)`` to round-off but cheaper (work shared by nearby points, e.g. the INS process's
    Earth terms), and ``f.columns(X (n, N), W (q, N), u) -> (n, N)``, the same with the points
    as columns; the sigma-point filters call them through :meth:`propagate_columns`.
    """

    f: Callable
    h: Callable | None
    Q: Float[Array, "q q"]
    R: Float[Array, "m m"] | None
    space: AbstractStateSpace
    additive_noise: bool = eqx.field(static=True)
    noise_scope: tuple = eqx.field(static=True)
    extra_observations: tuple

    def __init__(
        self,
        f: Callable,
        h: Callable | None = None,
        Q: Any = None,
        R: Any = None,
        space: AbstractStateSpace = Euclidean(),
        additive_noise: bool = False,
        noise_scope: tuple = (),
        observations: tuple | list = (),
    ):
        if Q is None:
            raise ValueError("`jaxnav.Model(Q=...)` is required: the process-noise covariance (q, q).")
        if (h is None) != (R is None):
            raise ValueError("`jaxnav.Model(h=..., R=...)` go together: give both or neither.")
        self.f = f
        self.h = h
        self.Q = _as_float_array(Q)
        self.R = None if R is None else _as_float_array(R)
        self.space = space
        self.additive_noise = bool(additive_noise)
        self.noise_scope = noise_scope
        self.extra_observations = tuple(observations)

    def __check_init__(self):
        if not callable(self.f):
            raise ValueError(f"`jaxnav.Model(f=...)` must be callable f(x, w, u); got {self.f!r}.")
        if self.h is not None and not callable(self.h):
            raise ValueError(f"`jaxnav.Model(h=...)` must be callable h(x); got {self.h!r}.")
        _check_square("jaxnav.Model(Q=...)", self.Q)
        if self.R is not None:
            _check_square("jaxnav.Model(R=...)", self.R)
        bad = [o for o in self.extra_observations if not isinstance(o, Observation)]
        if bad:
            raise ValueError(
                f"`jaxnav.Model(observations=...)` must be jaxnav.Observation objects; got {bad[0]!r}."
            )
        if self.h is None and not self.extra_observations:
            raise ValueError("`jaxnav.Model` needs an observation: h and R, or observations=(...).")
        q = self.Q.shape[0]
        ok = isinstance(self.noise_scope, tuple) and all(
            isinstance(blk, tuple)
            and len(blk) == 4
            and all(isinstance(i, int) and not isinstance(i, bool) for i in blk)
            and 0 <= blk[0] < blk[1] <= q
            and 0 <= blk[2] < blk[3]
            for blk in self.noise_scope
        )
        if not ok:
            raise ValueError(
                "`jaxnav.Model(noise_scope=...)` must be a tuple of (a, b, c, e) integer tuples with "
                f"0 <= a < b <= {q} (noise components) and 0 <= c < e (state components); "
                f"got {self.noise_scope!r}."
            )
        if not isinstance(self.space, AbstractStateSpace):
            raise ValueError(f"`jaxnav.Model(space=...)` must be an AbstractStateSpace; got {self.space!r}.")

    @property
    def observations(self) -> tuple[Observation, ...]:
        """Every observation in the order of the updates: ``(h, R)`` first if given."""
        first = () if self.h is None else (Observation(self.h, self.R),)
        return first + self.extra_observations

    def propagate_points(self, X, W, u):
        """``f`` at the points ``X (N, n)`` with noises ``W (N, q)``: ``f.points`` when the
        process provides it, else ``vmap(f)``."""
        points = getattr(self.f, "points", None)
        if points is not None:
            return points(X, W, u)
        return jax.vmap(self.f, in_axes=(0, 0, None))(X, W, u)

    def propagate_columns(self, X, W, u):
        """:meth:`propagate_points` with the points as columns, ``X (n, N)``, ``W (q, N)`` ->
        ``(n, N)`` (the layout the sigma-point filters keep their points in): ``f.columns``
        when the process provides it, else ``f.points`` or ``vmap(f)`` on the transposes."""
        columns = getattr(self.f, "columns", None)
        if columns is not None:
            return columns(X, W, u)
        if getattr(self.f, "points", None) is not None:
            return self.f.points(X.T, W.T, u).T
        return jax.vmap(self.f, in_axes=(1, 1, None), out_axes=1)(X, W, u)

    @property
    def noise_dim(self) -> int:
        """``q``, the process-noise dimension."""
        return self.Q.shape[0]

    @property
    def meas_dim(self) -> int:
        """``m`` of the first observation."""
        return self.observations[0].dim
