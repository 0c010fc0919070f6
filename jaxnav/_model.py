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

    ``f`` and ``h`` may be ``eqx.Module`` instances carrying arrays; those arrays, like ``Q`` and
    ``R``, are differentiable inputs of ``run_filter``.
    """

    f: Callable
    h: Callable
    Q: Float[Array, "q q"] = eqx.field(converter=_as_float_array)
    R: Float[Array, "m m"] = eqx.field(converter=_as_float_array)
    space: AbstractStateSpace = Euclidean()
    additive_noise: bool = eqx.field(static=True, default=False)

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
