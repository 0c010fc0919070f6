"""The negative innovation log-likelihood of one or several sequences, with bounded gradient
memory (a chunked, checkpointed scan).

For a Gaussian filter the prediction-error decomposition gives the marginal likelihood of the
measurements (Särkkä 2013, Ch. 12: the energy function of the Kalman filter and of its
Gaussian-filter approximations; Harvey 1990, Sec. 3.4)::

    -log p(z_1:T | theta) ~= sum_k 1/2 [ nu_k^T S_k^-1 nu_k + log det(2 pi S_k) ],
    nu_k = z_k - z_hat_k,   S_k = Cov[z_k | z_1:k-1]

over the steps with a measurement, ``nu_k`` and ``S_k`` from the filter's update. It is a
pure function of the parameters, differentiable end to end (jaxnav's filters are).

Memory: reverse-mode differentiation of a ``lax.scan`` keeps every step's residuals (for the
ACKF of the 22-state INS, tens of kB per step; 20,000 steps of a 400 s 50 Hz run: gigabytes).
The scan here runs over chunks of ``chunk_size`` steps, each chunk under ``jax.checkpoint``:
the backward pass stores the ``(m, P)`` at each chunk boundary and recomputes one chunk at a
time, so memory grows like ``T / c + c`` steps instead of ``T`` for about one more forward pass
of compute (Griewank & Walther 2008, ch. 12).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from .._model import Model
from ..filters import AbstractFilter, clean_inputs, filter_step
from ..filters._run import _structure_checks
from ._params import constrain

__all__ = ["Sequence", "negative_log_likelihood", "sequence_log_likelihood"]

DEFAULT_CHUNK = 200


class Sequence(eqx.Module):
    """One measurement sequence and its prior (the data of :func:`negative_log_likelihood`).

    Attributes:
        m0: prior mean ``(n,)`` before the first predict.
        P0: prior covariance ``(d, d)`` (tangent space).
        zs: measurements ``(T, m)``; rows without a measurement are ignored (may hold NaN).
        us: per-step inputs, a pytree with leading axis ``T``, or ``None``.
        has_z: ``(T,)`` booleans (default all True).
        Rs: optional per-step measurement covariances ``(T, m, m)`` replacing the model's ``R``
            (e.g. a receiver's per-epoch std); ``None`` uses the model's ``R``, which is then
            what gets learned.
        weight: optional ``(T,)`` weights of the step log-likelihoods (default 1). A weight of 0
            on the first steps leaves a start-up transient out of the loss (the filter still runs
            through it): the loss is then the likelihood of the later measurements given the
            earlier ones.
    """

    m0: Float[Array, " n"]
    P0: Float[Array, "d d"]
    zs: Float[Array, "T m"]
    us: Any = None
    has_z: Bool[Array, " T"] | None = None
    Rs: Float[Array, "T m m"] | None = None
    weight: Float[Array, " T"] | None = None

    def __init__(self, m0: ArrayLike | tuple | list, P0: ArrayLike, zs: ArrayLike, us: Any = None,
                 has_z: ArrayLike | None = None, Rs: ArrayLike | None = None,
                 weight: ArrayLike | None = None):
        self.m0 = jnp.asarray(m0, dtype=float)
        self.P0 = jnp.asarray(P0, dtype=float)
        zs = jnp.asarray(zs, dtype=float)
        if zs.ndim != 2:
            raise ValueError(f"`jaxnav.learn.Sequence(zs=...)` must have shape (T, m); got {zs.shape}.")
        self.zs = zs
        self.us = jax.tree_util.tree_map(jnp.asarray, us)
        has_z = jnp.ones(zs.shape[:1], dtype=bool) if has_z is None else jnp.asarray(has_z)
        if has_z.dtype != jnp.bool_ or has_z.shape != zs.shape[:1]:
            raise ValueError(f"`jaxnav.learn.Sequence(has_z=...)` must be booleans of shape "
                             f"{zs.shape[:1]}; got {has_z.dtype} {has_z.shape}.")
        self.has_z = has_z
        self.Rs = None if Rs is None else jnp.asarray(Rs, dtype=float)
        if self.Rs is not None and self.Rs.shape != zs.shape + zs.shape[1:]:
            raise ValueError(f"`jaxnav.learn.Sequence(Rs=...)` must have shape "
                             f"{zs.shape + zs.shape[1:]}; got {self.Rs.shape}.")
        self.weight = None if weight is None else jnp.asarray(weight, dtype=float)
        if self.weight is not None and self.weight.shape != zs.shape[:1]:
            raise ValueError(f"`jaxnav.learn.Sequence(weight=...)` must have shape {zs.shape[:1]}; "
                             f"got {self.weight.shape}.")


def _scan(filt, model, seq: Sequence, chunk_size):
    """Sum of the step log-likelihoods and OR of the health flags of one sequence."""
    zs, Rs = clean_inputs(model, seq.zs, seq.has_z, seq.Rs)
    xs = (zs, seq.us, seq.has_z, Rs, seq.weight)
    T = zs.shape[0]

    def step(carry, inp):
        m, P, ll_sum, bad = carry
        z, u, has, R_k, w = inp
        m_f, P_f, _, _, _, _, ll, health = filter_step(filt, model, m, P, z, u, has, R_k)
        return (m_f, P_f, ll_sum + (ll if w is None else w * ll), bad | health), None

    def run(carry, part):
        return jax.lax.scan(step, carry, part)[0]

    carry = (seq.m0, seq.P0, jnp.zeros(()), jnp.zeros((), jnp.int32))
    if chunk_size is None or chunk_size >= T:
        carry = run(carry, xs)
    else:
        n = T // chunk_size
        inner = jax.checkpoint(run)
        head = jax.tree_util.tree_map(lambda a: a[: n * chunk_size].reshape(
            (n, chunk_size) + a.shape[1:]), xs)
        carry, _ = jax.lax.scan(lambda c, part: (inner(c, part), None), carry, head)
        if T % chunk_size:
            carry = inner(carry, jax.tree_util.tree_map(lambda a: a[n * chunk_size:], xs))
    _, _, ll_sum, bad = carry
    return ll_sum, bad


def _check(filt, model, seq):
    if not isinstance(seq, Sequence):
        raise ValueError("`jaxnav.learn.negative_log_likelihood(..., data=...)` must be a "
                         f"jaxnav.learn.Sequence or a tuple of them; got {type(seq).__name__}.")
    if not isinstance(model, Model):
        raise ValueError("`jaxnav.learn.negative_log_likelihood(..., model_fn=...)` must return a "
                         f"jaxnav.Model; got {type(model).__name__}.")
    _structure_checks(filt, model, seq.m0, seq.P0, seq.zs, seq.us, seq.has_z)


def _sequences(data) -> tuple:
    return tuple(data) if isinstance(data, (tuple, list)) else (data,)


@eqx.filter_jit
def sequence_log_likelihood(
    params: Any,
    model_fn: Callable[[Any], Model],
    filt: AbstractFilter,
    data: Sequence | tuple | list,
    *,
    chunk_size: int | None = DEFAULT_CHUNK,
) -> tuple[Float[Array, " B"], Int[Array, " B"]]:
    """Per-sequence innovation log-likelihoods ``(B,)`` and health bit masks ``(B,)`` (0:
    healthy; see :func:`jaxnav.describe_health`). Arguments as in
    :func:`negative_log_likelihood`."""
    model = model_fn(constrain(params))
    lls, bads = [], []
    for seq in _sequences(data):
        _check(filt, model, seq)
        ll, bad = _scan(filt, model, seq, chunk_size)
        lls.append(ll)
        bads.append(bad)
    return jnp.stack(lls), jnp.stack(bads)


@eqx.filter_jit
def negative_log_likelihood(
    params: Any,
    model_fn: Callable[[Any], Model],
    filt: AbstractFilter,
    data: Sequence | tuple | list,
    *,
    chunk_size: int | None = DEFAULT_CHUNK,
) -> Float[Array, ""]:
    """``-sum log N(z_k; z_hat_k, S_k)`` over the updates of every sequence in ``data``
    (prediction-error decomposition; Särkkä 2013, Ch. 12), as a pure function of ``params``.

    Args:
        params: any pytree of parameters; :class:`Positive` nodes are replaced by their values
            (:func:`constrain`) before ``model_fn`` sees them.
        model_fn: ``values -> jaxnav.Model``, e.g. ``lambda v: eqx.tree_at(lambda m: (m.Q, m.R),
            base, (jnp.diag(v["q"] ** 2), jnp.diag(v["r"] ** 2)))``. A function or an
            ``eqx.Module`` (its arrays are traced, so changing them does not recompile).
        filt: any jaxnav filter (``jaxnav.EKF()``, ``jaxnav.CKF(augmented=True)``, ...).
        data: a :class:`Sequence` or a tuple of them (the losses add up; sequences may differ in
            length).
        chunk_size: steps per checkpointed chunk (static); gradient memory grows like
            ``T / chunk_size + chunk_size`` steps. ``None``: one plain scan (stores every step).

    Returns:
        The scalar loss; NaN where the filter became unhealthy on any sequence (a lost
        factorisation or a non-finite value), so that an optimiser can reject the step.

    The gradient is ``eqx.filter_grad(negative_log_likelihood)(params, ...)``. Jitted; a second
    call with arrays of the same shapes does not recompile.
    """
    lls, bads = sequence_log_likelihood(params, model_fn, filt, data, chunk_size=chunk_size)
    nll = -jnp.sum(lls)
    return jnp.where(jnp.all(bads == 0), nll, jnp.nan)
