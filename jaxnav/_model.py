"""The state-space model: non-additive process noise, additive measurement noise."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._spaces import AbstractStateSpace, Euclidean

__all__ = ["Model"]


def _as_float_array(x: Any) -> Array:
    return jnp.asarray(x, dtype=float)


class Model(eqx.Module):
    """A discrete-time nonlinear model (paper Eq. 10)::

        x_k = f(x_{k-1}, w_{k-1}, u_k),   w ~ N(0, Q)   (non-additive process noise)
        z_k = h(x_k) + v_k,               v ~ N(0, R)

    Args:
        f: ``f(x (n,), w (q,), u) -> (n,)``; ``u`` is the step's input (any pytree, ``None`` when
            ``run_filter`` gets ``us=None``). An additive model is ``f = lambda x, w, u: a(x) + w``.
        h: ``h(x (n,)) -> (m,)``.
        Q: process-noise covariance ``(q, q)``, symmetric positive semi-definite (positive definite
            for the augmented filters, which draw points from it).
        R: measurement-noise covariance ``(m, m)``, symmetric positive definite.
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
            ``f(m, 0, u)``: the same result (the same arithmetic) with fewer full calls of ``f``
            (the INS model: 55 instead of 78 per step). A false declaration gives wrong
            results, which the filters cannot detect.

    ``f`` and ``h`` may be ``eqx.Module`` instances carrying arrays; those arrays, like ``Q`` and
    ``R``, are differentiable inputs of ``run_filter``.
    """

    f: Callable
    h: Callable
    Q: Float[Array, "q q"] = eqx.field(converter=_as_float_array)
    R: Float[Array, "m m"] = eqx.field(converter=_as_float_array)
    space: AbstractStateSpace = Euclidean()
    additive_noise: bool = eqx.field(static=True, default=False)
    noise_scope: tuple = eqx.field(static=True, default=())

    def __check_init__(self):
        if not callable(self.f):
            raise ValueError(f"`jaxnav.Model(f=...)` must be callable f(x, w, u); got {self.f!r}.")
        if not callable(self.h):
            raise ValueError(f"`jaxnav.Model(h=...)` must be callable h(x); got {self.h!r}.")
        for name in ("Q", "R"):
            M = getattr(self, name)
            if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
                raise ValueError(
                    f"`jaxnav.Model({name}=...)` must be a non-empty square matrix; got shape {M.shape}."
                )
        q = self.Q.shape[0]
        ok = isinstance(self.noise_scope, tuple) and all(
            isinstance(blk, tuple) and len(blk) == 4
            and all(isinstance(i, int) and not isinstance(i, bool) for i in blk)
            and 0 <= blk[0] < blk[1] <= q and 0 <= blk[2] < blk[3] for blk in self.noise_scope)
        if not ok:
            raise ValueError(
                "`jaxnav.Model(noise_scope=...)` must be a tuple of (a, b, c, e) integer tuples with "
                f"0 <= a < b <= {q} (noise components) and 0 <= c < e (state components); "
                f"got {self.noise_scope!r}.")
        if not isinstance(self.space, AbstractStateSpace):
            raise ValueError(
                f"`jaxnav.Model(space=...)` must be an AbstractStateSpace; got {self.space!r}."
            )

    @property
    def noise_dim(self) -> int:
        """``q``, the process-noise dimension."""
        return self.Q.shape[0]

    @property
    def meas_dim(self) -> int:
        """``m``, the measurement dimension."""
        return self.R.shape[0]
