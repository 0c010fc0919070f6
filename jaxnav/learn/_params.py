"""Positive parameters stored unconstrained (log or softplus), and trainable masks.

A noise standard deviation ``sigma > 0`` is learned through an unconstrained ``raw``:
``sigma = exp(raw)`` (log-std; a gradient step changes ``sigma`` by a relative amount, so
parameters of very different scale, metres and rad/sqrt(s), share one learning rate) or
``sigma = softplus(raw) = log(1 + exp(raw))`` (linear for large values). This is the
diffrax Kalman-filter example's ``Q_root`` and dynamax's bijector idea (STYLE.md Sec. 2).
"""

from __future__ import annotations

from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

__all__ = ["Positive", "constrain", "trainable_mask"]

_TRANSFORMS = ("log", "softplus")


def _inverse_softplus(y):
    # log(exp(y) - 1), stable for large y: y + log(1 - exp(-y)).
    return y + jnp.log(-jnp.expm1(-y))


class Positive(eqx.Module):
    """A positive array ``value() = exp(raw)`` (``transform="log"``) or ``softplus(raw)``.

    Build it from a positive value with :meth:`of`; the optimiser sees only ``raw``.

    Attributes:
        raw: the unconstrained array (any shape).
        transform: ``"log"`` or ``"softplus"`` (static).
    """

    raw: Float[Array, "..."]
    transform: str = eqx.field(static=True, default="log")

    def __check_init__(self):
        if self.transform not in _TRANSFORMS:
            raise ValueError(
                f"`jaxnav.learn.Positive(transform=...)` must be one of {_TRANSFORMS}; "
                f"got {self.transform!r}."
            )

    @classmethod
    def of(cls, value: ArrayLike | tuple | list, transform: str = "log") -> Positive:
        """The parameter whose :meth:`value` is ``value`` (every entry must be > 0)."""
        v = jnp.asarray(value, dtype=float)
        if not isinstance(v, jax.core.Tracer) and not bool(jnp.all(v > 0)):
            raise ValueError(f"`jaxnav.learn.Positive.of(value)` needs every entry > 0; got {v}.")
        raw = jnp.log(v) if transform == "log" else _inverse_softplus(v)
        return cls(raw=raw, transform=transform)

    def value(self) -> Float[Array, "..."]:
        """The positive value."""
        return jnp.exp(self.raw) if self.transform == "log" else jax.nn.softplus(self.raw)


def _is_positive(x) -> bool:
    return isinstance(x, Positive)


def constrain(params: Any) -> Any:
    """Replace every :class:`Positive` in a pytree by its value; other leaves pass through."""
    return jax.tree_util.tree_map(lambda p: p.value() if _is_positive(p) else p, params, is_leaf=_is_positive)


def trainable_mask(params: dict, train: Any) -> dict:
    """The filter spec (STYLE.md Sec. 6) of a dict of parameters: ``True`` on the array leaves
    of the entries named in ``train``, ``False`` everywhere else (fixed entries).

    Raises ``ValueError`` for a name that is not a key of ``params``.
    """
    if isinstance(train, str):
        train = (train,)
    train = tuple(train)
    unknown = [k for k in train if k not in params]
    if unknown:
        raise ValueError(
            f"`jaxnav.learn.trainable_mask(params, train=...)`: unknown parameter(s) "
            f"{', '.join(map(repr, unknown))}; expected some of "
            f"{', '.join(map(repr, params))}."
        )
    if not train:
        raise ValueError("`jaxnav.learn.trainable_mask(params, train=...)` names no parameter.")
    return {
        k: jax.tree_util.tree_map(lambda leaf, on=(k in train): on and eqx.is_inexact_array(leaf), v)
        for k, v in params.items()
    }
